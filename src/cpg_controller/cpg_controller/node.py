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

import json
import math

import rclpy
from cpg_interfaces.msg import CpgParameters
from cpg_node_common.publications import count_publications
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (FloatingPointRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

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
        self.create_subscription(Odometry, 'odom', self._on_odom, 100)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.create_timer(1.0, self._publish_diagnostics)

    # -- parameters ---------------------------------------------------------------
    def _declare(self):
        self.declare_parameter('period_s', 0.01, ParameterDescriptor(
            description='control period T_c [s]; fixed at start',
            floating_point_range=[FloatingPointRange(from_value=1e-4, to_value=1.0)],
            read_only=True))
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
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self.controller.settings.replace(**to_internal(changes))
        except (ValueError, TypeError) as error:
            self._rejected += 1
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply(self, params):
        names = self._settings_names()
        now = self._now()
        for p in params:
            if p.name in names:
                key = p.name[:-4] if p.name.endswith('_deg') and p.name[:-4] in ANGLE_FIELDS \
                    else p.name
                self._overrides[key] = (to_internal({p.name: p.value})[key], now)
        self.controller.set_settings(self._effective_settings(now))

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
        return self.get_clock().now().nanoseconds * 1e-9

    # -- loop ---------------------------------------------------------------------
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
            self._last_odom_t = t
            return
        self._last_odom_t = t
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        numbers = (p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z, w.x, w.y, w.z)
        if not all(math.isfinite(x) for x in numbers) or abs(
                o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w - 1.0) > 1e-3:
            self._rejected += 1
            self.get_logger().warn('odometry with non-finite values or a non-unit quaternion '
                                   'ignored', throttle_duration_sec=1.0)
            return
        tick = round(t / period) * period
        self._next_tick = tick + period
        state = odometry_arrays_to_state(tick, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w),
                                         (v.x, v.y, v.z), (w.x, w.y, w.z))
        self.controller.set_settings(self._effective_settings(tick))
        command = self.controller.update(state)
        self._last_params = command_to_msg(command, msg.header.stamp, period)
        self._pub_params.publish(self._last_params)
        mode = self.controller.mode
        if mode != self._last_mode:
            self._last_mode = mode
            self._pub_mode.publish(String(data=mode))
            self.get_logger().info(f'flight mode: {mode} at t = {tick:.3f} s')

    def _publish_diagnostics(self):
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if self._rejected == 0 else DiagnosticStatus.WARN,
            name='flight_controller', hardware_id='cpg_controller',
            message=f'mode {self._last_mode}',
            values=[KeyValue(key='rejected_inputs', value=str(self._rejected)),
                    KeyValue(key='republished_parameters', value=str(self._republished))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(msg)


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
