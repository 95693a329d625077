"""The main job's paper flight (config/ + config/scenarios/paper_flight.yaml), flown in
one process exactly as the main job builds it: the glide, the switch and the Eq. 19
climb of paper_flight_eq19.yaml, per-beat state feedback from 3.5 s, the banked turn and
its recovery as paths of constant-offset orbits (docs/beat_feedback.md). Checked against
Section III's figures: about 40 deg of bank at 80-110 deg/s in 15-20 s, back within
10 deg and 10 deg/s by 30 s, and the CPG synchronized within 0.2 deg while the offsets
vary."""
import math
import pathlib

import numpy as np
import pytest

from cpg_bringup.main_job import fly_in_process
from cpg_controller.scenario import load_scenario

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIG = ROOT / 'config'


@pytest.fixture(scope='module')
def log():
    scenario = load_scenario(CONFIG / 'scenarios' / 'paper_flight.yaml')
    flight, _wall = fly_in_process(scenario, CONFIG)
    return flight


def window(log, t0, t1):
    return (log.t >= t0) & (log.t <= t1)


def heading_rate_deg_s(log, t0, t1):
    w = window(log, t0, t1)
    yaw = np.unwrap(log.euler[w, 2])
    return math.degrees((yaw[-1] - yaw[0]) / (log.t[w][-1] - log.t[w][0]))


def test_flies_30_s_without_ground_contact_or_nan(log):
    assert log.termination == '' and log.t[-1] == pytest.approx(30.0)
    assert np.all(np.isfinite(log.position_ned)) and np.all(np.isfinite(log.euler))
    assert np.min(-log.position_ned[:, 2]) > 5.0


def test_glides_then_climbs_before_10_s(log):
    assert np.all(log.sigma[log.param_t < 1.5] == -1.0)
    alt = -log.position_ned[:, 2]
    w = window(log, 0.0, 10.0)
    assert alt[w][-1] - alt[0] > 2.0


def test_banked_turn_15_to_20_s(log):
    w = window(log, 15.0, 20.0)
    roll = np.degrees(log.euler[w, 0])
    assert 35.0 < roll.mean() < 50.0 and roll.min() > 30.0 and roll.max() < 50.0
    assert 80.0 < heading_rate_deg_s(log, 15.0, 20.0) < 110.0


def test_recovers_by_30_s(log):
    w = window(log, 29.0, 30.0)
    assert np.max(np.abs(np.degrees(log.euler[w, 0]))) < 10.0
    assert abs(heading_rate_deg_s(log, 29.0, 30.0)) < 10.0


def test_cpg_synchronized_while_the_offsets_vary(log):
    """Once the handover (3.5 - 4.05 s) has settled, the offsets move (the turn, the way
    back) and the largest synchronization error stays within the paper's 0.2 deg; with
    them held (5 - 10 s) it is far smaller; before, the glide's bias steps, the switch and
    Eq. 19's within-beat feedback leave larger ones."""
    late = log.cpg_t >= 4.5
    assert np.degrees(np.abs(log.sync_errors[late])).max() < 0.2
    moving = log.param_t >= 10.0
    assert np.ptp(np.degrees(log.asym_delta[moving])) > 2.0
    held = (log.cpg_t > 6.0) & (log.cpg_t < 10.0)
    assert np.degrees(np.abs(log.sync_errors[held])).max() < 0.02
    early = (log.cpg_t > 1.5) & (log.cpg_t < 3.5)
    assert np.degrees(np.abs(log.sync_errors[early])).max() > 5.0
