"""The pattern layer of the two-layer CPG (Dorothy and Chung, Section II.B, Fig. 3-4).

The rhythm layer (coupled Hopf oscillators) gives each joint a state x = (x1, v) on
a circle of radius r = |x| at phase theta = atan2(v, x1). A pattern is a smooth map of
that circle to the joint waveform:

    position = a + r W(theta),   W 2 pi-periodic,

so that a joint at rest (r -> 0, gliding) sits at its bias whatever its pattern. The
commanded velocity is the exact chain rule, with r' and theta' from the ODE right-hand
side x' (not finite differences):

    r' = (x1 x1' + v v') / r,   theta' = (x1 v' - v x1') / r^2,
    velocity = r' W(theta) + r W'(theta) theta'.

Patterns:

* `IdentityPattern`: W = cos theta, position = a + x1: the plain sinusoid (one-layer CPG).
* `SplitCyclePattern`: W = cos psi(theta) with a phase warp psi that spends the fraction
  `first_half_fraction` f of the period in the half-cycle sin psi > 0 (the half that
  Eq. 3 runs at omega - delta). This is the second method of Fig. 4: split-cycle made by
  the pattern layer while the oscillator runs at constant omega.
  `smooth=True` (default): theta(psi) = psi - c (1 - cos psi), c = pi (1 - 2 f) / 2, a
  C-infinity diffeomorphism of the circle for |c| < 1, i.e. f in (0.1817, 0.8183);
  psi(theta) is found by Newton's method. `smooth=False`: psi piecewise linear in theta,
  which reproduces Eq. (3)'s limit-cycle waveform exactly (cos of a piecewise-linear
  phase), kink in the velocity included.
  `SplitCyclePattern.from_delta(omega, delta)` sets f = omega / (2 (omega - delta)), the
  fraction Eq. (3) gives, so the two methods have the same half-stroke durations
  pi / (omega - delta) and pi / (omega + sigma_sc) at that omega.
* `FourierPattern`: a user-given periodic waveform,
  W = c_0 + sum_n (c_n cos n theta + s_n sin n theta). Normalize it so that max |W| = 1
  if rho is to remain the amplitude.

Numpy only (no rclpy).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

TWO_PI = 2.0 * math.pi
SMOOTH_FRACTION_RANGE = ((math.pi - 2.0) / TWO_PI, (math.pi + 2.0) / TWO_PI)


class Pattern:
    """Base class: `waveform(theta) -> (W, dW/dtheta)`, arrays shaped like theta."""

    identity = False

    def waveform(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def scalar(self, theta: float) -> tuple[float, float]:
        """`waveform` for one angle [rad] in floats; default: through `waveform`."""
        w, dw = self.waveform(np.array([theta]))
        return float(w[0]), float(dw[0])

    def to_mapping(self) -> dict:
        raise NotImplementedError


@dataclass(frozen=True)
class IdentityPattern(Pattern):
    """W = cos theta: the joint follows the oscillator's first state (u = x1 + a)."""

    identity = True

    def waveform(self, theta):
        return np.cos(theta), -np.sin(theta)

    def scalar(self, theta: float) -> tuple[float, float]:
        return math.cos(theta), -math.sin(theta)

    def to_mapping(self):
        return {'type': 'identity'}


@dataclass(frozen=True)
class SplitCyclePattern(Pattern):
    """Split-cycle by phase warping (Fig. 4, second method); see the module docstring.

    first_half_fraction: fraction of the period spent with sin psi > 0 (the v > 0 half
    of Eq. 3, position decreasing from a + r to a - r). 0.5 is the sinusoid.
    """

    first_half_fraction: float = 0.5
    smooth: bool = True

    def __post_init__(self):
        f = float(self.first_half_fraction)
        lo, hi = SMOOTH_FRACTION_RANGE if self.smooth else (0.0, 1.0)
        if not (math.isfinite(f) and lo < f < hi):
            raise ValueError(
                f'split-cycle pattern first_half_fraction = {self.first_half_fraction!r}: '
                f'must be in ({lo:.4f}, {hi:.4f})'
                + (' for the smooth warp (use smooth: false for a wider range)'
                   if self.smooth else ''))
        object.__setattr__(self, 'first_half_fraction', f)

    @classmethod
    def from_delta(cls, omega_rad_s: float, delta_rad_s: float, smooth: bool = True):
        """The fraction Eq. (3) gives: (pi / (omega - delta)) / (2 pi / omega)."""
        from .hopf import validate_split_cycle
        validate_split_cycle(omega_rad_s, delta_rad_s)
        return cls(omega_rad_s / (2.0 * (omega_rad_s - delta_rad_s)), smooth)

    @property
    def c(self) -> float:
        return math.pi * (1.0 - 2.0 * self.first_half_fraction) / 2.0

    def warp(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """psi(theta) in [0, 2 pi) and dpsi/dtheta."""
        th = np.mod(theta, TWO_PI)
        f = self.first_half_fraction
        if not self.smooth:
            first = th < TWO_PI * f
            slope = np.where(first, 0.5 / f, 0.5 / (1.0 - f))
            psi = np.where(first, th * slope, math.pi + (th - TWO_PI * f) * slope)
            return psi, slope
        c = self.c
        psi = th.copy()
        for _ in range(30):
            g = psi - c * (1.0 - np.cos(psi)) - th
            dg = 1.0 - c * np.sin(psi)
            step = g / dg
            psi = np.clip(psi - step, 0.0, TWO_PI)
            if np.all(np.abs(step) < 1e-14):
                break
        return psi, 1.0 / (1.0 - c * np.sin(psi))

    def waveform(self, theta):
        psi, dpsi = self.warp(theta)
        return np.cos(psi), -np.sin(psi) * dpsi

    def scalar(self, theta: float) -> tuple[float, float]:
        """`waveform` for one angle, in plain floats (the network's per-step path)."""
        th = theta % TWO_PI
        f = self.first_half_fraction
        if not self.smooth:
            if th < TWO_PI * f:
                slope = 0.5 / f
                psi = th * slope
            else:
                slope = 0.5 / (1.0 - f)
                psi = math.pi + (th - TWO_PI * f) * slope
            return math.cos(psi), -math.sin(psi) * slope
        c = self.c
        psi = th
        for _ in range(30):
            step = (psi - c * (1.0 - math.cos(psi)) - th) / (1.0 - c * math.sin(psi))
            psi = min(max(psi - step, 0.0), TWO_PI)
            if abs(step) < 1e-14:
                break
        return math.cos(psi), -math.sin(psi) / (1.0 - c * math.sin(psi))

    def to_mapping(self):
        return {'type': 'split_cycle', 'first_half_fraction': self.first_half_fraction,
                'smooth': self.smooth}


@dataclass(frozen=True)
class FourierPattern(Pattern):
    """W = cos_coeffs[0] + sum_{n>=1} cos_coeffs[n] cos n theta + sin_coeffs[n-1] sin n theta."""

    cos_coeffs: tuple = (0.0, 1.0)
    sin_coeffs: tuple = ()

    def __post_init__(self):
        c = tuple(float(x) for x in self.cos_coeffs)
        s = tuple(float(x) for x in self.sin_coeffs)
        if not c:
            raise ValueError('Fourier pattern: cos_coeffs needs at least the mean term c_0')
        if not all(math.isfinite(x) for x in c + s):
            raise ValueError('Fourier pattern: coefficients must be finite')
        if not any(x != 0.0 for x in c[1:] + s):
            raise ValueError('Fourier pattern: all harmonics are zero; give at least one '
                             'nonzero c_n or s_n (n >= 1)')
        object.__setattr__(self, 'cos_coeffs', c)
        object.__setattr__(self, 'sin_coeffs', s)

    def waveform(self, theta):
        theta = np.asarray(theta, dtype=float)
        w = np.full(theta.shape, self.cos_coeffs[0])
        dw = np.zeros(theta.shape)
        n_max = max(len(self.cos_coeffs) - 1, len(self.sin_coeffs))
        for n in range(1, n_max + 1):
            cn = self.cos_coeffs[n] if n < len(self.cos_coeffs) else 0.0
            sn = self.sin_coeffs[n - 1] if n - 1 < len(self.sin_coeffs) else 0.0
            cs, sn_ = np.cos(n * theta), np.sin(n * theta)
            w += cn * cs + sn * sn_
            dw += n * (-cn * sn_ + sn * cs)
        return w, dw

    def scalar(self, theta: float) -> tuple[float, float]:
        w, dw = self.cos_coeffs[0], 0.0
        for n in range(1, max(len(self.cos_coeffs) - 1, len(self.sin_coeffs)) + 1):
            cn = self.cos_coeffs[n] if n < len(self.cos_coeffs) else 0.0
            sn = self.sin_coeffs[n - 1] if n - 1 < len(self.sin_coeffs) else 0.0
            cs, si = math.cos(n * theta), math.sin(n * theta)
            w += cn * cs + sn * si
            dw += n * (sn * cs - cn * si)
        return w, dw

    def to_mapping(self):
        return {'type': 'fourier', 'cos': list(self.cos_coeffs), 'sin': list(self.sin_coeffs)}


def pattern_from_mapping(data: Mapping | str) -> Pattern:
    """A pattern from YAML: `identity`, `{type: split_cycle, first_half_fraction: f,
    smooth: true}`, `{type: split_cycle, omega_rad_s: w, delta_rad_s: d}` or
    `{type: fourier, cos: [c0, c1, ...], sin: [s1, ...]}`."""
    if isinstance(data, str):
        data = {'type': data}
    if not isinstance(data, Mapping) or 'type' not in data:
        raise ValueError(f'pattern {data!r}: give a mapping with `type` (identity, split_cycle, '
                         'fourier)')
    kind = data['type']
    rest = {k: v for k, v in data.items() if k != 'type'}
    if kind == 'identity':
        if rest:
            raise ValueError(f'identity pattern takes no options, got {sorted(rest)}')
        return IdentityPattern()
    if kind == 'split_cycle':
        bad = set(rest) - {'first_half_fraction', 'smooth', 'omega_rad_s', 'delta_rad_s'}
        if bad:
            raise ValueError(f'split_cycle pattern: unknown keys {sorted(bad)}; accepted: '
                             'first_half_fraction, smooth, omega_rad_s with delta_rad_s')
        smooth = bool(rest.get('smooth', True))
        if 'delta_rad_s' in rest or 'omega_rad_s' in rest:
            return SplitCyclePattern.from_delta(float(rest['omega_rad_s']),
                                                float(rest['delta_rad_s']), smooth)
        return SplitCyclePattern(float(rest.get('first_half_fraction', 0.5)), smooth)
    if kind == 'fourier':
        bad = set(rest) - {'cos', 'sin'}
        if bad:
            raise ValueError(f'fourier pattern: unknown keys {sorted(bad)}; accepted: cos, sin')
        return FourierPattern(tuple(rest.get('cos', (0.0, 1.0))), tuple(rest.get('sin', ())))
    raise ValueError(f'unknown pattern type {kind!r}; accepted: identity, split_cycle, fourier')


def apply_pattern(pattern: Pattern, x: np.ndarray, xdot: np.ndarray):
    """(position - a, velocity) of one joint from its state x (2,) and x' (2,) [rad, rad/s]."""
    if pattern.identity:
        return float(x[0]), float(xdot[0])
    x1, v = float(x[0]), float(x[1])
    xd1, xd2 = float(xdot[0]), float(xdot[1])
    r2 = x1 * x1 + v * v
    if r2 < 1e-24:
        return 0.0, 0.0
    r = math.sqrt(r2)
    theta = math.atan2(v, x1)
    w, dw = pattern.scalar(theta)
    r_dot = (x1 * xd1 + v * xd2) / r
    r_theta_dot = (x1 * xd2 - v * xd1) / r
    return r * w, r_dot * w + dw * r_theta_dot
