"""Wing kinematics from joint angles: rotations, element positions, tip positions (Eq. 11, 22).

Joint vectors have 8 entries, in the order
``right_flap, right_pitch, right_lead_lag, left_flap, left_pitch, left_lead_lag,
right_wing_fold, left_wing_fold`` (rad, rad/s). Each angle is in its own wing's
mirrored frame (docs/frames.md), so equal angles mean a symmetric motion.

Fold angle f (two-segment wing, Eq. 21-22): the paper's phi_2 is the angle
*between* the segments (straight wing at phi_2 = pi, since its outer-segment
direction is (0, -cos phi_2, sin phi_2)). We use f = phi_2 - pi: 0 = straight,
positive = outer segment rotated tip-up about x_w (the same sense as the flap).
"""

from __future__ import annotations

import numpy as np

from .params import WingParams

__all__ = ['wing_to_body', 'wing_angles', 'element_positions_wing', 'wingtip_positions_body',
           'joint_rate_wing', 'N_JOINTS']

N_JOINTS = 8


def wing_angles(joints: np.ndarray):
    """Split an (8,) joint vector into per-wing (2,) arrays phi, theta, psi, fold (right, left)."""
    j = np.asarray(joints, dtype=float)
    return (np.array([j[0], j[3]]), np.array([j[1], j[4]]), np.array([j[2], j[5]]),
            np.array([j[6], j[7]]))


def wing_to_body(theta_s: float, phi: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """T_bs(Theta_s) T_sw(phi, psi) for each entry of phi, psi: shape (..., 3, 3).

    For the left wing this is the matrix in the mirrored body axes.
    """
    phi = np.asarray(phi, dtype=float)
    psi = np.asarray(psi, dtype=float)
    cf, sf = np.cos(phi), np.sin(phi)
    cp, sp = np.cos(psi), np.sin(psi)
    z = np.zeros_like(phi)
    t_sw = np.stack([
        np.stack([cp, sp * cf, sp * sf], -1),
        np.stack([-sp, cp * cf, cp * sf], -1),
        np.stack([z, -sf, cf], -1)], -2)
    c, s = np.cos(theta_s), np.sin(theta_s)
    t_bs = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return t_bs @ t_sw


def joint_rate_wing(phi, phi_dot, psi_dot) -> np.ndarray:
    """Joint angular rate of the wing relative to the body, in wing axes, shape (..., 3).

    T_ws (-cos psi phi_dot, sin psi phi_dot, -psi_dot)_s of Eq. (4) simplifies to
    (-phi_dot, psi_dot sin phi, -psi_dot cos phi)_w.
    """
    phi = np.asarray(phi, dtype=float)
    return np.stack([-np.asarray(phi_dot, float) + 0.0 * phi,
                     np.asarray(psi_dot, float) * np.sin(phi),
                     -np.asarray(psi_dot, float) * np.cos(phi)], -1)


def element_positions_wing(wing: WingParams, r: np.ndarray, fold: np.ndarray) -> np.ndarray:
    """Element quarter-chord positions in wing axes, shape (len(fold), n, 3), Eq. (22) bracket.

    Single segment: (0, r, 0). Two segments, beyond r_1:
    (0, r_1, 0) + (r - r_1)(0, cos f, -sin f).
    """
    fold = np.atleast_1d(np.asarray(fold, dtype=float))
    r = np.asarray(r, dtype=float)
    pos = np.zeros(fold.shape + r.shape + (3,))
    pos[..., 1] = r
    if wing.two_segment:
        r1 = wing.fold_joint_radius_m
        outer = r > r1
        ell = (r - r1)[outer]
        pos[:, outer, 1] = r1 + ell[None, :] * np.cos(fold)[:, None]
        pos[:, outer, 2] = -ell[None, :] * np.sin(fold)[:, None]
    return pos


def wingtip_positions_body(wing: WingParams, joints: np.ndarray) -> np.ndarray:
    """Wingtip positions (right, left) in body FRD axes [m], shape (..., 2, 3) for joints
    (..., 8): one joint vector gives (2, 3), a series (m, 8) gives (m, 2, 3).

    p = T_bs T_sw [tip in wing axes] + d, Eq. (11)/(22); the left one mirrored.
    """
    j = np.asarray(joints, dtype=float)
    phi = np.stack([j[..., 0], j[..., 3]], -1)
    psi = np.stack([j[..., 2], j[..., 5]], -1)
    fold = np.stack([j[..., 6], j[..., 7]], -1) if j.shape[-1] > 6 else np.zeros_like(phi)
    tip = np.zeros(phi.shape + (3,))
    tip[..., 1] = wing.span_m
    if wing.two_segment and wing.span_m > wing.fold_joint_radius_m:
        r1 = wing.fold_joint_radius_m
        ell = wing.span_m - r1
        tip[..., 1] = r1 + ell * np.cos(fold)
        tip[..., 2] = -ell * np.sin(fold)
    t_bw = wing_to_body(wing.stroke_plane_angle_rad, phi, psi)
    p = np.einsum('...kij,...kj->...ki', t_bw, tip) + np.asarray(wing.root_offset_m)
    p[..., 1, 1] = -p[..., 1, 1]
    return p
