"""Odometry in ROS frames (REP-103/147: world ENU, body FLU) to the paper's NED/FRD axes.

Pure numpy/scipy; the node calls `odometry_arrays_to_state` on the message's numbers.
The inverse lives in the simulator (a vehicle produces odometry, the controller
consumes it); tests/ checks the two round-trip.
"""
from __future__ import annotations

import math

import numpy as np

from .controller import VehicleState

# World: NED from ENU swaps x, y and flips z. Body: FRD from FLU flips y, z.
R_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
R_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v_enu) -> np.ndarray:
    return R_NED_ENU @ np.asarray(v_enu, dtype=float)


def flu_to_frd(v_flu) -> np.ndarray:
    return R_FLU_FRD @ np.asarray(v_flu, dtype=float)


def quat_enu_flu_to_ned_frd(q_xyzw) -> np.ndarray:
    """Body(FLU)->world(ENU) quaternion to body(FRD)->world(NED), scalar-last, w >= 0:
    R_ned_frd = S R_enu_flu F as the quaternion product q_S (x) q (x) q_F in closed form,
    q_S = (1, 1, 0, 0)/sqrt 2 and q_F = (1, 0, 0, 0) (the same arithmetic as the simulator's
    inverse, so an odometry round trip is exact; tests/ checks both against the matrices)."""
    x, y, z, w = (float(c) for c in q_xyzw)
    a = math.sqrt(0.5) / math.sqrt(x * x + y * y + z * z + w * w)
    q = np.array([a * (x + y), a * (x - y), a * (w - z), a * (w + z)])
    return -q if q[3] < 0 else q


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
