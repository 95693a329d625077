"""The one damped Newton solver (cpg_bringup.orbits.newton) on problems with known answers."""
import math

import numpy as np
import pytest

from cpg_bringup.orbits.newton import damped_newton, fd_jacobian


def test_square_system_by_differences_and_by_a_given_jacobian():
    def F(x):
        return np.array([x[0] ** 2 + x[1] ** 2 - 4.0, x[0] - x[1]])

    r = damped_newton(F, np.array([1.0, 0.5]), 1e-7, tol=1e-12)
    assert r.converged and r.reason == 'converged'
    np.testing.assert_allclose(r.x, [math.sqrt(2.0)] * 2, atol=1e-10)
    assert r.residual == pytest.approx(np.max(np.abs(F(r.x))))

    def J(x, _f):
        return np.array([[2 * x[0], 2 * x[1]], [1.0, -1.0]])
    g = damped_newton(F, np.array([1.0, 0.5]), jacobian=J, tol=1e-12)
    assert g.converged and g.iterations <= r.iterations
    np.testing.assert_allclose(g.x, r.x, atol=1e-10)


def test_more_equations_than_unknowns_and_a_singular_direction():
    # x0 + x1 = 2 twice (a rank-one Jacobian): the minimum-norm step lands on (1, 1).
    r = damped_newton(lambda x: np.array([x[0] + x[1] - 2.0] * 3), np.zeros(2), 1e-6)
    assert r.converged and r.iterations == 1
    np.testing.assert_allclose(r.x, [1.0, 1.0], atol=1e-8)


def test_fd_jacobian_is_forward_differences_per_unknown():
    J = fd_jacobian(lambda x: np.array([x[0] * x[1], x[1]]), np.array([2.0, 3.0]),
                    np.array([6.0, 3.0]), [1e-3, 1e-2])
    np.testing.assert_allclose(J, [[3.0, 2.0], [0.0, 1.0]], atol=1e-12)


def test_a_trial_that_leaves_the_finite_values_is_backtracked():
    # F is NaN beyond x = 1.5: the full step from 1 (to 2, with the slope 1 given) is
    # halved to 1.5, which lowers |F|.
    def F(x):
        return np.array([np.nan if x[0] > 1.5 else x[0] ** 2 - 2.0])
    seen = []
    r = damped_newton(F, np.array([1.0]), 1e-8, tol=1e-12, max_iter=1,
                      jacobian=lambda x, f: np.array([[1.0]]),
                      callback=lambda k, x, res, lam: seen.append((k, x[0], lam)))
    assert r.reason == 'max_iter' and r.iterations == 1
    assert seen == [(1, 1.5, 0.5)]


def test_no_descent_stops_or_takes_the_last_trial():
    def F(x):              # |F| has its minimum 1 at 0: no root
        return np.array([1.0 + x[0] ** 2])

    x0 = np.array([1e-9])
    stop = damped_newton(F, x0, jacobian=lambda x, f: np.array([[1.0]]), backtracks=3)
    assert stop.reason == 'no descent' and not stop.converged
    assert stop.x[0] == x0[0] and stop.iterations == 1
    go = damped_newton(F, x0, jacobian=lambda x, f: np.array([[1.0]]), backtracks=3,
                       max_iter=2, keep_last_trial=True)
    assert go.reason == 'max_iter' and go.iterations == 2 and go.x[0] != x0[0]


def test_a_nan_jacobian_or_residual_stops_the_solver():
    r = damped_newton(lambda x: x - 1.0, np.zeros(1),
                      jacobian=lambda x, f: np.full((1, 1), np.nan))
    assert r.reason == 'jacobian not finite' and r.iterations == 0
    r = damped_newton(lambda x: np.full(1, np.nan), np.zeros(1), 1e-6)
    assert r.reason == 'not finite' and r.residual == math.inf


def test_limit_step_caps_the_full_step():
    steps = []
    r = damped_newton(lambda x: x - 10.0, np.zeros(1), 1e-6, tol=1e-9, max_iter=50,
                      limit_step=lambda d: min(1.0, 1.0 / abs(d[0])),
                      callback=lambda k, x, res, lam: steps.append(x[0]))
    assert r.converged
    assert steps[:3] == pytest.approx([1.0, 2.0, 3.0])
