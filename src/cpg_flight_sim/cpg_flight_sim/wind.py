"""Wind: a steady vector, Dryden turbulence (MIL-F-8785C) and discrete 1-cosine gusts.

Pure numpy/scipy (no rclpy). The wind is a function of the simulator's step index k only
(t = k h), seeded, so the node and the in-process loop see the same bits however they
split the integration into calls. The blade elements see it through their air-relative
velocity (``_kernels.rhs``): the wind is taken uniform over the vehicle (its 0.7 m span is
small against the turbulence scale lengths, >= 3 m) and held over each RK4 step (it is
evaluated once per step).

Dryden form (MIL-F-8785C, 3.7.2; MIL-HDBK-1797 Appendix B), one-sided in the temporal
frequency omega [rad/s], frozen turbulence sampled at the airspeed V::

    Phi_u(omega) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2)
    Phi_v(omega) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2
    Phi_w(omega) = sigma_w^2 (L_w / (pi V)) (1 + 3 (L_w omega / V)^2) / (1 + (L_w omega / V)^2)^2

(each integrates to sigma^2 over omega in [0, inf)). Low-altitude scales and intensities
(MIL-F-8785C, h in ft, 10 ft <= h <= 1000 ft; the altitude is clamped to that range)::

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W_20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

with the wind speed at 20 ft W_20 = 15, 30, 45 kt for light, moderate and severe
turbulence. Scaled to this vehicle: V is its airspeed (5 m/s, not an aircraft's 50-250
m/s: at the same spatial spectrum the temporal one is 10-50x slower), h its altitude, and
the spatial scales are far above its span, so no gradient (rotational) components are
modelled. u is along the mean wind (the steady wind's horizontal direction, else the
heading ``heading_rad`` from north), v to its right, w down: world NED axes rotated by
that heading.

The filters are sampled exactly: each Dryden shaping filter, driven by unit-intensity
white noise, is written in state space (dx = A x dt + B dW, y = C x) and discretized at the
step h with the exact transition exp(A h) and the exact noise covariance (Van Loan), the
state started from its stationary distribution. The sampled sequence then has the
continuous process's autocovariance at every lag k h (no discretization error; its
spectrum differs from the Dryden form only by aliasing above the Nyquist frequency).

1-cosine gust (MIL-F-8785C 3.7.3's discrete gust, full cosine)::

    w(t) = A / 2 (1 - cos(2 pi (t - t0) / T)),  t0 <= t <= t0 + T,  else 0

with the amplitude vector A (world NED [m/s]), the start t0 and the duration T [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional, Tuple

import numpy as np
from scipy import linalg

__all__ = ['TURBULENCE_W20_M_S', 'Gust', 'WindParams', 'DrydenScales', 'dryden_scales',
           'dryden_psd', 'WindField']

KNOT_M_S = 1852.0 / 3600.0
FT_M = 0.3048
# W_20, the wind speed 20 ft above ground, of MIL-F-8785C's low-altitude levels.
TURBULENCE_W20_M_S = {'none': 0.0, 'light': 15.0 * KNOT_M_S, 'moderate': 30.0 * KNOT_M_S,
                      'severe': 45.0 * KNOT_M_S}
# Steps generated at a time (the turbulence stream does not depend on it: one normal draw
# of 5 numbers per step, in order).
BLOCK_STEPS = 4096


@dataclass(frozen=True)
class Gust:
    """A 1-cosine gust: start_s t0 [s], duration_s T [s], amplitude_ned_m_s A [m/s]."""

    start_s: float
    duration_s: float
    amplitude_ned_m_s: Tuple[float, float, float]

    def __post_init__(self):
        a = tuple(float(v) for v in self.amplitude_ned_m_s)
        object.__setattr__(self, 'amplitude_ned_m_s', a)
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ValueError(f'gust start_s = {self.start_s}: must be finite and >= 0')
        if not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise ValueError(f'gust duration_s = {self.duration_s}: must be finite and > 0')
        if len(a) != 3 or not all(math.isfinite(v) and abs(v) <= 50.0 for v in a):
            raise ValueError(f'gust amplitude_ned_m_s = {a}: 3 finite numbers, |A_i| <= 50 m/s')


@dataclass(frozen=True)
class WindParams:
    """The wind model's parameters (SI, world NED). All zero / 'none' / no gusts: off.

    steady_ned_m_s: the mean wind. turbulence: 'none', 'light', 'moderate', 'severe'
    (MIL-F-8785C W_20 levels); w20_m_s > 0 overrides the level's W_20. airspeed_m_s: V of
    the frozen-turbulence conversion; altitude_m: h of the scale lengths; heading_rad: the
    u axis from north when the steady wind has no horizontal part. seed: the turbulence
    stream's seed. gusts: 1-cosine gusts.
    """

    steady_ned_m_s: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = 'none'
    w20_m_s: float = 0.0
    airspeed_m_s: float = 5.0
    altitude_m: float = 50.0
    heading_rad: float = 0.0
    seed: int = 0
    gusts: Tuple[Gust, ...] = field(default_factory=tuple)

    def __post_init__(self):
        st = tuple(float(v) for v in self.steady_ned_m_s)
        object.__setattr__(self, 'steady_ned_m_s', st)
        object.__setattr__(self, 'gusts', tuple(self.gusts))
        if len(st) != 3 or not all(math.isfinite(v) and abs(v) <= 50.0 for v in st):
            raise ValueError(f'steady wind {st}: 3 finite numbers, each within +-50 m/s')
        if self.turbulence not in TURBULENCE_W20_M_S:
            raise ValueError(f'turbulence = {self.turbulence!r}; accepted: '
                             f'{", ".join(TURBULENCE_W20_M_S)}')
        if not (math.isfinite(self.w20_m_s) and 0.0 <= self.w20_m_s <= 50.0):
            raise ValueError(f'w20_m_s = {self.w20_m_s}: within [0, 50] m/s (0 = the level)')
        if not (math.isfinite(self.airspeed_m_s) and 0.1 <= self.airspeed_m_s <= 100.0):
            raise ValueError(f'airspeed_m_s = {self.airspeed_m_s}: within [0.1, 100] m/s')
        if not (math.isfinite(self.altitude_m) and 0.0 <= self.altitude_m <= 10000.0):
            raise ValueError(f'altitude_m = {self.altitude_m}: within [0, 10000] m')
        if not math.isfinite(self.heading_rad):
            raise ValueError(f'heading_rad = {self.heading_rad}: must be finite')
        if not (0 <= int(self.seed) < 2 ** 63):
            raise ValueError(f'seed = {self.seed}: a non-negative integer')
        for g in self.gusts:
            if not isinstance(g, Gust):
                raise ValueError(f'gusts: Gust instances, got {g!r}')

    @property
    def w20(self) -> float:
        """The W_20 in force [m/s]."""
        return self.w20_m_s if self.w20_m_s > 0.0 else TURBULENCE_W20_M_S[self.turbulence]

    @property
    def enabled(self) -> bool:
        return any(v != 0.0 for v in self.steady_ned_m_s) or self.w20 > 0.0 or \
            any(any(a != 0.0 for a in g.amplitude_ned_m_s) for g in self.gusts)


@dataclass(frozen=True)
class DrydenScales:
    """Scale lengths L [m] and intensities sigma [m/s] of (u, v, w)."""

    length_m: Tuple[float, float, float]
    sigma_m_s: Tuple[float, float, float]


def dryden_scales(altitude_m: float, w20_m_s: float) -> DrydenScales:
    """MIL-F-8785C low-altitude scales at altitude_m (clamped to 10-1000 ft)."""
    h_ft = min(max(altitude_m / FT_M, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h_ft
    l_uv = h_ft / k ** 1.2 * FT_M
    l_w = h_ft * FT_M
    s_w = 0.1 * w20_m_s
    s_uv = s_w / k ** 0.4
    return DrydenScales(length_m=(l_uv, l_uv, l_w), sigma_m_s=(s_uv, s_uv, s_w))


def dryden_psd(omega_rad_s, length_m: float, sigma_m_s: float, airspeed_m_s: float,
               component: str):
    """The Dryden PSD Phi(omega) [(m/s)^2 / (rad/s)], one-sided in omega [rad/s] (see the
    module docstring); component 'u' (first order) or 'v'/'w' (second order)."""
    om = np.asarray(omega_rad_s, dtype=float)
    x = length_m * om / airspeed_m_s
    if component == 'u':
        return sigma_m_s ** 2 * 2.0 * length_m / (math.pi * airspeed_m_s) / (1.0 + x * x)
    if component in ('v', 'w'):
        return (sigma_m_s ** 2 * length_m / (math.pi * airspeed_m_s) * (1.0 + 3.0 * x * x)
                / (1.0 + x * x) ** 2)
    raise ValueError(f"component = {component!r}; accepted 'u', 'v', 'w'")


def _shaping_filter(length_m, sigma_m_s, v, component):
    """(A, B, C) of the Dryden shaping filter driven by unit-intensity white noise."""
    T = length_m / v
    if component == 'u':
        # H = sigma sqrt(2 T) / (1 + T s)
        return (np.array([[-1.0 / T]]), np.array([[sigma_m_s * math.sqrt(2.0 * T) / T]]),
                np.array([[1.0]]))
    # H = sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2, controllable canonical form
    g = sigma_m_s * math.sqrt(T)
    A = np.array([[0.0, 1.0], [-1.0 / T ** 2, -2.0 / T]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[g / T ** 2, g * math.sqrt(3.0) / T]])
    return A, B, C


def _discretize(A, B, h):
    """Exact discretization: (Ad, Qd) with x_{k+1} = Ad x_k + w_k, w_k ~ N(0, Qd)."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    F = linalg.expm(M * h)
    Ad = F[n:, n:].T
    Qd = Ad @ F[:n, n:]
    return Ad, 0.5 * (Qd + Qd.T)


class WindField:
    """The wind at the simulator's steps: ``at_steps(k0, n)`` -> (n, 3) world NED [m/s].

    params: WindParams; step_s: the simulator step h. The turbulence stream is
    generated in blocks, in step order, from numpy's PCG64 seeded with params.seed; asking
    for earlier steps than the ones kept regenerates from the start (same numbers).
    """

    def __init__(self, params: WindParams, step_s: float):
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f'step_s = {step_s}: must be finite and > 0')
        self.params = params
        self.h = float(step_s)
        steady = np.array(params.steady_ned_m_s)
        self._steady = steady
        hd = math.atan2(steady[1], steady[0]) if math.hypot(steady[0], steady[1]) > 0.0 \
            else params.heading_rad
        c, s = math.cos(hd), math.sin(hd)
        # columns: u, v, w directions in NED
        self.turbulence_axes = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.scales = dryden_scales(params.altitude_m, params.w20)
        self._turb = params.w20 > 0.0
        if self._turb:
            blocks = [_shaping_filter(L, sg, params.airspeed_m_s, comp) for L, sg, comp in
                      zip(self.scales.length_m, self.scales.sigma_m_s, 'uvw')]
            n = sum(b[0].shape[0] for b in blocks)
            Ad = np.zeros((n, n))
            Qd = np.zeros((n, n))
            C = np.zeros((3, n))
            P = np.zeros((n, n))
            i = 0
            for row, (A, B, Cc) in enumerate(blocks):
                m = A.shape[0]
                a, q = _discretize(A, B, self.h)
                Ad[i:i + m, i:i + m] = a
                Qd[i:i + m, i:i + m] = q
                C[row, i:i + m] = Cc[0]
                P[i:i + m, i:i + m] = linalg.solve_continuous_lyapunov(A, -B @ B.T)
                i += m
            self._Ad, self._C = Ad, C
            self._Ld = np.linalg.cholesky(Qd)
            self._L0 = np.linalg.cholesky(0.5 * (P + P.T))
            self._n = n
        self._gusts = params.gusts
        self.reset()

    def reset(self) -> None:
        """Back to step 0 (the same stream again)."""
        self._rng = np.random.default_rng(int(self.params.seed))
        if self._turb:
            z = self._rng.standard_normal(self._n)
            self._x = np.array([sum(self._L0[i, j] * z[j] for j in range(self._n))
                                for i in range(self._n)])
        else:
            self._x = None
        self._blocks = {}           # block index -> (BLOCK_STEPS, 3) turbulence, turbulence axes
        self._next_block = 0

    def _block(self, b: int) -> np.ndarray:
        if b < self._next_block - 4 or (b < self._next_block and b not in self._blocks):
            self.reset()
        while self._next_block <= b:
            e = self._rng.standard_normal((BLOCK_STEPS, self._n))
            out = _run_filter(self._Ad, self._Ld, self._C, self._x, e)
            self._blocks[self._next_block] = out
            self._blocks.pop(self._next_block - 4, None)
            self._next_block += 1
        return self._blocks[b]

    def turbulence_at_steps(self, k0: int, n: int) -> np.ndarray:
        """(n, 3) Dryden (u, v, w) along the turbulence axes [m/s] at steps k0 .. k0+n-1."""
        out = np.zeros((n, 3))
        if not self._turb or n <= 0:
            return out
        k, i = int(k0), 0
        while i < n:
            b, off = divmod(k, BLOCK_STEPS)
            m = min(n - i, BLOCK_STEPS - off)
            out[i:i + m] = self._block(b)[off:off + m]
            i += m
            k += m
        return out

    def at_steps(self, k0: int, n: int) -> np.ndarray:
        """(n, 3) wind, world NED [m/s], at steps k0 .. k0+n-1 (t = k h)."""
        n = int(n)
        w = np.empty((n, 3))
        w[:] = self._steady
        if self._turb:
            g = self.turbulence_at_steps(k0, n)
            a = self.turbulence_axes
            for i in range(3):      # elementwise (no BLAS: the same bits on any machine)
                w[:, i] += g[:, 0] * a[i, 0] + g[:, 1] * a[i, 1] + g[:, 2] * a[i, 2]
        if self._gusts:
            t = (int(k0) + np.arange(n)) * self.h
            for g in self._gusts:
                s = (t - g.start_s) / g.duration_s
                on = (s >= 0.0) & (s <= 1.0)
                if on.any():
                    f = 0.5 * (1.0 - np.cos(2.0 * math.pi * s[on]))
                    w[on] += f[:, None] * np.array(g.amplitude_ned_m_s)
        return w

    def at_step(self, k: int) -> np.ndarray:
        """(3,) wind, world NED [m/s], at step k."""
        return self.at_steps(k, 1)[0]


def _run_filter_py(Ad, Ld, C, x, e):
    """y_k = C x_k, x_{k+1} = Ad x_k + Ld e_k for the rows e_k of e; x updated in place.
    Scalar loops in a fixed order (no BLAS: the same bits on any machine)."""
    n, m = e.shape
    p = C.shape[0]
    out = np.empty((n, p))
    xn = np.empty(m)
    for k in range(n):
        for i in range(p):
            acc = 0.0
            for j in range(m):
                acc += C[i, j] * x[j]
            out[k, i] = acc
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += Ad[i, j] * x[j]
            for j in range(m):
                acc += Ld[i, j] * e[k, j]
            xn[i] = acc
        for i in range(m):
            x[i] = xn[i]
    return out


try:
    import numba as _nb
    _run_filter = _nb.njit(cache=True, nogil=True)(_run_filter_py)
except ImportError:  # pragma: no cover
    _run_filter = _run_filter_py


def wind_params_or_none(params: Optional[WindParams]) -> Optional[WindParams]:
    """params if it turns any wind on, else None (the windless simulator path)."""
    return params if params is not None and params.enabled else None
