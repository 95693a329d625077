"""`flight_sim_node`: the vehicle simulator as a ROS 2 node (a hardware-in-the-loop stand-in).

Thin: it declares the parameters, converts messages at the edge (NED/FRD inside, ENU/FLU
on every topic, REP-103/REP-147), keeps time and publishes; the physics is
:class:`cpg_flight_sim.simulator.Simulator`.

Topics (relative names):

* sub ``joint_commands`` (sensor_msgs/JointState, reliable, keep-all): position [rad]
  and velocity [rad/s] by joint name (docs/architecture.md), ``header.stamp`` = the
  simulated time they apply from. Checked against ``contract.JOINT_COMMANDS`` (the
  serialized size first: the subscription is raw), refused whole and counted on
  /diagnostics by reason: too large, missing or unknown or duplicate names,
  position/velocity lengths not matching the names, NaN/inf or beyond-bound velocities,
  stamps before the command in force, stamps more than ``max_command_lead_s`` ahead of the
  node's own time (the simulated time, or in realtime pacing the system clock where
  nearer; never the newest command), and with ``single_writer`` another writer's
  commands (``_writer_ok``). A command taken before and sent again is counted as
  ``repeated``. Angles beyond the joint limits are clamped (as a saturating servo) and
  counted. An empty velocity array means zero velocity. Every writer of the topic is
  reported on /diagnostics (a second one as WARN).
* pub ``odom`` (nav_msgs/Odometry): pose of ``base_link`` (FLU) in ``odom`` (ENU), twist
  in ``base_link`` (FLU). ``imu`` (sensor_msgs/Imu, frame ``base_link``): orientation,
  body rate, specific force (reads +9.81 m/s^2 up at rest). ``aero_wrench``
  (geometry_msgs/WrenchStamped, ``base_link``): total aerodynamic force and moment about
  the c.g. ``wingtips`` (geometry_msgs/PoseArray, ``base_link``): poses[0] right tip,
  poses[1] left tip (orientation identity); ``wingtips_world`` the same in ``odom``.
  All reliable depth 100 (so best-effort and reliable subscribers both match).
* pub ``robot_description`` (latched URDF), ``/tf`` (odom -> base_link -> wing links),
  ``joint_states``, ``aero_wrench_right``/``aero_wrench_left`` (each wing's share of
  ``aero_wrench``), at ``tf_rate_hz``: :mod:`cpg_flight_sim.robot_state`.
* pub ``/clock`` (rosgraph_msgs/Clock, best-effort depth 1 as rclpy's TimeSource
  subscribes), ``/diagnostics`` (diagnostic_msgs/DiagnosticArray).
* sub ``joint_trajectory`` (trajectory_msgs/JointTrajectory), lockstep only: a stretch of
  command points (stamp plus each point's time_from_start, positions and velocities, the
  same joints), followed by cubic Hermite interpolation between its points at every RK4
  stage (second order and better in the command period, where holding a JointState is
  first order). It lets the simulator integrate up to its last point. In realtime pacing
  a trajectory is refused (counted as ``trajectory_not_lockstep``): hardware gets
  per-step ``joint_commands``.
* service ``~/reset`` (std_srvs/Trigger): back to the initial state at t = 0;
  ``~/reset_timing`` (std_srvs/Trigger): restart the realtime timing statistics.

Pacing (``pacing``):

* ``lockstep`` (docs/architecture.md): at time t the node publishes what is due at t, and
  integrates [t, t + h] only once it holds a command stamped >= t, using the latest one
  stamped <= t (before the first command: the safe state). Each stream is published at
  its rate (steps k with k % (1 / (rate h)) == 0) before the step from there is
  integrated; every 0.5 s (wall) while a wait lasts the last ``odom``, ``imu`` and
  ``/clock`` messages go out again (the same messages), so that a consumer that
  subscribed late gets them: a stuck start-up cannot deadlock. With
  ``publish_state_on_wait`` a wait longer than 20 ms (wall) also publishes them for t
  where they are not due (for a consumer whose tick is off the publish grid; where such
  waits fall depends on the machine's timing, so it is off by default). A wait longer
  than ``input_timeout_s`` (wall clock) is logged and reported on /diagnostics naming ``joint_commands``; with
  ``lockstep_on_timeout: continue`` it then runs on with the held command. With
  ``lockstep_real_time_factor`` r > 0 it also integrates at most r simulated seconds per
  wall second (slow motion: the same flight, slower).
* ``realtime``: integrates to the wall clock times ``real_time_factor`` with the latest
  command; if none arrived for ``command_timeout_s`` (wall) the wings go to
  ``safe_joint_positions_deg`` (watchdog, reported on /diagnostics). The loop times
  itself (`timing.py`) and reports on /diagnostics: ``step_lateness_ms_*`` (how long after
  its due wall time each step's state was ready), ``deadline_misses`` (steps later than
  ``realtime_deadline_s``) and ``command_to_effect_ms_*`` (a command's stamp on the system
  clock to the end of the first step that integrates it).

A terminal event (ground hit, divergence) stops the integration, is logged and reported
as ERROR on /diagnostics; ``~/reset`` starts again. Invalid parameters are refused by the
on-set callback with the reason; changes to the vehicle, step, actuator, noise or initial
state rebuild the simulator and reset it to t = 0: they are read-only while flying (refused
with the reason once the flight has started).
"""

from __future__ import annotations

import bisect
from collections import deque
import functools
import math
import time
from typing import Optional

from cpg_node_common.descriptors import described, float_range, int_range
from cpg_node_common.node_main import run
from cpg_node_common.param_guard import guard_on_set, guard_post_set
from cpg_node_common.publications import count_publications
from cpg_node_common.stamps import ns_to_stamp, stamp_to_ns  # noqa: F401 - tests import them
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from . import contract, frames
from .params import (ActuatorParams, InitialState, JOINT_NAMES, JOINT_NAMES_TWO_SEGMENT,
                     load_vehicle_config, scenario_initial_state, VehicleConfig)
from .robot_state import RobotStatePublisher
from .disturbances import (SENSOR_NAMES, SENSOR_TERMS, SENSOR_UNITS, sensor_param_name,
                           sensor_params_from, WIND_NAMES, wind_params_from)
from .sensors import CHANNELS as SENSOR_CHANNELS, LIMITS as SENSOR_LIMITS, SensorModel
from .simulator import ImuNoise, ImuReading, Simulator
from .timing import LatencyHistogram

NODE_NAME = 'flight_sim'
COMMAND_TOPIC = 'joint_commands'
WAIT_PUBLISH_S = 0.02   # lockstep: a wait longer than this (wall) publishes odom/imu/clock for t
WAIT_REPUBLISH_S = 0.5  # ... and republishes them this often (wall) while the wait lasts

PUB_STREAMS = ('odom', 'imu', 'wrench', 'wingtips', 'clock', 'tf', 'wind')
REBUILD = {*WIND_NAMES, *SENSOR_NAMES, 'vehicle_config', 'step_s', 'actuator_enabled', 'actuator_bandwidth_rad_s',
           'actuator_rate_limit_rad_s', 'imu_gyro_noise_std_rad_s', 'imu_accel_noise_std_m_s2',
           'noise_seed', 'initial_position_ned_m', 'initial_velocity_body_m_s',
           'initial_euler_deg', 'initial_omega_body_rad_s', 'hold_attitude'}
READ_ONLY = {'pacing', 'scenario_file'}
REALTIME_TICK_S = 0.001
_NO_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
# Why a joint command is refused whole (each a counter on /diagnostics; their sum is
# rejected_total).
REJECT_REASONS = ('oversized', 'missing_name', 'unknown_name', 'duplicate_name',
                  'length_mismatch', 'non_finite', 'stamp_backwards', 'stamp_ahead',
                  'other_writer', 'trajectory_not_lockstep', 'trajectory_times')
TRAJECTORY_TOPIC = 'joint_trajectory'


# The inverse of frames.state_to_enu_flu, under the name tests and tools know it by.
ros_to_state = frames.state_from_enu_flu


def _finite_msg(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)


class _Command:
    """A JointState command: held from stamp_ns; lets the simulator integrate the step
    that starts at cover_ns = stamp_ns. raw_pos: the positions before clamping."""

    __slots__ = ('stamp_ns', 'pos', 'vel', 'cover_ns', 'raw_pos')

    def __init__(self, stamp_ns, pos, vel):
        self.stamp_ns = stamp_ns
        self.pos = pos
        self.vel = vel
        self.cover_ns = stamp_ns
        self.raw_pos = pos


class _Trajectory:
    """A JointTrajectory's points: times_s (m,) as the simulator counts time, pos, vel
    (m, 8); it covers the steps that start from stamp_ns up to cover_ns (its last point's
    time less one step)."""

    __slots__ = ('stamp_ns', 'end_ns', 'cover_ns', 'times_s', 'pos', 'vel', 'raw_pos')

    def __init__(self, stamp_ns, end_ns, h_ns, times_s, pos, vel):
        self.stamp_ns = stamp_ns
        self.end_ns = end_ns
        self.cover_ns = end_ns - h_ns
        self.times_s = times_s
        self.pos = pos
        self.vel = vel
        self.raw_pos = pos


class FlightSimNode(Node):
    """The simulator node (see the module docstring)."""

    REBUILD_NAMES = REBUILD            # read-only while flying (they rebuild the model)

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._declare()
        self._counts = {k: 0 for k in ('taken', 'accepted', 'repeated', *REJECT_REASONS,
                                       'clamped_angles',
                                       'watchdog_trips', 'lockstep_timeouts',
                                       'realtime_overruns', 'nonfinite_outputs')}
        self._last_msgs = {}            # stream -> (publisher, the last message sent)
        self._sim: Optional[Simulator] = None
        self._last_refusal = ''
        # single_writer: the first writer of joint_commands (endpoint gid from the graph)
        # and its last publication sequence number; the other writers seen.
        self._single_writer = bool(self.get_parameter('single_writer').value)
        self._streams = {}              # stream id -> its last publication sequence number
        self._stream_ids = 0
        self._ours = None               # the accepted stream
        self._writers = {}              # endpoint gid -> node name, from the graph
        self._writers_at_lock = set()
        self._writer_names = []
        self._writers_checked = 0.0
        self._vehicle: Optional[VehicleConfig] = None
        self._apply_all()
        self._build_sim(self._read_params())

        # Keep-all: a reader whose history is full refuses new samples and the reliable
        # writers send them again later, where keep-last would evict the oldest whoever
        # sent it (a flood would then cost the CPG's commands, docs/faults.md).
        reliable_cmd = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                                  reliability=ReliabilityPolicy.RELIABLE)
        state_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                               reliability=ReliabilityPolicy.RELIABLE)
        clock_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.BEST_EFFORT)
        # No QoS-event handlers on the publishers: rclpy's defaults (incompatible QoS and
        # type warnings, also raised on the subscriber's side) put two waitables per
        # publisher into every executor wait (docs/faults.md).
        pub = functools.partial(self.create_publisher, event_callbacks=_NO_EVENTS)
        self._pub_odom = pub(Odometry, 'odom', state_qos)
        self._pub_imu = pub(Imu, 'imu', state_qos)
        self._pub_wrench = pub(WrenchStamped, 'aero_wrench', state_qos)
        self._pub_tips = pub(PoseArray, 'wingtips', state_qos)
        self._pub_tips_w = pub(PoseArray, 'wingtips_world', state_qos)
        self._pub_clock = pub(ClockMsg, '/clock', clock_qos)
        self._pub_wind = pub(Vector3Stamped, 'wind', state_qos)
        # With the sensor model on, odom carries the measurement and this the true state.
        self._pub_truth = pub(Odometry, 'ground_truth/odom', state_qos)
        self._pub_diag = pub(DiagnosticArray, '/diagnostics', 10)
        self._robot = RobotStatePublisher(pub, state_qos, self._world_frame, self._body_frame)
        self.published_counts = count_publications(self)
        self._robot.set_vehicle(self._sim.config)
        # Raw: the size is checked before the message is deserialized (a 15 MB message
        # took 0.5-0.9 s to turn into Python lists before it could be refused).
        self._sub = self.create_subscription(JointState, COMMAND_TOPIC, self._on_command,
                                             reliable_cmd, raw=True)
        self._sub_traj = self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC,
                                                  self._on_trajectory, reliable_cmd,
                                                  raw=True)
        self._start_gate = self._parse_required_subscribers(
            self.get_parameter('required_subscribers').value)
        self._gate_since = time.monotonic()
        self._srv = self.create_service(Trigger, '~/reset', self._on_reset)
        self._srv_timing = self.create_service(Trigger, '~/reset_timing', self._on_reset_timing)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = None
        self._make_diag_timer()
        # Realtime steps on this wall tick: 1 ms keeps the step lateness p99 under 2 ms
        # (2 ms measured 2.9 ms, docs/faults.md); lockstep only reports waits on it.
        self._tick_s = REALTIME_TICK_S if self.pacing == 'realtime' else 0.002
        self._tick_timer = self.create_timer(self._tick_s, self._on_tick, clock=self._wall)
        self.add_on_set_parameters_callback(guard_on_set(self._on_set))
        self.add_post_set_parameters_callback(guard_post_set(self, self._on_post_set))
        self.get_logger().info(
            f'flight_sim ready: pacing {self.pacing}, step {self._h_ns * 1e-9:g} s, '
            f'{self._sim.config.vehicle.wing.n_elements} elements per wing, '
            f'{"two-segment" if self._two else "one-segment"} wings, compiled backend '
            f'{self._sim.backend}')

    # ------------------------------------------------------------ parameters
    def _declare(self):
        self._my_names = []

        def d(name, value, descriptor):
            self._my_names.append(name)
            return self.declare_parameter(name, value, descriptor)
        d('vehicle_config', '', described(
            "vehicle YAML (config/vehicle.yaml layout); '' = the repository's/installed "
            'config/vehicle.yaml'))
        path = self.get_parameter('vehicle_config').value
        try:
            cfg = load_vehicle_config(path or None)
        except ValueError as exc:
            raise ValueError(f'vehicle_config: {exc}') from None
        d('scenario_file', '', described(
            "scenario YAML (config/scenarios/); its initial_state is the default of the "
            "initial_* parameters (a params file or -p still wins); '' = the vehicle "
            "config's initial state", read_only=True))
        try:
            init = scenario_initial_state(self.get_parameter('scenario_file').value,
                                          cfg.initial_state)
        except ValueError as exc:
            raise ValueError(f'scenario_file: {exc}') from None
        d('step_s', float(cfg.sim.step_s), float_range(
            'RK4 step h [s]; a whole number of nanoseconds; must divide every publish period '
            'and the command period (default: vehicle config sim.step_s)', 1e-5, 0.01))
        d('pacing', 'lockstep', described("'lockstep' (deterministic) or 'realtime' (wall clock "
                                      'x real_time_factor)', read_only=True))
        d('required_subscribers', [''], described(
            "lockstep: publish nothing and do not start until each listed output has that "
            "many matched subscribers, as 'topic=N' (e.g. 'odom=2'), and joint_commands=N "
            "that many matched publishers; [''] = start at once. A recorder then holds the "
            'flight from t = 0 and no first command is lost', read_only=True))
        pacing = self.get_parameter('pacing').value
        d('single_writer', pacing == 'lockstep', described(
            'accept joint_commands from the first writer only (while it lives); a second '
            'writer is reported on /diagnostics either way (default: on in lockstep)'))
        d('publish_state_on_wait', False, described(
            'lockstep: a wait longer than 20 ms (wall) also publishes odom, imu and /clock '
            'at the time waited at where they are not due, for a consumer whose tick is off '
            'their publish grid (a controller period not a multiple of the odom period). '
            'Where waits fall depends on the machine, so these extra samples do too; off '
            '(the default), a consumer must tick on the grid'))
        d('real_time_factor', 1.0, float_range('realtime pacing: simulated s per wall s',
                                               0.01, 100.0))
        d('lockstep_real_time_factor', 0.0, float_range(
            'lockstep: at most this many simulated s per wall s (slow motion: the same '
            'flight, slower); 0 = as fast as the loop allows', 0.0, 100.0))
        for name, default, what in (('odom_rate_hz', 100.0, 'odom'), ('imu_rate_hz', 100.0,
                                                                       'imu'),
                                    ('wrench_rate_hz', 100.0, 'aero_wrench'),
                                    ('wingtips_rate_hz', 100.0, 'wingtips, wingtips_world'),
                                    ('clock_rate_hz', 100.0, '/clock'),
                                    ('tf_rate_hz', 100.0, '/tf, joint_states, '
                                     'aero_wrench_right, aero_wrench_left'),
                                    ('wind_rate_hz', 100.0, 'wind (only while the wind is '
                                     'on)')):
            d(name, default, float_range(
                f'publish rate of {what} in simulated time [Hz]; 0 = off; 1/(rate h) must be '
                'a whole number', 0.0, 1e5))
        d('diagnostics_period_s', 1.0, float_range('period of /diagnostics (wall clock) [s]',
                                                   0.05, 60.0))
        d('input_timeout_s', 2.0, float_range(
            'lockstep: wall-clock wait for joint_commands before it is reported [s]',
            0.01, 3600.0))
        d('lockstep_on_timeout', 'wait', described(
            "lockstep, after input_timeout_s: 'wait' (stay deterministic) or 'continue' "
            '(run on with the held command at the wall clock rate)'))
        d('command_timeout_s', 0.1, float_range(
            'realtime watchdog: commands older than this (wall) put the wings in the safe '
            'state [s]', 0.001, 60.0))
        d('max_command_lead_s', 1.0, float_range(
            'a command stamped more than this ahead of its time reference and of the '
            'newest accepted stamp is refused (stamp_ahead): one such stamp, accepted, '
            'would make every real command after it "stamped backwards". Reference: the '
            'simulated time; in realtime pacing, whichever of it and the system clock is '
            'nearer the stamp [s]', 0.05, 3600.0))
        d('safe_joint_positions_deg', [0.0] * 6, described(
            'safe wing state (6 or 8 joint angles, architecture order) [deg]: watchdog '
            'target and the command before the first one'))
        d('actuator_enabled', bool(cfg.actuator.enabled), described(
            'servo model (first-order lag + rate limit) between command and joint'))
        d('actuator_bandwidth_rad_s', float(cfg.actuator.bandwidth_rad_s), float_range(
            'servo model bandwidth [rad/s]', 0.1, 1e5))
        d('actuator_rate_limit_rad_s', float(cfg.actuator.rate_limit_rad_s), float_range(
            'servo model rate limit [rad/s]', 0.01, 1e5))
        d('imu_gyro_noise_std_rad_s', 0.0, float_range('IMU rate noise std [rad/s]', 0.0, 10.0))
        d('imu_accel_noise_std_m_s2', 0.0, float_range('IMU specific-force noise std [m/s^2]',
                                                       0.0, 100.0))
        d('noise_seed', 0, int_range('seed of the IMU noise generator', 0, 2 ** 31 - 1))
        arr = None
        d('initial_position_ned_m', list(init.position_ned_m), described(
            'initial c.g. position, world NED [m] (default: vehicle config)', ptype=arr))
        d('initial_velocity_body_m_s', list(init.velocity_body_m_s), described(
            'initial velocity, body FRD [m/s]', ptype=arr))
        d('initial_euler_deg', [math.degrees(a) for a in init.euler_rad], described(
            'initial roll, pitch, yaw (aerospace ZYX, NED) [deg]', ptype=arr))
        d('initial_omega_body_rad_s', list(init.omega_body_rad_s), described(
            'initial body rate, FRD [rad/s]', ptype=arr))
        d('hold_attitude', False, described('freeze the attitude (forces-only runs)'))
        # Wind (cpg_flight_sim.wind; docs/robustness.md): off by default.
        d('wind_steady_enu_m_s', [0.0, 0.0, 0.0], described(
            'steady wind, world ENU (east, north, up) [m/s], the velocity of the air'))
        d('wind_turbulence', 'none', described(
            "Dryden turbulence (MIL-F-8785C low altitude): 'none', 'light', 'moderate', "
            "'severe' (W20 = 15, 30, 45 kt)"))
        d('wind_turbulence_w20_m_s', 0.0, float_range(
            'W20, the wind speed 20 ft above ground setting the turbulence intensity '
            '(sigma_w = 0.1 W20) [m/s]; 0 = the level of wind_turbulence', 0.0, 50.0))
        d('wind_turbulence_airspeed_m_s', 5.0, float_range(
            "airspeed V turning the Dryden spatial spectra into time (frozen turbulence) "
            '[m/s]: the vehicle\'s flight speed', 0.1, 100.0))
        d('wind_turbulence_altitude_m', 50.0, float_range(
            'altitude of the Dryden scale lengths and intensities [m] (clamped to 10-1000 ft)',
            0.0, 10000.0))
        d('wind_turbulence_heading_deg', 0.0, float_range(
            'compass heading (clockwise from north) of the turbulence u axis where the '
            'steady wind has no horizontal part [deg]', -360.0, 360.0))
        d('wind_seed', 0, int_range('seed of the turbulence stream', 0, 2 ** 31 - 1))
        d('wind_gusts', [0.0], described(
            '1-cosine gusts, 5 numbers each: start [s], duration [s], amplitude east, north, '
            'up [m/s] (w = A/2 (1 - cos(2 pi (t - t0)/T)) for t0 <= t <= t0 + T); [0.0] = '
            'none', ptype=arr))
        # Sensor model of odom and imu (cpg_flight_sim.sensors): off by default.
        for c in SENSOR_CHANNELS:
            unit, what = SENSOR_UNITS[c]
            for t, _, text in SENSOR_TERMS:
                d(sensor_param_name(c, t), 0.0, float_range(f'{what}: {text} [{unit.replace("_", "/", 1)}'
                                         + ('/sqrt(s)' if t == 'walk' else '') + ']',
                                         0.0, SENSOR_LIMITS[c]))
        d('sensor_delay_s', 0.0, float_range(
            'odom/imu delivered this late (the state sampled then, stamped now) [s]; a whole '
            'number of odom periods', 0.0, 1.0))
        d('sensor_seed', 0, int_range('seed of the sensor noise stream', 0, 2 ** 31 - 1))
        d('world_frame_id', 'odom', described('frame_id of the world (ENU)'))
        d('body_frame_id', 'base_link', described('frame_id of the body (FLU)'))
        d('realtime_deadline_s', 0.001, float_range(
            'realtime: a step whose state is ready later than this after its due wall time '
            'is a deadline miss (default one 1 kHz step) [s]', 1e-5, 1.0))
        d('max_steps_per_callback', 2000, int_range(
            'lockstep/realtime: most steps integrated in one callback', 1, 1000000))

    def _read_params(self, overrides=None):
        vals = {n: self.get_parameter(n).value for n in self._my_names}
        if overrides:
            vals.update(overrides)
        return vals

    def _check(self, vals) -> Optional[str]:
        """Reason the parameter set is unacceptable, or None."""
        try:
            cfg = load_vehicle_config(vals['vehicle_config'] or None)
        except ValueError as exc:
            return f'vehicle_config: {exc}'
        h = float(vals['step_s'])
        h_ns = round(h * 1e9)
        if abs(h_ns - h * 1e9) > 1e-3 or h_ns <= 0:
            return f'step_s = {h} must be a whole number of nanoseconds'
        for s in PUB_STREAMS:
            rate = float(vals[f'{s}_rate_hz'])
            if rate == 0.0:
                continue
            n = 1.0 / (rate * h) if rate * h > 0.0 else math.inf
            if not math.isfinite(n) or n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6:
                return (f'{s}_rate_hz = {rate:g}: the step rate {1 / h:g} Hz must be a whole '
                        f'multiple of it (accepted: {1 / h:g} / n Hz, or 0 = off)')
        if vals['pacing'] not in ('lockstep', 'realtime'):
            return f"pacing = {vals['pacing']!r}: accepted 'lockstep' or 'realtime'"
        if vals['lockstep_on_timeout'] not in ('wait', 'continue'):
            return (f"lockstep_on_timeout = {vals['lockstep_on_timeout']!r}: accepted 'wait' "
                    "or 'continue'")
        safe = list(vals['safe_joint_positions_deg'])
        n_j = 8 if cfg.vehicle.wing.two_segment else 6
        if len(safe) not in (6, n_j) or not all(math.isfinite(v) for v in safe):
            return (f'safe_joint_positions_deg must be {n_j} finite angles (or 6 with the fold '
                    f'joints at 0), got {safe}')
        for n in ('initial_position_ned_m', 'initial_velocity_body_m_s', 'initial_euler_deg',
                  'initial_omega_body_rad_s'):
            v = list(vals[n])
            if len(v) != 3 or not all(math.isfinite(a) for a in v):
                return f'{n} must be 3 finite numbers, got {v}'
        try:
            ActuatorParams(enabled=bool(vals['actuator_enabled']),
                           bandwidth_rad_s=vals['actuator_bandwidth_rad_s'],
                           rate_limit_rad_s=vals['actuator_rate_limit_rad_s'])
            init = self._initial_from(vals)
            alt = -init.position_ned_m[2]
            if alt < cfg.sim.ground_altitude_m:
                return (f'initial_position_ned_m: altitude {alt:g} m is below the ground '
                        f'floor {cfg.sim.ground_altitude_m:g} m (NED z is down: use z < 0)')
        except ValueError as exc:
            return str(exc)
        for f in ('world_frame_id', 'body_frame_id'):
            if not vals[f]:
                return f'{f} must not be empty'
        try:
            wind_params_from(vals)
            sensors = sensor_params_from(vals)
        except ValueError as exc:
            return str(exc)
        if sensors.enabled:
            odom, imu = float(vals['odom_rate_hz']), float(vals['imu_rate_hz'])
            if odom <= 0.0 or imu not in (0.0, odom):
                return ('the sensor model samples once per odom period and both odom and imu '
                        f'carry that sample: odom_rate_hz (= {odom:g}) must be > 0 and '
                        f'imu_rate_hz (= {imu:g}) equal to it or 0')
            try:
                sensors.delay_samples(1.0 / odom)
            except ValueError as exc:
                return str(exc)
        return None

    @staticmethod
    def _initial_from(vals) -> InitialState:
        return InitialState(position_ned_m=tuple(vals['initial_position_ned_m']),
                            velocity_body_m_s=tuple(vals['initial_velocity_body_m_s']),
                            euler_rad=tuple(math.radians(a) for a in vals['initial_euler_deg']),
                            omega_body_rad_s=tuple(vals['initial_omega_body_rad_s']))

    def _on_set(self, params):
        mine = {p.name: p.value for p in params if p.name in self._my_names}
        if not mine:
            return SetParametersResult(successful=True)
        for n in mine:
            if n in READ_ONLY:
                return SetParametersResult(successful=False,
                                           reason=f'{n} is read-only (set it at start-up)')
        rebuild = sorted(set(mine) & REBUILD)
        if rebuild and self._sim is not None and self._sim.k > 0 and not self._sim.terminated:
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(rebuild)}: read-only while flying (t = {self._sim.t:.3f} s): '
                'a change rebuilds the simulator, which would restart the flight at t = 0 '
                'under the running CPG and controller; set it before the flight starts '
                'or restart the node with the new value'))
        reason = self._check(self._read_params(mine))
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _on_post_set(self, params):
        names = {p.name for p in params}
        self._apply_all()
        if names & REBUILD:
            self._build_sim(self._read_params())
            self.get_logger().info(f'rebuilt the simulator for {sorted(names & REBUILD)}; '
                                   'reset to t = 0')
        if 'diagnostics_period_s' in names:
            self._make_diag_timer()

    def _apply_all(self):
        vals = self._read_params()
        reason = self._check(vals)
        if reason is not None:
            raise ValueError(reason)
        self.pacing = vals['pacing']
        self._single_writer = bool(vals['single_writer'])
        self._state_on_wait = bool(vals['publish_state_on_wait'])
        self._rtf = float(vals['real_time_factor'])
        self._lockstep_rtf = float(vals['lockstep_real_time_factor'])
        self._throttle0 = None          # (wall s, step) the lockstep cap counts from
        self._input_timeout = float(vals['input_timeout_s'])
        self._on_timeout = vals['lockstep_on_timeout']
        self._cmd_timeout = float(vals['command_timeout_s'])
        self._max_lead_ns = round(float(vals['max_command_lead_s']) * 1e9)
        self._deadline_s = float(vals['realtime_deadline_s'])
        self._max_steps = int(vals['max_steps_per_callback'])
        self._world_frame = vals['world_frame_id']
        self._body_frame = vals['body_frame_id']
        self._diag_period = float(vals['diagnostics_period_s'])
        h = float(vals['step_s'])
        self._every = {}
        for s in PUB_STREAMS:
            rate = float(vals[f'{s}_rate_hz'])
            self._every[s] = 0 if rate == 0.0 else int(round(1.0 / (rate * h)))
        safe = np.radians(np.asarray(vals['safe_joint_positions_deg'], dtype=float))
        self._safe = np.concatenate([safe, np.zeros(8 - safe.shape[0])])

    def _build_sim(self, vals):
        cfg = load_vehicle_config(vals['vehicle_config'] or None)
        act = ActuatorParams(enabled=bool(vals['actuator_enabled']),
                             bandwidth_rad_s=vals['actuator_bandwidth_rad_s'],
                             rate_limit_rad_s=vals['actuator_rate_limit_rad_s'])
        cfg = cfg.replace(actuator=act, initial_state=self._initial_from(vals))
        h = float(vals['step_s'])
        self._h_ns = int(round(h * 1e9))
        noise = ImuNoise(float(vals['imu_gyro_noise_std_rad_s']),
                         float(vals['imu_accel_noise_std_m_s2']))
        self._sim = Simulator(cfg, step_s=self._h_ns * 1e-9, hold_attitude=bool(
            vals['hold_attitude']), imu_noise=noise,
            rng=np.random.default_rng(int(vals['noise_seed'])), wind=wind_params_from(vals))
        sensors = sensor_params_from(vals)
        self._sensor = SensorModel(sensors, 1.0 / float(vals['odom_rate_hz'])) \
            if sensors.enabled else None
        self._two = cfg.vehicle.wing.two_segment
        self._names = JOINT_NAMES_TWO_SEGMENT if self._two else JOINT_NAMES
        self._index = {n: i for i, n in enumerate(self._names)}
        self._lo, self._hi = cfg.joints.arrays()
        if getattr(self, '_robot', None) is not None:
            self._robot.set_vehicle(self._sim.config)
        self._reset_run()

    def _reset_run(self):
        self._sim.reset()
        if self._sensor is not None:
            self._sensor.reset()
        self._measurement = None        # (step, state, specific force) of the last sample
        self._seen = set()
        self._seen_order = deque()
        self._last_checked = None
        self._last_msgs = {}
        self._cmds = deque()
        self._last_stamp_ns = None
        self._applied = None
        self._published = {s: -1 for s in PUB_STREAMS}
        self._throttle0 = None
        self._wait_since = None
        self._wait_reported = False
        self._waited_s = 0.0
        self._last_heartbeat = time.monotonic()
        self._event_logged = False
        self._wall0 = None              # realtime: set at the first tick (grid on the ticks)
        self._ages = deque(maxlen=256)
        self._k_wall0 = 0
        self._last_cmd_wall = None
        self._watchdog = False
        self._stats_wall = time.monotonic()
        self._stats_k = 0
        self._rtf_measured = 0.0
        self._reset_timing()

    def _reset_timing(self):
        self._lateness = LatencyHistogram()
        self._effect = LatencyHistogram()
        self._effect_pending = None     # stamp [ns] of the command applied, effect not timed

    def _make_diag_timer(self):
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        self._diag_timer = self.create_timer(self._diag_period, self._publish_diagnostics,
                                             clock=self._wall)

    # ------------------------------------------------------------ commands
    def _on_command(self, raw: bytes, info: dict):
        # Drain what else is queued before returning to the executor. The executor costs
        # ~0.1-0.2 ms per callback, so a single-threaded Python node taking one message
        # per callback falls behind a flood of ~5 k/s; its reader's history then fills
        # (a keep-last one evicted the CPG's valid commands with the flood; keep-all
        # refuses and has them resent, docs/faults.md). A take and check cost ~20 us.
        self._take_command(raw, info)
        self._drain_commands()

    # Messages taken per call of _drain_commands, a bound so a flood cannot starve the
    # tick timer and the diagnostics (the executor runs them in between).
    _DRAIN_MAX = 2000

    def _drain_commands(self) -> None:
        """Take the joint commands queued on the subscription (at most _DRAIN_MAX)."""
        for _ in range(self._DRAIN_MAX):
            queued = self._take_queued_command()
            if queued is None:
                break
            self._take_command(*queued)

    @staticmethod
    def _system_clock_age_ns(stamp_ns: int) -> Optional[int]:
        """Now minus a stamp on the system clock (a producer on the wall clock, the HIL
        case), or None for a stamp in simulated time (more than 60 s away)."""
        age = time.time_ns() - stamp_ns
        return age if abs(age) < 60_000_000_000 else None

    def _take_queued_command(self):
        """(serialized bytes, message info) of the next queued joint command, or None (the
        executor's own take, rclpy's Subscription has no public take; rclpy is pinned in
        requirements.txt). The context may be gone at shutdown: then None."""
        sub = self._sub
        try:
            with sub.handle:
                return sub.handle.take_message(sub.msg_type, sub.raw)
        except Exception:  # noqa: BLE001 - shutting down (the handle is invalid)
            return None

    def _refuse(self, reason: str, detail: str = '') -> None:
        self._counts[reason] += 1
        self._last_refusal = f'{reason}: {detail}' if detail else reason

    def _take_command(self, raw: bytes, info: Optional[dict]):
        cmd = self._intake_joint_state(raw, info)
        if cmd is None:
            return
        self._counts['accepted'] += 1
        self._last_cmd_wall = time.monotonic()
        if self.pacing == 'realtime':
            self._cmds.clear()
            self._cmds.append(cmd)
            # Age on arrival against the system clock; sim-time stamps are skipped.
            age = self._system_clock_age_ns(cmd.stamp_ns)
            if age is not None:
                self._ages.append(age)
        else:
            self._insert_lockstep(cmd)
            self._pump_lockstep()

    def _insert_lockstep(self, cmd: _Command) -> None:
        """Keep the lockstep commands in stamp order; the same stamp: the newer one wins."""
        cmds = self._cmds
        if not cmds or cmd.stamp_ns > cmds[-1].stamp_ns:
            cmds.append(cmd)
            return
        i = bisect.bisect_left([c.stamp_ns for c in cmds], cmd.stamp_ns)
        if i < len(cmds) and cmds[i].stamp_ns == cmd.stamp_ns:
            cmds[i] = cmd
        else:
            cmds.insert(i, cmd)

    def _own_time_ns(self, stamp: int) -> int:
        """The node's own time a command stamp is measured against: the simulated time;
        in realtime pacing whichever of it and the system clock is nearer the stamp (a
        CPG on /clock stamps in simulated time, one on the wall clock on the system
        clock)."""
        ref = self._sim.k * self._h_ns
        if self.pacing == 'realtime':
            wall = time.time_ns()
            if abs(stamp - wall) < abs(stamp - ref):
                ref = wall
        return ref

    def _intake_joint_state(self, raw: bytes, info: Optional[dict]) -> Optional[_Command]:
        """One serialized JointState checked against `contract.JOINT_COMMANDS`: the
        command, or None (refused, counted by reason: its writer's, if it is not the
        accepted writer's, else what is wrong with it). Sizes first, before any work."""
        self._counts['taken'] += 1
        if len(raw) > contract.MAX_MESSAGE_BYTES:
            cmd, reason, detail = None, 'oversized', f'{len(raw)} bytes'
        else:
            cmd, reason, detail = self._check_joint_state(raw)
        if not self._take_checked(cmd, reason, detail, info):
            return None
        own = self._own_time_ns(cmd.stamp_ns)
        if cmd.stamp_ns <= own + self._ahead_tolerance_ns():
            # A command ahead of the node's time by more than a step of the CPG's promise
            # does not raise the bar for the ones after it.
            self._last_stamp_ns = cmd.stamp_ns if self._last_stamp_ns is None else max(
                self._last_stamp_ns, cmd.stamp_ns)
        return cmd

    def _take_checked(self, item, reason, detail, info) -> bool:
        """What a checked command or stretch goes through, both kinds alike: its writer,
        a repeat (taken before and sent again: the CPG re-sends a set's commands when the
        loop waits; counted as a repeat, not a refusal), a refusal counted by reason; an
        accepted one is remembered and its clamped angles counted. True if accepted."""
        if not self._writer_ok(info, reason is None):
            return False
        if reason == 'stamp_backwards' and self._is_repeat(self._last_checked):
            self._counts['repeated'] += 1
            return False
        if reason is not None:
            self._refuse(reason, detail)
            return False
        self._remember(item)
        nc = int(np.count_nonzero(item.pos != item.raw_pos))
        if nc:
            self._counts['clamped_angles'] += nc
        return True

    _REMEMBER = 4096      # accepted commands remembered, to tell a repeat from a refusal

    def _remember(self, cmd: _Command) -> None:
        key = (cmd.stamp_ns, cmd.raw_pos.tobytes(), cmd.vel.tobytes())
        self._seen.add(key)
        self._seen_order.append(key)
        if len(self._seen_order) > self._REMEMBER:
            self._seen.discard(self._seen_order.popleft())

    def _is_repeat(self, key) -> bool:
        return key is not None and key in self._seen

    def _check_joint_state(self, raw: bytes):
        """(command, None, '') or (None, reason, detail) for a serialized JointState."""
        self._last_checked = None
        try:
            msg = deserialize_message(raw, JointState)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            return None, 'oversized', f'not a JointState: {exc}'
        n = len(msg.name)
        if max(n, len(msg.position), len(msg.velocity), len(msg.effort)) > contract.MAX_JOINTS \
                or len(msg.header.frame_id) > contract.MAX_TEXT \
                or any(len(x) > contract.MAX_TEXT for x in msg.name):
            return None, 'oversized', 'more entries or longer names than any vehicle has'
        idx, reason = self._names_reason(list(msg.name))
        if reason:
            return None, reason, ''
        if len(msg.position) != n or len(msg.velocity) not in (0, n):
            return None, 'length_mismatch', ''
        p = np.asarray(msg.position, dtype=float)
        v = np.asarray(msg.velocity, dtype=float) if len(msg.velocity) else np.zeros(n)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))
                and np.all(np.abs(v) <= contract.MAX_JOINT_RATE_RAD_S)):
            return None, 'non_finite', ''
        pos = np.zeros(8)
        vel = np.zeros(8)
        pos[idx] = p
        vel[idx] = v
        stamp = stamp_to_ns(msg.header.stamp)
        own = self._own_time_ns(stamp)
        if stamp < self._stamp_floor_ns(own):
            self._last_checked = (stamp, pos.tobytes(), vel.tobytes())
            return None, 'stamp_backwards', ''
        # The lead from the node's own time, never from the last command accepted: a chain
        # of commands each a little ahead of the one before got through that way.
        if stamp > own + self._max_lead_ns:
            return None, 'stamp_ahead', f'{(stamp - own) * 1e-9:.3f} s ahead'
        cmd = _Command(stamp, np.clip(pos, self._lo, self._hi), vel)
        cmd.raw_pos = pos
        return cmd, None, ''

    def _on_trajectory(self, raw: bytes, info: dict):
        traj = self._intake_joint_trajectory(raw, info)
        if traj is None:
            return
        self._counts['accepted'] += 1
        self._last_cmd_wall = time.monotonic()
        self._insert_lockstep(traj)
        self._pump_lockstep()

    def _intake_joint_trajectory(self, raw: bytes, info: Optional[dict]):
        """One serialized JointTrajectory checked against `contract.JOINT_TRAJECTORY`
        (lockstep only): the stretch, or None (refused, counted by reason as a command)."""
        self._counts['taken'] += 1
        if len(raw) > contract.MAX_TRAJECTORY_BYTES:
            traj, reason, detail = None, 'oversized', f'{len(raw)} bytes'
        elif self.pacing != 'lockstep':
            traj, reason, detail = None, 'trajectory_not_lockstep', 'hardware gets joint_commands'
        else:
            traj, reason, detail = self._check_joint_trajectory(raw)
        return traj if self._take_checked(traj, reason, detail, info) else None

    def _names_reason(self, names):
        """(joint indices, None) or (None, reason) for a message's joint names."""
        n = len(names)
        if len(set(names)) != n:
            return None, 'duplicate_name'
        if any(x not in self._index for x in names):
            return None, 'unknown_name'
        if n != len(self._names):
            return None, 'missing_name'
        return [self._index[x] for x in names], None

    def _check_joint_trajectory(self, raw: bytes):
        """(stretch, None, '') or (None, reason, detail) for a serialized JointTrajectory."""
        self._last_checked = None
        try:
            msg = deserialize_message(raw, JointTrajectory)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            return None, 'oversized', f'not a JointTrajectory: {exc}'
        names = list(msg.joint_names)
        m = len(msg.points)
        if len(names) > contract.MAX_JOINTS or m > contract.MAX_TRAJECTORY_POINTS \
                or len(msg.header.frame_id) > contract.MAX_TEXT \
                or any(len(x) > contract.MAX_TEXT for x in names):
            return None, 'oversized', f'{len(names)} joints, {m} points'
        idx, reason = self._names_reason(names)
        if reason:
            return None, reason, ''
        n = len(idx)
        if m < 2:
            return None, 'length_mismatch', f'{m} points (at least 2)'
        pos = np.zeros((m, 8))
        vel = np.zeros((m, 8))
        offsets = np.empty(m, dtype=np.int64)
        for i, pt in enumerate(msg.points):
            if len(pt.positions) != n or len(pt.velocities) != n:
                return None, 'length_mismatch', f'point {i}'
            pos[i, idx] = pt.positions
            vel[i, idx] = pt.velocities
            offsets[i] = stamp_to_ns(pt.time_from_start)
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
                and np.all(np.abs(vel) <= contract.MAX_JOINT_RATE_RAD_S)):
            return None, 'non_finite', ''
        if offsets[0] != 0 or np.any(np.diff(offsets) <= 0) \
                or offsets[-1] > contract.MAX_TRAJECTORY_S * 1e9:
            return None, 'trajectory_times', ('time_from_start must start at 0, increase, '
                                              f'and end within {contract.MAX_TRAJECTORY_S:g} s')
        stamp = stamp_to_ns(msg.header.stamp)
        own = self._own_time_ns(stamp)
        if stamp < self._stamp_floor_ns(own):
            self._last_checked = (stamp, pos.tobytes(), vel.tobytes())
            return None, 'stamp_backwards', ''
        if stamp > own + self._max_lead_ns:
            return None, 'stamp_ahead', f'{(stamp - own) * 1e-9:.3f} s ahead'
        times = np.array([self._stamp_s(int(stamp + o)) for o in offsets])
        traj = _Trajectory(stamp, int(stamp + offsets[-1]), self._h_ns, times,
                           np.clip(pos, self._lo, self._hi), vel)
        traj.raw_pos = pos
        return traj, None, ''

    def _ahead_tolerance_ns(self) -> int:
        """How far ahead of the node's time an accepted stamp still counts as the newest
        (the floor for stamp_backwards): realtime, the command timeout (a producer's
        clock a little ahead); lockstep, the whole lead (commands come in stamp order
        and are kept so, the floor is the command in force, _stamp_floor_ns)."""
        return int(self._cmd_timeout * 1e9) if self.pacing == 'realtime' else self._max_lead_ns

    def _stamp_floor_ns(self, own: int) -> int:
        """Commands stamped before this are refused as stamped backwards."""
        if self.pacing == 'lockstep':
            # The command in force at the simulated time: the newest stamped <= t.
            floor = None
            for c in self._cmds:
                if c.stamp_ns <= own:
                    floor = c.stamp_ns
                else:
                    break
            return -1 if floor is None else floor
        return -1 if self._last_stamp_ns is None else self._last_stamp_ns

    def _writer_ok(self, info: Optional[dict], valid: bool) -> bool:
        """single_writer: only the accepted writer's commands.

        rclpy's message info has no publisher id, so writers are told apart by their
        publication sequence numbers: each writer numbers its messages 1, 2, 3, ... and a
        reliable keep-all reader gets them in order, so each message continues the one
        stream whose last number is one less (a new writer starts at 1). The accepted
        stream is the first to deliver a valid command. Where two streams have the same
        last number (another writer has sent exactly as many), the message goes to the
        accepted stream only if it is a valid command. Once a writer has left the graph
        (a restarted CPG), the next stream with a valid command is accepted.
        """
        seq = None if info is None else info.get('publication_sequence_number')
        if seq is None or seq <= 0 or not self._single_writer:
            return True                 # no numbers from the middleware: nothing to tell
        heads = self._streams
        candidates = [sid for sid, head in heads.items() if head == seq - 1]
        if self._ours in candidates and (len(candidates) == 1 or valid):
            sid = self._ours
        elif candidates:
            sid = next(c for c in candidates if c != self._ours)
        else:
            self._stream_ids += 1
            sid = self._stream_ids
            if len(heads) >= 32:        # forget the stream heard from longest ago
                heads.pop(next(k for k in heads if k != self._ours))
        heads.pop(sid, None)
        heads[sid] = seq                # most recent last (dict order)
        if self._ours is None or self._writer_left():
            if valid:
                self._ours = sid
                self._update_writers()
                self._writers_at_lock = set(self._writers)
            return True
        if sid == self._ours:
            return True
        self._refuse('other_writer', f'publication sequence number {seq} (another stream)')
        return False

    def _writer_left(self) -> bool:
        """True if a writer present when the accepted stream was chosen has left the
        graph (looked up at most every 50 ms: a flood of another writer's commands must
        not cost a graph query each)."""
        now = time.monotonic()
        if now - self._writers_checked < 0.05:
            return False
        self._writers_checked = now
        self._update_writers()
        if self._writers_at_lock - set(self._writers):
            self._ours = None
            return True
        return False

    def _update_writers(self) -> None:
        """The writers of joint_commands from the graph (endpoint gid -> node name)."""
        try:
            infos = (self.get_publishers_info_by_topic(self._sub.topic_name)
                     + self.get_publishers_info_by_topic(self._sub_traj.topic_name))
        except Exception:  # noqa: BLE001 - shutting down
            return
        self._writers = {bytes(i.endpoint_gid): f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                         for i in infos}
        names = sorted(set(self._writers.values()))     # a node with both topics: once
        if len(names) > 1 and names != self._writer_names:
            self.get_logger().warning(
                f'{len(names)} writers on {COMMAND_TOPIC}: {", ".join(names)}; '
                + ('only the first one\'s commands are accepted (single_writer)'
                   if self._single_writer else 'all are accepted (single_writer off)'))
        self._writer_names = names

    # ------------------------------------------------------------ lockstep
    def _steps_to_next_publish(self, k: int) -> int:
        n = None
        for s, every in self._every.items():
            if every > 0:
                m = every - (k % every)
                n = m if n is None else min(n, m)
        return self._max_steps if n is None else n

    def _apply(self, cmd: Optional[_Command]):
        if cmd is self._applied and cmd is not None:
            return
        if cmd is None:
            if self._applied == 'safe':
                return
            self._sim.set_command(self._safe, np.zeros(8), stamp=0.0)
            self._applied = 'safe'
            return
        self._sim.set_command(cmd.pos, cmd.vel, stamp=self._stamp_s(cmd.stamp_ns))
        self._applied = cmd

    def _stamp_s(self, stamp_ns: int) -> float:
        """A stamp in seconds as the simulator counts its own time (k h): a stamp on the
        step grid becomes exactly the float of that step's time, so the velocity
        extrapolation from it (t - stamp) is exactly 0 there, as in the in-process loop;
        stamp_ns * 1e-9 rounds differently and made the two flights drift apart from
        1e-16 (1e-6 by 30 s)."""
        k, rest = divmod(stamp_ns, self._h_ns)
        return k * self._sim.h + rest * 1e-9

    def _parse_required_subscribers(self, entries):
        """[(publisher, n)] from 'topic=N' entries; a clear error names a bad entry."""
        # Outputs count their matched readers; the command input (joint_commands=N)
        # counts its matched writers, so the CPG's first commands are not lost either.
        by_topic = {p.topic_name: (p, p.get_subscription_count) for p in self.publishers}
        by_topic[self._sub.topic_name] = (self._sub, self._sub.get_publisher_count)
        gate = []
        for entry in entries:
            if not entry:
                continue
            topic, sep, n = entry.partition('=')
            name = topic if topic.startswith('/') else '/' + topic
            if not sep or not n.strip().isdigit() or name not in by_topic:
                raise ValueError(
                    f"required_subscribers: {entry!r} is not 'topic=N' with one of "
                    f"{', '.join(sorted(by_topic))} and a whole number N")
            gate.append((name, by_topic[name][1], int(n)))
        return gate

    def _gate_closed(self) -> bool:
        """True while a required subscriber has not matched yet (lockstep start gate)."""
        if not self._start_gate:
            return False
        missing = [(topic, have, n) for topic, have, n in
                   ((topic, count(), n) for topic, count, n in self._start_gate) if have < n]
        if not missing:
            self.get_logger().info('lockstep start: every required subscriber has matched')
            self._start_gate = []
            return False
        waited = time.monotonic() - self._gate_since
        if waited > self._input_timeout:
            self.get_logger().warning(
                'lockstep start: still waiting for subscribers: ' + ', '.join(
                    f'{t} has {have} of {n}' for t, have, n in missing),
                throttle_duration_sec=5.0)
        return True

    def _pump_lockstep(self, force_continue=False):
        if self._gate_closed():
            return
        sim = self._sim
        budget = self._max_steps
        cap = None
        if self._lockstep_rtf > 0.0:
            now = time.monotonic()
            if self._throttle0 is None:
                self._throttle0 = (now, sim.k)
            cap = self._throttle0[1] + int((now - self._throttle0[0]) * self._lockstep_rtf
                                           / sim.h)
        while budget > 0 and not sim.terminated:
            k = sim.k
            t_ns = k * self._h_ns
            self._publish_due(k)
            cmds = self._cmds
            while len(cmds) > 1 and cmds[1].stamp_ns <= t_ns:
                cmds.popleft()
            if not cmds or cmds[-1].cover_ns < t_ns:
                if not force_continue:
                    if self._wait_since is None:
                        self._wait_since = time.monotonic()
                    return
                n = min(budget, self._steps_to_next_publish(k))
                cur = cmds[0] if cmds and cmds[0].stamp_ns <= t_ns else None
            else:
                self._wait_since = None
                self._wait_reported = False
                cur = cmds[0] if cmds[0].stamp_ns <= t_ns else None
                nxt = (cmds[1].stamp_ns if len(cmds) > 1 else
                       (cmds[0].stamp_ns if cur is None else None))
                last = cmds[-1].cover_ns
                n = min(budget, self._steps_to_next_publish(k), (last - t_ns) // self._h_ns + 1)
                if nxt is not None:
                    n = min(n, -(-(nxt - t_ns) // self._h_ns))
                n = max(1, int(n))
            if cap is not None:
                if k >= cap:
                    return                      # slow motion: the wall timer resumes
                n = min(n, cap - k)
            if isinstance(cur, _Trajectory):
                # Interpolated between its points (the last one extrapolated beyond it).
                _, ev = sim.run_schedule(cur.times_s, cur.pos, cur.vel, n,
                                         interpolation='hermite')
                self._applied = cur
            else:
                self._apply(cur)
                ev = sim.advance(n)
            budget -= n
            if ev is not None:
                self._on_event()
                return

    def _publish_state_before_wait(self, k):
        for s in ('odom', 'imu', 'clock'):
            if self._published[s] != k:
                self._publish(s, k)

    def _on_tick(self):
        """Wall timer: lockstep wait reports / timeout; realtime stepping."""
        if self._sim.terminated:
            if not self._event_logged:
                self._on_event()
            return
        now = time.monotonic()
        if self.pacing == 'lockstep':
            if self._gate_closed():
                return
            if self._wait_since is None:
                self._pump_lockstep()          # start-up, and what a budget left over
            if self._wait_since is not None:
                waited = now - self._wait_since
                self._waited_s = waited
                if waited > WAIT_PUBLISH_S and self._state_on_wait:
                    # the state for t, also where no stream is due (a consumer whose tick
                    # is off the publish grid); timing decides where, so it is opt-in
                    self._publish_state_before_wait(self._sim.k)
                if waited > WAIT_PUBLISH_S and now - self._last_heartbeat > WAIT_REPUBLISH_S:
                    # Now and then the last state published again, the same messages: a
                    # consumer that joined late gets it; one that has it sees a repeat
                    # (the controller then re-sends its last set, which the CPG applies
                    # once). Never a new sample: where the wait falls depends on timing.
                    self._last_heartbeat = now
                    for s in ('odom', 'imu', 'clock'):
                        self._republish(s)
                if waited > self._input_timeout:
                    if not self._wait_reported:
                        self._counts['lockstep_timeouts'] += 1
                        self.get_logger().warning(
                            f'lockstep: waited {waited:.2f} s (wall) for {COMMAND_TOPIC} '
                            f'stamped >= t = {self._sim.t:.4f} s (from the producer of '
                            f'{self._sub.topic_name}); '
                            + ('running on with the held command' if self._on_timeout ==
                               'continue' else 'still waiting'))
                        self._wait_reported = True
                        self._publish_diagnostics()
                    if self._on_timeout == 'continue':
                        self._run_realtime(now, force=True)
            else:
                self._k_wall0, self._wall0 = self._sim.k, now
        else:
            self._run_realtime(now)
        self._update_rtf(now)

    def _run_realtime(self, now, force=False):
        sim = self._sim
        if self.pacing == 'realtime':
            # Commands that arrived since the last call, taken here rather than left to
            # the executor, which may run this tick first and take them after it: a step
            # later.
            self._drain_commands()
        if self._wall0 is None:
            # The step grid on the tick timer's phase: a boundary 50 us before this tick
            # was due (it runs late, never early), so each tick finds the step that just
            # became due (not up to a tick later).
            self._k_wall0, self._wall0 = sim.k, self._tick_due(now) - 5e-5
        target = self._k_wall0 + int((now - self._wall0) * self._rtf / (self._h_ns * 1e-9))
        if target - sim.k > 10 * self._max_steps:   # too far behind: skip ahead in time base
            self._counts['realtime_overruns'] += 1
            self._k_wall0, self._wall0 = sim.k, self._tick_due(now) - 5e-5
            target = sim.k
        stale = (self._last_cmd_wall is None or now - self._last_cmd_wall > self._cmd_timeout)
        if stale and not self._watchdog and self.pacing == 'realtime' \
                and self._last_cmd_wall is not None:
            self._counts['watchdog_trips'] += 1
            self.get_logger().warning(
                f'watchdog: no {COMMAND_TOPIC} for {self._cmd_timeout:g} s (wall); wings to the '
                'safe state')
        self._watchdog = stale and self.pacing == 'realtime'
        k_first = sim.k
        while sim.k < target and not sim.terminated:
            k = sim.k
            self._publish_due(k)
            if self._watchdog or not self._cmds:
                if self._applied != 'safe':
                    sim.set_command(self._safe, np.zeros(8))
                    self._applied = 'safe'
            else:
                cmd = self._cmds[-1]
                if cmd is not self._applied:
                    t_ns = k * self._h_ns
                    # a stamp far from the simulator's time: apply from now, no extrapolation
                    stamp = cmd.stamp_ns if abs(cmd.stamp_ns - t_ns) <= self._cmd_timeout * 1e9 \
                        else t_ns
                    sim.set_command(cmd.pos, cmd.vel, stamp=self._stamp_s(stamp))
                    self._applied = cmd
                    self._effect_pending = cmd.stamp_ns
            n = min(target - k, self._steps_to_next_publish(k), self._max_steps)
            if sim.advance(n) is not None:
                self._on_event()
                return
            if self._effect_pending is not None:
                # The command's stamp to the end of the first step that integrates it.
                age = self._system_clock_age_ns(self._effect_pending)
                self._effect_pending = None
                if age is not None:
                    self._effect.add(age * 1e-9)
        if sim.k > k_first:
            self._time_steps(k_first, sim.k)
        if not sim.terminated:
            self._publish_due(sim.k)

    def _time_steps(self, k_first: int, k_last: int):
        """Lateness of the states k_first + 1 .. k_last, ready now (realtime pacing)."""
        if self.pacing != 'realtime':
            return
        done = time.monotonic()
        period = self._h_ns * 1e-9 / self._rtf
        for k in range(k_first + 1, k_last + 1):
            self._lateness.add(done - (self._wall0 + (k - self._k_wall0) * period))

    def _tick_due(self, now: float) -> float:
        """When the tick that runs now was due (monotonic s); `now` outside a tick."""
        until = self._tick_timer.time_until_next_call()
        if until is None:
            return now
        return min(now, now + until * 1e-9 - self._tick_s)

    def _update_rtf(self, now):
        dt = now - self._stats_wall
        if dt >= 1.0:
            self._rtf_measured = (self._sim.k - self._stats_k) * self._h_ns * 1e-9 / dt
            self._stats_wall, self._stats_k = now, self._sim.k

    def _on_event(self):
        ev = self._sim.event
        if ev is not None and not self._event_logged:
            self._event_logged = True
            self.get_logger().error(f'simulation ended: {ev.message}; call ~/reset to restart')
            for s in ('odom', 'imu', 'clock'):
                if self._published[s] != self._sim.k:
                    self._publish(s, self._sim.k)
            self._publish_diagnostics()

    # ------------------------------------------------------------ publishing
    def _publish_due(self, k):
        for s, every in self._every.items():
            if every > 0 and k % every == 0 and self._published[s] != k:
                self._publish(s, k)

    def _republish(self, stream):
        """The last message of `stream` again; the state at t if none went out yet."""
        last = self._last_msgs.get(stream)
        if last is None:
            self._publish(stream, self._sim.k)
            return
        pub, msg = last
        pub.publish(msg)

    def _publish(self, stream, k):
        self._published[stream] = k
        sim = self._sim
        stamp = ns_to_stamp(k * self._h_ns)
        if stream == 'clock':
            m = ClockMsg(clock=stamp)
            self._pub_clock.publish(m)
            self._last_msgs['clock'] = (self._pub_clock, m)
            return
        if stream == 'tf':
            self._robot.publish(stamp, sim)
            return
        if stream == 'wind':
            if sim.wind is not None:
                m = Vector3Stamped()
                m.header.stamp = stamp
                m.header.frame_id = self._world_frame
                wv = frames.ned_to_enu(sim.wind_ned())
                m.vector.x, m.vector.y, m.vector.z = (float(a) for a in wv)
                self._pub_wind.publish(m)
            return
        meas = self._measure(k) if stream in ('odom', 'imu') and self._sensor is not None \
            else None
        if stream == 'odom':
            if meas is not None:
                self._publish_odometry(self._pub_truth, stamp, sim._x, 'ground_truth_odom')
                self._publish_odometry(self._pub_odom, stamp, meas[0], 'odom')
                return
            p, q, v, w = frames.state_to_enu_flu(sim._x)
            m = Odometry()
            m.header.stamp = stamp
            m.header.frame_id = self._world_frame
            m.child_frame_id = self._body_frame
            pp, oo = m.pose.pose.position, m.pose.pose.orientation
            pp.x, pp.y, pp.z = float(p[0]), float(p[1]), float(p[2])
            oo.x, oo.y, oo.z, oo.w = (float(a) for a in q)
            tl, ta = m.twist.twist.linear, m.twist.twist.angular
            tl.x, tl.y, tl.z = (float(a) for a in v)
            ta.x, ta.y, ta.z = (float(a) for a in w)
            if not _finite_msg(p, q, v, w):
                self._nonfinite_output(stream)
                return
            self._pub_odom.publish(m)
            self._last_msgs['odom'] = (self._pub_odom, m)
        elif stream == 'imu':
            r = sim.imu()
            if meas is not None:
                r = ImuReading(angular_velocity=meas[0][10:13], specific_force=meas[1],
                               orientation=meas[0][6:10])
            m = Imu()
            m.header.stamp = stamp
            m.header.frame_id = self._body_frame
            q = frames.quat_ned_frd_to_enu_flu(r.orientation)
            m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = (
                float(a) for a in q)
            w = frames.frd_to_flu(r.angular_velocity)
            f = frames.frd_to_flu(r.specific_force)
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (
                float(a) for a in w)
            m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (
                float(a) for a in f)
            gs = sim.imu_noise.gyro_std_rad_s ** 2
            as_ = sim.imu_noise.accel_std_m_s2 ** 2
            if meas is not None:        # the sensor model's white noise on top
                sp = self._sensor.params
                gs += sp.gyro.white_std ** 2
                as_ += sp.accel.white_std ** 2
            m.angular_velocity_covariance[0] = m.angular_velocity_covariance[4] = \
                m.angular_velocity_covariance[8] = gs
            m.linear_acceleration_covariance[0] = m.linear_acceleration_covariance[4] = \
                m.linear_acceleration_covariance[8] = as_
            if not _finite_msg(q, w, f):
                self._nonfinite_output(stream)
                return
            self._pub_imu.publish(m)
            self._last_msgs['imu'] = (self._pub_imu, m)
        elif stream == 'wrench':
            F, M = sim.aero_wrench()
            F, M = frames.frd_to_flu(F), frames.frd_to_flu(M)
            m = WrenchStamped()
            m.header.stamp = stamp
            m.header.frame_id = self._body_frame
            m.wrench.force.x, m.wrench.force.y, m.wrench.force.z = (float(a) for a in F)
            m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = (float(a) for a in M)
            if not _finite_msg(F, M):
                self._nonfinite_output(stream)
                return
            self._pub_wrench.publish(m)
        elif stream == 'wingtips':
            body = sim.wingtips_body()
            tb = frames.frd_to_flu(body)
            tw = frames.ned_to_enu(sim.wingtips_world(body))
            if not _finite_msg(tb, tw):
                self._nonfinite_output(stream)
                return
            for pub, pts, frame in ((self._pub_tips, tb, self._body_frame),
                                    (self._pub_tips_w, tw, self._world_frame)):
                m = PoseArray()
                m.header.stamp = stamp
                m.header.frame_id = frame
                for pt in pts:
                    pose = Pose()
                    pose.position.x, pose.position.y, pose.position.z = (float(a) for a in pt)
                    pose.orientation.w = 1.0
                    m.poses.append(pose)
                pub.publish(m)

    def _publish_odometry(self, pub, stamp, x, key):
        """An Odometry of the (13,) NED/FRD state x on pub (the sensor model's path)."""
        p, q, v, w = frames.state_to_enu_flu(x)
        if not _finite_msg(p, q, v, w):
            self._nonfinite_output('odom')
            return
        m = Odometry()
        m.header.stamp = stamp
        m.header.frame_id = self._world_frame
        m.child_frame_id = self._body_frame
        pp, oo = m.pose.pose.position, m.pose.pose.orientation
        pp.x, pp.y, pp.z = float(p[0]), float(p[1]), float(p[2])
        oo.x, oo.y, oo.z, oo.w = (float(a) for a in q)
        tl, ta = m.twist.twist.linear, m.twist.twist.angular
        tl.x, tl.y, tl.z = (float(a) for a in v)
        ta.x, ta.y, ta.z = (float(a) for a in w)
        pub.publish(m)
        self._last_msgs[key] = (pub, m)

    def _measure(self, k):
        """The sensor model's (state, specific force) at step k: sampled at the odom publish
        steps (once each, in order), else the last sample (a state published off the grid:
        at a terminal event, or publish_state_on_wait)."""
        every = self._every['odom']
        if self._measurement is None or (k % every == 0 and self._measurement[0] != k):
            sim = self._sim
            x, f = self._sensor.sample(sim._x, sim.imu().specific_force)
            self._measurement = (k, x, f)
        return self._measurement[1:]

    def _nonfinite_output(self, stream):
        """A non-finite output is never published; counted and logged (the simulator's
        own divergence check ends such a run as a terminal event)."""
        self._counts['nonfinite_outputs'] += 1
        self.get_logger().error(f'{stream} at t = {self._sim.t:.6f} s is not finite: not '
                                'published', throttle_duration_sec=1.0)

    def _publish_diagnostics(self):
        sim = self._sim
        self._update_writers()
        st = DiagnosticStatus()
        st.name = f'{self.get_name()}: simulator'
        st.hardware_id = 'cpg_flight_sim'
        rejected = sum(self._counts[k] for k in REJECT_REASONS)
        if sim.terminated:
            st.level = DiagnosticStatus.ERROR
            st.message = sim.event.message
        elif self._wait_reported:
            st.level = DiagnosticStatus.WARN
            st.message = (f'waiting {self._waited_s:.2f} s (wall) for {COMMAND_TOPIC} stamped '
                          f'>= {sim.t:.4f} s')
        elif self._watchdog:
            st.level = DiagnosticStatus.WARN
            st.message = (f'watchdog: {COMMAND_TOPIC} stale (> {self._cmd_timeout:g} s); wings '
                          'in the safe state')
        elif rejected or len(self._writer_names) > 1:
            st.level = DiagnosticStatus.WARN
            problems = []
            if len(self._writer_names) > 1:
                problems.append(
                    f'second writer on {COMMAND_TOPIC} ({", ".join(self._writer_names)})'
                    + ('; only the first one\'s commands accepted' if self._single_writer
                       else ''))
            if rejected:
                parts = ', '.join(f'{k} {self._counts[k]}' for k in REJECT_REASONS
                                  if self._counts[k])
                problems.append(f'{rejected} joint command(s) rejected ({parts}); last: '
                                f'{self._last_refusal}')
            st.message = '; '.join(problems)
        else:
            st.level = DiagnosticStatus.OK
            st.message = 'running' if sim.k > 0 else 'ready'
        kv = [('pacing', self.pacing), ('sim_time_s', f'{sim.t:.6f}'), ('steps', str(sim.k)),
              ('real_time_factor_measured', f'{self._rtf_measured:.3f}'),
              ('rejected_total', str(rejected)), ('watchdog_active', str(self._watchdog)),
              ('waiting_for', COMMAND_TOPIC if self._wait_since is not None else ''),
              ('waited_s', f'{self._waited_s:.3f}' if self._wait_since is not None else '0'),
              ('terminal_event', sim.event.message if sim.terminated else ''),
              ('single_writer', str(self._single_writer)),
              ('writers', str(len(self._writer_names))),
              ('writer_names', ', '.join(self._writer_names)),
              ('second_writer', str(len(self._writer_names) > 1)),
              ('last_refusal', self._last_refusal)]
        if self.pacing == 'realtime' and self._ages:
            a = np.asarray(self._ages) * 1e-6
            kv += [('command_age_ms_p50', f'{np.percentile(a, 50):.3f}'),
                   ('command_age_ms_p99', f'{np.percentile(a, 99):.3f}')]
        if self.pacing == 'realtime':
            for name, hist in (('step_lateness', self._lateness),
                               ('command_to_effect', self._effect)):
                kv += [(f'{name}_ms_{p}', f'{1e3 * hist.percentile(q):.3f}' if hist.count
                        else 'n/a') for p, q in (('p50', 50), ('p99', 99))]
                kv += [(f'{name}_ms_max', f'{1e3 * hist.max_s:.3f}')]
            kv += [('steps_timed', str(self._lateness.count)),
                   ('deadline_misses', str(self._lateness.count_above(self._deadline_s))),
                   ('commands_timed', str(self._effect.count))]
        kv += [(k, str(v)) for k, v in self._counts.items()]
        st.values = [KeyValue(key=k, value=v) for k, v in kv]
        arr = DiagnosticArray()
        arr.header.stamp = ns_to_stamp(sim.k * self._h_ns)
        arr.status = [st]
        self._pub_diag.publish(arr)

    # ------------------------------------------------------------ services
    def _on_reset(self, request, response):
        self._reset_run()
        response.success = True
        response.message = 'reset to the initial state at t = 0'
        self.get_logger().info(response.message)
        if self.pacing == 'lockstep':
            self._pump_lockstep()
        return response

    def _on_reset_timing(self, request, response):
        self._reset_timing()
        response.success = True
        response.message = 'realtime timing statistics restarted'
        return response

    @property
    def simulator(self) -> Simulator:
        """The node's simulator (for in-process tests)."""
        return self._sim

    def counts(self) -> dict:
        """Input counters (accepted, rejected by reason, clamps, watchdog trips...)."""
        return dict(self._counts)


def main(args=None):
    run(FlightSimNode, 'flight_sim_node', args)


if __name__ == '__main__':
    main()
