"""The Hopf oscillator of Dorothy and Chung, Eq. (1), and split-cycle frequency switching, Eq. (3).

State of oscillator i: x_i = (u_i - a_i, v_i) [rad], where u_i is the joint command
the oscillator drives (before the pattern layer) and a_i its bias. The right-hand
side, Eq. (1) without input:

    d/dt x = [[-lam (|x|^2/rho^2 - sigma), -Omega], [Omega, -lam (|x|^2/rho^2 - sigma)]] x

For sigma > 0 the limit cycle is the circle |x| = rho sqrt(sigma) (radius rho at
sigma = 1), travelled counter-clockwise at Omega: u = a + rho cos(theta),
v = rho sin(theta), theta = atan2(v, u - a). For sigma < 0 the origin (u = a) is a
globally stable fixed point (gliding).

Split-cycle by frequency switching, Eq. (3):

    Omega = omega - delta        if v > 0,
    Omega = omega + sigma_sc     if v < 0,   sigma_sc = delta omega / (omega - 2 delta).

The paper reuses the letter sigma for this frequency increment; here it is
`sigma_sc` so that it cannot be confused with the bifurcation parameter. The two
half-cycles then last pi / (omega - delta) and pi / (omega + sigma_sc), whose sum is
2 pi / omega exactly. This needs 0 <= delta < omega / 2 (sigma_sc > 0 and finite).

This module is numpy only (no rclpy): it is shared by the node and the in-process
loop.
"""
from __future__ import annotations

import math

import numpy as np


def split_cycle_sigma(omega_rad_s: float, delta_rad_s: float) -> float:
    """sigma_sc of Eq. (3): delta omega / (omega - 2 delta) [rad/s].

    Raises ValueError unless omega > 0 and 0 <= delta < omega / 2.
    """
    validate_split_cycle(omega_rad_s, delta_rad_s)
    return delta_rad_s * omega_rad_s / (omega_rad_s - 2.0 * delta_rad_s)


def validate_split_cycle(omega_rad_s: float, delta_rad_s: float) -> None:
    """Raise ValueError unless omega > 0 and 0 <= delta < omega / 2 (Eq. 3)."""
    if not (math.isfinite(omega_rad_s) and omega_rad_s > 0.0):
        raise ValueError(f'omega = {omega_rad_s!r} rad/s: must be finite and > 0')
    if not math.isfinite(delta_rad_s) or delta_rad_s < 0.0:
        raise ValueError(
            f'split-cycle delta = {delta_rad_s!r} rad/s: must be finite and >= 0 '
            '(0 = symmetric stroke)')
    if delta_rad_s >= 0.5 * omega_rad_s:
        raise ValueError(
            f'split-cycle delta = {delta_rad_s:.6g} rad/s must be < omega / 2 = '
            f'{0.5 * omega_rad_s:.6g} rad/s (Eq. 3: sigma_sc = delta omega / (omega - 2 delta) '
            'must be finite and > 0)')


def half_cycle_durations(omega_rad_s: float, delta_rad_s: float) -> tuple[float, float]:
    """Durations [s] of the v > 0 and v < 0 half-cycles under Eq. (3) on the limit cycle."""
    sigma_sc = split_cycle_sigma(omega_rad_s, delta_rad_s)
    return math.pi / (omega_rad_s - delta_rad_s), math.pi / (omega_rad_s + sigma_sc)


def switched_frequency(upper: np.ndarray, omega_rad_s: float, delta_rad_s: float) -> np.ndarray:
    """Omega of Eq. (3) per oscillator [rad/s].

    `upper` (bool array) is the half-cycle each oscillator is in (True: v > 0); it is
    the integrator's switching state, kept separately from v so that a switch found
    by event location is not undone by round-off (see `CpgNetwork.step`).
    """
    if delta_rad_s == 0.0:
        return np.full(upper.shape, omega_rad_s)
    sigma_sc = split_cycle_sigma(omega_rad_s, delta_rad_s)
    return np.where(upper, omega_rad_s - delta_rad_s, omega_rad_s + sigma_sc)


def hopf_rhs(x: np.ndarray, rho: np.ndarray, sigma: float, omega_rad_s: np.ndarray | float,
             lam: float) -> np.ndarray:
    """f(x; rho, sigma) of Eq. (1), vectorized.

    x: (N, 2) states (u - a, v) [rad]; rho: (N,) radii [rad]; sigma: bifurcation
    parameter; omega_rad_s: scalar or (N,) frequencies Omega [rad/s]; lam: lambda
    [1/s]. Returns (N, 2) [rad/s].
    """
    x1 = x[:, 0]
    x2 = x[:, 1]
    radial = -lam * ((x1 * x1 + x2 * x2) / (rho * rho) - sigma)
    out = np.empty_like(x)
    out[:, 0] = radial * x1 - omega_rad_s * x2
    out[:, 1] = omega_rad_s * x1 + radial * x2
    return out
