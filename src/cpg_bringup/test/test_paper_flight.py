"""The paper's 30-s flight (Section III), flown in one process exactly as the main job
builds it, in its two versions:

* `paper_flight.yaml`, the main job's: the glide, the switch and the Eq. 19 climb, then
  per-beat state feedback from 6 s, the banked turn and its recovery as paths of
  constant-offset orbits (docs/beat_feedback.md), on a CPG that ramps its pattern with the
  oscillators along (synchronized_ramp_s). Checked against Section III's figures: about
  40 deg of bank at 80-110 deg/s in 15-20 s, back within 10 deg and 10 deg/s by 30 s, and
  the CPG synchronized (within the paper's 0.2 deg; here to round-off) while the offsets
  vary;
* `paper_flight_eq19.yaml`, the paper's per-tick laws throughout: the figures the gain
  search reached (docs/gain_search.md), a 40-deg turn at 58 deg/s.
"""
import functools
import math
import pathlib

import numpy as np
import pytest
import yaml

from cpg_bringup.analysis.metrics import mean_yaw_rate
from cpg_bringup.loop_config import fly_in_process
from cpg_controller.scenario import load_scenario, scenario_from_mapping

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
BOTH = ('paper_flight', 'paper_flight_eq19')


@functools.lru_cache(maxsize=None)
def flown(name):
    return fly_in_process(load_scenario(CONFIG / 'scenarios' / f'{name}.yaml'), CONFIG)[0]


def heading_rate_deg_s(log, t0, t1):
    return math.degrees(mean_yaw_rate(log, t0, t1))


# -- both flights ------------------------------------------------------------------------
@pytest.mark.parametrize('name', BOTH)
def test_flies_30_s_without_ground_contact_or_nan(name):
    log = flown(name)
    assert log.termination == '' and log.t[-1] == pytest.approx(30.0)
    assert np.all(np.isfinite(log.position_ned)) and np.all(np.isfinite(log.euler))
    assert np.min(-log.position_ned[:, 2]) > 5.0


@pytest.mark.parametrize('name', BOTH)
def test_glides_first_then_flaps(name):
    log = flown(name)
    assert np.all(log.sigma[log.param_t < 1.5] == -1.0)
    assert np.all(log.sigma[log.param_t > 2.1] == 1.0)
    w = log.window(0.3, 1.5)                       # the held glide (after the CPG settles)
    pitch = np.degrees(log.euler[w, 1])
    assert pitch.min() > -30.0 and pitch.max() < 0.0
    assert np.max(np.abs(np.degrees(log.rates_body[w, 1]))) < 60.0
    # The transition: the body angle of attack stays below 90 deg.
    tr = log.window(1.5, 4.0)
    aoa = np.degrees(np.arctan2(log.velocity_body[tr, 2], log.velocity_body[tr, 0]))
    assert aoa.max() < 80.0 and aoa.min() > -30.0


@pytest.mark.parametrize('name', BOTH)
def test_climbs_before_the_turn(name):
    log = flown(name)
    alt = log.altitude
    w = log.window(0.0, 10.0)
    assert alt[w][-1] - alt[0] > 2.0
    late = log.window(5.0, 10.0)
    assert alt[late][-1] - alt[late][0] > 5.0      # about 1.6 m/s of climb
    assert np.max(np.abs(np.degrees(log.euler[w, 0]))) < 1.0


@pytest.mark.parametrize('name', BOTH)
def test_recovers_by_30_s(name):
    log = flown(name)
    assert np.max(np.abs(np.degrees(log.euler[log.window(29.0, 30.0), 0]))) < 10.0
    assert abs(heading_rate_deg_s(log, 29.0, 30.0)) < 10.0


# -- the main job's flight ----------------------------------------------------------------
def test_banked_turn_15_to_20_s():
    log = flown('paper_flight')
    roll = np.degrees(log.euler[log.window(15.0, 20.0), 0])
    assert 35.0 < roll.mean() < 50.0 and roll.min() > 30.0 and roll.max() < 50.0
    assert 80.0 < heading_rate_deg_s(log, 15.0, 20.0) < 110.0
    # Also about the body's yaw axis (the other reading of "yaw rate").
    r = np.degrees(log.rates_body[log.window(15.0, 20.0), 2]).mean()
    assert 80.0 < r < 110.0


def test_cpg_synchronized_while_the_offsets_vary():
    """The main flight's CPG ramps every pattern change over a control period with its
    oscillators turned and scaled along (synchronized_ramp_s, docs/cpg_network.md): the
    largest synchronization error of the whole flight is at round-off, while Eq. 19 swings
    Delta_32 by tens of degrees within each beat (3-6 s) and the turn moves the offsets.
    The same laws through the paper's Eq. (2) (the Eq. 19 flight) lag by degrees."""
    log = flown('paper_flight')
    assert log.param_t[-1] > 29.9
    assert np.degrees(np.abs(log.sync_errors)).max() < 1e-9
    climb = (log.param_t > 3.0) & (log.param_t < 6.0)
    assert np.ptp(np.degrees(np.unwrap(log.delta32[climb]))) > 20.0
    assert np.ptp(np.degrees(log.asym_delta[log.param_t >= 10.0])) > 2.0
    paper = flown('paper_flight_eq19')
    early = (paper.cpg_t > 1.5) & (paper.cpg_t < 6.0)
    assert np.degrees(np.abs(paper.sync_errors[early])).max() > 5.0


@pytest.mark.parametrize('du, dpitch_deg', [(-0.2, 0.0), (0.0, 2.0)])
def test_a_different_start_flies_the_same_turn(du, dpitch_deg):
    """Not calibrated to its own start: 0.2 m/s slower, or 2 deg more pitched, the flight
    still turns at 30-50 deg, recovers, and its CPG stays synchronized (the controller's
    phase estimate does not depend on the glide's history, docs/beat_feedback.md)."""
    data = yaml.safe_load((CONFIG / 'scenarios' / 'paper_flight.yaml').read_text())
    ini = data['initial_state']
    v = np.array(ini['velocity_body_m_s'], float)
    ini['velocity_body_m_s'] = (v * (1.0 + du / np.linalg.norm(v))).tolist()
    ini['euler_deg'][1] += dpitch_deg
    log = fly_in_process(scenario_from_mapping(data, 'perturbed'), CONFIG)[0]
    assert log.termination == '' and log.t[-1] == pytest.approx(30.0)
    roll = np.degrees(log.euler[log.window(15.0, 20.0), 0])
    assert 30.0 < roll.mean() < 50.0
    assert 80.0 < heading_rate_deg_s(log, 15.0, 20.0) < 110.0
    assert np.max(np.abs(np.degrees(log.euler[log.window(29.0, 30.0), 0]))) < 10.0
    assert np.degrees(np.abs(log.sync_errors)).max() < 1e-9


# -- the paper's per-tick laws throughout ---------------------------------------------------
def test_eq19_banked_turn_15_to_20_s():
    log = flown('paper_flight_eq19')
    roll = np.degrees(log.euler[log.window(15.0, 20.0), 0])
    assert 35.0 < roll.mean() < 45.0 and roll.min() > 30.0 and roll.max() < 50.0
    assert 45.0 < heading_rate_deg_s(log, 15.0, 20.0) < 65.0
