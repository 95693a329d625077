"""Slow dynamics as a reduced system (paper Section IV, Fig. 8 and 9): from a flight log
to the fits, over the modules that do each step (`wingbeats`, `spectra`, `schedules`,
`second_order`, whose names are also reachable here).

The flight is highly oscillatory at the wingbeat frequency. Following the
paper, each signal is reduced to three slow signals by taking, over every
wingbeat, its maximum, minimum and mean (`per_wingbeat`); each slow signal is
then fitted with the response of a general second-order system
(`fit_second_order`). Inputs are changed by steps and by ramps whose lengths are
drawn from an injected, seeded `numpy.random.Generator` (`InputSchedule`);
steady-state averages and FFT spectra are compared before and after each change
(`before_after`).

The fit model, its parametrization and its failure reasons: `second_order`.
"""
from __future__ import annotations

import math

import numpy as np

from .schedules import InputChange, InputSchedule  # noqa: F401 - the Section IV API
from .second_order import (SecondOrderFit, fit_second_order, fit_wingbeat_sets,  # noqa: F401
                           second_order_response)
from .spectra import before_after, spectral_peaks, spectrum, steady_state  # noqa: F401
from .wingbeats import (WingbeatStats, beat_boundaries_from_flap,  # noqa: F401
                        beat_boundaries_from_frequency, dominant_frequency, per_wingbeat)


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
