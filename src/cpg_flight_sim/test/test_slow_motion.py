"""lockstep_real_time_factor: the same lockstep flight, no faster than asked (wall clock)."""
import math
import os
import time

import numpy as np

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
DOMAIN_ID = 202

import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from cpg_flight_sim.node import FlightSimNode, ns_to_stamp  # noqa: E402
from cpg_flight_sim.params import JOINT_NAMES  # noqa: E402

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
N = 400          # 0.4 s of commands at 1 kHz


def _fly(factor):
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    node = FlightSimNode(context=ctx, parameter_overrides=[
        Parameter('lockstep_real_time_factor', value=float(factor))])
    probe = rclpy.create_node('probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    odom = []
    probe.create_subscription(Odometry, 'odom', odom.append, RELIABLE)
    pub = probe.create_publisher(JointState, 'joint_commands', RELIABLE)
    try:
        end = time.monotonic() + 5.0
        while not (pub.get_subscription_count() and node._pub_odom.get_subscription_count()):
            ex.spin_once(timeout_sec=0.01)
            assert time.monotonic() < end
        w = 2 * math.pi * 9.0
        a = np.radians([50.0, 30.0, 15.0] * 2)
        for k in range(N):
            m = JointState()
            m.header.stamp = ns_to_stamp(k * 1_000_000)
            m.name = list(JOINT_NAMES)
            m.position = [float(v) for v in a * math.sin(w * k * 1e-3)]
            m.velocity = [float(v) for v in a * w * math.cos(w * k * 1e-3)]
            pub.publish(m)
        t0 = time.monotonic()
        done = (N - 10) * 1_000_000
        while not any(o.header.stamp.nanosec == done for o in odom):
            ex.spin_once(timeout_sec=0.002)
            assert time.monotonic() - t0 < 30.0
        wall = time.monotonic() - t0
        last = next(o for o in odom if o.header.stamp.nanosec == done)
        p = last.pose.pose.position
        return wall, (p.x, p.y, p.z, last.twist.twist.linear.x)
    finally:
        ex.shutdown()
        probe.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_slow_motion_is_the_same_flight_no_faster_than_asked():
    wall_fast, fast = _fly(0.0)
    wall_slow, slow = _fly(0.5)
    print(f'0.39 s of flight: {wall_fast:.2f} s wall unthrottled, {wall_slow:.2f} s at 0.5')
    assert slow == fast                       # bit for bit: only the pace changed
    assert wall_slow >= 0.39 / 0.5 - 0.05     # no faster than 0.5 simulated s per wall s
