"""Trim (Fig. 7): level steady flight at a target speed, checked by a separate flight."""
import math
import time

import pytest

from cpg_bringup.orbits.trim import check_run, default_settings, trim_table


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


def test_fig7_trend_finds_the_run_where_both_trends_hold():
    from cpg_bringup.orbits.trim import TrimPoint, fig7_trend, trend_line

    def pt(v, f, d0, ok=True):
        return TrimPoint(speed_m_s=v, frequency_hz=f, delta0_deg=d0, converged=ok,
                         climb_residual_m_s=0.0, speed_residual_m_s=0.0, orbit_residual=0.0,
                         pitch_deg=0.0, u_m_s=v, w_m_s=0.0, iterations=1, wall_s=0.0,
                         message='')
    # the committed table's shape: a back side below 5.5 m/s
    table = [pt(4.0, 7.45, -173.3), pt(5.0, 7.34, -167.8), pt(5.5, 7.37, -167.7),
             pt(6.0, 7.44, -168.9), pt(7.0, 7.74, -174.4), pt(8.0, 8.24, -184.5),
             pt(9.0, 9.0, -200.0, ok=False)]
    assert fig7_trend(table) == (5.5, 8.0)
    assert 'hold from 5.5 to 8 m/s' in trend_line(table) and 'reverse' in trend_line(table)
    assert fig7_trend(table[:2]) is None
    assert fig7_trend([pt(4, 7.0, -160), pt(5, 7.1, -161), pt(6, 7.0, -162),
                       pt(7, 7.2, -163), pt(8, 7.3, -164)]) == (6, 8)
