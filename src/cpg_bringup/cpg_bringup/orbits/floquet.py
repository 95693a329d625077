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

PoincareMap = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PeriodicOrbit:
    x: np.ndarray                 # fixed point of P
    residual: float               # |P(x) - x| (inf norm)
    iterations: int
    converged: bool
    message: str


def monodromy(P: PoincareMap, x: np.ndarray, eps, central: bool = True,
              Px: np.ndarray | None = None) -> np.ndarray:
    """Finite-difference Jacobian dP/dx at x, one column per state (eps scalar or per state)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    eps = np.broadcast_to(np.asarray(eps, dtype=float), (n,))
    M = np.empty((n, n))
    if not central and Px is None:
        Px = P(x)
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = eps[j]
        if central:
            M[:, j] = (P(x + dx) - P(x - dx)) / (2.0 * eps[j])
        else:
            M[:, j] = (P(x + dx) - Px) / eps[j]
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
    The Newton step solves (M - I) dx = -(P(x) - x) by least squares, because an
    autonomous system's monodromy has a multiplier 1 along the orbit, which makes
    M - I singular; least squares takes the minimum-norm step.
    """
    x = np.asarray(x0, dtype=float).copy()
    for _ in range(settle):
        x = P(x)
    mask = np.ones(x.size, bool) if free is None else np.asarray(free, bool)
    residual = np.inf
    for it in range(1, max_iter + 1):
        Px = P(x)
        r = Px - x
        residual = float(np.max(np.abs(r)))
        if not np.all(np.isfinite(r)):
            return PeriodicOrbit(x, np.inf, it, False, 'the map left the finite states')
        if residual < tol:
            return PeriodicOrbit(x, residual, it, True, f'converged in {it} iterations')
        M = monodromy(P, x, eps, central=False, Px=Px)
        A = (M - np.eye(x.size))[:, mask]
        dx = np.linalg.lstsq(A, -r, rcond=1e-10)[0]
        # Damped step: accept the first that reduces the residual.
        step = 1.0
        for _ in range(6):
            trial = x.copy()
            trial[mask] += step * dx
            r_trial = P(trial) - trial
            if np.all(np.isfinite(r_trial)) and np.max(np.abs(r_trial)) < residual:
                break
            step *= 0.5
        x = trial
    Px = P(x)
    residual = float(np.max(np.abs(Px - x)))
    return PeriodicOrbit(x, residual, max_iter, residual < tol,
                         f'not converged: residual {residual:.3g} after {max_iter} iterations')


def newton_least_squares(F: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, eps,
                         tol: float = 1e-9, max_iter: int = 20, backtracks: int = 6):
    """Damped Newton on F(x) = 0, any number of equations and unknowns: forward-difference
    Jacobian (steps eps, scalar or per unknown), the least-squares (minimum-norm) step,
    halved up to `backtracks` times until the largest |F| falls (else the last trial is
    taken). Returns (x, largest |F(x)|), inf if F left the finite values."""
    x = np.asarray(x0, dtype=float).copy()
    eps = np.broadcast_to(np.asarray(eps, dtype=float), x.shape)
    f = F(x)
    for _ in range(max_iter):
        if not np.all(np.isfinite(f)):
            return x, np.inf
        res = float(np.max(np.abs(f)))
        if res < tol:
            return x, res
        J = np.empty((f.size, x.size))
        for j in range(x.size):
            dx = np.zeros(x.size)
            dx[j] = eps[j]
            J[:, j] = (F(x + dx) - f) / eps[j]
        d = np.linalg.lstsq(J, -f, rcond=1e-10)[0]
        step = 1.0
        for _ in range(backtracks):
            xt = x + step * d
            ft = F(xt)
            if np.all(np.isfinite(ft)) and np.max(np.abs(ft)) < res:
                break
            step *= 0.5
        x, f = xt, ft
    return x, float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else np.inf


@dataclass(frozen=True)
class FloquetResult:
    multipliers: np.ndarray       # sorted by modulus, largest first
    vectors: np.ndarray           # eigenvectors, columns, same order
    monodromy: np.ndarray

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers[0]))

    def radius_excluding_trivial(self, tol: float = 0.02) -> float:
        """Largest |mu| once the one multiplier closest to 1 (the phase shift) is dropped."""
        mu = self.multipliers
        trivial = int(np.argmin(np.abs(mu - 1.0)))
        if abs(mu[trivial] - 1.0) > tol:
            return self.spectral_radius
        rest = np.delete(mu, trivial)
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
