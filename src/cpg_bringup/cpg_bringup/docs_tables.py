"""The measured tables of README.md and docs/, generated from committed run outputs.

    python -m cpg_bringup.docs_tables                 rewrite every generated block
    python -m cpg_bringup.docs_tables --check         exit 1 if a block differs
    python -m cpg_bringup.docs_tables --import-run runs/<run>        then rewrite
    python -m cpg_bringup.docs_tables --import-slow-dynamics DIR/slow_dynamics.json
    make bench | tee bench.log; python -m cpg_bringup.docs_tables --import-bench bench.log

The data are in `docs/results/`: `<scenario>.summary.json` (a `make run` summary.json,
without the recorder's per-topic details), `slow_dynamics.json` (the fits of
`python -m cpg_bringup.analysis slow-dynamics`, reduced to what the table shows) and
`bench.json` (the JSON line `make bench` prints last). A
generated block in a Markdown file is

    <!-- docs_tables: NAME -->
    ...
    <!-- /docs_tables -->

and NAME is one of BLOCKS. `make test` checks that every block matches its data
(`src/cpg_bringup/test/test_docs_tables.py`), so a number in the docs cannot drift from
the run it names.
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import re
import sys

from .command_line import workspace_root
from .run_summary import summary_lines

BLOCK = re.compile(r'(<!-- docs_tables: (?P<name>[a-z0-9_]+) -->\n)(?P<body>.*?)'
                   r'(<!-- /docs_tables -->)', re.S)
# summary.json keys not kept in docs/results (per-run paths, the recorder's details)
DROPPED = ('recorded_counts', 'scenario_file')


def results_dir(root: pathlib.Path) -> pathlib.Path:
    return root / 'docs' / 'results'


def _summary(root, scenario: str) -> dict:
    return json.loads((results_dir(root) / f'{scenario}.summary.json').read_text())


def _fence(lines) -> str:
    return '```\n' + '\n'.join(lines) + '\n```\n'


def _deg(x: float, digits: int = 1) -> str:
    return f'{x:.{digits}f}'


def paper_flight_printout(root) -> str:
    """What `make run` printed for the committed paper-flight run (topic totals brief)."""
    return _fence(summary_lines(_summary(root, 'paper_flight'), brief_counts=True))


def _largest_sync_deg(flight: dict, t_from: float = 0.0) -> float:
    return max(w['sync_max_abs_deg'] for name, w in flight.items()
               if isinstance(w, dict) and 'sync_max_abs_deg' in w and name != 'final_2s'
               and w['window_s'][0] >= t_from)


def paper_flight_figures(root) -> str:
    """The main flight against the paper's targets (Section III), from its summary."""
    s = _summary(root, 'paper_flight')
    f = s['flight']
    turn, final = f['turn_steady'], f['final']
    cmp = s.get('ros_vs_in_process', {})
    rows = [
        ('altitude gain 0-10 s', f"{f['ascent']['altitude_gain_m']:+.2f} m", '> 0'),
        ('body angle of attack, 0-10 s', f"up to {_deg(f['ascent']['max_abs_body_aoa_deg'])} deg",
         'toward -90 deg in the paper, "smooth" asked'),
        ('roll, 15-20 s', f"{_deg(turn['mean_roll_deg'])} deg ({_deg(turn['min_roll_deg'])} .. "
         f"{_deg(turn['max_roll_deg'])})", 'about 40 (30-50) deg'),
        ('heading rate, mean 15-20 s', f"{_deg(turn['mean_yaw_rate_deg_s'])} deg/s",
         '90-100 (80-110) deg/s'),
        (f"at {final['t_end_s']:g} s", f"roll {_deg(final['final_roll_deg'])} deg, yaw rate "
         f"{_deg(final['final_yaw_rate_deg_s'])} deg/s", '< 10 deg, < 10 deg/s'),
        ('largest CPG synchronization error', f"{_largest_sync_deg(f):.2g} deg over the "
         f"{s['duration_s']:g} s", '0.2 deg while the offsets vary'),
    ]
    if cmp:
        rows.append(('ROS vs in-process, largest state deviation',
                     f"{cmp['max_abs_state_deviation']:.2g} over {cmp['samples']} samples",
                     'the same flight'))
    lost = sum(c['lost'] for c in (s.get('topic_counts') or {}).values())
    rows.append(('messages lost by the recorder', f'{lost}', '0'))
    out = ['| figure | value | paper / target |', '| --- | --- | --- |']
    out += [f'| {a} | {b} | {c} |' for a, b, c in rows]
    return '\n'.join(out) + '\n'


def beat_feedback_straight_windows(root) -> str:
    """The per-beat law's straight flight: largest synchronization error and roll per
    window, over ROS (and whether the in-process flight is the same)."""
    s = _summary(root, 'beat_feedback_straight')
    f = s['flight']
    out = ['| window | t [s] | largest sync error [deg] | mean roll [deg] '
           '| largest \\|roll\\| [deg] |',
           '| --- | --- | --- | --- | --- |']
    for name, w in f.items():
        if not (isinstance(w, dict) and 'window_s' in w) or name == 'final_2s':
            continue
        a, b = w['window_s']
        out.append(f"| {name.replace('_', ' ')} | {a:g}-{b:g} | {w['sync_max_abs_deg']:.3g} | "
                   f"{w['mean_roll_deg']:.2f} | {w['max_abs_roll_deg']:.2f} |")
    cmp = s.get('ros_vs_in_process')
    tail = ''
    if cmp:
        tail = (f"\nIn-process vs ROS: largest state deviation "
                f"{cmp['max_abs_state_deviation']:.2g} over {cmp['samples']} samples, "
                f"synchronization errors within {cmp.get('max_abs_sync_errors', math.nan):.2g} "
                f"rad over {cmp.get('sync_samples', 0)} cpg_state samples; "
                f"{s['simulated_s']:g} s simulated in {s['ros_wall_s']:.1f} s wall over ROS.\n")
    return '\n'.join(out) + '\n' + tail


def _slowest_real(fit: dict) -> float:
    return max(e[0] for e in fit['eigenvalues'])


def slow_dynamics_fits(root) -> str:
    """Section IV's per-beat fits: the slowest eigenvalue's real part of each fit, and
    whether the fit passed its own checks."""
    d = json.loads((results_dir(root) / 'slow_dynamics.json').read_text())
    out = ['| change | signal | max | min | mean |', '| --- | --- | --- | --- | --- |']
    ok_values = []
    for change in d['changes']:
        for sig, fits in change['signals'].items():
            cells = []
            for k in ('max', 'min', 'mean'):
                fit = fits[k]
                lam = _slowest_real(fit)
                if fit['success']:
                    ok_values.append(lam)
                cells.append(f'{lam:+.3f}' + ('' if fit['success'] else ' (failed)'))
            out.append(f"| {change['label']} | {sig} | " + ' | '.join(cells) + ' |')
    n = d['n_fits']
    text = '\n'.join(out) + '\n'
    if ok_values:
        text += (f'\n{n - d["n_failed"]} of {n} fits pass their checks; their slowest '
                 f'eigenvalue has a real part of {min(ok_values):.2f} to {max(ok_values):.2f} '
                 f'1/s.\n')
    return text


def bench(root) -> str:
    """`make bench`'s figures, from its JSON line."""
    b = json.loads((results_dir(root) / 'bench.json').read_text())
    rows = [('the scenario in one process, real-time factor', f"{b['in_process_rtf']:.2f}"),
            ('the scenario over ROS (4 processes, lockstep, recorded), real-time factor',
             f"{b['ros_lockstep_rtf']:.2f}"),
            ('ROS vs in-process, largest state deviation',
             f"{b['ros_vs_in_process_max_deviation']:.2g}"),
            ('the simulator step alone (compiled RK4, 1 ms), CPU', f"{b['sim_step_us']:.2f} us"),
            ('rclpy ping-pong round trip, median / p99',
             f"{b['rclpy_roundtrip_us']:.0f} / {b['rclpy_roundtrip_p99_us']:.0f} us")]
    out = [f"| `make bench` ({b['scenario']}, {b['cpus']} CPUs, Python {b['python']}) | |",
           '| --- | --- |']
    out += [f'| {a} | {v} |' for a, v in rows]
    return '\n'.join(out) + '\n'


BLOCKS = {'paper_flight_printout': paper_flight_printout,
          'paper_flight_figures': paper_flight_figures,
          'beat_feedback_straight_windows': beat_feedback_straight_windows,
          'slow_dynamics_fits': slow_dynamics_fits,
          'bench': bench}


def markdown_files(root) -> list:
    return [root / 'README.md', *sorted((root / 'docs').glob('*.md'))]


def render(text: str, root) -> str:
    """`text` with every generated block replaced by what its data give."""
    def one(m):
        name = m.group('name')
        if name not in BLOCKS:
            raise ValueError(f'unknown docs_tables block {name!r}; known: {", ".join(BLOCKS)}')
        return m.group(1) + BLOCKS[name](root) + m.group(4)
    return BLOCK.sub(one, text)


def stale(root) -> list:
    """The Markdown files whose generated blocks differ from their data."""
    return [p for p in markdown_files(root) if p.is_file()
            and render(p.read_text(), root) != p.read_text()]


def import_run(run_dir: pathlib.Path, root) -> pathlib.Path:
    """Copy a run's summary.json into docs/results/<scenario>.summary.json."""
    summary = json.loads((run_dir / 'summary.json').read_text())
    for key in DROPPED:
        summary.pop(key, None)
    summary['flight'].pop('figures', None)
    out = results_dir(root) / f"{summary['scenario']}.summary.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=1) + '\n')
    return out


def import_slow_dynamics(path: pathlib.Path, root) -> pathlib.Path:
    """Keep the fits' eigenvalues, success and reason of a slow_dynamics.json."""
    d = json.loads(path.read_text())
    keep = ('eigenvalues', 'success', 'reason', 'r2')
    reduced = {'seed': d.get('seed'), 'config_hash': d.get('config_hash'),
               'n_fits': d['n_fits'], 'n_failed': d['n_failed'],
               'changes': [{'label': c['label'], 'signals': {
                   s: {k: {x: v['fits'][k][x] for x in keep} for k in ('max', 'min', 'mean')}
                   for s, v in c['signals'].items()}} for c in d['changes']]}
    out = results_dir(root) / 'slow_dynamics.json'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(reduced, indent=1) + '\n')
    return out


def import_bench(path: pathlib.Path, root) -> pathlib.Path:
    """The last JSON line of `make bench`'s output (or a file holding only it)."""
    lines = [x for x in path.read_text().splitlines() if x.startswith('{')]
    if not lines:
        raise ValueError(f'{path}: no JSON line; give the output of make bench')
    out = results_dir(root) / 'bench.json'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(json.loads(lines[-1]), indent=1) + '\n')
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.docs_tables',
                                 description=__doc__.splitlines()[0])
    ap.add_argument('--check', action='store_true',
                    help='change nothing; exit 1 if a generated block differs from its data')
    ap.add_argument('--import-run', type=pathlib.Path, action='append', default=[],
                    metavar='RUN', help='a make run folder whose summary.json becomes the data')
    ap.add_argument('--import-slow-dynamics', type=pathlib.Path, default=None, metavar='JSON',
                    help='a slow_dynamics.json (python -m cpg_bringup.analysis slow-dynamics)')
    ap.add_argument('--import-bench', type=pathlib.Path, default=None, metavar='LOG',
                    help="make bench's output (its last JSON line becomes the data)")
    ap.add_argument('--root', type=pathlib.Path, default=None,
                    help='the workspace (default: CPG_FLIGHT_ROOT or the current folder)')
    a = ap.parse_args(argv)
    root = a.root or workspace_root()
    try:
        for run in a.import_run:
            print(f'data: {import_run(run, root)}')
        if a.import_slow_dynamics:
            print(f'data: {import_slow_dynamics(a.import_slow_dynamics, root)}')
        if a.import_bench:
            print(f'data: {import_bench(a.import_bench, root)}')
        if a.check:
            bad = stale(root)
            for p in bad:
                print(f'docs_tables: {p} differs from docs/results; run python -m '
                      'cpg_bringup.docs_tables', file=sys.stderr)
            return 1 if bad else 0
        for p in markdown_files(root):
            if p.is_file():
                new = render(p.read_text(), root)
                if new != p.read_text():
                    p.write_text(new)
                    print(f'wrote {p}')
    except (OSError, KeyError, ValueError) as error:
        print(f'docs_tables: {" ".join(str(error).split())}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
