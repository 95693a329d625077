"""`cpg_network_node`: the CPG network (Eq. 1-3, Section II.B) as a ROS 2 node.

Thin: it keeps time (clock or lockstep pacing) and wires the rest; the dynamics are
`network.CpgNetwork`. `node_params` declares the parameters and reads the network from
them; `messages` checks a CpgParameters message into the core's parameters at the edge
(`params_from_msg`) and builds the messages the node publishes.

Topics (relative names):

* sub `cpg_parameters` (cpg_interfaces/CpgParameters, reliable, depth 100): parameter
  sets from the controller. A set is refused whole (logged, throttled, and counted on
  `/diagnostics`) if anything in it is invalid; the node goes on with its last good set.
* pub `joint_commands` (sensor_msgs/JointState, reliable, depth 1000): position [rad]
  and exact velocity [rad/s] of every joint (names as in docs/architecture.md), stamped
  with the time they apply from; one per CPG step, or every `publish_decimation`-th.
* pub `joint_trajectory` (trajectory_msgs/JointTrajectory, reliable, depth 100), lockstep
  with `lockstep_trajectory: true` instead of `joint_commands`: one message per
  stretch the CPG runs (a control period): the points at t_c, t_c + h, ..., t_c + T_c
  (stamp t_c, time_from_start i h) with positions and velocities, the last point the end of
  the stretch under the parameters in force over it, so that the simulator interpolates
  between points (cubic Hermite, second order and better in the command period,
  docs/architecture.md). `publish_decimation` applies to `joint_commands` only.
* pub `cpg_state` (cpg_interfaces/CpgState, reliable, depth 100): oscillator states and
  synchronization errors, every `state_decimation`-th step. Reliable so that any
  subscriber (best-effort or reliable) matches.
* pub `/diagnostics` (diagnostic_msgs/DiagnosticArray): refused inputs, waits, timeouts.

Pacing (`pacing`, read-only):

* `clock`: a timer on the node clock (which follows `/clock` under `use_sim_time`);
  each firing integrates up to the clock's time, publishing every step's command.
  More than 5000 steps behind, the CPG's time jumps to the clock (skipped_steps);
  a clock gone back by more than 0.5 s (a restarted simulator) restarts the CPG's
  time from it (clock_resets). The oscillator state is kept in both cases.
  Sets from the topic apply from the next step.
* `lockstep` (docs/architecture.md): a set stamped t_c with period_s = T_c > 0 is
  applied at CPG time t_c, and commands stamped < t_c + T_c are then published at
  once (once `joint_commands` has a matched reader: commands sent to none would be lost
  and the simulator would wait for them for good); then the node waits for the next
  set. The same set received again (a controller re-sends its last set while the loop
  waits) is applied once only. With `wait_for_parameters` nothing is
  published before the first set, and the CPG's time starts at that set's stamp;
  without it, the node runs on the clock until a set with a promise comes. A wait longer
  than `input_timeout_s` (wall clock) is reported on `/diagnostics` naming the topic and
  the time waited; the CPG then holds its last parameters and runs on from where it
  stopped at the wall clock's rate until the next set arrives (a set older than the
  CPG's time then applies at once, counted as late).

Parameters changed by a person (SetParameters) are validated in the on-set callback
(refused with the reason, nothing changed) and applied in the post-set callback, from
the next CPG step, on top of the parameters in effect (including the topic's).
"""
from __future__ import annotations

import functools
import math
import time

import numpy as np
import rclpy
from cpg_interfaces.msg import CpgParameters as CpgParametersMsg
from cpg_interfaces.msg import CpgState
from cpg_node_common.clock_guard import guard_clock
from cpg_node_common.contract import Refusals, Refused
from cpg_node_common.node_main import run
from cpg_node_common.param_guard import guard_on_set, guard_post_set
from cpg_node_common.publications import count_publications
from cpg_node_common.stamps import stamp_to_ns
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from . import contract, messages, node_params
from .network import CpgParameters, check_step_size, from_flat

NODE_NAME = 'cpg_network'
PARAMETERS_TOPIC = 'cpg_parameters'
MAX_CATCH_UP_STEPS = 5000
LOCKSTEP_CHUNK_STEPS = 500      # at most this many steps per callback (about 27 ms)
CLOCK_JUMP_BACK_NS = 500_000_000  # clock pacing restarts from a clock gone back by more
_NO_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
LOCKSTEP_DECIMATION = ('publish_decimation is 1 in lockstep pacing and cannot change: the '
                       'simulator steps past t only with a command stamped at or after t, '
                       'so a skipped step would stall the loop for good; use clock pacing '
                       'to publish every n-th step')


class CpgNetworkNode(Node):
    """The node; see the module docstring. kwargs go to rclpy's Node (context, overrides)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        log = self.get_logger()
        node_params.declare_options(self)
        cfg = node_params.network_config(self)      # ValueError: a bad network or pacing
        self.graph = cfg.graph
        pacing = self.get_parameter('pacing').value
        self.pacing = pacing

        self._cpg_names, params = node_params.declare_cpg(self, self.graph)
        self._h_ns = int(round(self.get_parameter('step_size_s').value * 1e9))
        self._h = self._h_ns * 1e-9
        check_step_size(params, self.graph, self._h)

        seed = self.get_parameter('seed').value
        rng = np.random.default_rng(seed) if seed >= 0 else None
        self.network = cfg.make_network(params, rng=rng)
        self._latest = params           # base for partial updates from either source
        self._pub_decim = self.get_parameter('publish_decimation').value
        if pacing == 'lockstep' and self._pub_decim != 1:
            raise ValueError(f'publish_decimation = {self._pub_decim}: {LOCKSTEP_DECIMATION}')
        self._state_decim = self.get_parameter('state_decimation').value
        self._wait_first = self.get_parameter('wait_for_parameters').value
        self._timeout_s = self.get_parameter('input_timeout_s').value
        self._trajectory = pacing == 'lockstep' and self.get_parameter('lockstep_trajectory').value

        # -- time and lockstep state ---------------------------------------------------
        self._t_ns = None               # CPG time of the next output
        self._k = 0                     # steps taken
        self._queue: list[tuple[int, CpgParameters]] = []
        self._horizon_ns = None         # commands stamped < horizon may be published
        self._got_set = False
        self._wait_started = None       # wall time when the horizon was reached
        self._timed_out = False
        self._no_reader = False         # lockstep: holding commands until a reader matches
        # -- counters for /diagnostics ------------------------------------------------
        self.stats = {'accepted_cpg_parameters': 0, 'rejected_cpg_parameters': 0,
                      'rejected_parameter_changes': 0, 'late_cpg_parameters': 0, 'waits': 0,
                      'timeouts': 0, 'skipped_steps': 0, 'clock_resets': 0,
                      'published_commands': 0, 'repeated_cpg_parameters': 0,
                      'core_failures': 0, 'republished_commands': 0,
                      'taken_cpg_parameters': 0}
        self._period_msgs = []          # commands sent since the last set (lockstep)
        self._last_msg = None           # the last accepted set, serialized (a repeat is ignored)
        self._last_msg_obj = None
        self.refusals = Refusals(('oversized', 'bad_names', 'out_of_range', 'not_integrable',
                                  'stamp_backwards', 'stamp_ahead', 'clock_negative',
                                  'clock_jump', 'clock_invalid'))
        self._max_lead_ns = int(self.get_parameter('max_parameters_lead_s').value * 1e9)
        self._newest_stamp_ns = None    # of the newest accepted set
        self._core_failure = ''         # what the last failure of the core was
        self._good_params = params      # in force at the last step that went well
        self._make_network = functools.partial(cfg.make_network, rng=None)
        self._longest_wait_s = 0.0
        self._last_rejection = ''
        self._last_timeout = ''

        # -- interfaces ------------------------------------------------------------------
        reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                              reliability=ReliabilityPolicy.RELIABLE)
        # No QoS-event handlers on the publishers: rclpy's defaults (incompatible QoS and
        # type warnings, also raised on the subscriber's side) put two waitables per
        # publisher into every executor wait (docs/faults.md).
        pub = functools.partial(self.create_publisher, event_callbacks=_NO_EVENTS)
        self._pub_cmd = pub(JointState, 'joint_commands', reliable)
        self._pub_traj = pub(JointTrajectory, 'joint_trajectory',
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self._pub_state = pub(CpgState, 'cpg_state',
                              QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self._pub_diag = pub(DiagnosticArray, '/diagnostics', 10)
        self.published_counts = count_publications(self)
        # Raw: the serialized size is checked before the set is deserialized (a 15 MB
        # message took 0.5-0.9 s to turn into Python lists before it could be refused).
        self.create_subscription(CpgParametersMsg, PARAMETERS_TOPIC, self._on_raw_parameters,
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
                                 raw=True)
        guard_clock(self, self.refusals)
        self.add_on_set_parameters_callback(guard_on_set(self._validate_parameters))
        self.add_post_set_parameters_callback(guard_post_set(self, self._apply_parameters))
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        timer_period = self.get_parameter('clock_timer_period_s').value or \
            self._h * self._pub_decim
        self._timer = self.create_timer(timer_period, self._on_clock_timer)
        self._watch = self.create_timer(0.01, self._on_watch_timer, clock=self._wall)
        self._diag_period = self.get_parameter('diagnostics_period_s').value
        self._diag_timer = self.create_timer(self._diag_period, self.publish_diagnostics,
                                             clock=self._wall)
        self._joint_names = list(self.graph.joints)
        self._edge_leaders = [e.i for e in self.graph.edges]
        self._edge_followers = [e.j for e in self.graph.edges]
        log.info(f'{self.graph.name}: {len(self.graph.joints)} joints, '
                 f'{len(self.graph.edges)} edges, pacing {pacing}, step {self._h} s, '
                 f'{params.frequency_hz} Hz')

    # -- ROS parameters ----------------------------------------------------------------
    def _validate_parameters(self, params) -> SetParametersResult:
        flat = {}
        for p in params:
            if p.name in self._cpg_names:
                flat[p.name] = p.value
            elif p.name == 'input_timeout_s' and not (p.value > 0 and math.isfinite(p.value)):
                return SetParametersResult(successful=False,
                                           reason='input_timeout_s must be a finite value > 0 s')
            elif p.name == 'publish_decimation' and self.pacing == 'lockstep' \
                    and p.value != self._pub_decim:
                self.stats['rejected_parameter_changes'] += 1
                return SetParametersResult(successful=False, reason=LOCKSTEP_DECIMATION)
            elif p.name == 'max_parameters_lead_s' and not math.isfinite(p.value):
                return SetParametersResult(successful=False,
                                           reason='max_parameters_lead_s must be finite')
        if flat:
            try:
                check_step_size(from_flat(flat, self.graph, self._latest), self.graph, self._h)
            except (ValueError, TypeError) as exc:
                self.stats['rejected_parameter_changes'] += 1
                return SetParametersResult(successful=False, reason=f'refused: {exc}')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        flat = {p.name: p.value for p in params if p.name in self._cpg_names}
        for p in params:
            if p.name == 'publish_decimation':
                self._pub_decim = int(p.value)
            elif p.name == 'state_decimation':
                self._state_decim = int(p.value)
            elif p.name == 'wait_for_parameters':
                self._wait_first = bool(p.value)
            elif p.name == 'input_timeout_s':
                self._timeout_s = float(p.value)
            elif p.name == 'max_parameters_lead_s':
                self._max_lead_ns = int(p.value * 1e9)
        if flat:
            new = from_flat(flat, self.graph, self._latest)
            try:
                self.network.set_parameters(new)
            except (ValueError, FloatingPointError, ArithmeticError) as exc:
                self._core_failed(f'parameters {sorted(flat)} failed in the CPG: {exc}')
                return
            self._latest = new
            self.get_logger().info(f'parameters changed: {sorted(flat)}')

    # -- topic input -------------------------------------------------------------------
    def _reject(self, reason: str, text: str) -> None:
        """Count a refused set by reason; /diagnostics summarizes at its period."""
        self.stats['rejected_cpg_parameters'] += 1
        self.refusals.refuse(reason, text)
        self._last_rejection = text
        self.get_logger().warning(f'{PARAMETERS_TOPIC} refused: {text}',
                                  throttle_duration_sec=1.0)

    def _on_raw_parameters(self, raw: bytes) -> None:
        self.stats['taken_cpg_parameters'] += 1
        if len(raw) > contract.MAX_MESSAGE_BYTES:
            self._reject('oversized', f'a serialized set of {len(raw)} bytes; at most '
                         f'{contract.MAX_MESSAGE_BYTES} are accepted')
            return
        if raw == self._last_msg:
            # The same set again (a controller re-sends its last one while the lockstep
            # loop waits, in case it was lost): applied once only, as a second application
            # would restart a synchronized ramp and change the flight. Waiting at its
            # promise, the CPG sends that set's commands again (the same messages): the
            # loop waits because something on the way was lost.
            self.stats['repeated_cpg_parameters'] += 1
            if self.pacing == 'lockstep' and self._wait_started is not None:
                for pub, m in self._period_msgs:
                    pub.publish(m)
                self.stats['republished_commands'] += len(self._period_msgs)
            return
        try:
            msg = deserialize_message(raw, CpgParametersMsg)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            self._reject('oversized', f'not a CpgParameters message: {exc}')
            return
        self._on_cpg_parameters(msg, raw)

    def _check_stamp(self, stamp_ns: int) -> None:
        """The set's stamp against the CPG's own time (lockstep) or the node clock (clock
        pacing), never against the last set; Refused if it is wrong."""
        if self._newest_stamp_ns is not None and stamp_ns < self._newest_stamp_ns:
            raise Refused('stamp_backwards', f'header.stamp {stamp_ns * 1e-9:.6f} s is before '
                          f'the newest accepted set ({self._newest_stamp_ns * 1e-9:.6f} s)')
        if self.pacing == 'lockstep' and self._t_ns is not None:
            ref, what = self._t_ns, "the CPG's time"
        else:
            ref, what = self._clock_now_ns(), 'the node clock'
            if ref <= 0:
                return                  # no clock yet (use_sim_time): the first set starts
        if stamp_ns > ref + self._max_lead_ns:
            raise Refused('stamp_ahead', f'header.stamp {stamp_ns * 1e-9:.6f} s is more than '
                          f'max_parameters_lead_s = {self._max_lead_ns * 1e-9:g} s ahead of '
                          f'{what} ({ref * 1e-9:.6f} s)')

    def _on_cpg_parameters(self, msg, raw=None) -> None:
        if raw is None and msg == self._last_msg_obj:
            self.stats['repeated_cpg_parameters'] += 1
            return
        try:
            p = messages.params_from_msg(msg, self._latest, self.graph)
            try:
                check_step_size(p, self.graph, self._h)
            except ValueError as exc:
                raise Refused('not_integrable', str(exc)) from None
            stamp_ns = stamp_to_ns(msg.header.stamp)
            self._check_stamp(stamp_ns)
        except Refused as exc:
            self._reject(exc.reason, str(exc))
            return
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            self._reject('bad_names', str(exc))
            return
        self.stats['accepted_cpg_parameters'] += 1
        self._last_msg = raw
        self._last_msg_obj = msg
        self._newest_stamp_ns = stamp_ns
        self._latest = p
        try:
            self._accept(p, stamp_ns, int(round(float(msg.period_s) * 1e9)))
        except Exception as exc:  # noqa: BLE001
            self._core_failed(f'applying {PARAMETERS_TOPIC} failed: {exc}')

    def _accept(self, p, stamp_ns, period_ns):
        self._period_msgs = []
        if self._wait_started is not None:
            waited = time.monotonic() - self._wait_started
            self._longest_wait_s = max(self._longest_wait_s, waited)
            self._wait_started = None
        if self._timed_out:
            self._horizon_ns = None         # the old promise is void; the new set's counts
        self._timed_out = False
        first = not self._got_set
        self._got_set = True
        if self.pacing == 'clock':
            self.network.set_parameters(p)
            return
        if self._t_ns is None and first:
            self._t_ns = stamp_ns           # the CPG's time starts at the first set
        if stamp_ns <= self._t_ns:
            if stamp_ns < self._t_ns:
                self.stats['late_cpg_parameters'] += 1
            self.network.set_parameters(p)
        else:
            self._queue.append((stamp_ns, p))
            self._queue.sort(key=lambda e: e[0])
        if period_ns > 0:
            h = stamp_ns + period_ns
            self._horizon_ns = h if self._horizon_ns is None else max(self._horizon_ns, h)
        self._run_lockstep()

    # -- stepping ----------------------------------------------------------------------
    def _core_failed(self, text: str) -> None:
        """The core failed (a non-finite state or output): report it and go on from the
        last good parameters, the network rebuilt on their synchronized cycle (the
        commands jump once, as after a restart); a later good set applies as usual."""
        self.stats['core_failures'] += 1
        self._core_failure = text
        self.get_logger().error(f'{text}; restarting the CPG on the last good parameters',
                                throttle_duration_sec=1.0)
        self._latest = self._good_params
        self.network = self._make_network(self._good_params)

    def _emit_and_step(self) -> None:
        pos, vel = self.network.outputs()
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
            self._core_failed(f'CPG outputs not finite at t = {self._t_ns * 1e-9:.6f} s')
            pos, vel = self.network.outputs()
        t_ns = self._t_ns
        if self._k % self._pub_decim == 0:
            msg = messages.joint_state(t_ns, self._joint_names, pos, vel)
            self._pub_cmd.publish(msg)
            if len(self._period_msgs) < LOCKSTEP_CHUNK_STEPS * 2:
                self._period_msgs.append((self._pub_cmd, msg))
            self.stats['published_commands'] += 1
        if self._k % self._state_decim == 0:
            self._publish_state(t_ns, pos, vel)
        try:
            self.network.step(self._h)
            self._good_params = self.network.parameters
        except (FloatingPointError, ValueError, ArithmeticError) as exc:
            self._core_failed(f'CPG step at t = {t_ns * 1e-9:.6f} s failed: {exc}')
        self._t_ns = t_ns + self._h_ns
        self._k += 1

    def _run_stretch(self, limit_ns: int) -> None:
        """Lockstep with trajectories: run to limit_ns in stretches that end at the next
        queued set and at the next cpg_state step, each one `network.run` call published
        as one joint_trajectory (its end point included)."""
        while self._t_ns < limit_ns:
            self._apply_queued()
            end_ns = limit_ns if not self._queue else min(limit_ns, self._queue[0][0])
            n = max(1, -(-(end_ns - self._t_ns) // self._h_ns))
            n = min(n, self._state_decim - self._k % self._state_decim)
            t_ns = self._t_ns
            state = None
            if self._k % self._state_decim == 0:
                state = (self.network.state, self.network.parameters,
                         self.network.sync_errors(), self.network.offsets_in_force)
            try:
                pos, vel = self.network.run(n, self._h)
                if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
                    raise FloatingPointError('CPG outputs not finite')
                self._good_params = self.network.parameters
            except (FloatingPointError, ValueError, ArithmeticError) as exc:
                # Not published; the stretch again from the last good parameters.
                self._core_failed(f'CPG stretch at t = {t_ns * 1e-9:.6f} s failed: {exc}')
                pos, vel = self.network.run(n, self._h)
            msg = messages.joint_trajectory(t_ns, self._joint_names, pos, vel, self._h_ns)
            # The state at the stretch's start goes out before the stretch: a controller
            # that places its wingbeat section by the CPG's phase has it when the odometry
            # this stretch leads to arrives.
            if state is not None:
                self._publish_state(t_ns, pos[0], vel[0], state)
            self._pub_traj.publish(msg)
            self._period_msgs.append((self._pub_traj, msg))
            self.stats['published_commands'] += 1
            self._t_ns = t_ns + n * self._h_ns
            self._k += n

    def _publish_state(self, t_ns, pos, vel, state=None) -> None:
        """cpg_state at t_ns; state: (x, parameters, sync errors, offsets in force) taken
        at t_ns (default: the network's now)."""
        if state is None:
            state = (self.network.state, self.network.parameters,
                     self.network.sync_errors(), self.network.offsets_in_force)
        self._pub_state.publish(messages.cpg_state(t_ns, self._joint_names, self._edge_leaders,
                                                   self._edge_followers, pos, vel, state))

    def _apply_queued(self) -> None:
        while self._queue and self._queue[0][0] <= self._t_ns:
            self.network.set_parameters(self._queue.pop(0)[1])

    def _clock_now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _run_until(self, limit_ns: int, skip: bool = True) -> None:
        """Publish and step while the next output's time is < limit_ns.

        skip: on the clock, more than MAX_CATCH_UP_STEPS behind, jump the CPG's time to the
        clock (counted as skipped_steps) instead of catching up.
        """
        n = 0
        while self._t_ns < limit_ns:
            self._apply_queued()
            self._emit_and_step()
            n += 1
            if skip and n >= MAX_CATCH_UP_STEPS:
                behind = (limit_ns - self._t_ns) // self._h_ns
                if behind > 0:
                    self.stats['skipped_steps'] += int(behind)
                    self._t_ns += int(behind) * self._h_ns
                break

    def _run_lockstep(self) -> None:
        """Run towards the promised horizon, at most LOCKSTEP_CHUNK_STEPS per call (the
        watch timer continues a long run, so that the executor stays responsive)."""
        if self._t_ns is None or self._horizon_ns is None:
            return
        out = self._pub_traj if self._trajectory else self._pub_cmd
        if out.get_subscription_count() == 0:
            # No reader of the commands yet (a simulator started after this node): they
            # would be lost, and the simulator would wait for them for good. The watch
            # timer tries again.
            self._no_reader = True
            return
        self._no_reader = False
        limit = min(self._horizon_ns, self._t_ns + LOCKSTEP_CHUNK_STEPS * self._h_ns)
        if self._trajectory:
            self._run_stretch(limit)
        else:
            self._run_until(limit, skip=False)
        if self._t_ns >= self._horizon_ns \
                and not self._timed_out and self._wait_started is None:
            self._wait_started = time.monotonic()
            self.stats['waits'] += 1

    def _scheduled_ns(self, now_ns: int) -> int:
        """When this call of the timer was due (a timer fires late, never early).

        The CPG's time starts there, and so the published steps (every decimation-th, the
        timer's period apart) are due exactly at the timer's calls: each call publishes
        the step it was due for. Started at `now_ns` instead, the first call's lateness
        became a phase of the whole run: a later call that was less late found its step
        still ahead and published the one before, a period (5 ms at 200 Hz) older."""
        until = self._timer.time_until_next_call()
        if until is None:
            return now_ns
        return now_ns + until - self._timer.timer_period_ns

    def _on_clock_timer(self) -> None:
        try:
            now_ns = self._clock_now_ns()
            if now_ns <= 0:
                return                   # use_sim_time and no /clock yet
            if self._wait_first and not self._got_set:
                return
            if self._t_ns is None:
                self._t_ns = self._scheduled_ns(now_ns)
            elif self._t_ns > now_ns + CLOCK_JUMP_BACK_NS and (
                    self.pacing == 'clock' or self._horizon_ns is None):
                # The clock went back (a simulator restarted): follow it.
                self.stats['clock_resets'] += 1
                self._t_ns = self._scheduled_ns(now_ns)
            if self.pacing == 'clock':
                self._run_until(now_ns + 1)
            elif self._horizon_ns is None:
                # Lockstep before any promise (without wait_for_parameters): on the clock.
                self._run_until(now_ns + 1)
        except Exception as exc:  # noqa: BLE001
            if rclpy.ok(context=self.context):
                self.get_logger().error(f'CPG step failed: {exc}', throttle_duration_sec=1.0)

    def _on_watch_timer(self) -> None:
        if self.pacing != 'lockstep':
            return
        if self._wait_started is None:
            if self._horizon_ns is not None and self._t_ns is not None \
                    and self._t_ns < self._horizon_ns and not self._timed_out:
                self._run_lockstep()       # a long promise, continued in chunks
            return
        if self._timed_out:
            # Hold the last parameters and run on from where the CPG stopped, at the
            # wall clock's rate, until a set arrives.
            ref_wall, ref_t = self._free_run_ref
            self._run_until(ref_t + int((time.monotonic() - ref_wall) * 1e9) + 1)
            return
        waited = time.monotonic() - self._wait_started
        if waited > self._timeout_s:
            self._timed_out = True
            self._free_run_ref = (time.monotonic(), self._t_ns)
            self.stats['timeouts'] += 1
            self._longest_wait_s = max(self._longest_wait_s, waited)
            self._last_timeout = (f'waited {waited:.3f} s (wall clock) for {PARAMETERS_TOPIC} '
                                  f'at CPG time {self._t_ns * 1e-9:.6f} s; holding the last '
                                  'parameters and running on at the wall-clock rate')
            self.get_logger().warning(self._last_timeout, throttle_duration_sec=1.0)
            self.publish_diagnostics()

    # -- diagnostics -------------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        st = DiagnosticStatus()
        st.name = 'cpg_network: inputs'
        st.hardware_id = self.get_fully_qualified_name()
        problems = []
        if self.refusals.total:
            problems.append(f'inputs: {self.refusals.summary()}')
        if self._core_failure:
            problems.append(f"core failures {self.stats['core_failures']} (last: "
                            f'{self._core_failure})')
        if self._timed_out:
            problems.append(self._last_timeout)
        st.level = DiagnosticStatus.WARN if problems else DiagnosticStatus.OK
        st.message = '; '.join(problems) if problems else 'ok'
        values = {k: str(v) for k, v in self.stats.items()}
        values.update(dict(self.refusals.key_values()))
        values.update({
            'pacing': self.pacing,
            'cpg_time_s': '' if self._t_ns is None else f'{self._t_ns * 1e-9:.6f}',
            'waiting_for': PARAMETERS_TOPIC if self._wait_started is not None else
            ('a joint_commands subscriber' if self._no_reader else ''),
            'waited_s': '' if self._wait_started is None
            else f'{time.monotonic() - self._wait_started:.3f}',
            'longest_wait_s': f'{self._longest_wait_s:.3f}',
            'last_rejection': self._last_rejection,
            'last_timeout': self._last_timeout,
        })
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self._pub_diag.publish(arr)


def main(args=None):
    run(CpgNetworkNode, 'cpg_network_node', args)


if __name__ == '__main__':
    main()
