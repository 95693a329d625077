"""flight_controller_node: the outer loop over ROS.

Subscribes `odom` (nav_msgs/Odometry: pose in world ENU, twist in body FLU),
publishes `cpg_parameters` (cpg_interfaces/CpgParameters), `flight_mode`
(std_msgs/String, transient-local, latched) and `/diagnostics`.

Timing: the controller answers the first odometry stamped at or after each control
tick t_c = n * period_s with a parameter set stamped t_c and `period_s` (the
lockstep promise of docs/architecture.md). It keeps no timer of its own, so the
same node runs in lockstep and on the wall clock: it follows the odometry.

Every field of `ControllerSettings` is a ROS parameter (angles as `<name>_deg`),
tunable while flying. A scenario file (`scenario_file`) drives the settings over
time; a value a person sets by hand holds until the scenario next sets the same
setting.
"""
from __future__ import annotations

import copy
import json
import math

import rclpy
from cpg_interfaces.msg import CpgParameters
from cpg_node_common.clock_guard import guard_clock
from cpg_node_common.contract import Refusals
from cpg_node_common.param_guard import guard_on_set, guard_post_set
from cpg_node_common.publications import count_publications
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (FloatingPointRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from . import contract
from .controller import (ANGLE_FIELDS, MODES, ControllerSettings, FlightController,
                         to_internal, to_people)
from .ros_frames import odometry_arrays_to_state
from .scenario import load_scenario

# Ranges for people's parameters; anything not listed gets the generic range.
RANGES = {
    'transition_s': (0.01, 10.0), 'coupling_gain': (0.0, 1000.0),
    'convergence_rate': (0.1, 1000.0), 'split_cycle_delta_rad_s': (0.0, 100.0),
    'synchronized_ramp_s': (0.0, 10.0),
    'frequency_hz': (0.1, 50.0), 'frequency_min_hz': (0.1, 50.0),
    'frequency_max_hz': (0.1, 50.0),
    'amp_flap_deg': (0.1, 90.0), 'amp_pitch_deg': (0.1, 90.0), 'amp_lead_lag_deg': (0.1, 90.0),
}
GENERIC_ANGLE_RANGE = (-360.0, 360.0)
GENERIC_RANGE = (-1.0e3, 1.0e3)


def _time_s(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class FlightControllerNode(Node):
    """Thin node around `FlightController`."""

    def __init__(self, **kwargs):
        super().__init__('flight_controller', **kwargs)
        self._declare()
        self._overrides = {}          # field -> (value, time set)
        self._rejected = 0
        self._scenario = None
        scenario_file = self.get_parameter('scenario_file').value
        if scenario_file:
            self._scenario = load_scenario(scenario_file)
        period = self.get_parameter('period_s').value
        self.controller = FlightController(self._effective_settings(0.0), period_s=period)
        self._next_tick = 0.0
        self._tick_t = 0.0            # the last tick answered (the controller's time)
        self._last_mode = None
        self._last_params = None      # the last set sent (re-sent when the loop is stuck)
        self._last_odom_t = None
        self._republished = 0

        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self._pub_params = self.create_publisher(CpgParameters, 'cpg_parameters', 100)
        self._pub_mode = self.create_publisher(String, 'flight_mode', latched)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.published_counts = count_publications(self)
        self.refusals = Refusals(('oversized', 'out_of_range', 'stamp_backwards',
                                  'stamp_ahead', 'clock_negative', 'clock_jump',
                                  'clock_invalid'))
        self._core_failures = 0
        self.odometry_taken = 0         # every odometry message taken, refused or not
        self._core_failure = ''
        self._max_lead_s = float(self.get_parameter('max_odom_lead_s').value)
        # Raw: the size is checked before the message is deserialized.
        self.create_subscription(Odometry, 'odom', self._on_raw_odom, 100, raw=True)
        guard_clock(self, self.refusals)
        self.add_on_set_parameters_callback(guard_on_set(self._validate))
        self.add_post_set_parameters_callback(guard_post_set(self, self._apply))
        # On the wall clock: a report also while simulated time stands still.
        self.create_timer(1.0, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    # -- parameters ---------------------------------------------------------------
    def _declare(self):
        self.declare_parameter('period_s', 0.01, ParameterDescriptor(
            description='control period T_c [s]; fixed at start',
            floating_point_range=[FloatingPointRange(from_value=1e-4, to_value=1.0)],
            read_only=True))
        self.declare_parameter('max_odom_lead_s', 1.0, ParameterDescriptor(
            description='odometry stamped more than this ahead of the controller\'s own time '
                        '(the last tick it answered) is ignored (stamp_ahead) [s]',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        self.declare_parameter('scenario_file', '', ParameterDescriptor(
            description='YAML timeline of modes and setpoints (config/scenarios/); empty: none',
            read_only=True))
        for name, value in to_people(ControllerSettings()).items():
            if isinstance(value, bool):
                self.declare_parameter(name, value, ParameterDescriptor(
                    description=f'controller switch {name}'))
            elif isinstance(value, str):
                self.declare_parameter(name, value, ParameterDescriptor(
                    description=f'flight mode: {" | ".join(MODES)}'))
            elif isinstance(value, tuple):
                self.declare_parameter(name, [float(x) for x in value], ParameterDescriptor(
                    description=f'controller setting {name} ({len(value)} numbers, SI; '
                                'docs/beat_feedback.md)',
                    type=ParameterType.PARAMETER_DOUBLE_ARRAY))
            else:
                lo, hi = RANGES.get(name, GENERIC_ANGLE_RANGE if name.endswith('_deg')
                                    else GENERIC_RANGE)
                unit = 'deg' if name.endswith('_deg') else 'SI'
                self.declare_parameter(name, float(value), ParameterDescriptor(
                    description=f'controller setting {name} [{unit}]',
                    type=ParameterType.PARAMETER_DOUBLE,
                    floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)]))
        # Values given at start (params file, -p) count as the base settings.
        self._base = {}
        for name in to_people(ControllerSettings()):
            self._base[name] = self.get_parameter(name).value

    def _settings_names(self):
        return set(to_people(ControllerSettings()))

    def _validate(self, params):
        names = self._settings_names()
        changes = {}
        for p in params:
            if p.name in names:
                if isinstance(p.value, float) and not math.isfinite(p.value):
                    return SetParametersResult(
                        successful=False, reason=f'{p.name} = {p.value}: must be finite')
                if not isinstance(p.value, (bool, str, int, float)) and not all(
                        math.isfinite(x) for x in p.value):
                    return SetParametersResult(
                        successful=False, reason=f'{p.name}: every value must be finite')
                changes[p.name] = p.value
        for p in params:
            if p.name == 'max_odom_lead_s' and not math.isfinite(p.value):
                return SetParametersResult(successful=False,
                                           reason='max_odom_lead_s must be finite')
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self.controller.settings.replace(**to_internal(changes))
        except (ValueError, TypeError) as error:
            self._rejected += 1
            return SetParametersResult(successful=False, reason=str(error))
        reason = self._check_against_schedule(changes)
        if reason is not None:
            self._rejected += 1
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _check_against_schedule(self, changes: dict):
        """The reason a change would make a later scenario event invalid, or None.

        The change holds until an event sets the same setting; at each later event (its
        start and, for a ramp, its end) the settings with the change must still be valid."""
        if self._scenario is None:
            return None
        now = self._now()
        internal = to_internal(changes)
        overrides = {k: v for k, (v, _) in self._overrides.items()}
        overrides.update(internal)
        base = ControllerSettings.from_mapping(self._base)
        for e in self._scenario.events:
            if e.t <= now:
                continue
            for t in (e.t, e.t + e.ramp_s) if e.ramp_s > 0.0 else (e.t,):
                keep = {k: v for k, v in overrides.items() if not any(
                    now < f.t <= t and k in f.changes for f in self._scenario.events)}
                try:
                    settings = self._scenario.settings_at(t, base)
                    settings.replace(**keep)
                except (ValueError, TypeError) as error:
                    label = f" ('{e.label}')" if e.label else ''
                    return (f'{", ".join(sorted(changes))}: refused now, as the scenario\'s '
                            f'event at t = {e.t:g} s{label} would then be invalid at '
                            f't = {t:g} s: {error}')
        return None

    def _apply(self, params):
        names = self._settings_names()
        now = self._now()
        for p in params:
            if p.name in names:
                key = p.name[:-4] if p.name.endswith('_deg') and p.name[:-4] in ANGLE_FIELDS \
                    else p.name
                self._overrides[key] = (to_internal({p.name: p.value})[key], now)
            elif p.name == 'max_odom_lead_s':
                self._max_lead_s = float(p.value)
        try:
            self.controller.set_settings(self._effective_settings(now))
        except (ValueError, TypeError) as exc:   # checked in _validate; never expected
            self._core_failed(f'settings not applied: {exc}')

    def _effective_settings(self, t: float) -> ControllerSettings:
        # Start-up parameters (params file, -p) are the base; the scenario acts on top.
        settings = ControllerSettings.from_mapping(self._base)
        if self._scenario is not None:
            settings = self._scenario.settings_at(t, settings)
        keep = {}
        for key, (value, t_set) in list(self._overrides.items()):
            superseded = self._scenario is not None and any(
                t_set < e.t <= t and key in e.changes for e in self._scenario.events)
            if superseded:
                del self._overrides[key]
            else:
                keep[key] = value
        return settings.replace(**keep) if keep else settings

    def _now(self) -> float:
        """The controller's own time: the last control tick it answered (it follows the
        odometry, so this is the vehicle's time whatever the node clock, use_sim_time or
        not); 0 before the first."""
        return self._tick_t

    # -- loop ---------------------------------------------------------------------
    def _refuse(self, reason: str, text: str) -> None:
        self._rejected += 1
        self.refusals.refuse(reason, text)
        self.get_logger().warning(f'odometry ignored: {text}', throttle_duration_sec=1.0)

    def _on_raw_odom(self, raw: bytes) -> None:
        self.odometry_taken += 1
        if len(raw) > contract.MAX_MESSAGE_BYTES:
            self._refuse('oversized', f'a serialized odometry of {len(raw)} bytes; at most '
                         f'{contract.MAX_MESSAGE_BYTES} are accepted')
            return
        try:
            msg = deserialize_message(raw, Odometry)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            self._refuse('oversized', f'not an Odometry message: {exc}')
            return
        try:
            self._on_odom(msg)
        except Exception as exc:  # noqa: BLE001
            self._core_failed(f'odometry handling failed: {exc!r}')

    def _core_failed(self, text: str) -> None:
        self._core_failures += 1
        self._core_failure = text
        self.get_logger().error(text, throttle_duration_sec=1.0)

    def _reference_s(self):
        """The controller's own time for the lead of an odometry stamp: the node clock
        where it follows /clock (use_sim_time) and has started, so that a controller that
        missed odometry for a while (a stall in realtime pacing) is not locked out; else
        the last tick it answered; before the first, None (the first odometry sets it)."""
        clock = self.get_clock()
        if getattr(clock, 'ros_time_is_active', False):
            now = clock.now().nanoseconds
            if now > 0:
                return max(now * 1e-9, self._tick_t)
        if self._last_params is not None:
            return self._tick_t
        return None

    def _check_odometry(self, msg: Odometry):
        """The reason `msg` is refused by `contract.ODOM` as (key, text), or None."""
        if len(msg.header.frame_id) > contract.MAX_TEXT or \
                len(msg.child_frame_id) > contract.MAX_TEXT:
            return 'oversized', f'a frame id longer than {contract.MAX_TEXT} characters'
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        for rule, vec in ((contract.POSITION, p), (contract.VELOCITY, v), (contract.RATE, w)):
            text = rule.check_all((vec.x, vec.y, vec.z), 'xyz')
            if text:
                return 'out_of_range', text
        q = (o.x, o.y, o.z, o.w)
        if not all(math.isfinite(x) for x in q) or abs(
                sum(x * x for x in q) - 1.0) > contract.QUATERNION_TOLERANCE:
            return 'out_of_range', f'orientation {q} is not a unit quaternion'
        return None

    def _on_odom(self, msg: Odometry):
        t = _time_s(msg.header.stamp)
        period = self.controller.period_s
        if t + 1e-9 < self._next_tick:
            # The simulator re-publishes the state it waits at (every 0.5 s in lockstep).
            # The same stamp twice means the chain is stuck: a CPG that restarted lost
            # the answered set, so send it again (ignored by a CPG that has it).
            if self._last_params is not None and t == self._last_odom_t:
                self._republished += 1
                self.get_logger().warning(
                    f'odometry at t = {t:.3f} s again (the loop waits): re-sending the '
                    f'cpg_parameters of t = {_time_s(self._last_params.header.stamp):.3f} s',
                    throttle_duration_sec=1.0)
                self._pub_params.publish(self._last_params)
            elif self._last_params is not None and t + 1e-9 < self._tick_t:
                self._refuse('stamp_backwards', f'stamped {t:.6f} s, before the last tick '
                             f'answered ({self._tick_t:.6f} s)')
                return
            self._last_odom_t = t
            return
        ref = self._reference_s()
        if ref is not None and t > ref + self._max_lead_s:
            self._refuse('stamp_ahead', f'stamped {t:.6f} s, more than max_odom_lead_s = '
                         f'{self._max_lead_s:g} s ahead of the controller\'s time '
                         f'({ref:.6f} s)')
            return
        bad = self._check_odometry(msg)
        if bad is not None:
            self._refuse(*bad)
            return
        self._last_odom_t = t
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        tick = round(t / period) * period
        self._next_tick = tick + period
        self._tick_t = tick
        state = odometry_arrays_to_state(tick, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w),
                                         (v.x, v.y, v.z), (w.x, w.y, w.z))
        saved = copy.deepcopy(self.controller.state)
        try:
            self.controller.set_settings(self._effective_settings(tick))
            command = self.controller.update(state)
            out = command_to_msg(command, msg.header.stamp, period)
            if not _finite_set(out):
                raise FloatingPointError('the controller\'s output is not finite')
        except Exception as exc:  # noqa: BLE001 - the node must go on
            # Back to the state before this tick, and the last good set again, stamped at
            # this tick (so the lockstep chain goes on); a later good tick recovers.
            self.controller.state = saved
            self._core_failed(f'controller failed at t = {tick:.3f} s: {exc}; holding the '
                              'last good cpg_parameters')
            if self._last_params is None:
                return
            out = copy.deepcopy(self._last_params)
            out.header.stamp = msg.header.stamp
        self._last_params = out
        self._pub_params.publish(out)
        mode = self.controller.mode
        if mode != self._last_mode:
            self._last_mode = mode
            self._pub_mode.publish(String(data=mode))
            self.get_logger().info(f'flight mode: {mode} at t = {tick:.3f} s')

    def _publish_diagnostics(self):
        problems = [x for x in (self.refusals.summary(), self._core_failure and
                                f'core failures {self._core_failures} (last: '
                                f'{self._core_failure})') if x]
        values = [('rejected_inputs', str(self._rejected)),
                  ('republished_parameters', str(self._republished)),
                  ('core_failures', str(self._core_failures)),
                  *self.refusals.key_values()]
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if self._rejected == 0 and not self._core_failures
            else DiagnosticStatus.WARN,
            name='flight_controller', hardware_id='cpg_controller',
            message='; '.join([f'mode {self._last_mode}'] + problems),
            values=[KeyValue(key=k, value=v) for k, v in values])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(msg)


def _finite_set(msg: CpgParameters) -> bool:
    numbers = [msg.period_s, msg.frequency_hz, msg.sigma, msg.split_cycle_delta_rad_s,
               msg.coupling_gain, msg.convergence_rate, msg.synchronized_ramp_s,
               *msg.amplitudes_rad, *msg.biases_rad, *msg.phase_offsets_rad]
    return all(math.isfinite(x) for x in numbers)


def command_to_msg(command, stamp, period_s: float) -> CpgParameters:
    msg = CpgParameters()
    msg.header.stamp = stamp
    msg.header.frame_id = 'base_link'
    msg.period_s = float(period_s)
    msg.frequency_hz = float(command.frequency_hz)
    msg.sigma = float(command.sigma)
    msg.split_cycle_delta_rad_s = float(command.split_cycle_delta_rad_s)
    msg.coupling_gain = float(command.coupling_gain)
    msg.convergence_rate = float(command.convergence_rate)
    msg.synchronized_ramp_s = float(command.synchronized_ramp_s)
    names = list(command.amplitudes_rad)
    msg.joint_names = names
    msg.amplitudes_rad = [float(command.amplitudes_rad[n]) for n in names]
    msg.biases_rad = [float(command.biases_rad[n]) for n in names]
    pairs = list(command.phase_offsets_rad)
    msg.phase_leaders = [a for a, _ in pairs]
    msg.phase_followers = [b for _, b in pairs]
    msg.phase_offsets_rad = [float(command.phase_offsets_rad[k]) for k in pairs]
    return msg


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = FlightControllerNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:
        # A configuration error (scenario file, parameter) gets one clear line.
        print(f'flight_controller_node: {error}', flush=True)
        raise SystemExit(2)
    finally:
        if node is not None:
            print('published_counts ' + json.dumps(node.published_counts), flush=True)
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
