"""Flight metrics on synthetic logs with known answers (a constant-rate climbing turn)."""
import math

import numpy as np
import pytest

from cpg_bringup.analysis import metrics
from cpg_bringup.analysis.synthetic import level_turn_bank_rad, synthetic_flight


@pytest.fixture(scope='module')
def turn():
    return synthetic_flight(duration_s=8.0, flap_hz=5.0, speed_m_s=5.0, turn_start_s=3.0,
                            roll_in_s=1.0, yaw_rate_rad_s=0.3, climb_rate_m_s=0.2)


def test_turn_rate_roll_and_climb(turn):
    # whole wingbeats (5 Hz) so the ripple averages out
    assert metrics.mean_yaw_rate(turn, 5.0, 7.0) == pytest.approx(0.3, abs=1e-6)
    assert metrics.mean_yaw_rate(turn, 0.0, 2.0) == pytest.approx(0.0, abs=1e-6)
    bank = level_turn_bank_rad(5.0, 0.3)
    assert metrics.mean_roll(turn, 5.0, 7.0) == pytest.approx(bank, abs=1e-3)
    st = metrics.roll_stats(turn, 5.0, 7.0)
    assert st['max_abs_roll_rad'] == pytest.approx(bank + 0.02, abs=1e-3)
    assert st['mean_roll_deg'] == pytest.approx(math.degrees(bank), abs=0.06)
    assert metrics.altitude_gain(turn, 1.0, 6.0) == pytest.approx(0.2 * 5.0, abs=1e-9)
    assert metrics.max_abs_body_aoa(turn, 1.0, 6.0) == pytest.approx(
        math.atan(math.tan(0.08)), abs=2e-4)


def test_yaw_rate_through_the_wrap(turn):
    # a long turn passes +-180 deg: the wrapped yaw jumps, the rate must not
    log = synthetic_flight(duration_s=14.0, turn_start_s=0.5, roll_in_s=0.5,
                           yaw_rate_rad_s=0.6, flap_hz=5.0)
    wrapped = log.euler.copy()
    wrapped[:, 2] = (wrapped[:, 2] + np.pi) % (2 * np.pi) - np.pi
    log.euler = wrapped
    assert np.abs(np.diff(wrapped[:, 2])).max() > 6  # it does wrap
    assert metrics.mean_yaw_rate(log, 2.0, 13.0) == pytest.approx(0.6, abs=1e-6)


def test_final_values_and_summary(turn):
    fin = metrics.final_values(turn, window_s=1.0)
    assert fin['final_yaw_rate_rad_s'] == pytest.approx(0.3, abs=1e-6)
    assert fin['final_yaw_rate_deg_s'] == pytest.approx(math.degrees(0.3), abs=1e-4)
    assert fin['final_mean_roll_rad'] == pytest.approx(level_turn_bank_rad(5.0, 0.3), abs=1e-3)
    s = metrics.summary(turn, windows={'turn': (5.0, 7.0)})
    assert s['nonfinite']['finite'] and not s['ground']['contact']
    assert s['turn']['mean_yaw_rate_deg_s'] == pytest.approx(math.degrees(0.3), abs=1e-4)
    assert s['turn']['altitude_gain_m'] == pytest.approx(0.4, abs=1e-9)
    import json
    json.dumps(s)


def test_nan_and_ground_detection(turn):
    import copy
    log = copy.deepcopy(turn)
    log.velocity_body[1000:, 0] = np.nan
    bad = metrics.nonfinite(log)
    assert not bad['finite'] and bad['fields'] == ['velocity_body']
    assert bad['t_first_s'] == pytest.approx(log.t[1000])
    assert 'final' not in metrics.summary(log)
    sink = synthetic_flight(duration_s=4.0, climb_rate_m_s=-0.5)
    g = metrics.ground_contact(sink, ground_altitude_m=-1.0)  # -0.5 t (+-1 cm) reaches -1 m at 2 s
    assert g['contact'] and g['t_contact_s'] == pytest.approx(2.0, abs=0.03)
    assert not metrics.ground_contact(sink, ground_altitude_m=-5.0)['contact']
    log.termination = 'ground contact at z = 0'
    assert metrics.ground_contact(log)['contact']


def test_empty_window_is_an_error(turn):
    with pytest.raises(ValueError, match='no body samples'):
        metrics.mean_roll(turn, 20.0, 21.0)
    with pytest.raises(ValueError, match='outside the log'):
        metrics.altitude_gain(turn, 0.0, 30.0)
