"""What a robot_state_publisher would publish for the simulated vehicle, from the simulator itself.

Used by ``flight_sim_node`` (ROS side; the URDF and kinematics are the pure
:mod:`cpg_flight_sim.robot_model`):

* ``robot_description`` (std_msgs/String, reliable, transient local, depth 1): the URDF of
  the vehicle flown (:func:`robot_model.vehicle_urdf` of the simulator's VehicleConfig),
  published again when the vehicle is rebuilt.
* ``/tf`` (tf2_msgs/TFMessage, reliable, depth 100 as tf2 publishes it): ``odom`` (ENU)
  -> ``base_link`` (FLU) from the state, then every joint of the URDF (the fixed wing roots
  included, so a late subscriber or a replay needs no ``/tf_static``) at the simulator's
  joint angles, all stamped with the simulated time of the state.
* ``joint_states`` (sensor_msgs/JointState): the joint angles and rates the simulator
  integrates (the command after the joint limits and the optional servo model), named as
  ``joint_commands``.
* ``aero_wrench_right``, ``aero_wrench_left`` (geometry_msgs/WrenchStamped, ``base_link``):
  each wing's aerodynamic force and moment about the c.g. (``Simulator.aero_wrench(
  per_wing=True)``); their sum is ``aero_wrench``.
"""

from __future__ import annotations

from geometry_msgs.msg import TransformStamped, WrenchStamped
import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from . import frames
from .params import JOINT_NAMES, JOINT_NAMES_TWO_SEGMENT, VehicleConfig
from .robot_model import robot_model, vehicle_urdf

__all__ = ['RobotStatePublisher', 'DESCRIPTION_QOS', 'TF_QOS']

DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE)


class RobotStatePublisher:
    """Publishers of the vehicle's description, transforms, joint states and wing wrenches.

    create_publisher: the node's (so the node's publication counting sees them);
    state_qos: the QoS of joint_states and the wing wrenches (the node's state QoS).
    """

    def __init__(self, create_publisher, state_qos, world_frame: str, body_frame: str):
        self._world = world_frame
        self._body = body_frame
        self._pub_desc = create_publisher(String, 'robot_description', DESCRIPTION_QOS)
        self._pub_tf = create_publisher(TFMessage, '/tf', TF_QOS)
        self._pub_js = create_publisher(JointState, 'joint_states', state_qos)
        self._pub_w = (create_publisher(WrenchStamped, 'aero_wrench_right', state_qos),
                       create_publisher(WrenchStamped, 'aero_wrench_left', state_qos))
        self._model = None
        self._names = JOINT_NAMES

    def set_vehicle(self, cfg: VehicleConfig) -> str:
        """Build the model of ``cfg`` and publish its URDF; returns the URDF text."""
        self._model = robot_model(cfg, self._body)
        two = cfg.vehicle.wing.two_segment
        self._names = JOINT_NAMES_TWO_SEGMENT if two else JOINT_NAMES
        urdf = vehicle_urdf(cfg, self._body)
        self._pub_desc.publish(String(data=urdf))
        return urdf

    def publish(self, stamp, sim) -> None:
        """/tf, joint_states and the wing wrenches of the simulator's present state."""
        jp, jr = sim.joints()
        n = len(self._names)
        js = JointState()
        js.header.stamp = stamp
        js.name = list(self._names)
        js.position = [float(v) for v in jp[:n]]
        js.velocity = [float(v) for v in jr[:n]]
        self._pub_js.publish(js)

        p, q, _, _ = frames.state_to_enu_flu(sim.state)
        tfs = [self._transform(stamp, self._world, self._body, p, q)]
        positions = dict(zip(self._names, js.position))
        for parent, child, xyz, quat in self._model.joint_transforms_quat(positions):
            tfs.append(self._transform(stamp, parent, child, xyz, quat))
        self._pub_tf.publish(TFMessage(transforms=tfs))

        F, M = sim.aero_wrench(per_wing=True)
        for pub, f, m in zip(self._pub_w, frames.frd_to_flu(F), frames.frd_to_flu(M)):
            w = WrenchStamped()
            w.header.stamp = stamp
            w.header.frame_id = self._body
            w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = (float(a) for a in f)
            w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = (float(a) for a in m)
            pub.publish(w)

    @staticmethod
    def _transform(stamp, parent, child, xyz, quat) -> TransformStamped:
        t = TransformStamped()
        t.header.stamp = stamp
        t.header.frame_id = parent
        t.child_frame_id = child
        tr, ro = t.transform.translation, t.transform.rotation
        tr.x, tr.y, tr.z = (float(a) for a in np.asarray(xyz, dtype=float))
        ro.x, ro.y, ro.z, ro.w = (float(a) for a in quat)
        return t
