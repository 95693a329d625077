"""The controller's laws (Eq. 18-20, yaw damping, glide PID, transitions) and scenarios."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cpg_controller.controller import (ControllerSettings, FlightController, VehicleState,
                                       to_internal, to_people)
from cpg_controller.ros_frames import odometry_arrays_to_state, quat_enu_flu_to_ned_frd
from cpg_controller.scenario import scenario_from_mapping

D = math.radians


def state(t=0.0, theta=0.0, q=0.0, phi=0.0, p=0.0, r=0.0, u=5.0, w=0.0):
    return VehicleState(t=t, position_ned_m=np.zeros(3), velocity_frd_m_s=np.array([u, 0.0, w]),
                        euler_rad=np.array([phi, theta, 0.0]),
                        rates_frd_rad_s=np.array([p, q, r]))


def offsets(cmd):
    o = cmd.phase_offsets_rad
    return (o[('right_pitch', 'right_flap')], o[('right_lead_lag', 'right_flap')],
            o[('left_pitch', 'left_flap')], o[('left_lead_lag', 'left_flap')])


def wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def test_eq19_phase_difference_law_and_eq18_symmetry():
    s = ControllerSettings(k_theta=2.0, k_q=0.05, delta0=D(-150.0))
    c = FlightController(s)
    cmd = c.update(state(theta=D(5.0), q=0.3))
    d21, d31, d65, d75 = offsets(cmd)
    expected = D(-150.0) - 2.0 * D(5.0) - 0.05 * 0.3
    assert wrap(d31 - d21) == pytest.approx(wrap(expected), abs=1e-12)   # Eq. 19
    assert wrap(d75 - d65) == pytest.approx(wrap(d31 - d21), abs=1e-12)  # Eq. 18


def test_eq20_pitch_phase_symmetry_breaking():
    c = FlightController(ControllerSettings(asym_delta=D(3.0)))
    d21, _, d65, _ = offsets(c.update(state()))
    assert d65 == pytest.approx(D(93.0)) and d21 == pytest.approx(D(87.0))


def test_yaw_damping_breaks_lead_lag_amplitude_in_proportion_to_yaw_rate():
    s = ControllerSettings(k_r=0.02)
    for r in (-1.0, 0.5, 2.0):
        a = FlightController(s).update(state(r=r)).amplitudes_rad
        assert a['right_lead_lag'] - a['left_lead_lag'] == pytest.approx(2 * 0.02 * r)
    a = FlightController(s.replace(yaw_damping=False)).update(state(r=2.0)).amplitudes_rad
    assert a['right_lead_lag'] == a['left_lead_lag'] == pytest.approx(s.amp_lead_lag)


def test_lead_lag_difference_saturates_below_amplitude():
    s = ControllerSettings(k_r=10.0, lead_lag_diff_limit=D(5.0))
    a = FlightController(s).update(state(r=100.0)).amplitudes_rad
    assert a['right_lead_lag'] == pytest.approx(D(20.0))
    assert a['left_lead_lag'] == pytest.approx(D(10.0))


def test_sigma_ramps_linearly_between_modes():
    s = ControllerSettings(mode='gliding', transition_s=0.5)
    c = FlightController(s, period_s=0.01)
    assert c.update(state(t=0.0)).sigma == -1.0
    c.set_settings(s.replace(mode='flapping'))
    sigmas = [c.update(state(t=0.01 * (k + 1))).sigma for k in range(60)]
    assert np.allclose(np.diff(sigmas[:49]), 0.04)       # 2 / 0.5 s * 0.01 s
    assert sigmas[49] == pytest.approx(1.0) and sigmas[-1] == 1.0
    assert c.mode == 'flapping'


def test_hold_frequency_freezes_the_climb_feedback():
    s = ControllerSettings(k_f_climb=1.0, frequency_hz=9.0)
    c = FlightController(s)
    f1 = c.update(state(t=0.0, u=5.0, theta=D(-10.0))).frequency_hz   # descending -> faster
    assert f1 > 9.0
    c.set_settings(s.replace(hold_frequency=True))
    f2 = c.update(state(t=0.01, theta=D(20.0))).frequency_hz
    assert f2 == f1


def test_non_finite_state_keeps_last_command():
    c = FlightController(ControllerSettings(k_theta=1.0))
    first = c.update(state(theta=0.1))
    bad = state(theta=float('nan'))
    assert c.update(bad) is first
    with pytest.raises(ValueError, match='not finite'):
        FlightController().update(bad)


def test_glide_pitch_pid_moves_lead_lag_bias_against_the_error():
    s = ControllerSettings(mode='gliding', glide_kp_lead_lag=0.5, glide_theta_ref=0.0)
    a = FlightController(s).update(state(theta=D(10.0))).biases_rad
    assert a['right_lead_lag'] == pytest.approx(s.bias_lead_lag - 0.5 * D(10.0))
    assert a['left_lead_lag'] == a['right_lead_lag']


def test_glide_pid_fades_out_after_the_switch_to_flapping():
    """Beyond the paper: with glide_fade_s the glide PD keeps acting after the switch,
    its output scaled by a weight falling linearly from 1 to 0 over glide_fade_s."""
    s = ControllerSettings(mode='gliding', glide_kp_lead_lag=0.5, glide_fade_s=0.5)
    c = FlightController(s, period_s=0.01)
    glide = c.update(state(t=0.0, theta=D(10.0))).biases_rad['right_lead_lag']
    assert glide == pytest.approx(s.bias_lead_lag - 0.5 * D(10.0))
    c.set_settings(s.replace(mode='flapping'))
    seen = []
    for k in range(1, 61):
        seen.append(c.update(state(t=0.01 * k, theta=D(10.0))).biases_rad['right_lead_lag'])
    weights = [(b - s.bias_lead_lag) / (-0.5 * D(10.0)) for b in seen]
    assert weights[0] == pytest.approx(1.0 - 0.01 / 0.5)
    assert weights[24] == pytest.approx(0.5, abs=1e-9)          # t = 0.25 s after
    assert all(a > b for a, b in zip(weights[:49], weights[1:50]))
    assert weights[49:] == pytest.approx([0.0] * 11)              # gone at 0.5 s
    # Default (0): the paper's law, the glide PID stops at the switch.
    c = FlightController(s.replace(glide_fade_s=0.0), period_s=0.01)
    c.update(state(t=0.0, theta=D(10.0)))
    c.set_settings(s.replace(mode='flapping', glide_fade_s=0.0))
    b = c.update(state(t=0.01, theta=D(10.0))).biases_rad['right_lead_lag']
    assert b == pytest.approx(s.bias_lead_lag)
    with pytest.raises(ValueError, match='glide_fade_s'):
        ControllerSettings(glide_fade_s=-1.0)


@pytest.mark.parametrize('change, match', [
    ({'frequency_hz': -1.0}, 'frequency_hz'),
    ({'mode': 'hover'}, 'mode'),
    ({'amp_lead_lag_deg': 5.0, 'lead_lag_diff_limit_deg': 6.0}, 'lead_lag_diff_limit'),
    ({'k_theta': float('inf')}, 'finite'),
    ({'no_such_gain': 1.0}, 'unknown controller setting'),
    ({'synchronized_ramp_s': -0.01}, 'synchronized_ramp_s'),
])
def test_invalid_settings_are_refused_with_a_reason(change, match):
    with pytest.raises(ValueError, match=match):
        ControllerSettings.from_mapping(change)


def test_people_names_round_trip():
    s = ControllerSettings(delta0=D(-120.0), k_theta=3.0)
    assert ControllerSettings.from_mapping(to_people(s)) == s
    assert to_internal({'delta0_deg': 90.0})['delta0'] == pytest.approx(math.pi / 2)


def test_scenario_timeline_steps_and_ramps():
    sc = scenario_from_mapping({
        'name': 't', 'duration_s': 10.0, 'settings': {'frequency_hz': 8.0},
        'timeline': [{'t': 2.0, 'set': {'frequency_hz': 10.0}, 'ramp_s': 2.0},
                     {'t': 5.0, 'set': {'asym_delta_deg': 3.0, 'yaw_damping': False},
                      'label': 'turn'}]})
    assert sc.settings_at(1.0).frequency_hz == 8.0
    assert sc.settings_at(3.0).frequency_hz == pytest.approx(9.0)
    assert sc.settings_at(4.5).frequency_hz == 10.0
    assert sc.settings_at(6.0).asym_delta == pytest.approx(D(3.0))
    assert sc.settings_at(6.0).yaw_damping is False
    assert sc.label_at(6.0) == 'turn'


def test_an_event_during_another_events_ramp_applies_at_its_time():
    """A later event is not held back by a ramp still running; where it names a setting
    the ramp moves, it takes over from that setting's value at its time."""
    sc = scenario_from_mapping({
        'name': 't', 'duration_s': 10.0, 'settings': {'frequency_hz': 8.0},
        'timeline': [{'t': 1.0, 'set': {'frequency_hz': 12.0}, 'ramp_s': 4.0},
                     {'t': 2.0, 'set': {'k_theta': -2.0}},
                     {'t': 3.0, 'set': {'frequency_hz': 9.0}, 'ramp_s': 2.0}]})
    assert sc.settings_at(2.5).k_theta == -2.0          # during the first ramp
    assert sc.settings_at(2.5).frequency_hz == pytest.approx(9.5)
    assert sc.settings_at(3.0).frequency_hz == pytest.approx(10.0)   # taken over from 10
    assert sc.settings_at(4.0).frequency_hz == pytest.approx(9.5)
    assert sc.settings_at(6.0).frequency_hz == 9.0
    assert sc.settings_at(6.0).k_theta == -2.0


def test_a_long_timeline_in_any_order_of_queries():
    """3000 events (the done prefix is cached per base, built iteratively), asked late,
    early and late again, and over another base."""
    events = [{'t': 0.001 * i, 'set': {'frequency_hz': 8.0 + 0.001 * i}} for i in range(3000)]
    sc = scenario_from_mapping({'name': 'long', 'duration_s': 10.0, 'timeline': events})
    assert sc.settings_at(2.9995).frequency_hz == pytest.approx(10.999)
    assert sc.settings_at(1.0).frequency_hz == pytest.approx(9.0)
    assert sc.settings_at(2.0).frequency_hz == pytest.approx(10.0)
    other = ControllerSettings(k_theta=-1.0)
    assert sc.settings_at(2.0, other).k_theta == -1.0
    assert sc.settings_at(2.0).k_theta == 0.0


def test_the_command_carries_the_synchronized_ramp():
    for ramp in (0.0, 0.01):
        c = FlightController(ControllerSettings(synchronized_ramp_s=ramp))
        assert c.update(state()).synchronized_ramp_s == ramp


@pytest.mark.parametrize('bad, match', [
    ({'timeline': [{'t': 5.0, 'set': {'k_theta': 1}}, {'t': 2.0, 'set': {}}]}, r'timeline\[1\]'),
    ({'timeline': [{'t': 1.0, 'set': {'bogus': 1}}]}, 'bogus'),
    ({'timeline': [{'t': 99.0, 'set': {}}]}, r'timeline\[0\]'),
    ({'durration_s': 3}, 'unknown keys'),
])
def test_invalid_scenarios_name_the_event(bad, match):
    with pytest.raises(ValueError, match=match):
        scenario_from_mapping(dict({'duration_s': 10.0}, **bad) if 'durration_s' not in bad
                              else bad, 'x.yaml')


def test_ros_frames_pitch_up_and_heading():
    # Nose 10 deg up, heading north: in ENU/FLU a rotation about +y_enu... build it in NED.
    q_ned = Rotation.from_euler('ZYX', [0.0, D(10.0), 0.0]).as_quat()
    # Convert NED/FRD -> ENU/FLU by the inverse maps and back through the controller's.
    r_ned_enu = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    r_flu_frd = np.diag([1.0, -1, -1])
    r_enu_flu = r_ned_enu.T @ Rotation.from_quat(q_ned).as_matrix() @ r_flu_frd.T
    q_enu = Rotation.from_matrix(r_enu_flu).as_quat()
    assert np.allclose(Rotation.from_quat(quat_enu_flu_to_ned_frd(q_enu)).as_matrix(),
                       Rotation.from_quat(q_ned).as_matrix())
    # Heading north in NED is yaw 0; in ENU the FLU x axis points along +y_enu.
    assert np.allclose(r_enu_flu @ [1, 0, 0], [0.0, math.cos(D(10)), math.sin(D(10))])
    s = odometry_arrays_to_state(1.0, (1.0, 2.0, 3.0), q_enu, (5.0, 0.5, 0.2), (0.1, 0.2, 0.3))
    assert np.allclose(s.euler_rad, [0.0, D(10.0), 0.0], atol=1e-12)
    assert np.allclose(s.position_ned_m, [2.0, 1.0, -3.0])
    assert np.allclose(s.velocity_frd_m_s, [5.0, -0.5, -0.2])
    assert np.allclose(s.rates_frd_rad_s, [0.1, -0.2, -0.3])


# -- per-beat state feedback (beyond the paper; docs/beat_feedback.md) ----------------------
BEAT_F = 1.0 / 0.11          # 11 control ticks per beat


def beat_settings(**kw):
    k = np.zeros((4, 12))
    k[0, 4] = -2.0            # dDelta_0 = +2 (pitch - pitch*)
    k[1, 3] = 0.5             # d_asym = -0.5 (roll - roll*)
    base = dict(frequency_hz=BEAT_F, hold_frequency=True, beat_feedback=True,
                beat_gain=tuple(k.ravel()), yaw_damping=False, roll_hold=False,
                delta0=D(-180.0))      # the potentials' mean 0, as the CPG's Table 1 start
    base.update(kw)
    return ControllerSettings(**base)


def delta32_of(cmd):
    d21, d31, _, _ = offsets(cmd)
    return wrap(d31 - d21)


def test_beat_feedback_acts_once_per_beat_and_ramps_over_it():
    c = FlightController(beat_settings(), period_s=0.01)
    d32, beats = [], []
    for k in range(33):
        # The pitch error is seen only at the sections (ticks 0, 11, 22): in between it
        # moves, and the command must not follow it.
        theta = D(1.0) if k in (0, 11, 22) else D(1.0 + 5.0 * math.sin(k))
        d32.append(delta32_of(c.update(state(t=0.01 * k, theta=theta))))
        beats.append(c.state.beats)
    assert beats[0] == 1 and beats[10] == 1 and beats[11] == 2 and beats[22] == 3
    corr = np.array(d32) - D(-180.0)
    # c_1 = 2 deg reached linearly over the first beat: 1/11 of it at its first tick.
    np.testing.assert_allclose(corr[:11], D(2.0) * np.arange(1, 12) / 11.0, atol=1e-12)
    # c_2 = -K [y - y*, c_1] = 2 deg again (the gain on c_prev is 0): held.
    np.testing.assert_allclose(corr[11:22], D(2.0), atol=1e-12)


def test_beat_feedback_limits_and_switch_off():
    c = FlightController(beat_settings(beat_rate_limit=D(0.5), beat_input_limit=D(1.2)),
                         period_s=0.01)
    ends = []
    for k in range(44):
        cmd = c.update(state(t=0.01 * k, theta=D(3.0)))     # wants +6 deg every beat
        if k % 11 == 10:
            ends.append(delta32_of(cmd) - D(-180.0))
    # The section follows the CPG's phase estimate, which a correction c shifts by c / 3
    # (the potentials' mean), so a ramp may end a little off the tick grid.
    np.testing.assert_allclose(ends, np.radians([0.5, 1.0, 1.2, 1.2]), atol=D(0.01))
    c.set_settings(c.settings.replace(beat_feedback=False))
    for k in range(44, 55):
        cmd = c.update(state(t=0.01 * k, theta=D(3.0)))
    assert delta32_of(cmd) == pytest.approx(D(-180.0), abs=D(0.01))   # back to 0 in a beat


def test_beat_feedback_lateral_and_amplitude_channels():
    k = np.zeros((4, 12))
    k[1, 3] = 0.5
    k[2, 7] = -0.1
    k[3, 5] = -0.2
    ref = (0.0, D(1.0), 0.0, D(-2.0))          # c*: the orbit's own corrections
    c = FlightController(beat_settings(beat_gain=tuple(k.ravel()), beat_input_ref=ref),
                         period_s=0.01)
    for i in range(11):
        cmd = c.update(state(t=0.01 * i, phi=D(4.0), r=0.2, p=0.1))
    d21, d31, d65, d75 = offsets(cmd)
    asym = D(1.0) - 0.5 * D(4.0)
    assert wrap(d65 - d21) == pytest.approx(2 * asym, abs=1e-12)            # Eq. 20 sign
    a = cmd.amplitudes_rad
    assert a['right_lead_lag'] - a['left_lead_lag'] == pytest.approx(2 * 0.02, abs=1e-12)
    # The fourth channel, beyond Eq. 18: Delta_32 of the right wing minus the left's.
    diff = D(-2.0) + 0.2 * 0.1
    assert wrap((d31 - d21) - (d75 - d65)) == pytest.approx(2 * diff, abs=1e-12)


def test_beat_settings_are_checked_and_read_from_lists():
    with pytest.raises(ValueError, match='beat_gain: 5 values; must be 48'):
        ControllerSettings(beat_gain=(0.0,) * 5)
    with pytest.raises(ValueError, match='beat_state_ref'):
        ControllerSettings(beat_state_ref=(math.nan,) * 8)
    s = ControllerSettings.from_mapping({'beat_state_ref': [1, 2, 3, 4, 5, 6, 7, 8],
                                         'beat_section_phase_deg': 90.0})
    assert s.beat_state_ref == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    assert s.beat_section_phase == pytest.approx(math.pi / 2)
    assert to_people(s)['beat_section_phase_deg'] == pytest.approx(90.0)
    with pytest.raises(ValueError, match='list of numbers'):
        to_internal({'beat_gain': 'fast'})


def test_closed_form_frame_conversions_match_the_matrices_and_scipy():
    """The closed forms (quaternion product, Z-Y-X angles) against S R F and scipy, over
    random attitudes, and the simulator's inverse conversion round-trips exactly."""
    from cpg_controller.ros_frames import euler_zyx
    from cpg_flight_sim import frames
    s_mat = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    f_mat = np.diag([1.0, -1, -1])
    rng = np.random.default_rng(4)
    for q in Rotation.random(200, random_state=rng).as_quat():
        q_ned = quat_enu_flu_to_ned_frd(q)
        assert q_ned[3] >= 0.0
        np.testing.assert_allclose(Rotation.from_quat(q_ned).as_matrix(),
                                   s_mat @ Rotation.from_quat(q).as_matrix() @ f_mat,
                                   atol=1e-14)
        yaw, pitch, roll = Rotation.from_quat(q_ned).as_euler('ZYX')
        if abs(pitch) < D(89.0):
            np.testing.assert_allclose(euler_zyx(q_ned), (roll, pitch, yaw), atol=1e-12)
        back = frames.quat_ned_frd_to_enu_flu(q_ned)
        np.testing.assert_allclose(back, q if q[3] >= 0 else -q, atol=1e-15)


def test_one_conversion_per_direction_for_simulator_and_controller():
    """The controller reads odometry with the very functions the simulator writes it with
    (cpg_node_common.rep103), so the state it sees is the simulator's, bit for bit."""
    from cpg_controller import ros_frames
    from cpg_flight_sim import frames
    from cpg_node_common import rep103
    for name in ('enu_to_ned', 'flu_to_frd', 'quat_enu_flu_to_ned_frd'):
        assert getattr(ros_frames, name) is getattr(rep103, name) is getattr(frames, name)
    rng = np.random.default_rng(5)
    for q in Rotation.random(50, random_state=rng).as_quat():
        x = np.concatenate([rng.normal(size=3), [0.0, -0.0, 1.5],
                            q if q[3] >= 0 else -q, [-0.0, 0.0, rng.normal()]])
        s = odometry_arrays_to_state(0.0, *frames.state_to_enu_flu(x))
        assert s.position_ned_m.tobytes() == x[0:3].tobytes()
        assert s.velocity_frd_m_s.tobytes() == x[3:6].tobytes()
        assert s.rates_frd_rad_s.tobytes() == x[10:13].tobytes()
