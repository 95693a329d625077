"""The installed flight_sim_node as its own process: topics, reset service, clean SIGINT."""

import math
import os
from pathlib import Path
import signal
import subprocess
import time

import numpy as np
import pytest

DOMAIN_ID = 167
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from cpg_flight_sim.node import ns_to_stamp  # noqa: E402
from cpg_flight_sim.params import JOINT_NAMES  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
EXE = ROOT / 'install' / 'cpg_flight_sim' / 'lib' / 'cpg_flight_sim' / 'flight_sim_node'
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.mark.skipif(not EXE.exists(), reason='workspace not built (make build)')
def test_installed_node_runs_lockstep_and_resets():
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    proc = subprocess.Popen([str(EXE), '--ros-args', '--params-file',
                             str(ROOT / 'config' / 'flight_sim.yaml')], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    probe = rclpy.create_node('process_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    odom = []
    probe.create_subscription(Odometry, 'odom', odom.append, RELIABLE)
    pub = probe.create_publisher(JointState, 'joint_commands', RELIABLE)

    def spin(seconds, until):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
            if until():
                return True
        return False
    try:
        assert spin(20.0, lambda: pub.get_subscription_count() > 0 and odom), \
            'no odom from the installed node'
        assert odom[0].header.stamp.sec == 0 and odom[0].header.stamp.nanosec == 0
        assert odom[0].pose.pose.position.z == pytest.approx(50.0)   # ENU: 50 m up
        msg = JointState()
        msg.name = list(JOINT_NAMES)
        for k in range(100):
            w = 2 * math.pi * 10.0
            a = math.radians(50.0)
            msg.header.stamp = ns_to_stamp(k * 1_000_000)
            msg.position = [a * math.sin(w * k * 1e-3), 0.0, 0.0] * 2
            msg.velocity = [a * w * math.cos(w * k * 1e-3), 0.0, 0.0] * 2
            pub.publish(msg)
        assert spin(10.0, lambda: any(m.header.stamp.nanosec == 100_000_000 for m in odom))
        last = [m for m in odom if m.header.stamp.nanosec == 100_000_000][-1]
        assert np.isfinite(last.pose.pose.position.x) and last.pose.pose.position.y > 0.3
        cli = probe.create_client(Trigger, 'flight_sim/reset')
        assert cli.wait_for_service(timeout_sec=10.0)
        fut = cli.call_async(Trigger.Request())
        assert spin(5.0, fut.done) and fut.result().success
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        ex.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert proc.returncode == 0, out
