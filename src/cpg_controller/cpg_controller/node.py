"""flight_controller_node: the outer loop over ROS.

Subscribes `odom` (nav_msgs/Odometry: pose in world ENU, twist in body FLU),
publishes `cpg_parameters` (cpg_interfaces/CpgParameters), `flight_mode`
(std_msgs/String, transient-local, latched) and `/diagnostics`.

Timing: the controller answers the first odometry stamped at or after each control
tick t_c = n * period_s with a parameter set stamped t_c and `period_s` (the
lockstep promise of docs/architecture.md). It keeps no timer of its own, so the
same node runs in lockstep and on the wall clock: it follows the odometry.

Every field of `ControllerSettings` is a ROS parameter (angles as `<name>_deg`),
tunable while flying, declared from the field: its description, unit and accepted range
(`controller.setting`, `controller.people_docs`; in degrees for `<name>_deg`), so that
`cpg_param list flight_controller` documents every setting. A scenario file
(`scenario_file`) drives the settings over time; a value a person sets by hand holds
until the scenario next sets the same setting.

Setpoints (docs/commanded_flight.md): the parameters `setpoint.mode`,
`setpoint.airspeed_m_s`, `setpoint.climb_rate_m_s`, `setpoint.turn_rate_deg_s` (ENU: +
left), the topic `flight_setpoint` (cpg_interfaces/FlightSetpoint) and `cmd_vel`
(geometry_msgs/Twist: linear.x airspeed, linear.z climb rate, angular.z turn rate, REP-103;
after `cmd_vel_timeout_s` without one, back to the last flight_setpoint, else the
parameters). Each turns setpoint control on. A parameter outside the envelope is refused
with its bounds; a topic value is clamped into it (WARN on /diagnostics). Subscribes
`cpg_state` for the CPG's phase (the tracker's wingbeat section).
"""
from __future__ import annotations

import copy
import math

from cpg_interfaces.msg import CpgParameters, CpgState, FlightSetpoint
from geometry_msgs.msg import Twist
from cpg_node_common.clock_guard import guard_clock
from cpg_node_common.contract import Refusals
from cpg_node_common.node_main import run
from cpg_node_common.param_guard import guard_on_set, guard_post_set
from cpg_node_common.publications import count_publications
from cpg_node_common.stamps import stamp_to_s
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (FloatingPointRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from . import contract
from .controller import (ANGLE_FIELDS, MODES, ControllerSettings, FlightController,
                         people_docs, to_internal, to_people)
from .ros_frames import odometry_arrays_to_state
from .scenario import load_scenario

# Setpoint parameters (the issue's names) -> the settings' people names.
SETPOINT_PARAMS = {'setpoint.airspeed_m_s': 'setpoint_airspeed',
                   'setpoint.climb_rate_m_s': 'setpoint_climb_rate',
                   'setpoint.turn_rate_deg_s': 'setpoint_turn_rate_deg',
                   'setpoint.mode': 'mode'}
_PEOPLE_TO_PARAM = {v: k for k, v in SETPOINT_PARAMS.items() if v != 'mode'}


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
        envelope_file = self.get_parameter('envelope_file').value
        envelope = None
        if envelope_file:
            from .envelope import Envelope
            envelope = Envelope.load(envelope_file)      # ValueError: one line at start
        self.controller = FlightController(self._effective_settings(0.0), period_s=period,
                                           envelope=envelope)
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
        self._cmd_vel_timeout_s = float(self.get_parameter('cmd_vel_timeout_s').value)
        # The CPG's flap phase by stamp (the tracker's section), the topic setpoints.
        self._flap_samples = {}
        self._flap_stale = 0
        self._pending_odom = None       # odometry waiting for the CPG's phase report
        self._phase_waits = 0
        self._topic_setpoint = None     # (people's settings, t received) of flight_setpoint
        self._cmd_vel = None            # the same for cmd_vel
        self._setpoint_source = 'parameters'
        self._clamp_text = ''
        # Raw: the size is checked before the message is deserialized.
        self.create_subscription(Odometry, 'odom', self._on_raw_odom, 100, raw=True)
        self.create_subscription(CpgState, 'cpg_state', self._on_cpg_state,
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(FlightSetpoint, 'flight_setpoint', self._on_flight_setpoint,
                                 10)
        self.create_subscription(Twist, 'cmd_vel', self._on_cmd_vel, 10)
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
        self.declare_parameter('envelope_file', '', ParameterDescriptor(
            description='the flight envelope setpoint control flies on (.npz, '
                        'cpg_bringup.gains.envelope); empty: config/envelope.npz',
            read_only=True))
        self.declare_parameter('cmd_vel_timeout_s', 0.5, ParameterDescriptor(
            description='after this long without a cmd_vel (controller time) the setpoint '
                        'returns to the last flight_setpoint, else the parameters [s]',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        # Every setting: description, unit and range from its field (people_docs).
        docs = people_docs()
        self.declare_parameter('setpoint.mode', 'flapping', ParameterDescriptor(
            description=f'{docs["mode"].description} (under setpoint control; the same '
                        'setting as mode)'))
        defaults = to_people(ControllerSettings())
        for name, doc in docs.items():
            value = defaults[name]
            if isinstance(value, (bool, str)):
                descriptor = ParameterDescriptor(description=doc.description)
            elif isinstance(value, tuple):
                value = [float(x) for x in value]
                descriptor = ParameterDescriptor(description=doc.description,
                                                 type=ParameterType.PARAMETER_DOUBLE_ARRAY)
            else:
                value = float(value)
                lo, hi = doc.range
                descriptor = ParameterDescriptor(
                    description=doc.description, type=ParameterType.PARAMETER_DOUBLE,
                    floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)])
            self.declare_parameter(_PEOPLE_TO_PARAM.get(name, name), value, descriptor)
        # Values given at start (params file, -p) count as the base settings.
        self._base = {}
        for name in to_people(ControllerSettings()):
            self._base[name] = self.get_parameter(_PEOPLE_TO_PARAM.get(name, name)).value

    def _settings_names(self):
        return set(to_people(ControllerSettings())) - set(_PEOPLE_TO_PARAM) | set(
            SETPOINT_PARAMS)

    @staticmethod
    def _people_name(name: str) -> str:
        return SETPOINT_PARAMS.get(name, name)

    def _envelope_reason(self, changes: dict):
        """Why setpoint parameter `changes` (people's names) leave the envelope, or None."""
        keys = {'setpoint_airspeed', 'setpoint_climb_rate', 'setpoint_turn_rate_deg'}
        if not keys & set(changes):
            return None
        from .envelope import load_default
        try:
            env = self.controller.envelope or load_default()
        except ValueError as error:
            return str(error)
        s = self.controller.settings
        v = float(changes.get('setpoint_airspeed', s.setpoint_airspeed))
        h = float(changes.get('setpoint_climb_rate', s.setpoint_climb_rate))
        r = math.radians(float(changes['setpoint_turn_rate_deg'])) \
            if 'setpoint_turn_rate_deg' in changes else s.setpoint_turn_rate
        if env.contains((v, h, r)):
            return None
        b = env.box()
        near, _ = env.clamp((v, h, r))
        return (f'setpoint (airspeed {v:g} m/s, climb {h:g} m/s, turn {math.degrees(r):g} '
                f'deg/s) is outside the flight envelope; held in every combination: '
                f'airspeed {b["airspeed_m_s"][0]:g}-{b["airspeed_m_s"][1]:g} m/s, climb '
                f'{b["climb_rate_m_s"][0]:g}-{b["climb_rate_m_s"][1]:g} m/s, turn rate '
                f'+-{math.degrees(b["turn_rate_rad_s"][1]):g} deg/s (the nearest held: '
                f'{near[0]:.2f} m/s, {near[1]:.2f} m/s, {math.degrees(near[2]):.1f} deg/s; '
                'docs/commanded_flight.md)')

    def _validate(self, params):
        names = self._settings_names()
        changes = {}
        for p in params:
            if p.name == 'cmd_vel_timeout_s' and not math.isfinite(p.value):
                return SetParametersResult(successful=False,
                                           reason='cmd_vel_timeout_s must be finite')
            if p.name in names:
                if isinstance(p.value, float) and not math.isfinite(p.value):
                    return SetParametersResult(
                        successful=False, reason=f'{p.name} = {p.value}: must be finite')
                if not isinstance(p.value, (bool, str, int, float)) and not all(
                        math.isfinite(x) for x in p.value):
                    return SetParametersResult(
                        successful=False, reason=f'{p.name}: every value must be finite')
                changes[self._people_name(p.name)] = p.value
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
        reason = self._envelope_reason(changes)
        if reason is not None:
            self._rejected += 1
            return SetParametersResult(successful=False, reason=reason)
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
                name = self._people_name(p.name)
                key = name[:-4] if name.endswith('_deg') and name[:-4] in ANGLE_FIELDS \
                    else name
                self._overrides[key] = (to_internal({name: p.value})[key], now)
                if p.name.startswith('setpoint.') and p.name != 'setpoint.mode':
                    # A setpoint given is a setpoint to fly.
                    self._overrides['setpoint_control'] = (True, now)
            elif p.name == 'max_odom_lead_s':
                self._max_lead_s = float(p.value)
            elif p.name == 'cmd_vel_timeout_s':
                self._cmd_vel_timeout_s = float(p.value)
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

    def _flown_settings(self, t: float) -> ControllerSettings:
        """The effective settings with a topic setpoint on top: cmd_vel while it is fresh
        (cmd_vel_timeout_s in the controller's time), else the last flight_setpoint."""
        settings = self._effective_settings(t)
        source, values = 'parameters', None
        if self._cmd_vel is not None:
            if t - self._cmd_vel[1] <= self._cmd_vel_timeout_s:
                source, values = 'cmd_vel', self._cmd_vel[0]
            else:
                self._cmd_vel = None
                self.get_logger().info(f'cmd_vel silent for {self._cmd_vel_timeout_s:g} s: '
                                       'back to ' + ('flight_setpoint' if self._topic_setpoint
                                                     else 'the parameters'))
        if values is None and self._topic_setpoint is not None:
            source, values = 'flight_setpoint', self._topic_setpoint[0]
        self._setpoint_source = source
        if values is None:
            return settings
        try:
            return settings.replace(**values)
        except (ValueError, TypeError) as error:
            self._core_failed(f'{source} not applied: {error}')
            return settings

    def _topic_values(self, mode: str, v: float, h: float, r: float, source: str):
        """Settings of a topic setpoint, clamped into the envelope (reported), or None."""
        if not all(math.isfinite(x) for x in (v, h, r)):
            self._refuse('out_of_range', f'{source}: a setpoint must be finite, got '
                         f'({v}, {h}, {r})')
            return None
        if mode not in MODES:
            self._refuse('out_of_range', f'{source}: mode {mode!r}; accepted: '
                         f'{", ".join(MODES)}')
            return None
        from .envelope import load_default
        try:
            env = self.controller.envelope or load_default()
        except ValueError as error:
            self._core_failed(str(error))
            return None
        (cv, ch, cr), moved = env.clamp((v, h, r))
        if moved:
            self._clamp_text = (
                f'{source} setpoint ({v:g} m/s, {h:g} m/s, {math.degrees(r):g} deg/s) '
                f'clamped to the envelope: ({cv:.2f} m/s, {ch:.2f} m/s, '
                f'{math.degrees(cr):.1f} deg/s)')
            self.get_logger().warning(self._clamp_text, throttle_duration_sec=1.0)
        return {'mode': mode, 'setpoint_control': True, 'setpoint_airspeed': float(cv),
                'setpoint_climb_rate': float(ch), 'setpoint_turn_rate': float(cr)}

    def _on_flight_setpoint(self, msg: FlightSetpoint) -> None:
        try:
            values = self._topic_values(msg.mode or 'flapping', msg.airspeed_m_s,
                                        msg.climb_rate_m_s, msg.turn_rate_rad_s,
                                        'flight_setpoint')
            if values is not None:
                self._topic_setpoint = (values, self._tick_t)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            self._core_failed(f'flight_setpoint handling failed: {exc!r}')

    def _on_cmd_vel(self, msg: Twist) -> None:
        try:
            values = self._topic_values('flapping', msg.linear.x, msg.linear.z, msg.angular.z,
                                        'cmd_vel')
            if values is not None:
                self._cmd_vel = (values, self._tick_t)
        except Exception as exc:  # noqa: BLE001
            self._core_failed(f'cmd_vel handling failed: {exc!r}')

    def _on_cpg_state(self, msg: CpgState) -> None:
        try:
            i = list(msg.joint_names).index('right_flap')
            t = stamp_to_s(msg.header.stamp)
            x, v = float(msg.x[i]), float(msg.v[i])
        except (ValueError, IndexError):
            return                       # not this CPG's: nothing to take
        if not (math.isfinite(t) and math.isfinite(x) and math.isfinite(v)):
            return
        self._flap_samples[round(t * 1e9)] = (t, math.atan2(v, x))
        if len(self._flap_samples) > 200:
            for k in sorted(self._flap_samples)[:100]:
                del self._flap_samples[k]
        pending = self._pending_odom
        if pending is not None:
            self._pending_odom = None
            try:
                self._on_odom(pending)
            except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
                self._core_failed(f'odometry handling failed: {exc!r}')

    def _waits_for_phase(self, tick: float, period: float) -> bool:
        """Whether to hold this tick's odometry for the CPG's report of the last tick: under
        setpoint control, while the CPG reports every tick (the one before is here) and
        this one has not arrived yet."""
        if not self.controller.settings.setpoint_control or tick < 1.5 * period:
            return False
        if round((tick - period) * 1e9) in self._flap_samples:
            return False
        return round((tick - 2.0 * period) * 1e9) in self._flap_samples

    def _flap_sample(self, tick: float, period: float):
        """The CPG's report of the last tick (what the in-process loop gives), else the
        latest before this tick; None without one."""
        exact = self._flap_samples.get(round((tick - period) * 1e9))
        if exact is not None:
            return exact
        older = [k for k in self._flap_samples if k <= round(tick * 1e9)]
        if not older:
            return None
        self._flap_stale += 1
        return self._flap_samples[max(older)]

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
        t = stamp_to_s(msg.header.stamp)
        period = self.controller.period_s
        if t + 1e-9 < self._next_tick:
            # The simulator re-publishes the state it waits at (every 0.5 s in lockstep).
            # The same stamp twice means the chain is stuck: a CPG that restarted lost
            # the answered set, so send it again (ignored by a CPG that has it).
            if self._last_params is not None and t == self._last_odom_t:
                self._republished += 1
                self.get_logger().warning(
                    f'odometry at t = {t:.3f} s again (the loop waits): re-sending the '
                    f'cpg_parameters of t = {stamp_to_s(self._last_params.header.stamp):.3f} s',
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
        tick = round(t / period) * period
        if self._waits_for_phase(tick, period):
            # Setpoint control places its section by the CPG's report of the last tick;
            # the CPG publishes one per tick, so it is on its way: answer when it arrives.
            self._pending_odom = msg
            self._phase_waits += 1
            return
        self._pending_odom = None
        self._last_odom_t = t
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        self._next_tick = tick + period
        self._tick_t = tick
        state = odometry_arrays_to_state(tick, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w),
                                         (v.x, v.y, v.z), (w.x, w.y, w.z))
        saved = copy.deepcopy(self.controller.state)
        try:
            self.controller.set_settings(self._flown_settings(tick))
            command = self.controller.update(state, flap_phase=self._flap_sample(tick, period))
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
        tracker = self.controller.state.tracker
        setpoint = [('setpoint_source', self._setpoint_source),
                    ('setpoint_control', str(self.controller.settings.setpoint_control)),
                    ('handover', f'{self.controller.state.handover:.3f}'),
                    ('flap_phase_stale', str(self._flap_stale)),
                    ('flap_phase_waits', str(self._phase_waits))]
        if tracker is not None and tracker.s_ref is not None:
            setpoint += [('setpoint_commanded', _triple(tracker.commanded)),
                         ('setpoint_reference', _triple(tracker.s_ref)),
                         ('setpoint_integral', _triple(tracker.integral)),
                         ('setpoint_clamped', str(tracker.clamped))]
            if tracker.measured is not None:
                setpoint.append(('measured_beat_average', _triple(tracker.measured)))
        clamped = self._clamp_text or (
            f'setpoint clamped to the envelope: {_triple(tracker.commanded)}'
            if tracker is not None and tracker.clamped else '')
        if clamped:
            problems.append(clamped)
        self._clamp_text = ''
        values = [('rejected_inputs', str(self._rejected)),
                  ('republished_parameters', str(self._republished)),
                  ('core_failures', str(self._core_failures)),
                  *setpoint, *self.refusals.key_values()]
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if self._rejected == 0 and not self._core_failures
            and not clamped else DiagnosticStatus.WARN,
            name='flight_controller', hardware_id='cpg_controller',
            message='; '.join([f'mode {self._last_mode}'] + problems),
            values=[KeyValue(key=k, value=v) for k, v in values])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(msg)


def _triple(s) -> str:
    """A setpoint (V, h, r) as people read it: m/s, m/s, deg/s (ENU)."""
    return f'{s[0]:.3f} m/s, {s[1]:+.3f} m/s, {math.degrees(s[2]):+.2f} deg/s'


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
    # A configuration error (scenario file, parameter) gets one clear line.
    run(FlightControllerNode, 'flight_controller_node', args, invalid_prefix='',
        shutdown_errors_benign=False)


if __name__ == '__main__':
    main()
