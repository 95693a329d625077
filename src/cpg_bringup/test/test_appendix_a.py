"""Appendix A model: analytic limits (no air: a projectile) and the period map."""
import math

import numpy as np
import pytest

from cpg_bringup.stability.appendix_a import AppendixAParams, period_map, rhs, simulate


def test_without_air_the_model_is_a_projectile():
    p = AppendixAParams(air_density=0.0)
    V0, gamma0, theta = 6.0, math.radians(20.0), math.radians(5.0)
    t, y = simulate(p, [V0, theta - gamma0, 0.0, theta], 0.5)
    vx, vz = V0 * math.cos(gamma0), V0 * math.sin(gamma0) - 9.81 * t   # upward z
    assert y[:, 0] == pytest.approx(np.hypot(vx, vz), rel=1e-6)
    gamma = theta - y[:, 1]
    assert gamma == pytest.approx(np.arctan2(vz, vx), abs=1e-6)
    assert y[:, 3] == pytest.approx(theta)         # no moment: the attitude holds


def test_symmetric_stroke_with_no_offset_gives_no_moment_from_the_arm_x():
    """With d_x = 0 and no lead-lag (B = 0, psi_0 = 0) the arm r_x vanishes, M = r_z X."""
    p = AppendixAParams(amp_lead_lag=0.0, bias_lead_lag=0.0, d_m=(0.0, 0.03, 0.0),
                        amp_flap=0.0)
    x = np.array([5.0, 0.05, 0.0, 0.05])
    # No flap, no lead-lag, no offset: arms are r (0, 1, 0): no pitching moment at all.
    assert rhs(0.123, x, p)[2] == pytest.approx(0.0, abs=1e-12)


def test_period_map_is_the_flow_over_one_wingbeat():
    p = AppendixAParams(frequency_hz=10.0)
    x0 = np.array([5.0, 0.0, 0.0, 0.0])
    t, y = simulate(p, x0, 0.1 + 1e-9, samples_per_beat=400)
    assert period_map(p)(x0) == pytest.approx(y[-1], rel=1e-5, abs=1e-6)
