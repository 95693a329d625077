"""The scenario flown over the installed nodes: the three nodes and the recorder started
in lockstep from the `config/` files, `/clock` watched until the scenario's end, every
node stopped; and the comparison of that flight with the one in one process. Used by
the main job (`make run`) and the bench (`make bench`).
"""
from __future__ import annotations

import json
import os
import pathlib
import time

import numpy as np
import yaml

from .command_line import JobError
from .launcher import Launcher, NodeSpec
from .loop_config import config_file, disturbances_from_params_file

NODES = (('cpg_flight_sim', 'flight_sim_node'), ('cpg_network', 'cpg_network_node'),
         ('cpg_controller', 'flight_controller_node'), ('cpg_bringup', 'recorder_node'))
RECORDED = ('/joint_commands', '/joint_trajectory', '/cpg_parameters', '/cpg_state', '/odom', '/imu',
            '/aero_wrench', '/clock', '/wingtips', '/wingtips_world', '/flight_mode',
            '/diagnostics', '/tf', '/robot_description', '/joint_states',
            '/aero_wrench_right', '/aero_wrench_left')


def _config_file(config_dir: pathlib.Path, name: str) -> str:
    return str(config_file(config_dir, name))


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
    from .progress import ProgressBar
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


