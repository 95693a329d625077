"""Shooting and Floquet multipliers on systems whose answers are known in closed form."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cpg_bringup.orbits.floquet import find_periodic_orbit, floquet, perturbation_decay

T = 2.0 * math.pi


def forced_oscillator_map(c=0.4, k=2.0):
    """x'' + c x' + k x = cos t: the period map over 2 pi; M = exp(A T) exactly."""
    def P(x):
        sol = solve_ivp(lambda t, y: [y[1], -k * y[0] - c * y[1] + math.cos(t)], (0.0, T), x,
                        rtol=1e-11, atol=1e-12)
        return sol.y[:, -1]
    return P


def test_linear_forced_oscillator_orbit_and_multipliers():
    c, k = 0.4, 2.0
    P = forced_oscillator_map(c, k)
    orbit = find_periodic_orbit(P, np.array([1.0, -1.0]), eps=1e-5, tol=1e-9)
    assert orbit.converged
    # Steady response to cos t: amplitude/phase of 1/(k - 1 + i c).
    H = 1.0 / complex(k - 1.0, c)
    assert orbit.x[0] == pytest.approx(H.real, abs=1e-7)
    assert orbit.x[1] == pytest.approx(-H.imag, abs=1e-7)
    res = floquet(P, orbit.x, eps=1e-4)
    lam = np.roots([1.0, c, k])
    expected = np.sort(np.abs(np.exp(lam * T)))
    assert np.sort(np.abs(res.multipliers)) == pytest.approx(expected, rel=1e-5)


def test_autonomous_limit_cycle_has_a_unit_multiplier():
    """Hopf normal form: r' = r (1 - r^2), theta' = 1; multipliers 1 and exp(-2 * 2 pi)."""
    def P(x):
        sol = solve_ivp(lambda t, y: [y[0] * (1 - y[0] ** 2 - y[1] ** 2) - y[1],
                                      y[1] * (1 - y[0] ** 2 - y[1] ** 2) + y[0]],
                        (0.0, T), x, rtol=1e-11, atol=1e-12)
        return sol.y[:, -1]
    orbit = find_periodic_orbit(P, np.array([1.3, 0.2]), eps=1e-6, tol=1e-8)
    assert orbit.converged
    assert np.hypot(*orbit.x) == pytest.approx(1.0, abs=1e-7)
    res = floquet(P, orbit.x, eps=1e-5)
    assert np.abs(res.multipliers[0]) == pytest.approx(1.0, abs=1e-5)
    assert np.abs(res.multipliers[1]) == pytest.approx(math.exp(-2.0 * T), abs=1e-5)
    assert res.radius_excluding_trivial() == pytest.approx(math.exp(-2.0 * T), abs=1e-5)


def test_perturbation_decays_at_the_dominant_multiplier():
    P = forced_oscillator_map(0.3, 1.5)
    orbit = find_periodic_orbit(P, np.zeros(2), eps=1e-5)
    res = floquet(P, orbit.x, eps=1e-4)
    decay = perturbation_decay(P, orbit.x, res.vectors[:, 0], 1e-3, 4)
    rate = (decay[-1] / decay[0]) ** (1 / 4)
    assert rate == pytest.approx(res.spectral_radius, rel=0.1)
