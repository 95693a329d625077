"""Compiled right-hand side and fixed-step RK4 loops (numba, cache=True).

Same arithmetic as ``aero.aero_wrench_numpy`` and ``rigid_body.rhs`` written as
scalar loops, because a numpy right-hand side costs ~100 us per evaluation here
(dozens of small array operations) against the ~5 us needed for 50x real time at
a 1 kHz RK4 step. Packed parameter layout: ``aero.P_*``.

If numba is missing, the same functions run as plain Python (slow, but correct):
``HAVE_NUMBA`` says which.
"""

from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - exercised by the import itself
    import numba
    HAVE_NUMBA = True

    def _jit(f):
        return numba.njit(cache=True, nogil=True, error_model='numpy')(f)

    def _jit_fast(f):
        # fast-math without the no-NaN/no-inf assumptions (NaN must propagate to the checks)
        return numba.njit(cache=True, nogil=True, error_model='numpy',
                          fastmath={'nsz', 'arcp', 'contract', 'afn', 'reassoc'})(f)
except ImportError:  # pragma: no cover
    import warnings
    warnings.warn('cpg_flight_sim: numba is not importable; the simulator runs its kernels as '
                  'plain Python, about 100x slower (pip install numba, see requirements.txt)',
                  RuntimeWarning, stacklevel=2)
    HAVE_NUMBA = False

    def _jit(f):
        return f

    _jit_fast = _jit

# keep in sync with aero.py
P_THETA_S, P_D, P_RHO, P_X0 = 0, 1, 4, 5
P_CL0, P_CM0, P_CMA, P_CN0 = 6, 7, 8, 9
P_DK = 10
P_ROT, P_AERO, P_TWO, P_R1 = 18, 19, 20, 21
P_MASS, P_G, P_I, P_IINV = 22, 23, 24, 33
P_HOLD = 42
P_LO, P_HI = 43, 51
P_CUB = 59
RK4_WORK_ROWS = 13

# terminal status codes of the loops
ST_OK, ST_GROUND, ST_NAN, ST_SPEED, ST_RATE = 0, 1, 2, 3, 4
# layout of the event/limits vector lim: ground altitude [m], max speed, max rate
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi


@_jit
def reversed_flow_cubics(dk):
    """Cubic corrections a g^2 + b g^3 of Eq. (6) for alpha beyond +-pi/2 (g = 0..1 at +-pi):
    (a+, b+, a-, b-) for C_L then for C_D, so that both are C^1 across alpha = +-pi."""
    pi = math.pi
    jl = dk[1] * (math.sin(dk[2] * pi + dk[3]) - math.sin(-dk[2] * pi + dk[3]))
    kl = dk[1] * dk[2] * (math.cos(dk[2] * pi + dk[3]) - math.cos(-dk[2] * pi + dk[3]))
    jd = -dk[5] * (math.cos(dk[6] * pi + dk[7]) - math.cos(-dk[6] * pi + dk[7]))
    kd = dk[5] * dk[6] * (math.sin(dk[6] * pi + dk[7]) - math.sin(-dk[6] * pi + dk[7]))
    s_l = -0.25 * pi * kl
    s_d = -0.25 * pi * kd
    # c(1) = V, c'(1) = S  ->  a = 3 V - S, b = S - 2 V; V = -J/2 (+ side), +J/2 (- side)
    return (3 * (-0.5 * jl) - s_l, s_l - 2 * (-0.5 * jl), 3 * (0.5 * jl) - s_l,
            s_l - 2 * (0.5 * jl),
            3 * (-0.5 * jd) - s_d, s_d - 2 * (-0.5 * jd), 3 * (0.5 * jd) - s_d,
            s_d - 2 * (0.5 * jd))


@_jit_fast
def _wing(vb0, vb1, vb2, wb0, wb1, wb2, phi, theta, psi, fold, phid, thetad, psid, foldd,
          p, r, c, dr, outer, out):
    """One (right or mirrored-left) wing: writes F_b (0:3), M_b (3:6) in (mirrored) body axes."""
    ts = p[P_THETA_S]
    cts, sts = math.cos(ts), math.sin(ts)
    cf, sf = math.cos(phi), math.sin(phi)
    cp, sp = math.cos(psi), math.sin(psi)
    # T_bw = Rot_y(Theta_s) T_sw, T_sw = [[cp, sp cf, sp sf], [-sp, cp cf, cp sf], [0, -sf, cf]]
    s00, s01, s02 = cp, sp * cf, sp * sf
    s10, s11, s12 = -sp, cp * cf, cp * sf
    s20, s21, s22 = 0.0, -sf, cf
    t00 = cts * s00 + sts * s20
    t01 = cts * s01 + sts * s21
    t02 = cts * s02 + sts * s22
    t10, t11, t12 = s10, s11, s12
    t20 = -sts * s00 + cts * s20
    t21 = -sts * s01 + cts * s21
    t22 = -sts * s02 + cts * s22
    d0, d1, d2 = p[P_D], p[P_D + 1], p[P_D + 2]
    # root velocity V_b + Omega_b x d, body; then wing axes (T_wb = T_bw^T)
    vr0 = vb0 + wb1 * d2 - wb2 * d1
    vr1 = vb1 + wb2 * d0 - wb0 * d2
    vr2 = vb2 + wb0 * d1 - wb1 * d0
    u0 = t00 * vr0 + t10 * vr1 + t20 * vr2
    u1 = t01 * vr0 + t11 * vr1 + t21 * vr2
    u2 = t02 * vr0 + t12 * vr1 + t22 * vr2
    # total wing angular rate, wing axes
    o0 = t00 * wb0 + t10 * wb1 + t20 * wb2 - phid
    o1 = t01 * wb0 + t11 * wb1 + t21 * wb2 + psid * sf
    o2 = t02 * wb0 + t12 * wb1 + t22 * wb2 - psid * cf
    rho = p[P_RHO]
    x0 = p[P_X0]
    k_rot = rho * math.pi * (0.75 - x0) * thetad if p[P_ROT] != 0.0 else 0.0
    cl_off, cl_amp, cl_fac, cl_ph = p[P_DK], p[P_DK + 1], p[P_DK + 2], p[P_DK + 3]
    cd_off, cd_amp, cd_fac, cd_ph = p[P_DK + 4], p[P_DK + 5], p[P_DK + 6], p[P_DK + 7]
    cl0, cm0, cma, cn0 = p[P_CL0], p[P_CM0], p[P_CMA], p[P_CN0]
    # the reversed-flow cubics of Eq. (6), packed once by ModelData.from_params
    ap_l, bp_l, an_l, bn_l = p[P_CUB], p[P_CUB + 1], p[P_CUB + 2], p[P_CUB + 3]
    ap_d, bp_d, an_d, bn_d = p[P_CUB + 4], p[P_CUB + 5], p[P_CUB + 6], p[P_CUB + 7]
    ct, st = math.cos(theta), math.sin(theta)
    two = p[P_TWO] != 0.0
    r1 = p[P_R1]
    cfo, sfo = math.cos(fold), math.sin(fold)
    fx_t = 0.0
    fy_t = 0.0
    fz_t = 0.0
    mx_t = 0.0
    my_t = 0.0
    mz_t = 0.0
    n = r.shape[0]
    for i in range(n):
        ri = r[i]
        ci = c[i]
        is_outer = two and outer[i] != 0.0
        if is_outer:
            ell = ri - r1
            px = 0.0
            py = r1 + ell * cfo
            pz = -ell * sfo
            # V_w = u + o x rho + ell foldd (0, -sin f, -cos f)
            vx = u0 + o1 * pz - o2 * py
            vy = u1 + o2 * px - o0 * pz - ell * sfo * foldd
            vz = u2 + o0 * py - o1 * px - ell * cfo * foldd
            ex = vx
            ez = sfo * vy + cfo * vz
        else:
            px = 0.0
            py = ri
            pz = 0.0
            ex = u0 - o2 * ri
            ez = u2 + o0 * ri
        v2 = ex * ex + ez * ez
        vr = math.sqrt(v2)
        if vr > 0.0:
            cosb = ex / vr
            sinb = -ez / vr
        else:
            cosb = 1.0
            sinb = 0.0
        beta = math.atan2(-ez, ex)
        alpha = theta - beta
        # wrap to [-pi, pi) as numpy's mod(alpha + pi, 2 pi) - pi does (a branch, not fmod:
        # |alpha| < 3 pi here, since |theta| and |beta| are at most pi)
        if alpha >= math.pi:
            alpha -= TWO_PI
        elif alpha < -math.pi:
            alpha += TWO_PI
        cl = cl_off + cl_amp * math.sin(cl_fac * alpha + cl_ph)
        cd = cd_off - cd_amp * math.cos(cd_fac * alpha + cd_ph)
        # reversed flow (|alpha| > pi/2): cubic correction making C_L, C_D continuously
        # differentiable at alpha = +-pi (Eq. 6 is not 2 pi periodic); zero for |alpha| <= pi/2
        if alpha > HALF_PI:
            g = (alpha - HALF_PI) / HALF_PI
            cl += (ap_l + bp_l * g) * g * g
            cd += (ap_d + bp_d * g) * g * g
        elif alpha < -HALF_PI:
            g = (-HALF_PI - alpha) / HALF_PI
            cl += (an_l + bn_l * g) * g * g
            cd += (an_d + bn_d * g) * g * g
        q = 0.5 * rho * v2 * ci * dr[i]
        lift = cl * q + k_rot * ci * ci * vr * dr[i]
        drag = cd * q
        fex = -lift * sinb - drag * cosb
        fez = drag * sinb - lift * cosb
        mcx = q * ri * cl0
        mcy = q * ci * (cm0 + cma * alpha)
        mcz = q * ri * cn0
        mex = ct * mcx + st * mcz
        mey = mcy
        mez = -st * mcx + ct * mcz
        if is_outer:
            fwx = fex
            fwy = sfo * fez
            fwz = cfo * fez
            mwx = mex
            mwy = cfo * mey + sfo * mez
            mwz = -sfo * mey + cfo * mez
        else:
            fwx = fex
            fwy = 0.0
            fwz = fez
            mwx = mex
            mwy = mey
            mwz = mez
        fx_t += fwx
        fy_t += fwy
        fz_t += fwz
        mx_t += py * fwz - pz * fwy + mwx
        my_t += pz * fwx - px * fwz + mwy
        mz_t += px * fwy - py * fwx + mwz
    F0 = t00 * fx_t + t01 * fy_t + t02 * fz_t
    F1 = t10 * fx_t + t11 * fy_t + t12 * fz_t
    F2 = t20 * fx_t + t21 * fy_t + t22 * fz_t
    out[0] = F0
    out[1] = F1
    out[2] = F2
    out[3] = t00 * mx_t + t01 * my_t + t02 * mz_t + d1 * F2 - d2 * F1
    out[4] = t10 * mx_t + t11 * my_t + t12 * mz_t + d2 * F0 - d0 * F2
    out[5] = t20 * mx_t + t21 * my_t + t22 * mz_t + d0 * F1 - d1 * F0


@_jit
def aero_wrench(v, w, jpos, jrate, p, r, c, dr, outer, out):
    """Total wrench, body FRD: out[0:3] force [N], out[3:6] moment [N m],
    out[6:12] right wing (F, M), out[12:18] left wing (F, M). out shape (18,).
    v: the body's velocity relative to the air [m/s], w: its rate [rad/s], body FRD."""
    _aero_wrench3(v[0], v[1], v[2], w, jpos, jrate, p, r, c, dr, outer, out)


@_jit
def _aero_wrench3(v0, v1, v2, w, jpos, jrate, p, r, c, dr, outer, out):
    """aero_wrench with the air-relative velocity given as three numbers."""
    if p[P_AERO] == 0.0:
        for k in range(18):
            out[k] = 0.0
        return
    tmp = out[6:12]
    _wing(v0, v1, v2, w[0], w[1], w[2], jpos[0], jpos[1], jpos[2], jpos[6],
          jrate[0], jrate[1], jrate[2], jrate[6], p, r, c, dr, outer, tmp)
    tmp2 = out[12:18]
    _wing(v0, -v1, v2, -w[0], w[1], -w[2], jpos[3], jpos[4], jpos[5], jpos[7],
          jrate[3], jrate[4], jrate[5], jrate[7], p, r, c, dr, outer, tmp2)
    # mirror the left wing back: force (x, -y, z), moment (-x, y, -z)
    out[13] = -out[13]
    out[15] = -out[15]
    out[17] = -out[17]
    for k in range(6):
        out[k] = out[6 + k] + out[12 + k]


@_jit
def aero_wrench_rows(x, jpos, jrate, p, r, c, dr, outer, out):
    """aero_wrench of each row: states x (m, 13), joints (m, 8) + (m, 8) -> out (m, 18)."""
    for i in range(x.shape[0]):
        aero_wrench(x[i, 3:6], x[i, 10:13], jpos[i], jrate[i], p, r, c, dr, outer, out[i])


@_jit
def rhs(x, jpos, jrate, p, r, c, dr, outer, dist, air, wrench, xdot):
    """Eq. (15)-(17): xdot (13,) from state x (13,), joints (8,)+(8,), disturbance
    dist (6,) = (A, B). air (4,): the wind at the c.g., world NED [m/s] (0:3), and 1.0 at
    air[3] when it is on: the blade elements then see the air-relative velocity
    V_b - R^T W (the wind uniform over the vehicle); 0.0: still air (the wind is not
    touched, so the arithmetic is exactly the windless one). wrench (18,) receives the aero
    wrench (see aero_wrench)."""
    qx, qy, qz, qw = x[6], x[7], x[8], x[9]
    nq = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    qx *= nq
    qy *= nq
    qz *= nq
    qw *= nq
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qz * qw)
    r02 = 2.0 * (qx * qz + qy * qw)
    r10 = 2.0 * (qx * qy + qz * qw)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qx * qw)
    r20 = 2.0 * (qx * qz - qy * qw)
    r21 = 2.0 * (qy * qz + qx * qw)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    if air[3] != 0.0:
        wn, we, wd = air[0], air[1], air[2]
        _aero_wrench3(x[3] - (r00 * wn + r10 * we + r20 * wd),
                      x[4] - (r01 * wn + r11 * we + r21 * wd),
                      x[5] - (r02 * wn + r12 * we + r22 * wd), x[10:13], jpos, jrate, p, r,
                      c, dr, outer, wrench)
    else:
        _aero_wrench3(x[3], x[4], x[5], x[10:13], jpos, jrate, p, r, c, dr, outer, wrench)
    u, v, w = x[3], x[4], x[5]
    wp, wq, wr = x[10], x[11], x[12]
    xdot[0] = r00 * u + r01 * v + r02 * w
    xdot[1] = r10 * u + r11 * v + r12 * w
    xdot[2] = r20 * u + r21 * v + r22 * w
    g = p[P_G]
    m = p[P_MASS]
    fx = wrench[0] + dist[0]
    fy = wrench[1] + dist[1]
    fz = wrench[2] + dist[2]
    xdot[3] = fx / m + r20 * g - (wq * w - wr * v)
    xdot[4] = fy / m + r21 * g - (wr * u - wp * w)
    xdot[5] = fz / m + r22 * g - (wp * v - wq * u)
    # quaternion: dq/dt = 1/2 q (x) (omega, 0), on the raw (unnormalized) q
    ax, ay, az, aw = x[6], x[7], x[8], x[9]
    xdot[6] = 0.5 * (aw * wp + ay * wr - az * wq)
    xdot[7] = 0.5 * (aw * wq + az * wp - ax * wr)
    xdot[8] = 0.5 * (aw * wr + ax * wq - ay * wp)
    xdot[9] = -0.5 * (ax * wp + ay * wq + az * wr)
    I00, I01, I02 = p[P_I], p[P_I + 1], p[P_I + 2]
    I10, I11, I12 = p[P_I + 3], p[P_I + 4], p[P_I + 5]
    I20, I21, I22 = p[P_I + 6], p[P_I + 7], p[P_I + 8]
    h0 = I00 * wp + I01 * wq + I02 * wr
    h1 = I10 * wp + I11 * wq + I12 * wr
    h2 = I20 * wp + I21 * wq + I22 * wr
    b0 = wrench[3] + dist[3] - (wq * h2 - wr * h1)
    b1 = wrench[4] + dist[4] - (wr * h0 - wp * h2)
    b2 = wrench[5] + dist[5] - (wp * h1 - wq * h0)
    J = P_IINV
    xdot[10] = p[J] * b0 + p[J + 1] * b1 + p[J + 2] * b2
    xdot[11] = p[J + 3] * b0 + p[J + 4] * b1 + p[J + 5] * b2
    xdot[12] = p[J + 6] * b0 + p[J + 7] * b1 + p[J + 8] * b2
    if p[P_HOLD] != 0.0:
        for i in range(6, 13):
            xdot[i] = 0.0


@_jit
def _joints_at(tau, ct, cpos, cvel, ct1, cpos1, cvel1, hermite, xa, act, bw, rl, p, jpos, jrate,
               xadot):
    """Joint angles/rates at time tau from the command segment, or the actuator state xa
    driven by it (first-order lag with a rate limit).

    hermite = 0: the held command extrapolated, pos + vel (tau - ct) (first order in the
    command period; the hardware path, which has no later point). hermite = 1: the cubic
    Hermite interpolant through (ct, cpos, cvel) and (ct1, cpos1, cvel1), exact for cubic
    joint motion, position error O(T^4) and rate error O(T^3) in the command period T.
    The command saturates at the joint limits p[P_LO:], p[P_HI:] (rate 0 there)."""
    herm = hermite != 0 and ct1 > ct
    if herm:
        dt = ct1 - ct
        s = (tau - ct) / dt
        s2 = s * s
        s3 = s2 * s
        h00 = 2.0 * s3 - 3.0 * s2 + 1.0
        h10 = (s3 - 2.0 * s2 + s) * dt
        h01 = 3.0 * s2 - 2.0 * s3
        h11 = (s3 - s2) * dt
        d00 = (6.0 * s2 - 6.0 * s) / dt
        d10 = 3.0 * s2 - 4.0 * s + 1.0
        d11 = 3.0 * s2 - 2.0 * s
    for k in range(8):
        if herm:
            cmd = h00 * cpos[k] + h10 * cvel[k] + h01 * cpos1[k] + h11 * cvel1[k]
            crate = d00 * (cpos[k] - cpos1[k]) + d10 * cvel[k] + d11 * cvel1[k]
        else:
            cmd = cpos[k] + cvel[k] * (tau - ct)
            crate = cvel[k]
        lo = p[P_LO + k]
        hi = p[P_HI + k]
        if cmd < lo:
            cmd = lo
            crate = 0.0
        elif cmd > hi:
            cmd = hi
            crate = 0.0
        if act:
            rate = bw * (cmd - xa[k])
            if rate > rl:
                rate = rl
            elif rate < -rl:
                rate = -rl
            jpos[k] = xa[k]
            jrate[k] = rate
            xadot[k] = rate
        else:
            jpos[k] = cmd
            jrate[k] = crate
            xadot[k] = 0.0


@_jit
def rk4_step(x, xa, t, h, ct, cpos, cvel, ct1, cpos1, cvel1, hermite, act, bw, rl, p, r, c, dr,
             outer, dist, air, wrench, xn, xan, ws):
    """One classical RK4 step of (body state x (13,), actuator state xa (8,)) over [t, t+h],
    the joints from the command segment (see _joints_at); the wind air (4,) (see rhs) held
    over the step (the turbulence is evaluated once per step).

    Writes xn, xan (quaternion renormalized) and the wrench at the step start into wrench.
    ws: a (RK4_WORK_ROWS, 18) scratch array (no allocation per step).
    """
    jpos = ws[0, :8]
    jrate = ws[1, :8]
    k1 = ws[2, :13]
    k2 = ws[3, :13]
    k3 = ws[4, :13]
    k4 = ws[5, :13]
    a1 = ws[6, :8]
    a2 = ws[7, :8]
    a3 = ws[8, :8]
    a4 = ws[9, :8]
    xt = ws[10, :13]
    xat = ws[11, :8]
    wtmp = ws[12, :18]
    _joints_at(t, ct, cpos, cvel, ct1, cpos1, cvel1, hermite, xa, act, bw, rl, p,
               jpos, jrate, a1)
    rhs(x, jpos, jrate, p, r, c, dr, outer, dist, air, wrench, k1)
    hh = 0.5 * h
    for i in range(13):
        xt[i] = x[i] + hh * k1[i]
    for i in range(8):
        xat[i] = xa[i] + hh * a1[i]
    _joints_at(t + hh, ct, cpos, cvel, ct1, cpos1, cvel1, hermite, xat, act, bw, rl, p,
               jpos, jrate, a2)
    rhs(xt, jpos, jrate, p, r, c, dr, outer, dist, air, wtmp, k2)
    for i in range(13):
        xt[i] = x[i] + hh * k2[i]
    for i in range(8):
        xat[i] = xa[i] + hh * a2[i]
    _joints_at(t + hh, ct, cpos, cvel, ct1, cpos1, cvel1, hermite, xat, act, bw, rl, p,
               jpos, jrate, a3)
    rhs(xt, jpos, jrate, p, r, c, dr, outer, dist, air, wtmp, k3)
    for i in range(13):
        xt[i] = x[i] + h * k3[i]
    for i in range(8):
        xat[i] = xa[i] + h * a3[i]
    _joints_at(t + h, ct, cpos, cvel, ct1, cpos1, cvel1, hermite, xat, act, bw, rl, p,
               jpos, jrate, a4)
    rhs(xt, jpos, jrate, p, r, c, dr, outer, dist, air, wtmp, k4)
    h6 = h / 6.0
    for i in range(13):
        xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for i in range(8):
        xan[i] = xa[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
    nq = math.sqrt(xn[6] * xn[6] + xn[7] * xn[7] + xn[8] * xn[8] + xn[9] * xn[9])
    for i in range(6, 10):
        xn[i] /= nq


@_jit
def check_state(x, lim):
    """Terminal status of a state: ST_OK, ST_NAN, ST_SPEED, ST_RATE or ST_GROUND.
    lim = (ground altitude [m], max speed [m/s], max rate [rad/s])."""
    for i in range(13):
        if not math.isfinite(x[i]):
            return ST_NAN
    sp2 = x[3] * x[3] + x[4] * x[4] + x[5] * x[5]
    if sp2 > lim[1] * lim[1]:
        return ST_SPEED
    w2 = x[10] * x[10] + x[11] * x[11] + x[12] * x[12]
    if w2 > lim[2] * lim[2]:
        return ST_RATE
    if -x[2] < lim[0]:
        return ST_GROUND
    return ST_OK


@_jit
def run_held(x, xa, k0, h, nsteps, cpos, cvel, ct, act, bw, rl, p, r, c, dr, outer, dist,
             lim, wrench, wind, wind_on):
    """Advance nsteps with one held command; x, xa updated in place up to the last good state.
    wind (nsteps, 3): the wind of each step, world NED [m/s], used where wind_on != 0.

    Returns (steps done, status). On a terminal status the state is the last one before it.
    """
    xn = np.empty(13)
    xan = np.empty(8)
    ws = np.empty((RK4_WORK_ROWS, 18))
    air = np.zeros(4)
    for s in range(nsteps):
        t = (k0 + s) * h
        if wind_on != 0:
            air[0] = wind[s, 0]
            air[1] = wind[s, 1]
            air[2] = wind[s, 2]
            air[3] = 1.0
        rk4_step(x, xa, t, h, ct, cpos, cvel, ct, cpos, cvel, 0, act, bw, rl, p, r, c, dr, outer,
                 dist, air, wrench, xn, xan, ws)
        st = check_state(xn, lim)
        if st != ST_OK:
            return s, st
        for i in range(13):
            x[i] = xn[i]
        for i in range(8):
            xa[i] = xan[i]
    return nsteps, ST_OK


@_jit
def run_schedule(x, xa, k0, h, nsteps, cmd_t, cmd_pos, cmd_vel, hermite, act, bw, rl, p, r, c,
                 dr, outer, dist, lim, record_every, traj, wrench, wind, wind_on):
    """Advance nsteps following a command table: at step start t = (k0+s) h the latest row j
    with cmd_t <= t (+1e-9 h) applies (rows sorted by time): held and extrapolated
    (hermite = 0), or Hermite-interpolated towards row j + 1 (hermite = 1; the last row is
    extrapolated). Every record_every steps the state is written to traj[j] (row 0: the
    initial state). wind (nsteps, 3): the wind of each step, world NED [m/s], used where
    wind_on != 0. Returns (steps done, status, rows written).
    """
    xn = np.empty(13)
    xan = np.empty(8)
    ws = np.empty((RK4_WORK_ROWS, 18))
    air = np.zeros(4)
    m = cmd_t.shape[0]
    j = 0
    nrec = 0
    if record_every > 0:
        for i in range(13):
            traj[0, i] = x[i]
        nrec = 1
    for s in range(nsteps):
        t = (k0 + s) * h
        while j + 1 < m and cmd_t[j + 1] <= t + 1e-9 * h:
            j += 1
        j1 = j + 1 if j + 1 < m else j
        if wind_on != 0:
            air[0] = wind[s, 0]
            air[1] = wind[s, 1]
            air[2] = wind[s, 2]
            air[3] = 1.0
        rk4_step(x, xa, t, h, cmd_t[j], cmd_pos[j], cmd_vel[j], cmd_t[j1], cmd_pos[j1],
                 cmd_vel[j1], hermite, act, bw, rl, p, r, c, dr, outer, dist, air, wrench, xn,
                 xan, ws)
        st = check_state(xn, lim)
        if st != ST_OK:
            return s, st, nrec
        for i in range(13):
            x[i] = xn[i]
        for i in range(8):
            xa[i] = xan[i]
        if record_every > 0 and (s + 1) % record_every == 0 and nrec < traj.shape[0]:
            for i in range(13):
                traj[nrec, i] = x[i]
            nrec += 1
    return nsteps, ST_OK, nrec


@_jit
def prep_table(cmd_t, cp, cv, lo, hi, out_p, out_v):
    """A command table (m,), (m, 6|8), (m, 6|8) into out_p, out_v (m, 8), the angles clamped
    to [lo, hi] (missing fold joints 0). Returns the number of clamped angles, -1 for a
    non-finite entry, -2 for stamps not ascending."""
    m = cp.shape[0]
    k = cp.shape[1]
    clamped = 0
    for i in range(m):
        if not math.isfinite(cmd_t[i]):
            return -1
        if i > 0 and cmd_t[i] < cmd_t[i - 1]:
            return -2
        for j in range(8):
            if j < k:
                v = cp[i, j]
                w = cv[i, j]
                if not (math.isfinite(v) and math.isfinite(w)):
                    return -1
                if v < lo[j]:
                    v = lo[j]
                    clamped += 1
                elif v > hi[j]:
                    v = hi[j]
                    clamped += 1
                out_p[i, j] = v
                out_v[i, j] = w
            else:
                out_p[i, j] = 0.0
                out_v[i, j] = 0.0
    return clamped


@_jit
def prep_command(pos_in, vel_in, lo, hi, cpos, cvel):
    """Copy a 6- or 8-joint command into cpos, cvel (8,), clamping angles to [lo, hi].

    vel_in may be empty (zero rates). Returns the number of clamped angles, -1 for a wrong
    length, -2 for a non-finite value (cpos, cvel then unchanged)."""
    n = pos_in.shape[0]
    nv = vel_in.shape[0]
    if (n != 6 and n != 8) or (nv != 0 and nv != n):
        return -1
    for i in range(n):
        if not math.isfinite(pos_in[i]):
            return -2
        if nv and not math.isfinite(vel_in[i]):
            return -2
    clamped = 0
    for i in range(8):
        if i < n:
            v = pos_in[i]
            if v < lo[i]:
                v = lo[i]
                clamped += 1
            elif v > hi[i]:
                v = hi[i]
                clamped += 1
            cpos[i] = v
            cvel[i] = vel_in[i] if nv else 0.0
        else:
            cpos[i] = 0.0
            cvel[i] = 0.0
    return clamped
