"""`cpg_montecarlo`: N flights of a scenario under wind, turbulence, gusts, sensor noise and
vehicle variation, in one process each, on dask (docs/robustness.md).

    cpg_montecarlo --scenario paper_flight --n 100 --seed 0 --turbulence light --out DIR
        [--steady E,N,U] [--gust T0,DURATION,E,N,U ...] [--sensor-noise LEVEL]
        [--sensor-channels position,...] [--sensor-delay-s D] [--vary SPREAD]
        [--vary-factors mass,span,...]
        [--duration-s T] [--scheduler ADDRESS] [--workers W]

Flight i's seeds come from numpy's SeedSequence of (seed, i, stream): stream 0 the
turbulence, 1 the sensor noise, 2 the vehicle factors; so flight i is the same whatever N,
the order the flights run in, or the machine (each flight is a sweep point: its content,
seeds and factors included, is its cache key in DIR/cache, and a rerun resumes).

Each flight is compared with the undisturbed flight of the same scenario (the nominal):
its outcome is ``ground`` (hit the ground), ``diverged`` (the simulator's speed, rate or
NaN limits), ``lost_attitude`` (the last second's roll more than 15 deg from the
nominal's), ``lost_altitude`` (ends more than 10 m below the nominal), else ``ok``; its
departure times are when the roll, the pitch first differ from the nominal's by more than
15 deg and the altitude falls 10 m below it, and ``first_departure`` the first of them; the
tracking errors are the RMS over the flight of the roll, pitch and heading differences
[deg] and of the altitude and airspeed differences [m, m/s], and the final distance from
the nominal's end point [m].

Writes DIR/montecarlo.json (the inputs; ``flights``: per flight ``index``, ``seeds``,
``factors``, ``outcome``, ``t_end_s``, ``errors``; ``success_fraction``; ``outcomes``
counts; ``tracking_error`` statistics over the flights that finished) - the same bytes for
the same command, locally or on a cluster - and the figures DIR/errors.png (error
distributions) and, with --vary, DIR/factors.png (outcome against each factor).
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np

SUCCESS_ROLL_DEG = 15.0
SUCCESS_ALTITUDE_M = 10.0
ERROR_KEYS = ('roll_rms_deg', 'pitch_rms_deg', 'heading_rms_deg', 'altitude_rms_m',
              'airspeed_rms_m_s', 'final_position_m')
_NOMINAL = {}


def flight_seeds(seed: int, index: int) -> dict:
    """Flight `index`'s seeds (turbulence, sensors, factors) from the study's seed."""
    def one(stream):
        return int(np.random.SeedSequence([int(seed), int(index), stream]).generate_state(1)[0])
    return {'wind': one(0), 'sensors': one(1), 'factors': one(2)}


def _config(point):
    from ..loop_config import config_root
    return config_root(point.get('config_dir') or None)


def build_loop(point, disturbed: bool = True):
    """The in-process loop (`loop_config.build_loop`) of the point's scenario,
    with its disturbances and vehicle factors (disturbed=False: the nominal flight)."""
    from cpg_controller.scenario import load_scenario
    from cpg_flight_sim.disturbances import Disturbances
    from cpg_flight_sim.sensors import SensorParams
    from cpg_flight_sim.variation import apply_factors
    from cpg_flight_sim.wind import Gust, WindParams

    from ..closed_loop import LoopOptions
    from ..loop_config import vehicle as config_vehicle
    from ..loop_config import build_loop as build
    cfg = _config(point)
    scenario = load_scenario(point['scenario_file'])
    vehicle = config_vehicle(cfg)
    dist = Disturbances()
    if disturbed:
        w = point['wind']
        wind = WindParams(steady_ned_m_s=tuple(w['steady_ned_m_s']),
                          turbulence=w['turbulence'], w20_m_s=w.get('w20_m_s', 0.0),
                          airspeed_m_s=w['airspeed_m_s'],
                          altitude_m=w['altitude_m'], seed=point['seeds']['wind'],
                          gusts=tuple(Gust(g[0], g[1], tuple(g[2:5])) for g in w['gusts']))
        s = point['sensors']
        sensors = SensorParams.scaled(s['level'], seed=point['seeds']['sensors'],
                                      delay_s=s['delay_s']) \
            if s['level'] > 0 or s['delay_s'] > 0 else SensorParams()
        if s.get('channels'):
            from dataclasses import replace

            from cpg_flight_sim.sensors import CHANNELS, ChannelNoise
            sensors = replace(sensors, **{c: ChannelNoise() for c in CHANNELS
                                          if c not in s['channels']})
        dist = Disturbances(wind=wind, sensors=sensors)
        vehicle = apply_factors(vehicle, point['factors'])
    return build(scenario, cfg, options=LoopOptions(record_joints=False), disturbances=dist,
                 vehicle_model=vehicle)


def _series(log):
    alt = -log.position_ned[:, 2]
    e = np.degrees(np.unwrap(log.euler, axis=0))
    speed = np.linalg.norm(log.velocity_body, axis=1)
    return log.t, alt, e, speed, log.position_ned


def _nominal(point):
    key = (point['scenario_file'], point.get('config_dir'), point['duration_s'])
    if key not in _NOMINAL:
        _NOMINAL[key] = _series(build_loop(point, disturbed=False).run(point['duration_s']))
    return _NOMINAL[key]


def fly_point(point) -> dict:
    """One Monte Carlo flight (a sweep point): its outcome and tracking errors."""
    t0, alt0, e0, v0, p0 = _nominal(point)
    log = build_loop(point).run(point['duration_s'])
    t, alt, e, v, p = _series(log)
    n = min(t.size, t0.size)
    t, alt, e, v, p = t[:n], alt[:n], e[:n], v[:n], p[:n]
    term = log.termination
    d_roll = e[:, 0] - e0[:n, 0]
    out = {'t_end_s': float(t[-1]), 'termination': term}
    out['errors'] = {
        'roll_rms_deg': float(np.sqrt(np.mean(d_roll ** 2))),
        'pitch_rms_deg': float(np.sqrt(np.mean((e[:, 1] - e0[:n, 1]) ** 2))),
        'heading_rms_deg': float(np.sqrt(np.mean((e[:, 2] - e0[:n, 2]) ** 2))),
        'altitude_rms_m': float(np.sqrt(np.mean((alt - alt0[:n]) ** 2))),
        'airspeed_rms_m_s': float(np.sqrt(np.mean((v - v0[:n]) ** 2))),
        'final_position_m': float(np.linalg.norm(p[-1] - p0[n - 1])),
    }
    d_pitch = e[:, 1] - e0[:n, 1]

    def first(mask):
        idx = np.flatnonzero(mask)
        return float(t[idx[0]]) if idx.size else None
    dep = {'roll': first(np.abs(d_roll) > SUCCESS_ROLL_DEG),
           'pitch': first(np.abs(d_pitch) > SUCCESS_ROLL_DEG),
           'altitude': first(alt < alt0[:n] - SUCCESS_ALTITUDE_M)}
    out['departure_s'] = dep
    times = {k: v for k, v in dep.items() if v is not None}
    out['first_departure'] = min(times, key=lambda k: (times[k], k)) if times else 'none'
    last = t >= t[-1] - 1.0
    if term:
        out['outcome'] = 'ground' if 'ground' in term else 'diverged'
    elif np.max(np.abs(d_roll[last])) > SUCCESS_ROLL_DEG:
        out['outcome'] = 'lost_attitude'
    elif alt[-1] < alt0[n - 1] - SUCCESS_ALTITUDE_M:
        out['outcome'] = 'lost_altitude'
    else:
        out['outcome'] = 'ok'
    return out


def make_points(args, scenario_file, scenario) -> list:
    from cpg_flight_sim.variation import FACTORS, sample_factors
    init = scenario.initial_state or {}
    alt = -float(init.get('position_ned_m', [0.0, 0.0, -30.0])[2])
    speed = float(np.linalg.norm(init.get('velocity_body_m_s', [5.0, 0.0, 0.0])))
    e, n_, u = args.steady
    gusts = [[g[0], g[1], g[3], g[2], -g[4]] for g in args.gust]          # ENU -> NED
    names = tuple(args.vary_factors) if args.vary_factors else FACTORS
    points = []
    for i in range(args.n):
        seeds = flight_seeds(args.seed, i)
        factors = sample_factors(np.random.default_rng(seeds['factors']), args.vary, names) \
            if args.vary > 0 else {}
        points.append({
            'index': i, 'scenario_file': str(scenario_file), 'duration_s': args.duration_s,
            'config_dir': str(args.config_dir) if args.config_dir else None, 'seeds': seeds,
            'wind': {'steady_ned_m_s': [n_, e, -u], 'turbulence': args.turbulence,
                     **({'w20_m_s': args.w20_m_s} if args.w20_m_s > 0 else {}),
                     'airspeed_m_s': max(speed, 1.0), 'altitude_m': alt, 'gusts': gusts},
            'sensors': dict({'level': args.sensor_noise, 'delay_s': args.sensor_delay_s},
                            **({'channels': list(args.sensor_channels)}
                               if args.sensor_channels else {})),
            'factors': factors})
    return points


def summarize(flights) -> dict:
    outcomes = {}
    for f in flights:
        outcomes[f['outcome']] = outcomes.get(f['outcome'], 0) + 1
    done = [f for f in flights if f['outcome'] not in ('ground', 'diverged')]
    stats = {}
    for k in ERROR_KEYS:
        vals = np.array([f['errors'][k] for f in done])
        if vals.size:
            stats[k] = {'mean': float(vals.mean()), 'median': float(np.median(vals)),
                        'p95': float(np.percentile(vals, 95)), 'max': float(vals.max())}
    ok = outcomes.get('ok', 0)
    first = {}
    for f in flights:
        if f['outcome'] != 'ok':
            first[f['first_departure']] = first.get(f['first_departure'], 0) + 1
    return {'success_fraction': ok / len(flights) if flights else math.nan,
            'outcomes': dict(sorted(outcomes.items())), 'tracking_error': stats,
            'tracking_error_over': len(done),
            'first_departure_of_failed': dict(sorted(first.items()))}


def run(args) -> dict:
    from cpg_controller.scenario import load_scenario

    from ..sweep import run_sweep
    from ..loop_config import config_root, scenario_path
    cfg = config_root(args.config_dir or None)
    scenario_file = scenario_path(args.scenario, cfg)
    scenario = load_scenario(str(scenario_file))
    if args.duration_s is None:
        args.duration_s = float(scenario.duration_s)
    points = make_points(args, scenario_file, scenario)
    nominal = build_loop(dict(points[0], duration_s=args.duration_s),
                         disturbed=False).run(args.duration_s)
    if nominal.termination:
        raise ValueError(f'the undisturbed flight of {scenario.name} ends at '
                         f't = {nominal.t[-1]:.2f} s ({nominal.termination}): no reference '
                         'to judge disturbed flights against')
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = run_sweep(fly_point, points, out / 'cache', workers=args.workers,
                        desc=f'montecarlo {scenario.name}', scheduler=args.scheduler,
                        version='montecarlo-2')
    flights = []
    for p, r in zip(points, results):
        if 'error' in r:
            raise RuntimeError(f'flight {p["index"]} failed to run: {r["error"]}\n'
                               f'{r.get("traceback", "")}')
        flights.append(dict({'index': p['index'], 'seeds': p['seeds'],
                             'factors': p['factors']}, **r))
    study = {'scenario': scenario.name, 'scenario_file': str(scenario_file), 'n': args.n,
             'seed': args.seed, 'duration_s': args.duration_s,
             'disturbances': {'turbulence': args.turbulence, 'w20_m_s': args.w20_m_s,
                              'steady_enu_m_s': args.steady,
                              'gusts_enu': args.gust, 'sensor_noise': args.sensor_noise,
                              'sensor_delay_s': args.sensor_delay_s,
                              'sensor_channels': list(args.sensor_channels or []),
                              'vary': args.vary,
                              'vary_factors': list(args.vary_factors or []),
                              'turbulence_airspeed_m_s': points[0]['wind']['airspeed_m_s']
                              if points else None,
                              'turbulence_altitude_m': points[0]['wind']['altitude_m']
                              if points else None},
             'success_criteria': {'roll_deg': SUCCESS_ROLL_DEG,
                                  'altitude_m': SUCCESS_ALTITUDE_M},
             **summarize(flights), 'flights': flights}
    (out / 'montecarlo.json').write_text(json.dumps(study, indent=1, sort_keys=True) + '\n')
    figures(study, out)
    return study


def figures(study, out: pathlib.Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    flights = study['flights']
    done = [f for f in flights if f['outcome'] not in ('ground', 'diverged')]
    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    for ax, k in zip(axes.flat, ERROR_KEYS):
        vals = [f['errors'][k] for f in done]
        if vals:
            ax.hist(vals, bins=min(30, max(5, len(vals) // 4)), color='C0')
        ax.set_xlabel(k)
        ax.set_ylabel('flights')
    fig.suptitle(f"{study['scenario']}: tracking error against the nominal flight "
                 f"({len(done)} of {len(flights)} finished; success "
                 f"{study['success_fraction']:.2f})")
    fig.tight_layout()
    fig.savefig(out / 'errors.png', dpi=90)
    plt.close(fig)
    if any(f['factors'] for f in flights):
        names = sorted({n for f in flights for n in f['factors']})
        cols = 4
        rows = -(-len(names) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(12, 2.8 * rows), squeeze=False)
        colors = {'ok': 'C2', 'lost_attitude': 'C1', 'lost_altitude': 'C4', 'ground': 'C3',
                  'diverged': 'k'}
        for ax, name in zip(axes.flat, names):
            for oc, c in colors.items():
                sel = [f for f in flights if f['outcome'] == oc]
                if sel:
                    ax.scatter([f['factors'][name] for f in sel],
                               [f['errors']['roll_rms_deg'] for f in sel], s=10, c=c,
                               label=oc)
            ax.set_xlabel(f'{name} factor')
            ax.set_ylabel('roll RMS error [deg]')
        axes.flat[0].legend(fontsize=7)
        for ax in list(axes.flat)[len(names):]:
            ax.axis('off')
        fig.tight_layout()
        fig.savefig(out / 'factors.png', dpi=90)
        plt.close(fig)


def _floats(n):
    def parse(text):
        try:
            v = [float(x) for x in text.split(',')]
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r}: {n} comma-separated numbers')
        if len(v) != n or not all(math.isfinite(x) for x in v):
            raise argparse.ArgumentTypeError(f'{text!r}: {n} comma-separated finite numbers')
        return v
    return parse


def parser() -> argparse.ArgumentParser:
    from cpg_flight_sim.variation import FACTORS
    ap = argparse.ArgumentParser(prog='cpg_montecarlo', description=__doc__.split('\n')[0])
    ap.add_argument('--scenario', default='paper_flight', help='scenario name or file')
    ap.add_argument('--n', type=int, default=100, help='flights')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--turbulence', default='none',
                    choices=('none', 'light', 'moderate', 'severe'))
    ap.add_argument('--w20-m-s', type=float, default=0.0, metavar='W20',
                    help='turbulence intensity as W20 [m/s] (sigma_w = 0.1 W20), instead of '
                         "--turbulence's level")
    ap.add_argument('--steady', type=_floats(3), default=[0.0, 0.0, 0.0], metavar='E,N,U',
                    help='steady wind, world ENU [m/s]')
    ap.add_argument('--gust', type=_floats(5), action='append', default=[],
                    metavar='T0,DURATION,E,N,U', help='a 1-cosine gust [s, s, m/s ENU]')
    ap.add_argument('--sensor-noise', type=float, default=0.0, metavar='LEVEL',
                    help='sensor noise level (1.0: the nominal set of docs/robustness.md)')
    ap.add_argument('--sensor-channels', type=lambda s: s.split(','), default=None,
                    help='only these channels noisy (position,velocity,attitude,gyro,accel)')
    ap.add_argument('--sensor-delay-s', type=float, default=0.0)
    ap.add_argument('--vary', type=float, default=0.0, metavar='SPREAD',
                    help='vehicle factors uniform in [1 - SPREAD, 1 + SPREAD]')
    ap.add_argument('--vary-factors', type=lambda s: s.split(','), default=None,
                    help=f'which factors (default all: {",".join(FACTORS)})')
    ap.add_argument('--duration-s', type=float, default=None)
    ap.add_argument('--scheduler', default=None, help='a running dask scheduler address')
    ap.add_argument('--workers', type=int, default=None, help='local worker processes')
    ap.add_argument('--config-dir', default=None)
    ap.add_argument('--out', required=True)
    return ap


def main(argv=None) -> int:
    from ..command_line import JobError
    args = parser().parse_args(argv)
    if args.n < 1:
        print('cpg_montecarlo: --n must be >= 1', file=sys.stderr)
        return 2
    try:
        from cpg_flight_sim.variation import FACTORS
        from cpg_flight_sim.sensors import CHANNELS
        bad_ch = [c for c in (args.sensor_channels or []) if c not in CHANNELS]
        if bad_ch:
            raise ValueError(f'unknown --sensor-channels {bad_ch}; accepted: '
                             f'{", ".join(CHANNELS)}')
        bad = [f for f in (args.vary_factors or []) if f not in FACTORS]
        if bad:
            raise ValueError(f'unknown --vary-factors {bad}; accepted: {", ".join(FACTORS)}')
        t0 = time.monotonic()
        study = run(args)
    except (ValueError, RuntimeError, JobError) as exc:
        print(f'cpg_montecarlo: {exc}', file=sys.stderr)
        return 1
    oc = ', '.join(f'{k} {v}' for k, v in study['outcomes'].items())
    print(f"{study['scenario']}: {study['n']} flights, success fraction "
          f"{study['success_fraction']:.3f} ({oc}); {time.monotonic() - t0:.0f} s wall; "
          f"{pathlib.Path(args.out) / 'montecarlo.json'}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
