"""The envelope table (interpolation, mirror, bounds) and the setpoint tracker's filter."""
import math

import numpy as np
import pytest

from cpg_controller.controller import ControllerSettings, VehicleState
from cpg_controller.envelope import CHANNELS, STATES, Envelope
from cpg_controller.scenario import scenario_from_mapping
from cpg_controller.tracking import SetpointTracker, filter_step

V = np.array([5.0, 5.5, 6.0])
H = np.array([-0.5, 0.0, 0.5])
R = np.radians([0.0, 45.0, 90.0])
PHASES = np.radians(np.linspace(-30.0, 30.0, 7))


def affine(v, h, r):
    """Table entries that are affine in the setpoint: trilinear interpolation is exact."""
    c = np.array([0.1 * v - 0.2 * h, 0.3 * r, -0.1 * r, 0.2 * r, 0.05 * v + 0.1 * h])
    y = np.array([v, 0.1 * r, 0.2 * h, 0.3 * r, 0.2, 0.05 * r, -1.0 + h, 0.7 * r])
    k = np.outer(np.arange(1, CHANNELS + 1), np.arange(1, STATES + CHANNELS + 1)) * (
        1.0 + 0.1 * v + 0.2 * h + 0.3 * r)
    return c, y, k


def make(valid=None):
    shape = (V.size, H.size, R.size)
    c_ref = np.zeros(shape + (CHANNELS,))
    y_ref = np.zeros(shape + (PHASES.size, STATES))
    gain = np.zeros(shape + (CHANNELS, STATES + CHANNELS))
    for i, v in enumerate(V):
        for j, h in enumerate(H):
            for k, r in enumerate(R):
                c, y, g = affine(v, h, r)
                c_ref[i, j, k] = c
                y_ref[i, j, k] = y[None, :] + PHASES[:, None]   # y* rises with the phase
                gain[i, j, k] = g
    valid = np.ones(shape, bool) if valid is None else valid
    return Envelope(V, H, R, valid, c_ref, y_ref, gain, np.full(shape, 0.8), PHASES, 0.0,
                    {'frequency_hz': 9.0})


def test_interpolation_is_exact_for_affine_tables_and_right_turns_are_ned_positive():
    env = make()
    for v, h, r_ned in ((5.2, -0.3, 0.3), (5.9, 0.45, 1.5), (5.5, 0.0, 0.0)):
        ref = env.reference((v, h, -r_ned))          # ENU: a right turn is negative
        c, y, k = affine(v, h, r_ned)
        assert np.allclose(ref.c_ref, c) and np.allclose(ref.gain, k)
        assert np.allclose(ref.state_at(0.0), y)
        assert np.allclose(ref.state_at(math.radians(10.0)), y + math.radians(10.0))


def test_a_left_turn_is_the_mirror_image_of_the_right_one():
    env = make()
    right, left = env.reference((5.7, 0.2, -1.0)), env.reference((5.7, 0.2, 1.0))
    mc = np.array([1, -1, -1, -1, 1])
    my = np.array([1, -1, 1, -1, 1, -1, 1, -1])
    assert np.allclose(left.c_ref, mc * right.c_ref)
    assert np.allclose(left.state_at(0.1), my * right.state_at(0.1))
    # Mirrored gain: the left law on mirrored inputs gives the mirrored corrections.
    xi = np.linspace(-1.0, 1.0, STATES + CHANNELS)
    m_xi = np.concatenate([my, mc])
    assert np.allclose(left.gain @ (m_xi * xi), mc * (right.gain @ xi))


def test_the_sweep_feedforward_is_mirrored_and_kept_in_the_file(tmp_path):
    env = make()
    ff = np.zeros(env.feedforward.shape)
    ff[..., :, 0] = np.array([0.1, 0.0, 0.0, 0.0, 0.2])       # per m/s^2 of airspeed
    ff[..., :, 2] = np.array([0.3, 0.4, -0.5, 0.6, 0.7])      # per rad/s^2 of |r_ned|
    env.feedforward = ff
    right, left = env.reference((5.7, 0.2, -1.0)), env.reference((5.7, 0.2, 1.0))
    mc = np.array([1, -1, -1, -1, 1])
    # A sweep toward more right turn (ENU rate negative) and its mirror image.
    rate = np.array([0.5, 0.0, -0.8])
    assert np.allclose(right.feedforward @ rate, 0.5 * ff[0, 0, 0, :, 0] + 0.8 * ff[0, 0, 0, :, 2])
    assert np.allclose(left.feedforward @ (rate * [1, 1, -1]), mc * (right.feedforward @ rate))
    env.save(tmp_path / 'e.npz')
    assert np.array_equal(Envelope.load(tmp_path / 'e.npz').feedforward, ff)
    # A table without it (an older file): no feedforward.
    assert not np.any(make().reference((5.7, 0.2, 1.0)).feedforward)


def test_the_jerk_limited_reference_filter_arrives_at_rest_within_its_limits():
    dt, accel, jerk = 0.11, math.radians(80.0), math.radians(300.0)
    goal = math.radians(-85.0)
    x, v, xs, vs = np.array([math.radians(85.0)]), np.zeros(1), [], []
    for _ in range(60):
        x, v = filter_step(x, v, [goal], [accel], [jerk], dt)
        xs.append(x[0])
        vs.append(v[0])
    xs, vs = np.array(xs), np.array(vs)
    assert xs[-1] == goal and vs[-1] == 0.0
    assert np.all(np.abs(vs) <= accel + 1e-12)
    # The rate changes by at most jerk * dt per step, except the final stop, which comes
    # from at most two steps' worth of it.
    arrive = int(np.argmax(xs == goal))
    assert np.all(np.abs(np.diff(vs[:arrive])) <= jerk * dt + 1e-12)
    assert abs(vs[arrive - 1]) <= 2.0 * jerk * dt + 1e-12
    assert np.all(np.diff(xs) <= 1e-15)                       # monotone, no overshoot
    assert arrive * dt < 170.0 / 80.0 + 80.0 / 300.0 + 2 * dt  # near the time-optimal sweep
    # Without a jerk limit: the ramp (the rate set at once).
    x, v = filter_step([0.0], [0.0], [1.0], [0.5], [0.0], dt)
    assert x[0] == pytest.approx(0.5 * dt) and v[0] == pytest.approx(0.5)


def test_clamp_contains_and_bounds():
    valid = np.ones((V.size, H.size, R.size), bool)
    valid[2, 2, 2] = False             # no orbit at the fast, climbing, 90 deg/s corner
    env = make(valid)
    assert env.contains((5.2, 0.2, math.radians(80)))
    assert not env.contains((5.8, 0.3, math.radians(80)))     # in the corner's cell
    assert not env.contains((6.5, 0.0, 0.0))
    s, moved = env.clamp((6.5, 0.0, math.radians(-20)))
    assert moved and s[0] == pytest.approx(6.0) and s[2] == pytest.approx(math.radians(-20))
    s, moved = env.clamp((5.2, 0.1, 0.4))
    assert not moved and np.allclose(s, (5.2, 0.1, 0.4))
    box = env.box()
    # The box is held in every combination (checked on a grid of points inside it).
    for v in np.linspace(*box['airspeed_m_s'], 5):
        for h in np.linspace(*box['climb_rate_m_s'], 5):
            for r in np.linspace(*box['turn_rate_rad_s'], 5):
                assert env.contains((v, h, r))


def test_envelope_file_round_trip(tmp_path):
    env = make()
    env.save(tmp_path / 'e.npz')
    back = Envelope.load(tmp_path / 'e.npz')
    a, b = env.reference((5.3, 0.1, 0.7)), back.reference((5.3, 0.1, 0.7))
    assert np.array_equal(a.gain, b.gain) and back.design == env.design
    with pytest.raises(ValueError, match='regenerate'):
        Envelope.load(tmp_path / 'missing.npz')


def _state(t, speed=5.5, climb=0.0, yaw=0.0):
    return VehicleState(t, np.array([0.0, 0.0, -climb * t]), np.array([speed, 0.0, 0.0]),
                        np.array([0.0, 0.0, yaw]), np.zeros(3))


def test_the_reference_filter_limits_the_setpoint_rate_and_integrates_only_once_arrived():
    env = make()
    s = ControllerSettings(setpoint_control=True, setpoint_airspeed=5.5, frequency_hz=1 / 0.11,
                           setpoint_climb_rate=0.0, setpoint_turn_rate=math.radians(80.0),
                           setpoint_turn_accel=math.radians(100.0))
    tr = SetpointTracker(env)
    last = np.zeros(CHANNELS)
    beat = 0.11
    refs = []
    for k in range(-11, 0):            # a beat of straight flight before: where it starts
        tr.tick(_state(0.01 * k))
    for n in range(40):
        t = n * beat
        for k in range(11):
            tr.tick(_state(t - beat + 0.01 * (k + 1)))
        last = tr.section(_state(t), s, 0.0, last)
        refs.append(tr.s_ref.copy())
    assert refs[0][2] == pytest.approx(0.0, abs=1e-12)     # from the measured straight flight
    refs = np.array(refs)
    steps = np.diff(refs[:, 2])
    assert np.all(steps <= math.radians(100.0) * beat + 1e-12)     # the rate limit
    assert refs[-1, 2] == pytest.approx(math.radians(80.0))        # arrived (0.8 s of ramp)
    # The vehicle here never turns: once the turn reference arrived, the integral grows
    # toward more turn (the error's sign), bounded; before, it stayed 0.
    arrive = int(np.argmax(np.abs(refs[:, 2] - math.radians(80.0)) < 1e-12))
    assert arrive > 5 and tr.integral[2] > 0.0
    assert tr.integral[2] <= s.setpoint_integral_limit * tr.range[2] + 1e-12


def test_setpoint_events_in_scenarios():
    sc = scenario_from_mapping({'duration_s': 20.0, 'timeline': [
        {'t': 2.0, 'setpoint': {'turn_rate_deg_s': -80.0, 'climb_rate_m_s': 0.2}},
        {'t': 8.0, 'setpoint': {'mode': 'gliding'}, 'set': {'bias_pitch_deg': -10.0}}]})
    s = sc.settings_at(5.0)
    assert s.setpoint_control and s.setpoint_turn_rate == pytest.approx(math.radians(-80))
    assert s.setpoint_climb_rate == pytest.approx(0.2)
    assert s.setpoint_airspeed == ControllerSettings().setpoint_airspeed   # not named: kept
    s = sc.settings_at(9.0)
    assert s.mode == 'gliding' and s.setpoint_turn_rate == pytest.approx(math.radians(-80))
    with pytest.raises(ValueError, match='unknown fields'):
        scenario_from_mapping({'duration_s': 5.0, 'timeline': [
            {'t': 1.0, 'setpoint': {'yaw_rate': 3.0}}]})
