"""Odometry in ROS frames (REP-103/147: world ENU, body FLU) to the paper's NED/FRD axes.

Pure numpy/scipy; the node calls `odometry_arrays_to_state` on the message's numbers.
The inverse lives in the simulator (a vehicle produces odometry, the controller
consumes it); tests/ checks the two round-trip.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .controller import VehicleState

# World: NED from ENU swaps x, y and flips z. Body: FRD from FLU flips y, z.
R_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
R_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v_enu) -> np.ndarray:
    return R_NED_ENU @ np.asarray(v_enu, dtype=float)


def flu_to_frd(v_flu) -> np.ndarray:
    return R_FLU_FRD @ np.asarray(v_flu, dtype=float)


def quat_enu_flu_to_ned_frd(q_xyzw) -> np.ndarray:
    """Body(FLU)->world(ENU) quaternion to body(FRD)->world(NED), scalar-last."""
    r_enu_flu = Rotation.from_quat(q_xyzw).as_matrix()
    r_ned_frd = R_NED_ENU @ r_enu_flu @ R_FLU_FRD
    return Rotation.from_matrix(r_ned_frd).as_quat()


def odometry_arrays_to_state(t: float, position_enu, q_enu_flu, velocity_flu,
                             rates_flu) -> VehicleState:
    """The controller's VehicleState from odometry numbers (pose in ENU, twist in FLU)."""
    q_ned_frd = quat_enu_flu_to_ned_frd(q_enu_flu)
    # Z-Y-X (yaw, pitch, roll) Euler angles, reported as (roll, pitch, yaw).
    yaw, pitch, roll = Rotation.from_quat(q_ned_frd).as_euler('ZYX')
    return VehicleState(
        t=float(t),
        position_ned_m=enu_to_ned(position_enu),
        velocity_frd_m_s=flu_to_frd(velocity_flu),
        euler_rad=np.array([roll, pitch, yaw]),
        rates_frd_rad_s=flu_to_frd(rates_flu),
    )
