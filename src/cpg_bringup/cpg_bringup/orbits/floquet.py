"""Periodic orbits of a Poincare map by shooting, and their Floquet multipliers.

The closed loop (vehicle, CPG and controller) is autonomous and, in steady flapping
flight, periodic with the wingbeat period T. With the flapping frequency held, the
map P: x(t0) -> x(t0 + T) over one wingbeat, sampled at a fixed wingbeat phase, is
a Poincare map. A fixed point x* = P(x*) is a periodic orbit; the eigenvalues of the
monodromy matrix M = dP/dx at x* are its Floquet multipliers. The orbit is
asymptotically stable when every multiplier lies inside the unit circle, except the
one that belongs to a shift along the orbit (the CPG's common phase), which is 1.

Generic: works with any `P(x) -> x` on numpy vectors.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .newton import damped_newton, fd_jacobian

PoincareMap = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PeriodicOrbit:
    x: np.ndarray                 # fixed point of P
    residual: float               # |P(x) - x| (inf norm)
    iterations: int               # Newton steps
    converged: bool
    message: str


def monodromy(P: PoincareMap, x: np.ndarray, eps, central: bool = True,
              Px: np.ndarray | None = None) -> np.ndarray:
    """Finite-difference Jacobian dP/dx at x, one column per state (eps scalar or per state);
    forward differences from Px = P(x) (computed if not given) when not central."""
    x = np.asarray(x, dtype=float)
    if not central:
        return fd_jacobian(P, x, P(x) if Px is None else Px, eps)
    n = x.size
    eps = np.broadcast_to(np.asarray(eps, dtype=float), (n,))
    M = np.empty((n, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = eps[j]
        M[:, j] = (P(x + dx) - P(x - dx)) / (2.0 * eps[j])
    return M


def find_periodic_orbit(P: PoincareMap, x0: np.ndarray, eps, tol: float = 1e-9,
                        max_iter: int = 20, settle: int = 0,
                        free: np.ndarray | None = None) -> PeriodicOrbit:
    """Fixed point of P by Newton shooting (least squares on the singular phase direction).

    Args:
        x0: starting guess; `settle` plain iterations of P first (cheap when stable).
        eps: finite-difference steps for the Jacobian (scalar or per state).
        free: optional boolean mask of the states Newton may change (others are
            kept, e.g. a phase that is fixed by the section); default all.
    `newton.damped_newton` on P(x) - x with the Jacobian M - I (M = dP/dx by forward
    differences of P), solved by least squares because an autonomous system's monodromy
    has a multiplier 1 along the orbit, which makes M - I singular; least squares takes
    the minimum-norm step. Six halvings of the step at most, the last taken when none
    lowers the residual.
    """
    x = np.asarray(x0, dtype=float).copy()
    for _ in range(settle):
        x = P(x)
    n = x.size
    mask = np.ones(n, bool) if free is None else np.asarray(free, bool)
    seen = {}                         # the last point F mapped, and P there

    def states(y):
        full = x.copy()
        full[mask] = y
        return full

    def F(y):
        xs = states(y)
        Px = P(xs)
        seen.update(x=xs, Px=Px)
        return Px - xs

    def jacobian(y, _f):
        xs = states(y)
        Px = seen['Px'] if np.array_equal(seen.get('x'), xs) else None
        return (monodromy(P, xs, eps, central=False, Px=Px) - np.eye(n))[:, mask]

    r = damped_newton(F, x[mask], jacobian=jacobian, tol=tol, max_iter=max_iter,
                      backtracks=6, rcond=1e-10, keep_last_trial=True)
    xs = states(r.x)
    if r.converged:
        return PeriodicOrbit(xs, r.residual, r.iterations, True,
                             f'converged in {r.iterations} iterations')
    if r.reason == 'not finite':
        return PeriodicOrbit(xs, np.inf, r.iterations, False, 'the map left the finite states')
    return PeriodicOrbit(xs, r.residual, r.iterations, False,
                         f'not converged ({r.reason}): residual {r.residual:.3g} after '
                         f'{r.iterations} iterations')


@dataclass(frozen=True)
class FloquetResult:
    multipliers: np.ndarray       # sorted by modulus, largest first
    vectors: np.ndarray           # eigenvectors, columns, same order
    monodromy: np.ndarray

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers[0]))

    def radius_excluding_trivial(self, tol: float = 0.02) -> float:
        """Largest |mu| once the one multiplier closest to 1 (the phase shift) is dropped,
        if it lies within tol of 1 (else the spectral radius)."""
        mu = self.multipliers
        if np.min(np.abs(mu - 1.0)) > tol:
            return self.spectral_radius
        return radius_without_trivial(mu)


def radius_without_trivial(mu: np.ndarray) -> float:
    """Largest |mu| once the one multiplier closest to 1 (the phase shift along an
    autonomous orbit) is dropped; 0 when it was the only one."""
    rest = np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))
    return float(np.max(np.abs(rest))) if rest.size else 0.0


def floquet(P: PoincareMap, x_star: np.ndarray, eps) -> FloquetResult:
    M = monodromy(P, x_star, eps, central=True)
    mu, V = np.linalg.eig(M)
    order = np.argsort(-np.abs(mu))
    return FloquetResult(mu[order], V[:, order], M)


def perturbation_decay(P: PoincareMap, x_star: np.ndarray, direction: np.ndarray,
                       size: float, periods: int) -> np.ndarray:
    """|x_n - x*| along a perturbation of the given size and direction, n = 0..periods."""
    d = np.real(direction)
    d = d / np.linalg.norm(d)
    x = x_star + size * d
    out = [size]
    for _ in range(periods):
        x = P(x)
        out.append(float(np.linalg.norm(x - x_star)))
    return np.array(out)
