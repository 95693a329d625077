"""Quasi-steady blade-element aerodynamics, Eq. (4)-(14) and (21)-(22), both wings at once.

This module is the pure-numpy reference (vectorized over both wings' elements).
``_kernels.py`` holds the same arithmetic compiled with numba for speed; a test
checks the two agree to ~1e-12.

Choices where the paper is silent or has typos (see docs/aerodynamics.md):

* Local flow, Eq. (21) form (Eq. 4 omits the body rotation): the element velocity
  in wing axes is T_ws T_sb (V_b + Omega_b x d) + Omega_tot x rho + fold term, with
  Omega_tot = T_wb Omega_b + the joint rate (the wing's total angular rate).
  This is the exact rigid-body velocity of the element's pitch axis point.
* V_r^2 = V_wx^2 + V_wz^2 (Eq. 5 prints a square root by mistake). The spanwise
  component V_wy is ignored (quasi-steady strip theory).
* beta_w = atan2(-V_wz, V_wx) (a four-quadrant Eq. 5) so that drag always opposes
  the element's motion, also in reversed flow; alpha_w = theta_w - beta_w wrapped
  to (-pi, pi]; Dickinson's C_L, C_D (Eq. 6) are evaluated at that alpha.
* Rotational lift, Eq. (8), with alpha_dot approximated by theta_w_dot, as the
  paper allows. It acts along the lift direction.
* Forces of Eq. (9) per element, rotated to the body with Eq. (10); moments
  about the c.g. with arms of Eq. (11)/(22) plus dM_0 of Eq. (13) rotated from the
  chord frame (T_theta_w).
* Left wing: computed as a right wing in mirrored body axes, then mirrored back.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .params import VehicleParams

__all__ = ['ModelData', 'aero_wrench_numpy', 'element_flow_numpy', 'force_coefficients']

# Layout of the packed scalar parameter vector ModelData.p (shared with _kernels.py).
P_THETA_S, P_D, P_RHO, P_X0 = 0, 1, 4, 5
P_CL0, P_CM0, P_CMA, P_CN0 = 6, 7, 8, 9
P_DK = 10  # 8 entries: cl_off, cl_amp, cl_fac, cl_ph, cd_off, cd_amp, cd_fac, cd_ph
P_ROT, P_AERO, P_TWO, P_R1 = 18, 19, 20, 21
P_MASS, P_G, P_I, P_IINV = 22, 23, 24, 33
P_HOLD = 42  # 1.0: attitude held (omega and q frozen), forces only
P_LO, P_HI = 43, 51  # joint angle limits (8 each) applied to the extrapolated command
P_CUB = 59  # 8 entries: the reversed-flow cubics of Eq. (6) (_kernels.reversed_flow_cubics)
P_LEN = 67


@dataclass(frozen=True)
class ModelData:
    """Numeric arrays of a VehicleParams, packed for the right-hand side.

    p: scalars (layout P_* above). r, c, dr: element radius, chord, width [m], (n,).
    outer: 1.0 for elements beyond the fold joint (two-segment wing), else 0.0.
    """

    p: np.ndarray
    r: np.ndarray
    c: np.ndarray
    dr: np.ndarray
    outer: np.ndarray

    @staticmethod
    def from_params(vp: VehicleParams, hold_attitude: bool = False,
                    joint_limits=None) -> 'ModelData':
        """Pack vp; hold_attitude freezes the attitude (a forces-only, translational run).

        joint_limits: (lower (8,), upper (8,)) [rad] that the joints saturate at between
        commands (default: +-1e3 rad, i.e. none)."""
        w, a, dk = vp.wing, vp.aero, vp.aero.dickinson
        p = np.zeros(P_LEN)
        p[P_THETA_S] = w.stroke_plane_angle_rad
        p[P_D:P_D + 3] = w.root_offset_m
        p[P_RHO] = a.air_density_kg_m3
        p[P_X0] = a.x0_hat
        p[P_CL0], p[P_CM0], p[P_CMA], p[P_CN0] = a.c_l0, a.c_m0, a.c_m_alpha, a.c_n0
        p[P_DK:P_DK + 8] = (dk.cl_offset, dk.cl_amplitude, dk.cl_alpha_factor, dk.cl_phase_rad,
                            dk.cd_offset, dk.cd_amplitude, dk.cd_alpha_factor, dk.cd_phase_rad)
        p[P_ROT] = 1.0 if a.rotational_lift else 0.0
        p[P_AERO] = 1.0 if a.enabled else 0.0
        p[P_TWO] = 1.0 if w.two_segment else 0.0
        p[P_R1] = w.fold_joint_radius_m
        p[P_MASS] = vp.mass_kg
        p[P_G] = vp.gravity_m_s2
        p[P_I:P_I + 9] = vp.inertia.reshape(-1)
        p[P_IINV:P_IINV + 9] = np.linalg.inv(vp.inertia).reshape(-1)
        p[P_HOLD] = 1.0 if hold_attitude else 0.0
        lo, hi = (np.full(8, -1e3), np.full(8, 1e3)) if joint_limits is None else joint_limits
        p[P_LO:P_LO + 8] = lo
        p[P_HI:P_HI + 8] = hi
        from ._kernels import reversed_flow_cubics
        p[P_CUB:P_CUB + 8] = reversed_flow_cubics(p[P_DK:P_DK + 8].copy())
        r, c, dr = w.element_geometry()
        outer = ((r > w.fold_joint_radius_m) & w.two_segment).astype(float)
        for arr in (p, r, c, dr, outer):
            arr.setflags(write=False)
        return ModelData(p=p, r=r, c=c, dr=dr, outer=outer)


def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], -1)


_MV = np.array([1.0, -1.0, 1.0])   # polar-vector mirror
_MA = np.array([-1.0, 1.0, -1.0])  # axial-vector mirror


def _wing_frames(p, jpos):
    """Per wing (right, left): T_bw (2, 3, 3), angles."""
    phi = np.array([jpos[0], jpos[3]])
    theta = np.array([jpos[1], jpos[4]])
    psi = np.array([jpos[2], jpos[5]])
    fold = np.array([jpos[6], jpos[7]]) if p[P_TWO] else np.zeros(2)
    cf, sf, cp, sp = np.cos(phi), np.sin(phi), np.cos(psi), np.sin(psi)
    z = np.zeros(2)
    t_sw = np.stack([np.stack([cp, sp * cf, sp * sf], -1),
                     np.stack([-sp, cp * cf, cp * sf], -1),
                     np.stack([z, -sf, cf], -1)], -2)
    c, s = math.cos(p[P_THETA_S]), math.sin(p[P_THETA_S])
    t_bs = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return t_bs @ t_sw, phi, theta, psi, fold


def element_flow_numpy(v_b, omega_b, jpos, jrate, model: ModelData):
    """Element flow of both wings: dict of arrays shaped (2, n) (wing, element).

    Keys: V_w (2, n, 3) element velocity in wing axes; V_e (2, n, 3) in segment axes;
    rho_w (2, n, 3) positions in wing axes; Vr2, beta, alpha (2, n).
    v_b [m/s], omega_b [rad/s]: body FRD. jpos, jrate: (8,) joint angles/rates.
    """
    p = model.p
    v_b = np.asarray(v_b, dtype=float)
    omega_b = np.asarray(omega_b, dtype=float)
    jpos = np.asarray(jpos, dtype=float)
    jrate = np.asarray(jrate, dtype=float)
    t_bw, phi, theta, psi, fold = _wing_frames(p, jpos)
    phid = np.array([jrate[0], jrate[3]])
    psid = np.array([jrate[2], jrate[5]])
    foldd = np.array([jrate[6], jrate[7]]) if p[P_TWO] else np.zeros(2)
    d = p[P_D:P_D + 3]
    vb2 = np.stack([v_b, v_b * _MV])             # mirrored body inputs, (2, 3)
    wb2 = np.stack([omega_b, omega_b * _MA])
    v_root_b = vb2 + _cross(wb2, d[None, :])
    t_wb = np.swapaxes(t_bw, -1, -2)
    v_root_w = np.einsum('kij,kj->ki', t_wb, v_root_b)
    om_w = np.einsum('kij,kj->ki', t_wb, wb2) + np.stack(
        [-phid, psid * np.sin(phi), -psid * np.cos(phi)], -1)
    n = model.r.shape[0]
    outer = np.broadcast_to(model.outer[None, :], (2, n))
    ell = (model.r - p[P_R1])[None, :] * outer          # length beyond the joint, (2, n)
    cfo, sfo = np.cos(fold)[:, None], np.sin(fold)[:, None]
    inner_r = np.where(outer > 0, p[P_R1], np.broadcast_to(model.r[None, :], (2, n)))
    rho_w = np.stack([np.zeros((2, n)), inner_r + ell * cfo, -ell * sfo], -1)
    fold_term = np.stack([np.zeros((2, n)), -ell * sfo * foldd[:, None],
                          -ell * cfo * foldd[:, None]], -1)
    V_w = v_root_w[:, None, :] + _cross(om_w[:, None, :], rho_w) + fold_term
    # segment axes: V_e = Rot_x(f) V_w for outer elements, identity inside
    fe = fold[:, None] * model.outer[None, :]
    ce, se = np.cos(fe), np.sin(fe)
    V_e = np.stack([V_w[..., 0], ce * V_w[..., 1] - se * V_w[..., 2],
                    se * V_w[..., 1] + ce * V_w[..., 2]], -1)
    vx, vz = V_e[..., 0], V_e[..., 2]
    vr2 = vx * vx + vz * vz
    beta = np.arctan2(-vz, vx)
    alpha = theta[:, None] - beta
    alpha = np.mod(alpha + math.pi, 2.0 * math.pi) - math.pi
    return dict(V_w=V_w, V_e=V_e, rho_w=rho_w, Vr2=vr2, beta=beta, alpha=alpha, fe=fe,
                t_bw=t_bw, theta=theta)


def force_coefficients(alpha, dk):
    """C_L, C_D of Eq. (6) at alpha in (-pi, pi]; dk = the 8 packed Dickinson numbers.

    Eq. (6) is not 2 pi periodic, so as printed it jumps at alpha = +-pi (flow from
    behind the trailing edge, e.g. when the body tumbles). A cubic correction
    a g^2 + b g^3, g = (|alpha| - pi/2) / (pi/2), zero for |alpha| <= pi/2 (the fit's own
    range is untouched), makes both coefficients continuously differentiable on the
    whole circle (a discontinuous right-hand side would spoil RK4's convergence).
    """
    from ._kernels import reversed_flow_cubics
    alpha = np.asarray(alpha, dtype=float)
    cl = dk[0] + dk[1] * np.sin(dk[2] * alpha + dk[3])
    cd = dk[4] - dk[5] * np.cos(dk[6] * alpha + dk[7])
    apl, bpl, anl, bnl, apd, bpd, and_, bnd = reversed_flow_cubics(np.asarray(dk, dtype=float))
    g = np.clip((np.abs(alpha) - 0.5 * math.pi) / (0.5 * math.pi), 0.0, None)
    pos = alpha > 0
    cl = cl + np.where(pos, apl + bpl * g, anl + bnl * g) * g * g
    cd = cd + np.where(pos, apd + bpd * g, and_ + bnd * g) * g * g
    return cl, cd


def aero_wrench_numpy(v_b, omega_b, jpos, jrate, model: ModelData, per_wing: bool = False):
    """Total aerodynamic force [N] and moment about the c.g. [N m], body FRD, Eq. (9)-(14).

    Returns (F_b (3,), M_b (3,)); with per_wing=True, (F (2, 3), M (2, 3)) for
    (right, left) in true body axes. Aero disabled: zeros.
    """
    p = model.p
    if not p[P_AERO]:
        z = np.zeros((2, 3)) if per_wing else np.zeros(3)
        return z, z.copy()
    fl = element_flow_numpy(v_b, omega_b, jpos, jrate, model)
    jrate = np.asarray(jrate, dtype=float)
    thetad = np.array([jrate[1], jrate[4]])[:, None]
    vr2 = fl['Vr2']
    vr = np.sqrt(vr2)
    safe = vr > 0.0
    vrs = np.where(safe, vr, 1.0)
    cosb = np.where(safe, fl['V_e'][..., 0] / vrs, 1.0)
    sinb = np.where(safe, -fl['V_e'][..., 2] / vrs, 0.0)
    alpha = fl['alpha']
    dk = p[P_DK:P_DK + 8]
    cl, cd = force_coefficients(alpha, dk)
    c = model.c[None, :]
    dr = model.dr[None, :]
    q = 0.5 * p[P_RHO] * vr2 * c * dr
    lift = cl * q                                        # Eq. (7)
    drag = cd * q
    if p[P_ROT]:                                         # Eq. (8), alpha_dot ~ theta_dot
        lift = lift + 0.5 * p[P_RHO] * 2.0 * math.pi * (0.75 - p[P_X0]) * c * c * vr * thetad * dr
    fx = -lift * sinb - drag * cosb                      # Eq. (9), segment axes
    fz = drag * sinb - lift * cosb
    # dM_0 of Eq. (13) in chord axes, then T_theta_w -> segment axes
    r = model.r[None, :]
    m_c = np.stack([q * r * p[P_CL0], q * c * (p[P_CM0] + p[P_CMA] * alpha), q * r * p[P_CN0]],
                   -1)
    th = fl['theta'][:, None]
    ct, st = np.cos(th), np.sin(th)
    m_e = np.stack([ct * m_c[..., 0] + st * m_c[..., 2], m_c[..., 1],
                    -st * m_c[..., 0] + ct * m_c[..., 2]], -1)
    f_e = np.stack([fx, np.zeros_like(fx), fz], -1)
    ce, se = np.cos(fl['fe']), np.sin(fl['fe'])

    def seg_to_wing(v):  # Rot_x(-f)
        return np.stack([v[..., 0], ce * v[..., 1] + se * v[..., 2],
                         -se * v[..., 1] + ce * v[..., 2]], -1)

    f_w = seg_to_wing(f_e)
    m_w = _cross(fl['rho_w'], f_w) + seg_to_wing(m_e)
    t_bw = fl['t_bw']
    F = np.einsum('kij,kj->ki', t_bw, f_w.sum(axis=1))
    d = p[P_D:P_D + 3]
    M = np.einsum('kij,kj->ki', t_bw, m_w.sum(axis=1)) + _cross(d[None, :], F)
    F[1] *= _MV
    M[1] *= _MA
    if per_wing:
        return F, M
    return F.sum(axis=0), M.sum(axis=0)
