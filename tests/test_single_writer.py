"""Who may command the wings (issue 21, case 7).

* A second writer on `joint_commands`: the simulator reports it on /diagnostics and, with
  `single_writer` (on by default in lockstep), takes only the first writer's commands;
  once that writer has left the graph, the next one takes over (a restarted CPG).
  In process, ROS_DOMAIN_ID 214.
* Localhost both ways: with config/fastdds_localhost.xml the nodes' sockets listen on
  the loopback interface only, so a peer in a network namespace of the test's own (a veth
  pair), which names this machine's address as its static peer, neither discovers the
  CPG node nor is heard by it. The same peer with Fast DDS's built-in transports does
  both (the control: the peer's setup would reach a node that listened on every
  interface). ROS_DOMAIN_ID 220-221. Skipped, with the reason, where `ip netns` cannot
  be used (it needs root).
"""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from cpg_flight_sim.node import FlightSimNode, ns_to_stamp  # noqa: E402
from cpg_flight_sim.params import JOINT_NAMES  # noqa: E402

import fault_helpers as fh  # noqa: E402

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def command(k: int, value: float) -> JointState:
    m = JointState()
    m.header.stamp = ns_to_stamp(k * 1_000_000)
    m.name = list(JOINT_NAMES)
    m.position = [value] * 6
    m.velocity = [0.0] * 6
    return m


class TwoWriters:
    def __init__(self, single_writer: bool):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=214)
        self.sim = FlightSimNode(context=self.ctx, parameter_overrides=[
            Parameter('single_writer', value=single_writer),
            Parameter('diagnostics_period_s', value=0.1),
            Parameter('required_subscribers', value=['joint_commands=2'])])
        self.a = rclpy.create_node('writer_a', context=self.ctx)
        self.b = rclpy.create_node('writer_b', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        for n in (self.sim, self.a, self.b):
            self.ex.add_node(n)
        self.diags = []
        self.a.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.pub_a = self.a.create_publisher(JointState, 'joint_commands', RELIABLE)
        self.pub_b = self.b.create_publisher(JointState, 'joint_commands', RELIABLE)
        assert self.spin(5.0, lambda: self.pub_a.get_subscription_count() > 0 and
                         self.pub_b.get_subscription_count() > 0)

    def spin(self, seconds, until):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)
            if until():
                return True
        return False

    def status(self):
        st = self.diags[-1].status[0]
        return {kv.key: kv.value for kv in st.values}, st.message

    def close(self):
        self.ex.shutdown()
        for n in (self.sim, self.a, self.b):
            n.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.mark.parametrize('single_writer', [True, False])
def test_a_second_writer_is_reported_and_only_the_first_flies(single_writer):
    w = TwoWriters(single_writer)
    try:
        # writer a: the flight's commands (0.1 rad); writer b interleaved (0.4 rad).
        for k in range(50):
            w.pub_a.publish(command(k, 0.1))
            w.pub_b.publish(command(k, 0.4))
        c = w.sim.counts
        assert w.spin(10.0, lambda: c()['accepted'] + c()['other_writer'] == 100)
        assert w.spin(10.0, lambda: w.sim.simulator.k == 50)
        n = len(w.diags)
        assert w.spin(3.0, lambda: len(w.diags) > n + 1)
        kv, message = w.status()
        assert kv['writers'] == '2' and kv['second_writer'] == 'True'
        assert kv['writer_names'] == '/writer_a, /writer_b'
        assert 'second writer on joint_commands' in message
        if not single_writer:
            assert c()['accepted'] == 100 and c()['other_writer'] == 0     # interleaved
            return
        assert c()['accepted'] == 50 and c()['other_writer'] == 50
        jp, _ = w.sim.simulator.joints()
        # the first writer's commands only (whichever was taken first)
        assert np.allclose(jp[:6], 0.1) or np.allclose(jp[:6], 0.4)
        first = '/writer_a' if np.allclose(jp[:6], 0.1) else '/writer_b'
        # The first writer leaves: the other one takes over (a restarted CPG).
        leaving, staying, other = ((w.a, w.pub_a, w.pub_b) if first == '/writer_a'
                                   else (w.b, w.pub_b, w.pub_a))
        leaving.destroy_publisher(staying)
        assert w.spin(5.0, lambda: other.get_subscription_count() > 0 and
                      w.sim.count_publishers('joint_commands') == 1)
        time.sleep(0.1)
        for k in range(50, 60):
            other.publish(command(k, 0.25))
        assert w.spin(10.0, lambda: w.sim.simulator.k == 60)
        jp, _ = w.sim.simulator.joints()
        assert np.allclose(jp[:6], 0.25)
    finally:
        w.close()


# ------------------------------------------------------------ localhost both ways
NS = 'cpgtest_peer'
HOST_IP, PEER_IP = '10.231.7.1', '10.231.7.2'

PEER = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from sensor_msgs.msg import JointState
    from cpg_interfaces.msg import CpgParameters
    rclpy.init()
    node = rclpy.create_node('netns_peer')
    got = []
    node.create_subscription(JointState, 'joint_commands', got.append, 10)
    pub = node.create_publisher(CpgParameters, 'cpg_parameters', 10)
    end = time.monotonic() + float(sys.argv[1])
    seen = 0
    while time.monotonic() < end:
        m = CpgParameters()
        m.frequency_hz, m.sigma, m.coupling_gain, m.convergence_rate = 5.0, 1.0, 50.0, 10.0
        pub.publish(m)
        rclpy.spin_once(node, timeout_sec=0.05)
        seen = max(seen, pub.get_subscription_count())
    print(json.dumps({'commands_received': len(got), 'matched_readers': seen}), flush=True)
''')


def _netns_usable() -> str:
    if shutil.which('ip') is None:
        return 'no ip command (iproute2)'
    if os.geteuid() != 0:
        return 'ip netns needs root'
    r = subprocess.run(['ip', 'netns', 'add', NS + '_check'], capture_output=True, text=True)
    if r.returncode != 0:
        return f'ip netns add failed: {r.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', NS + '_check'], capture_output=True)
    return ''


@pytest.fixture(scope='module')
def netns():
    why = _netns_usable()
    if why:
        pytest.skip(f'a network namespace cannot be made here: {why}')

    def ip(*args, check=True):
        return subprocess.run(['ip', *args], check=check, capture_output=True, text=True)
    ip('netns', 'del', NS, check=False)
    ip('link', 'del', 'cpgv0', check=False)
    ip('netns', 'add', NS)
    try:
        ip('link', 'add', 'cpgv0', 'type', 'veth', 'peer', 'name', 'cpgv1')
        ip('link', 'set', 'cpgv1', 'netns', NS)
        ip('addr', 'add', f'{HOST_IP}/24', 'dev', 'cpgv0')
        ip('link', 'set', 'cpgv0', 'up')
        ip('netns', 'exec', NS, 'ip', 'addr', 'add', f'{PEER_IP}/24', 'dev', 'cpgv1')
        ip('netns', 'exec', NS, 'ip', 'link', 'set', 'cpgv1', 'up')
        ip('netns', 'exec', NS, 'ip', 'link', 'set', 'lo', 'up')
        yield NS
    finally:
        ip('link', 'del', 'cpgv0', check=False)
        ip('netns', 'del', NS, check=False)


def peer_against_cpg(tmp_path, domain: int, profile: pathlib.Path) -> tuple:
    """The CPG node on this machine with `profile`; the peer in the namespace with
    this machine's veth address as its static peer. Returns (peer's report, the CPG's
    accepted sets)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
    cpg = subprocess.Popen(
        [str(fh.ROOT / 'install/cpg_network/lib/cpg_network/cpg_network_node'), '--ros-args',
         '-p', 'pacing:=clock', '-p', 'diagnostics_period_s:=0.2'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(2.0)
        script = tmp_path / 'peer.py'
        script.write_text(PEER)
        peer_env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_STATIC_PEERS=HOST_IP,
                        ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
        peer_env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)     # built-in transports
        r = subprocess.run(['ip', 'netns', 'exec', NS, sys.executable, str(script), '6'],
                           env=peer_env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr[-2000:]
        report = json.loads(r.stdout.strip().splitlines()[-1])
    finally:
        cpg.send_signal(2)
        out, _ = cpg.communicate(timeout=10)
    return report, out


def test_the_nodes_listen_on_loopback_only(tmp_path, netns):
    builtin = tmp_path / 'builtin.xml'
    builtin.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<profiles xmlns='
                       '"http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"/>\n')
    control, log = peer_against_cpg(tmp_path, 220, builtin)
    print('built-in transports:', control)
    assert control['commands_received'] > 0, \
        'control: the peer did not reach a CPG on the built-in transports; the test setup ' \
        f'does not show anything ({control}; {log[-500:]})'
    ours, log = peer_against_cpg(tmp_path, 221, fh.CONFIG / 'fastdds_localhost.xml')
    print('config/fastdds_localhost.xml:', ours)
    assert ours == {'commands_received': 0, 'matched_readers': 0}, log[-1000:]
