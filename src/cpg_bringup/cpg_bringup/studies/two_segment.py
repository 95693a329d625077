"""Two-segment (jointed) wing, Section V: a search for a stable periodic flapping flight.

The vehicle is config/vehicle.yaml with `wing.two_segment: true` (fold joint at
r_1 = wing.fold_joint_radius_m, Eq. 21-22); the CPG graph is `two_segment_wing`
(a fold oscillator per wing, coupled both ways to its wing's flap with its own
phase offset Delta_fold = Delta_41 = Delta_85).

Fold motion (Iriarte-Diaz & Swartz 2008, as Section V approximates it): the wing
is extended on the downstroke and flexes on the upstroke. The fold angle is
f = bias + rho_f cos(phase) with bias = -rho_f, so f runs from 0 (straight) to
-2 rho_f (outer segment rotated tip-down about the chord axis, trailing the rising
arm); Delta_fold = -90 deg puts the deepest fold at mid-upstroke (checked by
`fold_timing`: the share of the fold's |f| spent while the flap rises).

Glue (no change to the controller, network or simulator packages):
`JointedLoop` is a ClosedLoop that sends all 8 joints (ClosedLoop maps only the
6 of configuration A to the simulator); the controller's CpgCommand carries the
6 joints' amplitudes, biases and offsets, and `CpgParameters.updated` keeps the
fold joints' values from the base network parameters, which this module sets.

Search (run_sweep, cached): fold amplitude rho_f x fold offset Delta_fold x
Delta_0 x frequency (whole 10 ms ticks per beat). Each point: settle the
LoopMap, Newton shooting, monodromy; the spectral radius without the trivial
multiplier. The best point's lateral gains are then re-designed (Nelder-Mead on
the radius, as gains.floquet_design.design), and the result is flown 30 s
in-process from its orbit with a roll kick of 2, 5 and 10 deg (ground at 50 m
below, roll bound) and from vehicle.yaml's launch state; the wingtip path of the
5-deg flight is drawn (Fig. 10). The stable point kept is the one with the
deepest fold (largest rho_f) among those with radius < 1. The same fold is then
flown near level (NEAR_LEVEL: less flap amplitude, a stiffer Eq. 19 loop): its
multipliers, 30-s flights with roll kicks, Fig. 10 (two_segment_wingtip_level.png).

Run:  python -m cpg_bringup.studies.two_segment --out DIR [--workers 2] [--maxfev 40]
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np
import yaml

from cpg_flight_sim.params import (JOINT_NAMES_TWO_SEGMENT, default_vehicle_config_path,
                                   vehicle_config_from_dict)
from cpg_network.graph import two_segment_wing
from cpg_network.network import CpgNetwork, CpgParameters

from ..sweep import run_sweep, use_scheduler
from ..closed_loop import ClosedLoop, LoopOptions
from ..orbits.loop_map import LoopMap

VERSION = 'two-seg-1'
FOLDS = ('right_wing_fold', 'left_wing_fold')
LATERAL = ('k_r', 'k_phi', 'k_p', 'k_asym_phi', 'k_asym_p')


def jointed_vehicle(path: str | None = None, fold_radius_m: float | None = None):
    p = Path(path) if path else default_vehicle_config_path()
    data = yaml.safe_load(p.read_text()) or {}
    data = data.get('vehicle_config', data)
    data = dict(data)
    data['wing'] = dict(data.get('wing') or {}, two_segment=True)
    if fold_radius_m is not None:
        data['wing']['fold_joint_radius_m'] = float(fold_radius_m)
    return vehicle_config_from_dict(data)


def jointed_network(fold_amp_deg: float, fold_offset_deg: float,
                    frequency_hz: float = 1 / 0.11) -> CpgNetwork:
    g = two_segment_wing(math.radians(fold_offset_deg))
    rho = math.radians(fold_amp_deg)
    p = CpgParameters.defaults(g).updated(
        frequency_hz=frequency_hz,
        amplitudes_rad={j: rho for j in FOLDS}, biases_rad={j: -rho for j in FOLDS},
        phase_offsets_rad={('right_wing_fold', 'right_flap'): math.radians(fold_offset_deg),
                           ('left_wing_fold', 'left_flap'): math.radians(fold_offset_deg)})
    return CpgNetwork(g, p)


class JointedLoop(ClosedLoop):
    """ClosedLoop of the jointed wing: its CPG has the fold oscillators, so the command
    tables carry 8 joints (ClosedLoop picks them); joints are not recorded."""

    def __init__(self, *args, **kw):
        kw.setdefault('options', LoopOptions(record_joints=False))
        super().__init__(*args, **kw)
        assert len(self._to_sim) == len(JOINT_NAMES_TWO_SEGMENT)


def jointed_map(settings, fold_amp_deg, fold_offset_deg, vehicle=None) -> LoopMap:
    """A LoopMap of the jointed-wing loop (state: 8 body + 16 CPG)."""
    vehicle = vehicle or jointed_vehicle()
    P = LoopMap(settings, vehicle=vehicle)
    net = jointed_network(fold_amp_deg, fold_offset_deg, settings.frequency_hz)
    P.use_loop(JointedLoop(settings=P.loop.base_settings, vehicle=vehicle, network=net))
    return P


def fold_timing(fold_amp_deg=30.0, fold_offset_deg=-90.0, frequency_hz=1 / 0.11):
    """Share of the fold's |f| integral spent while the right flap rises (upstroke), and
    the flap phase of the deepest fold [deg after the flap's top]. CPG alone, 3 s."""
    net = jointed_network(fold_amp_deg, fold_offset_deg, frequency_hz)
    names = net.joint_names
    i_flap, i_fold = names.index('right_flap'), names.index('right_wing_fold')
    pos, vel = [], []
    for _ in range(3000):
        p, v = net.outputs()
        pos.append(p.copy())
        vel.append(v.copy())
        net.step(1e-3)
    pos, vel = np.array(pos)[-1000:], np.array(vel)[-1000:]
    up = vel[:, i_flap] > 0
    f = np.abs(pos[:, i_fold])
    return float(f[up].sum() / max(f.sum(), 1e-12))


def base_settings(params_file=None, **changes):
    from .roa import straight_settings
    s = straight_settings(params_file)
    return s.replace(**changes) if changes else s


def symmetrize(P: LoopMap, z: np.ndarray) -> np.ndarray:
    """z with the lateral states zeroed and each left CPG oscillator set to its right twin
    (straight flight is a symmetric orbit; settling symmetric keeps a lateral divergence
    from hiding it; the multipliers are then taken without this constraint)."""
    z = np.array(z, float)
    z[[1, 3, 5, 7]] = 0.0
    names = list(P.graph.joints)
    for j, name in enumerate(names):
        if name.startswith('left_'):
            i = names.index('right_' + name[5:])
            z[8 + 2 * j:10 + 2 * j] = z[8 + 2 * i:10 + 2 * i]
    return z


def analyse(P: LoopMap, settle: int = 150):
    """Settle (symmetric), Newton, radius. Returns dict (radius 10 if the orbit is lost)."""
    from ..gains.floquet_design import radius
    z = P.initial_guess()
    for k in range(settle):
        z = symmetrize(P, P(z))
        if not np.all(np.isfinite(z)):
            return {'radius': 10.0, 'lost': f'settle beat {k}', 'z': []}
        if abs(z[3]) > 1.4 or abs(z[4]) > 1.4:
            return {'radius': 10.0, 'lost': f'tumbled at beat {k}', 'z': z[:8].tolist()}
    # No Newton: the section phase drifts slowly (the CPG's discrete period is not
    # exactly 1/f), so there is no exact fixed point; the settled state is used, as
    # gains.floquet_design.design does (newton=False).
    zo = z
    try:
        r, mu = radius(P, zo)
    except FloatingPointError as exc:
        return {'radius': 10.0, 'lost': f'monodromy: {exc}', 'z': zo[:8].tolist()}
    step = float(np.max(np.abs(P(z)[:8] - z[:8])))
    if step > 0.05:      # not a periodic orbit: the radius of a non-fixed point means nothing
        return {'radius': 10.0, 'lost': f'not settled (beat-to-beat change '
                f'{step:.3f}), radius there {float(r):.3f}', 'z': zo[:8].tolist(),
                'settle_step': step, 'radius_unsettled': float(r)}
    return {'radius': float(r), 'lost': '', 'z': zo[:8].tolist(),
            'multipliers_abs': np.abs(mu[:6]).tolist(),
            'settle_step': step}


def evaluate(point: dict) -> dict:
    s = base_settings(point.get('params_file'), frequency_hz=point['frequency_hz'],
                      delta0=math.radians(point['delta0_deg']))
    P = jointed_map(s, point['fold_amp_deg'], point['fold_offset_deg'])
    return analyse(P)


def design_lateral(settings, fold_amp_deg, fold_offset_deg, maxfev=40, log=print):
    """Nelder-Mead over the lateral gains minimising the jointed orbit's radius
    (gains.floquet_design.design on the jointed-wing map). Returns (best, radius, r0)."""
    from ..gains.floquet_design import design
    P = jointed_map(settings, fold_amp_deg, fold_offset_deg)
    x0 = [getattr(settings, k) for k in LATERAL]
    best, r, _, r0 = design(settings, LATERAL, x0, z0=P.settle(beats=150), maxfev=maxfev,
                            log=log, P=P)
    return best, r, r0


def fly_jointed_wing(settings, fold_amp_deg, fold_offset_deg, duration_s=30.0, roll0_deg=10.0):
    """The 30-s in-process flight of the jointed wing: vehicle.yaml's initial state with
    `roll0_deg` of roll (a lateral kick: straight flight alone stays exactly symmetric),
    flapping from t = 0. Returns (FlightLog, summary dict)."""
    import dataclasses
    vehicle = jointed_vehicle()
    ini = vehicle.initial_state
    e = tuple(ini.euler_rad)
    vehicle = vehicle.replace(initial_state=dataclasses.replace(
        ini, euler_rad=(math.radians(roll0_deg), e[1], e[2])))
    net = jointed_network(fold_amp_deg, fold_offset_deg, settings.frequency_hz)
    loop = JointedLoop(settings=settings.replace(mode='flapping'), vehicle=vehicle, network=net)
    log = loop.run(duration_s)
    return log, summarize(log, roll0_deg)


def fly_from_orbit(P: LoopMap, z: np.ndarray, duration_s=30.0, roll_kick_deg=5.0,
                   altitude_m=50.0):
    """Fly the loop of P for duration_s from the orbit's section state z with roll_kick_deg
    of roll added, starting at altitude_m (the ground is the floor at 0 m).
    Returns (FlightLog, summary dict)."""
    z = np.array(z, float)
    z[3] += math.radians(roll_kick_deg)
    P._load(z)
    x = P.loop.sim.state.copy()
    x[2] = -altitude_m
    P.loop.sim.reset(state=x)
    log = P.loop.run(duration_s)
    return log, summarize(log, roll_kick_deg)


def summarize(log, roll0_deg):
    roll = np.degrees(log.euler[:, 0])
    alt = -log.position_ned[:, 2]
    tail = log.t > log.t[-1] - 5.0
    return {'duration_s': float(log.t[-1]), 'termination': log.termination,
            'initial_roll_deg': float(roll0_deg),
            'max_abs_roll_deg': float(np.max(np.abs(roll))),
            'last5s_max_abs_roll_deg': float(np.max(np.abs(roll[tail]))),
            'altitude_change_m': float(alt[-1] - alt[0]), 'min_altitude_m': float(alt.min()),
            'last5s_mean_u_m_s': float(log.velocity_body[tail, 0].mean()),
            'last5s_mean_pitch_deg': float(np.degrees(log.euler[tail, 1]).mean()),
            'last5s_climb_m_s': float(np.polyfit(log.t[tail], alt[tail], 1)[0])}


# Near-level jointed flight (Section V compares wingtips in close-to-level flight; the
# stable orbits of the search climb ~2.5 m/s): less flap amplitude lowers the climb, and a
# stiffer pitch loop (Eq. 19's K and the rate term) keeps the orbit stable there. Found by
# scans of flap amplitude x Delta_0 x (K, K_q) at the chosen fold (docs/stability_beyond.md).
NEAR_LEVEL = {'amp_flap_deg': 41.0, 'delta0_deg': -180.0, 'k_q': -0.15, 'k_theta': -3.5}


def near_level_settings(frequency_hz: float, params_file=None):
    """The straight flight's settings (config lateral gains, not the jointed wing's
    re-designed ones: the radius did not move with them) with NEAR_LEVEL applied."""
    n = NEAR_LEVEL
    return base_settings(params_file, frequency_hz=frequency_hz,
                         delta0=math.radians(n['delta0_deg']),
                         amp_flap=math.radians(n['amp_flap_deg']), k_q=n['k_q'],
                         k_theta=n['k_theta'])


def stroke_paths(log, shoulder_body, seconds: float = 1.0) -> dict:
    """Tip relative to the shoulder over the last `seconds`, down- vs upstroke (by the
    sign of the tip's vertical velocity in the body frame): mean outward |y| [m] and mean
    x [m] of each, and the upstroke's inboard shift (down minus up outward mean)."""
    m = log.tip_t > log.tip_t[-1] - seconds
    tip = log.tip_body[m, 0, :] - np.asarray(shoulder_body)
    up = -tip[:, 2]                                  # FRD: z down
    rising = np.gradient(up) > 0
    out = np.abs(tip[:, 1])
    d = {'outward_down_m': float(out[~rising].mean()), 'outward_up_m': float(out[rising].mean()),
         'x_down_m': float(tip[~rising, 0].mean()), 'x_up_m': float(tip[rising, 0].mean())}
    d['upstroke_inboard_m'] = d['outward_down_m'] - d['outward_up_m']
    return d


def grid(params_file=None, fold_amps=(10.0, 20.0, 30.0), fold_offsets=(-135.0, -90.0, -45.0),
         delta0s=(-225.0, -210.0, -195.0, -180.0, -165.0), freqs=(1 / 0.11, 1 / 0.10)):
    return [{'fold_amp_deg': a, 'fold_offset_deg': o, 'delta0_deg': d, 'frequency_hz': f,
             'params_file': params_file}
            for a in fold_amps for o in fold_offsets for d in delta0s for f in freqs]


def _fmt(d: dict) -> str:
    """'key value, ...' of a flat dict, numbers to 4 significant digits (for the log)."""
    def one(v):
        if isinstance(v, (bool, str)) or v is None:
            return str(v) if v not in ('', None) else '-'
        return f'{float(v):.4g}'
    return ', '.join(f'{k} {one(v)}' for k, v in d.items())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=None,
                    help='output folder (default runs/two_segment of the workspace)')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--scheduler', default=None, metavar='ADDRESS',
                    help='run the sweep on this running dask scheduler (default: a local '
                         'cluster of --workers processes; also CPG_DASK_SCHEDULER)')
    ap.add_argument('--maxfev', type=int, default=40, help='lateral redesign evaluations')
    ap.add_argument('--duration', type=float, default=30.0)
    a = ap.parse_args(argv)
    use_scheduler(a.scheduler)
    from ..command_line import default_out
    out = Path(a.out) if a.out else default_out('two_segment')
    out.mkdir(parents=True, exist_ok=True)
    report = {'fold_upstroke_share': {str(o): fold_timing(30.0, o)
                                      for o in (-135.0, -90.0, -45.0, 90.0)}}
    print('share of |fold| on the upstroke by Delta_fold:',
          _fmt(report['fold_upstroke_share']), flush=True)
    # Reference: the rigid wing's radius with the same machinery.
    from ..gains.floquet_design import radius
    P0 = LoopMap(base_settings())
    z0 = P0.settle(beats=150)
    report['rigid_radius'] = radius(P0, z0)[0]
    print(f'rigid wing straight orbit radius {report["rigid_radius"]:.4f}', flush=True)
    def sweep(points, desc):
        """Evaluate the points (parallel, cached), print a line each, sorted by radius."""
        res = run_sweep(evaluate, points, out / 'cache', workers=a.workers, desc=desc,
                        version=VERSION)
        rows = sorted(({**{k: v for k, v in p.items() if k != 'params_file'}, **r}
                       for p, r in zip(points, res)), key=lambda r: r.get('radius', 10.0))
        for r in rows:
            print(f"{desc} rho_f {r['fold_amp_deg']:4.0f} Dfold {r['fold_offset_deg']:6.0f} "
                  f"D0 {r['delta0_deg']:6.0f} f {r['frequency_hz']:.3f}: radius "
                  f"{r.get('radius', float('nan')):.4f} {r.get('lost', r.get('error', ''))}")
        return rows

    rows = report['grid'] = sweep(grid(), 'two-segment')
    # Refinement around the best settled point of the coarse grid.
    b = rows[0]
    fine = grid(fold_amps=sorted({max(5.0, b['fold_amp_deg'] + d) for d in (0.0, 5.0, 10.0)}),
                fold_offsets=tuple(b['fold_offset_deg'] + d for d in (-15.0, 0.0, 15.0)),
                delta0s=tuple(b['delta0_deg'] + d for d in (-5.0, 0.0, 5.0, 10.0)),
                freqs=(b['frequency_hz'],))
    fine_rows = report['refine'] = sweep(fine, 'refine')
    allrows = sorted(rows + fine_rows, key=lambda r: r.get('radius', 10.0))
    # the stable point with the deepest fold (a jointed wing worth the name), else the best
    stable = [r for r in allrows if r.get('radius', 10.0) < 1.0]
    best = max(stable, key=lambda r: r['fold_amp_deg']) if stable else allrows[0]
    report['n_stable'] = len(stable)
    s = base_settings(frequency_hz=best['frequency_hz'], delta0=math.radians(best['delta0_deg']))
    report['best_grid'] = best
    if best.get('radius', 10.0) < 5.0:
        s2, r2, r0 = design_lateral(s, best['fold_amp_deg'], best['fold_offset_deg'],
                                    maxfev=a.maxfev)
        report['lateral_design'] = {'radius_before': r0, 'radius_after': r2,
                                    'gains': {k: getattr(s2, k) for k in LATERAL}}
        if r2 < best['radius']:
            s = s2
    P = jointed_map(s, best['fold_amp_deg'], best['fold_offset_deg'])
    final = analyse(P)
    report['final'] = final
    print(f"final: radius {final['radius']:.4f} |mu| "
          f"{np.round(final.get('multipliers_abs', []), 4)}", flush=True)
    # Verification: 30-s flights from the orbit (settled symmetric) with a roll kick.
    z = P.initial_guess()
    for _ in range(150):
        z = symmetrize(P, P(z))
    report['flights_from_orbit'] = {}
    for kick in (2.0, 5.0, 10.0):
        lg, summary = fly_from_orbit(P, z, a.duration, kick)
        report['flights_from_orbit'][str(kick)] = summary
        print(f'{a.duration:.0f}-s flight from the orbit, roll kick {kick} deg:', _fmt(summary),
              flush=True)
        if kick == 5.0:
            log = lg
    _, summary = fly_jointed_wing(s, best['fold_amp_deg'], best['fold_offset_deg'], a.duration, 0.0)
    report['flight_from_launch'] = summary
    print('flight from the vehicle.yaml launch state:', _fmt(summary), flush=True)
    log.save_npz(str(out / 'two_segment_flight.npz'))
    from ..analysis.figures import wingtip
    root = np.array(jointed_vehicle().vehicle.wing.root_offset_m)
    wingtip(log, out / 'two_segment_wingtip.png', shoulder_body=root,
            title=f"Two-segment wing, fold {2 * best['fold_amp_deg']:.0f} deg deep on the "
                  f"upstroke, radius {final['radius']:.3f}")
    report['stroke_paths'] = stroke_paths(log, root)
    print('tip paths, last second (5-deg kick):', _fmt(report['stroke_paths']), flush=True)

    # The same fold in near-level flight, with its multipliers, flights and Fig. 10.
    sl = near_level_settings(best['frequency_hz'])
    Pl = jointed_map(sl, best['fold_amp_deg'], best['fold_offset_deg'])
    level = analyse(Pl)
    report['near_level'] = {'settings': NEAR_LEVEL, 'orbit': level, 'flights_from_orbit': {}}
    print(f"near-level {_fmt(NEAR_LEVEL)}: radius {level['radius']:.4f} |mu| "
          f"{np.round(level.get('multipliers_abs', []), 4)}", flush=True)
    if level['radius'] < 5.0:
        zl = Pl.initial_guess()
        for _ in range(150):
            zl = symmetrize(Pl, Pl(zl))
        for kick in (2.0, 5.0):
            lg, summary = fly_from_orbit(Pl, zl, a.duration, kick)
            report['near_level']['flights_from_orbit'][str(kick)] = summary
            print(f'near-level {a.duration:.0f}-s flight, roll kick {kick} deg:', _fmt(summary),
                  flush=True)
        report['near_level']['stroke_paths'] = stroke_paths(lg, root)
        print('near-level tip paths, last second (5-deg kick):',
              _fmt(report['near_level']['stroke_paths']), flush=True)
        wingtip(lg, out / 'two_segment_wingtip_level.png', shoulder_body=root,
                title=f"Two-segment wing in near-level flight (climb "
                      f"{summary['last5s_climb_m_s']:.2f} m/s), radius {level['radius']:.3f}")
    tip = log.tip_body[log.t > log.t[-1] - 3 * 0.11, 0, :]
    report['tip_span_range_m'] = [float(np.abs(tip[:, 1]).min()), float(np.abs(tip[:, 1]).max())]
    (out / 'two_segment.json').write_text(json.dumps(report, indent=1, default=float))
    print('wrote', out / 'two_segment.json', flush=True)


if __name__ == '__main__':
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    main()
