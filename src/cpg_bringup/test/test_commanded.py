"""Commanded flight in one process: the envelope design on one point, and random setpoint
sequences flown and judged (the small version of `python -m cpg_bringup.commanded`)."""
import math

import numpy as np
import pytest

from cpg_bringup import commanded as C
from cpg_bringup.gains import envelope as E
from cpg_controller.controller import ControllerSettings
from cpg_controller.envelope import load_default


@pytest.fixture(scope='module')
def design_map():
    return E.EnvelopeMap(E.design_settings())


def test_an_envelope_orbit_has_its_averages_its_phase_and_a_stabilizing_gain(design_map):
    """One grid point designed from the committed table's neighbour: the orbit's beat
    averages are the setpoint, its section is at the flap phase 0, and the output-feedback
    gain stabilizes the section map; the committed table's interpolation at that point
    agrees with it."""
    from cpg_bringup.closed_loop import command_path
    env = load_default()
    F = design_map
    target = (5.75, 0.25, math.radians(45.0))         # between grid points
    with command_path(env.meta.get('command_path', 'joint_state')):
        ref = env.reference((target[0], target[1], -target[2]))    # ENU: a right turn
        # Start from the table's interpolated orbit: its state at the section.
        z0 = np.zeros(F.size)
        z0[:8] = ref.state_at(0.0)
        cpg = F.map.initial_guess(5.75)[8:]
        z0[8:] = cpg
        x, res = E.solve_orbit(F, np.concatenate([z0, ref.c_ref]), target, iters=25)
        assert res < 1e-5
        F(x[:F.size], x[F.size:], x[F.size:])
        assert np.allclose(F.averages, target, atol=1e-5)
        assert abs(E.flap_phase(x[:F.size])) < 1e-5
        Aa, Ba = E.linear_section_model(F, x[:F.size], x[F.size:])
        K, mu = E.output_feedback_lqr(Aa, Ba, F.size, K0=ref.gain)
    assert mu < 0.95
    # The table's interpolated references at the point are close to its own orbit.
    assert np.max(np.abs(np.degrees(ref.c_ref - x[F.size:]))) < 1.0
    assert np.max(np.abs(ref.state_at(0.0)[:3] - x[:3])) < 0.05


def test_the_mirror_image_of_a_right_turn_orbit_is_a_left_turn_orbit(design_map):
    """The table stores right turns only: the mirrored state and corrections of a right
    turn are a fixed point of the map too, turning left at the same rate."""
    from cpg_bringup.closed_loop import command_path
    env = load_default()
    F = design_map
    with command_path(env.meta.get('command_path', 'joint_state')):
        ref = env.reference((6.0, 0.0, -math.radians(60.0)))
        z0 = np.zeros(F.size)
        z0[:8] = ref.state_at(0.0)
        z0[8:] = F.map.initial_guess(6.0)[8:]
        target = (6.0, 0.0, math.radians(60.0))
        x, res = E.solve_orbit(F, np.concatenate([z0, ref.c_ref]), target, iters=25)
        assert res < 1e-5
        n = F.size
        # The mirror: body lateral states and lateral corrections negated, the CPG's two
        # wings swapped (right_* <-> left_*).
        names = F.map.loop.cpg.joint_names
        swap = [names.index(j.replace('right', 'LEFT').replace('left', 'right').replace(
            'LEFT', 'left')) for j in names]
        zm = x[:n].copy()
        zm[[1, 3, 5, 7]] *= -1.0
        zm[8:] = x[8:n].reshape(-1, 2)[swap].ravel()
        cm = x[n:] * np.array([1, -1, -1, -1, 1])
        z1 = F(zm, cm, cm)
        assert np.max(np.abs(z1 - zm)) < 1e-4
        assert F.averages[2] == pytest.approx(-target[2], abs=1e-4)


def _flown(steps):
    data = C.sequence_scenario(steps)
    loop, log = C.fly_in_process(data)
    return C.judge_log(log, steps, handover_s=3.0), log


def test_setpoint_steps_left_and_right_are_flown_and_held():
    """A left turn, straight across to a right turn with a climb, and back to straight:
    flown with no tumble, the CPG synchronized, and every step held to the tracking
    tolerances once settled (settling within the time the reference filter needs)."""
    steps = [C.Step(8.0, 'flapping', 5.8, 0.0, 45.0), C.Step(14.0, 'flapping', 5.6, 0.3, -45.0),
             C.Step(21.0, 'flapping', 5.9, 0.0, 0.0), C.Step(26.0, 'end', 0, 0, 0)]
    res, log = _flown(steps)
    assert log.termination == ''
    assert res['roll_ok'] and res['roll_max_deg'] < 40.0
    assert res['sync_max_deg'] < 0.2
    for s in res['steps']:
        # 90 deg/s of turn-rate change: a sweep of 1.4 s (80 deg/s^2, jerk-limited), plus the
        # loop's settling.
        assert s['settle_s'] is not None and s['settle_s'] < 5.5, s
        assert s['climb_error'] <= C.CLIMB_TOL and s['speed_error'] <= C.SPEED_TOL
    # Left turn: ENU heading rate positive, roll negative (NED: left wing down).
    ta, _, rate, _ = C.beat_averages(log.t, log.position_ned, log.velocity_body, log.euler)
    left = (ta > 12.0) & (ta < 14.0)
    right = (ta > 19.0) & (ta < 21.0)
    assert math.degrees(rate[left].mean()) == pytest.approx(45.0, abs=4.5)
    assert math.degrees(rate[right].mean()) == pytest.approx(-45.0, abs=4.5)
    assert np.degrees(log.euler[log.window(12.0, 14.0), 0]).mean() < -10.0
    assert np.degrees(log.euler[log.window(19.0, 21.0), 0]).mean() > 10.0


def test_random_sequences_inside_the_minimum_envelope_never_depart():
    """Two seeded random sequences (the command's generator): no tumble, |roll| <= 75 deg,
    the CPG synchronized; the fraction of steps settled within 3 s is reported."""
    rng = np.random.default_rng(7)
    for i in range(2):
        seq = C.random_sequence(rng, C.MIN_BOX, steps=4, glide=False)
        res, log = _flown(seq)
        print(f'sequence {i}:', [(s['label'], s['settle_s']) for s in res['steps']])
        assert log.termination == '' and res['roll_ok'] and res['sync_max_deg'] < 0.2
        # Every step the reference filter can sweep with time to spare is settled and held
        # (the sweep: at the largest rate, plus the jerk-limited start and stop).
        settings = ControllerSettings()
        accel = math.degrees(settings.setpoint_turn_accel)
        ramp = (settings.setpoint_turn_accel / settings.setpoint_turn_jerk
                if settings.setpoint_turn_jerk > 0.0 else 0.0)
        prev = 0.0
        for s, a, b in zip(res['steps'], seq[:-1], seq[1:]):
            sweep = abs(a.turn_rate_deg_s - prev) / accel + ramp
            if sweep + 1.5 < b.t - a.t:
                assert s['settle_s'] is not None and s['settle_s'] <= sweep + 1.5, s
            prev = a.turn_rate_deg_s
