"""Floquet design of feedback gains at a periodic flapping orbit (straight or banked).

The closed loop's Poincare map over one wingbeat (`orbits.loop_map.LoopMap`)
has a fixed point for steady straight flight and also for a steady banked turn
(heading and position are cyclic; roll is part of the map's state). Around such
an orbit the monodromy matrix's multipliers (dropping the trivial one, the CPG's
common phase) decide local stability. This module finds the orbit for a set of
settings (settling, then Newton shooting) and returns the spectral radius; a
Nelder-Mead search over chosen gains minimises it.

The banked turn (`--turn`): the orbit with a given roll and heading rate is found
by Newton on the map's state together with the two turn offsets, roll_ref and
asym_delta (the lead-lag amplitude difference and the pitch-phase asymmetry then
take the values that hold that roll and yaw rate), by continuation from straight
flight (`turn_orbit`, `continuation`). The Nelder-Mead design then minimises the
spectral radius at that orbit, re-solving the offsets for every candidate.

Measured (docs/gain_search.md): straight orbit, no lateral gains, radius 1.134 (a
lateral roll/yaw divergence); `--maxfev 60` gives STRAIGHT_GAINS, every lateral
multiplier inside 0.94. Turn orbit (40 deg of roll, 95 deg/s at the section = 49.7
deg/s mean over the beat, 7.8 m/s): radius 0.994 with STRAIGHT_GAINS; `--turn`
gives 0.956 (k_r 0.0596, k_phi -1.5343, k_p 0.0014, k_asym_phi 0.1024, k_asym_p
0.0001), yet in the map its orbit is lost at theta_ref +1 deg or k_q -0.09 (the
straight gains' orbit survives +1 deg and -0.07), so it is not used.

Run:  python -m cpg_bringup.gains.floquet_design [--turn [--roll-deg 40 --yaw-rate-deg-s 95]]
"""
from __future__ import annotations

import argparse
import functools
import math
import time

import numpy as np
from scipy.optimize import minimize

from cpg_controller.controller import ControllerSettings, to_people

from ..orbits.floquet import find_periodic_orbit, monodromy, radius_without_trivial
from ..orbits.newton import damped_newton
from ..orbits.loop_map import LoopMap


def orbit(P: LoopMap, z0: np.ndarray, settle: int = 40, newton: bool = True):
    """Fixed point of P near z0: `settle` beats, then Newton shooting. None if lost."""
    z = P.settle(np.asarray(z0, float), beats=settle)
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
    return radius_without_trivial(mu), mu[np.argsort(-np.abs(mu))]


def describe(z: np.ndarray) -> str:
    return ('u %.2f v %.2f w %.2f m/s roll %.1f pitch %.1f deg p %.2f q %.2f r %.2f rad/s'
            % (z[0], z[1], z[2], math.degrees(z[3]), math.degrees(z[4]), z[5], z[6], z[7]))


def design(base: ControllerSettings, names: tuple, x0, z0=None, maxfev: int = 150,
           settle: int = 40, log=print, P: LoopMap | None = None):
    """Nelder-Mead over `names` (fields of base) minimising the orbit's spectral radius.

    P: the Poincare map to design on (default LoopMap(base), the one-segment loop).
    Returns (best settings, best radius, its orbit z, the radius at x0)."""
    P = P or LoopMap(base)
    z_start = P.settle(beats=60) if z0 is None else np.asarray(z0, float)
    memo = {'z': z_start}
    t0 = time.time()
    count = [0]

    def cost(g):
        count[0] += 1
        if count[0] % 10 == 0:
            log(f'  {count[0]} of at most {maxfev} evaluations, {time.time() - t0:.0f} s')
        P.settings = base.replace(**dict(zip(names, map(float, g))))
        z = orbit(P, memo['z'], settle=settle, newton=False)
        if z is None or abs(z[3]) > 1.4 or z[0] < 0.5:
            return 10.0
        r, _ = radius(P, z)
        if r < 1.0:
            memo['z'] = z
        return r

    best, r, r0 = _nelder_mead(cost, base, names, x0, maxfev, log, t0)
    return best, r, memo['z'], r0


def _nelder_mead(cost, base: ControllerSettings, names: tuple, x0, maxfev: int, log, t0):
    """Nelder-Mead of cost over `names` from x0: (best settings, its cost, the cost at x0)."""
    r0 = cost(np.asarray(x0, float))
    log(f'start {_gains(names, x0)}: radius {r0:.4f} ({time.time() - t0:.1f} s)')
    res = minimize(cost, np.asarray(x0, float), method='Nelder-Mead',
                   options=dict(maxfev=maxfev, xatol=1e-4, fatol=1e-4))
    best = base.replace(**dict(zip(names, map(float, res.x))))
    log(f'best {_gains(names, res.x)}: radius {res.fun:.4f}')
    return best, float(res.fun), r0


def _gains(names, values) -> str:
    """'k_r 0.0499, k_phi -1.133, ...' (plain numbers, 4 significant digits)."""
    return ', '.join(f'{k} {float(v):.4g}' for k, v in zip(names, values))


def yaw_rate(z: np.ndarray) -> float:
    """Heading rate [rad/s] of map state z (Z-Y-X Euler kinematics)."""
    phi, theta, q, r = z[3], z[4], z[6], z[7]
    return float((q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta))


def beat_heading_rate(P: LoopMap) -> float:
    """Mean heading rate [rad/s] over the beat P just ran (heading starts at 0 in P)."""
    from cpg_flight_sim.simulator import euler_from_state
    psi = float(euler_from_state(P.loop.sim.state)[2])
    return psi / (P.ticks * P.loop.options.control_period_s)


def climb_rate(z: np.ndarray) -> float:
    u, v, w, phi, theta = z[:5]
    return float(u * math.sin(theta) - v * math.sin(phi) * math.cos(theta)
                 - w * math.cos(phi) * math.cos(theta))


def orbit_quantity(name: str, P: LoopMap, z: np.ndarray) -> float:
    """A measured figure of the orbit through z, after P(z) ran: roll, heading_rate,
    climb, speed [rad, rad/s, m/s]."""
    if name == 'roll':
        return float(z[3])
    if name == 'heading_rate':           # mean over the beat
        return beat_heading_rate(P)
    if name == 'section_heading_rate':   # at the section (beat start), Euler kinematics
        return yaw_rate(z)
    if name == 'climb':
        return climb_rate(z)
    if name == 'speed':
        return float(np.linalg.norm(z[:3]))
    raise ValueError(f'unknown orbit quantity {name!r}')


TURN_UNKNOWNS = ('roll_ref', 'asym_delta')


def turn_orbit(P: LoopMap, base: ControllerSettings, roll: float, rate: float, x0: np.ndarray,
               tol: float = 1e-7, max_iter: int = 12, unknowns: tuple = TURN_UNKNOWNS,
               extra: dict | None = None, rate_kind: str = 'heading_rate'):
    """Banked orbit with roll `roll` (at the section) and mean heading rate `rate` over the
    beat [rad, rad/s]: Newton on (z, settings `unknowns`) from x0 = (z, unknowns...).
    rate_kind 'section_heading_rate' constrains the heading rate at the section instead
    (what the first turn design used; the mean over the beat is the flight's figure).

    extra: further constraints {quantity: target} (see orbit_quantity), one more
    unknown each. Returns (x, residual); P is left with the solved settings."""
    n = P.size
    targets = {'roll': roll, rate_kind: rate, **(extra or {})}
    if len(targets) != len(unknowns):
        raise ValueError(f'{len(unknowns)} unknowns {unknowns} for {len(targets)} constraints')
    m = len(unknowns)

    def settings(x):
        return base.replace(**{k: float(v) for k, v in zip(unknowns, x[n:])})

    def F(x):
        P.settings = settings(x)
        z = x[:n]
        try:
            Pz = P(z)
        except FloatingPointError:      # the CPG refused the step: no orbit there
            return np.full(n + m, np.nan)
        c = [orbit_quantity(k, P, z) - v for k, v in targets.items()]
        return np.concatenate([Pz - z, c])

    eps = np.concatenate([P.default_eps(), np.full(m, 1e-5)])
    sol = damped_newton(F, x0, eps, tol=tol, max_iter=max_iter, backtracks=8,
                        keep_last_trial=True)
    x, res = sol.x, sol.residual
    P.settings = settings(x)
    return x, res


def continuation(P: LoopMap, base: ControllerSettings, roll: float, rate: float,
                 steps: int = 10, z0=None, log=print, rate_kind: str = 'heading_rate'):
    """Turn orbits from straight flight to (roll, rate) in `steps` equal steps.

    Returns the list of (s, x, residual, radius, multipliers)."""
    P.settings = base
    z = P.settle(beats=80) if z0 is None else np.asarray(z0, float)
    x = np.concatenate([z, [0.0, 0.0]])
    out = []
    for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
        x, res = turn_orbit(P, base, s * roll, s * rate, x, rate_kind=rate_kind)
        if not np.isfinite(res):
            log(f's {s:.2f}: lost the orbit')
            break
        r, mu = radius(P, x[:P.size])
        out.append((s, x.copy(), res, r, mu))
        P(x[:P.size])
        log(f's {s:.2f} residual {res:.1e} roll_ref {math.degrees(x[-2]):7.2f} deg asym_delta '
            f'{math.degrees(x[-1]):6.2f} deg | {describe(x[:P.size])} | heading rate '
            f'{math.degrees(beat_heading_rate(P)):.1f} deg/s V {np.linalg.norm(x[:3]):.2f} '
            f'climb {climb_rate(x[:P.size]):.2f} m/s | radius {r:.4f} '
            f'|mu| {np.round(np.abs(mu[:4]), 4)}')
    return out


def design_turn(base: ControllerSettings, names: tuple, x0, xt0: np.ndarray, roll: float,
                rate: float, maxfev: int = 150, log=print, rate_kind: str = 'heading_rate'):
    """Nelder-Mead over `names` minimising the spectral radius at the banked orbit
    (roll, rate); the turn offsets are re-solved for each candidate from xt0."""
    P = LoopMap(base)
    memo = {'x': np.asarray(xt0, float)}
    t0 = time.time()
    count = [0]

    def cost(g):
        b = base.replace(**dict(zip(names, map(float, g))))
        x, res = turn_orbit(P, b, roll, rate, memo['x'], tol=1e-6, max_iter=6,
                            rate_kind=rate_kind)
        count[0] += 1
        if not np.isfinite(res) or res > 1e-4:
            return 10.0
        r, _ = radius(P, x[:P.size])
        if r < 1.0:
            memo['x'] = x
        if count[0] % 10 == 0:
            log(f'  {count[0]} of at most {maxfev} evaluations, {time.time() - t0:.0f} s: '
                f'{_gains(names, g)} radius {r:.4f}')
        return r

    best, r, _ = _nelder_mead(cost, base, names, x0, maxfev, log, t0)
    return best, r, memo['x']


SLOW_TRIM = dict(frequency_hz=1 / 0.11, delta0_deg=-195.0, k_theta=-3.0, k_q=-0.1,
                 delta32_limit_deg=90.0)
LATERAL = ('k_r', 'k_phi', 'k_p', 'k_asym_phi', 'k_asym_p')


# The straight-flight design (python -m cpg_bringup.gains.floquet_design --maxfev 60).
STRAIGHT_GAINS = dict(k_r=0.0499, k_phi=-1.1331, k_p=0.0006, k_asym_phi=0.0592, k_asym_p=0.0004)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--turn', action='store_true', help='design at the banked-turn orbit')
    ap.add_argument('--roll-deg', type=float, default=40.0, help='turn orbit roll [deg]')
    ap.add_argument('--yaw-rate-deg-s', type=float, default=95.0,
                    help='turn heading rate [deg/s] at the section (the beat start)')
    ap.add_argument('--steps', type=int, default=10, help='continuation steps to the turn')
    ap.add_argument('--no-yaw-damping', action='store_true', help='turn with k_r r off')
    ap.add_argument('--maxfev', type=int, default=150)
    a = ap.parse_args(argv)
    base = ControllerSettings.from_mapping(SLOW_TRIM)
    log = functools.partial(print, flush=True)
    if not a.turn:
        log('settling the straight orbit (60 beats)')
        P = LoopMap(base)
        z = P.settle(beats=60)
        log('straight orbit (no lateral gains):', describe(z))
        r, mu = radius(P, z)
        log(f'radius {r:.4f}, largest |mu| '
            + ', '.join(f'{abs(m):.4f}' for m in mu[:4]))
        best, r, z, _ = design(base, LATERAL, [0.02, -0.75, 0.004, 0.03, 0.002], z0=z,
                               maxfev=a.maxfev, P=P, log=log)
        people = to_people(best)
        log(f'{_gains(LATERAL, [people[k] for k in LATERAL])}: radius {r:.4f}')
        return
    base = ControllerSettings.from_mapping(dict(STRAIGHT_GAINS, yaw_damping=not a.no_yaw_damping),
                                           base=base)
    roll, rate = math.radians(a.roll_deg), math.radians(a.yaw_rate_deg_s)
    P = LoopMap(base)
    # Newton from straight flight converges with the heading rate taken at the section
    # (the beat start); the mean over the beat, the flight's figure, is printed too.
    kind = 'section_heading_rate'
    log(f'continuation from straight flight to the turn in {a.steps} steps')
    path = continuation(P, base, roll, rate, steps=a.steps, rate_kind=kind, log=log)
    if not path or path[-1][0] < 1.0:
        print('no turn orbit with the straight gains')
        return
    xt = path[-1][1]
    best, r, xt = design_turn(base, LATERAL, [STRAIGHT_GAINS[k] for k in LATERAL], xt, roll,
                              rate, maxfev=a.maxfev, rate_kind=kind, log=log)
    P = LoopMap(best)
    x, res = turn_orbit(P, best, roll, rate, xt, rate_kind=kind)
    r, mu = radius(P, x[:P.size])
    P(x[:P.size])
    people = to_people(best)
    print(_gains(LATERAL, [people[k] for k in LATERAL]))
    print(f'mean heading rate over the beat {math.degrees(beat_heading_rate(P)):.1f} deg/s')
    print(f'turn orbit: roll_ref {math.degrees(x[-2]):.2f} deg, asym_delta '
          f'{math.degrees(x[-1]):.2f} deg, {describe(x[:P.size])}, radius {r:.4f}, '
          f'|mu| {np.round(np.abs(mu[:6]), 4)}')


if __name__ == '__main__':
    main()
