"""Axes, rotation matrices of Eq. (4), (10)-(13), (15), and the simulator state on the ROS
edge (the REP-103 conversions themselves: :mod:`cpg_node_common.rep103`).

Conventions (drawn in docs/frames.md):

* A matrix ``T_ab`` maps components in frame b to components in frame a:
  ``v_a = T_ab @ v_b``; ``T_ba = T_ab.T``.
* Body b: FRD (x forward, y right, z down). World e: NED.
* Stroke frame s: the body frame rotated about y_b by the stroke-plane angle
  Theta_s, positive nose-up: ``T_bs(Theta_s) = Rot_y(Theta_s)``. The stroke plane
  is the y_s-z_s plane; with Theta_s > 0 a downstroke moves the tip down and forward.
* Wing frame w (right wing): from the stroke frame, a lead-lag rotation psi_w about
  -z_s (positive = tip forward), then a flap rotation phi_w about the new -x axis
  (positive = tip up): ``T_sw = Rot_z(-psi) @ Rot_x(-phi)``. y_w points along the
  span to the tip, x_w to the leading edge, z_w down at zero angles. This is the
  choice under which the paper's Eq. (4) angular rate (-cos psi phi_dot,
  sin psi phi_dot, -psi_dot) and Eq. (31) tip position
  r (sin psi cos phi, cos psi cos phi, -sin phi) hold exactly.
* Chord frame: the wing frame rotated about y_w by the pitch theta_w:
  ``T_wtheta = Rot_y(theta_w)``; positive theta_w raises the leading edge.
* The left wing is the mirror image of the right in the body x-z plane: the same
  joint angles give the mirrored motion. Its quantities are computed as a right
  wing in mirrored body axes (``MIRROR = diag(1, -1, 1)``): vectors map with
  ``MIRROR``, axial vectors (angular rate, moment) with ``-MIRROR``.
"""

from __future__ import annotations

import math

from cpg_node_common.rep103 import (enu_to_ned, flu_to_frd, frd_to_flu, ned_to_enu,
                                    quat_enu_flu_to_ned_frd, quat_ned_frd_to_enu_flu)
import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    'rot_x', 'rot_y', 'rot_z', 'T_bs', 'T_sb', 'T_sw', 'T_ws', 'T_bw', 'T_theta_w',
    'T_be', 'T_eb', 'MIRROR', 'mirror_vector', 'mirror_axial',
    'ned_to_enu', 'enu_to_ned', 'frd_to_flu', 'flu_to_frd',
    'quat_ned_frd_to_enu_flu', 'quat_enu_flu_to_ned_frd',
    'euler_from_quat', 'quat_from_euler', 'dcm_from_quat', 'state_to_enu_flu',
    'state_from_enu_flu',
]


def rot_x(a: float) -> np.ndarray:
    """Active rotation by angle a [rad] about x (right-handed), shape (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Active rotation by angle a [rad] about y (right-handed), shape (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Active rotation by angle a [rad] about z (right-handed), shape (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def T_bs(theta_s: float) -> np.ndarray:
    """Stroke -> body, Eq. (10)-(11): Rot_y(Theta_s)."""
    return rot_y(theta_s)


def T_sb(theta_s: float) -> np.ndarray:
    """Body -> stroke, Eq. (4)."""
    return rot_y(theta_s).T


def T_sw(phi_w: float, psi_w: float) -> np.ndarray:
    """Wing -> stroke, Eq. (10)-(11): lead-lag psi about -z_s, then flap phi about -x."""
    return rot_z(-psi_w) @ rot_x(-phi_w)


def T_ws(phi_w: float, psi_w: float) -> np.ndarray:
    """Stroke -> wing, Eq. (4)."""
    return T_sw(phi_w, psi_w).T


def T_bw(theta_s: float, phi_w: float, psi_w: float) -> np.ndarray:
    """Wing -> body (right wing): T_bs(Theta_s) T_sw(phi_w, psi_w)."""
    return T_bs(theta_s) @ T_sw(phi_w, psi_w)


def T_theta_w(theta_w: float) -> np.ndarray:
    """Chord (pitched) frame -> wing frame, Eq. (13): Rot_y(theta_w)."""
    return rot_y(theta_w)


def dcm_from_quat(q_xyzw) -> np.ndarray:
    """Body -> world rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def T_eb(q_xyzw) -> np.ndarray:
    """Body FRD -> world NED (the attitude), from the body->world quaternion."""
    return dcm_from_quat(q_xyzw)


def T_be(q_xyzw) -> np.ndarray:
    """World NED -> body FRD, Eq. (15) (the paper writes it with Euler angles)."""
    return dcm_from_quat(q_xyzw).T


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body->world quaternion (x, y, z, w) from aerospace ZYX Euler angles [rad]."""
    return Rotation.from_euler('ZYX', [yaw, pitch, roll]).as_quat()


def euler_from_quat(q_xyzw) -> np.ndarray:
    """Aerospace ZYX Euler angles (phi_b, theta_b, psi_b) [rad] of a body->world quaternion."""
    yaw, pitch, roll = Rotation.from_quat(np.asarray(q_xyzw, dtype=float)).as_euler('ZYX')
    return np.array([roll, pitch, yaw])


# ---------------------------------------------------------------- mirror (left wing)

MIRROR = np.diag([1.0, -1.0, 1.0])


def mirror_vector(v) -> np.ndarray:
    """Mirror a polar vector (position, velocity, force) in the body x-z plane."""
    v = np.asarray(v, dtype=float)
    return v * np.array([1.0, -1.0, 1.0])


def mirror_axial(v) -> np.ndarray:
    """Mirror an axial vector (angular rate, moment) in the body x-z plane."""
    v = np.asarray(v, dtype=float)
    return v * np.array([-1.0, 1.0, -1.0])


# ---------------------------------------------------------------- ROS edge (REP-103)
# The conversions themselves live in cpg_node_common.rep103 (one function per direction,
# shared with the controller); re-exported here for the simulator's modules and tests.


def state_to_enu_flu(x):
    """Simulator state (13,) NED/FRD -> (position ENU, quaternion FLU->ENU (x,y,z,w),
    velocity FLU, angular rate FLU): what odometry carries. The one conversion of the
    state, used by flight_sim_node and by the in-process loop alike, so the two paths
    see the same numbers."""
    return (ned_to_enu(x[0:3]), quat_ned_frd_to_enu_flu(x[6:10]),
            frd_to_flu(x[3:6]), frd_to_flu(x[10:13]))


def state_from_enu_flu(p_enu, q_enu_flu, v_flu, w_flu) -> np.ndarray:
    """Inverse of :func:`state_to_enu_flu`: the (13,) NED/FRD state from odometry numbers
    (for tests and consumers that want NED/FRD back)."""
    x = np.empty(13)
    x[0:3] = enu_to_ned(p_enu)
    x[3:6] = flu_to_frd(v_flu)
    x[6:10] = quat_enu_flu_to_ned_frd(q_enu_flu)
    x[10:13] = flu_to_frd(w_flu)
    return x
