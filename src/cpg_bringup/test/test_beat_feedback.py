"""Per-beat state feedback (docs/beat_feedback.md): the LQR design on the wingbeat map
stabilizes an orbit that is unstable with constant offsets, and the committed scenario
(config/scenarios/beat_feedback_straight.yaml) flies with the CPG synchronized within
0.2 deg while its offsets vary, where Eq. 19's per-tick feedback leaves 15-43 deg."""
import math
import pathlib

import numpy as np
import pytest

from cpg_bringup.gains import beat_lqr
from cpg_bringup.loop_config import fly_in_process
from cpg_controller.scenario import load_scenario

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = ROOT / 'config'
HANDOVER_DONE_S = 4.0      # the per-tick laws are ramped out at 2-2.55 s


@pytest.fixture(scope='module')
def design():
    return beat_lqr.design(beat_lqr.start_settings(), log=lambda m: None)


@pytest.fixture(scope='module')
def calibrated():
    """The design the straight scenario carries: calibrated on its own flight at 2 s."""
    d, _phase, _shift = beat_lqr.calibrated_design(
        beat_lqr.start_settings(), CONFIG / 'scenarios' / 'beat_feedback_straight.yaml', 2.0,
        log=lambda m: None)
    return d


@pytest.fixture(scope='module')
def log():
    scenario = load_scenario(CONFIG / 'scenarios' / 'beat_feedback_straight.yaml')
    flight, _wall = fly_in_process(scenario, CONFIG)
    return flight


def test_design_stabilizes_the_constant_offset_orbit(design):
    # Open loop: the longitudinal divergence (|mu| ~2.5 per beat) and the lateral one.
    assert design.open_loop[0] > 2.0 and design.open_loop[1] > 1.05
    # Closed loop with the body-only gain: only the CPG's phase multiplier (1) is left
    # on the unit circle.
    phase = np.argmin(np.abs(design.closed_body - 1.0))
    assert abs(design.closed_body[phase] - 1.0) < 1e-3
    assert np.max(np.delete(design.closed_body, phase)) < 0.9
    k = np.asarray(design.settings.beat_gain).reshape(4, 12)
    # Left-right symmetry: the longitudinal correction sees no lateral state and back.
    assert np.all(k[0, [1, 3, 5, 7]] == 0.0) and np.all(k[1:, [0, 2, 4, 6]] == 0.0)


def test_committed_gains_are_the_designs(calibrated):
    """The scenario's gains are what `python -m cpg_bringup.gains.beat_lqr --calibrate
    config/scenarios/beat_feedback_straight.yaml 2.0` prints."""
    design = calibrated
    scenario = load_scenario(CONFIG / 'scenarios' / 'beat_feedback_straight.yaml')
    s = scenario.settings_at(0.0)
    # To 1e-4: the design differentiates a flown map numerically, and a fresh clone on
    # another machine's BLAS gave one entry 1.7e-6 (relative) apart.
    np.testing.assert_allclose(s.beat_gain, design.settings.beat_gain, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(s.beat_state_ref, design.settings.beat_state_ref, rtol=1e-4,
                               atol=1e-7)
    assert s.beat_section_phase == pytest.approx(design.settings.beat_section_phase, abs=1e-6)
    after = scenario.settings_at(3.0)
    assert after.delta0 == pytest.approx(design.settings.delta0, abs=1e-7)


def test_flies_and_recovers_from_both_pushes(log):
    assert log.termination == '' and log.t[-1] == pytest.approx(20.0)
    assert np.all(np.isfinite(log.euler))
    roll = np.degrees(log.euler[:, 0])
    push = (log.t > 14.0) & (log.t < 17.0)
    assert np.max(np.abs(roll[push])) > 2.0              # the lateral push does act
    assert np.max(np.abs(roll[log.t > 19.0])) < 0.1      # and is taken out again
    assert np.min(-log.position_ned[:, 2]) > 90.0


def test_synchronized_within_0_2_deg_while_the_offsets_vary(log):
    after = log.cpg_t >= HANDOVER_DONE_S
    e = np.degrees(np.abs(log.sync_errors[after]))
    assert e.max() < 0.2
    # ... and the offsets do vary: Delta_32 (the longitudinal correction) and the
    # pitch-phase asymmetry (the lateral one) move by more than 0.3 deg after it.
    late = log.param_t >= HANDOVER_DONE_S
    assert np.ptp(np.degrees(log.delta32[late])) > 0.3
    assert np.ptp(np.degrees(log.asym_delta[late])) > 0.3
    # With the offsets held (the steady stretch before the first push) the errors are
    # orders of magnitude smaller than while they move.
    held = (log.cpg_t > 6.0) & (log.cpg_t < 8.0)
    assert np.degrees(np.abs(log.sync_errors[held])).max() < 0.01


def test_eq19_in_the_same_flight_leaves_large_errors(log):
    """The contrast: before the handover, Eq. 19 moves the offsets within every beat."""
    before = (log.cpg_t > 1.0) & (log.cpg_t < 2.0)
    assert np.degrees(np.abs(log.sync_errors[before])).max() > 5.0
    beat = (log.param_t > 1.0) & (log.param_t < 1.11)
    assert np.ptp(np.degrees(log.delta32[beat])) > 20.0


def test_figure_reports_the_largest_error_after_the_handover(log, tmp_path):
    worst = beat_lqr.flight_figure(log, tmp_path / 'beat.png', handover_s=HANDOVER_DONE_S)
    after = log.cpg_t >= HANDOVER_DONE_S
    assert worst == pytest.approx(np.degrees(np.abs(log.sync_errors[after])).max())
    assert (tmp_path / 'beat.png').stat().st_size > 10_000


def test_a_banked_constant_offset_orbit_and_its_gain(design):
    """The turn tools (not yet flown, docs/beat_feedback.md): a banked orbit with the roll
    and heading rate asked for, held by constant corrections, stabilized by its LQR."""
    path = beat_lqr.turn_path(design, math.radians(8.0), math.radians(18.0), steps=1,
                              log=lambda m: None)
    wp = path[0]
    assert wp.residual < 2e-3
    assert math.degrees(wp.z_star[3]) == pytest.approx(8.0, abs=0.05)
    # The yaw comes from the wings' Delta_32 difference (beyond Eq. 18) and the roll from
    # the Eq. 20 asymmetry, both of the turn's sign.
    assert wp.c_star[3] > math.radians(1.0) and wp.c_star[1] > math.radians(0.5)
    phase = np.argmin(np.abs(wp.closed_body - 1.0))
    assert np.max(np.delete(wp.closed_body, phase)) < 0.9


def test_calibration_finds_the_flights_tick_phase():
    """beat_lqr.calibrate: the control ticks of a flight fall 2 pi / 11 apart in the flap's
    phase (11 ticks per beat), and the phase it returns is the one of them nearest the
    orbit's own section."""
    scenario = CONFIG / 'scenarios' / 'beat_feedback_straight.yaml'
    ticks, err = beat_lqr.flight_phases(scenario, 6.0)
    steps = np.diff(np.unwrap(ticks))
    np.testing.assert_allclose(steps, 2 * math.pi / 11, atol=math.radians(0.5))
    natural = math.radians(-10.55)
    phase, err2 = beat_lqr.calibrate(scenario, 6.0, natural)
    assert err2 == err and abs(phase - natural) <= math.pi / 11 + 1e-9
    assert np.min(np.abs((ticks - phase + math.pi) % (2 * math.pi) - math.pi)) < 1e-12


def test_the_banked_turn_scenario_turns_and_comes_back():
    """config/scenarios/beat_feedback_turn.yaml: 40 deg of bank on per-beat feedback,
    synchronized, and back to straight flight."""
    scenario = load_scenario(CONFIG / 'scenarios' / 'beat_feedback_turn.yaml')
    flight, _ = fly_in_process(scenario, CONFIG)
    assert flight.termination == ''
    held = (flight.t >= 10.0) & (flight.t <= 14.0)
    roll = np.degrees(flight.euler[held, 0])
    assert 35.0 < roll.mean() < 50.0
    yaw = np.unwrap(flight.euler[held, 2])
    assert math.degrees((yaw[-1] - yaw[0]) / 4.0) > 80.0
    after = flight.cpg_t >= HANDOVER_DONE_S
    assert np.degrees(np.abs(flight.sync_errors[after])).max() < 0.3
    assert abs(np.degrees(flight.euler[-1, 0])) < 1.0
