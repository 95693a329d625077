"""Sensor models of the `odom` and `imu` outputs: white noise, bias, bias walk and delay.

Pure numpy (no rclpy). One model serves both topics, as one navigation sensor would: it
is sampled once per sample period (the simulator node's odom period; the in-process
loop's control period, the same 10 ms in config/), in step order, and both messages carry
that sample. Each channel (position world NED [m], velocity body FRD [m/s], attitude
[rad] as a small rotation about body FRD axes, gyro body FRD [rad/s], accelerometer body
FRD [m/s^2]) reads, at sample i (time t_i)::

    y_i = x(t_i - D) + b_i + sigma_white n_i,   b_i = b_0 + sigma_walk sqrt(T) sum_{j<i} m_j

with b_0 ~ N(0, sigma_bias^2) per axis drawn at reset, n_i, m_j ~ N(0, 1) per axis, T the
sample period and D the delay (a whole number of sample periods: the value delivered is
the sample taken D earlier; before the first D the first sample). The attitude reads
q (x) exp(delta / 2) with delta = b + sigma n, a rotation vector in body axes. The
odometry's angular twist is the gyro's reading (one sensor, one reading).

Noise comes from numpy's PCG64 seeded with `seed`: per sample, in a fixed order, 15
white-noise and 15 walk numbers (5 channels x 3 axes), whether or not a channel is on, so
turning one channel on does not change another's stream.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math
from typing import Optional, Tuple

import numpy as np

__all__ = ['ChannelNoise', 'SensorParams', 'SensorModel', 'CHANNELS']

CHANNELS = ('position', 'velocity', 'attitude', 'gyro', 'accel')
UNITS = {'position': 'm', 'velocity': 'm/s', 'attitude': 'rad', 'gyro': 'rad/s',
         'accel': 'm/s^2'}
LIMITS = {'position': 100.0, 'velocity': 50.0, 'attitude': 1.0, 'gyro': 10.0, 'accel': 100.0}


@dataclass(frozen=True)
class ChannelNoise:
    """white_std: per-sample white noise std; bias_std: std of the constant bias drawn at
    reset; walk_std_per_sqrt_s: the bias random walk's std growth per sqrt(s). Units: the
    channel's (see UNITS)."""

    white_std: float = 0.0
    bias_std: float = 0.0
    walk_std_per_sqrt_s: float = 0.0

    def check(self, name: str, limit: float) -> None:
        for f in ('white_std', 'bias_std', 'walk_std_per_sqrt_s'):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= limit):
                raise ValueError(f'{name}.{f} = {v!r}: a number within [0, {limit:g}] '
                                 f'{UNITS[name]}' + ('/sqrt(s)' if f.startswith('walk') else ''))

    @property
    def enabled(self) -> bool:
        return self.white_std > 0.0 or self.bias_std > 0.0 or self.walk_std_per_sqrt_s > 0.0


@dataclass(frozen=True)
class SensorParams:
    """The five channels' noise, the delay_s [s] and the seed. All zero: off (the
    simulator's outputs pass unchanged, bit for bit)."""

    position: ChannelNoise = field(default_factory=ChannelNoise)
    velocity: ChannelNoise = field(default_factory=ChannelNoise)
    attitude: ChannelNoise = field(default_factory=ChannelNoise)
    gyro: ChannelNoise = field(default_factory=ChannelNoise)
    accel: ChannelNoise = field(default_factory=ChannelNoise)
    delay_s: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for c in CHANNELS:
            ch = getattr(self, c)
            if not isinstance(ch, ChannelNoise):
                raise ValueError(f'{c}: a ChannelNoise, got {ch!r}')
            ch.check(c, LIMITS[c])
        if not (math.isfinite(self.delay_s) and 0.0 <= self.delay_s <= 1.0):
            raise ValueError(f'delay_s = {self.delay_s}: within [0, 1] s')
        if not (0 <= int(self.seed) < 2 ** 63):
            raise ValueError(f'seed = {self.seed}: a non-negative integer')

    @property
    def enabled(self) -> bool:
        return self.delay_s > 0.0 or any(getattr(self, c).enabled for c in CHANNELS)

    def delay_samples(self, period_s: float) -> int:
        """The delay in sample periods; ValueError unless it is a whole number of them."""
        n = self.delay_s / period_s
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f'sensor delay_s = {self.delay_s:g} s is not a whole number of '
                             f'sample periods ({period_s:g} s): use n x {period_s:g} s')
        return int(round(n))

    @classmethod
    def scaled(cls, level: float, seed: int = 0, delay_s: float = 0.0) -> 'SensorParams':
        """A consumer-MEMS-grade set times `level` (1.0 = the 'nominal' level of
        docs/robustness.md): position 0.05 m white, 0.02 m bias, 0.01 m/sqrt(s) walk;
        velocity 0.05, 0.02, 0.005 m/s; attitude 0.5 deg white, 0.5 deg bias,
        0.05 deg/sqrt(s) walk; gyro 0.01 rad/s white (at 100 Hz: 1e-3 rad/s/sqrt(Hz)), 0.005
        rad/s bias, 5e-4 rad/s/sqrt(s) walk; accelerometer 0.1 m/s^2, 0.05, 0.005."""
        d = math.radians
        k = float(level)
        return cls(position=ChannelNoise(0.05 * k, 0.02 * k, 0.01 * k),
                   velocity=ChannelNoise(0.05 * k, 0.02 * k, 0.005 * k),
                   attitude=ChannelNoise(d(0.5) * k, d(0.5) * k, d(0.05) * k),
                   gyro=ChannelNoise(0.01 * k, 0.005 * k, 5e-4 * k),
                   accel=ChannelNoise(0.1 * k, 0.05 * k, 0.005 * k),
                   delay_s=delay_s, seed=seed)


def _quat_mul(a, b):
    """Hamilton product of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def _rotvec_quat(d):
    a = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if a == 0.0:
        return np.array([0.0, 0.0, 0.0, 1.0])
    s = math.sin(0.5 * a) / a
    return np.array([d[0] * s, d[1] * s, d[2] * s, math.cos(0.5 * a)])


class SensorModel:
    """Sampled sensor readings (see the module docstring).

    params: SensorParams; period_s: the sample period T [s].
    `sample(x, specific_force)` takes the true (13,) state [p NED, v FRD, q body->NED
    (x, y, z, w), omega FRD] and the true specific force (3,) FRD (None: not measured, the
    numbers are drawn all the same) at the next sample time and returns the delivered
    (state (13,), specific force (3,)).
    """

    def __init__(self, params: SensorParams, period_s: float):
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f'period_s = {period_s}: must be > 0')
        self.params = params
        self.period_s = float(period_s)
        self.n_delay = params.delay_samples(self.period_s)
        p = params
        self._white = np.array([[getattr(p, c).white_std] * 3 for c in CHANNELS])
        self._walk = np.array([[getattr(p, c).walk_std_per_sqrt_s * math.sqrt(self.period_s)]
                               * 3 for c in CHANNELS])
        self._bias_std = np.array([[getattr(p, c).bias_std] * 3 for c in CHANNELS])
        self._attitude_on = p.attitude.enabled
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(int(self.params.seed))
        self.bias = self._bias_std * self._rng.standard_normal((5, 3))
        self._queue = deque(maxlen=self.n_delay + 1)
        self.samples = 0

    def sample(self, x, specific_force=None) -> Tuple[np.ndarray, Optional[np.ndarray]]:
        z = self._rng.standard_normal((2, 5, 3))
        err = self.bias + self._white * z[0]
        self.bias = self.bias + self._walk * z[1]
        x = np.asarray(x, dtype=float)
        y = x.copy()
        y[0:3] = x[0:3] + err[0]
        y[3:6] = x[3:6] + err[1]
        if self._attitude_on:
            q = _quat_mul(x[6:10], _rotvec_quat(err[2]))
            y[6:10] = q / math.sqrt(float(q @ q))
        y[10:13] = x[10:13] + err[3]
        f = None if specific_force is None else np.asarray(specific_force, float) + err[4]
        self._queue.append((y, f))
        self.samples += 1
        return self._queue[0]
