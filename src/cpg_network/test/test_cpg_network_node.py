"""cpg_network_node in-process: a fresh rclpy Context per test (ROS_DOMAIN_ID set below)."""
import math
import os
import pathlib
import time

import numpy as np
import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
DOMAIN_ID = 117

import rclpy  # noqa: E402
from cpg_interfaces.msg import CpgParameters as CpgParametersMsg  # noqa: E402
from cpg_interfaces.msg import CpgState  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from cpg_network.graph import JOINTS_ONE_SEGMENT  # noqa: E402
from cpg_network.network import REST_RADIUS_FRACTION  # noqa: E402
from cpg_network.messages import params_to_msg as message_from  # noqa: E402
from cpg_network.node import CpgNetworkNode  # noqa: E402

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Harness:
    def __init__(self, overrides=()):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN_ID)
        self.node = CpgNetworkNode(context=self.ctx, parameter_overrides=list(overrides))
        self.probe = rclpy.create_node('probe', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.probe)
        self.cmds, self.states, self.diags = [], [], []
        self.probe.create_subscription(JointState, 'joint_commands', self.cmds.append, RELIABLE)
        self.probe.create_subscription(CpgState, 'cpg_state', self.states.append, RELIABLE)
        self.probe.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.pub = self.probe.create_publisher(CpgParametersMsg, 'cpg_parameters', RELIABLE)

    def spin(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)
            if until is not None and until():
                return True
        return False

    def wait_matched(self):
        assert self.spin(3.0, lambda: self.pub.get_subscription_count() > 0)

    def close(self):
        self.ex.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def harness_factory():
    made = []

    def make(**overrides):
        h = Harness([Parameter(k, value=v) for k, v in overrides.items()])
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_declares_every_tunable_with_description_and_range(harness_factory):
    h = harness_factory()
    node = h.node
    names = ['frequency_hz', 'sigma', 'split_cycle_delta_rad_s', 'coupling_gain',
             'convergence_rate', 'synchronized_ramp_s', 'step_size_s', 'publish_decimation',
             'input_timeout_s',
             'amplitude_deg.right_flap', 'bias_deg.left_lead_lag',
             'phase_offset_deg.right_pitch.right_flap', 'phase_offset_deg.left_flap.right_flap']
    for n in names:
        d = node.describe_parameter(n)
        assert d.description, n
        assert d.floating_point_range or d.integer_range, n
    for n in ('pacing', 'wait_for_parameters', 'network_file', 'graph', 'seed'):
        assert node.describe_parameter(n).description
    assert node.get_parameter('bias_deg.right_lead_lag').value == pytest.approx(-5.0)
    assert node.get_parameter('amplitude_deg.right_flap').value == pytest.approx(50.0)


def test_publishes_joint_commands_with_the_six_names(harness_factory):
    h = harness_factory()
    assert h.spin(3.0, lambda: len(h.cmds) >= 100 and len(h.states) >= 3)
    m = h.cmds[-1]
    assert list(m.name) == list(JOINTS_ONE_SEGMENT)
    assert len(m.position) == len(m.velocity) == 6
    stamps = np.array([stamp_ns(c) for c in h.cmds])
    assert np.all(np.diff(stamps) == 1_000_000)        # one per 1 ms step, in order
    s = h.states[-1]
    assert list(s.joint_names) == list(JOINTS_ONE_SEGMENT)
    assert len(s.sync_errors_rad) == len(s.edge_leaders) == len(s.edge_offsets_rad) == 10


def test_valid_set_parameters_takes_effect(harness_factory):
    h = harness_factory()
    before = h.node.network.outputs()[0]
    res = h.node.set_parameters([Parameter('frequency_hz', value=6.0),
                                 Parameter('bias_deg.right_pitch', value=8.0),
                                 Parameter('phase_offset_deg.right_pitch.right_flap', value=70.0)])
    assert all(r.successful for r in res)
    p = h.node.network.parameters
    assert p.frequency_hz == 6.0
    assert p.biases_rad['right_pitch'] == pytest.approx(math.radians(8.0))
    assert p.phase_offsets_rad[('right_pitch', 'right_flap')] == pytest.approx(math.radians(70))
    assert np.allclose(h.node.network.outputs()[0], before, atol=1e-12)   # continuous


@pytest.mark.parametrize('name, value, reason', [
    ('split_cycle_delta_rad_s', 40.0, 'omega / 2'),
    ('frequency_hz', 0.0, ''),                 # outside the declared range
    ('amplitude_deg.right_flap', -3.0, ''),
    ('coupling_gain', -1.0, ''),
    ('convergence_rate', float('nan'), 'convergence_rate'),
    ('bias_deg.right_flap', float('inf'), ''),
    ('coupling_gain', 900.0, 'too stiff'),
])
def test_invalid_set_parameters_refused_with_reason_and_change_nothing(harness_factory, name,
                                                                      value, reason):
    h = harness_factory()
    p0 = h.node.network.parameters
    v0 = h.node.get_parameter(name).value
    res = h.node.set_parameters([Parameter(name, value=value)])
    assert not res[0].successful
    assert res[0].reason and reason in res[0].reason
    assert h.node.network.parameters is p0
    assert h.node.get_parameter(name).value == v0


def test_one_bad_value_refuses_the_whole_set(harness_factory):
    h = harness_factory()
    p0 = h.node.network.parameters
    res = h.node.set_parameters_atomically([Parameter('frequency_hz', value=5.0),
                                            Parameter('split_cycle_delta_rad_s', value=20.0)])
    assert not res.successful and 'omega / 2' in res.reason
    assert h.node.network.parameters is p0
    assert h.node.get_parameter('frequency_hz').value == 9.0


def bad_messages(p):
    m1 = message_from(p)
    m1.frequency_hz = float('nan')
    m2 = message_from(p)
    m2.amplitudes_rad = m2.amplitudes_rad[:3]
    m3 = message_from(p)
    m3.joint_names = ['tail'] + list(m3.joint_names[1:])
    m4 = message_from(p)
    m4.phase_offsets_rad = [float('inf')] * len(m4.phase_offsets_rad)
    m5 = message_from(p)
    m5.convergence_rate = -1.0
    m6 = message_from(p)
    m6.phase_leaders = ['right_pitch']
    m6.phase_followers = ['left_pitch']
    m6.phase_offsets_rad = [0.3]
    m7 = message_from(p)
    m7.amplitudes_rad = [0.0] * 6
    m8 = message_from(p)
    m8.period_s = float('nan')
    m9 = message_from(p)
    m9.frequency_hz = 1e4                   # 0.1 steps per cycle at h = 1 ms
    return [m1, m2, m3, m4, m5, m6, m7, m8, m9]


def test_bad_topic_input_is_refused_counted_and_node_keeps_running(harness_factory):
    h = harness_factory()
    h.wait_matched()
    p0 = h.node.network.parameters
    msgs = bad_messages(p0)
    for m in msgs:
        h.pub.publish(m)
    assert h.spin(3.0, lambda: h.node.stats['rejected_cpg_parameters'] == len(msgs))
    assert h.node.network.parameters is p0
    # Counted on /diagnostics with the reason.
    assert h.spin(3.0, lambda: any(
        kv.key == 'rejected_cpg_parameters' and kv.value == str(len(msgs))
        for d in h.diags for s in d.status for kv in s.values))
    last = [s for d in h.diags for s in d.status][-1]
    assert last.level == last.WARN and 'refused' in last.message
    # Still running, and a valid set is accepted.
    n = len(h.cmds)
    good = message_from(p0.updated(frequency_hz=7.0))
    h.pub.publish(good)
    assert h.spin(3.0, lambda: h.node.network.parameters.frequency_hz == 7.0)
    assert h.spin(2.0, lambda: len(h.cmds) > n + 50)


def test_lockstep_publishes_up_to_the_promised_horizon_then_waits(harness_factory):
    h = harness_factory(pacing='lockstep', wait_for_parameters=True, input_timeout_s=0.3)
    h.wait_matched()
    assert not h.spin(0.3, lambda: len(h.cmds) > 0)         # nothing before the first set
    p0 = h.node.network.parameters
    t0 = 2_000_000_000                                       # the controller's t_c = 2 s
    h.pub.publish(message_from(p0, t0, 0.01))
    assert h.spin(2.0, lambda: len(h.cmds) >= 10)
    h.spin(0.1)
    stamps = [stamp_ns(c) for c in h.cmds]
    assert stamps == [t0 + k * 1_000_000 for k in range(10)]  # stamped t_c .. < t_c + T_c
    # The next set, stamped t_c + T_c, applies from that time on.
    p1 = p0.updated(frequency_hz=6.0)
    h.pub.publish(message_from(p1, t0 + 10_000_000, 0.01))
    assert h.spin(2.0, lambda: len(h.cmds) >= 20)
    h.spin(0.1)
    assert len(h.cmds) == 20
    assert stamp_ns(h.cmds[-1]) == t0 + 19_000_000
    assert h.node.network.parameters.frequency_hz == 6.0
    # No further set: after input_timeout_s the wait is reported naming the topic.
    assert h.spin(3.0, lambda: h.node.stats['timeouts'] == 1)
    h.spin(0.2)
    msgs = [s.message for d in h.diags for s in d.status]
    assert any('cpg_parameters' in m and 'waited' in m for m in msgs)
    assert h.node.stats['waits'] >= 2
    # ... and the CPG goes on with its last parameters, its time continuing.
    n = len(h.cmds)
    assert h.spin(2.0, lambda: len(h.cmds) > n + 50)
    stamps = np.array([stamp_ns(c) for c in h.cmds])
    assert np.all(np.diff(stamps) == 1_000_000)
    assert h.node.network.parameters.frequency_hz == 6.0


def test_lockstep_applies_a_set_at_its_stamp(harness_factory):
    """A set stamped ahead of the CPG's time is applied when the CPG reaches it."""
    h = harness_factory(pacing='lockstep', wait_for_parameters=True, input_timeout_s=5.0)
    h.wait_matched()
    p0 = h.node.network.parameters
    h.pub.publish(message_from(p0, 0, 0.02))
    h.pub.publish(message_from(p0.updated(sigma=-1.0), 5_000_000, 0.0))
    assert h.spin(2.0, lambda: len(h.cmds) >= 20)
    h.spin(0.1)
    assert len(h.cmds) == 20
    assert h.node.network.parameters.sigma == -1.0


def test_lockstep_trajectory_sends_each_period_as_one_message(harness_factory):
    """lockstep_trajectory: one JointTrajectory per promised period, stamped at its start,
    with the points of every CPG step and the period's end (time_from_start i h), equal
    to the core's `run` of the same parameters; no JointState goes out."""
    from cpg_network.network import CpgNetwork
    h = harness_factory(pacing='lockstep', wait_for_parameters=True, input_timeout_s=5.0,
                        lockstep_trajectory=True, seed=-1)
    trajs = []
    h.probe.create_subscription(JointTrajectory, 'joint_trajectory', trajs.append, RELIABLE)
    h.wait_matched()
    p0 = h.node.network.parameters
    ref = CpgNetwork(h.node.graph, p0)
    for k in range(3):
        p = p0.updated(frequency_hz=9.0 + k)
        h.pub.publish(message_from(p, k * 10_000_000, 0.01))
        assert h.spin(2.0, lambda: len(trajs) > k)
        ref.set_parameters(p)
        pos, vel = ref.run(10, 0.001)
        m = trajs[k]
        assert stamp_ns(m) == k * 10_000_000 and list(m.joint_names) == list(JOINTS_ONE_SEGMENT)
        assert [pt.time_from_start.nanosec for pt in m.points] == [i * 1_000_000 for i in range(11)]
        np.testing.assert_array_equal([pt.positions for pt in m.points], pos)
        np.testing.assert_array_equal([pt.velocities for pt in m.points], vel)
    h.spin(0.1)
    assert len(trajs) == 3 and h.cmds == []


def test_synchronized_ramp_through_the_topic(harness_factory):
    """A set with synchronized_ramp_s moves the offsets in force (cpg_state's
    edge_offsets_rad) to the commanded ones over T, the errors staying at round-off
    (from the synchronized start, seed -1)."""
    h = harness_factory(pacing='lockstep', wait_for_parameters=True, input_timeout_s=5.0,
                        seed=-1)
    h.wait_matched()
    p0 = h.node.network.parameters.updated(synchronized_ramp_s=0.02)
    h.pub.publish(message_from(p0, 0, 0.1))
    key = ('right_lead_lag', 'right_flap')
    target = p0.phase_offsets_rad[key] + 0.4
    h.pub.publish(message_from(p0.updated(phase_offsets_rad={key: target}), 100_000_000, 0.1))
    assert h.spin(5.0, lambda: len(h.cmds) >= 200 and len(h.states) >= 20)
    assert h.node.network.parameters.synchronized_ramp_s == 0.02
    edge = h.node.graph.edge_index(*key)
    t = np.array([stamp_ns(m) for m in h.states]) * 1e-9
    offs = np.array([m.edge_offsets_rad[edge] for m in h.states])
    assert offs[t < 0.1] == pytest.approx(p0.phase_offsets_rad[key])
    mid = (t > 0.1) & (t < 0.12)
    assert np.all((offs[mid] > p0.phase_offsets_rad[key]) & (offs[mid] < target))
    assert offs[t >= 0.12] == pytest.approx(target)
    assert max(np.abs(m.sync_errors_rad).max() for m in h.states) < 1e-12


def test_lockstep_long_promise_does_not_block_the_node(harness_factory):
    """A set promising the longest period (1 s, 1000 steps) is run in chunks; the node keeps
    answering its inputs."""
    h = harness_factory(pacing='lockstep', wait_for_parameters=True)
    h.wait_matched()
    p0 = h.node.network.parameters
    h.pub.publish(message_from(p0, 0, 1.0))
    assert h.spin(3.0, lambda: len(h.cmds) > 10)
    bad = message_from(p0)
    bad.sigma = float('nan')
    h.pub.publish(bad)
    assert h.spin(3.0, lambda: h.node.stats['rejected_cpg_parameters'] == 1)
    res = h.node.set_parameters([Parameter('frequency_hz', value=5.0)])
    assert res[0].successful


def received(h, since=0):
    """Stamps (relative to the first, exact in ns), positions, velocities."""
    ns = np.array([stamp_ns(m) for m in h.cmds[since:]], dtype=np.int64)
    t = (ns - ns[0]) * 1e-9
    pos = np.array([m.position for m in h.cmds[since:]])
    vel = np.array([m.velocity for m in h.cmds[since:]])
    return t, pos, vel


def spin_cpg_time(h, seconds):
    """Spin until commands covering `seconds` more of the CPG's time have arrived."""
    target = h.node._t_ns + int(seconds * 1e9)
    assert h.spin(3 * seconds + 5, lambda: h.cmds and stamp_ns(h.cmds[-1]) >= target)


def test_sigma_switch_and_split_cycle_through_set_parameters(harness_factory):
    h = harness_factory(seed=-1, clock_timer_period_s=0.005)
    assert h.spin(3.0, lambda: len(h.cmds) > 10)
    bias = np.radians([0, 0, -5, 0, 0, -5])
    # Gliding: every joint comes to rest at its bias.
    assert h.node.set_parameters([Parameter('sigma', value=-1.0)])[0].successful
    n0 = len(h.cmds)
    spin_cpg_time(h, 2.5)
    t, pos, vel = received(h, n0)
    floor = REST_RADIUS_FRACTION * np.radians([50, 30, 15, 50, 30, 15])
    assert np.all(np.abs(pos[-1] - bias) <= floor * 1.001)
    assert np.all(np.abs(vel[-1]) <= 2 * np.pi * 9.0 * floor * 1.01)
    # Flapping again: amplitude back, with no jump anywhere in the commands.
    assert h.node.set_parameters([Parameter('sigma', value=1.0)])[0].successful
    spin_cpg_time(h, 3.0)
    t, pos, vel = received(h, n0)
    steps = np.diff(t) / 1e-3                  # on the 1 ms grid (a lost sample is allowed)
    assert np.all(np.abs(steps - np.round(steps)) < 1e-6) and np.all(np.round(steps) >= 1)
    dt = np.diff(t)[:, None]
    assert np.all(np.abs(np.diff(pos, axis=0)) <= 2 * np.abs(vel).max(axis=0) * dt + 1e-9)
    last = pos[t > t[-1] - 0.5]
    assert np.ptp(last[:, 0]) / 2 == pytest.approx(math.radians(50), rel=0.01)
    # Split-cycle, Eq. (3): period 2 pi / omega from the commands' mid-stroke crossings.
    omega = 2 * math.pi * 9.0
    assert h.node.set_parameters([Parameter('split_cycle_delta_rad_s',
                                            value=0.2 * omega)])[0].successful
    n1 = len(h.cmds)
    spin_cpg_time(h, 2.0)
    t, pos, _ = received(h, n1)
    y = pos[t > t[0] + 0.5, 0]
    tt = t[t > t[0] + 0.5]
    k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = tt[k] - y[k] * (tt[k + 1] - tt[k]) / (y[k + 1] - y[k])
    # Per beat, and the median: on a loaded machine the clock-paced node can fall behind
    # and skip steps (its time jumps to the clock, `skipped_steps`), which distorts the
    # beats around the jump in stamp time; twice in CI the mean over all beats came out
    # 0.2-0.3 % off (both signs), while this alone passed.
    periods = np.diff(tc)
    assert len(periods) >= 10
    assert np.median(periods) == pytest.approx(2 * math.pi / omega, rel=1e-5)


def test_split_cycle_too_fast_for_the_step_is_refused(harness_factory):
    h = harness_factory()
    res = h.node.set_parameters_atomically([Parameter('frequency_hz', value=40.0),
                                            Parameter('split_cycle_delta_rad_s', value=100.0)])
    assert not res.successful and 'steps per cycle' in res.reason


def test_two_segment_graph_and_network_file(harness_factory):
    h = harness_factory(graph='two_segment_wing')
    assert h.spin(3.0, lambda: len(h.cmds) > 5)
    assert list(h.cmds[-1].name) == list(JOINTS_ONE_SEGMENT) + ['right_wing_fold',
                                                               'left_wing_fold']
    assert h.node.get_parameter('amplitude_deg.left_wing_fold').value == pytest.approx(30.0)
    root = pathlib.Path(__file__).resolve().parents[3]
    h2 = harness_factory(network_file=str(root / 'config' / 'cpg_network_split_pattern.yaml'))
    pats = h2.node.network.patterns
    assert pats[0].first_half_fraction == pytest.approx(0.5625)
    assert pats[1].identity


def test_bad_network_file_fails_at_start_with_a_reason(tmp_path):
    bad = tmp_path / 'net.yaml'
    bad.write_text('graph:\n  joints: [a, b]\n  edges: [{i: a, j: b, delta_deg: 90, '
                   'bidirectional: false}]\n')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    try:
        with pytest.raises(ValueError, match="not balanced at node 'a'"):
            CpgNetworkNode(context=ctx, parameter_overrides=[
                Parameter('network_file', value=str(bad))])
    finally:
        rclpy.try_shutdown(context=ctx)
