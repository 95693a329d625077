"""Damped Newton on F(x) = 0 with least-squares steps: the one solver of the orbits,
trims and banked orbits (`floquet.find_periodic_orbit`, `trim.shoot`,
`trim.solve_trim_joint`, `appendix_a.find_orbit` / `matched_orbit`, and the gain
design's constrained orbits in `gains`).

One iteration, from x with residual r = max |F(x)| (inf norm):

1. J = dF/dx: the caller's `jacobian(x, F(x))`, else forward differences with a step
   per unknown (`fd_jacobian`);
2. the step d solves J d = -F(x) by least squares (`numpy.linalg.lstsq`, `rcond`): the
   minimum-norm step, so a square but singular J (an autonomous orbit's phase direction,
   multiplier 1) and more equations than unknowns (constraints) are solved alike;
3. optionally capped, d *= limit_step(d) (<= 1: e.g. a frequency step of at most 0.5 Hz);
4. backtracking: the trials x + lam d, lam = 1, 1/2, ... (`backtracks` of them); the first
   with a finite F that lowers r is taken. When none does, `keep_last_trial` says what
   happens: False stops at x (reason 'no descent': the trims, `trim.shoot`, Appendix A),
   True takes the last, shortest trial anyway and goes on (as `find_periodic_orbit` and
   the gain design's banked and turn orbits always have).

It stops when r < tol (checked before every step and after the last), after max_iter
iterations, when F(x) is not finite, or when J is not.

Not scipy.optimize: `root` (MINPACK hybrd/lm) and `least_squares` take their own steps
(trust regions, Broyden updates of J, relative finite-difference steps, stopping on the
step size or a relative fall of the cost), so they would not reproduce the orbits, trims
and gains the tests and docs/ tables hold to tolerances; and they treat a NaN residual
as an error, while here a trial that leaves the flight (the ground, a tumble, the CPG's
limits: the maps return NaN) is simply backtracked from. The loop's maps want absolute
per-unknown difference steps (body velocities, CPG coordinates, a period in s, a
frequency in Hz, an offset in degrees) and the stopping test on the largest residual,
which this keeps in a few lines.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

Residual = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class NewtonResult:
    x: np.ndarray              # the last point (the last trial when it left the finite values)
    f: np.ndarray              # F(x)
    residual: float            # max |F(x)|; inf where F(x) is not finite
    iterations: int            # Newton iterations run (one whose trials all failed too)
    converged: bool            # residual < tol
    reason: str                # 'converged', 'max_iter', 'no descent', 'not finite',
    #                            'jacobian not finite'


def fd_jacobian(F: Residual, x: np.ndarray, f: np.ndarray, eps) -> np.ndarray:
    """Forward differences dF/dx at x, one column per unknown: (F(x + eps_j e_j) - f) / eps_j,
    with f = F(x) and eps scalar or one step per unknown."""
    x = np.asarray(x, dtype=float)
    eps = np.broadcast_to(np.asarray(eps, dtype=float), x.shape)
    J = np.empty((np.size(f), x.size))
    for j in range(x.size):
        dx = np.zeros(x.size)
        dx[j] = eps[j]
        J[:, j] = (F(x + dx) - f) / eps[j]
    return J


def _largest(f: np.ndarray) -> float:
    return float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else np.inf


def damped_newton(F: Residual, x0: np.ndarray, eps=None, *,
                  jacobian: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                  tol: float = 1e-9, max_iter: int = 20, backtracks: int = 6,
                  rcond: float = 1e-10, keep_last_trial: bool = False,
                  limit_step: Callable[[np.ndarray], float] | None = None,
                  callback: Callable[[int, np.ndarray, float, float], None] | None = None
                  ) -> NewtonResult:
    """Solve F(x) = 0 (any number of equations and unknowns) from x0 (module doc).

    Args:
        eps: forward-difference steps (scalar or per unknown) when `jacobian` is None.
        jacobian: J(x, F(x)) -> dF/dx, instead of the differences.
        tol: on max |F(x)|.
        max_iter: Newton iterations at most.
        backtracks: trial steps lam = 1, 1/2, ... per iteration.
        rcond: of the least-squares step.
        keep_last_trial: when no trial lowers the residual, take the last one (True) or
            stop (False).
        limit_step: d -> factor (<= 1) the full step is scaled by before backtracking.
        callback: called after each step taken as callback(k, x, residual, lam).
    """
    if jacobian is None and eps is None:
        raise ValueError('damped_newton needs eps (finite differences) or a jacobian')
    if backtracks < 1:
        raise ValueError(f'backtracks = {backtracks}: at least one trial step')
    x = np.asarray(x0, dtype=float).copy()
    f = F(x)
    res = _largest(f)
    it = 0
    reason = 'max_iter'
    while True:
        if not np.isfinite(res):
            reason = 'not finite'
            break
        if res < tol:
            reason = 'converged'
            break
        if it >= max_iter:
            break
        J = jacobian(x, f) if jacobian is not None else fd_jacobian(F, x, f, eps)
        if not np.all(np.isfinite(J)):
            reason = 'jacobian not finite'
            break
        d = np.linalg.lstsq(J, -f, rcond=rcond)[0]
        if limit_step is not None:
            d = d * limit_step(d)
        lam, descent = 1.0, False
        for _ in range(backtracks):
            xt = x + lam * d
            ft = F(xt)
            rt = _largest(ft)
            if rt < res:
                descent = True
                break
            lam *= 0.5
        it += 1
        if not descent and not keep_last_trial:
            reason = 'no descent'
            break
        x, f, res = xt, ft, rt
        if callback is not None:
            callback(it, x, res, lam)
    return NewtonResult(x, f, res, it, reason == 'converged', reason)
