"""Tests of the simulator core (no ROS): analytic cases, frames, symmetry, convergence."""

import math
import subprocess
import sys

import numpy as np
import pytest

from cpg_flight_sim import _kernels as K
from cpg_flight_sim import frames
from cpg_flight_sim.aero import aero_wrench_numpy, ModelData
from cpg_flight_sim.kinematics import wingtip_positions_body
from cpg_flight_sim.params import (ActuatorParams, AeroParams, InitialState, load_vehicle_config,
                                   SimOptions, vehicle_config_from_dict, VehicleConfig,
                                   VehicleParams, WingParams)
from cpg_flight_sim.rigid_body import angular_momentum_world, kinetic_energy
from cpg_flight_sim.simulator import SimulationTerminated, Simulator, state_from_initial

RNG = np.random.default_rng(12345)
DEG = math.pi / 180.0


def flap_command(t, f=10.0, a_flap=50 * DEG, a_pitch=30 * DEG, a_ll=15 * DEG, bias_ll=-5 * DEG,
                 d_ll=0.0):
    """Symmetric sinusoidal wing motion (Table 1 amplitudes): positions, rates (6,)."""
    w = 2 * math.pi * f
    ph = np.array([0.0, math.pi / 2, d_ll])
    amp = np.array([a_flap, a_pitch, a_ll])
    bias = np.array([0.0, 0.0, bias_ll])
    t = np.asarray(t, dtype=float)[..., None]
    pos = amp * np.sin(w * t + ph) + bias
    vel = amp * w * np.cos(w * t + ph)
    return np.concatenate([pos, pos], -1), np.concatenate([vel, vel], -1)


def config(aero=True, **init):
    base = VehicleConfig()
    veh = base.vehicle
    if not aero:
        veh = VehicleParams(aero=AeroParams(enabled=False))
    return VehicleConfig(vehicle=veh, initial_state=InitialState(**init) if init else
                         base.initial_state)


def random_inputs(n_joints=8):
    v = RNG.normal(size=3) * 4
    w = RNG.normal(size=3) * 2
    jp = RNG.normal(size=8) * 0.6
    jr = RNG.normal(size=8) * 20
    return v, w, jp, jr


# ------------------------------------------------------------------ structure


def test_core_modules_do_not_import_rclpy():
    code = ('import sys; import cpg_flight_sim.simulator, cpg_flight_sim.frames, '
            'cpg_flight_sim.aero, cpg_flight_sim.rigid_body, cpg_flight_sim.params, '
            'cpg_flight_sim.kinematics; '
            'bad = [m for m in sys.modules '
            'if m.startswith(("rclpy", "sensor_msgs", "nav_msgs"))]; '
            'assert not bad, bad')
    subprocess.run([sys.executable, '-c', code], check=True)


def test_default_yaml_matches_table1():
    cfg = load_vehicle_config()
    v = cfg.vehicle
    assert v.mass_kg == 0.3
    assert np.allclose(v.inertia, 0.0012 * np.eye(3))
    assert v.wing.span_m == 0.32 and v.wing.chord_m == 0.15 and v.wing.n_elements == 20
    assert math.isclose(v.wing.stroke_plane_angle_rad, 20 * DEG)
    assert v.aero.c_m0 == -0.5
    assert cfg.sim.step_s == 1e-3
    assert 'Dickinson' in v.aero.dickinson.source


@pytest.mark.parametrize('data, words', [
    ({'vehicle': {'mass_kg': -1}}, 'mass_kg'),
    ({'wing': {'chord_law': 'square'}}, 'chord_law'),
    ({'wing': {'n_elements': 0}}, 'n_elements'),
    ({'wing': {'spam_m': 0.3}}, 'unknown'),
    ({'wing': {'root_offset_m': [0, -0.03, 0]}}, 'RIGHT'),
    ({'wing': {'two_segment': True, 'fold_joint_radius_m': 0.5}}, 'fold_joint_radius_m'),
    ({'vehicle': {'inertia_kg_m2': [1, -1, 1]}}, 'positive definite'),
    ({'aero': {'x0_hat': float('nan')}}, 'x0_hat'),
    ({'sim': {'step_s': 0.5}}, 'step_s'),
    ({'joints': {'flap_limits_deg': [10, -10]}}, 'lower limit'),
])
def test_invalid_parameters_say_what_is_wrong(data, words):
    with pytest.raises(ValueError, match=words):
        vehicle_config_from_dict(data)


# ------------------------------------------------------------------ frames


def test_rotation_round_trips_and_orthonormality():
    for _ in range(20):
        a, b, c = RNG.uniform(-1.5, 1.5, 3)
        for m in (frames.T_sw(a, b), frames.T_bs(c), frames.T_bw(c, a, b), frames.T_theta_w(a)):
            assert np.allclose(m @ m.T, np.eye(3), atol=1e-14)
            assert math.isclose(np.linalg.det(m), 1.0, abs_tol=1e-14)
        assert np.allclose(frames.T_ws(a, b) @ frames.T_sw(a, b), np.eye(3), atol=1e-14)
        assert np.allclose(frames.T_sb(c) @ frames.T_bs(c), np.eye(3), atol=1e-14)


def test_paper_tip_formula_eq31():
    """T_sw (0, r, 0) = r (sin psi cos phi, cos psi cos phi, -sin phi), the paper's Eq. (31)."""
    for phi, psi in RNG.uniform(-1, 1, (10, 2)):
        tip = frames.T_sw(phi, psi) @ np.array([0, 0.32, 0])
        ref = 0.32 * np.array([math.sin(psi) * math.cos(phi), math.cos(psi) * math.cos(phi),
                               -math.sin(phi)])
        assert np.allclose(tip, ref, atol=1e-15)


def test_ned_enu_frd_flu_round_trips_and_consistency():
    v = RNG.normal(size=(10, 3))
    assert np.allclose(frames.enu_to_ned(frames.ned_to_enu(v)), v)
    assert np.allclose(frames.flu_to_frd(frames.frd_to_flu(v)), v)
    assert np.allclose(frames.ned_to_enu([1, 2, 3]), [2, 1, -3])
    assert np.allclose(frames.frd_to_flu([1, 2, 3]), [1, -2, -3])
    for _ in range(20):
        q = RNG.normal(size=4)
        q /= np.linalg.norm(q)
        q_enu = frames.quat_ned_frd_to_enu_flu(q)
        back = frames.quat_enu_flu_to_ned_frd(q_enu)
        assert np.allclose(back, q) or np.allclose(back, -q)
        # the same physical vector, either way round
        vb = RNG.normal(size=3)
        lhs = frames.dcm_from_quat(q_enu) @ frames.frd_to_flu(vb)
        rhs = frames.ned_to_enu(frames.dcm_from_quat(q) @ vb)
        assert np.allclose(lhs, rhs, atol=1e-13)
    # level, heading north in NED = yaw +90 deg in ENU (facing +y_enu)
    q_north = frames.quat_from_euler(0.0, 0.0, 0.0)
    r = frames.dcm_from_quat(frames.quat_ned_frd_to_enu_flu(q_north))
    assert np.allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    assert np.allclose(r @ [0, 0, 1], [0, 0, 1], atol=1e-15)


def test_euler_round_trip():
    from cpg_flight_sim.simulator import euler_from_state
    for e in RNG.uniform([-3, -1.5, -3], [3, 1.5, 3], (20, 3)):
        x = np.zeros(13)
        x[6:10] = frames.quat_from_euler(*e)
        assert np.allclose(euler_from_state(x), e, atol=1e-12)
        assert np.allclose(frames.euler_from_quat(x[6:10]), e, atol=1e-12)


# ------------------------------------------------------------------ kinematics


def test_pure_flap_moves_tip_on_stroke_plane():
    wing = WingParams()
    d = np.array(wing.root_offset_m)
    normal = frames.T_bs(wing.stroke_plane_angle_rad) @ [1, 0, 0]   # x_s, normal of y_s-z_s
    xs = []
    for phi in np.linspace(-1.2, 1.2, 13):
        j = np.zeros(8)
        j[0] = j[3] = phi
        j[1] = j[4] = 0.4  # pitch does not move the tip
        tips = wingtip_positions_body(wing, j)
        rel = tips[0] - d
        assert abs(rel @ normal) < 1e-15
        assert math.isclose(np.linalg.norm(rel), wing.span_m, rel_tol=1e-14)
        assert (rel[2] < 0) == (phi > 0)      # positive flap = tip up (z down)
        xs.append(rel[0])
    # with the stroke plane tilted nose-up, the downstroke (phi decreasing) moves forward
    assert np.all(np.diff(xs) < 0)


def test_positive_lead_lag_moves_tip_forward_and_left_mirrors_right():
    wing = WingParams()
    j = np.zeros(8)
    j[2] = j[5] = 0.3
    tips = wingtip_positions_body(wing, j)
    assert tips[0][0] > 0 and tips[1][0] > 0
    for _ in range(10):
        a = RNG.normal(size=3)
        j = np.concatenate([a, a, [0, 0]])
        tips = wingtip_positions_body(wing, j)
        assert np.allclose(tips[1], tips[0] * [1, -1, 1], atol=1e-15)


def test_positive_pitch_raises_leading_edge():
    th_s = WingParams().stroke_plane_angle_rad
    for phi, psi in [(0, 0), (0.5, 0.2), (-0.7, -0.1)]:
        def le(theta):
            return (frames.T_bw(th_s, phi, psi) @ frames.T_theta_w(theta) @ [1, 0, 0])[2]
        assert le(0.2) < le(0.0) < le(-0.2)   # z down: smaller = higher
    # aero sense: in forward flight, more pitch = more lift (more negative body z force)
    md = ModelData.from_params(VehicleParams())
    v = np.array([6.0, 0, 0])
    fz = []
    for th in (-0.1, 0.0, 0.1, 0.2):
        j = np.zeros(8)
        j[1] = j[4] = th
        F, _ = aero_wrench_numpy(v, np.zeros(3), j, np.zeros(8), md)
        fz.append(F[2])
    assert np.all(np.diff(fz) < 0)


# ------------------------------------------------------------------ aerodynamics


def _hover_flap_force(n, theta, phid):
    vp = VehicleParams(wing=WingParams(n_elements=n))
    md = ModelData.from_params(vp)
    j = np.zeros(8)
    j[1] = j[4] = theta
    jr = np.zeros(8)
    jr[0] = jr[3] = phid
    return aero_wrench_numpy(np.zeros(3), np.zeros(3), j, jr, md, per_wing=True), vp


def test_blade_sum_converges_to_closed_form():
    """Hover, wing at phi = psi = 0 flapping up at constant rate: every element sees the same
    alpha = theta - pi/2 and V_r = r phi_dot, so lift and drag are
    1/2 rho C c phi_dot^2 R^3 / 3 per wing; the midpoint sum converges as 1/n^2."""
    theta, phid = math.pi / 2 + 0.35, 9.0
    alpha = theta - math.pi / 2
    errs = []
    for n in (2, 4, 8, 16, 32, 64):
        (F, M), vp = _hover_flap_force(n, theta, phid)
        a, w, dk = vp.aero, vp.wing, vp.aero.dickinson
        k = 0.5 * a.air_density_kg_m3 * w.chord_m * phid ** 2 * w.span_m ** 3 / 3
        L, D = dk.lift(alpha) * k, dk.drag(alpha) * k
        # moving up: beta = pi/2, so F_wx = -L, F_wz = +D (Eq. 9); to body by T_bs (Eq. 10)
        ref = frames.T_bs(w.stroke_plane_angle_rad) @ [-L, 0.0, D]
        err = np.linalg.norm(F[0] - ref) / np.linalg.norm(ref)
        errs.append(err)
        # the midpoint rule's own error is exactly 1/(4 n^2) relative for r^2
        assert math.isclose(err, 1 / (4 * n * n), rel_tol=1e-9)
    assert all(e2 < e1 / 3.9 for e1, e2 in zip(errs, errs[1:]))


def test_symmetric_wings_give_no_lateral_force_or_moment():
    for backend in ('numpy', 'compiled'):
        for _ in range(10):
            v, w, jp, jr = random_inputs()
            v[1] = 0.0
            w[0] = w[2] = 0.0
            jp[3:6] = jp[0:3]
            jr[3:6] = jr[0:3]
            jp[7], jr[7] = jp[6], jr[6]
            md = ModelData.from_params(VehicleParams(wing=WingParams(two_segment=True)))
            if backend == 'numpy':
                F, M = aero_wrench_numpy(v, w, jp, jr, md)
            else:
                out = np.zeros(18)
                K.aero_wrench(v, w, jp, jr, md.p, md.r, md.c, md.dr, md.outer, out)
                F, M = out[:3], out[3:6]
            scale = np.linalg.norm(F) + np.linalg.norm(M)
            assert abs(F[1]) < 1e-13 * scale and abs(M[0]) < 1e-13 * scale
            assert abs(M[2]) < 1e-13 * scale


@pytest.mark.parametrize('two', [False, True])
def test_left_wing_is_the_mirror_of_the_right(two):
    md = ModelData.from_params(VehicleParams(wing=WingParams(two_segment=two)))
    swap = [3, 4, 5, 0, 1, 2, 7, 6]
    for _ in range(10):
        v, w, jp, jr = random_inputs()
        F, M = aero_wrench_numpy(v, w, jp, jr, md, per_wing=True)
        Fm, Mm = aero_wrench_numpy(v * [1, -1, 1], w * [-1, 1, -1], jp[swap], jr[swap], md,
                                   per_wing=True)
        assert np.allclose(Fm[1], F[0] * [1, -1, 1], rtol=1e-12, atol=1e-13)
        assert np.allclose(Mm[1], M[0] * [-1, 1, -1], rtol=1e-12, atol=1e-13)
        assert np.allclose(Fm[0], F[1] * [1, -1, 1], rtol=1e-12, atol=1e-13)


def test_two_segment_wing_straight_equals_single_segment():
    md1 = ModelData.from_params(VehicleParams())
    md2 = ModelData.from_params(VehicleParams(wing=WingParams(two_segment=True)))
    for _ in range(5):
        v, w, jp, jr = random_inputs()
        jp[6:] = 0.0
        jr[6:] = 0.0
        F1, M1 = aero_wrench_numpy(v, w, jp, jr, md1)
        F2, M2 = aero_wrench_numpy(v, w, jp, jr, md2)
        assert np.allclose(F1, F2, rtol=1e-12, atol=1e-14)
        assert np.allclose(M1, M2, rtol=1e-12, atol=1e-14)
        jp[6:] = 0.5
        F3, _ = aero_wrench_numpy(v, w, jp, jr, md2)
        assert not np.allclose(F1, F3)
    # fold tip-up moves the tip up and inboard
    wing = WingParams(two_segment=True)
    j = np.zeros(8)
    j[6] = j[7] = 0.5
    t_fold = wingtip_positions_body(wing, j)
    t_flat = wingtip_positions_body(wing, np.zeros(8))
    assert t_fold[0][2] < t_flat[0][2] and t_fold[0][1] < t_flat[0][1]


@pytest.mark.parametrize('two', [False, True])
def test_compiled_rhs_matches_numpy_rhs(two):
    cfg = VehicleConfig(vehicle=VehicleParams(wing=WingParams(two_segment=two)))
    sn = Simulator(cfg, backend='numpy')
    sc = Simulator(cfg, backend='compiled')
    sn.set_disturbance([0.1, -0.2, 0.3], [0.01, 0.02, -0.03])
    sc.set_disturbance([0.1, -0.2, 0.3], [0.01, 0.02, -0.03])
    for _ in range(20):
        x = np.concatenate([RNG.normal(size=3), RNG.normal(size=3) * 5,
                            RNG.normal(size=4), RNG.normal(size=3) * 3])
        x[6:10] /= np.linalg.norm(x[6:10])
        _, _, jp, jr = random_inputs()
        a, b = sn.rhs(0.0, x, jp, jr), sc.rhs(0.0, x, jp, jr)
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(a)))
    # and a few hundred RK4 steps of flapping
    for s in (sn, sc):
        s.reset()
        for k in range(200):
            s.step(*flap_command(s.t))
    assert np.allclose(sn.state, sc.state, rtol=1e-11, atol=1e-11)


# ------------------------------------------------------------------ rigid body


def test_free_fall_without_aero_is_analytic():
    cfg = config(aero=False, position_ned_m=(1.0, 2.0, -100.0), velocity_body_m_s=(5, 0, -3),
                 euler_rad=(0, 0, 0.7))
    sim = Simulator(cfg)
    sim.advance(2000)
    t = sim.t
    g = cfg.vehicle.gravity_m_s2
    # body velocity (5, 0, -3) at yaw 0.7: world (5 cos, 5 sin, -3)
    v0 = np.array([5 * math.cos(0.7), 5 * math.sin(0.7), -3.0])
    p_ref = np.array([1.0, 2.0, -100.0]) + v0 * t + [0, 0, 0.5 * g * t * t]
    assert np.allclose(sim.position_ned, p_ref, rtol=0, atol=1e-9)
    assert np.allclose(sim.euler, [0, 0, 0.7], atol=1e-12)
    assert np.allclose(sim.imu().specific_force, 0.0)


def test_torque_free_rotation_keeps_energy_and_angular_momentum():
    inertia = ((0.0010, 0, 0), (0, 0.0012, 0), (0, 0, 0.0016))
    veh = VehicleParams(inertia_kg_m2=inertia, aero=AeroParams(enabled=False), gravity_m_s2=0.0)
    cfg = VehicleConfig(vehicle=veh, initial_state=InitialState(
        velocity_body_m_s=(0, 0, 0), omega_body_rad_s=(3.0, 0.2, 1.5)))
    sim = Simulator(cfg)
    x0 = sim.state
    e0 = kinetic_energy(x0, veh.mass_kg, veh.inertia)
    h0 = angular_momentum_world(x0, veh.inertia)
    sim.advance(5000)
    x1 = sim.state
    assert abs(kinetic_energy(x1, veh.mass_kg, veh.inertia) - e0) < 1e-9 * e0
    assert np.linalg.norm(angular_momentum_world(x1, veh.inertia) - h0) < 1e-9 * np.linalg.norm(h0)
    # the rotation did happen (intermediate axis: not a steady spin)
    assert np.linalg.norm(x1[10:13] - x0[10:13]) > 0.1


# ------------------------------------------------------------------ integration


def _run_flapping(h, seconds, hold):
    sim = Simulator(VehicleConfig(), step_s=h, hold_attitude=hold)
    n_cmd = int(round(seconds / 1e-3))
    t_cmd = np.arange(n_cmd) * 1e-3                     # the CPG's 1 kHz commands
    pos, vel = flap_command(t_cmd)
    _, ev = sim.run_schedule(t_cmd, pos, vel, int(round(seconds / h)))
    assert ev is None, ev
    return sim.state


@pytest.mark.parametrize('hold', [True, False])
def test_halving_the_step_changes_5s_of_flapping_by_less_than_1e_4(hold):
    """Same 1 kHz command sequence, RK4 at h = 1 ms and 0.5 ms, 5 s of flapping.

    hold=True: attitude held level (forces only); False: free 6-DOF (it tumbles, open loop).
    """
    x1 = _run_flapping(1e-3, 5.0, hold)
    x2 = _run_flapping(5e-4, 5.0, hold)
    scale = np.abs(x2) + 1.0
    rel = np.max(np.abs(x1 - x2) / scale)
    assert rel < 1e-4, rel


def test_rk4_agrees_with_solve_ivp():
    sim = Simulator(VehicleConfig())

    def fn(t):
        return flap_command(t)
    x_ref = sim.reference_solve_ivp(0.5, fn, rtol=1e-12, atol=1e-12)
    sim.run_function(500, fn)
    rel = np.max(np.abs(sim.state - x_ref) / (np.abs(x_ref) + 1.0))
    assert rel < 1e-5, rel


def test_run_schedule_equals_repeated_steps_bitwise():
    t_cmd = np.arange(300) * 2e-3
    pos, vel = flap_command(t_cmd)
    a = Simulator(VehicleConfig())
    traj, ev = a.run_schedule(t_cmd, pos, vel, 600, record_every=100)
    assert ev is None and traj.shape == (7, 13)
    b = Simulator(VehicleConfig())
    for k in range(600):
        j = int(np.searchsorted(t_cmd, b.t + 1e-12, side='right')) - 1
        if b.t == t_cmd[j]:
            b.set_command(pos[j], vel[j], stamp=t_cmd[j])
        b.step()
    assert np.array_equal(a.state, b.state)
    assert np.array_equal(traj[-1], a.state)


def test_ground_hit_is_a_clear_event_not_a_nan():
    cfg = config(aero=False, position_ned_m=(0, 0, -10.0), velocity_body_m_s=(0, 0, 0))
    sim = Simulator(cfg)
    ev = sim.advance(10000)
    t_hit = math.sqrt(2 * 10.0 / 9.81)
    assert ev is not None and ev.kind == 'ground'
    assert abs(ev.t - t_hit) < 1e-6
    assert f'hit the ground at t = {t_hit:.2f} s' in ev.message
    assert np.all(np.isfinite(sim.state)) and -sim.state[2] >= 0.0
    with pytest.raises(SimulationTerminated, match='hit the ground'):
        sim.step()
    sim.reset()
    assert sim.event is None and sim.t == 0.0


def test_divergence_is_an_event():
    sim = Simulator(VehicleConfig())
    sim.set_disturbance(torque_b=(0.0, 50.0, 0.0))
    ev = sim.advance(5000)
    assert ev is not None and ev.kind == 'rate' and 'diverged' in ev.message
    assert np.all(np.isfinite(sim.state))
    sim2 = Simulator(VehicleConfig(), raise_on_event=True)
    sim2.set_disturbance(torque_b=(0.0, 50.0, 0.0))
    with pytest.raises(SimulationTerminated, match='diverged'):
        sim2.advance(5000)


def test_joint_limits_clamp_and_actuator_rate_limit():
    cfg = VehicleConfig(actuator=ActuatorParams(enabled=True, bandwidth_rad_s=1000.0,
                                                rate_limit_rad_s=10.0))
    sim = Simulator(cfg, hold_attitude=True)
    n = sim.set_command([3.0, 0, 0, 0, 0, 0])   # beyond the 90 deg flap limit
    assert n == 1 and sim.n_clamped == 1
    sim.advance(50)
    # rate-limited ramp towards pi/2: 10 rad/s for 0.05 s
    assert math.isclose(sim.actuator_state[0], 0.5, rel_tol=1e-9)
    sim.advance(500)
    assert math.isclose(sim.actuator_state[0], math.pi / 2, rel_tol=1e-9)


def test_outputs_shapes_and_imu_noise_is_seeded():
    from cpg_flight_sim.simulator import ImuNoise
    s1 = Simulator(VehicleConfig(), imu_noise=ImuNoise(0.01, 0.1), rng=np.random.default_rng(7))
    s2 = Simulator(VehicleConfig(), imu_noise=ImuNoise(0.01, 0.1), rng=np.random.default_rng(7))
    for s in (s1, s2):
        s.step(*flap_command(0.0))
    a, b = s1.imu(), s2.imu()
    assert np.array_equal(a.specific_force, b.specific_force)
    F, M = s1.aero_wrench()
    Fw, Mw = s1.aero_wrench(per_wing=True)
    assert np.allclose(Fw.sum(0), F) and np.allclose(Mw.sum(0), M)
    assert s1.wingtips_body().shape == (2, 3) and s1.wingtips_world().shape == (2, 3)
    assert np.allclose(s1.wingtips_world() - s1.position_ned,
                       s1.wingtips_body() @ frames.dcm_from_quat(s1.quaternion).T)


def test_sim_options_from_yaml_section():
    cfg = vehicle_config_from_dict({'sim': {'step_s': 5e-4, 'ground_altitude_m': -1.0}})
    assert cfg.sim == SimOptions(step_s=5e-4, ground_altitude_m=-1.0)
    x = state_from_initial(cfg.initial_state)
    assert x.shape == (13,) and math.isclose(np.linalg.norm(x[6:10]), 1.0)


def test_extrapolated_command_saturates_at_the_joint_limit():
    """A stale command's velocity extrapolation stops at the limit, like a servo end stop."""
    for backend in ('compiled', 'numpy'):
        sim = Simulator(VehicleConfig(), backend=backend, hold_attitude=True)
        sim.set_command([1.5, 0, 0, 1.5, 0, 0], [10.0, 0, 0, 10.0, 0, 0])
        sim.advance(100)
        jp, jr = sim.joints()
        assert jp[0] == pytest.approx(math.pi / 2) and jr[0] == 0.0
        assert np.all(np.isfinite(sim.state))


@pytest.mark.parametrize('law, taper', [('uniform', 1.0), ('linear_taper', 0.4),
                                        ('elliptic', 1.0)])
def test_chord_laws_keep_the_wing_area_and_scale_the_force(law, taper):
    """Every chord law has area chord_m * span_m; in the hover flap case the force is
    1/2 rho C phi_dot^2 sum(c r^2 dr), which for a linear taper has a closed form."""
    wing = WingParams(chord_law=law, taper_ratio=taper, n_elements=400)
    r, c, dr = wing.element_geometry()
    assert np.sum(c * dr) == pytest.approx(wing.chord_m * wing.span_m, rel=1e-4)
    if law == 'linear_taper':
        R, lam = wing.span_m, taper
        c_root = 2 * wing.chord_m / (1 + lam)
        exact = c_root * (R ** 3 / 3 - (1 - lam) * R ** 3 / 4)   # int c(r) r^2 dr
        assert np.sum(c * r * r * dr) == pytest.approx(exact, rel=1e-5)
    with pytest.raises(ValueError, match='chord_law'):
        WingParams(chord_law='trapezoid')


# -- realtime timing statistics (timing.py) ----------------------------------------------
def test_latency_histogram_percentiles_against_numpy():
    """Percentiles err by at most one 10-us bin, on the late side; the max is exact; the
    count above a deadline is exact for samples off the bin edges."""
    from cpg_flight_sim.timing import LatencyHistogram
    rng = np.random.default_rng(3)
    x = rng.gamma(2.0, 2e-4, 20000)                     # ~0.4 ms mean, a long tail
    h = LatencyHistogram()
    for v in x:
        h.add(float(v))
    assert h.count == x.size and h.max_s == x.max()
    for p in (50, 90, 99, 99.9):
        exact = np.percentile(x, p, method='inverted_cdf')
        assert exact - 1e-12 <= h.percentile(p) <= exact + 1e-5 + 1e-12
    assert h.count_above(1e-3) == int(np.count_nonzero(x >= 1e-3))
    assert h.percentile(100) == x.max()


def test_latency_histogram_edges():
    from cpg_flight_sim.timing import LatencyHistogram
    h = LatencyHistogram()
    assert math.isnan(h.percentile(50)) and h.count_above(0.0) == 0
    h.add(float('nan'))                                 # ignored
    h.add(-1e-3)                                        # clock noise: counted as 0
    h.add(0.2)                                          # beyond 50 ms: the overflow bin
    assert h.count == 2
    assert h.percentile(50) == pytest.approx(1e-5)      # the first bin's upper edge
    assert h.percentile(99) == 0.2 and h.max_s == 0.2   # the overflow reports the max
    assert h.count_above(0.05) == 1
    with pytest.raises(ValueError, match='percentile'):
        h.percentile(0)
    h.reset()
    assert h.count == 0 and h.max_s == 0.0
