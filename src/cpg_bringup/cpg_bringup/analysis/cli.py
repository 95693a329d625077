"""`cpg_analysis`: the analyses from the command line, on any flight.

    cpg_analysis figures  SOURCE --out DIR          all FlightLog figures as PNGs
    cpg_analysis metrics  SOURCE [--window NAME:T0:T1 ...]   JSON summary (SI and deg)
    cpg_analysis fit      SOURCE --signal u --t0 T  per-wingbeat max/min/mean and
                                                     second-order fits (JSON + PNG)
    cpg_analysis spectra  SOURCE --signal u --before A:B --after C:D
                                                     steady-state means and FFT peaks

SOURCE is one of: --npz FILE (FlightLog.save_npz), --recording PATH (a
recording, through cpg_bringup.flightlog.from_recording), --scenario YAML
[--duration S] (the in-process closed loop, with a progress bar), --demo (a
synthetic log with known answers, see analysis/synthetic.py).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import numpy as np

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
    x.add_argument('--scenario', type=Path, help='fly this scenario YAML in-process')
    x.add_argument('--demo', action='store_true', help='a synthetic flight (known answers)')
    g.add_argument('--duration', type=float, default=None,
                   help='with --scenario: simulated seconds (default the scenario\'s)')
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
        log = from_recording(args.recording)
    elif args.scenario is not None:
        from cpg_controller.scenario import load_scenario

        from ..closed_loop import ClosedLoop
        from .progress import ProgressBar
        scenario = load_scenario(args.scenario)
        duration = args.duration if args.duration is not None else scenario.duration_s
        bar = ProgressBar(total=duration, desc=scenario.name, unit='s sim')
        try:
            log = ClosedLoop(scenario).run(duration, progress=bar)
            bar.set(log.t[-1] if len(log.t) else 0.0)
        finally:
            bar.close()
    else:
        from .synthetic import synthetic_flight
        log = synthetic_flight()
    if getattr(args, 'save_npz', None) is not None:
        args.save_npz.parent.mkdir(parents=True, exist_ok=True)
        log.save_npz(args.save_npz)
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


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of `cpg_analysis` and its subcommands."""
    p = argparse.ArgumentParser(prog='cpg_analysis', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest='command', required=True)
    f = sub.add_parser('figures', help='all FlightLog figures as PNGs')
    _add_source(f)
    f.add_argument('--out', type=Path, default=Path('figures'), help='output directory')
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
    t.add_argument('--out', type=Path, default=Path('figures'), help='output directory')
    t.set_defaults(func=cmd_fit)
    s = sub.add_parser('spectra', help='steady-state means and FFT peaks before/after a change')
    _add_source(s)
    s.add_argument('--signal', default='u', help=f'one of {", ".join(SIGNALS)}')
    s.add_argument('--before', type=_span, required=True, help='T0:T1 window before [s]')
    s.add_argument('--after', type=_span, required=True, help='T0:T1 window after [s]')
    s.add_argument('--peaks', type=int, default=3, help='number of spectral peaks')
    s.add_argument('--json', type=Path, default=None, help='also write the JSON here')
    s.set_defaults(func=cmd_spectra)
    return p


def main(argv=None) -> int:
    """Entry point of the `cpg_analysis` console script."""
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == '__main__':
    sys.exit(main())
