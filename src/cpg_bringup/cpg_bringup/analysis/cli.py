"""`cpg_analysis`: the analyses from the command line, on any flight.

    cpg_analysis figures  SOURCE --out DIR          all FlightLog figures as PNGs
    cpg_analysis metrics  SOURCE [--window NAME:T0:T1 ...]   JSON summary (SI and deg)
    cpg_analysis fit      SOURCE --signal u --t0 T  per-wingbeat max/min/mean and
                                                     second-order fits (JSON + PNG)
    cpg_analysis spectra  SOURCE --signal u --before A:B --after C:D
                                                     steady-state means and FFT peaks
    cpg_analysis split-cycle --out DIR               Fig. 4: split cycle by Eq. 3 and by
                                                     the pattern layer, measured periods
    cpg_analysis slow-dynamics --out DIR [--seed 0]  Fig. 8: steps and ramps of frequency
                                                     and Delta_0, per-beat fits after each
    cpg_analysis sweep-bias --out DIR --biases ...   Fig. 9: eigenvalues and steady states
                                                     vs Delta_0 (parallel, cached sweep)

The last three run their own flights in-process (paper_runs.py) unless given a
source; SOURCE is one of: --npz FILE (FlightLog.save_npz), --recording PATH (a
recording, through cpg_bringup.flightlog.from_recording), --scenario NAME|YAML
[--duration S] [--config-dir DIR] (flown in one process from the config files, as
make run's in-process flight, with a progress bar), --demo (a synthetic log with
known answers, see analysis/synthetic.py). Outputs go to runs/analysis/<command>/
of the workspace unless --out says otherwise.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
import sys

import numpy as np

from ..command_line import default_out
from ..flightlog import FlightLog
from . import slow_dynamics as sd

SIGNALS = sd.LOG_SIGNALS


def _span(text: str):
    try:
        a, b = (float(v) for v in text.split(':'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: expected T0:T1 in seconds') from None
    if not b > a:
        raise argparse.ArgumentTypeError(f'{text!r}: T1 must be greater than T0')
    return a, b


def _named_span(text: str):
    name, _, rest = text.partition(':')
    if not name or not rest:
        raise argparse.ArgumentTypeError(f'{text!r}: expected NAME:T0:T1')
    return name, _span(rest)


def _add_source(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group('flight source (one of)')
    x = g.add_mutually_exclusive_group(required=True)
    x.add_argument('--npz', type=Path, help='a FlightLog saved with FlightLog.save_npz')
    x.add_argument('--recording', type=Path, help='a recording (bag directory or .mcap)')
    x.add_argument('--scenario', help='fly this scenario in-process from config/, as make run '
                   'does: a name in config/scenarios/ or a YAML file')
    x.add_argument('--demo', action='store_true', help='a synthetic flight (known answers)')
    g.add_argument('--duration', type=float, default=None,
                   help='with --scenario: simulated seconds (default the scenario\'s)')
    g.add_argument('--config-dir', type=Path, default=None,
                   help='with --scenario: the config folder (default: found, as make run)')
    g.add_argument('--save-npz', type=Path, default=None,
                   help='also save the loaded/flown FlightLog here')


def load_log(args) -> FlightLog:
    """The FlightLog named by the source options (see the module docstring)."""
    if args.npz is not None:
        log = FlightLog.load_npz(args.npz)
    elif args.recording is not None:
        try:
            from ..flightlog import from_recording
        except ImportError:
            raise SystemExit('cpg_analysis: this build has no recording -> FlightLog '
                             'converter (cpg_bringup.flightlog.from_recording); use --npz') \
                from None
        try:
            log = from_recording(args.recording)
        except (FileNotFoundError, ValueError) as error:
            raise SystemExit(f'cpg_analysis: --recording {args.recording}: '
                             f'{" ".join(str(error).split())}') from None
    elif args.scenario is not None:
        log = _fly_scenario(args)
    else:
        from .synthetic import synthetic_flight
        log = synthetic_flight()
    if getattr(args, 'save_npz', None) is not None:
        args.save_npz.parent.mkdir(parents=True, exist_ok=True)
        log.save_npz(args.save_npz)
    return log


def _fly_scenario(args) -> FlightLog:
    """--scenario NAME|FILE flown in one process from the config files, as make run's
    in-process flight (--duration shortens it)."""
    from cpg_controller.scenario import load_scenario

    from ..command_line import UnknownScenario, scenario_path
    from ..loop_config import config_root, fly_in_process
    try:
        config_dir = config_root(getattr(args, 'config_dir', None) or None)
        scenario = load_scenario(scenario_path(args.scenario, config_dir))
    except (UnknownScenario, FileNotFoundError, ValueError) as error:
        raise SystemExit(f'cpg_analysis: --scenario: {" ".join(str(error).split())}') from None
    if args.duration is not None:
        if not args.duration > 0.0:
            raise SystemExit(f'cpg_analysis: --duration {args.duration:g}: give a positive '
                             'number of simulated seconds')
        scenario = dataclasses.replace(scenario, duration_s=float(args.duration))
    log, _ = fly_in_process(scenario, config_dir)
    return log


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, complex):
        return [o.real, o.imag]
    raise TypeError(type(o).__name__)


def _print_json(obj, path: Path | None = None) -> None:
    text = json.dumps(obj, indent=2, default=_json_default)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + '\n')
    print(text)


def cmd_figures(args) -> int:
    """Write the FlightLog figures into --out."""
    from . import figures as fg
    log = load_log(args)
    out = args.out
    todo = {'body_states': fg.body_states, 'cpg_outputs': fg.cpg_outputs,
            'wingtip': fg.wingtip, 'flight_path_3d': fg.flight_path_3d,
            'ground_track': fg.ground_track}
    names = args.only or list(todo)
    for name in names:
        if name not in todo:
            raise SystemExit(f'cpg_analysis figures: unknown figure {name!r}; '
                             f'choose from {", ".join(todo)}')
        print(todo[name](log, out / f'{name}.png'))
    return 0


def cmd_metrics(args) -> int:
    """Print (and optionally write) the metrics summary as JSON."""
    from . import metrics
    log = load_log(args)
    windows = dict(args.window or [])
    _print_json(metrics.summary(log, windows=windows, ground_altitude_m=args.ground_altitude,
                                final_window_s=args.final_window), args.json)
    return 0


def _signal(log: FlightLog, name: str):
    try:
        return sd.log_signal(log, name)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None


def _event_time(log: FlightLog, label: str) -> float:
    for t, text in log.events:
        if text == label:
            return float(t)
    raise SystemExit(f'no event {label!r} in the log; events: '
                     + ', '.join(f'{t:g} s {s!r}' for t, s in log.events))


def cmd_fit(args) -> int:
    """Per-wingbeat extraction and fits of one signal: JSON, PNG, a line per set."""
    from . import figures as fg
    log = load_log(args)
    t, y, label, unit, scale = _signal(log, args.signal)
    t0 = args.t0 if args.t0 is not None else _event_time(log, args.event)
    try:
        res = sd.fit_flight_signal(log, args.signal, t0, t1=args.t1, beats=args.beats,
                                   r2_min=args.r2_min)
    except ValueError as exc:
        raise SystemExit(f'cpg_analysis fit: {exc}') from None
    stats, fits, source = res['stats'], res['fits'], res['beats_from']
    out = args.out
    png = fg.slow_dynamics_fit(t, y, stats, fits, out / f'fit_{args.signal}.png', t0,
                               ylabel=f'{label} [{unit}]', scale=scale,
                               title=f'Slow dynamics of {label} after t0 = {t0:g} s '
                                     f'(wingbeats from the {source})')
    result = {'signal': args.signal, 't0_s': t0, 'n_beats': len(stats),
              'beats_from': source, 'figure': str(png),
              'fits': {k: f.to_dict() for k, f in fits.items()}}
    _print_json(result, out / f'fit_{args.signal}.json')
    for k, f in fits.items():
        state = 'ok' if f.success else f'FAILED ({f.reason})'
        print(f'{k:>4}: eigenvalues {np.round(f.eigenvalues, 4)} 1/s, y_ss {f.y_ss:.5g}, '
              f'R^2 {f.r2:.4f}: {state}', file=sys.stderr)
    return 0 if all(f.success for f in fits.values()) or not args.strict else 1


def cmd_spectra(args) -> int:
    """Steady-state means and FFT peaks before and after a change, as JSON."""
    log = load_log(args)
    t, y, label, unit, scale = _signal(log, args.signal)
    r = sd.before_after(t, y, args.before, args.after, n_peaks=args.peaks)
    for side in ('before', 'after'):
        r[side].pop('freq_hz')
        r[side].pop('amplitude')
    r['signal'] = args.signal
    r['unit'] = 'SI (rad, m, s)'
    _print_json(r, args.json)
    return 0


def _floats(text: str):
    try:
        return tuple(float(v) for v in text.split(':'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: expected A:B') from None


def _jsonable(obj):
    """Drop numpy arrays of waveforms and private ('_') entries before writing JSON."""
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()
                if not str(k).startswith('_') and not isinstance(v, np.ndarray)}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


def _write_json(obj, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(obj), indent=2, default=_json_default) + '\n')
    return path


def cmd_split_cycle(args) -> int:
    """Fig. 4: both split-cycle methods (or a recording's flap commands), periods measured."""
    from . import figures as fg
    from . import paper_runs as pr
    out = args.out
    if args.recording is not None:
        try:
            res = pr.recording_split_cycle(args.recording, t0=args.t0, t1=args.t1)
        except (ValueError, KeyError) as exc:
            raise SystemExit(f'cpg_analysis split-cycle: {exc}') from None
        exp = res.get('expected_period_s')
        print(f'recording {args.recording}, window {res["t0_s"]:.3f}-{res["t1_s"]:.3f} s'
              + (f', expected period 1/f = {exp:.6f} s' if exp else ''))
        bad = False
        for j, r in res['joints'].items():
            m = r['measured']
            err = m.get('period_error_rel', math.nan)
            bad |= not abs(err) <= args.tolerance
            print(f'{j:>10}: T = {m["period_s"]:.6f} s (std {m["period_std_s"]:.1e}, '
                  f'{m["n_periods"]} periods, error {100 * err:+.4f} %), falling '
                  f'{m["falling_s"]:.5f} s, rising {m["rising_s"]:.5f} s')
        print(pr.recording_split_cycle_figure(res, out / 'split_cycle_recording.png'))
        print(_write_json(res, out / 'split_cycle_recording.json'))
        return 1 if bad and exp else 0
    try:
        res = pr.split_cycle_run(args.frequency_hz, args.fraction, args.periods, args.dt,
                                 smooth=not args.exact_pattern)
    except ValueError as exc:
        raise SystemExit(f'cpg_analysis split-cycle: {exc}') from None
    e = res['expected']
    print(f'frequency {args.frequency_hz:g} Hz, omega {res["omega_rad_s"]:.6f} rad/s, '
          f'falling fraction {args.fraction:g}, delta {res["delta_rad_s"]:.6f} rad/s')
    print(f'expected: 2 pi / omega = {e["period_s"]:.9f} s, falling {e["falling_s"]:.6f} s, '
          f'rising {e["rising_s"]:.6f} s')
    bad = False
    for name, label in (('switching', 'frequency switching (Eq. 3)'),
                        ('pattern', 'pattern layer' + (' (exact)' if args.exact_pattern
                                                       else ' (smooth warp)'))):
        m = res[name]['measured']
        bad |= not abs(m['period_error_rel']) <= args.tolerance
        print(f'{label:>30}: T = {m["period_s"]:.9f} s (std {m["period_std_s"]:.1e} s over '
              f'{m["n_periods"]} periods, error {m["period_error_rel"]:+.2e}), falling '
              f'{m["falling_s"]:.6f} s, rising {m["rising_s"]:.6f} s')
    png = fg.split_cycle(res['switching']['t'], res['switching']['y'], res['pattern']['t'],
                         res['pattern']['y'], out / 'split_cycle.png',
                         expected_period_s=e['period_s'],
                         title=f'Split-cycle waveform (Fig. 4): right flap at '
                               f'{args.frequency_hz:g} Hz, falling fraction {args.fraction:g}')
    print(png)
    print(_write_json(res, out / 'split_cycle.json'))
    return 1 if bad else 0


def _slow_source(args):
    """(log, changes, meta) for slow-dynamics: a given log, or the generated in-process flight."""
    from . import paper_runs as pr
    meta = {}
    if args.npz is not None or args.recording is not None or args.scenario is not None:
        args.demo = False
        args.duration = getattr(args, 'duration', None)
        log = load_log(args)
        try:
            changes = pr.changes_from_events(log.events, labels=args.event)
        except ValueError as exc:
            raise SystemExit(f'cpg_analysis slow-dynamics: {exc}') from None
        if not changes:
            raise SystemExit('cpg_analysis slow-dynamics: no change events in the log '
                             "(labels with ' step ' or ' ramp '; give --event LABEL); events: "
                             + ', '.join(f'{t:g} s {s!r}' for t, s in log.events))
        meta['source'] = str(args.npz or args.recording or args.scenario)
        return log, changes, meta
    from ..loop_config import config_root
    cdir = config_root(args.config_dir or None)
    rng = np.random.default_rng(args.seed)
    schedules, duration = pr.slow_dynamics_schedules(
        rng, settle_s=args.settle, hold_s=args.hold, f_step_hz=args.f_step_hz,
        bias_step_deg=args.bias_step_deg, ramp_s=args.ramp_s, inputs=args.inputs,
        kinds=args.kinds)
    scenario = pr.slow_dynamics_scenario(schedules, duration)
    log, wall = pr.fly_scenario_mapping(scenario, cdir)
    if args.save_npz is not None:
        args.save_npz.parent.mkdir(parents=True, exist_ok=True)
        log.save_npz(args.save_npz)
    changes = pr.changes_from_events(log.events)
    meta.update(source='in-process', config_dir=str(cdir), config_hash=pr.config_hash(cdir),
                seed=args.seed, wall_s=wall, scenario=scenario,
                schedules=[sch.to_dict() for _, sch in schedules])
    print(f'flew {duration:.2f} s in {wall:.1f} s wall (seed {args.seed}); changes: '
          + '; '.join(f'{c[0]} at {c[1]:.3f} s' for c in changes), file=sys.stderr)
    return log, changes, meta


def cmd_slow_dynamics(args) -> int:
    """Section IV / Fig. 8: per-wingbeat fits after each step and ramp; JSON, PNGs, a table."""
    from . import figures as fg
    from . import paper_runs as pr
    for s in args.signal:
        if s not in SIGNALS:
            raise SystemExit(f'unknown signal {s!r}; choose from {", ".join(SIGNALS)}')
    log, changes, meta = _slow_source(args)
    entries = pr.analyse_changes(log, changes, signals=args.signal, r2_min=args.r2_min,
                                 settle_s=args.settle, lateral_limit_deg=args.lateral_limit)
    out = args.out
    pngs = []
    for k, e in enumerate(entries):
        prev_end = entries[k - 1]['t_end_s'] if k else 0.0
        lo = max(prev_end, e['t_start_s'] - 0.25 * (e['fit_until_s'] - e['t_end_s']))
        for s, res in e['_result'].items():
            t, y, label, unit, scale = sd.log_signal(log, s)
            m = (t >= lo) & (t <= e['fit_until_s'])
            st = res['stats']
            keep = (st.t_start >= lo) & (st.t_end <= e['fit_until_s'])
            st = sd.WingbeatStats(*(getattr(st, f)[keep] for f in (
                't', 't_start', 't_end', 'max', 'min', 'mean', 't_max', 't_min')))
            # curves from the first fitted beat: before it a fast (often unresolved)
            # eigenvalue extrapolates far off the data and would set the axis range
            i = np.flatnonzero(st.t_start >= e['t_end_s'] - 1e-9)
            t_draw = (float(max(st.t_max[i[0]], st.t_min[i[0]], st.t[i[0]])) if len(i)
                      else e['t_end_s'])
            png = fg.slow_dynamics_fit(
                t[m], y[m], st, res['fits'], out / f'slow_{k}_{s}.png', t_draw,
                ylabel=f'{label} [{unit}]', scale=scale,
                title=f'{label} after {e["label"]} at {e["t_start_s"]:.2f} s: fits from '
                      f'{e["t_end_s"]:.2f} s, drawn from the first fitted beat ({t_draw:.2f} s)')
            e['signals'][s]['figure'] = str(png)
            pngs.append(png)
    for line in pr.fit_lines(entries):
        print(line)
    n_fail = sum(not rec['fits'][k]['success'] if 'fits' in rec else 1
                 for e in entries for rec in e['signals'].values() for k in ('max', 'min', 'mean'))
    n_all = sum(3 for e in entries for _ in e['signals'])
    n_lat = sum(not e['lateral_ok'] for e in entries)
    print(f'{n_all - n_fail} of {n_all} fits ok, {n_fail} failed (reasons above)'
          + (f'; {n_lat} of {len(entries)} windows with a lateral divergence' if n_lat else ''))
    for e in entries:
        for s, rec in e['signals'].items():
            ba = rec.get('before_after', {})
            if 'delta_mean' in ba:
                print(f"{e['label']}: {s} steady-state mean {ba['before']['mean']:.5g} -> "
                      f"{ba['after']['mean']:.5g} (SI), FFT peaks after "
                      + ', '.join(f'{f:.3g} Hz' for f, _ in ba['after']['peaks_hz_amp']))
    result = dict(meta, signals=list(args.signal), changes=entries,
                  n_fits=n_all, n_failed=n_fail, n_lateral_divergent=n_lat, figures=[str(p) for p in pngs])
    print(_write_json(result, out / 'slow_dynamics.json'))
    return 1 if args.strict and (n_fail or n_lat) else 0


def cmd_sweep_bias(args) -> int:
    """Fig. 9: one flight per Delta_0 through run_sweep (cached in OUT/cache), fits, figure."""
    from . import figures as fg
    from . import paper_runs as pr
    from ..sweep import is_failure, run_sweep
    for s in args.signal:
        if s not in pr.SIGNAL_AXES:
            raise SystemExit(f'sweep-bias signals: {", ".join(pr.SIGNAL_AXES)}; got {s!r}')
    points = pr.sweep_points(args.biases, change=args.change, step_deg=args.step_deg,
                             step_hz=args.step_hz, settle_s=args.settle, record_s=args.record,
                             signals=args.signal, config_dir=args.config_dir,
                             r2_min=args.r2_min, lateral_limit_deg=args.lateral_limit)
    out = args.out
    results = run_sweep(pr.bias_point, points, out / 'cache', workers=args.workers,
                        desc='Delta_0 sweep', progress=not args.no_progress,
                        version=pr.SWEEP_VERSION)
    bias_rad = np.radians(args.biases)
    signals = [(s, *pr.SIGNAL_AXES[s]) for s in args.signal]
    what = (f'step of {args.step_deg:g} deg into Delta_0' if args.change == 'bias'
            else f'frequency step of {args.step_hz:g} Hz at Delta_0')
    png = fg.sweep_eigenvalues(bias_rad, results, out / 'fig9_sweep.png', signals=signals,
                               bias_label='Delta_0, flapping/lead-lag phase bias [deg]',
                               title=f'Slow dynamics vs Delta_0 (Fig. 9): {what}, '
                                     f'fits from the change over {args.record:g} s')
    png_slow = pr.slow_modes_figure(
        args.biases, results, out / 'fig9_slow_modes.png', signals=args.signal,
        title=f'Slowest eigenvalue and steady state vs Delta_0: {what}')
    table = []
    n_fail = 0
    for b, r in zip(args.biases, results):
        if is_failure(r):
            n_fail += 3 * len(args.signal)
            print(f'Delta_0 {b:g} deg: sweep point FAILED: {r["error"]}')
            table.append({'bias_deg': b, 'error': r['error']})
            continue
        row = {'bias_deg': b, 'flight': r.get('flight', {})}
        for s in args.signal:
            row[s] = {}
            for k in ('max', 'min', 'mean'):
                f = sd.SecondOrderFit.from_dict(r[s][k])
                n_fail += not f.success
                row[s][k] = {'eigenvalues': [[z.real, z.imag] for z in f.eigenvalues],
                             'kind': f.kind, 'y_ss': f.y_ss, 'r2': f.r2, 'nrmse': f.nrmse,
                             'eig_rel_std': list(f.eig_rel_std), 'success': f.success,
                             'reason': f.reason}
                print(f'Delta_0 {b:7g} deg {s:>5} {k:>4}: {pr.eig_str(f)}  y_ss {f.y_ss:.5g}  '
                      f'R^2 {f.r2:.4f}  ' + ('ok' if f.success else f'FAILED ({f.reason})'))
        table.append(row)
    n_all = 3 * len(args.signal) * len(args.biases)
    print(f'{n_all - n_fail} of {n_all} fits ok; figures {png}, {png_slow}')
    for s in args.signal:
        for k in ('max', 'min', 'mean'):
            vals = []
            for b, r in zip(args.biases, results):
                if not is_failure(r):
                    lam, rel = pr.slowest(r[s][k])
                    ok = r[s][k]['success']
                    vals.append(f'{b:g}: {lam.real:.3f}' + ('' if ok else '(x)'))
            print(f'slowest Re l [1/s] {s:>5} {k:>4}: ' + ', '.join(vals))
    summary = {'change': args.change, 'points': points, 'version': pr.SWEEP_VERSION,
               'figure': str(png), 'figure_slow_modes': str(png_slow), 'n_fits': n_all, 'n_failed': n_fail, 'table': table}
    print(_write_json(summary, out / 'sweep_bias.json'))
    return 1 if args.strict and n_fail else 0


def _add_optional_source(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group('flight source (default: fly the generated schedule in-process)')
    x = g.add_mutually_exclusive_group()
    x.add_argument('--npz', type=Path, help='a FlightLog saved with FlightLog.save_npz')
    x.add_argument('--recording', type=Path, help='a recording (bag directory or .mcap)')
    x.add_argument('--scenario', help='fly this scenario in-process from config/: a name in '
                   'config/scenarios/ or a YAML file')
    g.add_argument('--event', nargs='+', default=None,
                   help="with a source: the event labels that mark the changes (default: "
                        "labels containing ' step ' or ' ramp '; a ramp's length is read "
                        "from 'over X s' in its label)")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of `cpg_analysis` and its subcommands."""
    p = argparse.ArgumentParser(prog='cpg_analysis', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest='command', required=True)
    f = sub.add_parser('figures', help='all FlightLog figures as PNGs')
    _add_source(f)
    f.add_argument('--out', type=Path, default=default_out('analysis', 'figures'),
                   help='output directory (default runs/analysis/figures)')
    f.add_argument('--only', nargs='+', help='only these figures (by function name)')
    f.set_defaults(func=cmd_figures)
    m = sub.add_parser('metrics', help='summary metrics as JSON (SI and _deg)')
    _add_source(m)
    m.add_argument('--window', type=_named_span, action='append',
                   help='NAME:T0:T1, a window for roll, yaw-rate, altitude-gain, AoA metrics')
    m.add_argument('--ground-altitude', type=float, default=None,
                   help='altitude [m] (-z NED) counted as ground contact')
    m.add_argument('--final-window', type=float, default=1.0,
                   help='seconds averaged for the final values')
    m.add_argument('--json', type=Path, default=None, help='also write the JSON here')
    m.set_defaults(func=cmd_metrics)
    t = sub.add_parser('fit', help='per-wingbeat extraction and second-order fits')
    _add_source(t)
    t.add_argument('--signal', default='u', help=f'one of {", ".join(SIGNALS)}')
    x = t.add_mutually_exclusive_group(required=True)
    x.add_argument('--t0', type=float, help='time of the change (end of a ramp) [s]')
    x.add_argument('--event', help='take t0 from the scenario event with this label')
    t.add_argument('--t1', type=float, default=None, help='end of the fitted record [s]')
    t.add_argument('--beats', choices=('flap', 'frequency'), default='flap',
                   help='wingbeat boundaries from the flap joint or the commanded frequency')
    t.add_argument('--r2-min', type=float, default=0.9, help='fits below this R^2 fail')
    t.add_argument('--strict', action='store_true', help='exit 1 if any fit failed')
    t.add_argument('--out', type=Path, default=default_out('analysis', 'fit'),
                   help='output directory (default runs/analysis/fit)')
    t.set_defaults(func=cmd_fit)
    s = sub.add_parser('spectra', help='steady-state means and FFT peaks before/after a change')
    _add_source(s)
    s.add_argument('--signal', default='u', help=f'one of {", ".join(SIGNALS)}')
    s.add_argument('--before', type=_span, required=True, help='T0:T1 window before [s]')
    s.add_argument('--after', type=_span, required=True, help='T0:T1 window after [s]')
    s.add_argument('--peaks', type=int, default=3, help='number of spectral peaks')
    s.add_argument('--json', type=Path, default=None, help='also write the JSON here')
    s.set_defaults(func=cmd_spectra)

    c = sub.add_parser('split-cycle', help='Fig. 4: split cycle by Eq. 3 and by the pattern layer')
    c.add_argument('--frequency-hz', type=float, default=9.0909, help='flapping frequency [Hz]')
    c.add_argument('--fraction', type=float, default=0.625,
                   help='share of the period in the falling half, f = omega / (2 (omega - '
                        'delta)): 0.5 <= f < 1; 0.625 = Eq. 3 with delta = 0.2 omega')
    c.add_argument('--periods', type=float, default=6.0, help='periods simulated')
    c.add_argument('--dt', type=float, default=1e-4, help='CPG integration step [s]')
    c.add_argument('--exact-pattern', action='store_true',
                   help="the pattern layer's piecewise-linear warp (Eq. 3's waveform) "
                        'instead of the smooth one')
    c.add_argument('--tolerance', type=float, default=0.01,
                   help='exit 1 if a period differs from 2 pi / omega by more (relative)')
    c.add_argument('--recording', type=Path, default=None,
                   help="measure the flap joints' /joint_commands of this recording instead")
    c.add_argument('--t0', type=float, default=None, help='with --recording: window start [s]')
    c.add_argument('--t1', type=float, default=None, help='with --recording: window end [s]')
    c.add_argument('--out', type=Path, default=default_out('analysis', 'split_cycle'),
                   help='output directory (default runs/analysis/split_cycle)')
    c.set_defaults(func=cmd_split_cycle)

    d = sub.add_parser('slow-dynamics',
                       help='Fig. 8: steps and ramps of frequency and Delta_0, per-beat fits')
    _add_optional_source(d)
    d.add_argument('--signal', nargs='+', default=['u', 'pitch', 'w'],
                   help=f'signals to fit, from {", ".join(SIGNALS)}')
    d.add_argument('--seed', type=int, default=0, help='seed of the ramp-length generator')
    d.add_argument('--inputs', nargs='+', choices=('frequency', 'bias'),
                   default=['frequency', 'bias'], help='inputs changed, in this order')
    d.add_argument('--kinds', nargs='+', choices=('step', 'ramp'), default=['step', 'ramp'],
                   help='changes per input: away from nominal, then back')
    d.add_argument('--settle', type=float, default=6.0, help='seconds before the first change')
    d.add_argument('--hold', type=float, default=9.0,
                   help='seconds between the end of one change and the next')
    d.add_argument('--f-step-hz', type=float, default=0.4, help='frequency change [Hz]')
    d.add_argument('--bias-step-deg', type=float, default=5.0, help='Delta_0 change [deg]')
    d.add_argument('--ramp-s', type=_floats, default=(0.5, 2.0),
                   help='MIN:MAX of the random ramp lengths [s]')
    d.add_argument('--r2-min', type=float, default=0.9, help='fits below this R^2 fail')
    d.add_argument('--lateral-limit', type=float, default=5.0,
                   help='|roll| [deg] beyond which a window is flagged (lateral divergence)')
    d.add_argument('--config-dir', type=Path, default=None, help='config/ (default: found)')
    d.add_argument('--save-npz', type=Path, default=None, help='also save the FlightLog here')
    d.add_argument('--strict', action='store_true', help='exit 1 if any fit failed')
    d.add_argument('--out', type=Path, default=default_out('analysis', 'slow_dynamics'),
                   help='output directory (default runs/analysis/slow_dynamics)')
    d.set_defaults(func=cmd_slow_dynamics)

    w = sub.add_parser('sweep-bias', help='Fig. 9: eigenvalues and steady states vs Delta_0')
    w.add_argument('--biases', type=float, nargs='+', default=[-200, -195, -190, -185, -180],
                   help='Delta_0 values [deg]')
    w.add_argument('--change', choices=('bias', 'frequency'), default='bias',
                   help='bias: a step of --step-deg into each Delta_0; frequency: a step of '
                        '--step-hz at each Delta_0')
    w.add_argument('--step-deg', type=float, default=5.0, help='Delta_0 step [deg]')
    w.add_argument('--step-hz', type=float, default=0.4, help='frequency step [Hz]')
    w.add_argument('--settle', type=float, default=6.0, help='seconds before the change')
    w.add_argument('--record', type=float, default=12.0, help='seconds fitted after it')
    w.add_argument('--signal', nargs='+', default=['u', 'w', 'pitch'],
                   help='signals (u, w, pitch)')
    w.add_argument('--workers', type=int, default=2, help='worker processes (1: in-process)')
    w.add_argument('--scheduler', default=None, metavar='ADDRESS',
                    help='run the sweep on this running dask scheduler (default: a local '
                         'cluster of --workers processes; also CPG_DASK_SCHEDULER)')
    w.add_argument('--r2-min', type=float, default=0.9, help='fits below this R^2 fail')
    w.add_argument('--lateral-limit', type=float, default=5.0,
                   help='|roll| [deg] beyond which a flight is a failed point')
    w.add_argument('--config-dir', type=Path, default=None, help='config/ (default: found)')
    w.add_argument('--no-progress', action='store_true', help='no progress bar')
    w.add_argument('--strict', action='store_true', help='exit 1 if any fit failed')
    w.add_argument('--out', type=Path, default=default_out('analysis', 'sweep_bias'),
                   help='output directory, the cache in OUT/cache (default '
                        'runs/analysis/sweep_bias)')
    w.set_defaults(func=cmd_sweep_bias)
    return p


def main(argv=None) -> int:
    """Entry point of the `cpg_analysis` console script."""
    args = build_parser().parse_args(argv)
    from ..sweep import use_scheduler
    use_scheduler(getattr(args, 'scheduler', None))
    return args.func(args)


if __name__ == '__main__':
    sys.exit(main())
