"""Floquet design of feedback gains at a periodic flapping orbit (straight or banked).

The closed loop's Poincare map over one wingbeat (`stability.loop_map.LoopMap`)
has a fixed point for steady straight flight and also for a steady banked turn
(heading and position are cyclic; roll is part of the map's state). Around such
an orbit the monodromy matrix's multipliers (dropping the trivial one, the CPG's
common phase) decide local stability. This module finds the orbit for a set of
settings (settling, then Newton shooting) and returns the spectral radius; a
Nelder-Mead search over chosen gains minimises it.

Run:  python -m cpg_bringup.gains.floquet_design [--turn]
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.optimize import minimize

from cpg_controller.controller import ControllerSettings, to_people

from ..stability.floquet import find_periodic_orbit, monodromy
from ..stability.loop_map import LoopMap


def orbit(P: LoopMap, z0: np.ndarray, settle: int = 40, newton: bool = True):
    """Fixed point of P near z0: `settle` beats, then Newton shooting. None if lost."""
    z = np.asarray(z0, float)
    for _ in range(settle):
        z = P(z)
        if not np.all(np.isfinite(z)):
            return None
    if newton:
        o = find_periodic_orbit(P, z, P.default_eps(), tol=1e-8, max_iter=8)
        if not np.all(np.isfinite(o.x)):
            return None
        z = o.x
    return z


def radius(P: LoopMap, z: np.ndarray) -> tuple[float, np.ndarray]:
    """Spectral radius of the monodromy at z without the trivial multiplier; all multipliers."""
    M = monodromy(P, z, P.default_eps(), central=False)
    mu = np.linalg.eigvals(M)
    if not np.all(np.isfinite(mu)):
        return 10.0, mu
    k = int(np.argmin(np.abs(mu - 1.0)))
    rest = np.delete(mu, k)
    return float(np.max(np.abs(rest))), mu[np.argsort(-np.abs(mu))]


def describe(z: np.ndarray) -> str:
    return ('u %.2f v %.2f w %.2f m/s roll %.1f pitch %.1f deg p %.2f q %.2f r %.2f rad/s'
            % (z[0], z[1], z[2], math.degrees(z[3]), math.degrees(z[4]), z[5], z[6], z[7]))


def design(base: ControllerSettings, names: tuple, x0, z0=None, maxfev: int = 150,
           settle: int = 40, log=print):
    """Nelder-Mead over `names` (fields of base) minimising the orbit's spectral radius."""
    P = LoopMap(base)
    z_start = P.settle(beats=60) if z0 is None else np.asarray(z0, float)
    memo = {'z': z_start}

    def cost(g):
        P.settings = base.replace(**dict(zip(names, map(float, g))))
        z = orbit(P, memo['z'], settle=settle, newton=False)
        if z is None or abs(z[3]) > 1.4 or z[0] < 0.5:
            return 10.0
        r, _ = radius(P, z)
        if r < 1.0:
            memo['z'] = z
        return r

    t0 = time.time()
    r0 = cost(np.asarray(x0, float))
    log(f'start {dict(zip(names, np.round(x0, 4)))}: radius {r0:.4f} ({time.time() - t0:.1f} s)')
    res = minimize(cost, np.asarray(x0, float), method='Nelder-Mead',
                   options=dict(maxfev=maxfev, xatol=1e-4, fatol=1e-4))
    best = base.replace(**dict(zip(names, map(float, res.x))))
    log(f'best {dict(zip(names, np.round(res.x, 4)))}: radius {res.fun:.4f}')
    return best, res.fun, memo['z']


SLOW_TRIM = dict(frequency_hz=1 / 0.11, delta0_deg=-195.0, k_theta=-3.0, k_q=-0.1,
                 delta32_limit_deg=90.0)
LATERAL = ('k_r', 'k_phi', 'k_p', 'k_asym_phi', 'k_asym_p')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--turn', action='store_true', help='design at the banked-turn orbit')
    ap.add_argument('--roll-ref-deg', type=float, default=40.0)
    ap.add_argument('--maxfev', type=int, default=150)
    a = ap.parse_args(argv)
    base = ControllerSettings.from_mapping(SLOW_TRIM)
    P = LoopMap(base)
    z = P.settle(beats=60)
    print('straight orbit (no lateral gains):', describe(z), flush=True)
    r, mu = radius(P, z)
    print('radius', round(r, 4), 'largest', np.round(mu[:4], 4), flush=True)
    best, r, z = design(base, LATERAL, [0.02, -0.75, 0.004, 0.03, 0.002], z0=z,
                        maxfev=a.maxfev)
    print({k: v for k, v in to_people(best).items() if k in LATERAL}, 'radius', r)


if __name__ == '__main__':
    main()
