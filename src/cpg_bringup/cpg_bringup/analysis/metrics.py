"""Scalar summaries of a flight (`FlightLog`): the numbers the scenarios are judged by.

SI units and radians everywhere; the dictionaries returned for summaries also
carry `_deg` (and `_deg_s` for rates) variants of each angle, for people.
Windows are half-open, t0 <= t < t1, on the body time base `log.t`; an empty
window raises ValueError naming it. Values at a given time are linearly
interpolated.
"""
from __future__ import annotations

import math

import numpy as np

from ..flightlog import FlightLog

_DEG = 180.0 / math.pi


def _mask(log: FlightLog, t0: float, t1: float) -> np.ndarray:
    m = log.window(t0, t1)
    if not m.any():
        raise ValueError(f'no body samples in the window [{t0}, {t1}) s '
                         f'(the log spans [{log.t[0] if len(log.t) else "?"}, '
                         f'{log.t[-1] if len(log.t) else "?"}] s)')
    return m


def _at(log: FlightLog, values: np.ndarray, t: float) -> float:
    if not len(log.t) or t < log.t[0] - 1e-12 or t > log.t[-1] + 1e-12:
        raise ValueError(f't = {t} s is outside the log [{log.t[0] if len(log.t) else "?"}, '
                         f'{log.t[-1] if len(log.t) else "?"}] s')
    return float(np.interp(t, log.t, values))


def _with_deg(d: dict) -> dict:
    """Add a `_deg` (or `_deg_s`) twin of every `_rad` (or `_rad_s`) entry."""
    out = dict(d)
    for k, v in d.items():
        if k.endswith('_rad_s'):
            out[k[:-len('_rad_s')] + '_deg_s'] = None if v is None else v * _DEG
        elif k.endswith('_rad'):
            out[k[:-len('_rad')] + '_deg'] = None if v is None else v * _DEG
    return out


def roll_stats(log: FlightLog, t0: float, t1: float) -> dict:
    """Roll angle over a window: mean, max, min and max |roll| [rad] (+ _deg)."""
    r = log.euler[_mask(log, t0, t1), 0]
    return _with_deg({'mean_roll_rad': float(r.mean()), 'max_roll_rad': float(r.max()),
                      'min_roll_rad': float(r.min()),
                      'max_abs_roll_rad': float(np.abs(r).max())})


def mean_roll(log: FlightLog, t0: float, t1: float) -> float:
    """Mean roll angle [rad] over t0 <= t < t1."""
    return roll_stats(log, t0, t1)['mean_roll_rad']


def max_abs_roll(log: FlightLog, t0: float, t1: float) -> float:
    """Largest |roll| [rad] over t0 <= t < t1."""
    return roll_stats(log, t0, t1)['max_abs_roll_rad']


def mean_yaw_rate(log: FlightLog, t0: float, t1: float) -> float:
    """Mean heading rate [rad/s] over [t0, t1]: the change of the unwrapped yaw over the window.

    The yaw is unwrapped first, so a turn through +-180 deg counts as the
    heading change it is. t0 and t1 are interpolated (not snapped to samples).
    """
    if not t1 > t0:
        raise ValueError(f'mean_yaw_rate: need t1 > t0, got [{t0}, {t1}]')
    psi = log.yaw_unwrapped()
    return (_at(log, psi, t1) - _at(log, psi, t0)) / (t1 - t0)


def altitude_gain(log: FlightLog, t0: float, t1: float) -> float:
    """Altitude at t1 minus altitude at t0 [m] (positive: climbed)."""
    return _at(log, log.altitude, t1) - _at(log, log.altitude, t0)


def max_abs_body_aoa(log: FlightLog, t0: float, t1: float) -> float:
    """Largest |body angle of attack| = |atan2(w, u)| [rad] over t0 <= t < t1."""
    return float(np.abs(log.body_angle_of_attack[_mask(log, t0, t1)]).max())


def final_values(log: FlightLog, window_s: float = 1.0) -> dict:
    """The end of the flight: roll at the last sample and averaged over the last `window_s`,
    yaw rate (unwrapped yaw) over the last `window_s`, final altitude and speed.

    Averaging over whole wingbeats (choose `window_s` as a multiple of the
    period) removes the flapping oscillation.
    """
    if len(log.t) < 2:
        raise ValueError('final_values: the log has fewer than two body samples')
    t1 = float(log.t[-1])
    t0 = max(float(log.t[0]), t1 - window_s)
    m = (log.t >= t0) & (log.t <= t1)
    return _with_deg({'t_end_s': t1, 'final_roll_rad': float(log.euler[-1, 0]),
                      'final_mean_roll_rad': float(log.euler[m, 0].mean()),
                      'final_yaw_rate_rad_s': mean_yaw_rate(log, t0, t1),
                      'final_altitude_m': float(log.altitude[-1]),
                      'final_speed_m_s': float(log.speed[-1])})


def nonfinite(log: FlightLog) -> dict:
    """First time any body state is NaN or infinite: {'finite': bool, 't_first_s', 'fields'}."""
    fields = {'position_ned': log.position_ned, 'velocity_body': log.velocity_body,
              'euler': log.euler, 'rates_body': log.rates_body}
    first = None
    bad = []
    for name, arr in fields.items():
        arr = np.asarray(arr, float).reshape(len(log.t), -1)
        rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        if rows.size:
            bad.append(name)
            ti = float(log.t[rows[0]])
            first = ti if first is None else min(first, ti)
    if len(log.t) and not np.all(np.isfinite(log.t)):
        bad.append('t')
    return {'finite': not bad, 't_first_s': first, 'fields': bad}


def ground_contact(log: FlightLog, ground_altitude_m: float | None = None) -> dict:
    """Whether and when the vehicle reached the ground.

    Contact is the first sample with altitude <= `ground_altitude_m` (altitude
    as `FlightLog.altitude`, -z NED relative to the start's reference), or a
    `termination` that mentions the ground. Returns {'contact': bool,
    't_contact_s': float | None, 'termination': str}.
    """
    t_c = None
    if ground_altitude_m is not None and len(log.t):
        idx = np.flatnonzero(log.altitude <= ground_altitude_m)
        if idx.size:
            t_c = float(log.t[idx[0]])
    term = log.termination or ''
    by_term = 'ground' in term.lower()
    if t_c is None and by_term and len(log.t):
        t_c = float(log.t[-1])
    return {'contact': t_c is not None, 't_contact_s': t_c, 'termination': term}


def sync_residual(log: FlightLog, t0: float, t1: float) -> dict:
    """Largest and rms |synchronization error| over every edge, cpg_state samples in
    [t0, t1] (Section III, Fig. 6b: first element of x_i - R(Delta_ij) rho_i/rho_j x_j)."""
    if not len(log.cpg_t) or not log.sync_errors.size:
        return {}
    m = (log.cpg_t >= t0) & (log.cpg_t <= t1)
    if not np.any(m):
        return {}
    e = np.abs(log.sync_errors[m])
    return _with_deg({'sync_max_abs_rad': float(e.max()),
                      'sync_rms_rad': float(np.sqrt(np.mean(e * e)))})


def summary(log: FlightLog, windows: dict | None = None, ground_altitude_m: float | None = None,
            final_window_s: float = 1.0) -> dict:
    """A flight's metrics as one JSON-friendly dict (SI and _deg).

    windows: {name: (t0, t1)}; for each, roll stats, mean yaw rate, altitude
    gain and max |body AoA| are reported under that name.
    """
    out = {'t_span_s': [float(log.t[0]), float(log.t[-1])] if len(log.t) else None,
           'n_samples': int(len(log.t)), 'events': [[float(t), str(s)] for t, s in log.events]}
    out['nonfinite'] = nonfinite(log)
    out['ground'] = ground_contact(log, ground_altitude_m)
    if out['nonfinite']['finite'] and len(log.t) >= 2:
        out['final'] = final_values(log, final_window_s)
    for name, (t0, t1) in (windows or {}).items():
        w = dict(roll_stats(log, t0, t1))
        w.update(_with_deg({'mean_yaw_rate_rad_s': mean_yaw_rate(log, t0, t1),
                            'max_abs_body_aoa_rad': max_abs_body_aoa(log, t0, t1)}))
        w['altitude_gain_m'] = altitude_gain(log, t0, t1)
        w.update(sync_residual(log, t0, t1))
        w['window_s'] = [float(t0), float(t1)]
        out[name] = w
    return out
