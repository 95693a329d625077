"""The banked turn of the paper flight: its entry path, its limits, and the flight.

Three commands (docs/gain_search.md has the numbers they print):

* ``path``: the continuation of banked orbits from straight flight to the 40-deg
  orbit with the straight-flight gains (floquet_design.continuation; Newton on the
  map's state with roll_ref and asym_delta as unknowns). Its (roll_ref,
  asym_delta) pairs are the waypoints of config/scenarios/paper_flight.yaml's
  turn entry and recovery; a straight ramp of both leaves the orbits' region of
  attraction (the map then falls into a spin at 60 deg of roll).
* ``sweep``: from the 40-deg orbit, one setting is moved in small steps, the map
  settled at each (60 beats) and the orbit's roll, mean heading rate over the beat
  and speed printed; the evidence of how far the turn can be pushed (a faster
  heading rate needs a slower orbit, about g tan(phi) / V, and every setting that
  slows the orbit loses it within a few degrees or hundredths).
* ``flight``: the committed scenario flown in one process (as the main job builds
  it), with its checker figures.

Run:  python -m cpg_bringup.gains.turn_search path|sweep|flight [options]
"""
from __future__ import annotations

import argparse
import math
import warnings

import numpy as np

from cpg_controller.controller import ControllerSettings

from ..stability.loop_map import LoopMap
from .floquet_design import (SLOW_TRIM, STRAIGHT_GAINS, beat_heading_rate, climb_rate,
                             continuation)
from .flight_metrics import fly, fmt, load_scenario_data, metrics, trace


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


def sweep(name: str, values, beats=60, log=print, also=None):
    """From the 40-deg orbit of the path, move setting `name` (people's units) through
    `values` in order, settling at each. also: further settings changes (fields, SI)
    applied from the first value on (e.g. a larger lead_lag_diff_limit)."""
    P, base, path = turn_path(log=lambda s: None)
    x = path[-1][1]
    z = x[:P.size]
    fixed = dict(roll_ref=float(x[-2]), asym_delta=float(x[-1]), **(also or {}))
    log(f'40-deg orbit: roll_ref {math.degrees(fixed["roll_ref"]):.2f} deg, asym_delta '
        f'{math.degrees(fixed["asym_delta"]):.2f} deg')
    for v in values:
        key = name[:-4] if name.endswith('_deg') else name
        P.settings = base.replace(**dict(fixed, **{key: math.radians(v) if name.endswith(
            '_deg') else float(v)}))
        per_map = set_map_period(P, P.settings.frequency_hz)
        out = settle(P, z, max(1, beats // per_map))
        if out is None:
            log(f'{name} {v}: orbit lost')
            break
        z, (ph, hr, V, climb), sd = out
        log(f'{name} {v}: roll {math.degrees(ph):.1f} (+-{math.degrees(sd):.1f}) deg, heading '
            f'rate {math.degrees(hr):.1f} deg/s, V {V:.2f} m/s, climb {climb:.2f} m/s', flush=True)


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
    f = sub.add_parser('flight', help='fly config/scenarios/paper_flight.yaml in one process')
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
    else:
        log = fly(load_scenario_data())
        if a.trace > 0:
            print(trace(log, a.trace))
        print(fmt(metrics(log)))


if __name__ == '__main__':
    main()
