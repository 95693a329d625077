"""The simplified longitudinal model of Appendix A (Eq. 23-32), as an analysis model.

State x = (V, alpha, q, theta): airspeed [m/s], body angle of attack [rad], pitch rate
[rad/s], pitch angle [rad], body FRD axes (alpha > 0: the air comes from below the
nose; theta > 0: nose up). Eq. (24) with X, Z, M the body-axis forces and pitching
moment of both wings (the paper writes them for one wing; the symmetric pair doubles
them; a left wing mirrored in the x-z plane gives the same X, Z and M_y).

Exosystem, Eq. (23), with the phase offset `exo_phase` of the time origin:
    phi = A sin(w t) + phi_0,  theta_w = C cos(w t) + theta_0,
    psi = B sin(w t + Delta) + psi_0.
The paper prints "psi = B sin w t + Delta"; since Delta is the lead-lag phase it feeds
back through (Eq. 32), it is read as a phase inside the sine. The pitch leads the flap
by 90 deg (Delta_21) and the lead-lag by Delta = Delta_21 + Delta_32, as the full
model's CPG makes them (measured on its orbits: amplitudes within 2 %, phases within
1 deg, docs/stability.md). psi_dot is the exosystem's rate at the current Delta
(B w cos(...)): the feedback moves the phase, not the rate.

Sign of Eq. (27)-(28), an erratum. Eq. (26) gives the wing-axis velocity of the c.p.
point, V_wz = V sin alpha - r phi_dot (z down), and Eq. (29) is Eq. (9) with the
incidence of Eq. (5), beta_w = atan(-V_wz / V_wx), and drag along (-cos b, +sin b).
Eq. (27) as printed, atan((V sin alpha + r phi_dot) / ...), flips the sign of the
alpha term against Eq. (5) and Eq. (28)'s alpha_w = beta_w + theta_w flips it back
for alpha but not for phi_dot: a downstroke (phi_dot < 0) would then lower the angle
of attack, and the same beta_w in Eq. (29) tilts lift and drag the wrong way
(drag pointing down-stream-downward, lift backward). Used here, consistently with
Eq. (5), (9) and (26) and with the full model:
    beta_w = atan2(r phi_dot - V_s sin(alpha_s), V_s cos(alpha_s) + r psi_dot),
    alpha_w = theta_w - beta_w,
where alpha_s = alpha + Theta_s is the angle of attack of the stroke plane
(Theta_s = 0 in the appendix as printed).

Extensions toward the full vehicle, each off by default (the defaults keep the two span
stations below, R/sqrt(3) for the flow and 0.64 R for the arm; r_alpha_m = None puts
both at r_cp as the appendix prints):
* stroke_plane_angle_rad Theta_s: the stroke frame pitched nose-up from the body
  (Table 1: 20 deg). The flow enters at alpha + Theta_s; Eq. (29)'s forces and
  Eq. (31)'s arm are rotated by T_bs = Rot_y(Theta_s).
* c_m0: the chord-wise moment of Eq. (13) at the c.p. point,
  M_0 = 1/2 rho V_w^2 S c c_m0, about the wing's y axis, whose body y component is
  cos(phi) cos(psi) M_0.
* rotational_lift: Eq. (8) at the c.p. point, with alpha_dot ~ theta_w_dot.
* body_rate_in_flow: the c.p. point's velocity includes q x r (pitch damping); the
  appendix drops it ("the body angular velocity is low").
Lift and drag, Eq. (30): "in the linear range" as printed would let a drag linear in
alpha_w turn negative; Dickinson's curves (Eq. 6) at the single c.p. point are used,
which is what assumption 2 needs (one alpha_w). The small-angle form of Eq. (26)
(cos phi = cos psi = 1 in the flow) is kept, as the appendix does.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .floquet import floquet
from .newton import damped_newton

G = 9.81
#: Moment arm of the one c.p. point as a fraction of the span: the full vehicle's
#: force-weighted spanwise c.p. on its 6 m/s trim orbit (docs/stability.md).
R_CP_FRACTION = 0.64
#: Flow station as a fraction of the span: the radius of the second moment of area.
R_ALPHA_FRACTION = 1.0 / math.sqrt(3.0)


@dataclass(frozen=True)
class AppendixAParams:
    """Parameters of the Appendix A model, SI units and radians.

    Defaults: Table 1 and config/vehicle.yaml (the full vehicle). Two span stations
    (assumption 2 of Appendix A: "in general, there is no reason for these points to
    coincide"):
    * r_alpha_m = R / sqrt(3), where the flow, alpha_w and the dynamic pressure are
      taken: the radius of the second moment of a uniform wing's area, at which one
      point carries the flapping-induced dynamic pressure of the whole blade
      (R r^2 = integral of r^2 dr).
    * r_cp_m = 0.64 R, the moment arm (assumption 1): the full vehicle's force-weighted
      spanwise center of pressure, sum r |dF| / sum |dF| over its 20 blade elements
      and one wingbeat, measured on the 6 m/s trim orbit (0.640 R; docs/stability.md).
    r_alpha_m = None puts the flow at r_cp_m (the appendix's "we assume they do").
    """

    mass_kg: float = 0.3
    iyy_kg_m2: float = 0.0012
    air_density: float = 1.225
    span_m: float = 0.32
    chord_m: float = 0.15
    r_cp_m: float = R_CP_FRACTION * 0.32    # center-of-pressure radius (assumption 1)
    r_alpha_m: float | None = R_ALPHA_FRACTION * 0.32   # flow station (assumption 2)
    d_m: tuple = (0.0, 0.03, -0.02)         # c.g. -> right wing root, FRD (x, y, z) [m]
    amp_flap: float = math.radians(50.0)       # A
    amp_lead_lag: float = math.radians(15.0)   # B
    amp_pitch: float = math.radians(30.0)      # C
    bias_flap: float = 0.0
    bias_lead_lag: float = math.radians(-5.0)
    bias_pitch: float = 0.0
    frequency_hz: float = 9.0
    delta0: float = math.radians(-90.0)     # Delta at theta = q = 0 (Delta_21 + Delta_0)
    k_theta: float = 0.0                    # Eq. (32): Delta = delta0 - K theta - K_q q
    k_q: float = 0.0
    theta_ref: float = 0.0                  # zero point of the pitch feedback [rad]
    delta_limit: float = math.inf           # |K theta + K_q q| saturation [rad]
    exo_phase: float = 0.0                  # w t of the exosystem at t = 0 [rad]
    stroke_plane_angle_rad: float = 0.0     # Theta_s (extension; 0 in Appendix A)
    c_m0: float = 0.0                       # Eq. (13) moment coefficient (extension)
    rotational_lift: bool = False           # Eq. (8) (extension)
    x0_hat: float = 0.25                    # pitch axis along the chord, Eq. (8)
    body_rate_in_flow: bool = False         # q x r in the c.p. velocity (extension)
    small_angle: bool = True                # Eq. (27)'s flow; False: exact Eq. (4) flow

    def __post_init__(self):
        for name in ('mass_kg', 'iyy_kg_m2', 'span_m', 'chord_m', 'frequency_hz'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'AppendixAParams.{name} = {getattr(self, name)} must be > 0')
        for name in ('r_cp_m', 'r_alpha_m'):
            r = getattr(self, name)
            if r is not None and not 0.0 < r <= self.span_m:
                raise ValueError(f'{name} = {r} must lie on the wing (0, {self.span_m}]')

    @property
    def area_m2(self) -> float:
        return self.span_m * self.chord_m

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.frequency_hz

    def replace(self, **kw) -> 'AppendixAParams':
        return dataclasses.replace(self, **kw)

    @classmethod
    def from_vehicle(cls, vehicle, settings, frequency_hz: float, extended: bool = True,
                     **kw) -> 'AppendixAParams':
        """The analysis model of the full vehicle (cpg_flight_sim VehicleParams) flown with
        the controller settings (cpg_controller ControllerSettings) at frequency_hz.

        Same mass, I_yy, air density, wing geometry and root offset as the full model;
        Delta = Delta_21 + Delta_0 - K (theta - theta_ref) - K_q q (Eq. 19, Delta_21 =
        90 deg).
        extended: also the full vehicle's Theta_s, c_m0, rotational lift and pitch
        damping (False: Appendix A as printed, with the sign erratum fixed)."""
        w, a = vehicle.wing, vehicle.aero
        base = dict(
            mass_kg=vehicle.mass_kg, iyy_kg_m2=float(vehicle.inertia[1, 1]),
            air_density=a.air_density_kg_m3, span_m=w.span_m, chord_m=w.chord_m,
            r_cp_m=R_CP_FRACTION * w.span_m, r_alpha_m=R_ALPHA_FRACTION * w.span_m,
            d_m=tuple(w.root_offset_m),
            amp_flap=settings.amp_flap, amp_lead_lag=settings.amp_lead_lag,
            amp_pitch=settings.amp_pitch, bias_flap=settings.bias_flap,
            bias_lead_lag=settings.bias_lead_lag, bias_pitch=settings.bias_pitch,
            frequency_hz=frequency_hz, delta0=settings.delta_nominal + settings.delta0,
            k_theta=settings.k_theta, k_q=settings.k_q, theta_ref=settings.theta_ref,
            delta_limit=settings.delta32_limit,
            x0_hat=a.x0_hat)
        if extended:
            base.update(stroke_plane_angle_rad=w.stroke_plane_angle_rad, c_m0=a.c_m0,
                        rotational_lift=a.rotational_lift, body_rate_in_flow=True,
                        small_angle=False)
        base.update(kw)
        return cls(**base)


def dickinson(alpha):
    """Eq. (6): C_L, C_D at alpha [rad]."""
    cl = 0.225 + 1.58 * np.sin(2.13 * alpha - math.radians(7.2))
    cd = 1.92 - 1.55 * np.cos(2.04 * alpha - math.radians(9.82))
    return cl, cd


def wing_motion(t: float, delta: float, p: AppendixAParams):
    """Eq. (23): (phi, phi_dot, psi, psi_dot, theta_w, theta_w_dot) [rad, rad/s] at t."""
    w = p.omega
    s = w * t + p.exo_phase
    return (p.amp_flap * math.sin(s) + p.bias_flap, p.amp_flap * w * math.cos(s),
            p.amp_lead_lag * math.sin(s + delta) + p.bias_lead_lag,
            p.amp_lead_lag * w * math.cos(s + delta),
            p.amp_pitch * math.cos(s) + p.bias_pitch, -p.amp_pitch * w * math.sin(s))


def lead_lag_phase(theta: float, q: float, p: AppendixAParams) -> float:
    """Eq. (32) as the full model's Eq. (19):
    Delta = delta0 - sat(K (theta - theta_ref) + K_q q) [rad]."""
    return p.delta0 + float(np.clip(-p.k_theta * (theta - p.theta_ref) - p.k_q * q,
                                    -p.delta_limit, p.delta_limit))


def forces(V: float, alpha: float, q: float, motion, p: AppendixAParams):
    """Eq. (26)-(31) for both wings: (X, Z, M) [N, N, N m], body FRD, about the c.g.

    motion: the six numbers of `wing_motion`. See the module docstring for the sign of
    Eq. (27)-(28) and the extensions."""
    phi, phi_dot, psi, psi_dot, theta_w, theta_w_dot = motion
    r = p.r_cp_m
    ra = r if p.r_alpha_m is None else p.r_alpha_m
    ts = p.stroke_plane_angle_rad
    cts, sts = math.cos(ts), math.sin(ts)
    sf, cf, sp, cp = math.sin(phi), math.cos(phi), math.sin(psi), math.cos(psi)
    dx, _, dz = p.d_m
    # Eq. (31): c.p. arm, stroke axes then body axes (T_bs = Rot_y(Theta_s)).
    ax_s, az_s = r * sp * cf, -r * sf
    rx = cts * ax_s + sts * az_s + dx
    rz = -sts * ax_s + cts * az_s + dz
    u, w = V * math.cos(alpha), V * math.sin(alpha)
    if p.body_rate_in_flow:             # velocity of the flow point: v + q x r
        bx = cts * ra * sp * cf - sts * ra * sf + dx
        bz = -sts * ra * sp * cf - cts * ra * sf + dz
        u, w = u + q * bz, w - q * bx
    us, ws = cts * u - sts * w, sts * u + cts * w          # T_sb v_b
    # Eq. (26)-(28) with the sign erratum fixed: small angles (the appendix) or the
    # exact wing-axis velocity T_ws v_s + omega_w x (0, r, 0) of Eq. (4).
    if p.small_angle:
        vx = us + ra * psi_dot
        vz = ws - ra * phi_dot
    else:
        vx = us * cp + ra * psi_dot * cf
        vz = us * sp * sf + ws * cf - ra * phi_dot
    beta = math.atan2(-vz, vx)
    alpha_w = theta_w - beta
    alpha_w = (alpha_w + math.pi) % (2.0 * math.pi) - math.pi
    cl, cd = dickinson(alpha_w)
    vw2 = vx * vx + vz * vz
    qs = 0.5 * p.air_density * vw2 * p.area_m2                 # Eq. (30)
    L, D = qs * cl, qs * cd
    if p.rotational_lift:                                       # Eq. (8)
        L += (0.5 * p.air_density * 2.0 * math.pi * (0.75 - p.x0_hat) * p.chord_m * p.area_m2
              * math.sqrt(vw2) * theta_w_dot)
    sb, cb = math.sin(beta), math.cos(beta)
    fwx, fwz = -D * cb - L * sb, D * sb - L * cb                # Eq. (9)
    xs = cp * fwx + sp * sf * fwz                               # Eq. (29)
    zs = cf * fwz
    X1 = cts * xs + sts * zs
    Z1 = -sts * xs + cts * zs
    M1 = rz * X1 - rx * Z1                                      # (r x F)_y
    if p.c_m0:                                                  # Eq. (13), body y part
        M1 += qs * p.chord_m * p.c_m0 * cf * cp
    return 2.0 * X1, 2.0 * Z1, 2.0 * M1


def rhs(t: float, x: np.ndarray, p: AppendixAParams) -> np.ndarray:
    """Eq. (24): d/dt (V, alpha, q, theta), the exosystem Eq. (23) with feedback Eq. (32)."""
    V, alpha, q, theta = x
    delta = lead_lag_phase(theta, q, p)
    X, Z, M = forces(V, alpha, q, wing_motion(t, delta, p), p)
    gamma = theta - alpha
    V_dot = (X * math.cos(alpha) + Z * math.sin(alpha)) / p.mass_kg - G * math.sin(gamma)
    alpha_dot = (q - (X * math.sin(alpha) - Z * math.cos(alpha)) / (p.mass_kg * V)
                 + G / V * math.cos(gamma))
    return np.array([V_dot, alpha_dot, M / p.iyy_kg_m2, q])


def period_map(p: AppendixAParams, rtol: float = 1e-9, atol: float = 1e-11):
    """The stroboscopic map over one wingbeat T = 1/f (the exosystem is periodic in t)."""
    T = 1.0 / p.frequency_hz

    def P(x):
        sol = solve_ivp(rhs, (0.0, T), np.asarray(x, float), args=(p,), rtol=rtol, atol=atol,
                        method='DOP853')
        if not sol.success:
            raise RuntimeError(f'Appendix A integration failed: {sol.message}')
        return sol.y[:, -1]
    return P


def simulate(p: AppendixAParams, x0, duration_s: float, samples_per_beat: int = 40):
    """(t, x) over duration_s, samples_per_beat samples per wingbeat."""
    T = 1.0 / p.frequency_hz
    t_eval = np.arange(0.0, duration_s, T / samples_per_beat)
    sol = solve_ivp(rhs, (0.0, duration_s), np.asarray(x0, float), args=(p,), t_eval=t_eval,
                    rtol=1e-8, atol=1e-10, method='DOP853')
    if not sol.success:
        raise RuntimeError(f'Appendix A integration failed: {sol.message}')
    return sol.t, sol.y.T


def _rhs_with_path(t, y, p):
    """rhs plus the flight path: d/dt (horizontal distance, altitude) = V (cos, sin) gamma."""
    out = np.empty(6)
    out[:4] = rhs(t, y[:4], p)
    gamma = y[3] - y[1]
    out[4], out[5] = y[0] * math.cos(gamma), y[0] * math.sin(gamma)
    return out


def beat(p: AppendixAParams, x, rtol: float = 1e-10):
    """One wingbeat from x at t = 0: (x after the beat (4,), means).

    means: climb_m_s and speed_m_s (horizontal), from the flight path over the beat
    [m/s], and pitch_rad, the beat mean of theta (trapezoid on 65 samples).
    Raises RuntimeError if the integration fails."""
    T = 1.0 / p.frequency_hz
    y0 = np.concatenate([np.asarray(x, float), [0.0, 0.0]])
    sol = solve_ivp(_rhs_with_path, (0.0, T), y0, args=(p,), rtol=rtol, atol=rtol * 1e-2,
                    method='DOP853', dense_output=True)
    if not sol.success:
        raise RuntimeError(f'Appendix A integration failed: {sol.message}')
    y = sol.y[:, -1]
    tt = np.linspace(0.0, T, 65)
    th = sol.sol(tt)[3]
    return y[:4], dict(climb_m_s=float(y[5] / T), speed_m_s=float(y[4] / T),
                       pitch_rad=float(np.trapezoid(th, tt) / T))


def _safe_map(p: AppendixAParams, rtol: float = 1e-10):
    """period_map that returns NaN instead of raising, and once the state runs away
    (V outside (0.3, 60) m/s, |q| > 200 rad/s: a tumble), for Newton's trial steps."""
    P = period_map(p, rtol=rtol, atol=rtol * 1e-2)

    def f(x):
        x = np.asarray(x, float)
        if not (np.all(np.isfinite(x)) and 0.3 < x[0] < 60.0 and abs(x[2]) < 200.0):
            return np.full(4, np.nan)
        try:
            return P(x)
        except RuntimeError:
            return np.full(4, np.nan)
    return f


EPS = np.array([1e-6, 1e-7, 1e-6, 1e-7])   # finite-difference steps of (V, alpha, q, theta)


def multipliers(p: AppendixAParams, x: np.ndarray):
    """Floquet multipliers of the orbit through x (central differences of the period
    map): (mu sorted by modulus, largest first, eigenvectors as columns)."""
    r = floquet(_safe_map(p), np.asarray(x, float), EPS)
    return r.multipliers, r.vectors


def liouville_product(p: AppendixAParams, x: np.ndarray, samples: int = 400) -> float:
    """exp of the integral over one beat of trace(df/dx) along the orbit through x.

    By Liouville's formula this is det(monodromy), the product of the multipliers:
    an independent check of the finite-difference multipliers."""
    T = 1.0 / p.frequency_hz
    sol = solve_ivp(rhs, (0.0, T), np.asarray(x, float), args=(p,), rtol=1e-11, atol=1e-13,
                    method='DOP853', dense_output=True)
    tt = np.linspace(0.0, T, samples + 1)
    tr = np.empty(tt.size)
    for k, t in enumerate(tt):
        y = sol.sol(t)
        tr[k] = sum((rhs(t, y + e, p)[j] - rhs(t, y - e, p)[j]) / (2.0 * e[j])
                    for j, e in enumerate(np.diag(EPS)))
    # Simpson's rule (samples even): the trace is smooth along the orbit.
    h = T / samples
    integral = h / 3.0 * (tr[0] + tr[-1] + 4.0 * tr[1:-1:2].sum() + 2.0 * tr[2:-1:2].sum())
    return float(math.exp(integral))


@dataclass(frozen=True)
class AppendixOrbit:
    """A periodic orbit of the Appendix A model: x at t = 0 (exosystem phase exo_phase),
    the parameters it was found with (frequency and delta0 included), the beat means,
    |P(x) - x| (inf norm), the multipliers and Liouville's product."""

    converged: bool
    message: str
    params: AppendixAParams
    x: np.ndarray
    residual: float
    means: dict
    multipliers: np.ndarray
    liouville: float = math.nan
    iterations: int = 0

    def as_dict(self) -> dict:
        mu = [[float(m.real), float(m.imag)] for m in self.multipliers]
        return dict(converged=self.converged, message=self.message, x=self.x.tolist(),
                    frequency_hz=self.params.frequency_hz,
                    delta_deg=math.degrees(self.params.delta0), residual=self.residual,
                    means=self.means, multipliers=mu,
                    mu_max=float(np.max(np.abs(self.multipliers))) if mu else math.nan,
                    product=float(abs(np.prod(self.multipliers))) if mu else math.nan,
                    liouville=self.liouville, iterations=self.iterations)


def _newton(F, y, eps, tol, max_iter, scale=None):
    """`newton.damped_newton` as the Appendix A orbits take it: forward differences, ten
    halvings at most, stop when none lowers the residual; scale(step) -> factor <= 1 caps
    a step. Returns (y, residual, iterations)."""
    r = damped_newton(F, y, eps, tol=tol, max_iter=max_iter, backtracks=10, rcond=1e-12,
                      limit_step=scale)
    return r.x, r.residual, r.iterations


def _finish(p, x, res, it, tol, what):
    ok = bool(np.isfinite(res) and res < tol)
    if not ok:
        return AppendixOrbit(False, f'{what}: not converged, residual {res:.3g} after {it} '
                             'Newton iterations', p, np.asarray(x, float), res, {},
                             np.zeros(0), iterations=it)
    _, means = beat(p, x)
    mu, _ = multipliers(p, x)
    return AppendixOrbit(True, f'{what}: converged in {it} Newton iterations', p,
                         np.asarray(x, float), res, means, mu, liouville_product(p, x), it)


def find_orbit(p: AppendixAParams, x0, tol: float = 1e-9, max_iter: int = 10) -> AppendixOrbit:
    """The periodic orbit at p's own frequency and delta0: Newton on P(x) - x from x0."""
    P = _safe_map(p)
    x, res, it = _newton(lambda x: P(x) - x, np.asarray(x0, float), EPS, tol, max_iter)
    return _finish(p, x, res, it, tol, 'orbit at the same f, Delta')


def matched_orbit(p: AppendixAParams, x0, speed_m_s: float, climb_m_s: float = 0.0,
                  tol: float = 1e-9, max_iter: int = 15) -> AppendixOrbit:
    """The orbit with the given mean horizontal speed and climb rate [m/s] (a trim for
    climb 0): Newton on (x, f, delta0) for P(x) = x and the two beat means, starting
    from x0 and p's frequency and delta0 (the full model's trim, Section IV)."""
    eps = np.concatenate([EPS, [1e-6, 1e-7]])          # f [Hz], delta0 [rad]

    def F(y):
        q = p.replace(frequency_hz=y[4], delta0=y[5])
        if not (0.3 < y[0] < 60.0 and abs(y[2]) < 200.0 and 1.0 < y[4] < 30.0):
            return np.full(6, np.nan)
        try:
            xe, m = beat(q, y[:4])
        except RuntimeError:
            return np.full(6, np.nan)
        return np.concatenate([xe - y[:4], [m['climb_m_s'] - climb_m_s,
                                            m['speed_m_s'] - speed_m_s]])

    def cap(step):          # at most 0.5 Hz and 10 deg of delta0 per step
        return min(1.0, 0.5 / max(abs(step[4]), 1e-12), 0.175 / max(abs(step[5]), 1e-12))

    y0 = np.concatenate([np.asarray(x0, float), [p.frequency_hz, p.delta0]])
    y, res, it = _newton(F, y0, eps, tol, max_iter, scale=cap)
    q = p.replace(frequency_hz=float(y[4]), delta0=float(y[5]))
    return _finish(q, y[:4], res, it, tol, 'orbit at the matched speed and climb')


def exo_phase_of_cpg(flap_state) -> float:
    """The exosystem phase w t of Eq. (23) at a full-model section from its flap
    oscillator's state (u - a, v) = rho (cos s, sin s): flap = a + rho cos s
    = A sin(s + pi/2), so w t = s + pi/2 [rad]."""
    return math.atan2(flap_state[1], flap_state[0]) + 0.5 * math.pi
