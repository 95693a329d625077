"""Issue 21's cases, one message or parameter at a time, against the three nodes in
process (a fresh rclpy Context per test, ROS_DOMAIN_IDs 204-213, 217): each refused with its
reason counted, the node alive, its outputs finite, a later good input taken as usual.

Case 4 (a chain of commands each within the lead of the one before) is also tested at
the simulator's own tests (src/cpg_flight_sim/test/test_node.py); case 7 (a second writer,
loopback-only discovery) in tests/test_single_writer.py; case 9 (lockstep under load, any
start order) in tests/test_start_order.py and tests/test_lockstep_load.py; case 10 in
tests/test_start_order.py.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from cpg_interfaces.msg import CpgParameters as CpgParametersMsg  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from cpg_controller.node import FlightControllerNode  # noqa: E402
from cpg_flight_sim.node import FlightSimNode, ns_to_stamp  # noqa: E402
from cpg_flight_sim.params import JOINT_NAMES  # noqa: E402
from cpg_network.messages import params_to_msg as cpg_set  # noqa: E402
from cpg_network.node import CpgNetworkNode  # noqa: E402

import fault_helpers as fh  # noqa: E402

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class Stack:
    """One node under test and a probe node in a Context of their own."""

    def __init__(self, domain, node_cls, **overrides):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.node = node_cls(context=self.ctx, parameter_overrides=params)
        self.probe = rclpy.create_node('contract_probe', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.probe)
        self.boxes = {}

    def listen(self, topic, msg_type, qos=RELIABLE):
        box = []
        self.probe.create_subscription(msg_type, topic, box.append, qos)
        return box

    def publisher(self, msg_type, topic, qos=RELIABLE):
        return self.probe.create_publisher(msg_type, topic, qos)

    def spin(self, seconds, until=None):
        """Spin; an exception escaping a node's callback fails the test here."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)
            if until is not None and until():
                return True
        return until is None

    def wait_matched(self, pub):
        assert self.spin(5.0, lambda: pub.get_subscription_count() > 0)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def stack():
    made = []

    def make(domain, node_cls, **overrides):
        s = Stack(domain, node_cls, **overrides)
        made.append(s)
        return s
    yield make
    for s in made:
        s.close()


def finite_commands(cmds) -> bool:
    return all(np.all(np.isfinite(m.position)) and np.all(np.isfinite(m.velocity))
               for m in cmds)


# ------------------------------------------------------------------ case 1
@pytest.mark.parametrize('pacing', ['lockstep', 'clock'])
def test_case1_out_of_range_sets_are_refused_and_a_good_one_recovers(stack, pacing):
    """sigma 1000 / 5, biases 1e6 rad, offsets 1e300, NaN, a pair given both ways: each
    refused whole (the parameter path's ranges), the commands stay finite, and a good set
    afterwards is applied."""
    s = stack(204, CpgNetworkNode, pacing=pacing, wait_for_parameters=True,
              diagnostics_period_s=0.1)
    cmds = s.listen('joint_commands', JointState)
    pub = s.publisher(CpgParametersMsg, 'cpg_parameters')
    s.wait_matched(pub)
    p0 = s.node.network.parameters
    pub.publish(cpg_set(p0, 0, 0.01))
    assert s.spin(5.0, lambda: len(cmds) >= 5)
    bad = []
    for field, value in (('sigma', 1000.0), ('sigma', 5.0), ('frequency_hz', 1e9),
                         ('coupling_gain', -1.0), ('sigma', float('nan'))):
        m = cpg_set(p0, 0, 0.01)
        setattr(m, field, value)
        bad.append(m)
    m = cpg_set(p0, 0, 0.01)
    m.biases_rad = [1e6] * len(m.biases_rad)
    bad.append(m)
    m = cpg_set(p0, 0, 0.01)
    m.phase_offsets_rad = [1e300] * len(m.phase_offsets_rad)
    bad.append(m)
    m = cpg_set(p0, 0, 0.01)
    m.phase_leaders = list(m.phase_leaders) + [m.phase_followers[0]]
    m.phase_followers = list(m.phase_followers) + [m.phase_leaders[0]]
    m.phase_offsets_rad = list(m.phase_offsets_rad) + [0.3]          # both ways, disagreeing
    bad.append(m)
    for m in bad:
        pub.publish(m)
    assert s.spin(5.0, lambda: s.node.refusals.total == len(bad))
    assert s.node.refusals.counts['out_of_range'] == 7
    assert s.node.refusals.counts['bad_names'] == 1
    assert s.node.network.parameters.sigma == p0.sigma
    good = p0.updated(sigma=-1.0)
    pub.publish(cpg_set(good, 10_000_000, 0.01))
    assert s.spin(5.0, lambda: s.node.network.parameters.sigma == -1.0)
    n = len(cmds)
    assert s.spin(5.0, lambda: len(cmds) > n + 5)
    assert finite_commands(cmds)
    assert s.node.stats['core_failures'] == 0


def test_case1_a_failing_core_is_reported_and_recovers(stack):
    """A non-finite CPG state (what sigma 1000 made of it) never reaches joint_commands:
    the node reports the failure, goes on from its last good parameters, and publishes
    finite commands."""
    s = stack(205, CpgNetworkNode, pacing='lockstep', wait_for_parameters=True)
    cmds = s.listen('joint_commands', JointState)
    diags = s.listen('/diagnostics', DiagnosticArray)
    pub = s.publisher(CpgParametersMsg, 'cpg_parameters')
    s.wait_matched(pub)
    p0 = s.node.network.parameters
    pub.publish(cpg_set(p0, 0, 0.01))
    assert s.spin(5.0, lambda: len(cmds) >= 10)
    s.node.network._x[:] = np.inf                                  # the core diverged
    pub.publish(cpg_set(p0, 10_000_000, 0.01))
    assert s.spin(5.0, lambda: len(cmds) >= 20)
    assert s.node.stats['core_failures'] >= 1
    assert finite_commands(cmds)
    pub.publish(cpg_set(p0, 20_000_000, 0.01))
    assert s.spin(5.0, lambda: len(cmds) >= 30)
    assert finite_commands(cmds)
    assert s.spin(3.0, lambda: any('core failures' in st.message for m in diags
                                   for st in m.status))


# ------------------------------------------------------------------ case 2
@pytest.mark.parametrize('node_cls', [CpgNetworkNode, FlightControllerNode])
def test_case2_negative_clock_is_ignored_and_counted(stack, node_cls):
    s = stack(206, node_cls, use_sim_time=True)
    pub = s.publisher(ClockMsg, '/clock', BEST_EFFORT)
    s.wait_matched(pub)
    good = ClockMsg()
    good.clock.sec = 2
    pub.publish(good)
    assert s.spin(3.0, lambda: s.node.get_clock().now().nanoseconds == 2_000_000_000)
    neg = ClockMsg()
    neg.clock.sec = -5
    pub.publish(neg)
    assert s.spin(3.0, lambda: s.node.refusals.counts['clock_negative'] == 1)
    assert s.node.get_clock().now().nanoseconds == 2_000_000_000
    good.clock.sec = 3
    pub.publish(good)
    assert s.spin(3.0, lambda: s.node.get_clock().now().nanoseconds == 3_000_000_000)


# ------------------------------------------------------------------ case 3
def test_case3_set_times_are_bounded_by_the_cpgs_own_time(stack):
    """period_s 1e6 and a set stamped 1000 s ahead are refused; the lockstep CPG stays at
    its time and takes the next good set."""
    s = stack(207, CpgNetworkNode, pacing='lockstep', wait_for_parameters=True)
    cmds = s.listen('joint_commands', JointState)
    pub = s.publisher(CpgParametersMsg, 'cpg_parameters')
    s.wait_matched(pub)
    p0 = s.node.network.parameters
    pub.publish(cpg_set(p0, 0, 0.01))
    assert s.spin(5.0, lambda: len(cmds) == 10)
    pub.publish(cpg_set(p0, 10_000_000, 1e6))
    pub.publish(cpg_set(p0, 1000 * 10**9, 0.01))
    assert s.spin(5.0, lambda: s.node.refusals.total == 2)
    assert s.node.refusals.counts['out_of_range'] == 1
    assert s.node.refusals.counts['stamp_ahead'] == 1
    assert s.node._t_ns == 10_000_000 and len(cmds) == 10
    pub.publish(cpg_set(p0, 10_000_000, 0.01))
    assert s.spin(5.0, lambda: len(cmds) == 20)
    pub.publish(cpg_set(p0, 5_000_000, 0.01))                      # before the newest
    assert s.spin(5.0, lambda: s.node.refusals.counts['stamp_backwards'] == 1)


def odometry(t_s, v=(5.0, 0.0, 0.0)) -> Odometry:
    m = Odometry()
    m.header.stamp = ns_to_stamp(round(t_s * 1e9))
    m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
    m.pose.pose.position.z = 30.0
    m.pose.pose.orientation.z = math.sin(math.pi / 4)      # heading north (ENU yaw 90 deg)
    m.pose.pose.orientation.w = math.cos(math.pi / 4)
    m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z = v
    return m


def finite_sets(sets) -> bool:
    return all(all(math.isfinite(x) for x in (m.frequency_hz, m.sigma, *m.amplitudes_rad,
                                             *m.biases_rad, *m.phase_offsets_rad))
               for m in sets)


def controller(stack, domain):
    s = stack(domain, FlightControllerNode, scenario_file=str(fh.SCENARIO))
    sets = s.listen('cpg_parameters', CpgParametersMsg)
    pub = s.publisher(Odometry, 'odom')
    s.wait_matched(pub)
    return s, sets, pub


def test_case3_odometry_far_ahead_is_ignored_and_the_controller_goes_on(stack):
    s, sets, pub = controller(stack, 208)
    for k in range(3):
        pub.publish(odometry(0.01 * k))
    assert s.spin(5.0, lambda: len(sets) == 3)
    pub.publish(odometry(1e6))
    assert s.spin(5.0, lambda: s.node.refusals.counts['stamp_ahead'] == 1)
    pub.publish(odometry(0.03))
    assert s.spin(5.0, lambda: len(sets) == 4)
    assert fh.stamp_s(sets[-1].header.stamp) == pytest.approx(0.03)


# ------------------------------------------------------------------ case 5
def test_case5_a_setting_a_later_event_would_break_is_refused_now(stack):
    """frequency_max_hz 5 before the scenario's 9.09-Hz event at 1.5 s: refused with the
    event named; the controller still answers."""
    s, sets, pub = controller(stack, 209)
    for k in range(3):
        pub.publish(odometry(0.01 * k))
    assert s.spin(5.0, lambda: len(sets) == 3)
    r = s.node.set_parameters([Parameter('frequency_max_hz', value=5.0)])[0]
    assert not r.successful
    assert 't = 1.5 s' in r.reason and 'frequency_hz' in r.reason, r.reason
    assert s.node.get_parameter('frequency_max_hz').value != 5.0
    r = s.node.set_parameters([Parameter('frequency_max_hz', value=30.0)])[0]
    assert r.successful, r.reason
    pub.publish(odometry(0.03))
    assert s.spin(5.0, lambda: len(sets) == 4)


def test_case5_model_rebuilds_and_lockstep_decimation_are_read_only_while_flying(stack):
    s = stack(210, FlightSimNode, pacing='lockstep')
    pub = s.publisher(JointState, 'joint_commands')
    s.wait_matched(pub)
    r = s.node.set_parameters([Parameter('noise_seed', value=3)])[0]
    assert r.successful, r.reason                               # not flying yet: applied
    for k in range(20):
        m = JointState()
        m.header.stamp = ns_to_stamp(k * 1_000_000)
        m.name = list(JOINT_NAMES)
        m.position = [0.0] * 6
        m.velocity = [0.0] * 6
        pub.publish(m)
    assert s.spin(5.0, lambda: s.node.simulator.k >= 19)
    for name, value in (('step_s', 0.002), ('initial_euler_deg', [0.0, 5.0, 0.0]),
                        ('noise_seed', 4)):
        r = s.node.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and 'read-only while flying' in r.reason, r.reason
    assert s.node.simulator.k >= 19                             # not reset to t = 0
    c = stack(211, CpgNetworkNode, pacing='lockstep', wait_for_parameters=True)
    r = c.node.set_parameters([Parameter('publish_decimation', value=2)])[0]
    assert not r.successful and 'lockstep' in r.reason


# ------------------------------------------------------------------ case 6
def test_case6_huge_velocities_are_refused_and_later_outputs_finite(stack):
    s, sets, pub = controller(stack, 212)
    for k in range(3):
        pub.publish(odometry(0.01 * k))
    assert s.spin(5.0, lambda: len(sets) == 3)
    pub.publish(odometry(0.03, v=(1.7e308, -1.7e308, 1.7e308)))
    assert s.spin(5.0, lambda: s.node.refusals.counts['out_of_range'] == 1)
    for k in range(3, 40):
        pub.publish(odometry(0.01 * k))
    assert s.spin(5.0, lambda: len(sets) == 40)
    assert finite_sets(sets)


# ------------------------------------------------------------------ case 8
def test_case8_oversized_messages_are_refused_before_work_and_reports_are_periodic(stack):
    """A 15 MB joint command and a 1 MB frame id: refused by size (the serialized length,
    before deserializing); 2000 refusals give /diagnostics at its period, not one each."""
    s = stack(213, FlightSimNode, pacing='lockstep', diagnostics_period_s=0.5)
    diags = s.listen('/diagnostics', DiagnosticArray)
    pub = s.publisher(JointState, 'joint_commands')
    s.wait_matched(pub)
    big = JointState()
    big.name = list(JOINT_NAMES)
    big.position = [0.0] * (15 * 2 ** 20 // 8)
    t0 = time.monotonic()
    pub.publish(big)
    assert s.spin(20.0, lambda: s.node.counts()['oversized'] == 1)
    print(f'15 MB command refused {time.monotonic() - t0:.3f} s after it was published')
    frame = JointState()
    frame.header.frame_id = 'x' * 2 ** 20
    frame.name = list(JOINT_NAMES)
    frame.position = [0.0] * 6
    pub.publish(frame)
    assert s.spin(10.0, lambda: s.node.counts()['oversized'] == 2)
    n0, t0 = len(diags), time.monotonic()
    bad = JointState()
    bad.name = ['nope']
    bad.position = [0.0]
    for _ in range(2000):
        pub.publish(bad)
    assert s.spin(20.0, lambda: s.node.counts()['unknown_name'] == 2000)
    elapsed = time.monotonic() - t0
    assert len(diags) - n0 <= elapsed / 0.5 + 2
    st = diags[-1].status[0] if diags else None
    assert s.spin(2.0, lambda: diags and 'unknown_name 2000' in diags[-1].status[0].message)
    print(f'2000 refusals in {elapsed:.2f} s: {len(diags) - n0} /diagnostics messages; '
          f'last: {st.message if st else ""}')


def test_a_parameter_whose_check_would_raise_is_refused_with_the_reason(stack):
    """A denormal publish rate would make the simulator's check divide by zero inside the
    SetParameters service: it is refused with the reason."""
    s = stack(217, FlightSimNode, pacing='lockstep')
    for name, value in (('odom_rate_hz', 5e-324), ('wrench_rate_hz', 1e-310)):
        r = s.node.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and r.reason, (name, r.reason)
        assert s.node.get_parameter(name).value == 100.0
