"""The main job (`make run`): the paper's flight over the three ROS nodes, recorded.

    python -m cpg_bringup.main_job [--scenario paper_flight] [--out runs] [--no-compare]

1. starts the recorder, then `flight_sim_node` (lockstep), `cpg_network_node`
   (lockstep, waiting for the controller's parameters) and `flight_controller_node`
   (the scenario), each from its installed executable with the `config/` files;
2. watches `/clock` with a progress bar until the scenario's duration, then stops
   every node (the recorder last) — a node that dies stops the run with its name,
   exit code and log;
3. writes the run folder `runs/<time>-<scenario>/`: `recording/` (rosbag2-layout
   MCAP), `logs/`, `summary.json` (figures measured from the recording), PNG
   figures, and `flight_ros.npz`;
4. flies the same scenario in one process and prints the largest deviation between
   the two flights (`--no-compare` skips it).
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

import yaml

from . import command_line
from .command_line import JobError
from .launcher import LaunchError, NodeDied, resolve_executable
from .loop_config import (config_file, config_root, controller_settings_from_params_file,
                          fly_in_process, scenario_path)
from .ros_flight import (INTERRUPTED, LIVE_PORT, NODES, compare, fly_over_ros,
                         topic_counts)
from .run_summary import reached_windows, scenario_windows


def analyse(log, scenario, run_dir: pathlib.Path, label: str, config_dir=None) -> dict:
    from .analysis import figures, metrics
    windows, missing = reached_windows(scenario_windows(scenario, config_dir),
                                       float(log.t[-1]))
    summary = metrics.summary(log, windows=windows)
    summary['windows_s'] = {k: list(v) for k, v in windows.items()}
    if missing:
        summary['windows_not_reached'] = missing
    paths = [figures.body_states(log, run_dir / f'body_states{label}.png'),
             figures.cpg_outputs(log, run_dir / f'cpg_outputs{label}.png'),
             figures.ground_track(log, run_dir / f'ground_track{label}.png'),
             figures.flight_path_3d(log, run_dir / f'flight_path_3d{label}.png')]
    try:
        paths.append(figures.wingtip(log, run_dir / f'wingtip{label}.png'))
    except (ValueError, IndexError) as error:
        summary['wingtip_figure_error'] = str(error)
    summary['figures'] = [str(p.name) for p in paths]
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='make run', description='Fly a scenario over the three ROS nodes, recorded, '
        'with a summary and figures; then compare with the in-process loop.')
    parser.add_argument('--scenario', default='paper_flight',
                        help='a name in config/scenarios/ or a YAML path (default paper_flight)')
    parser.add_argument('--config-dir', type=pathlib.Path, default=None,
                        help='the config folder (default: the installed share of cpg_bringup, '
                        'else the workspace config/)')
    parser.add_argument('--out', type=pathlib.Path, default=None,
                        help='where the run folder goes (default: runs/ of the workspace)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the run (default: the exported ROS_DOMAIN_ID, '
                        'which env.sh sets to 42 unless exported; without one, 60 + pid mod 40)')
    parser.add_argument('--no-compare', action='store_true',
                        help='skip the in-process flight and the deviation check')
    parser.add_argument('--stall-timeout', type=float, default=30.0,
                        help='wall seconds without simulated progress before giving up')
    parser.add_argument('--live', action='store_true',
                        help='also start live_view: the flight in the Foxglove app, live')
    parser.add_argument('--live-port', type=int, default=LIVE_PORT,
                        help=f'port of the live view (default {LIVE_PORT}, bound to 127.0.0.1)')
    parser.add_argument('--slow-motion', type=float, default=None, metavar='FACTOR',
                        help='with --live: at most FACTOR simulated s per wall s (e.g. 0.1 '
                        'shows the 9-Hz wingbeat at 0.9 Hz); still lockstep, the same flight')
    parser.add_argument('--real-time-factor', type=float, default=None, metavar='R',
                        help='at most R simulated s per wall s (still lockstep, the same '
                        'flight): 1 flies in real time, to set parameters by hand')
    args = parser.parse_args(argv)
    try:
        return _main(args)
    except (JobError, LaunchError, NodeDied, ValueError) as error:
        print(f'make run: {" ".join(str(error).split())}', file=sys.stderr)  # one line
        return 2
    except KeyboardInterrupt:
        print('make run: interrupted; every node was stopped', file=sys.stderr)
        return 130


def _main(args) -> int:
    from cpg_controller.scenario import load_scenario

    from .flightlog import from_recording
    config_dir = config_root(args.config_dir)
    out = args.out if args.out is not None else command_line.default_out()
    if not config_dir.is_dir():
        raise JobError(f'config folder {config_dir} does not exist')
    domain = command_line.ros_domain_id(args.domain_id, fallback=60 + os.getpid() % 40)
    if not 1 <= args.live_port <= 65535:
        raise JobError(f'--live-port {args.live_port}: a TCP port is 1-65535')
    if args.slow_motion is not None and not (args.live and 0.0 < args.slow_motion <= 1.0):
        raise JobError(f'--slow-motion {args.slow_motion}: give a real-time factor in '
                       '(0, 1] together with --live')
    live = ({'port': args.live_port, 'slow_motion': args.slow_motion} if args.live
            else None)
    if args.real_time_factor is not None and not 0.0 < args.real_time_factor <= 100.0:
        raise JobError(f'--real-time-factor {args.real_time_factor}: give a factor in '
                       '(0, 100]')
    scenario_file = scenario_path(args.scenario, config_dir)
    try:
        scenario = load_scenario(scenario_file)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise JobError(f'{scenario_file}{where}: not valid YAML '
                       f'({getattr(error, "problem", None) or error})') from None
    # The controller's file is checked before anything starts (a node would silently
    # ignore an unknown name and fly its default).
    controller_settings_from_params_file(config_file(config_dir, 'flight_controller.yaml'))
    for package, exe in NODES + ((('cpg_bringup', 'live_view'),) if args.live else ()):
        resolve_executable(package, exe)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    run_dir = out / f'{stamp}-{scenario.name}'
    try:
        run_dir.mkdir(parents=True, exist_ok=False)
    except OSError as error:
        raise JobError(f'cannot create the run folder {run_dir}: {error.strerror}; '
                       'pass --out with a writable folder') from None
    print(f'run folder: {run_dir}  (ROS_DOMAIN_ID={domain})', flush=True)
    wall, reached, terminal = fly_over_ros(scenario, scenario_file, config_dir, run_dir,
                                           domain, args.stall_timeout, live,
                                           args.real_time_factor)
    ros_log = from_recording(run_dir / 'recording', t_end=scenario.duration_s)
    ros_log.termination = terminal
    ros_log.events = [(e.t, e.label) for e in scenario.events]
    ros_log.save_npz(run_dir / 'flight_ros.npz')
    summary = {'scenario': scenario.name, 'scenario_file': str(scenario_file),
               'duration_s': scenario.duration_s, 'simulated_s': reached, 'ros_wall_s': wall,
               'ros_lockstep_rtf': reached / wall,
               'flight': analyse(ros_log, scenario, run_dir, '', config_dir)}
    counts_file = run_dir / 'recording' / 'counts.json'
    if counts_file.exists():
        summary['recorded_counts'] = json.loads(counts_file.read_text())
        summary['topic_counts'] = topic_counts(run_dir, summary['recorded_counts'])
    interrupted = terminal.startswith(INTERRUPTED)
    summary['termination'] = terminal
    if not args.no_compare and not interrupted:
        proc_log, proc_wall = fly_in_process(scenario, config_dir)
        summary['in_process_wall_s'] = proc_wall
        summary['in_process_rtf'] = scenario.duration_s / proc_wall
        summary['ros_vs_in_process'] = compare(ros_log, proc_log)
        proc_log.save_npz(run_dir / 'flight_in_process.npz')
    (run_dir / 'summary.json').write_text(json.dumps(summary, indent=2, default=float))
    print_summary(summary, run_dir)
    if interrupted:
        print(f'make run: {terminal}; every node was stopped, the run folder holds the '
              'flight so far', file=sys.stderr)
        return 130
    return 0


def print_summary(summary: dict, run_dir: pathlib.Path) -> None:
    """The run's summary on stdout (`run_summary.summary_lines`)."""
    from .run_summary import summary_lines
    print('\n'.join(summary_lines(summary) + [f'run folder: {run_dir}']), flush=True)


if __name__ == '__main__':
    sys.exit(main())
