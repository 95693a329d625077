"""Slow dynamics as a reduced system (paper Section IV, Fig. 8 and 9).

The flight is highly oscillatory at the wingbeat frequency. Following the
paper, each signal is reduced to three slow signals by taking, over every
wingbeat, its maximum, minimum and mean (`per_wingbeat`); each slow signal is
then fitted with the response of a general second-order system
(`fit_second_order`). Inputs are changed by steps and by ramps whose lengths are
drawn from an injected, seeded `numpy.random.Generator` (`InputSchedule`);
steady-state averages and FFT spectra are compared before and after each change
(`before_after`).

Fit model (`fit_second_order`), for t >= t0, tau = t - t0:

    y(t) = y_ss + exp(sigma tau) (a C(tau) + b S(tau))

    C = cos(w tau),  S = sin(w tau) / w       if q = w**2 > 0 (underdamped, l = sigma +- i w)
    C = cosh(k tau), S = sinh(k tau) / k      if q = -k**2 < 0 (overdamped, l = sigma +- k)
    C = 1,           S = tau                  if q = 0 (critically damped, double root sigma)

This is the general solution y_ss + c1 exp(l1 tau) + c2 exp(l2 tau) of a
second-order linear system after an impulse, or after a step (or the end of a
ramp) at t0: from t0 on the input is constant, so the output is its steady
state plus a free response. The parametrization by (sigma, q) covers the real
and the complex-conjugate eigenvalue pairs with one smooth model, continuous
through critical damping (where c1 and c2 of the exponential form diverge).
y_ss, a and b enter linearly, so they are eliminated by linear least squares
for each (sigma, q) (variable projection, Golub and Pereyra 1973) and
`scipy.optimize.least_squares` searches only the two nonlinear parameters, from
several starts (the best points of a coarse grid plus an FFT guess); the best
minimum is kept.

Failures of the fit are reported, never hidden: `SecondOrderFit.success` is
False with `reason` saying why (solver failure, poor R^2, eigenvalues at the
edge of what the sampling can resolve or poorly determined, record too short
to reach the steady state, too few points).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from scipy import optimize

_trapezoid = getattr(np, 'trapezoid', None) or getattr(np, 'trapz')

# --------------------------------------------------------------------------------------
# Per-wingbeat extraction
# --------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------
# Steady state and spectra before and after a change
# --------------------------------------------------------------------------------------


def _uniform(t, y):
    """Resample onto a uniform grid with the median step if t is not uniform."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if len(t) < 2:
        return t, y
    d = np.diff(t)
    dt = float(np.median(d))
    if np.allclose(d, dt, rtol=1e-3, atol=0):
        return t, y
    tu = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    return tu, np.interp(tu, t, y)


def steady_state(t, y, t0: float, t1: float) -> dict:
    """Mean, standard deviation, min and max of y over t0 <= t < t1 (n samples)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    m = (t >= t0) & (t < t1)
    if m.sum() == 0:
        raise ValueError(f'steady_state: no samples in [{t0}, {t1})')
    ys = y[m]
    return {'mean': float(ys.mean()), 'std': float(ys.std()), 'min': float(ys.min()),
            'max': float(ys.max()), 'n': int(m.sum()), 't0': float(t0), 't1': float(t1)}


def spectrum(t, y, t0: float | None = None, t1: float | None = None,
             detrend: str = 'mean', window: str = 'hann') -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of y over [t0, t1).

    Returns (freq_hz (nf,), amplitude (nf,)) in the units of y, scaled so that a
    sinusoid of amplitude A at a bin frequency shows as A (window gain
    corrected). Non-uniform samples are resampled at the median step.
    detrend: 'mean', 'linear' or 'none'.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    m = np.ones_like(t, bool)
    if t0 is not None:
        m &= t >= t0
    if t1 is not None:
        m &= t < t1
    tu, yu = _uniform(t[m], y[m])
    n = len(yu)
    if n < 4:
        raise ValueError(f'spectrum: {n} samples in the window; need at least 4')
    if detrend == 'mean':
        yu = yu - yu.mean()
    elif detrend == 'linear':
        yu = yu - np.polyval(np.polyfit(tu - tu[0], yu, 1), tu - tu[0])
    elif detrend != 'none':
        raise ValueError(f"detrend={detrend!r}: expected 'mean', 'linear' or 'none'")
    w = np.hanning(n) if window == 'hann' else np.ones(n)
    amp = np.abs(np.fft.rfft(yu * w)) * 2.0 / w.sum()
    amp[0] /= 2.0
    freq = np.fft.rfftfreq(n, tu[1] - tu[0])
    return freq, amp


def spectral_peaks(freq, amp, n_peaks: int = 3, f_min_hz: float = 0.0) -> list:
    """The n largest local maxima of a spectrum above f_min_hz as [(freq_hz, amplitude)]."""
    freq = np.asarray(freq)
    amp = np.asarray(amp)
    idx = [i for i in range(1, len(amp) - 1)
           if amp[i] >= amp[i - 1] and amp[i] > amp[i + 1] and freq[i] >= f_min_hz]
    idx.sort(key=lambda i: -amp[i])
    return [(float(freq[i]), float(amp[i])) for i in idx[:n_peaks]]


def before_after(t, y, before: tuple, after: tuple, n_peaks: int = 3,
                 f_min_hz: float = 0.0) -> dict:
    """Steady-state averages and FFT spectra in a window before and one after a change.

    before, after: (t0, t1) windows [s], chosen by the caller to exclude the transient.
    Returns {'before': {...steady_state, 'freq_hz', 'amplitude', 'peaks'}, 'after': {...},
    'delta_mean': after mean - before mean}. Arrays are numpy arrays.
    """
    out = {}
    for name, (t0, t1) in (('before', before), ('after', after)):
        s = steady_state(t, y, t0, t1)
        f, a = spectrum(t, y, t0, t1)
        s.update(freq_hz=f, amplitude=a, peaks=spectral_peaks(f, a, n_peaks, f_min_hz))
        out[name] = s
    out['delta_mean'] = out['after']['mean'] - out['before']['mean']
    return out


# --------------------------------------------------------------------------------------
# Input schedules: steps and ramps
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InputChange:
    """A change of one input from `value_before` to `value_after`.

    A step (duration_s == 0) at t_start, or a linear ramp over [t_start, t_start + duration_s].
    After `t_end` the input is constant: the time from which a second-order free
    response is fitted (`fit_second_order(..., t0=change.t_end)`).
    """

    t_start: float
    value_before: float
    value_after: float
    duration_s: float = 0.0

    def __post_init__(self):
        if not self.duration_s >= 0:
            raise ValueError(f'InputChange.duration_s={self.duration_s!r} must be >= 0')

    @property
    def kind(self) -> str:
        """'step' or 'ramp'."""
        return 'step' if self.duration_s == 0 else 'ramp'

    @property
    def t_end(self) -> float:
        """End of the change [s] (= t_start for a step)."""
        return self.t_start + self.duration_s

    def value(self, t):
        """Input value at t (array); value_before before t_start."""
        t = np.asarray(t, float)
        if self.duration_s == 0:
            return np.where(t < self.t_start, self.value_before, self.value_after)
        s = np.clip((t - self.t_start) / self.duration_s, 0.0, 1.0)
        return self.value_before + s * (self.value_after - self.value_before)

    def to_dict(self) -> dict:
        """JSON-serializable form."""
        return {'kind': self.kind, 't_start': self.t_start, 't_end': self.t_end,
                'duration_s': self.duration_s, 'value_before': self.value_before,
                'value_after': self.value_after}


@dataclass(frozen=True)
class InputSchedule:
    """Piecewise input: `initial` until the first change, then the changes in time order."""

    initial: float
    changes: tuple = ()
    name: str = ''

    def __post_init__(self):
        prev_end = -math.inf
        level = self.initial
        for c in self.changes:
            if c.t_start < prev_end:
                raise ValueError(f'InputSchedule {self.name!r}: change at {c.t_start} s '
                                 f'starts before the previous one ends ({prev_end} s)')
            if not math.isclose(c.value_before, level, rel_tol=1e-12, abs_tol=1e-12):
                raise ValueError(f'InputSchedule {self.name!r}: change at {c.t_start} s starts '
                                 f'from {c.value_before}, but the input is {level} there')
            prev_end = c.t_end
            level = c.value_after

    def value(self, t):
        """Input value at t (scalar or array)."""
        t = np.asarray(t, float)
        v = np.full(t.shape, float(self.initial))
        for c in self.changes:
            m = t >= c.t_start
            v[m] = c.value(t[m])
        return v if v.ndim else float(v)

    @classmethod
    def step(cls, t_change: float, before: float, after: float, name: str = ''):
        """A single step from `before` to `after` at t_change."""
        return cls(before, (InputChange(t_change, before, after, 0.0),), name)

    @classmethod
    def ramp(cls, t_start: float, before: float, after: float, rng: np.random.Generator,
             min_duration_s: float, max_duration_s: float, name: str = ''):
        """A ramp whose length is drawn uniformly in [min, max] from `rng`."""
        d = _draw_duration(rng, min_duration_s, max_duration_s)
        return cls(before, (InputChange(t_start, before, after, d),), name)

    @classmethod
    def random(cls, rng: np.random.Generator, levels, t_first: float, hold_s: float,
               kinds=('step', 'ramp'), ramp_s=(0.2, 2.0), name: str = ''):
        """A sequence of changes through `levels` (levels[0] is the initial value).

        Each change starts `hold_s` after the previous one ended (the first at
        t_first); its kind is drawn from `kinds` and a ramp's length uniformly
        from `ramp_s` = (min, max) [s], both from the injected generator `rng`.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError('rng must be a numpy.random.Generator (seeded by the caller)')
        levels = [float(v) for v in levels]
        t = float(t_first)
        changes = []
        for a, b in zip(levels[:-1], levels[1:]):
            kind = kinds[int(rng.integers(len(kinds)))]
            if kind not in ('step', 'ramp'):
                raise ValueError(f"kinds: {kind!r}; expected 'step' or 'ramp'")
            d = 0.0 if kind == 'step' else _draw_duration(rng, *ramp_s)
            changes.append(InputChange(t, a, b, d))
            t = t + d + hold_s
        return cls(levels[0], tuple(changes), name)

    def to_dict(self) -> dict:
        """JSON-serializable form."""
        return {'name': self.name, 'initial': self.initial,
                'changes': [c.to_dict() for c in self.changes]}

    def to_timeline(self, setting: str, deg: bool = False, label: str = '') -> list:
        """The changes as scenario timeline events (config/scenarios format).

        Each change becomes ``{'t', 'label', 'ramp_s', 'set': {setting: value}}``
        (`ramp_s` only for ramps). With deg, values are in rad here and written
        in degrees under ``<setting>_deg``, as the scenario files take angles.
        The initial value belongs in the scenario's `settings`.
        """
        key = f'{setting}_deg' if deg else setting
        out = []
        for c in self.changes:
            v = math.degrees(c.value_after) if deg else c.value_after
            ev = {'t': float(c.t_start), 'label': label or f'{setting} {c.kind}',
                  'set': {key: float(v)}}
            if c.kind == 'ramp':
                ev['ramp_s'] = float(c.duration_s)
            out.append(ev)
        return out


def _draw_duration(rng, lo, hi) -> float:
    if not isinstance(rng, np.random.Generator):
        raise TypeError('rng must be a numpy.random.Generator (seeded by the caller)')
    if not 0 < lo <= hi:
        raise ValueError(f'ramp durations ({lo}, {hi}) must satisfy 0 < min <= max')
    return float(rng.uniform(lo, hi))


# --------------------------------------------------------------------------------------
# Second-order fit
# --------------------------------------------------------------------------------------


@dataclass
class SecondOrderFit:
    """Result of `fit_second_order`. See the module docstring for the model.

    eigenvalues: complex (2,) [1/s], sorted by real part (slowest last) for real
    pairs, (sigma + i w, sigma - i w) for complex ones. y_ss: steady-state value.
    coefficients: (c1, c2) of y_ss + c1 e^{l1 tau} + c2 e^{l2 tau} (complex;
    NaN at exact critical damping, where that form does not exist).
    kind: 'underdamped', 'overdamped' or 'critical'. wn_rad_s, zeta: natural
    frequency and damping ratio (|l1 l2|^(1/2), -(l1 + l2) / (2 wn)).
    r2: coefficient of determination on the fitted samples; nrmse: RMS residual
    divided by the range of y. eig_rel_std: relative 1-sigma uncertainty of each
    eigenvalue from the Jacobian (inf if singular). success: False when the fit
    failed or is not to be trusted; reason says why ('' if success); notes: warnings.
    """

    eigenvalues: np.ndarray
    y_ss: float
    coefficients: np.ndarray
    kind: str
    wn_rad_s: float
    zeta: float
    r2: float
    nrmse: float
    eig_rel_std: np.ndarray
    success: bool
    reason: str
    t0: float
    n_points: int
    sigma: float = math.nan
    q: float = math.nan
    a: float = math.nan
    b: float = math.nan
    cost: float = math.nan
    n_starts: int = 0
    notes: list = field(default_factory=list)

    def predict(self, t) -> np.ndarray:
        """The fitted curve at times t (y_ss + free response for t >= t0; NaN before t0)."""
        t = np.asarray(t, float)
        tau = t - self.t0
        if not np.isfinite(self.sigma):
            return np.full(t.shape, np.nan)
        with np.errstate(over='ignore', invalid='ignore'):
            c, s, _ = _columns(np.maximum(tau, 0.0), self.sigma, self.q, shift=False)
            y = self.y_ss + self.a * c + self.b * s
        return np.where(tau >= 0, y, np.nan)

    def to_dict(self) -> dict:
        """JSON-serializable form (complex numbers as [re, im]) for sweep results."""
        def cplx(z):
            return [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(z)]
        return {'eigenvalues': cplx(self.eigenvalues), 'y_ss': float(self.y_ss),
                'coefficients': cplx(self.coefficients), 'kind': self.kind,
                'wn_rad_s': float(self.wn_rad_s), 'zeta': float(self.zeta),
                'r2': float(self.r2), 'nrmse': float(self.nrmse),
                'eig_rel_std': [float(v) for v in self.eig_rel_std],
                'success': bool(self.success), 'reason': self.reason, 't0': float(self.t0),
                'n_points': int(self.n_points), 'sigma': float(self.sigma),
                'q': float(self.q), 'a': float(self.a), 'b': float(self.b),
                'cost': float(self.cost), 'n_starts': int(self.n_starts),
                'notes': list(self.notes)}

    @classmethod
    def from_dict(cls, d: dict) -> 'SecondOrderFit':
        """Inverse of `to_dict`."""
        def cplx(v):
            return np.array([complex(re, im) for re, im in v])
        kw = dict(d)
        kw['eigenvalues'] = cplx(d['eigenvalues'])
        kw['coefficients'] = cplx(d['coefficients'])
        kw['eig_rel_std'] = np.asarray(d['eig_rel_std'], float)
        return cls(**kw)


def _columns(tau, sigma, q, shift: bool = True):
    """e^{sigma tau - M} C(tau) and e^{sigma tau - M} S(tau), and M.

    q = w^2 (> 0, underdamped) or -k^2 (< 0, overdamped); a series near q = 0.
    With shift, M = max over tau of the largest exponent, so that no column
    overflows whatever (sigma, q) the optimizer tries; without, M = 0.
    """
    tau = np.asarray(tau, float)
    tmax = float(tau.max()) if tau.size else 0.0
    k = math.sqrt(-q) if q < 0 else 0.0
    top = max(sigma + k, 0.0) * tmax if shift else 0.0
    if abs(q) * tmax * tmax < 1e-6:
        # cos(w t) = 1 - x/2 + x^2/24, sin(w t)/w = t (1 - x/6 + x^2/120), x = q t^2
        e = np.exp(sigma * tau - top)
        x = q * tau * tau
        return e * (1 - x / 2 + x * x / 24), e * tau * (1 - x / 6 + x * x / 120), top
    if q > 0:
        w = math.sqrt(q)
        e = np.exp(sigma * tau - top)
        return e * np.cos(w * tau), e * np.sin(w * tau) / w, top
    ep = np.exp((sigma + k) * tau - top)
    em = np.exp((sigma - k) * tau - top)
    return 0.5 * (ep + em), 0.5 * (ep - em) / k, top


def _projected(theta, tau, y, wts):
    """Linear parameters (y_ss, a e^M, b e^M), M and the weighted residual for (sigma, w)."""
    sigma, w = theta
    c, s, top = _columns(tau, sigma, w * abs(w))
    A = np.column_stack([np.ones_like(tau), c, s])
    Aw = A * wts[:, None]
    if not np.all(np.isfinite(Aw)):
        return np.full(3, np.nan), top, np.full(len(y), 1e6)
    norms = np.linalg.norm(Aw, axis=0)
    norms[norms == 0] = 1.0
    coef, *_ = np.linalg.lstsq(Aw / norms, y * wts, rcond=None)
    coef = coef / norms
    return coef, top, (Aw @ coef - y * wts)


def fit_second_order(t, y, t0: float, *, r2_min: float = 0.9, max_rel_std: float = 0.25,
                     n_starts: int = 6, weights=None, t1: float | None = None,
                     min_points: int = 8, allow_unstable: bool = False) -> SecondOrderFit:
    """Nonlinear least-squares fit of a second-order response after an impulse/step at t0.

    Args:
        t (n,) [s], y (n,): the (slow) signal, e.g. a per-wingbeat max, min or mean.
            Samples before t0 (and after t1 if given) are not used.
        t0: time of the impulse, the step, or the end of a ramp [s].
        r2_min: a fit with a smaller R^2 is reported as failed.
        max_rel_std: an eigenvalue with a larger relative 1-sigma uncertainty
            makes the fit fail ("poorly determined").
        n_starts: number of local optimizations (best grid points + FFT guess).
        weights: optional (n,) weights of the residuals.
        min_points: fewer samples than this is a failure.
        allow_unstable: accept a growing response (Re l > 0; only a note then).
            By default it is a failure: the model is a convergence to y_ss.

    Returns:
        SecondOrderFit (eigenvalues in 1/s, y_ss in the units of y). Never raises
        for bad data: the failure is in `success` and `reason`.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f't and y must be 1-D of the same shape, got {t.shape} and {y.shape}')
    m = (t >= t0) & np.isfinite(y) & np.isfinite(t)
    if t1 is not None:
        m &= t <= t1
    wts_all = np.ones_like(t) if weights is None else np.asarray(weights, float)
    tt, yy, ww = t[m], y[m], wts_all[m]
    n = len(tt)

    def failed(reason, **kw):
        nan2 = np.array([complex(np.nan, np.nan)] * 2)
        base = dict(eigenvalues=nan2, y_ss=math.nan, coefficients=nan2.copy(), kind='',
                    wn_rad_s=math.nan, zeta=math.nan, r2=math.nan, nrmse=math.nan,
                    eig_rel_std=np.array([np.inf, np.inf]), success=False, reason=reason,
                    t0=float(t0), n_points=n)
        base.update(kw)
        return SecondOrderFit(**base)

    if n < min_points:
        return failed(f'too few points after t0: {n} < {min_points}')
    span = tt[-1] - t0
    if not span > 0:
        return failed('no time span after t0')
    if float(np.ptp(yy)) <= 1e-9 * max(1.0, float(np.abs(yy).max())):
        return failed(f'the signal does not change after t0 (range {float(np.ptp(yy)):.3g})')
    tau = (tt - t0) / span          # scaled time in [0, 1]
    scale = float(np.ptp(yy)) or 1.0
    ys = (yy - yy.mean()) / scale
    dtau = float(np.median(np.diff(tau)))
    # what the sampling can resolve: oscillation below Nyquist, decay not faster than ~1 sample
    w_max = 0.95 * math.pi / dtau
    s_min, s_max = -3.0 / dtau, 8.0
    lb, ub = np.array([s_min, -3.0 / dtau]), np.array([s_max, w_max])

    def resid(theta):
        return _projected(theta, tau, ys, ww)[2]

    # coarse grid for starting points
    sig_grid = np.concatenate([-np.geomspace(0.3, -s_min * 0.8, 16), [0.0, 2.0]])
    w_grid = np.concatenate([-np.geomspace(0.3, 2.5 / dtau, 8), [0.0],
                             np.geomspace(0.5, 0.8 * w_max, 20)])
    costs = []
    for sg in sig_grid:
        for wg in w_grid:
            r = resid((sg, wg))
            costs.append((float(r @ r), sg, wg))
    costs.sort()
    starts = []
    for c, sg, wg in costs:
        if all(abs(sg - s2) > 0.2 * max(abs(sg), 1) or abs(wg - w2) > 0.2 * max(abs(wg), 1)
               for s2, w2 in starts):
            starts.append((sg, wg))
        if len(starts) >= max(n_starts - 1, 1):
            break
    try:  # FFT guess of the damped frequency
        f_dom = dominant_frequency(tau, ys)
        starts.append((-1.0, min(2 * math.pi * f_dom, 0.8 * w_max)))
    except ValueError:
        pass

    best = None
    n_tried = 0
    errors = []
    for th0 in starts:
        th0 = np.clip(np.asarray(th0, float), lb + 1e-9, ub - 1e-9)
        try:
            sol = optimize.least_squares(resid, th0, bounds=(lb, ub), x_scale='jac',
                                         xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            errors.append(f'{type(exc).__name__}: {exc}')
            continue
        n_tried += 1
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None:
        return failed('least_squares failed from every start: ' + '; '.join(errors[:3]))

    sig_s, w_s = best.x
    coef, top, r = _projected(best.x, tau, ys, ww)
    coef = coef.copy()
    coef[1:] *= math.exp(-top) if top < 700 else 0.0
    # back to physical units
    sigma = sig_s / span
    w_phys = w_s / span
    q = w_phys * abs(w_phys)
    y_ss = coef[0] * scale + yy.mean()
    a = coef[1] * scale
    b = coef[2] * scale / span   # S scales with time: S(tau / span; w span) = S(tau; w) / span
    resid_phys = (r / np.where(ww == 0, 1, ww)) * scale
    ss_res = float(resid_phys @ resid_phys)
    ss_tot = float(((yy - yy.mean()) ** 2).sum())
    r2 = 1 - ss_res / ss_tot if ss_tot > 0 else math.nan
    nrmse = math.sqrt(ss_res / n) / (float(np.ptp(yy)) or 1.0)

    if w_phys > 0:
        kind = 'underdamped'
        eig = np.array([complex(sigma, w_phys), complex(sigma, -w_phys)])
        c1 = 0.5 * (a - 1j * b / w_phys)
        coeffs = np.array([c1, np.conj(c1)])
    elif w_phys < 0:
        kind = 'overdamped'
        k = -w_phys
        eig = np.array([complex(sigma - k), complex(sigma + k)])  # fast first, slow last
        coeffs = np.array([0.5 * (a - b / k), 0.5 * (a + b / k)], complex)
    else:
        kind = 'critical'
        eig = np.array([complex(sigma), complex(sigma)])
        coeffs = np.array([complex(np.nan), complex(np.nan)])
    wn = math.sqrt(abs((eig[0] * eig[1]).real))
    zeta = -(eig[0] + eig[1]).real / (2 * wn) if wn > 0 else math.nan

    # uncertainty of (sigma_s, w_s) from the projected Jacobian (Golub-Pereyra)
    dof = max(n - 5, 1)
    s2 = float(r @ r) / dof
    J = best.jac
    try:
        cov = np.linalg.inv(J.T @ J) * s2 / span ** 2     # in physical 1/s units
        if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) < 0):
            raise np.linalg.LinAlgError('non-finite covariance')
        # d eig / d(sigma, w): underdamped (1, +-i), overdamped (1, -+1)
        if kind == 'underdamped':
            grads = [(1, 1j), (1, -1j)]
        else:
            grads = [(1, 1), (1, -1)]
        rel = []
        for lam, (gs, gw) in zip(eig, grads):
            g_re = np.array([np.real(gs), np.real(gw)])
            g_im = np.array([np.imag(gs), np.imag(gw)])
            var = g_re @ cov @ g_re + g_im @ cov @ g_im
            rel.append(math.sqrt(max(var, 0.0)) / max(abs(lam), 1e-300))
        rel = np.array(rel)
    except np.linalg.LinAlgError:
        rel = np.array([np.inf, np.inf])

    reasons, notes = [], []
    if best.status <= 0:
        reasons.append(f'least_squares did not converge (status {best.status}: {best.message})')
    if not (r2 >= r2_min):
        reasons.append(f'poor fit: R^2 = {r2:.3f} < {r2_min}')
    if np.isclose(sig_s, lb[0], rtol=1e-3) or np.isclose(sig_s, ub[0], rtol=1e-3) \
            or np.isclose(w_s, lb[1], rtol=1e-3) or np.isclose(w_s, ub[1], rtol=1e-3):
        reasons.append('eigenvalues at the edge of what the sampling resolves '
                       f'(sigma = {sigma:.3g} 1/s, w = {w_phys:.3g} rad/s)')
    if np.any(~(rel <= max_rel_std)):
        reasons.append('eigenvalues poorly determined: relative 1-sigma uncertainty '
                       + ', '.join(f'{v:.2g}' for v in rel) + f' > {max_rel_std}')
    slow_re = float(np.max(eig.real))
    if slow_re > 0:
        msg = f'unstable fit: an eigenvalue has real part {slow_re:.3g} 1/s > 0, no steady state'
        (notes if allow_unstable else reasons).append(msg)
    elif math.exp(slow_re * span) > 0.5:
        reasons.append('record too short to reach the steady state: the slowest mode decays '
                       f'only to {math.exp(slow_re * span):.2f} of its start within the fit')
    if n_tried < len(starts):
        notes.append(f'{len(starts) - n_tried} of {len(starts)} starts raised: '
                     + '; '.join(errors[:2]))
    return SecondOrderFit(eigenvalues=eig, y_ss=float(y_ss), coefficients=coeffs, kind=kind,
                          wn_rad_s=wn, zeta=float(zeta), r2=float(r2), nrmse=float(nrmse),
                          eig_rel_std=rel, success=not reasons, reason='; '.join(reasons),
                          t0=float(t0), n_points=n, sigma=float(sigma), q=float(q),
                          a=float(a), b=float(b), cost=float(best.cost), n_starts=n_tried,
                          notes=notes)


def fit_wingbeat_sets(stats: WingbeatStats, t0: float, **kw) -> dict:
    """`fit_second_order` of the per-beat max, min and mean: {'max': fit, 'min': fit, 'mean': fit}.

    Only the beats that start at or after t0 are used (a beat straddling t0
    mixes the response with the state before the change).
    """
    full = stats.t_start >= t0 - 1e-9
    out = {}
    for k in ('max', 'min', 'mean'):
        tt, yy = stats.series(k)
        out[k] = fit_second_order(tt[full], yy[full], t0, **kw)
    return out


def second_order_response(t, t0, y_ss, eigenvalues, coefficients) -> np.ndarray:
    """y_ss + sum c_i exp(l_i (t - t0)) for t >= t0 (real part), y_ss + sum c_i before."""
    t = np.asarray(t, float)
    tau = np.maximum(t - t0, 0.0)
    out = np.full(t.shape, complex(y_ss))
    for lam, c in zip(eigenvalues, coefficients):
        out = out + c * np.exp(lam * tau)
    return out.real


# --------------------------------------------------------------------------------------
# On a FlightLog
# --------------------------------------------------------------------------------------

#: Signals of a FlightLog by name: name -> (log -> (t, y) in SI, label, display unit, scale).
LOG_SIGNALS = {
    'u': (lambda g: (g.t, g.velocity_body[:, 0]), 'forward velocity u', 'm/s', 1.0),
    'v': (lambda g: (g.t, g.velocity_body[:, 1]), 'lateral velocity v', 'm/s', 1.0),
    'w': (lambda g: (g.t, g.velocity_body[:, 2]), 'vertical velocity w (body, down)', 'm/s',
          1.0),
    'speed': (lambda g: (g.t, g.speed), 'speed', 'm/s', 1.0),
    'altitude': (lambda g: (g.t, g.altitude), 'altitude', 'm', 1.0),
    'climb_rate': (lambda g: (g.t, g.climb_rate), 'climb rate', 'm/s', 1.0),
    'roll': (lambda g: (g.t, g.euler[:, 0]), 'roll', 'deg', 180 / math.pi),
    'pitch': (lambda g: (g.t, g.euler[:, 1]), 'pitch angle', 'deg', 180 / math.pi),
    'yaw': (lambda g: (g.t, g.yaw_unwrapped()), 'yaw (unwrapped)', 'deg', 180 / math.pi),
    'p': (lambda g: (g.t, g.rates_body[:, 0]), 'roll rate p', 'deg/s', 180 / math.pi),
    'q': (lambda g: (g.t, g.rates_body[:, 1]), 'pitch rate q', 'deg/s', 180 / math.pi),
    'r': (lambda g: (g.t, g.rates_body[:, 2]), 'yaw rate r', 'deg/s', 180 / math.pi),
    'aoa': (lambda g: (g.t, g.body_angle_of_attack), 'body angle of attack', 'deg',
            180 / math.pi),
}


def log_signal(log, name: str):
    """(t, y, label, unit, scale) of a named FlightLog signal (see LOG_SIGNALS); y in SI."""
    if name not in LOG_SIGNALS:
        raise ValueError(f'unknown signal {name!r}; choose from {", ".join(LOG_SIGNALS)}')
    fn, label, unit, scale = LOG_SIGNALS[name]
    t, y = fn(log)
    return np.asarray(t, float), np.asarray(y, float), label, unit, scale


def fit_flight_signal(log, signal: str, t0: float, t1: float | None = None,
                      beats: str = 'flap', **fit_kw) -> dict:
    """Section IV on one signal of a flight: per-wingbeat max/min/mean and their fits.

    beats: 'flap' (boundaries from the right_flap joint command, falling back to
    the commanded frequency if the log has no joints) or 'frequency'. Beats
    ending after t1 are dropped. Returns {'stats': WingbeatStats,
    'fits': {'max'|'min'|'mean': SecondOrderFit}, 'beats_from': str, 't0': t0,
    'signal': signal}; `fits_to_dict(result)` makes it JSON for a sweep result.
    """
    t, y, *_ = log_signal(log, signal)
    if beats not in ('flap', 'frequency'):
        raise ValueError(f"beats={beats!r}: expected 'flap' or 'frequency'")
    if beats == 'flap' and len(log.joint_t) and 'right_flap' in log.joint_names:
        stats = per_wingbeat(t, y, flap=log.joint('right_flap'), flap_t=log.joint_t)
        source = 'right_flap joint command'
    elif len(log.param_t) and len(log.frequency_hz):
        stats = per_wingbeat(t, y, frequency_hz=log.frequency_hz, freq_t=log.param_t)
        source = 'commanded frequency'
    else:
        raise ValueError('the log has neither the flap joint nor the commanded frequency')
    if t1 is not None:
        keep = stats.t_end <= t1
        stats = WingbeatStats(*(getattr(stats, f)[keep] for f in (
            't', 't_start', 't_end', 'max', 'min', 'mean', 't_max', 't_min')))
    return {'stats': stats, 'fits': fit_wingbeat_sets(stats, t0, **fit_kw),
            'beats_from': source, 't0': float(t0), 'signal': signal}


def fits_to_dict(result: dict) -> dict:
    """JSON form of `fit_flight_signal`'s result: {'max'|'min'|'mean': fit dict, ...}."""
    out = {k: f.to_dict() for k, f in result['fits'].items()}
    out['n_beats'] = int(len(result['stats']))
    out['beats_from'] = result['beats_from']
    return out
