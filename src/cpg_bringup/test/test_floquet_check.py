"""Floquet multipliers of the closed loop checked by a perturbed nonlinear flight."""
import math
import time

import numpy as np
import pytest

from cpg_bringup.studies.floquet_cli import TOLERANCE, analyse_orbit, orbit_for
from cpg_bringup.orbits.trim import default_settings, trim_settings


@pytest.fixture(scope='module')
def config_orbit():
    """The orbit of config/flight_controller.yaml as it stands (frequency, Delta_0)."""
    t0 = time.monotonic()
    b = default_settings()
    s = trim_settings(b, b.frequency_hz, math.degrees(b.delta0))
    o = orbit_for(s, None, None, log=None)
    return s, o, t0


def test_orbit_is_periodic_with_a_free_period(config_orbit):
    s, o, _ = config_orbit
    assert o.converged, o.message
    assert o.residual < 1e-8
    # The CPG's common period differs slightly from 1 / f (Eq. 19 moves the offsets).
    assert o.period_s * s.frequency_hz == pytest.approx(1.0, abs=1e-3)


def test_perturbation_decays_at_the_dominant_multiplier(config_orbit):
    s, o, t0 = config_orbit
    r = analyse_orbit(s, o.z, o.period_s, check_beats=10)
    mu = np.array([complex(*m) for m in r['multipliers']])
    # The trivial multiplier (phase shift along the orbit) is 1.
    assert abs(mu[r['trivial_index']] - 1.0) < 5e-3
    assert r['check_beats'] == 10
    assert abs(r['check_rate'] - r['mu_max']) <= TOLERANCE * r['mu_max'], r
    assert r['check_ok']
    # The decay is real decay at this orbit (a stable orbit), not a flat line.
    assert r['check_norms'][-1] < r['check_norms'][0]
    assert time.monotonic() - t0 < 60.0
