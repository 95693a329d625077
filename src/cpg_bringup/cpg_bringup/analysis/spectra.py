"""Steady-state averages and FFT spectra before and after an input change (paper Section
IV: `before_after`). Part of `slow_dynamics`."""
from __future__ import annotations

import numpy as np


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
