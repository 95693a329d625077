"""The installed `cpg_network_node` started as a user would, read through its topics and
parameter services (own ROS_DOMAIN_ID, localhost discovery)."""
import math
import os
import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from cpg_network_testing import fundamental, wrap
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from cpg_interfaces.msg import CpgState
from cpg_network.graph import JOINTS_ONE_SEGMENT, configuration_a

ROOT = pathlib.Path(__file__).resolve().parents[3]
EXE = ROOT / 'install' / 'cpg_network' / 'lib' / 'cpg_network' / 'cpg_network_node'
PARAMS = ROOT / 'config' / 'cpg_network.yaml'
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

pytestmark = pytest.mark.skipif(not EXE.exists(), reason='workspace not built (make build)')


class Process:
    def __init__(self, domain, *ros_args):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        self.proc = subprocess.Popen([str(EXE), '--ros-args', *ros_args], env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.probe = rclpy.create_node('probe', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.probe)
        self.cmds, self.states = [], []
        self.probe.create_subscription(JointState, 'joint_commands', self.cmds.append, RELIABLE)
        self.probe.create_subscription(CpgState, 'cpg_state', self.states.append,
                                       QoSProfile(depth=100))

    def spin(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)
            if until is not None and until():
                return True
        return False

    def wait_future(self, fut, timeout=5.0):
        self.spin(timeout, fut.done)
        assert fut.done(), 'service call timed out'
        return fut.result()

    def close(self):
        self.ex.shutdown()
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        return self.proc.returncode, out


def series(cmds, t_from):
    """Times relative to the first command's stamp (exact integer ns), positions."""
    ns = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in cmds],
                  dtype=np.int64)
    t = (ns - ns[0]) * 1e-9
    pos = np.array([m.position for m in cmds])
    sel = t >= t_from
    return t[sel], pos[sel]


def test_installed_node_locks_and_obeys_set_parameters():
    proc = Process(123, '--params-file', str(PARAMS), '-p', 'pacing:=clock',
                   '-p', 'wait_for_parameters:=false')
    try:
        assert proc.spin(10.0, lambda: len(proc.cmds) > 0), 'no joint_commands'
        assert list(proc.cmds[0].name) == list(JOINTS_ONE_SEGMENT)
        proc.spin(5.0)
        t, pos = series(proc.cmds, 3.0)                 # a few seconds after start
        assert t[-1] - t[0] > 1.5
        g = configuration_a()
        omega = 2 * math.pi * 9.0
        rho = {'flap': 50.0, 'pitch': 30.0, 'lead_lag': 15.0}
        phase = {}
        for n, j in enumerate(JOINTS_ONE_SEGMENT):
            kind = j.split('_', 1)[1]
            mean, amp, ph = fundamental(t, pos[:, n], omega)
            assert math.degrees(amp) == pytest.approx(rho[kind], rel=0.01), j
            bias = -5.0 if kind == 'lead_lag' else 0.0
            assert abs(math.degrees(mean) - bias) < 0.01 * rho[kind], j
            y = pos[:, n] - mean
            k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
            tc = t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])
            assert (len(tc) - 1) / (tc[-1] - tc[0]) == pytest.approx(9.0, rel=0.01), j
            phase[j] = ph
        for (i, j), d in g.default_offsets().items():
            assert abs(math.degrees(wrap(phase[i] - phase[j] - d))) < 1.0, (i, j)

        client = AsyncParameterClient(proc.probe, 'cpg_network')
        assert client.wait_for_services(timeout_sec=5.0)
        res = proc.wait_future(client.set_parameters([
            Parameter('split_cycle_delta_rad_s', value=40.0)]))
        assert not res.results[0].successful and 'omega / 2' in res.results[0].reason
        res = proc.wait_future(client.set_parameters([Parameter('frequency_hz', value=7.0)]))
        assert res.results[0].successful
        got = proc.wait_future(client.get_parameters(['frequency_hz', 'split_cycle_delta_rad_s']))
        assert [v.double_value for v in got.values] == [7.0, 0.0]
        n0 = len(proc.cmds)
        proc.spin(2.5)
        t, pos = series(proc.cmds[n0:], 1.0)
        _, amp, _ = fundamental(t, pos[:, 0], 2 * math.pi * 7.0)
        assert math.degrees(amp) == pytest.approx(50.0, rel=0.01)   # now at 7 Hz
        assert proc.states and proc.states[-1].frequency_hz == 7.0
    finally:
        rc, out = proc.close()
    assert rc == 0, out


def test_installed_node_follows_sim_time():
    proc = Process(124, '-p', 'use_sim_time:=true', '-p', 'seed:=-1')
    clock_pub = proc.probe.create_publisher(Clock, '/clock', QoSProfile(depth=1))
    try:
        assert proc.spin(5.0, lambda: clock_pub.get_subscription_count() > 0)
        assert not proc.spin(0.3, lambda: len(proc.cmds) > 0)   # no /clock yet: no output
        t_sim = 100.0
        for _ in range(100):
            t_sim += 0.01
            sec = int(t_sim)
            clock_pub.publish(Clock(clock=rclpy.time.Time(
                seconds=sec, nanoseconds=int(round((t_sim - sec) * 1e9))).to_msg()))
            proc.spin(0.01)
        proc.spin(0.3)
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                           for m in proc.cmds])
        assert len(stamps) > 500
        assert stamps[0] >= 100.0 and stamps[-1] <= t_sim + 1e-6
        assert np.allclose(np.diff(stamps), 1e-3, atol=1e-7)
    finally:
        rc, out = proc.close()
    assert rc == 0, out
