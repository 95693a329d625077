"""The paper flight with the paper's per-tick laws only (config/ +
config/scenarios/paper_flight_eq19.yaml), flown in one process as the main job builds
it, meets the figures reached by the gain search (docs/gain_search.md): a glide, a
climb, a 40-deg banked turn at 58 deg/s, the recovery."""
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
    scenario = load_scenario(CONFIG / 'scenarios' / 'paper_flight_eq19.yaml')
    flight, _wall = fly_in_process(scenario, CONFIG)
    return flight


def window(log, t0, t1):
    return (log.t >= t0) & (log.t <= t1)


def heading_rate_deg_s(log, t0, t1):
    w = window(log, t0, t1)
    yaw = np.unwrap(log.euler[w, 2])
    return math.degrees((yaw[-1] - yaw[0]) / (log.t[w][-1] - log.t[w][0]))


def test_flies_30_s_without_ground_contact_or_nan(log):
    assert log.termination == ''
    assert log.t[-1] == pytest.approx(30.0)
    assert np.all(np.isfinite(log.position_ned)) and np.all(np.isfinite(log.euler))
    assert np.min(-log.position_ned[:, 2]) > 5.0


def test_glides_first_then_flaps(log):
    glide = log.param_t < 1.5
    assert np.all(log.sigma[glide] == -1.0)
    assert np.all(log.sigma[log.param_t > 2.1] == 1.0)
    w = window(log, 0.3, 1.5)                      # the held glide (after the CPG settles)
    pitch = np.degrees(log.euler[w, 1])
    assert pitch.min() > -30.0 and pitch.max() < 0.0
    assert np.max(np.abs(np.degrees(log.rates_body[w, 1]))) < 60.0
    # The transition: the body angle of attack stays below 90 deg.
    tr = window(log, 1.5, 4.0)
    aoa = np.degrees(np.arctan2(log.velocity_body[tr, 2], log.velocity_body[tr, 0]))
    assert aoa.max() < 80.0 and aoa.min() > -30.0


def test_climbs_before_the_turn(log):
    alt = -log.position_ned[:, 2]
    w = window(log, 0.0, 10.0)
    assert alt[w][-1] - alt[0] > 2.0
    late = window(log, 5.0, 10.0)
    assert alt[late][-1] - alt[late][0] > 5.0      # about 1.6 m/s of climb
    assert np.max(np.abs(np.degrees(log.euler[w, 0]))) < 1.0


def test_banked_turn_15_to_20_s(log):
    w = window(log, 15.0, 20.0)
    roll = np.degrees(log.euler[w, 0])
    assert 35.0 < roll.mean() < 45.0
    assert roll.min() > 30.0 and roll.max() < 50.0
    rate = heading_rate_deg_s(log, 15.0, 20.0)
    assert 45.0 < rate < 65.0


def test_recovers_by_30_s(log):
    w = window(log, 29.0, 30.0)
    assert np.max(np.abs(np.degrees(log.euler[w, 0]))) < 10.0
    assert abs(heading_rate_deg_s(log, 29.0, 30.0)) < 10.0
