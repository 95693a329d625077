"""The envelope table (interpolation, mirror, bounds) and the setpoint tracker's filter."""
import math

import numpy as np
import pytest

from cpg_controller.controller import ControllerSettings, VehicleState
from cpg_controller.envelope import CHANNELS, STATES, Envelope
from cpg_controller.scenario import scenario_from_mapping
from cpg_controller.tracking import SetpointTracker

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
    s = ControllerSettings(setpoint_control=True, setpoint_airspeed=5.5,
                           setpoint_climb_rate=0.0, setpoint_turn_rate=math.radians(80.0),
                           setpoint_turn_accel=math.radians(100.0))
    tr = SetpointTracker(env)
    last = np.zeros(CHANNELS)
    beat = 0.11
    refs = []
    for n in range(40):
        t = n * beat
        tr.tick(_state(t))
        last = tr.section(_state(t), s, 0.0, last)
        refs.append(tr.s_ref.copy())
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
