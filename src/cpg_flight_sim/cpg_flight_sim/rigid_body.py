"""6-DOF rigid body, Eq. (15)-(17), pure numpy reference right-hand side.

State x, shape (13,), SI, the paper's aerospace axes:

====  =========  ===========================================
idx   name       meaning
====  =========  ===========================================
0:3   p_w        c.g. position, world NED [m]
3:6   v_b        c.g. velocity, body FRD [m/s] (V_b)
6:10  q          attitude, body->world unit quaternion (x, y, z, w)
10:13 omega_b    body angular rate, body FRD [rad/s] (p, q, r)
====  =========  ===========================================

Eq. (15): m (dV_b/dt + Omega_b x V_b) = T_be F_g + F_right + F_left + A
Eq. (16): I_b dOmega_b/dt + Omega_b x I_b Omega_b = M_right + M_left + B
Eq. (17) with a quaternion: dq/dt = 1/2 q (x) (Omega_b, 0); Euler angles are outputs only.
"""

from __future__ import annotations

import numpy as np

from .aero import aero_wrench_numpy, ModelData, P_G, P_HOLD, P_I, P_IINV, P_MASS

__all__ = ['rhs', 'quat_derivative', 'dcm', 'STATE_SIZE', 'IDX_P', 'IDX_V', 'IDX_Q', 'IDX_W',
           'kinetic_energy', 'angular_momentum_world', 'specific_force_body']

STATE_SIZE = 13
IDX_P = slice(0, 3)
IDX_V = slice(3, 6)
IDX_Q = slice(6, 10)
IDX_W = slice(10, 13)


def dcm(q) -> np.ndarray:
    """Body->world rotation matrix of a quaternion (x, y, z, w) (normalized here)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def quat_derivative(q, omega_b) -> np.ndarray:
    """dq/dt = 1/2 q (x) (omega_b, 0) for q = (x, y, z, w) body->world, Eq. (17)."""
    qv, qw = np.asarray(q[:3], float), float(q[3])
    w = np.asarray(omega_b, dtype=float)
    return np.concatenate([0.5 * (qw * w + np.cross(qv, w)), [-0.5 * qv @ w]])


def rhs(t, x, joints, model: ModelData, disturbance=None) -> np.ndarray:
    """xdot = f(t, x, u, params): Eq. (15)-(17) driven by the blade-element wrench.

    joints: (positions (8,), rates (8,)) at time t [rad, rad/s] (docs/architecture.md order,
    fold joints last). disturbance: optional (A (3,), B (3,)) body force [N] and torque [N m].
    """
    x = np.asarray(x, dtype=float)
    jpos, jrate = joints
    p = model.p
    v, q, w = x[IDX_V], x[IDX_Q], x[IDX_W]
    F, M = aero_wrench_numpy(v, w, jpos, jrate, model)
    if disturbance is not None:
        F = F + np.asarray(disturbance[0], float)
        M = M + np.asarray(disturbance[1], float)
    R = dcm(q)
    g_b = R.T @ np.array([0.0, 0.0, p[P_G]])
    inertia = p[P_I:P_I + 9].reshape(3, 3)
    inv_i = p[P_IINV:P_IINV + 9].reshape(3, 3)
    xdot = np.empty(STATE_SIZE)
    xdot[IDX_P] = R @ v
    xdot[IDX_V] = F / p[P_MASS] + g_b - np.cross(w, v)
    xdot[IDX_Q] = quat_derivative(q, w)
    xdot[IDX_W] = inv_i @ (M - np.cross(w, inertia @ w))
    if p[P_HOLD]:
        xdot[6:13] = 0.0
    return xdot


def specific_force_body(F_aero_b, disturbance_force_b, mass_kg) -> np.ndarray:
    """What an accelerometer at the c.g. reads, body FRD [m/s^2]: non-gravitational force / m."""
    return (np.asarray(F_aero_b, float) + np.asarray(disturbance_force_b, float)) / mass_kg


def kinetic_energy(x, mass_kg, inertia) -> float:
    """Translational + rotational kinetic energy [J]."""
    v, w = x[IDX_V], x[IDX_W]
    return 0.5 * mass_kg * v @ v + 0.5 * w @ (np.asarray(inertia) @ w)


def angular_momentum_world(x, inertia) -> np.ndarray:
    """Angular momentum about the c.g. in world axes [kg m^2/s] (constant when torque-free)."""
    return dcm(x[IDX_Q]) @ (np.asarray(inertia) @ x[IDX_W])
