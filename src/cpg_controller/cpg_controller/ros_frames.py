"""Odometry in ROS frames (REP-103/147: world ENU, body FLU) to the paper's NED/FRD axes.

Pure numpy; the node calls `odometry_arrays_to_state` on the message's numbers. The
conversions are :mod:`cpg_node_common.rep103`'s, the same functions the simulator produces
odometry with (a vehicle produces odometry, the controller consumes it), so the round trip
is exact; tests/ checks it.
"""
from __future__ import annotations

import math

from cpg_node_common.rep103 import (enu_to_ned, flu_to_frd,  # noqa: F401 - re-exported
                                    quat_enu_flu_to_ned_frd, R_FLU_FRD, R_NED_ENU)
import numpy as np

from .controller import VehicleState


def euler_zyx(q_xyzw) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad], aerospace Z-Y-X, of a unit body->world quaternion: the
    closed form of scipy's Rotation.as_euler('ZYX') away from pitch +-90 deg (a test
    compares them), without its per-call cost at every control tick."""
    qx, qy, qz, qw = (float(c) for c in q_xyzw)
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx))))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def odometry_arrays_to_state(t: float, position_enu, q_enu_flu, velocity_flu,
                             rates_flu) -> VehicleState:
    """The controller's VehicleState from odometry numbers (pose in ENU, twist in FLU)."""
    q_ned_frd = quat_enu_flu_to_ned_frd(q_enu_flu)
    roll, pitch, yaw = euler_zyx(q_ned_frd)
    return VehicleState(
        t=float(t),
        position_ned_m=enu_to_ned(position_enu),
        velocity_frd_m_s=flu_to_frd(velocity_flu),
        euler_rad=np.array([roll, pitch, yaw]),
        rates_frd_rad_s=flu_to_frd(rates_flu),
    )
