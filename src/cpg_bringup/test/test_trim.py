"""Trim (Fig. 7): level steady flight at a target speed, checked by a separate flight."""
import math
import time

import pytest

from cpg_bringup.trim import check_run, default_settings, trim_table


@pytest.fixture(scope='module')
def trims():
    t0 = time.monotonic()
    points = trim_table([6.0, 7.0], default_settings(), with_floquet=False, log=None)
    return points, time.monotonic() - t0


def test_trim_converges_to_level_flight_at_the_speed(trims):
    points, wall = trims
    assert wall < 30.0
    for p in points:
        assert p.converged, p.message
        assert abs(p.climb_residual_m_s) < 1e-5
        assert abs(p.speed_residual_m_s) < 1e-5
        assert p.orbit_residual < 1e-5
        assert math.isfinite(p.pitch_deg)


def test_trimmed_orbit_is_level_in_an_independent_flight(trims):
    """The main loop's own timing (10 ms control, 1 ms steps), not the solver's map."""
    base = default_settings()
    for p in trims[0]:
        c = check_run(p, base, beats=10)
        assert c['message'] == 'ok'
        assert abs(c['climb_m_s']) < 0.03, c
        assert c['speed_m_s'] == pytest.approx(p.speed_m_s, abs=0.05)


def test_faster_flight_needs_higher_frequency_and_lower_bias(trims):
    """Fig. 7's trend between 6 and 7 m/s."""
    p6, p7 = trims[0]
    assert p7.frequency_hz > p6.frequency_hz
    assert p7.delta0_deg < p6.delta0_deg
