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

import numpy as np
import yaml

from . import command_line
from .launcher import LaunchError, Launcher, NodeDied, NodeSpec, resolve_executable

ROOT = pathlib.Path(os.environ.get('CPG_FLIGHT_ROOT', pathlib.Path.cwd()))
NODES = (('cpg_flight_sim', 'flight_sim_node'), ('cpg_network', 'cpg_network_node'),
         ('cpg_controller', 'flight_controller_node'), ('cpg_bringup', 'recorder_node'))
RECORDED = ('/joint_commands', '/joint_trajectory', '/cpg_parameters', '/cpg_state', '/odom', '/imu',
            '/aero_wrench', '/clock', '/wingtips', '/wingtips_world', '/flight_mode',
            '/diagnostics', '/tf', '/robot_description', '/joint_states',
            '/aero_wrench_right', '/aero_wrench_left')


class JobError(RuntimeError):
    """A misconfiguration or failed run: one line for a person."""


def scenario_path(name_or_path: str, config_dir: pathlib.Path) -> pathlib.Path:
    """A scenario's YAML file from its name or path (`command_line.scenario_path`)."""
    try:
        return command_line.scenario_path(name_or_path, config_dir)
    except command_line.UnknownScenario as error:
        raise JobError(str(error)) from None


def _config_file(config_dir: pathlib.Path, name: str) -> str:
    path = config_dir / name
    if not path.is_file():
        raise JobError(f'config file {path} is missing; restore it from git or pass '
                       f'--config-dir with a folder that has {name}')
    return str(path)


def _initial_state_parameters(scenario) -> dict:
    init = scenario.initial_state or {}
    out = {}
    for key in ('position_ned_m', 'velocity_body_m_s', 'euler_deg', 'omega_body_rad_s'):
        if key in init:
            out[f'initial_{key}'] = [float(v) for v in init[key]]
    return out


def command_path_of(scenario) -> str:
    """The command path a scenario is flown on: its own, else the loops' default."""
    from .closed_loop import default_command_path
    return scenario.command_path or default_command_path()


def node_specs(scenario, scenario_file, config_dir, run_dir, live=None,
               real_time_factor=None) -> list:
    """The four processes of the run, in start order, and the live view (or None).

    live: None, or {'port': N, 'slow_motion': r or None}: with slow_motion, the lockstep
    simulator runs at most r simulated seconds per wall second (the same flight);
    real_time_factor does the same without the live view (a flight to tune by hand)."""
    cfg = config_dir
    live = live or {}
    slow = live.get('slow_motion') or real_time_factor
    sim_pacing = {'pacing': 'lockstep'}
    if slow:
        sim_pacing['lockstep_real_time_factor'] = float(slow)
    cpg_pacing = {'pacing': 'lockstep', 'wait_for_parameters': True,
                  'input_timeout_s': LOCKSTEP_INPUT_TIMEOUT_S,
                  'lockstep_trajectory': command_path_of(scenario) == 'trajectory'}
    presets, required = PRESET_TOPICS, SIM_SUBSCRIBERS
    dist = disturbances_from_params_file(_config_file(cfg, 'flight_sim.yaml'))
    if dist.wind.enabled:
        # The wind topic, recorded from t = 0 (it exists only while the wind is on).
        presets = presets + ['/wind=geometry_msgs/msg/Vector3Stamped']
        required = required + ['wind=1']
    if dist.sensors.enabled:
        # odom is then the measurement; the flight is analysed on the true state.
        presets = presets + ['/ground_truth/odom=nav_msgs/msg/Odometry']
        required = required + ['ground_truth/odom=1']
    specs = [
        NodeSpec('cpg_bringup', 'recorder_node', name='recorder',
                 params_files=[_config_file(cfg, 'recorder.yaml')],
                 parameters={'output': str(run_dir / 'recording'),
                             'preset_topics': presets},
                 stop_order=100),
        NodeSpec('cpg_flight_sim', 'flight_sim_node', name='flight_sim',
                 params_files=[_config_file(cfg, 'flight_sim.yaml')],
                 parameters=dict({'vehicle_config': _config_file(cfg, 'vehicle.yaml'),
                                  'required_subscribers': required},
                                 **sim_pacing, **_initial_state_parameters(scenario)),
                 stop_order=2),
        NodeSpec('cpg_network', 'cpg_network_node', name='cpg_network',
                 params_files=[_config_file(cfg, 'cpg_network.yaml')],
                 # A long input timeout: on a loaded machine a wait for the controller
                 # can pass 1 s, and the CPG would then run on by the wall clock and the
                 # flight would stop being deterministic; the main job's stall timeout
                 # reports a dead loop instead.
                 parameters=cpg_pacing,
                 stop_order=1),
        NodeSpec('cpg_controller', 'flight_controller_node', name='flight_controller',
                 params_files=[_config_file(cfg, 'flight_controller.yaml')],
                 parameters={'scenario_file': str(scenario_file), 'use_sim_time': True},
                 stop_order=0),
    ]
    view = None
    if live:
        view = NodeSpec('cpg_bringup', 'live_view', name='live_view',
                        parameters={'port': int(live.get('port', LIVE_PORT)),
                                    'host': live.get('host', '127.0.0.1')},
                        stop_order=50)
    return specs, view


# The simulator starts the flight only once these readers have matched (the controller
# and the recorder on odom, the recorder on the rest) and its command input has matched
# the CPG, so the recording holds t = 0 and the CPG's first commands are not lost.
SIM_SUBSCRIBERS = ['odom=2', 'imu=1', 'aero_wrench=1', 'wingtips=1', 'wingtips_world=1',
                   '/clock=1', 'joint_commands=1', '/tf=1', 'joint_states=1',
                   'aero_wrench_right=1', 'aero_wrench_left=1']
LIVE_PORT = 8765
LOCKSTEP_INPUT_TIMEOUT_S = 20.0
INTERRUPTED = 'interrupted (Ctrl-C)'
# Topics of the CPG and the controller the graph must show before the simulator starts.
STACK_TOPICS = ('/joint_commands', '/cpg_state', '/cpg_parameters', '/flight_mode')

# Subscribed by the recorder before any publisher exists, so the first messages
# (the controller's first parameters, the first odometry) are not missed.
PRESET_TOPICS = [
    '/joint_commands=sensor_msgs/msg/JointState',
    '/joint_trajectory=trajectory_msgs/msg/JointTrajectory',
    '/cpg_parameters=cpg_interfaces/msg/CpgParameters',
    '/cpg_state=cpg_interfaces/msg/CpgState',
    '/odom=nav_msgs/msg/Odometry',
    '/imu=sensor_msgs/msg/Imu',
    '/aero_wrench=geometry_msgs/msg/WrenchStamped',
    '/wingtips=geometry_msgs/msg/PoseArray',
    '/wingtips_world=geometry_msgs/msg/PoseArray',
    '/clock=rosgraph_msgs/msg/Clock@best_effort',
    '/flight_mode=std_msgs/msg/String@transient_local',
    '/tf=tf2_msgs/msg/TFMessage',
    '/robot_description=std_msgs/msg/String@transient_local',
    '/joint_states=sensor_msgs/msg/JointState',
    '/aero_wrench_right=geometry_msgs/msg/WrenchStamped',
    '/aero_wrench_left=geometry_msgs/msg/WrenchStamped',
]


class ClockWatch:
    """Follows /clock (and the simulator's terminal event) from this process."""

    def __init__(self, env):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from .private_node import PrivateNode
        self.terminal_event = ''
        self.t = 0.0
        self._private = PrivateNode('main_job_clock_watch', int(env['ROS_DOMAIN_ID']))
        self.node, self.executor = self._private.node, self._private.executor
        self.node.create_subscription(
            Clock, '/clock', self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def _on_clock(self, msg):
        self.t = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _on_diagnostics(self, msg):
        # The simulator reports a terminal event (ground, divergence) here, then stops.
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'terminal_event' and kv.value:
                    self.terminal_event = kv.value

    def unknown_parameters(self, spec, timeout_s: float = 30.0, check=None):
        """Names in `spec`'s parameter files that the running node did not declare
        (rclpy drops those silently: a typo would fly the default); None when the node did
        not answer within timeout_s (a loaded machine), so the caller can say so.
        check: called every 0.5 s while waiting (the launcher's check: a node that died
        is reported as such, not as a silent one)."""
        from rclpy.parameter_client import AsyncParameterClient
        wanted = set()
        for path in spec.params_files:
            data = yaml.safe_load(pathlib.Path(path).read_text()) or {}
            for key in (spec.name, '/' + spec.name, '/**'):
                params = (data.get(key) or {}).get('ros__parameters') or {}
                wanted |= set(_flatten_keys(params))
        if not wanted:
            return []
        client = AsyncParameterClient(self.node, '/' + spec.label)
        end = time.monotonic() + timeout_s

        def until(step) -> bool:
            """step() (0.5 s at most) until it is True; False past the deadline."""
            while not step():
                if check is not None:
                    check()
                if time.monotonic() > end:
                    return False
            return True
        if not until(lambda: client.wait_for_services(timeout_sec=0.5)):
            return None
        future = client.list_parameters()
        if not until(lambda: self._private.spin_until(future, 0.5)):
            return None
        declared = set(future.result().result.names)
        return sorted(wanted - declared)

    def spin(self, timeout_s: float = 0.05):
        self._private.spin_once(timeout_s)

    def close(self):
        self._private.close()


def _flatten_keys(params: dict, prefix: str = ''):
    for key, value in params.items():
        if isinstance(value, dict):
            yield from _flatten_keys(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}'


def fly_over_ros(scenario, scenario_file, config_dir, run_dir, domain_id, timeout_s,
                 live=None, real_time_factor=None):
    """Run the four nodes (and the live view, see node_specs) until /clock passes the
    scenario's duration (or the simulator reports a terminal event). Returns (wall seconds,
    simulated seconds reached, the simulator's terminal event or '')."""
    from .analysis.progress import ProgressBar
    env = {'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    (recorder, sim, cpg, controller), view = node_specs(scenario, scenario_file, config_dir,
                                                       run_dir, live, real_time_factor)
    with Launcher(run_dir, env=env) as launcher:
        launcher.start(recorder)
        if view is not None:
            launcher.start(view)
        with launcher.graph() as g:
            launcher.wait_until(lambda: g.has_node('/recorder'), 20.0, 'the recorder to start')
            if view is not None:
                launcher.wait_until(lambda: g.has_node('/live_view'), 20.0,
                                    'the live view to start')
                print(f'live view: ws://{view.parameters["host"]}:{view.parameters["port"]}'
                      '  (Foxglove: Open connection -> Foxglove WebSocket; layout '
                      'config/foxglove_layout.json)', flush=True)
            # The CPG and the controller first, the simulator (which starts the flight,
            # once its readers have matched) last: the recording holds every message.
            launcher.start(cpg)
            launcher.start(controller)
            launcher.wait_until(lambda: all(g.publishers(t) for t in STACK_TOPICS), 30.0,
                                'the CPG and controller publishers to appear')
        launcher.start(sim)
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        watch = ClockWatch(dict(os.environ, **env))
        bar = ProgressBar(total=scenario.duration_s, desc=f'{scenario.name} over ROS',
                          unit='s sim')
        t_wall = time.monotonic()
        last_progress, last_t = t_wall, -1.0
        try:
            for spec in (recorder, sim, cpg, controller) + ((view,) if view else ()):
                unknown = watch.unknown_parameters(spec, check=launcher.check)
                if unknown is None:
                    print(f'warning: {spec.name} did not list its parameters within 30 s; '
                          f'{", ".join(spec.params_files)} not checked for unknown names',
                          flush=True)
                elif unknown:
                    raise JobError(
                        f'{", ".join(spec.params_files)}: {", ".join(unknown)} is not a '
                        f'parameter of {spec.executable} (a typo?); `cpg_param list '
                        f'{spec.name}` on a running node lists them')
            try:
                while watch.t < scenario.duration_s and not watch.terminal_event:
                    launcher.check()
                    watch.spin(0.05)
                    bar.set(min(watch.t, scenario.duration_s))
                    now = time.monotonic()
                    if watch.t > last_t:
                        last_t, last_progress = watch.t, now
                    elif now - last_progress > timeout_s:
                        raise JobError(
                            f'simulated time stuck at t = {watch.t:.3f} s for '
                            f'{timeout_s:.0f} s; see the node logs in {run_dir / "logs"}')
            except KeyboardInterrupt:
                # Ctrl-C (or SIGTERM): stop the nodes, the recorder last, and keep what
                # was flown: the run folder stays valid.
                watch.terminal_event = f'{INTERRUPTED} at t = {watch.t:.2f} s'
        finally:
            bar.close()
            watch.close()
        wall = time.monotonic() - t_wall
        if watch.terminal_event:
            print(f'the flight ended early: {watch.terminal_event}', flush=True)
        # Let the last messages reach the recorder before stopping.
        time.sleep(0.5)
        launcher.stop_all()
    return wall, min(watch.t, scenario.duration_s), watch.terminal_event


def _common_stamps(t_a, t_b):
    """(common times, indices into a, indices into b), times matched to the microsecond."""
    return np.intersect1d(np.round(t_a, 6), np.round(t_b, 6), return_indices=True)


def compare(ros_log, proc_log) -> dict:
    """Largest deviation between the ROS flight and the in-process flight, at common stamps."""
    common, i_ros, i_proc = _common_stamps(ros_log.t, proc_log.t)
    if len(common) == 0:
        return {'samples': 0}
    out = {'samples': int(len(common)), 't_span_s': [float(common[0]), float(common[-1])]}
    for name in ('position_ned', 'velocity_body', 'euler', 'rates_body'):
        a = getattr(ros_log, name)[i_ros]
        b = getattr(proc_log, name)[i_proc]
        d = a - b
        if name == 'euler':
            d = (d + np.pi) % (2 * np.pi) - np.pi
        out[f'max_abs_{name}'] = float(np.max(np.abs(d)))
    out['max_abs_state_deviation'] = max(v for k, v in out.items() if k.startswith('max_abs'))
    # The CPG's synchronization errors (cpg_state) at common stamps, a second output of
    # the same loop [rad].
    cs, j_ros, j_proc = _common_stamps(ros_log.cpg_t, proc_log.cpg_t)
    if len(cs) and ros_log.sync_errors.size and proc_log.sync_errors.size \
            and tuple(ros_log.sync_edges) == tuple(proc_log.sync_edges):
        out['sync_samples'] = int(len(cs))
        out['max_abs_sync_errors'] = float(np.max(np.abs(
            ros_log.sync_errors[j_ros] - proc_log.sync_errors[j_proc])))
    return out


def published_counts(log_dir: pathlib.Path) -> dict:
    """Messages each node says it published (its `published_counts {...}` exit line), summed
    per topic over the nodes."""
    sent = {}
    for log in sorted(log_dir.glob('*.log')):
        for line in log.read_text(errors='replace').splitlines():
            if line.startswith('published_counts '):
                for topic, n in json.loads(line[len('published_counts '):]).items():
                    sent[topic] = sent.get(topic, 0) + int(n)
    return sent


def topic_counts(run_dir: pathlib.Path, recorded: dict) -> dict:
    """Per topic: sent by the nodes, held by the recording, and the difference."""
    sent = published_counts(run_dir / 'logs')
    rec = {t: v['count'] for t, v in recorded.get('topics', {}).items()}
    out = {}
    # /rosout and /parameter_events are written by rcl itself (and by the recorder).
    for topic in sorted((set(sent) & set(rec)) - {'/rosout', '/parameter_events'}):
        out[topic] = {'sent': sent[topic], 'recorded': rec[topic],
                      'lost': sent[topic] - rec[topic]}
    return out


def scenario_windows(scenario, config_dir: pathlib.Path | None = None) -> dict:
    """The summary's windows of a scenario, {name: (t0, t1)} [s].

    Those listed for the scenario's name in `<config_dir>/summary_windows.yaml`, else one
    per phase of its timeline: from each labelled event to the next labelled one (the
    first phase, from 0 s, is named 'start'; events at one time are one phase, named by
    the first label). Always 'final_2s', the last 2 s.
    """
    duration = float(scenario.duration_s)
    windows = {}
    listed = {}
    path = pathlib.Path(config_dir or ROOT / 'config') / 'summary_windows.yaml'
    if path.is_file():
        try:
            listed = (yaml.safe_load(path.read_text()) or {}).get(scenario.name) or {}
            windows = {str(k): (float(v[0]), float(v[1])) for k, v in listed.items()}
        except (yaml.YAMLError, AttributeError, TypeError, ValueError, IndexError) as error:
            raise JobError(f'{path}: {" ".join(str(error).split())}; each entry is '
                           'NAME: [t0_s, t1_s] under a scenario name') from None
    if not listed:
        starts = [(0.0, 'start')]
        for event in scenario.events:
            if event.label and event.t > starts[-1][0]:
                starts.append((float(event.t), event.label))
        ends = [t for t, _ in starts[1:]] + [duration]
        windows = {label: (t0, t1) for (t0, label), t1 in zip(starts, ends) if t1 > t0}
    for name, (t0, t1) in windows.items():
        if not 0.0 <= t0 < t1:
            raise JobError(f'{path}: {scenario.name}.{name} = [{t0:g}, {t1:g}]: a window '
                           'needs 0 <= t0 < t1')
    windows['final_2s'] = (max(0.0, duration - 2.0), duration)
    return windows


def reached_windows(windows: dict, t_end: float):
    """(windows cut at t_end, names of those not reached): a flight stopped early keeps
    the part of each window it flew."""
    kept = {k: (a, min(b, t_end)) for k, (a, b) in windows.items() if a < t_end}
    return kept, [k for k in windows if k not in kept]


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
    parser.add_argument('--config-dir', type=pathlib.Path, default=ROOT / 'config')
    parser.add_argument('--out', type=pathlib.Path, default=ROOT / 'runs')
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
    config_dir = args.config_dir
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
    controller_settings_from_params_file(_config_file(config_dir, 'flight_controller.yaml'))
    for package, exe in NODES + ((('cpg_bringup', 'live_view'),) if args.live else ()):
        resolve_executable(package, exe)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    run_dir = args.out / f'{stamp}-{scenario.name}'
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


def fly_in_process(scenario, config_dir):
    """The same scenario with the cores in one process, built from the same config files."""
    from cpg_controller.controller import ControllerSettings
    from cpg_flight_sim.params import load_vehicle_config
    from cpg_network.network import default_network

    from .analysis.progress import ProgressBar
    from .closed_loop import ClosedLoop
    settings = controller_settings_from_params_file(config_dir / 'flight_controller.yaml')
    cpg_params = config_dir / 'cpg_network.yaml'
    seed = _ros_param(cpg_params, 'cpg_network', 'seed', 0)
    network = default_network(params_file=cpg_params,
                              rng=np.random.default_rng(seed) if seed >= 0 else None)
    loop = ClosedLoop(scenario=scenario, settings=settings or ControllerSettings(),
                      vehicle=load_vehicle_config(str(config_dir / 'vehicle.yaml')),
                      network=network, disturbances=disturbances_from_params_file(
                          config_dir / 'flight_sim.yaml'))
    bar = ProgressBar(total=scenario.duration_s, desc=f'{scenario.name} in one process',
                      unit='s sim')
    t0 = time.monotonic()
    try:
        log = loop.run(scenario.duration_s, progress=lambda t, T: bar.set(t))
    finally:
        bar.close()
    return log, time.monotonic() - t0


def disturbances_from_params_file(path):
    """The wind and sensor models flight_sim.yaml gives the simulator node (its wind_* and
    sensor_* parameters), for the loop in one process to fly the same."""
    from cpg_flight_sim.disturbances import Disturbances
    data = yaml.safe_load(pathlib.Path(path).read_text()) or {}
    params = (data.get('flight_sim') or {}).get('ros__parameters') or {}
    try:
        return Disturbances.from_parameters(params)
    except ValueError as error:
        raise JobError(f'{path}: {error}') from None


def _ros_param(path, node, name, default):
    data = yaml.safe_load(pathlib.Path(path).read_text()) or {}
    return (data.get(node) or {}).get('ros__parameters', {}).get(name, default)


def controller_settings_from_params_file(path):
    """ControllerSettings from flight_controller.yaml (what the node starts with)."""
    from cpg_controller.controller import ControllerSettings
    try:
        data = yaml.safe_load(pathlib.Path(path).read_text()) or {}
        params = dict((data.get('flight_controller') or {}).get('ros__parameters') or {})
        for key in ('period_s', 'scenario_file', 'use_sim_time'):
            params.pop(key, None)
        return ControllerSettings.from_mapping(params)
    except (yaml.YAMLError, ValueError, TypeError, AttributeError) as error:
        raise JobError(f'{path}: {" ".join(str(error).split())}') from None


def print_summary(summary: dict, run_dir: pathlib.Path) -> None:
    """The run's summary on stdout (`run_summary.summary_lines`)."""
    from .run_summary import summary_lines
    print('\n'.join(summary_lines(summary) + [f'run folder: {run_dir}']), flush=True)


if __name__ == '__main__':
    sys.exit(main())
