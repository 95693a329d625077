"""`flight_sim_node`: the vehicle simulator as a ROS 2 node (a hardware-in-the-loop stand-in).

Thin: it creates the publishers, subscriptions, timers and services and wires them to
the parts that do the work; the physics is :class:`cpg_flight_sim.simulator.Simulator`.

* `node_params`: the parameters (declaration, validation, what the node runs by, the
  simulator they build);
* `command_intake`: joint commands and stretches checked, told apart by writer, counted
  and queued;
* `lockstep`: the start gate and the lockstep pump; `realtime`: realtime pacing, the
  watchdog and the loop's timing; `stepping`: the simulator as both pacings drive it;
* `messages`: the outputs (NED/FRD inside, ENU/FLU on every topic, REP-103/REP-147) and
  the /diagnostics status.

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

import functools
import time
from typing import Optional

from cpg_node_common.node_main import run
from cpg_node_common.param_guard import guard_on_set, guard_post_set
from cpg_node_common.publications import count_publications
from cpg_node_common.stamps import ns_to_stamp, stamp_to_ns  # noqa: F401 - tests import them
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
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

from . import frames, messages, node_params
from .command_intake import COMMAND_TOPIC, CommandIntake, REJECT_REASONS, TRAJECTORY_TOPIC
from .lockstep import Lockstep, parse_required, StartGate
from .node_params import NodeSettings, REBUILD
from .params import VehicleConfig
from .realtime import Realtime, tick_due, TICK_S as REALTIME_TICK_S
from .robot_state import RobotStatePublisher
from .simulator import Simulator
from .stepping import SimDriver

NODE_NAME = 'flight_sim'
LOCKSTEP_TICK_S = 0.002
_NO_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)

# The inverse of frames.state_to_enu_flu, under the name tests and tools know it by.
ros_to_state = frames.state_from_enu_flu


class FlightSimNode(Node):
    """The simulator node (see the module docstring)."""

    REBUILD_NAMES = REBUILD            # read-only while flying (they rebuild the model)

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._my_names = node_params.declare(self)
        self._counts = {k: 0 for k in ('taken', 'accepted', 'repeated', *REJECT_REASONS,
                                       'clamped_angles',
                                       'watchdog_trips', 'lockstep_timeouts',
                                       'realtime_overruns', 'nonfinite_outputs')}
        self._sim: Optional[Simulator] = None
        self._vehicle: Optional[VehicleConfig] = None
        self._robot = None
        self._tick_timer = None
        self._intake = CommandIntake(
            self._counts, lambda raw: deserialize_message(raw, JointState),
            lambda raw: deserialize_message(raw, JointTrajectory), self._graph_writers,
            self.get_logger().warning)
        self._driver = SimDriver(self._publish_due, self._on_event)
        self._lockstep = Lockstep(self._driver, lambda: self._intake.cmds, self._counts,
                                  self._publish, self._republish,
                                  lambda s: self._out.published[s],
                                  self._publish_diagnostics, self.get_logger().warning)
        self._realtime = Realtime(self._driver, self._intake, self._counts,
                                  self._drain_commands, self._tick_due,
                                  self.get_logger().warning)
        self._out = messages.StatePublisher({}, None, self._nonfinite_output)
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
        self._robot = RobotStatePublisher(pub, state_qos, self._settings.world_frame,
                                          self._settings.body_frame)
        self._out.pubs.update(odom=self._pub_odom, imu=self._pub_imu, wrench=self._pub_wrench,
                              tips=self._pub_tips, tips_world=self._pub_tips_w,
                              clock=self._pub_clock, wind=self._pub_wind,
                              truth=self._pub_truth)
        self._out.robot = self._robot
        self.published_counts = count_publications(self)
        self._robot.set_vehicle(self._sim.config)
        # Raw: the size is checked before the message is deserialized (a 15 MB message
        # took 0.5-0.9 s to turn into Python lists before it could be refused).
        self._sub = self.create_subscription(JointState, COMMAND_TOPIC, self._on_command,
                                             reliable_cmd, raw=True)
        self._sub_traj = self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC,
                                                  self._on_trajectory, reliable_cmd,
                                                  raw=True)
        self._lockstep.command_topic = self._sub.topic_name
        self._lockstep.gate = StartGate(
            self._parse_required_subscribers(self.get_parameter('required_subscribers').value),
            self.get_logger().info, self.get_logger().warning)
        self._srv = self.create_service(Trigger, '~/reset', self._on_reset)
        self._srv_timing = self.create_service(Trigger, '~/reset_timing', self._on_reset_timing)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = None
        self._make_diag_timer()
        # Realtime steps on this wall tick: 1 ms keeps the step lateness p99 under 2 ms
        # (2 ms measured 2.9 ms, docs/faults.md); lockstep only reports waits on it.
        self._tick_s = REALTIME_TICK_S if self.pacing == 'realtime' else LOCKSTEP_TICK_S
        self._tick_timer = self.create_timer(self._tick_s, self._on_tick, clock=self._wall)
        self.add_on_set_parameters_callback(guard_on_set(self._on_set))
        self.add_post_set_parameters_callback(guard_post_set(self, self._on_post_set))
        self.get_logger().info(
            f'flight_sim ready: pacing {self.pacing}, step {self._h_ns * 1e-9:g} s, '
            f'{self._sim.config.vehicle.wing.n_elements} elements per wing, '
            f'{"two-segment" if self._two else "one-segment"} wings, compiled backend '
            f'{self._sim.backend}')

    # ------------------------------------------------------------ parameters
    def _read_params(self, overrides=None):
        vals = {n: self.get_parameter(n).value for n in self._my_names}
        if overrides:
            vals.update(overrides)
        return vals

    def _on_set(self, params):
        mine = {p.name: p.value for p in params if p.name in self._my_names}
        if not mine:
            return SetParametersResult(successful=True)
        reason = node_params.on_set_reason(mine, self._read_params(mine), self._sim)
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
        """The settings of the present parameter values, to every part."""
        vals = self._read_params()
        reason = node_params.check(vals)
        if reason is not None:
            raise ValueError(reason)
        self._settings = NodeSettings.from_values(vals)
        self.pacing = self._settings.pacing
        for part in (self._intake, self._driver, self._lockstep, self._realtime, self._out):
            part.settings = self._settings
        self._lockstep.throttle0 = None     # the slow-motion cap counts from now

    def _build_sim(self, vals):
        built = node_params.build_simulation(vals)
        self._sim, self._sensor, self._h_ns = built.sim, built.sensor, built.h_ns
        self._two = built.two_segment
        self._intake.set_layout(built.names, built.lo, built.hi, built.h_ns, built.sim.h)
        self._driver.set_simulator(built.sim, built.h_ns)
        self._out.sim, self._out.sensor, self._out.h_ns = built.sim, built.sensor, built.h_ns
        if self._robot is not None:
            self._robot.set_vehicle(self._sim.config)
        self._reset_run()

    def _reset_run(self):
        self._sim.reset()
        if self._sensor is not None:
            self._sensor.reset()
        self._intake.reset()
        self._out.reset()
        self._driver.applied = None
        self._lockstep.reset()
        self._realtime.reset()
        self._event_logged = False

    def _make_diag_timer(self):
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        self._diag_timer = self.create_timer(self._settings.diag_period_s,
                                             self._publish_diagnostics, clock=self._wall)

    def _parse_required_subscribers(self, entries):
        """[(topic, count, n)] from 'topic=N' entries; a clear error names a bad entry."""
        # Outputs count their matched readers; the command input (joint_commands=N)
        # counts its matched writers, so the CPG's first commands are not lost either.
        counters = {p.topic_name: p.get_subscription_count for p in self.publishers}
        counters[self._sub.topic_name] = self._sub.get_publisher_count
        return parse_required(entries, counters)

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

    def _take_command(self, raw: bytes, info: Optional[dict]):
        cmd = self._intake.take_joint_state(raw, info, self._driver.t_ns)
        if cmd is not None and self.pacing != 'realtime':
            self._lockstep.pump()

    def _on_trajectory(self, raw: bytes, info: dict):
        if self._intake.take_joint_trajectory(raw, info, self._driver.t_ns) is not None:
            self._lockstep.pump()

    def _graph_writers(self):
        """[(endpoint gid, node name)] of the writers of both command topics."""
        infos = (self.get_publishers_info_by_topic(self._sub.topic_name)
                 + self.get_publishers_info_by_topic(self._sub_traj.topic_name))
        return [(bytes(i.endpoint_gid), f'{i.node_namespace.rstrip("/")}/{i.node_name}')
                for i in infos]

    @property
    def _cmds(self):
        """The commands held (for tests)."""
        return self._intake.cmds

    # ------------------------------------------------------------ pacing
    def _on_tick(self):
        """Wall timer: lockstep wait reports / timeout; realtime stepping."""
        if self._sim.terminated:
            if not self._event_logged:
                self._on_event()
            return
        now = time.monotonic()
        if self.pacing == 'lockstep':
            state = self._lockstep.tick(now)
            if state == 'gate':
                return
            if state == 'continue':
                self._realtime.run(now, force=True)
            elif state == 'running':
                self._realtime.set_base(self._sim.k, now)
        else:
            self._realtime.run(now)
        self._realtime.update_rtf(now)

    def _tick_due(self, now: float) -> float:
        """When the tick that runs now was due (monotonic s); `now` outside a tick."""
        return tick_due(now, self._tick_timer.time_until_next_call(), self._tick_s)

    def _on_event(self):
        ev = self._sim.event
        if ev is not None and not self._event_logged:
            self._event_logged = True
            self.get_logger().error(f'simulation ended: {ev.message}; call ~/reset to restart')
            for s in ('odom', 'imu', 'clock'):
                if self._out.published[s] != self._sim.k:
                    self._publish(s, self._sim.k)
            self._publish_diagnostics()

    # ------------------------------------------------------------ publishing
    def _publish_due(self, k):
        self._out.publish_due(k)

    def _publish(self, stream, k):
        self._out.publish(stream, k)

    def _republish(self, stream):
        self._out.republish(stream)

    def _nonfinite_output(self, stream):
        """A non-finite output is never published; counted and logged (the simulator's
        own divergence check ends such a run as a terminal event)."""
        self._counts['nonfinite_outputs'] += 1
        self.get_logger().error(f'{stream} at t = {self._sim.t:.6f} s is not finite: not '
                                'published', throttle_duration_sec=1.0)

    def _publish_diagnostics(self):
        self._intake.update_writers()
        self._pub_diag.publish(messages.diagnostics(
            self.get_name(), self._sim, self._h_ns, self._settings, self._counts,
            self._intake, self._lockstep, self._realtime))

    # ------------------------------------------------------------ services
    def _on_reset(self, request, response):
        self._reset_run()
        response.success = True
        response.message = 'reset to the initial state at t = 0'
        self.get_logger().info(response.message)
        if self.pacing == 'lockstep':
            self._lockstep.pump()
        return response

    def _on_reset_timing(self, request, response):
        self._realtime.reset_timing()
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
