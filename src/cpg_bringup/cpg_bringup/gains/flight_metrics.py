"""Fly the main job's loop in one process with overrides, and measure the paper's targets.

Shared by the gain searches (glide_search, turn_search) and the paper-flight test:
`fly_with_overrides(scenario_data, overrides)` builds the loop from `config/` with
`loop_config` (controller settings over flight_controller.yaml, the vehicle, the CPG
network), with the controller settings `overrides` applied on top of the
file; `metrics(log)` returns the figures an independent checker reads from the
recorded flight (windows as in the paper's Section III).
"""
from __future__ import annotations

import math
import pathlib

import numpy as np
import yaml


def load_scenario_data(path=None) -> dict:
    from ..loop_config import config_root
    path = pathlib.Path(path) if path else config_root() / 'scenarios' / 'paper_flight_eq19.yaml'
    return yaml.safe_load(path.read_text())


def build_loop(scenario_data: dict, overrides: dict | None = None, cfg=None):
    """The loop of `loop_config.build_loop` for a scenario mapping, with controller
    `overrides` (people's names) and no joint recording."""
    from cpg_controller.scenario import scenario_from_mapping

    from ..closed_loop import LoopOptions
    from ..loop_config import build_loop as build
    return build(scenario_from_mapping(scenario_data, 'scenario'), cfg, overrides=overrides,
                 options=LoopOptions(record_joints=False))


def fly_with_overrides(scenario_data: dict, overrides: dict | None = None,
                       duration_s: float | None = None, cfg=None):
    """FlightLog of the scenario (duration_s: shorter runs for searches)."""
    loop = build_loop(scenario_data, overrides, cfg)
    return loop.run(duration_s if duration_s is not None else loop.scenario.duration_s)


def _window(log, t0, t1):
    return (log.t >= t0) & (log.t <= t1)


def metrics(log, turn=(15.0, 20.0), recovery_t=30.0) -> dict:
    """The paper-flight figures of a FlightLog (degrees, m, s)."""
    t = log.t
    euler = np.degrees(np.unwrap(log.euler, axis=0))
    roll = np.degrees(log.euler[:, 0])
    alt = -log.position_ned[:, 2]
    u, w = log.velocity_body[:, 0], log.velocity_body[:, 2]
    aoa = np.degrees(np.arctan2(w, u))
    # Global yaw rate: the derivative of the (unwrapped) heading.
    yaw_rate = np.gradient(euler[:, 2], t) if t.size > 2 else np.zeros_like(t)
    r_body = np.degrees(log.rates_body[:, 2])
    out = dict(t_end=float(t[-1]), termination=log.termination,
               finite=bool(np.all(np.isfinite(log.position_ned)) and np.all(np.isfinite(
                   log.euler))),
               min_alt=float(np.min(alt)), alt0=float(alt[0]))
    w10 = _window(log, 0.0, 10.0)
    out['alt_gain_0_10'] = float(alt[w10][-1] - alt[0]) if t[-1] >= 10.0 else float('nan')
    tw = _window(log, *turn)
    if t[-1] >= turn[1]:
        out['turn_roll_mean'] = float(np.mean(roll[tw]))
        out['turn_roll_min'] = float(np.min(roll[tw]))
        out['turn_roll_max'] = float(np.max(roll[tw]))
        out['turn_yaw_rate_mean'] = float((euler[tw, 2][-1] - euler[tw, 2][0])
                                          / (t[tw][-1] - t[tw][0]))
        out['turn_r_body_mean'] = float(np.mean(r_body[tw]))
        out['turn_speed_mean'] = float(np.mean(np.linalg.norm(log.velocity_body[tw], axis=1)))
        out['turn_climb'] = float(alt[tw][-1] - alt[tw][0])
    if t[-1] >= recovery_t - 1e-6:
        rw = _window(log, recovery_t - 1.0, recovery_t)   # the last second
        out['end_roll'] = float(roll[-1])
        out['end_roll_max_abs_last_s'] = float(np.max(np.abs(roll[rw])))
        out['end_yaw_rate_mean_last_s'] = float((euler[rw, 2][-1] - euler[rw, 2][0])
                                                / (t[rw][-1] - t[rw][0]))
        out['end_yaw_rate'] = float(yaw_rate[-1])
    tr = _window(log, 0.0, 3.0)
    out['aoa_max_0_3'] = float(np.max(aoa[tr]))
    out['aoa_min_0_3'] = float(np.min(aoa[tr]))
    out['pitch_range_0_3'] = (float(np.min(euler[tr, 1])), float(np.max(euler[tr, 1])))
    return out


def fmt(m: dict) -> str:
    parts = []
    for k, v in m.items():
        if isinstance(v, float):
            parts.append(f'{k} {v:.2f}')
        elif isinstance(v, tuple):
            parts.append(f'{k} ' + '/'.join(f'{x:.1f}' for x in v))
        elif v:
            parts.append(f'{k} {v}')
    return ', '.join(parts)


def trace(log, step_s: float = 0.5) -> str:
    """A line per step_s of the flight: altitude, speed, attitude, yaw rate, body aoa."""
    lines = []
    e = np.degrees(log.euler)
    r = np.degrees(log.rates_body)
    alt = -log.position_ned[:, 2]
    V = np.linalg.norm(log.velocity_body, axis=1)
    aoa = np.degrees(np.arctan2(log.velocity_body[:, 2], log.velocity_body[:, 0]))
    for k in np.arange(0.0, log.t[-1] + 1e-9, step_s):
        i = min(int(np.searchsorted(log.t, k)), log.t.size - 1)
        lines.append(f't {log.t[i]:5.2f} alt {alt[i]:6.2f} V {V[i]:5.2f} roll {e[i, 0]:6.1f} '
                     f'pitch {e[i, 1]:6.1f} yaw {e[i, 2]:7.1f} p {r[i, 0]:7.1f} q {r[i, 1]:7.1f}'
                     f' r {r[i, 2]:7.1f} aoa {aoa[i]:6.1f}')
    return '\n'.join(lines)


def fly_ticks(scenario_file, until_s: float, cfg=None, settings: dict | None = None,
              command_path: str | None = None):
    """Fly a scenario file (its settings updated by `settings`, people's names; on
    `command_path` if given, else its own) to until_s; per control tick the right flap
    oscillator's phase and the controller's estimate of it (cpg_controller, per-beat
    feedback) [rad]."""
    data = load_scenario_data(scenario_file)
    data['settings'] = dict(data.get('settings') or {}, **(settings or {}))
    if command_path is not None:
        data['command_path'] = command_path
    loop = build_loop(data, cfg=cfg)
    actual, estimate = [], []
    while loop.t < until_s - 1e-9:
        x = loop.cpg.state
        actual.append(math.atan2(x[0, 1], x[0, 0]))
        estimate.append(loop.controller.beat_section_estimate())
        loop.step_tick()
        if loop.event is not None:
            raise RuntimeError(f'{scenario_file}: {loop.event.message} before {until_s} s')
    return actual, estimate
