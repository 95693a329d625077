"""The URDF against the simulator's own kinematics (docs/frames.md, robot_model.py)."""

from dataclasses import replace
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from cpg_flight_sim import frames, kinematics
from cpg_flight_sim.params import JOINT_NAMES, JOINT_NAMES_TWO_SEGMENT, load_vehicle_config
from cpg_flight_sim.robot_model import (joint_positions_by_name, parse_urdf, robot_model,
                                        vehicle_urdf)


def _config(two_segment=False, **wing):
    cfg = load_vehicle_config()
    w = replace(cfg.vehicle.wing, two_segment=two_segment, **wing)
    return cfg.replace(vehicle=replace(cfg.vehicle, wing=w))


CONFIGS = {
    'flown': _config(),
    'two_segment': _config(True),
    # another geometry: the URDF must follow the config, not a copy of its numbers
    'other': _config(False, span_m=0.25, chord_m=0.08, chord_law='elliptic',
                     stroke_plane_angle_rad=np.radians(-10.0), root_offset_m=(0.02, 0.05, 0.01)),
}


@pytest.mark.parametrize('name', sorted(CONFIGS))
def test_urdf_parses_and_its_joints_are_those_of_joint_commands(name):
    cfg = CONFIGS[name]
    text = vehicle_urdf(cfg)
    root = ET.fromstring(text)
    assert root.tag == 'robot'
    movable = {j.get('name') for j in root.findall('joint')
               if j.get('type') == 'revolute' and j.find('mimic') is None}
    expected = JOINT_NAMES_TWO_SEGMENT if cfg.vehicle.wing.two_segment else JOINT_NAMES
    assert movable == set(expected)
    links = {ln.get('name') for ln in root.findall('link')}
    for j in root.findall('joint'):     # every joint connects two declared links
        assert j.find('parent').get('link') in links
        assert j.find('child').get('link') in links
    lim = cfg.joints
    for j in root.findall('joint'):
        if j.get('name', '').endswith('_flap'):
            assert float(j.find('limit').get('lower')) == pytest.approx(lim.flap_rad[0])
            assert float(j.find('limit').get('upper')) == pytest.approx(lim.flap_rad[1])


def _right_chord_frd(w, phi, theta, psi):
    return kinematics.wing_to_body(w.stroke_plane_angle_rad, np.array([phi]),
                                   np.array([psi]))[0] @ frames.T_theta_w(theta)


@pytest.mark.parametrize('name', sorted(CONFIGS))
def test_urdf_kinematics_give_the_simulators_wingtips_and_chords(name):
    """Parsed back from its text, the URDF's chain puts each wingtip where
    kinematics.wingtip_positions_body does (FRD -> FLU) and each wing's leading edge
    where the simulator's chord frame points, for random joint angles."""
    cfg = CONFIGS[name]
    w = cfg.vehicle.wing
    model = parse_urdf(vehicle_urdf(cfg))
    rng = np.random.default_rng(7)
    for _ in range(20):
        j = rng.uniform(-1.2, 1.2, 8)
        if not w.two_segment:
            j[6:] = 0.0
        poses = model.link_poses(joint_positions_by_name(j, w.two_segment))
        want = frames.frd_to_flu(kinematics.wingtip_positions_body(w, j))
        for i, (side, sign) in enumerate((('right', -1.0), ('left', 1.0))):
            if w.two_segment:
                p, r = poses[f'{side}_wing_outer']
                tip = p + r @ np.array([0.0, sign * (w.span_m - w.fold_joint_radius_m), 0.0])
            else:
                p, r = poses[f'{side}_wing']
                tip = p + r @ np.array([0.0, sign * w.span_m, 0.0])
            np.testing.assert_allclose(tip, want[i], atol=1e-9)
            # leading-edge direction: x of the chord frame (the left one mirrored)
            phi, theta, psi = j[3 * i], j[3 * i + 1], j[3 * i + 2]
            le = _right_chord_frd(w, phi, theta, psi) @ np.array([1.0, 0.0, 0.0])
            if side == 'left':
                le = frames.mirror_vector(le)
            np.testing.assert_allclose(poses[f'{side}_wing'][1][:, 0], frames.frd_to_flu(le),
                                       atol=1e-9)


def test_signs_phi_raises_tips_psi_moves_them_forward_theta_raises_leading_edges():
    cfg = CONFIGS['flown']
    model = robot_model(cfg)
    span = cfg.vehicle.wing.span_m

    def tips(**angles):
        pos = {f'{s}_{k}': v for s in ('right', 'left') for k, v in angles.items()}
        P = model.link_poses(pos)
        return [P['right_wing'][0] + P['right_wing'][1] @ [0, -span, 0],
                P['left_wing'][0] + P['left_wing'][1] @ [0, span, 0]], P
    (r0, l0), _ = tips()
    (r1, l1), _ = tips(flap=0.3)
    assert r1[2] > r0[2] and l1[2] > l0[2]           # FLU z up
    (r2, l2), _ = tips(lead_lag=0.3)
    assert r2[0] > r0[0] and l2[0] > l0[0]           # forward
    _, P = tips(pitch=0.3)
    assert P['right_wing'][1][2, 0] > 0.0 and P['left_wing'][1][2, 0] > 0.0   # LE up
    assert r0[1] < 0.0 < l0[1]                       # right wing on -y (FLU)


def test_geometry_is_the_flown_one():
    """Root offset, stroke plane, wing area and the c.g. mass/inertia come from the config."""
    cfg = CONFIGS['other']
    w = cfg.vehicle.wing
    model = parse_urdf(vehicle_urdf(cfg))
    root = {j.name: j for j in model.joints}['right_wing_root']
    np.testing.assert_allclose(root.xyz, frames.frd_to_flu(np.array(w.root_offset_m)),
                               atol=1e-12)
    assert root.rpy[1] == pytest.approx(-w.stroke_plane_angle_rad)
    area = sum(s[3][0] * s[3][1] for s in model.visuals['right_wing'])
    _, c, dr = w.element_geometry()       # the simulator's blade elements (midpoint rule)
    assert area == pytest.approx(float(np.sum(c * dr)), rel=1e-9)
    assert model.mass_kg == pytest.approx(cfg.vehicle.mass_kg)


def test_parse_refuses_a_tree_that_is_not_one():
    text = vehicle_urdf(CONFIGS['flown']).replace('<parent link="right_lead_lag"',
                                                  '<parent link="right_flap_link"')
    with pytest.raises(ValueError):
        parse_urdf(text)
