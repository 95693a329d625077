"""Compiled integration of the CPG network (numba): the arithmetic of `CpgNetwork.step`
and `CpgNetwork.outputs`, so that a control period's steps are one call.

`network.py` keeps the numpy reference of every piece (`backend='numpy'`) and owns the
parameters; a test checks the two backends agree to round-off over flights with the
split cycle, the synchronized ramp and the rest floor. The coupling is summed per edge
here (each edge's 2x2 block k rho_i/rho_j R(Delta_ij)) instead of as a dense matrix.

State and parameter layout (all float64 unless said):

* x (2N,): the oscillators (x_i1, x_i2) interleaved; upper (M,) bool: the half-cycle of
  each switching function (Eq. 3); b (N,): the decaying bias offsets.
* sc (SC_LEN,): the scalars, see the SC_* indices; sc[SC_RAMP_LEFT] is updated in place.
* diag (N,): lambda sigma - k m_i; lam_inv_rho2 (N,); blk (E, 4): the coupling blocks;
  hear, heard (E,) int: the edges' joints; sw (M, 2N): the switching functions; owner (N,)
  int: which switching function sets each Omega_i.
* ramp state: phi, phi_target, phi_rate, rho, rho_target, rho_rate (N,), updated in place.
"""
from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - exercised by the import itself
    import numba
    HAVE_NUMBA = True

    def _jit(f):
        return numba.njit(cache=True, nogil=True, error_model='numpy')(f)
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def _jit(f):
        return f

SC_LAM, SC_SIGMA, SC_OMEGA, SC_DELTA, SC_SIGMA_SC, SC_K = 0, 1, 2, 3, 4, 5
SC_REST, SC_RAMP_LEFT, SC_COMMON = 6, 7, 8
SC_LEN = 9
# status of cpg_run
OK, NOT_FINITE = 0, 1


@_jit
def _omegas(upper, owner, sc, out):
    """Omega_i of Eq. (3) per oscillator for the half-cycles `upper`."""
    omega, delta = sc[SC_OMEGA], sc[SC_DELTA]
    for i in range(out.shape[0]):
        if delta == 0.0:
            out[i] = omega
        elif upper[owner[i]]:
            out[i] = omega - delta
        else:
            out[i] = omega + sc[SC_SIGMA_SC]


@_jit
def cpg_rhs(x, omegas, diag, lam_inv_rho2, blk, hear, heard, out):
    """x' (2N,) of Eq. (2) at x with the per-oscillator frequencies `omegas`."""
    n = diag.shape[0]
    for i in range(n):
        x1 = x[2 * i]
        x2 = x[2 * i + 1]
        q = (x1 * x1 + x2 * x2) * lam_inv_rho2[i]
        out[2 * i] = diag[i] * x1 - omegas[i] * x2 - q * x1
        out[2 * i + 1] = omegas[i] * x1 + diag[i] * x2 - q * x2
    for e in range(hear.shape[0]):
        i = hear[e]
        j = heard[e]
        out[2 * i] += blk[e, 0] * x[2 * j] + blk[e, 1] * x[2 * j + 1]
        out[2 * i + 1] += blk[e, 2] * x[2 * j] + blk[e, 3] * x[2 * j + 1]


@_jit
def _rk4(x, h, omegas, diag, lam_inv_rho2, blk, hear, heard, xn, ws):
    """xn = one classical RK4 step of h from x (ws: (5, 2N) scratch)."""
    m = x.shape[0]
    k1, k2, k3, k4, xt = ws[0], ws[1], ws[2], ws[3], ws[4]
    cpg_rhs(x, omegas, diag, lam_inv_rho2, blk, hear, heard, k1)
    for i in range(m):
        xt[i] = x[i] + (0.5 * h) * k1[i]
    cpg_rhs(xt, omegas, diag, lam_inv_rho2, blk, hear, heard, k2)
    for i in range(m):
        xt[i] = x[i] + (0.5 * h) * k2[i]
    cpg_rhs(xt, omegas, diag, lam_inv_rho2, blk, hear, heard, k3)
    for i in range(m):
        xt[i] = x[i] + h * k3[i]
    cpg_rhs(xt, omegas, diag, lam_inv_rho2, blk, hear, heard, k4)
    for i in range(m):
        xn[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@_jit
def _dot(sw, m, x):
    s = 0.0
    for i in range(x.shape[0]):
        s += sw[m, i] * x[i]
    return s


@_jit
def _step_switched(x, upper, h, sc, diag, lam_inv_rho2, blk, hear, heard, sw, owner, omegas,
                   xn, xs, ws):
    """RK4 over [t, t + h] with the switching times of Eq. (3) located (secant estimate,
    then up to 4 Newton iterations on s_m(tau)); x and upper updated in place."""
    n_sw = sw.shape[0]
    remaining = h
    xd = ws[5]
    for _ in range(64):
        _omegas(upper, owner, sc, omegas)
        _rk4(x, remaining, omegas, diag, lam_inv_rho2, blk, hear, heard, xn, ws)
        best = -1
        tau = math.inf
        for mm in range(n_sw):
            s0 = _dot(sw, mm, x)
            sn = _dot(sw, mm, xn)
            crossed = sn < 0.0 if upper[mm] else sn > 0.0
            if crossed:
                d = s0 - sn
                est = remaining * s0 / d if d != 0.0 else 0.0
                if not math.isfinite(est):
                    est = 0.0
                est = min(max(est, 0.0), remaining)
                if est < tau:
                    tau = est
                    best = mm
        if best < 0:
            for i in range(x.shape[0]):
                x[i] = xn[i]
            remaining = 0.0
            break
        m = best
        for _it in range(4):
            if tau > 0.0:
                _rk4(x, tau, omegas, diag, lam_inv_rho2, blk, hear, heard, xs, ws)
            else:
                for i in range(x.shape[0]):
                    xs[i] = x[i]
            cpg_rhs(xs, omegas, diag, lam_inv_rho2, blk, hear, heard, xd)
            sd = _dot(sw, m, xd)
            if sd == 0.0:
                break
            dtau = -_dot(sw, m, xs) / sd
            tau = min(max(tau + dtau, 0.0), remaining)
            if abs(dtau) < 1e-15:
                break
        if tau > 0.0:
            _rk4(x, tau, omegas, diag, lam_inv_rho2, blk, hear, heard, xs, ws)
            for i in range(x.shape[0]):
                x[i] = xs[i]
        upper[m] = not upper[m]
        remaining -= tau
        if remaining <= 0.0:
            break
    if remaining > 0.0:
        _omegas(upper, owner, sc, omegas)
        _rk4(x, remaining, omegas, diag, lam_inv_rho2, blk, hear, heard, xn, ws)
        for i in range(x.shape[0]):
            x[i] = xn[i]
        for mm in range(n_sw):
            upper[mm] = _dot(sw, mm, x) >= 0.0


@_jit
def pattern_from_offsets(offs, ref, rho, sc, hear, heard, amplitudes, lam_inv_rho2, ratio, blk,
                         cos_e, sin_e, offsets, sw, pot):
    """network._set_pattern: what derives from the edge offsets `offs` and the amplitudes rho
    in force (ref: the offsets' potentials, 0 at joints[0]): the coupling blocks, the common
    switching function and (amplitudes) lambda / rho^2 and rho_i / rho_j, in place."""
    n = rho.shape[0]
    k = sc[SC_K]
    if amplitudes:
        for i in range(n):
            lam_inv_rho2[i] = sc[SC_LAM] / (rho[i] * rho[i])
        for e in range(hear.shape[0]):
            ratio[e] = rho[hear[e]] / rho[heard[e]]
    for e in range(hear.shape[0]):
        off = offs[e]
        offsets[e] = off
        c = math.cos(off)
        s = math.sin(off)
        cos_e[e] = c
        sin_e[e] = s
        kr = k * ratio[e]
        blk[e, 0] = kr * c
        blk[e, 2] = kr * s
        blk[e, 1] = -(kr * s)
        blk[e, 3] = kr * c
    for i in range(n):
        pot[i] = ref[i]
    if sc[SC_COMMON] != 0.0:
        for i in range(n):
            sw[0, 2 * i] = -math.sin(ref[i]) / rho[i]
            sw[0, 2 * i + 1] = math.cos(ref[i]) / rho[i]


@_jit
def set_pattern(phi, rho, sc, hear, heard, amplitudes, lam_inv_rho2, ratio, blk, cos_e, sin_e,
                offsets, sw, pot):
    """pattern_from_offsets for the potentials phi in force (network._apply_in_force)."""
    offs = np.empty(hear.shape[0])
    for e in range(hear.shape[0]):
        offs[e] = phi[hear[e]] - phi[heard[e]]
    ref = np.empty(rho.shape[0])
    for i in range(rho.shape[0]):
        ref[i] = phi[i] - phi[0]
    pattern_from_offsets(offs, ref, rho, sc, hear, heard, amplitudes, lam_inv_rho2, ratio, blk,
                         cos_e, sin_e, offsets, sw, pot)


@_jit
def _advance_ramp(h, x, upper, sc, phi, phi_target, phi_rate, rho, rho_target, rho_rate, hear,
                  heard, lam_inv_rho2, ratio, blk, cos_e, sin_e, offsets, sw, pot):
    """network._advance_ramp: move the potentials and amplitudes in force by h and turn and
    scale each oscillator with them."""
    n = rho.shape[0]
    amplitudes = False
    for i in range(n):
        if rho_rate[i] != 0.0:
            amplitudes = True
    done = h >= sc[SC_RAMP_LEFT] * (1.0 - 1e-9)
    for i in range(n):
        if done:
            turn = phi_target[i] - phi[i]
            rho_new = rho_target[i]
            phi[i] = phi_target[i]
        else:
            turn = phi_rate[i] * h
            rho_new = rho[i] + rho_rate[i] * h
            phi[i] = phi[i] + turn
        c = math.cos(turn)
        s = math.sin(turn)
        if amplitudes:
            scale = rho_new / rho[i]
            c = scale * c
            s = scale * s
            rho[i] = rho_new
        x1 = x[2 * i]
        x2 = x[2 * i + 1]
        x[2 * i] = c * x1 - s * x2
        x[2 * i + 1] = s * x1 + c * x2
    if done:
        for i in range(n):
            phi_rate[i] = 0.0
            rho_rate[i] = 0.0
        sc[SC_RAMP_LEFT] = 0.0
    else:
        sc[SC_RAMP_LEFT] -= h
    set_pattern(phi, rho, sc, hear, heard, amplitudes, lam_inv_rho2, ratio, blk, cos_e, sin_e,
                offsets, sw, pot)
    if sc[SC_DELTA] != 0.0 and sc[SC_COMMON] == 0.0:
        for mm in range(sw.shape[0]):
            upper[mm] = _dot(sw, mm, x) >= 0.0


@_jit
def _floor_radius(x, rho, sc, pot):
    """While gliding, keep |x_i| >= rest fraction * rho_i, its phase kept (pot: the offsets'
    potentials, the phase where x_i = 0)."""
    for i in range(rho.shape[0]):
        x1 = x[2 * i]
        x2 = x[2 * i + 1]
        r = math.hypot(x1, x2)
        floor = sc[SC_REST] * rho[i]
        if r < floor:
            theta = math.atan2(x2, x1) if r > 0.0 else pot[i]
            x[2 * i] = floor * math.cos(theta)
            x[2 * i + 1] = floor * math.sin(theta)


@_jit
def cpg_outputs(x, upper, b, a, sc, diag, lam_inv_rho2, blk, hear, heard, owner, rho, phi_rate,
                rho_rate, omegas, xd, pos, vel):
    """network.outputs for identity patterns: pos = a + b + x_i1, vel its time derivative."""
    n = rho.shape[0]
    _omegas(upper, owner, sc, omegas)
    cpg_rhs(x, omegas, diag, lam_inv_rho2, blk, hear, heard, xd)
    lam = sc[SC_LAM]
    if sc[SC_SIGMA] <= 0.0 and sc[SC_REST] > 0.0:
        # at the rest floor the state moves along its circle: no inward radial velocity
        for i in range(n):
            x1 = x[2 * i]
            x2 = x[2 * i + 1]
            r = math.hypot(x1, x2)
            if r > 0.0 and r <= sc[SC_REST] * rho[i] * (1.0 + 1e-9):
                radial = (x1 * xd[2 * i] + x2 * xd[2 * i + 1]) / r
                inward = min(radial, 0.0) / r
                xd[2 * i] -= inward * x1
                xd[2 * i + 1] -= inward * x2
    ramping = sc[SC_RAMP_LEFT] > 0.0
    for i in range(n):
        x1 = x[2 * i]
        xd1 = xd[2 * i]
        if ramping:
            xd1 += (rho_rate[i] / rho[i]) * x1 - phi_rate[i] * x[2 * i + 1]
        pos[i] = a[i] + b[i] + x1
        vel[i] = xd1 - lam * b[i]


@_jit
def cpg_step(h, x, upper, b, a, sc, diag, lam_inv_rho2, blk, hear, heard, sw, owner, pot, phi,
             phi_target, phi_rate, rho, rho_target, rho_rate, ratio, cos_e, sin_e, offsets,
             omegas, xn, xs, ws):
    """network.step(h) (a, the biases, unused: the argument list of cpg_run). Returns OK, or
    NOT_FINITE with x and upper as they were."""
    m = x.shape[0]
    x_old = ws[6]
    n_sw = upper.shape[0]
    up_old = np.empty(n_sw, dtype=np.bool_)
    for i in range(m):
        x_old[i] = x[i]
    for i in range(n_sw):
        up_old[i] = upper[i]
    if sc[SC_DELTA] == 0.0:
        _omegas(upper, owner, sc, omegas)
        _rk4(x, h, omegas, diag, lam_inv_rho2, blk, hear, heard, xn, ws)
        for i in range(m):
            x[i] = xn[i]
    else:
        _step_switched(x, upper, h, sc, diag, lam_inv_rho2, blk, hear, heard, sw, owner, omegas,
                       xn, xs, ws)
    for i in range(m):
        if not math.isfinite(x[i]):
            for j in range(m):
                x[j] = x_old[j]
            for j in range(n_sw):
                upper[j] = up_old[j]
            return NOT_FINITE
    if sc[SC_SIGMA] <= 0.0 and sc[SC_REST] > 0.0:
        _floor_radius(x, rho, sc, pot)
    decay = math.exp(-sc[SC_LAM] * h)
    for i in range(b.shape[0]):
        b[i] *= decay
    if sc[SC_RAMP_LEFT] > 0.0:
        _advance_ramp(h, x, upper, sc, phi, phi_target, phi_rate, rho, rho_target, rho_rate,
                      hear, heard, lam_inv_rho2, ratio, blk, cos_e, sin_e, offsets, sw, pot)
    return OK


@_jit
def cpg_run(nsteps, h, x, upper, b, a, sc, diag, lam_inv_rho2, blk, hear, heard, sw, owner, pot,
            phi, phi_target, phi_rate, rho, rho_target, rho_rate, ratio, cos_e, sin_e, offsets,
            pos_out, vel_out):
    """outputs() then step(h), nsteps times, then outputs() once more: pos_out, vel_out
    (nsteps + 1, N) are the joint commands at t, t + h, ..., t + nsteps h, the last one
    with the parameters in force over the period (its left limit). Returns (steps done,
    status)."""
    n = rho.shape[0]
    m = x.shape[0]
    omegas = np.empty(n)
    xn = np.empty(m)
    xs = np.empty(m)
    ws = np.empty((7, m))
    for s in range(nsteps):
        cpg_outputs(x, upper, b, a, sc, diag, lam_inv_rho2, blk, hear, heard, owner, rho,
                    phi_rate, rho_rate, omegas, ws[5], pos_out[s], vel_out[s])
        st = cpg_step(h, x, upper, b, a, sc, diag, lam_inv_rho2, blk, hear, heard, sw, owner, pot,
                      phi, phi_target, phi_rate, rho, rho_target, rho_rate, ratio, cos_e, sin_e,
                      offsets, omegas, xn, xs, ws)
        if st != OK:
            return s, st
    cpg_outputs(x, upper, b, a, sc, diag, lam_inv_rho2, blk, hear, heard, owner, rho, phi_rate,
                rho_rate, omegas, ws[5], pos_out[nsteps], vel_out[nsteps])
    return nsteps, OK
