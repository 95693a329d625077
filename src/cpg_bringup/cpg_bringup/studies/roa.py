"""Regions of attraction of the straight flapping flight: a seeded scatter over two axes.

Initial conditions are the straight periodic orbit's section state z* (the
LoopMap state [u, v, w, roll, pitch, p, q, r, CPG x]) with two chosen body states
replaced by values drawn uniformly (numpy Generator, `--seed`) from a window
around the orbit (default: forward speed u vs body pitch). Each one is flown
`--beats` wingbeats through the closed loop of the LoopMap (one continuous
flight at 1000 m, heading and position cyclic) and classified:

    converged   the beat-averaged body state is within `--tol` of the orbit's
                (weighted distance below) at the last beat
    diverged    the simulator stopped (NaN, speed or rate limit, ground) or the
                body tumbled (|roll| or |pitch| beyond 90 deg at a section)
    not converged  otherwise (still away from the orbit after the beats)

Why beat averages and not the section state: the CPG's period is not exactly
the commanded 1/f in the discrete loop, so the section phase drifts along the
orbit (about 1e-3 of the CPG state per beat, the trivial multiplier); the state
at the section then wanders along the orbit while the flight is steady. The mean
of a periodic signal over one period does not depend on where the period starts,
so the distance of the beat means to the orbit's beat means measures the
distance to the orbit (the closed curve), not to one point on it.

Distance: sqrt(sum(((mean_n - mean*) / scale)^2)) with scales 1 m/s (u, v, w),
5 deg (roll, pitch), 1 rad/s (p, q, r).

Run:
    python -m cpg_bringup.studies.roa --out DIR [--n 200] [--seed 0] [--workers 2]
        [--axes u pitch] [--beats 100] [--tol 0.1]
Writes DIR/roa.png (green converged, red not, black star the orbit) and
DIR/roa.json; the points are cached in DIR/cache (resumable, run_sweep).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from ..sweep import run_sweep, use_scheduler

VERSION = 'roa-2'
BODY = ('u', 'v', 'w', 'roll', 'pitch', 'p', 'q', 'r')
#: display unit of each axis and its factor from SI (rad -> deg).
UNITS = {'u': ('m/s', 1.0), 'v': ('m/s', 1.0), 'w': ('m/s', 1.0),
         'roll': ('deg', 180 / math.pi), 'pitch': ('deg', 180 / math.pi),
         'p': ('deg/s', 180 / math.pi), 'q': ('deg/s', 180 / math.pi),
         'r': ('deg/s', 180 / math.pi)}
LABELS = {'u': 'forward speed u', 'v': 'side speed v', 'w': 'down speed w',
          'roll': 'roll', 'pitch': 'body pitch', 'p': 'roll rate p', 'q': 'pitch rate q',
          'r': 'yaw rate r'}
#: default half-width of the window around the orbit, display units.
HALF_WIDTH = {'u': 5.0, 'v': 4.0, 'w': 4.0, 'roll': 80.0, 'pitch': 70.0, 'p': 1000.0,
              'q': 1000.0, 'r': 500.0}
SCALE = np.array([1.0, 1.0, 1.0, math.radians(5), math.radians(5), 1.0, 1.0, 1.0])
TUMBLE_RAD = math.radians(90.0)


def default_params_file() -> str:
    from ..loop_config import config_root
    return str(config_root() / 'flight_controller.yaml')


def straight_settings(params_file: str | None = None):
    """The stable straight flight's settings (flight_controller.yaml, flapping mode)."""
    from ..loop_config import controller_settings_from_params_file
    return controller_settings_from_params_file(
        params_file or default_params_file()).replace(mode='flapping')


def make_map(params_file: str | None = None):
    from ..orbits.loop_map import LoopMap
    return LoopMap(straight_settings(params_file))


def straight_orbit(P, settle: int = 150) -> np.ndarray:
    """A section state on the straight orbit: `settle` beats from 5 m/s level flight."""
    z = P.settle(beats=settle)
    if not np.all(np.isfinite(z)):
        raise RuntimeError('the straight flight did not settle')
    return z


def fly_beats(P, z0, beats: int):
    """Fly `beats` wingbeats from section state z0 without reloading between beats.

    Returns (means (b, 8) beat-averaged body states over the ticks of each beat,
    sections (b, 8) body state at each beat end, event str or '')."""
    P._load(np.asarray(z0, float))
    ticks = P.ticks
    loop = P.loop
    means, sections = [], []
    for _ in range(beats):
        acc = np.zeros(8)
        for _ in range(ticks):
            loop.step_tick()
            if loop.event is not None:
                return np.array(means), np.array(sections), loop.event.kind
            acc += P._read()[:8]
        means.append(acc / ticks)
        z = P._read()
        sections.append(z[:8])
        if not np.all(np.isfinite(z)):
            return np.array(means), np.array(sections), 'nan'
        if abs(z[3]) > TUMBLE_RAD or abs(z[4]) > TUMBLE_RAD:
            return np.array(means), np.array(sections), 'tumble'
    return np.array(means), np.array(sections), ''


def reference_means(P, z_orbit, beats: int = 20, skip: int = 10) -> np.ndarray:
    """The orbit's beat-averaged body state: beats skip..beats of a flight from z_orbit
    (the first beats carry the transient of the controller's filters starting empty)."""
    means, _, event = fly_beats(P, z_orbit, beats)
    if event:
        raise RuntimeError(f'the orbit itself ended: {event}')
    return means[skip:].mean(axis=0)


def distance(means: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.linalg.norm((np.atleast_2d(means) - ref) / SCALE, axis=1)


def evaluate(point: dict) -> dict:
    """One initial condition (a run_sweep point): fly and classify."""
    P = make_map(point.get('params_file'))
    z0 = np.asarray(point['z0'], float)
    ref = np.asarray(point['ref_means'], float)
    means, _, event = fly_beats(P, z0, int(point['beats']))
    d = distance(means, ref) if len(means) else np.zeros(0)
    if event:
        status = 'diverged'
    elif d[-1] < point['tol']:
        status = 'converged'
    else:
        status = 'not_converged'
    every = max(1, len(d) // 20)
    return {'status': status, 'event': event, 'beats_flown': int(len(d)),
            'final_distance': float(d[-1]) if len(d) else float('nan'),
            'distance_history': d[::every].tolist(),
            'final_mean': means[-1].tolist() if len(means) else []}


def make_points(z_orbit, ref, axes, n, seed, beats, tol, ranges=None, params_file=None,
                extra=()):
    """n seeded random initial conditions over `axes` (+ `extra` explicit (a, b) pairs in
    display units). Returns (points, values (n, 2) display units)."""
    rng = np.random.default_rng(seed)
    idx = [BODY.index(a) for a in axes]
    lo_hi = []
    for k, a in enumerate(axes):
        c = z_orbit[idx[k]] * UNITS[a][1]
        if ranges is not None and ranges[k] is not None:
            lo_hi.append(tuple(ranges[k]))
        else:
            lo_hi.append((c - HALF_WIDTH[a], c + HALF_WIDTH[a]))
    vals = np.column_stack([rng.uniform(lo, hi, n) for lo, hi in lo_hi]) if n else \
        np.zeros((0, 2))
    if len(extra):
        vals = np.vstack([vals, np.asarray(extra, float).reshape(-1, 2)])
    points = []
    for row in vals:
        z = np.array(z_orbit, float)
        for k, a in enumerate(axes):
            z[idx[k]] = row[k] / UNITS[a][1]
        points.append({'z0': z.tolist(), 'ref_means': list(map(float, ref)), 'beats': int(beats),
                       'tol': float(tol), 'params_file': params_file})
    return points, vals, lo_hi


def run(axes=('u', 'pitch'), n=200, seed=0, beats=100, tol=0.1, workers=2, cache_dir=None,
        ranges=None, params_file=None, extra=(), progress=True):
    """The whole study. Returns a dict (what roa.json holds)."""
    params_file = params_file or default_params_file()
    P = make_map(params_file)
    z_orbit = straight_orbit(P)
    ref = reference_means(P, z_orbit)
    points, vals, lo_hi = make_points(z_orbit, ref, axes, n, seed, beats, tol, ranges,
                                      params_file, extra)
    results = run_sweep(evaluate, points, cache_dir, workers=workers, desc='roa',
                        progress=progress, version=VERSION)
    status = [r.get('status', 'error') for r in results]
    counts = {s: status.count(s) for s in ('converged', 'not_converged', 'diverged', 'error')}
    orbit_disp = [float(z_orbit[BODY.index(a)] * UNITS[a][1]) for a in axes]
    return {'axes': list(axes), 'units': [UNITS[a][0] for a in axes], 'n': len(points),
            'seed': seed, 'beats': beats, 'tol': tol, 'window': [list(w) for w in lo_hi],
            'orbit_section': z_orbit[:8].tolist(), 'orbit_axes': orbit_disp,
            'orbit_beat_means': ref.tolist(), 'counts': counts,
            'fraction_converged': counts['converged'] / max(1, len(points)),
            'points': [{'values': list(map(float, v)), **r} for v, r in zip(vals, results)]}


def plot(study: dict, path) -> Path:
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7, 5.5), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    colors = {'converged': 'tab:green', 'not_converged': 'tab:orange', 'diverged': 'tab:red',
              'error': 'gray'}
    names = {'converged': 'converges to the orbit', 'not_converged': 'not converged',
             'diverged': 'diverged / tumbled', 'error': 'error'}
    vals = np.array([p['values'] for p in study['points']]).reshape(-1, 2)
    st = np.array([p.get('status', 'error') for p in study['points']])
    for s, c in colors.items():
        m = st == s
        if m.any():
            ax.scatter(vals[m, 0], vals[m, 1], s=18, c=c, label=f'{names[s]} ({m.sum()})',
                       edgecolors='none')
    ax.plot(*study['orbit_axes'], marker='*', ms=16, color='k', ls='none',
            label='straight periodic orbit (section)')
    a, b = study['axes']
    ua, ub = study['units']
    ax.set_xlabel(f'{LABELS[a]} [{ua}] at the beat start')
    ax.set_ylabel(f'{LABELS[b]} [{ub}] at the beat start')
    ax.set_title(f'Region of attraction, straight flapping flight: {study["n"]} seeded ICs, '
                 f'{study["beats"]} beats\n{100 * study["fraction_converged"]:.0f}% converge '
                 f'(beat-mean distance < {study["tol"]}); other states on the orbit',
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='best')
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    FigureCanvasAgg(fig).print_png(str(path))
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=None,
                    help='output directory (default runs/roa of the workspace)')
    ap.add_argument('--n', type=int, default=200, help='number of initial conditions')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--scheduler', default=None, metavar='ADDRESS',
                    help='run the sweep on this running dask scheduler (default: a local '
                         'cluster of --workers processes; also CPG_DASK_SCHEDULER)')
    ap.add_argument('--axes', nargs=2, default=['u', 'pitch'], choices=BODY,
                    help='the two perturbed body states (default u pitch)')
    ap.add_argument('--range-a', nargs=2, type=float, default=None,
                    help='window of the first axis, display units (default orbit +- half width)')
    ap.add_argument('--range-b', nargs=2, type=float, default=None)
    ap.add_argument('--beats', type=int, default=100, help='wingbeats flown per point')
    ap.add_argument('--tol', type=float, default=0.1, help='convergence distance')
    ap.add_argument('--params-file', default=None, help='flight_controller.yaml')
    a = ap.parse_args(argv)
    use_scheduler(a.scheduler)
    from ..command_line import default_out
    out = Path(a.out) if a.out else default_out('roa')
    out.mkdir(parents=True, exist_ok=True)
    study = run(tuple(a.axes), a.n, a.seed, a.beats, a.tol, a.workers, out / 'cache',
                [a.range_a, a.range_b], a.params_file)
    (out / 'roa.json').write_text(json.dumps(study, indent=1))
    png = plot(study, out / 'roa.png')
    c = study['counts']
    print(f'{study["n"]} points over {a.axes}: converged {c["converged"]}, not converged '
          f'{c["not_converged"]}, diverged {c["diverged"]}, errors {c["error"]} '
          f'({100 * study["fraction_converged"]:.1f}% converge); {png}')


if __name__ == '__main__':
    main()
