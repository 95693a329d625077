"""Per-wingbeat extraction (paper Section IV): each signal reduced to its maximum, minimum
and mean over every wingbeat (`per_wingbeat`), the beats found from the flap angle or the
frequency, and the dominant frequency of a record. Part of `slow_dynamics`."""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .spectra import _uniform

_trapezoid = getattr(np, 'trapezoid', None) or getattr(np, 'trapz')


@dataclass(frozen=True)
class WingbeatStats:
    """Per-wingbeat reduction of a signal. All arrays have shape (nb,), one entry per full beat.

    t: beat mid time [s]; t_start, t_end: beat boundaries [s];
    max, min, mean: the signal's maximum, minimum and time average over the beat
    (mean by trapezoidal integration with the boundary values interpolated; the
    extrema refined by a parabola through the extreme sample and its neighbours);
    t_max, t_min: when the extrema occur [s].
    """

    t: np.ndarray
    t_start: np.ndarray
    t_end: np.ndarray
    max: np.ndarray
    min: np.ndarray
    mean: np.ndarray
    t_max: np.ndarray
    t_min: np.ndarray

    def __len__(self):
        return len(self.t)

    def series(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        """(t, values) of 'max', 'min' or 'mean'.

        The max and min are given at the times they occur (t_max, t_min: they are
        the signal's values there), the mean at the beat's mid time (the beat
        average of e^{l t} is exactly proportional to e^{l t_mid}).
        """
        if which not in ('max', 'min', 'mean'):
            raise ValueError(f"which={which!r}: expected 'max', 'min' or 'mean'")
        tt = {'max': self.t_max, 'min': self.t_min, 'mean': self.t}[which]
        return tt, getattr(self, which)


def dominant_frequency(t, y) -> float:
    """Frequency [Hz] of the largest FFT peak of y (mean removed), refined by a parabola."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    tu, yu = _uniform(t, y)
    n = len(yu)
    if n < 8:
        raise ValueError(f'dominant_frequency: {n} samples; need at least 8')
    dt = tu[1] - tu[0]
    spec = np.abs(np.fft.rfft((yu - yu.mean()) * np.hanning(n)))
    k = int(np.argmax(spec[1:])) + 1
    if 1 <= k < len(spec) - 1:
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
        den = a - 2 * b + c
        k = k + (0.5 * (a - c) / den if den != 0 else 0.0)
    return k / (n * dt)


def beat_boundaries_from_frequency(t_first: float, t_last: float, frequency_hz,
                                   t_phase0: float | None = None, freq_t=None) -> np.ndarray:
    """Wingbeat boundary times [s] in [t_first, t_last] from a flapping frequency.

    frequency_hz: a constant [Hz], or an array of the instantaneous frequency at
    times `freq_t` (e.g. `FlightLog.param_t`, `FlightLog.frequency_hz`), integrated
    to a phase so that beats follow frequency steps and ramps.
    t_phase0: a time at which a beat starts (default t_first).
    """
    t0 = t_first if t_phase0 is None else float(t_phase0)
    if np.ndim(frequency_hz) == 0:
        f = float(frequency_hz)
        if not f > 0:
            raise ValueError(f'frequency_hz={f!r} must be > 0')
        k0 = math.ceil((t_first - t0) * f - 1e-9)
        k1 = math.floor((t_last - t0) * f + 1e-9)
        return t0 + np.arange(k0, k1 + 1) / f
    if freq_t is None:
        raise ValueError('an array frequency_hz needs freq_t, the times of its samples')
    ft = np.asarray(freq_t, float)
    fv = np.asarray(frequency_hz, float)
    if np.any(fv <= 0):
        raise ValueError('frequency_hz must be > 0 everywhere')
    grid = np.linspace(min(t_first, t0), t_last, max(2000, 50 * len(ft)))
    phase = np.concatenate([[0.0], np.cumsum(0.5 * (np.interp(grid[1:], ft, fv)
                                                     + np.interp(grid[:-1], ft, fv))
                                             * np.diff(grid))])
    phase -= np.interp(t0, grid, phase)
    ks = np.arange(math.ceil(np.interp(t_first, grid, phase) - 1e-9),
                   math.floor(phase[-1] + 1e-9) + 1)
    return np.interp(ks, phase, grid)


def beat_boundaries_from_flap(t, flap, hysteresis: float = 0.25,
                              period_s: float | None = None) -> np.ndarray:
    """Wingbeat boundary times [s]: upward crossings of the flap angle through its running mean.

    Robust to a bias and a slow drift of the flap angle (removed with a moving
    average over one period), to noise (Schmitt trigger: between two
    crossings the signal must go below -h and above +h, h = `hysteresis` times
    the median half-amplitude) and to a frequency that changes (no fixed
    period is assumed beyond the moving-average length, `period_s`, by default
    the FFT's dominant period). Crossing times are linearly interpolated.
    Intervals shorter than 0.4 of the median are merged.
    """
    t = np.asarray(t, float)
    x = np.asarray(flap, float)
    if len(t) != len(x) or len(t) < 8:
        raise ValueError('t and flap must have the same length >= 8')
    if period_s is None:
        period_s = 1.0 / dominant_frequency(t, x)
    dt = float(np.median(np.diff(t)))
    win = max(int(round(period_s / dt)), 1)
    if 1 < win < len(x):
        # running mean over one period; at the ends the nearest full-window mean
        csum = np.concatenate([[0.0], np.cumsum(x)])
        valid = (csum[win:] - csum[:-win]) / win
        lead = (win - 1) // 2
        mean = np.concatenate([np.full(lead, valid[0]), valid,
                               np.full(len(x) - lead - len(valid), valid[-1])])
        x = x - mean
    else:
        x = x - x.mean()
    amp = np.median(np.abs(x)) * math.sqrt(2)  # sinusoid: median |x| = A / sqrt(2)
    h = hysteresis * amp
    half = max(int(round(period_s / (16 * dt))), 1)  # local line over +- 1/16 period
    crossings = []
    armed = False
    last_neg_cross = None
    for i in range(1, len(x)):
        if x[i] < -h:
            armed = True
        if x[i - 1] < 0 <= x[i] and armed:
            last_neg_cross = i
        if armed and x[i] > h and last_neg_cross is not None:
            j = last_neg_cross
            lo, hi = max(j - half, 0), min(j + half, len(x))
            tc = None
            if hi - lo >= 3:
                slope, icpt = np.polyfit(t[lo:hi] - t[j], x[lo:hi], 1)
                if slope > 0:
                    tc = t[j] - icpt / slope
                    if not t[max(lo, j - 1)] - dt <= tc <= t[j] + dt:
                        tc = None
            if tc is None:
                frac = -x[j - 1] / (x[j] - x[j - 1]) if x[j] != x[j - 1] else 0.0
                tc = t[j - 1] + frac * (t[j] - t[j - 1])
            crossings.append(tc)
            armed = False
            last_neg_cross = None
    b = np.asarray(crossings)
    if len(b) >= 3:
        d = np.diff(b)
        med = np.median(d)
        keep = [b[0]]
        for tb in b[1:]:
            if tb - keep[-1] >= 0.4 * med:
                keep.append(tb)
        b = np.asarray(keep)
    return b


def per_wingbeat(t, y, frequency_hz=None, flap=None, flap_t=None, boundaries=None,
                 freq_t=None, t_phase0=None) -> WingbeatStats:
    """Max, min and mean of signal y over each full wingbeat.

    Wingbeats come from, in order of precedence: `boundaries` (times [s]);
    the flap joint angle `flap` (sampled at `flap_t`, default `t`), see
    `beat_boundaries_from_flap`; or `frequency_hz` (constant, or an array at
    `freq_t`), see `beat_boundaries_from_frequency`.

    t (n,) [s], y (n,): the signal on its own time base. Returns `WingbeatStats`
    for the beats wholly inside [t[0], t[-1]] that hold at least two samples.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f't and y must be 1-D of the same shape, got {t.shape} and {y.shape}')
    if boundaries is None:
        if flap is not None:
            ft = t if flap_t is None else np.asarray(flap_t, float)
            boundaries = beat_boundaries_from_flap(ft, flap)
        elif frequency_hz is not None:
            boundaries = beat_boundaries_from_frequency(t[0], t[-1], frequency_hz,
                                                        t_phase0=t_phase0, freq_t=freq_t)
        else:
            raise ValueError('per_wingbeat needs boundaries, flap or frequency_hz')
    b = np.asarray(boundaries, float)
    b = b[(b >= t[0]) & (b <= t[-1])]
    rows = []
    for t0, t1 in zip(b[:-1], b[1:]):
        i0 = np.searchsorted(t, t0, side='left')
        i1 = np.searchsorted(t, t1, side='left')
        if i1 - i0 < 2:
            continue
        ts = np.concatenate([[t0], t[i0:i1], [t1]])
        ys = np.concatenate([[np.interp(t0, t, y)], y[i0:i1], [np.interp(t1, t, y)]])
        seg_y = y[i0:i1]
        tmax, vmax = _refine_extremum(t, y, i0 + int(np.argmax(seg_y)))
        tmin, vmin = _refine_extremum(t, y, i0 + int(np.argmin(seg_y)))
        mean = _trapezoid(ys, ts) / (t1 - t0)
        rows.append((0.5 * (t0 + t1), t0, t1, vmax, vmin, mean, tmax, tmin))
    arr = np.asarray(rows, float).reshape(-1, 8)
    return WingbeatStats(*(arr[:, i].copy() for i in range(8)))


def _refine_extremum(t, y, i):
    """Vertex of the parabola through samples i-1, i, i+1 (the sample itself at the ends).

    Coarsely sampled oscillations (the loop logs at the control rate, ~10 samples
    per wingbeat) otherwise give extrema that jitter with the sampling phase.
    """
    if i <= 0 or i >= len(y) - 1:
        return float(t[i]), float(y[i])
    t0, t1, t2 = t[i - 1], t[i], t[i + 1]
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    d0, d2 = t0 - t1, t2 - t1
    den = d0 * d2 * (d0 - d2)
    if den == 0:
        return float(t1), float(y1)
    a = ((y0 - y1) * d2 - (y2 - y1) * d0) / den
    b = ((y2 - y1) * d0 * d0 - (y0 - y1) * d2 * d2) / den
    if a == 0:
        return float(t1), float(y1)
    dv = -b / (2 * a)
    if not d0 <= dv <= d2:
        return float(t1), float(y1)
    return float(t1 + dv), float(y1 + b * dv + a * dv * dv)
