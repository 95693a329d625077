"""The REP-103 edge conversions, one function per direction (docs/architecture.md).

Inside every core: world NED, body FRD. On every topic: world ENU (``odom``), body FLU
(``base_link``), REP-103/REP-147. The simulator node converts its state to what odometry
carries, the controller converts odometry back; both use these functions, so a round trip
is exact (bit for bit, signed zeros included: each vector conversion only permutes and
negates components, each quaternion conversion is the same closed form both ways).

Pure numpy (no rclpy, no message package): the cores and the in-process loop use them
too. docs/frames.md draws the axes.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ['R_NED_ENU', 'R_FLU_FRD', 'ned_to_enu', 'enu_to_ned', 'frd_to_flu', 'flu_to_frd',
           'quat_ned_frd_to_enu_flu', 'quat_enu_flu_to_ned_frd']

# The two changes of axes as matrices (each its own inverse), for tests and for rotating
# matrices: world NED <-> ENU swaps x, y and flips z (S); body FRD <-> FLU flips y, z (F).
# FLU<-FRD and ENU<-NED are proper rotations: FRD->FLU is Rot_x(pi); NED->ENU is a
# rotation by pi about the axis (1, 1, 0)/sqrt(2) (the quaternions in _swap_flip).
R_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
R_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def ned_to_enu(v) -> np.ndarray:
    """World vector(s) NED -> ENU: (n, e, d) -> (e, n, -d). Shape (..., 3)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def enu_to_ned(v) -> np.ndarray:
    """World vector(s) ENU -> NED: (e, n, u) -> (n, e, -u). Shape (..., 3)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def frd_to_flu(v) -> np.ndarray:
    """Body vector(s) FRD -> FLU: (x, y, z) -> (x, -y, -z). Valid for polar and axial vectors.
    Shape (..., 3)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def flu_to_frd(v) -> np.ndarray:
    """Body vector(s) FLU -> FRD: (x, y, z) -> (x, -y, -z). Shape (..., 3)."""
    return frd_to_flu(v)


def _swap_flip(q_xyzw) -> np.ndarray:
    """q_S (x) q (x) q_F in closed form, sign fixed so that w >= 0: q_S = (1, 1, 0, 0)/sqrt 2
    (pi about the NED/ENU diagonal), q_F = (1, 0, 0, 0) (pi about body x). Both are
    involutions, so the same product converts either way. Closed form rather than scipy's
    Rotation products: it runs at every control tick and odometry message (~70 us less
    each); a test checks it against the matrices S R F."""
    x, y, z, w = (float(c) for c in q_xyzw)
    a = math.sqrt(0.5) / math.sqrt(x * x + y * y + z * z + w * w)
    q = np.array([a * (x + y), a * (x - y), a * (w - z), a * (w + z)])
    return -q if q[3] < 0 else q


def quat_ned_frd_to_enu_flu(q_xyzw) -> np.ndarray:
    """Attitude body(FRD)->world(NED) quaternion -> body(FLU)->world(ENU), (x, y, z, w).

    R_enu_flu = S R_ned_frd F with S the NED<->ENU swap and F the FRD<->FLU flip.
    The sign is fixed so that w >= 0; the input need not be normalized (the result is).
    """
    return _swap_flip(q_xyzw)


def quat_enu_flu_to_ned_frd(q_xyzw) -> np.ndarray:
    """Attitude body(FLU)->world(ENU) quaternion -> body(FRD)->world(NED), (x, y, z, w),
    w >= 0: R_ned_frd = S R_enu_flu F, the same arithmetic as the other direction."""
    return _swap_flip(q_xyzw)
