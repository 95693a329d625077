"""The banked turn of the paper flight: its entry path, its limits, and the flight.

Commands (docs/gain_search.md has the numbers they print):

* ``path``: the continuation of banked orbits from straight flight to the 40-deg
  orbit with the straight-flight gains (floquet_design.continuation; Newton on the
  map's state with roll_ref and asym_delta as unknowns). Its (roll_ref,
  asym_delta) pairs are the waypoints of config/scenarios/paper_flight_eq19.yaml's
  turn entry and recovery; a straight ramp of both leaves the orbits' region of
  attraction (the map then falls into a spin at 60 deg of roll).
* ``sweep``: from the 40-deg orbit, one setting is moved in small steps, the map
  settled at each (60 beats) and the orbit's roll, mean heading rate over the beat
  and speed printed; the evidence of how far the turn can be pushed (a faster
  heading rate needs a slower orbit, about g tan(phi) / V, and every setting that
  slows the orbit loses it within a few degrees or hundredths).
* ``orbit``: as ``sweep``, but each value's orbit is the map's fixed point (Newton
  shooting from the previous one) with its largest Floquet multipliers: settling
  alone does not reach the orbit (a multiplier ~0.99 decays over ~100 beats).
* ``speed``: Newton continuation of the 40-deg orbit toward lower speed, with roll_ref,
  asym_delta and one lift/drag setting as unknowns and roll, speed and climb as
  constraints (floquet_design.turn_orbit).
* ``bank``: the committed flight with the settings of its bank entry at 14 s
  replaced (people's names), each returned from 25 s to its value before the bank.
* ``flight``: the committed scenario flown in one process (as the main job builds
  it), with its checker figures.

Run:  python -m cpg_bringup.gains.turn_search path|sweep|orbit|speed|bank|flight [options]
"""
from __future__ import annotations

import argparse
import math
import warnings

import numpy as np

from cpg_controller.controller import ControllerSettings

from ..orbits.floquet import find_periodic_orbit
from ..orbits.loop_map import LoopMap
from .floquet_design import (SLOW_TRIM, STRAIGHT_GAINS, beat_heading_rate, climb_rate,
                             continuation, radius, turn_orbit)
from .flight_metrics import fly_with_overrides, fmt, load_scenario_data, metrics, trace


def straight_base(**changes) -> ControllerSettings:
    return ControllerSettings.from_mapping(dict(SLOW_TRIM, **STRAIGHT_GAINS, **changes))


def turn_path(roll_deg=40.0, rate_deg_s=95.0, steps=10, log=print):
    """The continuation path (heading rate at the section); returns (P, base, path)."""
    base = straight_base()
    P = LoopMap(base)
    path = continuation(P, base, math.radians(roll_deg), math.radians(rate_deg_s), steps=steps,
                        log=lambda s: log('  ' + s), rate_kind='section_heading_rate')
    return P, base, path


def settle(P: LoopMap, z: np.ndarray, beats: int):
    """P iterated `beats` times; (z, roll, heading rate, speed, climb) means over the last
    10 beats and the roll's standard deviation, or None when lost."""
    hist = []
    for _ in range(beats):
        try:
            z = P(z)
        except FloatingPointError:
            return None
        if not np.all(np.isfinite(z)) or abs(z[3]) > 1.4:
            return None
        hist.append((z[3], beat_heading_rate(P), float(np.linalg.norm(z[:3])), climb_rate(z)))
    h = np.array(hist[-10:])
    return z, h.mean(axis=0), float(h[:, 0].std())


def people_changes(pairs) -> dict:
    """['name=value', ...] (people's names, angles as <name>_deg) as settings fields."""
    from cpg_controller.controller import to_internal
    return to_internal({k: float(v) for k, v in (p.split('=', 1) for p in pairs or ())})


def set_map_period(P: LoopMap, frequency_hz: float, max_beats: int = 4) -> int:
    """Make one evaluation of P span the fewest whole wingbeats (up to max_beats) that fill
    a whole number of control ticks at frequency_hz (9.52 Hz: 2 beats in 21 ticks);
    returns the beats per evaluation. The heading rate printed is then the mean over them."""
    dt = P.loop.options.control_period_s
    for k in range(1, max_beats + 1):
        ticks = k / (frequency_hz * dt)
        if abs(ticks - round(ticks)) < 1e-6:
            P.ticks = int(round(ticks))
            return k
    raise ValueError(f'{frequency_hz} Hz: no whole number of ticks in {max_beats} beats')


def _from_the_40_deg_orbit(also=None):
    """(map, base settings, section state, the turn's settings with `also`) at the end of
    the continuation path (the 40-deg orbit)."""
    P, base, path = turn_path(log=lambda s: None)
    x = path[-1][1]
    fixed = dict(dict(roll_ref=float(x[-2]), asym_delta=float(x[-1])), **(also or {}))
    return P, base, x[:P.size], fixed


def sweep(name: str, values, beats=60, log=print, also=None):
    """From the 40-deg orbit of the path, move setting `name` (people's units) through
    `values` in order, settling at each. also: further settings changes (fields, SI)
    applied from the first value on (e.g. a larger lead_lag_diff_limit)."""
    P, base, z, fixed = _from_the_40_deg_orbit(also)
    log(f'40-deg orbit: roll_ref {math.degrees(fixed["roll_ref"]):.2f} deg, asym_delta '
        f'{math.degrees(fixed["asym_delta"]):.2f} deg')
    for v in values:
        key = name[:-4] if name.endswith('_deg') else name
        P.settings = base.replace(**dict(fixed, **{key: math.radians(v) if name.endswith(
            '_deg') else float(v)}))
        try:
            per_map = set_map_period(P, P.settings.frequency_hz)
        except ValueError as exc:
            log(f'{name} {v}: skipped ({exc})')
            continue
        out = settle(P, z, max(1, beats // per_map))
        if out is None:
            log(f'{name} {v}: orbit lost')
            break
        z, (ph, hr, V, climb), sd = out
        log(f'{name} {v}: roll {math.degrees(ph):.1f} (+-{math.degrees(sd):.1f}) deg, heading '
            f'rate {math.degrees(hr):.1f} deg/s, V {V:.2f} m/s, climb {climb:.2f} m/s', flush=True)


def _value(name: str, v: float) -> tuple:
    """(field, SI value) of a people's name and value."""
    return (name[:-4], math.radians(v)) if name.endswith('_deg') else (name, float(v))


def _orbit_line(P: LoopMap, z: np.ndarray) -> str:
    """Roll, pitch, mean heading rate, speed, climb and the four largest |multipliers|
    of the orbit through z (the near-1 pair holds the CPG's phase direction, which the
    control ticks make only nearly neutral, and the slow mode)."""
    _, mu = radius(P, z)
    P(z)
    return (f'roll {math.degrees(z[3]):.1f} pitch {math.degrees(z[4]):.1f} deg, heading rate '
            f'{math.degrees(beat_heading_rate(P)):.1f} deg/s, V {np.linalg.norm(z[:3]):.2f} m/s, '
            f'climb {climb_rate(z):.2f} m/s | |mu| {np.round(np.abs(mu[:4]), 3)}')


def orbits(name: str, values, settle_beats=0, also=None, log=print):
    """From the 40-deg orbit, the fixed point of the map (Newton) at each value of `name`."""
    P, base, z, fixed = _from_the_40_deg_orbit(also)
    for v in values:
        key, val = _value(name, v)
        P.settings = base.replace(**dict(fixed, **{key: val}))
        try:
            set_map_period(P, P.settings.frequency_hz)   # a frequency changes the beat
        except ValueError as exc:
            log(f'{name} {v}: skipped ({exc})')
            continue
        try:
            o = find_periodic_orbit(P, z, P.default_eps(), tol=1e-7, max_iter=20,
                                    settle=settle_beats)
        except FloatingPointError:
            o = None
        if o is None or not o.residual < 1e-4:
            log(f'{name} {v}: no fixed point found (Newton residual '
                f'{o.residual if o else float("inf"):.1e})')
            break
        z = o.x
        log(f'{name} {v}: {_orbit_line(P, z)}', flush=True)


def speed_continuation(name: str, speeds, climb=0.02, log=print):
    """Banked orbits at 40 deg of roll, climb `climb` [m/s] and each speed [m/s]: Newton on
    (z, roll_ref, asym_delta, name) from the 40-deg orbit, one speed after the other."""
    P, base, path = turn_path(log=lambda s: None)
    x0 = path[-1][1]
    n = P.size
    key = name[:-4] if name.endswith('_deg') else name
    if key == 'frequency_hz':
        raise ValueError('speed: the frequency cannot be an unknown here (the map spans '
                         'whole control ticks); use orbit frequency_hz ... instead')
    unknowns = ('roll_ref', 'asym_delta', key)
    x = np.concatenate([x0, [getattr(base, key)]])
    for V in speeds:
        xn, res = turn_orbit(P, base, math.radians(40.0), float(V), x, tol=1e-6, max_iter=15,
                             unknowns=unknowns, extra={'climb': climb}, rate_kind='speed')
        if not res < 1e-3:
            log(f'V {V}: Newton stalled (residual {res:.1e})')
            break
        x = xn
        scale = math.degrees(1.0) if name.endswith('_deg') else 1.0
        log(f'V {V}: roll_ref {math.degrees(x[n]):.2f} asym_delta {math.degrees(x[n + 1]):.2f} '
            f'{name} {x[n + 2] * scale:.3f} | {_orbit_line(P, x[:n])}', flush=True)


BANK_T, BACK_T = 14.0, 25.0


def bank_variant(changes: dict, data=None) -> dict:
    """The committed scenario with the bank entry's settings at BANK_T replaced by
    `changes` (people's names); every changed setting but roll_ref returns from BACK_T
    over 3 s to its value before the bank (roll_ref follows the recovery path)."""
    import copy
    from cpg_controller.controller import to_people
    from ..loop_config import controller_settings_from_params_file, config_root
    d = copy.deepcopy(data or load_scenario_data())
    cfg = config_root() / 'flight_controller.yaml'
    before = to_people(controller_settings_from_params_file(cfg))
    before.update(d.get('settings') or {})
    timeline = [e for e in d['timeline'] if e.get('label') not in ('slower bank',
                                                                    'flap amplitude back')]
    for e in timeline:
        if e['t'] < BANK_T:
            before.update(e['set'])
    timeline.append({'t': BANK_T, 'label': 'slower bank', 'ramp_s': 1.0, 'set': dict(changes)})
    back = {k: before[k] for k in changes if k != 'roll_ref_deg'}
    if back:
        timeline.append({'t': BACK_T, 'label': 'flap amplitude back', 'ramp_s': 3.0,
                         'set': back})
    d['timeline'] = sorted(timeline, key=lambda e: e['t'])
    return d


def bank_line(changes: dict) -> str:
    m = metrics(fly_with_overrides(bank_variant(changes)))
    ok = (m['t_end'] >= 29.99 and m['finite'] and m['min_alt'] > 0.0
          and m.get('end_roll_max_abs_last_s', 99.0) < 10.0
          and abs(m.get('end_yaw_rate_mean_last_s', 99.0)) < 10.0)
    g = {k: m.get(k, float('nan')) for k in (
        'turn_roll_mean', 'turn_roll_min', 'turn_roll_max', 'turn_yaw_rate_mean',
        'turn_speed_mean', 'end_roll_max_abs_last_s', 'end_yaw_rate_mean_last_s')}
    return (f'{changes}: roll {g["turn_roll_mean"]:.1f} ({g["turn_roll_min"]:.1f}..'
            f'{g["turn_roll_max"]:.1f}) deg, heading rate {g["turn_yaw_rate_mean"]:.1f} deg/s, '
            f'V {g["turn_speed_mean"]:.2f} m/s in 15-20 s | last second: roll max '
            f'{g["end_roll_max_abs_last_s"]:.1f} deg, heading rate '
            f'{g["end_yaw_rate_mean_last_s"]:.1f} deg/s | min alt {m["min_alt"]:.1f} m: '
            f'{"recovers" if ok else "LOST"}')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('path', help='the continuation path to the 40-deg orbit')
    p.add_argument('--roll-deg', type=float, default=40.0)
    p.add_argument('--rate-deg-s', type=float, default=95.0, help='at the section')
    p.add_argument('--steps', type=int, default=10)
    s = sub.add_parser('sweep', help='move one setting from the 40-deg orbit')
    s.add_argument('name', help='a ControllerSettings name, angles as <name>_deg')
    s.add_argument('values', type=float, nargs='+')
    s.add_argument('--beats', type=int, default=60)
    s.add_argument('--set', nargs='*', default=[], metavar='NAME=VALUE',
                   help='further settings (people\'s names) held through the sweep')
    o = sub.add_parser('orbit', help='fixed points (Newton) while one setting moves')
    o.add_argument('name', help='a ControllerSettings name, angles as <name>_deg')
    o.add_argument('values', type=float, nargs='+')
    o.add_argument('--settle', type=int, default=0, help='beats settled before each Newton')
    o.add_argument('--set', nargs='*', default=[], metavar='NAME=VALUE')
    c = sub.add_parser('speed', help='40-deg orbits toward lower speed (Newton continuation)')
    c.add_argument('name', help='the third unknown, e.g. amp_flap_deg')
    c.add_argument('speeds', type=float, nargs='+', help='[m/s], in order')
    c.add_argument('--climb', type=float, default=0.02, help='[m/s]')
    b = sub.add_parser('bank', help='the flight with other settings in the bank (from 14 s)')
    b.add_argument('variants', nargs='+', metavar='NAME=VALUE[,NAME=VALUE...]',
                   help='one flight per argument')
    f = sub.add_parser('flight', help='fly config/scenarios/paper_flight_eq19.yaml in one process')
    f.add_argument('--trace', type=float, default=1.0, help='trace step [s] (0: none)')
    a = ap.parse_args(argv)
    warnings.filterwarnings('ignore', category=RuntimeWarning)
    if a.cmd == 'path':
        _, _, path = turn_path(a.roll_deg, a.rate_deg_s, a.steps)
        print('waypoints (roll_ref_deg, asym_delta_deg):')
        for s_, x, *_ in path:
            print(f'  s {s_:.1f}: {math.degrees(x[-2]):.2f}, {math.degrees(x[-1]):.2f}')
    elif a.cmd == 'sweep':
        sweep(a.name, a.values, a.beats, also=people_changes(a.set))
    elif a.cmd == 'orbit':
        orbits(a.name, a.values, a.settle, also=people_changes(a.set))
    elif a.cmd == 'speed':
        speed_continuation(a.name, a.speeds, a.climb)
    elif a.cmd == 'bank':
        for v in a.variants:
            print(bank_line({k: float(x) for k, x in (p.split('=', 1) for p in v.split(','))}),
                  flush=True)
    else:
        log = fly_with_overrides(load_scenario_data())
        if a.trace > 0:
            print(trace(log, a.trace))
        print(fmt(metrics(log)))


if __name__ == '__main__':
    main()
