"""flight_sim_node's robot_description, /tf, joint_states and per-wing wrenches, in process."""

import math
import os
import time

import numpy as np
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
DOMAIN_ID = 201

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseArray, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from cpg_flight_sim.node import FlightSimNode, ns_to_stamp  # noqa: E402
from cpg_flight_sim.params import JOINT_NAMES, load_vehicle_config  # noqa: E402
from cpg_flight_sim.robot_model import vehicle_urdf  # noqa: E402
from cpg_flight_sim.robot_state import DESCRIPTION_QOS  # noqa: E402

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _ns(stamp):
    return stamp.sec * 10 ** 9 + stamp.nanosec


def _flap(t, f=9.0):
    w = 2 * math.pi * f
    a = np.radians([50.0, 30.0, 15.0])
    ph = np.array([0.0, math.pi / 2, 0.0])
    pos = a * np.sin(w * t + ph)
    vel = a * w * np.cos(w * t + ph)
    return np.concatenate([pos, 0.8 * pos]), np.concatenate([vel, 0.8 * vel])


@pytest.fixture(scope='module')
def flown():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    node = FlightSimNode(context=ctx)
    probe = rclpy.create_node('probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    got = {k: [] for k in ('tf', 'js', 'odom', 'tips', 'w', 'wr', 'wl')}
    probe.create_subscription(TFMessage, '/tf', got['tf'].append, RELIABLE)
    probe.create_subscription(JointState, 'joint_states', got['js'].append, RELIABLE)
    probe.create_subscription(Odometry, 'odom', got['odom'].append, RELIABLE)
    probe.create_subscription(PoseArray, 'wingtips', got['tips'].append, RELIABLE)
    for key, topic in (('w', 'aero_wrench'), ('wr', 'aero_wrench_right'),
                       ('wl', 'aero_wrench_left')):
        probe.create_subscription(WrenchStamped, topic, got[key].append, RELIABLE)
    pub = probe.create_publisher(JointState, 'joint_commands', RELIABLE)

    def spin(seconds, until):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.002)
            if until():
                return True
        return False
    assert spin(5.0, lambda: pub.get_subscription_count() > 0
                and node._pub_odom.get_subscription_count() > 0)
    n = 300
    for k in range(n):
        p, v = _flap(k * 1e-3)
        m = JointState()
        m.header.stamp = ns_to_stamp(k * 1_000_000)
        m.name = list(JOINT_NAMES)
        m.position = [float(a) for a in p]
        m.velocity = [float(a) for a in v]
        pub.publish(m)
    assert spin(20.0, lambda: any(_ns(m.header.stamp) == (n - 10) * 1_000_000
                                  for m in got['odom']) and len(got['tf']) >= n // 10)
    # a late subscriber still gets the latched description
    desc = []
    probe.create_subscription(String, 'robot_description', desc.append, DESCRIPTION_QOS)
    spin(5.0, lambda: bool(desc))
    yield got, desc, node
    ex.shutdown()
    probe.destroy_node()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _chain(tf_msg, child, root='odom'):
    """Pose (p, R) of `child` in `root` by composing the message's transforms."""
    by_child = {t.child_frame_id: t for t in tf_msg.transforms}
    p, r = np.zeros(3), np.eye(3)
    while child != root:
        t = by_child[child]
        tr, ro = t.transform.translation, t.transform.rotation
        rr = Rotation.from_quat([ro.x, ro.y, ro.z, ro.w]).as_matrix()
        p, r = rr @ p + np.array([tr.x, tr.y, tr.z]), rr @ r
        child = t.header.frame_id
    return p, r


def test_robot_description_is_the_flown_vehicles_urdf_latched(flown):
    _, desc, node = flown
    assert desc and desc[-1].data == vehicle_urdf(node.simulator.config)


def test_tf_matches_odometry_and_the_wingtips_topic(flown):
    """Per stamp: odom -> base_link is the odometry pose; the chain odom -> base_link ->
    right_wing puts the tip where the simulator's own `wingtips` (base_link) says."""
    got, _, node = flown
    span = load_vehicle_config().vehicle.wing.span_m
    odom = {_ns(m.header.stamp): m for m in got['odom']}
    tips = {_ns(m.header.stamp): m for m in got['tips']}
    checked = 0
    for msg in got['tf']:
        stamps = {_ns(t.header.stamp) for t in msg.transforms}
        assert len(stamps) == 1
        k = stamps.pop()
        if k not in odom or k not in tips:
            continue
        frames_ = {t.child_frame_id for t in msg.transforms}
        assert {'base_link', 'right_wing', 'left_wing'} <= frames_
        p_b, r_b = _chain(msg, 'base_link')
        pose = odom[k].pose.pose
        np.testing.assert_allclose(p_b, [pose.position.x, pose.position.y, pose.position.z],
                                   atol=1e-12)
        q = pose.orientation
        np.testing.assert_allclose(r_b, Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(),
                                   atol=1e-12)
        for i, (side, sign) in enumerate((('right', -1.0), ('left', 1.0))):
            p_w, r_w = _chain(msg, f'{side}_wing', root='base_link')
            tip = p_w + r_w @ np.array([0.0, sign * span, 0.0])
            want = tips[k].poses[i].position
            np.testing.assert_allclose(tip, [want.x, want.y, want.z], atol=1e-9)
        checked += 1
    assert checked >= 20


def test_joint_states_and_wing_wrenches(flown):
    got, _, _ = flown
    assert got['js'] and list(got['js'][-1].name) == list(JOINT_NAMES)
    total = {_ns(m.header.stamp): m.wrench for m in got['w']}
    right = {_ns(m.header.stamp): m.wrench for m in got['wr']}
    left = {_ns(m.header.stamp): m.wrench for m in got['wl']}
    common = sorted(set(total) & set(right) & set(left))
    assert len(common) >= 20
    lift = 0.0
    for k in common:
        for part in ('force', 'torque'):
            t = getattr(total[k], part)
            r, lw = getattr(right[k], part), getattr(left[k], part)
            np.testing.assert_allclose([r.x + lw.x, r.y + lw.y, r.z + lw.z], [t.x, t.y, t.z],
                                       rtol=1e-12, atol=1e-12)
        lift = max(lift, abs(right[k].force.z))
    assert lift > 0.1        # the flapping wings do carry force


def test_tf2_msgs_is_upstreams_type():
    """The TFMessage built here (src/tf2_msgs, where no tf2_msgs is installed) has the type
    hash of upstream ROS 2 Jazzy's, so DDS peers and bag readers take it as theirs."""
    import json
    import pathlib

    from ament_index_python.packages import get_package_share_directory
    share = pathlib.Path(get_package_share_directory('tf2_msgs'))
    desc = json.loads((share / 'msg' / 'TFMessage.json').read_text())
    hashes = {t['type_name']: t['hash_string'] for t in desc['type_hashes']}
    assert hashes['tf2_msgs/msg/TFMessage'] == (
        'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087')
