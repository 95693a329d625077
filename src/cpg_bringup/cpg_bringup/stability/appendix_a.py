"""The simplified longitudinal model of Appendix A (Eq. 23-32), as an analysis model.

State (V, alpha, q, theta): airspeed [m/s], body angle of attack [rad], pitch rate
[rad/s], pitch angle [rad]; Eq. (24) with X, Z the body-axis forces of both wings
(the paper writes them for one wing; the symmetric pair doubles them).

Exosystem, Eq. (23): phi = A sin(w t), psi = B sin(w t + Delta) + psi_0,
theta_w = C cos(w t) + theta_0. The paper prints "psi = B sin w t + Delta"; since
Delta is the lead-lag phase it feeds back through (Eq. 32), it is read here as a
phase inside the sine. Biases psi_0, theta_0 default to the full model's (-5, 0 deg).

Choices where the appendix is loose (docs/stability.md):
* Eq. (27) as printed: beta_w = atan2(V sin alpha + r phi_dot, V cos alpha + r psi_dot),
  alpha_w = beta_w + theta_w (Eq. 28), V_w^2 the squared sum of the same components.
* Eq. (30) takes lift and drag "in the linear range"; a drag linear in alpha_w can
  turn negative, so both coefficients are Dickinson's curves (Eq. 6) evaluated at
  the one center-of-pressure point, which is what assumption 2 needs (one alpha).
* Eq. (31): moment arm r (sin psi cos phi, cos phi cos psi, -sin phi) + d; the pitching
  moment of a force (X, 0, Z) is M = r_z X - r_x Z per wing.
* Feedback, Eq. (32): Delta = Delta_0 - K theta - K_q q (the full model's Eq. 19 law),
  other inputs fixed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81


@dataclass(frozen=True)
class AppendixAParams:
    mass_kg: float = 0.3
    iyy_kg_m2: float = 0.0012
    air_density: float = 1.225
    span_m: float = 0.32
    chord_m: float = 0.15
    r_cp_m: float = 0.75 * 0.32          # center-of-pressure radius (assumption 1)
    d_m: tuple = (0.0, 0.03, -0.02)      # c.g. -> wing root, FRD (x, y, z)
    amp_flap: float = math.radians(50.0)       # A
    amp_lead_lag: float = math.radians(15.0)   # B
    amp_pitch: float = math.radians(30.0)      # C
    bias_lead_lag: float = math.radians(-5.0)
    bias_pitch: float = 0.0
    frequency_hz: float = 9.0
    delta0: float = math.radians(-90.0)
    k_theta: float = 0.0
    k_q: float = 0.0

    @property
    def area_m2(self) -> float:
        return self.span_m * self.chord_m

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.frequency_hz


def dickinson(alpha):
    """Eq. (6): C_L, C_D at alpha [rad]."""
    cl = 0.225 + 1.58 * np.sin(2.13 * alpha - math.radians(7.2))
    cd = 1.92 - 1.55 * np.cos(2.04 * alpha - math.radians(9.82))
    return cl, cd


def rhs(t: float, x: np.ndarray, p: AppendixAParams) -> np.ndarray:
    """Eq. (24)-(31): d/dt (V, alpha, q, theta)."""
    V, alpha, q, theta = x
    w = p.omega
    delta = p.delta0 - p.k_theta * theta - p.k_q * q                  # Eq. (32)
    phi = p.amp_flap * math.sin(w * t)                                # Eq. (23)
    phi_dot = p.amp_flap * w * math.cos(w * t)
    psi = p.amp_lead_lag * math.sin(w * t + delta) + p.bias_lead_lag
    psi_dot = p.amp_lead_lag * w * math.cos(w * t + delta)
    theta_w = p.amp_pitch * math.cos(w * t) + p.bias_pitch
    r = p.r_cp_m
    vx = V * math.cos(alpha) + r * psi_dot
    vz = V * math.sin(alpha) + r * phi_dot
    beta = math.atan2(vz, vx)                                         # Eq. (27)
    alpha_w = beta + theta_w                                          # Eq. (28)
    cl, cd = dickinson(alpha_w)
    qdyn = 0.5 * p.air_density * (vx * vx + vz * vz) * p.area_m2      # Eq. (30)
    L, D = qdyn * cl, qdyn * cd
    sb, cb = math.sin(beta), math.cos(beta)
    X1 = math.cos(psi) * (-D * cb - L * sb) + math.sin(psi) * math.sin(phi) * (D * sb - L * cb)
    Z1 = math.cos(phi) * (D * sb - L * cb)                            # Eq. (29)
    dx, _, dz = p.d_m
    rx = r * math.sin(psi) * math.cos(phi) + dx                       # Eq. (31)
    rz = -r * math.sin(phi) + dz
    X, Z = 2.0 * X1, 2.0 * Z1
    M = 2.0 * (rz * X1 - rx * Z1)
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
    T = 1.0 / p.frequency_hz
    t_eval = np.arange(0.0, duration_s, T / samples_per_beat)
    sol = solve_ivp(rhs, (0.0, duration_s), np.asarray(x0, float), args=(p,), t_eval=t_eval,
                    rtol=1e-8, atol=1e-10, method='DOP853')
    return sol.t, sol.y.T
