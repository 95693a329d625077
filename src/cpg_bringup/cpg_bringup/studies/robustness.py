"""The robustness study of docs/robustness.md: `cpg_montecarlo` under each condition, then
the page generated from the montecarlo.json files.

    python -m cpg_bringup.studies.robustness run --out runs/robustness [--n 100] [--n-scan 20]
        [--scheduler ADDRESS] [--workers W]
    python -m cpg_bringup.studies.robustness doc --out runs/robustness [--also DIR ...]

`run` flies the conditions below (each a `cpg_montecarlo` run in OUT/<condition>/; a rerun
resumes from their caches) for the main flight (config/scenarios/paper_flight.yaml); with
--commanded also the main conditions for a commanded flight (OUT/commanded/<condition>/:
the setpoint sequence `cpg_bringup.commanded` draws with seed 1, six steps in the minimum
envelope, no glide, written to
OUT/commanded_flight.yaml; cpg_montecarlo refuses it while its undisturbed flight does not
finish); `doc` writes docs/robustness.md's results section (between
its markers), the README's robustness table, the figures docs/figures/robustness_*.png
and docs/figures/dryden_psd.png, and docs/figures/robustness_summary.json (the numbers).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[4]
# (name, what, cpg_montecarlo arguments, main study: n = --n; False: --n-scan; None: one
# flight, a deterministic condition)
CONDITIONS = [
    ('light', 'light turbulence (W20 = 15 kt)', ['--turbulence', 'light'], True),
    ('moderate', 'moderate turbulence (W20 = 30 kt)', ['--turbulence', 'moderate'], True),
    ('severe', 'severe turbulence (W20 = 45 kt)', ['--turbulence', 'severe'], True),
    ('sensors', 'sensor noise, the nominal set', ['--sensor-noise', '1'], True),
    ('vary10', '+-10 % vehicle variation (all factors)', ['--vary', '0.1'], True),
    ('w20_0.5', 'turbulence W20 = 0.5 m/s', ['--w20-m-s', '0.5'], False),
    ('w20_1', 'turbulence W20 = 1 m/s', ['--w20-m-s', '1'], False),
    ('w20_2', 'turbulence W20 = 2 m/s', ['--w20-m-s', '2'], False),
    ('w20_4', 'turbulence W20 = 4 m/s', ['--w20-m-s', '4'], False),
    ('sensors_0.01', 'sensor noise, 0.01 x the nominal set', ['--sensor-noise', '0.01'], False),
    ('sensors_0.1', 'sensor noise, 0.1 x the nominal set', ['--sensor-noise', '0.1'], False),
    ('sensors_posvel', 'sensor noise, nominal set, position+velocity only',
     ['--sensor-noise', '1', '--sensor-channels', 'position,velocity'], False),
    ('sensors_attgyro_0.01', 'sensor noise, 0.01 x nominal, attitude+gyro only',
     ['--sensor-noise', '0.01', '--sensor-channels', 'attitude,gyro'], False),
    ('delay_10ms', 'sensor delay 10 ms (one control period), no noise',
     ['--sensor-delay-s', '0.01'], False),
    ('vary1', '+-1 % vehicle variation', ['--vary', '0.01'], False),
    ('vary3', '+-3 % vehicle variation', ['--vary', '0.03'], False),
    ('crosswind_0.1', 'steady crosswind 0.1 m/s (from the west)', ['--steady', '0.1,0,0'],
     None),
    ('headwind_0.1', 'steady headwind 0.1 m/s', ['--steady', '0,-0.1,0'], None),
    ('updraft_0.05', 'steady updraft 0.05 m/s', ['--steady', '0,0,0.05'], None),
    ('downdraft_0.05', 'steady downdraft 0.05 m/s', ['--steady', '0,0,-0.05'], None),
]
BEGIN = '<!-- robustness-results:begin (python -m cpg_bringup.studies.robustness doc) -->'
END = '<!-- robustness-results:end -->'


def commanded_scenario(path: pathlib.Path) -> pathlib.Path:
    """The commanded flight's scenario file (setpoint steps; cpg_bringup.commanded)."""
    import numpy as np
    import yaml

    from ..commanded import MIN_BOX, random_sequence, sequence_scenario
    seq = random_sequence(np.random.default_rng(1), MIN_BOX, steps=6, glide=False)
    from ..sweep import canonical
    data = canonical(sequence_scenario(seq, 'commanded_flight'))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('# A commanded flight: setpoint steps drawn by cpg_bringup.commanded '
                    '(seed 1, 6 steps)\n' + yaml.safe_dump(data, sort_keys=False))
    return path


def run(args) -> int:
    from .montecarlo import main as montecarlo
    out = pathlib.Path(args.out)
    jobs = [(args.scenario, out / name, name, extra, main)
            for name, _, extra, main in CONDITIONS]
    if args.commanded:
        cmd = commanded_scenario(out / 'commanded_flight.yaml')
        jobs += [(str(cmd), out / 'commanded' / name, f'commanded/{name}', extra, True)
                 for name, _, extra, main in CONDITIONS if main]
    for scenario, where, name, extra, main in jobs:
        if args.only and name not in args.only:
            continue
        n = args.n if main else (1 if main is None else args.n_scan)
        argv = ['--scenario', scenario, '--n', str(n), '--seed', str(args.seed),
                '--out', str(where), *extra]
        if args.scheduler:
            argv += ['--scheduler', args.scheduler]
        if args.workers:
            argv += ['--workers', str(args.workers)]
        print(f'== {name}: cpg_montecarlo {" ".join(argv)}', flush=True)
        if montecarlo(argv) != 0:
            return 1
    return 0


def _load(out: pathlib.Path, main_only: bool = False):
    studies = []
    for name, what, extra, main in CONDITIONS:
        f = out / name / 'montecarlo.json'
        if f.exists() and (main or not main_only):
            studies.append((name, what, extra, json.loads(f.read_text())))
    return studies


def _row(name, what, extra, s):
    import numpy as np
    te = s['tracking_error']
    fails = {k: v for k, v in s['outcomes'].items() if k != 'ok'}
    ends = [f['t_end_s'] for f in s['flights'] if f['outcome'] in ('ground', 'diverged')]
    first = max(fails, key=fails.get) if fails else '-'
    crash = f'{np.median(ends):.1f}' if ends else '-'

    def stat(k):
        return f"{te[k]['median']:.2f}" if k in te else '-'
    dep = s.get('first_departure_of_failed') or {}
    dep_text = ', '.join(f'{k} {v}' for k, v in sorted(dep.items(), key=lambda kv: -kv[1]))
    roll_t = [f['departure_s']['roll'] for f in s['flights']
              if f['outcome'] != 'ok' and f.get('departure_s', {}).get('roll') is not None]
    roll_dep = f'{np.median(roll_t):.1f}' if roll_t else '-'
    return (f"| {what} | `{' '.join(extra)}` | {s['n']} | {s['success_fraction']:.2f} | "
            f"{', '.join(f'{k} {v}' for k, v in sorted(fails.items())) or '-'} | {first} | "
            f"{crash} | {dep_text or '-'} | {roll_dep} | {stat('roll_rms_deg')} | "
            f"{stat('altitude_rms_m')} | {stat('final_position_m')} |")


HEADER = ('| condition | cpg_montecarlo | flights | success fraction | failures | most '
          'frequent failure | median crash time [s] | first to depart (failed flights) | '
          'median roll departure [s] | roll RMS [deg] | altitude RMS [m] | final position '
          '[m] |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |')


def _table(studies) -> list:
    s0 = studies[0][3]
    return [f"Scenario `{s0['scenario']}` ({s0['duration_s']:g} s), seed {s0['seed']}:", '',
            HEADER] + [_row(*st) for st in studies]


def results_markdown(studies, commanded, also=()) -> str:
    if not studies:
        return '(no results: run `python -m cpg_bringup.studies.robustness run` first)'
    lines = ['Generated from the montecarlo.json files by `python -m '
             'cpg_bringup.studies.robustness doc`. Tracking errors are against the nominal '
             '(undisturbed) flight, medians over the flights that finished (not ground or '
             'diverged); the failure columns count the outcomes defined above; "first to '
             'depart" counts, over the failed flights, which of roll, pitch (15 deg from the '
             'nominal) and altitude (10 m below it) left the nominal flight first.', '']
    lines += _table(studies)
    if commanded:
        lines += ['', 'The commanded flight (setpoint steps, OUT/commanded_flight.yaml):', '']
        lines += _table(commanded)
    for other in also:
        if other:
            lines += [''] + _table(other)
    lines += ['', '![success fraction](figures/robustness_success.png)', '',
              '![crash times](figures/robustness_crash_times.png)']
    return '\n'.join(lines)


def figures(studies, fig_dir: pathlib.Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    fig_dir.mkdir(parents=True, exist_ok=True)
    if studies:
        fig, ax = plt.subplots(figsize=(10, 0.3 * len(studies) + 1.2))
        names = [st[1] for st in studies]
        frac = np.array([st[3]['success_fraction'] for st in studies])
        n = np.array([st[3]['n'] for st in studies], dtype=float)
        lo, hi = wilson_interval(frac, n)
        ax.barh(range(len(names)), frac, color='C0')
        ax.errorbar(frac, range(len(names)), xerr=[frac - lo, hi - frac], fmt='none',
                    ecolor='k', lw=0.8, capsize=2)
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels([f'{a} (n={int(k)})' for a, k in zip(names, n)], fontsize=7)
        ax.set_xlim(0, 1)
        ax.invert_yaxis()
        ax.set_xlabel('success fraction (Wilson 95 % interval)')
        ax.set_title(f"{studies[0][3]['scenario']}: success under disturbances")
        fig.subplots_adjust(left=0.40, right=0.98, bottom=0.8 / fig.get_figheight(),
                            top=1 - 0.4 / fig.get_figheight())
        fig.savefig(fig_dir / 'robustness_success.png', dpi=90)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(10, 0.3 * len(studies) + 1.2))
        for i, st in enumerate(studies):
            t = [f['t_end_s'] for f in st[3]['flights'] if f['outcome'] in ('ground', 'diverged')]
            if t:
                ax.scatter(t, np.full(len(t), i) + np.linspace(-0.3, 0.3, len(t)), s=6)
        ax.set_yticks(range(len(studies)))
        ax.set_yticklabels([st[1] for st in studies], fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel('time of the ground hit or divergence [s]')
        ax.set_xlim(0, studies[0][3]['duration_s'])
        for t_ev in (1.5, 10.0, 20.0):
            ax.axvline(t_ev, color='0.7', lw=0.8)
        ax.set_title('when the failed flights ended (lines: flapping 1.5 s, turn 10 s, way '
                     'back 20 s)')
        fig.subplots_adjust(left=0.40, right=0.98, bottom=0.8 / fig.get_figheight(),
                            top=1 - 0.4 / fig.get_figheight())
        fig.savefig(fig_dir / 'robustness_crash_times.png', dpi=90)
        plt.close(fig)
    psd_figure(fig_dir / 'dryden_psd.png')


def wilson_interval(frac, n, z: float = 1.96):
    """Wilson score interval (lo, hi) of success fractions frac out of n flights."""
    import numpy as np
    frac, n = np.asarray(frac, float), np.asarray(n, float)
    d = 1.0 + z * z / n
    c = (frac + z * z / (2 * n)) / d
    h = z * np.sqrt(frac * (1 - frac) / n + z * z / (4 * n * n)) / d
    return np.clip(c - h, 0.0, 1.0), np.clip(c + h, 0.0, 1.0)


def psd_figure(path: pathlib.Path) -> None:
    """The simulated turbulence's Welch PSD against the Dryden form (the test's check)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    from scipy import signal

    from cpg_flight_sim.wind import dryden_psd, WindField, WindParams
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    titles = {c: [] for c in 'uvw'}
    for alt, ls in ((3.0, '-'), (30.0, '--')):
        f = WindField(WindParams(turbulence='moderate', altitude_m=alt, airspeed_m_s=4.5,
                                 seed=1), 0.02)
        g = f.turbulence_at_steps(0, 2 ** 19)
        for i, (ax, comp) in enumerate(zip(axes, 'uvw')):
            fr, pxx = signal.welch(g[:, i], fs=50.0, nperseg=2 ** 13, detrend=False)
            L, sg = f.scales.length_m[i], f.scales.sigma_m_s[i]
            model = 2 * np.pi * dryden_psd(2 * np.pi * fr, L, sg, 4.5, comp)
            ax.loglog(fr[1:], pxx[1:], lw=0.6, alpha=0.7,
                      label=f'simulated, h = {alt:g} m (L = {L:.0f} m)')
            ax.loglog(fr[1:], model[1:], 'k' + ls, lw=1.0, label=f'Dryden, h = {alt:g} m')
            titles[comp].append(f'{sg:.2f} m/s at {alt:g} m')
            ax.set_title(f"{comp}: sigma = {', '.join(titles[comp])}", fontsize=9)
            ax.set_xlabel('frequency [Hz]')
    axes[0].set_ylabel('PSD [(m/s)^2/Hz]')
    axes[0].legend(fontsize=7)
    fig.suptitle('Dryden turbulence, moderate (W20 = 30 kt), V = 4.5 m/s: 2^19 samples at '
                 '50 Hz, Welch', fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _replace_between(path: pathlib.Path, text: str, begin=BEGIN, end=END) -> None:
    old = path.read_text() if path.exists() else ''
    if begin in old and end in old:
        a = old.index(begin) + len(begin)
        b = old.index(end)
        new = old[:a] + '\n' + text + '\n' + old[b:]
    else:
        new = old.rstrip('\n') + f'\n\n{begin}\n{text}\n{end}\n'
    path.write_text(new)


def doc(args) -> int:
    out = pathlib.Path(args.out)
    studies = _load(out)
    commanded = _load(out / 'commanded', main_only=True)
    fig_dir = ROOT / 'docs' / 'figures'
    figures(studies + [(f'commanded/{a}', f'commanded: {b}', c, d)
                       for a, b, c, d in commanded], fig_dir)
    also = [_load(pathlib.Path(d)) for d in args.also]
    _replace_between(ROOT / 'docs' / 'robustness.md',
                     results_markdown(studies, commanded, also))
    main = [st for st in studies if any(c[0] == st[0] and c[3] for c in CONDITIONS)]
    readme = _table(main) if main else ['(no results)']
    if commanded:
        readme += [''] + _table(commanded)
    _replace_between(ROOT / 'README.md', '\n'.join(readme),
                     '<!-- robustness-table:begin (python -m cpg_bringup.studies.robustness '
                     'doc) -->', '<!-- robustness-table:end -->')
    summary = {st[0]: {k: v for k, v in st[3].items() if k != 'flights'} for st in studies}
    summary.update({f'commanded/{st[0]}': {k: v for k, v in st[3].items() if k != 'flights'}
                    for st in commanded})
    (fig_dir / 'robustness_summary.json').write_text(
        json.dumps(summary, indent=1, sort_keys=True) + '\n')
    print(f'docs/robustness.md, README.md, docs/figures: {len(studies)} conditions')
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.studies.robustness')
    sub = ap.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('run')
    r.add_argument('--out', default=str(ROOT / 'runs' / 'robustness'))
    r.add_argument('--scenario', default='paper_flight')
    r.add_argument('--n', type=int, default=100)
    r.add_argument('--n-scan', type=int, default=20)
    r.add_argument('--seed', type=int, default=0)
    r.add_argument('--scheduler', default=None)
    r.add_argument('--workers', type=int, default=None)
    r.add_argument('--only', nargs='*', default=None)
    r.add_argument('--commanded', action='store_true')
    d = sub.add_parser('doc')
    d.add_argument('--out', default=str(ROOT / 'runs' / 'robustness'))
    d.add_argument('--also', nargs='*', default=[],
                   help='more study folders (another scenario), each its own table')
    args = ap.parse_args(argv)
    return run(args) if args.cmd == 'run' else doc(args)


if __name__ == '__main__':
    sys.exit(main())
