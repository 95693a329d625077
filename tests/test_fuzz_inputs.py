"""Property-based fuzzing (Hypothesis) of every input edge of the three nodes while they fly.

The three nodes run in one process, in a lockstep flight and in a realtime flight (the
simulator on the wall clock, the CPG and the controller on /clock), from 100 km up so
that no input can end the flight on the ground. A fuzzer sends each subscribed topic
(`joint_commands`, `cpg_parameters`, `odom`, `/clock`) structured and random messages
(NaN, inf, huge, negative, empty, oversized, stamps from the past and the far future)
and sets every parameter of the three nodes to random values of every type. After each
input, the invariants:

* every node alive: no exception escapes a callback (the executor would raise it here);
* every output finite: every `joint_commands`, `cpg_parameters`, `odom`, `imu`,
  `cpg_state` message the nodes publish;
* the core never holds an input outside its contract (the CPG's parameters, the
  simulator's commands);
* every input counted: each message a node took is accepted, refused (counted by
  reason) or a counted repeat;
* the flight never stalled by a refused input: simulated time goes on (checked every 20
  checks).

The checks run after every input, or every FUZZ_BATCH inputs (the long run: 25, so that
the nodes take a batch in one go; the counts are exact either way).

A parameter change that was accepted is put back at once (a valid gain may fly the
vehicle anywhere, which is not what is tested here).

`make test` runs a short seeded run (FUZZ_EXAMPLES, default 15 inputs per edge and
flight). The long run, with its figures in docs/faults.md:

    FUZZ_EXAMPLES=10000 FUZZ_BATCH=25 python -m pytest -q -s tests/test_fuzz_inputs.py

ROS_DOMAIN_IDs 224-225.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings, strategies as st

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from cpg_interfaces.msg import CpgParameters as CpgParametersMsg  # noqa: E402
from cpg_interfaces.msg import CpgState  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from cpg_controller.node import FlightControllerNode  # noqa: E402
from cpg_flight_sim.node import FlightSimNode  # noqa: E402
from cpg_network import contract as cpg_contract  # noqa: E402
from cpg_network.node import CpgNetworkNode  # noqa: E402

import fault_helpers as fh  # noqa: E402

EXAMPLES = int(os.environ.get('FUZZ_EXAMPLES', '15'))
BATCH = int(os.environ.get('FUZZ_BATCH', '1'))     # inputs between two checks
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
JOINTS = ['right_flap', 'right_pitch', 'right_lead_lag', 'left_flap', 'left_pitch',
          'left_lead_lag']
HIGH_UP = [0.0, 0.0, -1.0e5]
FIGURES: dict = {}

# ------------------------------------------------------------------ strategies
NASTY = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e300, -1e6, -1.0,
                         0.0, 1e-300, 5e-324, 2.0 ** 63])
FLOATS = st.one_of(NASTY, st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-10.0, 10.0))
TEXT = st.one_of(st.sampled_from(JOINTS + ['', 'left_tail', 'x' * 300]),
                 st.text(max_size=20))
NAMES = st.one_of(st.lists(TEXT, max_size=10),
                  st.sampled_from([[''] * 65, ['right_flap'] * 5000, JOINTS + ['left_tail']]))
SIZES = st.one_of(st.integers(0, 10), st.sampled_from([0, 6, 6, 6, 8, 65, 5000]))


def float_list(n):
    """n floats: drawn one by one when few; when many (the oversized arrays), from a drawn
    seed with one drawn nasty value placed in them (drawing thousands one by one made
    each input cost most of a second)."""
    if n <= 16:
        return st.lists(FLOATS, min_size=n, max_size=n)

    def build(seed, nasty, where):
        a = np.random.default_rng(seed).standard_normal(n)
        a[where % n] = nasty
        return a.tolist()
    return st.builds(build, st.integers(0, 2 ** 31), NASTY, st.integers(0, 2 ** 31))


@st.composite
def some_floats(draw):
    return draw(float_list(draw(SIZES)))


@st.composite
def stamps(draw, now_ns):
    kind = draw(st.sampled_from(['now', 'past', 'future', 'far', 'zero', 'random']))
    if kind == 'now':
        return now_ns
    if kind == 'past':
        return max(0, now_ns - draw(st.integers(1, 10 ** 10)))
    if kind == 'future':
        return now_ns + draw(st.one_of(st.integers(1, 10 ** 8), st.integers(1, 2 * 10 ** 9)))
    if kind == 'far':
        return now_ns + draw(st.integers(10 ** 9, 10 ** 18))
    if kind == 'zero':
        return 0
    return draw(st.integers(0, 2 ** 62))


def set_stamp(header, ns):
    header.stamp.sec, header.stamp.nanosec = divmod(int(ns) % (2 ** 31 * 10 ** 9),
                                                    1_000_000_000)


@st.composite
def joint_states(draw, now_ns):
    m = JointState()
    set_stamp(m.header, draw(stamps(now_ns)))
    if draw(st.booleans()):
        names = list(JOINTS)
        if draw(st.booleans()):
            names = draw(st.permutations(names))
    else:
        names = draw(NAMES)
    m.name = names
    n = len(names)
    m.position = draw(st.one_of(float_list(n), some_floats(),
                                st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)))
    m.velocity = draw(st.one_of(st.just([]), float_list(n),
                                st.lists(st.floats(-50.0, 50.0), min_size=n, max_size=n),
                                some_floats()))
    if draw(st.integers(0, 20)) == 0:
        m.header.frame_id = 'f' * draw(st.sampled_from([300, 100_000]))
    if draw(st.integers(0, 2000)) == 0 or draw(st.integers(0, 8)) == 0 and EXAMPLES < 100:
        m.position = [0.0] * 2_000_000                     # 16 MB (finite: it is not the
        m.velocity = []                                    # nodes' output)
    return m


@st.composite
def cpg_sets(draw, now_ns, base):
    m = CpgParametersMsg()
    set_stamp(m.header, draw(stamps(now_ns)))
    m.period_s = draw(st.one_of(st.just(0.01), FLOATS))
    for f in cpg_contract.SCALARS:
        default = float(getattr(base, f))
        setattr(m, f, draw(st.one_of(st.just(default), FLOATS)))
    if draw(st.booleans()):
        names = list(base.amplitudes_rad)
    else:
        names = draw(NAMES)
    m.joint_names = names
    n = len(names)
    m.amplitudes_rad = draw(st.one_of(st.just([]), float_list(n),
                                      st.lists(st.floats(0.01, 3.0), min_size=n, max_size=n),
                                      some_floats()))
    m.biases_rad = draw(st.one_of(st.just([]), float_list(n),
                                  st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n)))
    keys = list(base.phase_offsets_rad)
    if draw(st.booleans()):
        pairs = keys
    else:
        pairs = draw(st.one_of(st.lists(st.tuples(TEXT, TEXT), max_size=10),
                               st.just([('right_pitch', 'right_flap')] * 70)))
    m.phase_leaders = [a for a, _ in pairs]
    m.phase_followers = [b for _, b in pairs]
    m.phase_offsets_rad = draw(st.one_of(float_list(len(pairs)),
                                         st.lists(st.floats(-6.0, 6.0), min_size=len(pairs),
                                                  max_size=len(pairs)),
                                         some_floats()))
    return m


@st.composite
def odometries(draw, now_ns):
    m = Odometry()
    set_stamp(m.header, draw(stamps(now_ns)))
    m.header.frame_id = draw(st.sampled_from(['odom', '', 'x' * 1000]))
    p, o = m.pose.pose.position, m.pose.pose.orientation
    v, w = m.twist.twist.linear, m.twist.twist.angular
    for obj, names in ((p, 'xyz'), (v, 'xyz'), (w, 'xyz'), (o, 'xyzw')):
        for a in names:
            setattr(obj, a, draw(st.one_of(FLOATS, st.floats(-100.0, 100.0))))
    if draw(st.booleans()):
        o.x, o.y, o.z, o.w = 0.0, 0.0, 0.0, 1.0
    return m


@st.composite
def clocks(draw, now_ns):
    m = ClockMsg()
    kind = draw(st.sampled_from(['negative', 'now', 'far', 'random']))
    if kind == 'negative':
        m.clock.sec = draw(st.integers(-2 ** 31, -1))
    elif kind == 'now':
        m.clock.sec, m.clock.nanosec = divmod(now_ns, 1_000_000_000)
    elif kind == 'far':
        m.clock.sec = draw(st.integers(10 ** 5, 2 ** 31 - 1))
    else:
        m.clock.sec = draw(st.integers(-2 ** 31, 2 ** 31 - 1))
    m.clock.nanosec = draw(st.integers(0, 2 ** 32 - 1)) if kind == 'random' else \
        m.clock.nanosec
    return m


def parameter_values(ptype):
    """Values of every type, biased to the parameter's own type."""
    anything = st.one_of(st.booleans(), st.integers(-2 ** 63, 2 ** 63 - 1), FLOATS, TEXT,
                         st.lists(FLOATS, max_size=10), st.lists(st.integers(-5, 5), max_size=4),
                         st.lists(TEXT, max_size=4))
    own = {ParameterType.PARAMETER_DOUBLE: FLOATS,
           ParameterType.PARAMETER_INTEGER: st.integers(-2 ** 40, 2 ** 40),
           ParameterType.PARAMETER_BOOL: st.booleans(),
           ParameterType.PARAMETER_STRING: TEXT,
           ParameterType.PARAMETER_DOUBLE_ARRAY: st.lists(FLOATS, max_size=50),
           ParameterType.PARAMETER_STRING_ARRAY: st.lists(TEXT, max_size=5)}.get(ptype)
    return st.one_of(own, own, anything) if own is not None else anything


# ------------------------------------------------------------------ the flying stack
class Flight:
    """The three nodes and a fuzzer node in one Context, one executor."""

    def __init__(self, domain: int, pacing: str):
        self.pacing = pacing
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        P = Parameter
        sim = [P('pacing', value=pacing), P('initial_position_ned_m', value=HIGH_UP),
               P('scenario_file', value=str(fh.SCENARIO)), P('single_writer', value=False),
               P('diagnostics_period_s', value=0.5), P('input_timeout_s', value=3600.0),
               # a command accepted ahead lets the simulator run ahead on it (the fuzzer is
               # a writer like the CPG here): 50 ms instead of 1 s keeps each such input
               # cheap; what lies beyond is refused all the same
               P('max_command_lead_s', value=0.05)]
        if pacing == 'realtime':
            # a fifth of the wall clock's rate: the three nodes and the fuzzer share one
            # thread here, and at full rate every input costs a catch-up of 100 ms
            sim.append(P('real_time_factor', value=0.2))
        if pacing == 'lockstep':
            cpg = [P('pacing', value='lockstep'), P('wait_for_parameters', value=True),
                   P('input_timeout_s', value=3600.0)]
        else:
            cpg = [P('pacing', value='clock'), P('use_sim_time', value=True)]
        ctl = [P('scenario_file', value=str(fh.SCENARIO)), P('use_sim_time', value=True)]
        self.sim = FlightSimNode(context=self.ctx, parameter_overrides=sim)
        self.cpg = CpgNetworkNode(context=self.ctx, parameter_overrides=cpg)
        self.ctl = FlightControllerNode(context=self.ctx, parameter_overrides=ctl)
        self.fuzzer = rclpy.create_node('fuzzer', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        for n in (self.sim, self.cpg, self.ctl, self.fuzzer):
            self.ex.add_node(n)
        self.pubs = {
            'joint_commands': self.fuzzer.create_publisher(JointState, 'joint_commands',
                                                           RELIABLE),
            'cpg_parameters': self.fuzzer.create_publisher(CpgParametersMsg,
                                                           'cpg_parameters', RELIABLE),
            'odom': self.fuzzer.create_publisher(Odometry, 'odom', RELIABLE),
            '/clock': self.fuzzer.create_publisher(ClockMsg, '/clock', BEST_EFFORT)}
        self.nonfinite = []
        self.sent_bytes = {k: set() for k in self.pubs}
        for topic, mtype in (('joint_commands', JointState), ('cpg_parameters',
                                                                CpgParametersMsg),
                             ('odom', Odometry), ('imu', Imu), ('cpg_state', CpgState)):
            self.fuzzer.create_subscription(mtype, topic, self._check_finite(topic, mtype),
                                            RELIABLE, raw=True)
        self.sent = {k: 0 for k in self.pubs}
        self.inputs = 0
        self.pending = 0
        self.batches = 0
        self.ended_at = None
        self.wait_flying()

    def _check_finite(self, topic, mtype):
        def check(raw):
            # The fuzzer hears its own messages too: those are not the nodes' outputs.
            msg = deserialize_message(raw, mtype)
            if _finite(msg) or _key(msg) in self.sent_bytes.get(topic, ()):
                return
            else:
                self.nonfinite.append((topic, msg))
        return check

    def spin(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.002)
            if until is not None and until():
                return True
        return until is None

    def wait_flying(self):
        assert self.spin(30.0, lambda: self.sim.simulator.t > 0.05), 'the flight did not start'

    def now_ns(self):
        return self.sim.simulator.k * self.sim._h_ns

    def send(self, topic, msg):
        self.sent[topic] += 1
        self.inputs += 1
        # every message sent (the fuzzer may take its own ones late)
        self.sent_bytes[topic].add(_key(deserialize_message(serialize_message(msg),
                                                            type(msg))))
        self.pubs[topic].publish(msg)
        self.pending += 1

    def settle(self, where='') -> None:
        """Every BATCH inputs: let the nodes take them, check the invariants, and every
        20 batches that the flight moves on."""
        if self.pending < BATCH:
            return
        self.pending = 0
        self.batches += 1
        self.spin(0.002 * BATCH + 0.001)
        self.check(where() if callable(where) else where)
        if self.batches % 20 == 0:
            self.moving()

    def check(self, where=''):
        assert not self.nonfinite, f'non-finite output {self.nonfinite[:1]} {where}'
        c = self.sim.counts()
        rejected = sum(c[k] for k in ('oversized', 'missing_name', 'unknown_name',
                                      'duplicate_name', 'length_mismatch', 'non_finite',
                                      'stamp_backwards', 'stamp_ahead', 'other_writer'))
        assert c['taken'] == c['accepted'] + c['repeated'] + rejected, c
        s = self.cpg.stats
        assert s['taken_cpg_parameters'] == s['accepted_cpg_parameters'] + \
            s['rejected_cpg_parameters'] + s['repeated_cpg_parameters'], s
        assert self.cpg.refusals.total - sum(self.cpg.refusals.counts[k] for k in (
            'clock_negative', 'clock_jump', 'clock_invalid')) == s['rejected_cpg_parameters']
        p = self.cpg.network.parameters
        for name, rule in cpg_contract.SCALAR_RULES.items():
            assert rule.check(getattr(p, name)) is None, (name, getattr(p, name))
        assert cpg_contract.AMPLITUDE.check_all(p.amplitudes_rad.values()) is None
        assert cpg_contract.BIAS.check_all(p.biases_rad.values()) is None
        assert cpg_contract.OFFSET.check_all(p.phase_offsets_rad.values()) is None
        for cmd in self.sim._cmds:
            assert np.all(np.isfinite(cmd.pos)) and np.all(np.isfinite(cmd.vel))
        if self.sim.simulator.terminated and self.ended_at is None:
            # Accepted commands (the fuzzer is a writer like the CPG here) can fly the
            # vehicle to a terminal event: a flight's outcome, not a stall by a refused
            # input. Counted; the other invariants are checked on.
            self.ended_at = (self.inputs, self.sim.simulator.event.message)

    def moving(self, seconds=0.05, timeout=20.0):
        """The flight goes on: simulated time advances (the lockstep chain not stalled)."""
        if self.sim.simulator.terminated:
            return
        t0 = self.sim.simulator.t
        assert self.spin(timeout, lambda: self.sim.simulator.t > t0 + seconds), \
            f'the flight stalled at t = {t0:.3f} s after {self.inputs} fuzz inputs'

    def close(self):
        self.ex.shutdown()
        for n in (self.sim, self.cpg, self.ctl, self.fuzzer):
            n.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _key(msg):
    """What tells a message the fuzzer sent from the nodes' outputs: its repr, or for a
    message with thousands of entries its stamp and sizes (a repr of 2 million floats
    costs seconds)."""
    if isinstance(msg, JointState) and max(len(msg.name), len(msg.position),
                                           len(msg.velocity)) > 1000:
        return ('big', msg.header.stamp.sec, msg.header.stamp.nanosec, len(msg.name),
                len(msg.position), len(msg.velocity))
    return repr(msg)


def _short(msg) -> str:
    """The message for a failure report, without the repr of a 16-MB array."""
    if isinstance(msg, JointState) and len(msg.position) > 1000:
        return f'JointState with {len(msg.position)} positions'
    return f'{msg!r:.300}'


def _finite(msg) -> bool:
    if isinstance(msg, JointState):
        return np.all(np.isfinite(msg.position)) and np.all(np.isfinite(msg.velocity))
    if isinstance(msg, CpgParametersMsg):
        return all(math.isfinite(x) for x in (msg.frequency_hz, msg.sigma, msg.period_s,
                                              *msg.amplitudes_rad, *msg.biases_rad,
                                              *msg.phase_offsets_rad))
    if isinstance(msg, Odometry):
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        return all(math.isfinite(x) for x in (p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y,
                                              v.z, w.x, w.y, w.z))
    if isinstance(msg, Imu):
        return all(math.isfinite(x) for x in (
            msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z,
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z))
    if isinstance(msg, CpgState):
        return np.all(np.isfinite(msg.position_rad)) and np.all(np.isfinite(msg.x))
    return True


@pytest.fixture(scope='module', params=['lockstep', 'realtime'])
def flight(request):
    f = Flight(224 if request.param == 'lockstep' else 225, request.param)
    yield f
    FIGURES[request.param] = dict(f.sent, parameters=getattr(f, 'params_set', 0),
                                  ended_at=f.ended_at,
                                  sim_time_s=round(f.sim.simulator.t, 3),
                                  sim=f.sim.counts(), cpg=dict(f.cpg.refusals.counts),
                                  controller=dict(f.ctl.refusals.counts))
    print(f'\nfuzz {request.param}: {FIGURES[request.param]}')
    f.close()


FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck),
                phases=[Phase.explicit, Phase.generate])   # a failure is reported as found


def _edge_test(flight, topic, strategy_of):
    @FUZZ
    @given(st.data())
    def run(data):
        msg = data.draw(strategy_of(flight))
        flight.send(topic, msg)
        flight.settle(lambda: f'after {topic} {_short(msg)}')
    run()
    flight.pending = BATCH
    flight.settle()
    flight.moving()
    _progress(flight, topic)


def _progress(flight, edge):
    print(f'\nfuzz {flight.pacing} {edge}: done; inputs so far {flight.inputs}, sent '
          f'{flight.sent}, parameters {getattr(flight, "params_set", 0)}, simulated '
          f'{flight.sim.simulator.t:.3f} s, ended {flight.ended_at}', flush=True)


def test_fuzz_joint_commands(flight):
    _edge_test(flight, 'joint_commands', lambda f: joint_states(f.now_ns()))


def test_fuzz_cpg_parameters(flight):
    _edge_test(flight, 'cpg_parameters',
               lambda f: cpg_sets(f.now_ns(), f.cpg.network.parameters))


def test_fuzz_odom(flight):
    _edge_test(flight, 'odom', lambda f: odometries(f.now_ns()))


def test_fuzz_clock(flight):
    _edge_test(flight, '/clock', lambda f: clocks(f.now_ns()))


@pytest.mark.parametrize('which', ['sim', 'cpg', 'ctl'])
def test_fuzz_parameters(flight, which):
    node = getattr(flight, which)
    names = sorted(node._parameters)
    types = {n: node.get_parameter(n).type_.value for n in names}

    @FUZZ
    @given(st.data())
    def run(data):
        name = data.draw(st.sampled_from(names))
        value = data.draw(parameter_values(types[name]))
        before = node.get_parameter(name).value
        try:
            result = node.set_parameters([Parameter(name, value=value)])[0]
            ok = result.successful
        except Exception as exc:  # noqa: BLE001 - rclpy refuses a wrong type by raising
            assert type(exc).__module__.startswith('rclpy'), repr(exc)
            ok = False
        flight.params_set = getattr(flight, 'params_set', 0) + 1
        flight.inputs += 1
        flight.pending += 1
        if ok and name != 'use_sim_time':
            node.set_parameters([Parameter(name, value=before)])    # put it back
        elif not ok:
            after = node.get_parameter(name).value
            assert after == before or (isinstance(before, float) and math.isnan(before)
                                       and math.isnan(after)), (name, value, before, after)
        flight.settle(lambda: f'after {which}.{name} = {value!r:.200}')
    run()
    flight.pending = BATCH
    flight.settle()
    flight.moving()
    _progress(flight, f'{which} parameters')
