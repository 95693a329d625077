"""Torque pulses on a scenario's flight: which knocks does the closed loop ride out?

A gust-like test of the whole loop (controller, CPG, simulator in one process, as
`loop_config.build_loop` builds it): a body torque (`Simulator.set_disturbance`, Eq. 16's
B, body FRD) held for `duration_s` from `t_s`, sized by the pitch-rate (roll-, yaw-rate)
change it gives a body at rest, delta_omega = B duration / I (I from the vehicle file).
Each pulse's flight is compared with the undisturbed one:

    recovered  flies to the end, and by then the roll and the attitude rates are back
               within `--tol-deg` / `--tol-rate-deg-s` of the undisturbed flight's
    departed   the simulator stopped (ground, NaN, limits)
    not back   flew to the end but is still away from the undisturbed flight

Run:
    python -m cpg_bringup.studies.pulses [--scenario paper_flight] [--t 8] [--axis pitch]
        [--kicks-deg-s -134 -67 67 134] [--duration-s 0.1]
prints one line per pulse and a JSON summary. Measured figures: docs/beat_feedback.md.
"""
from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass

import numpy as np

from ..progress import ProgressBar
from ..closed_loop import _Recorder
from ..command_line import scenario_path, UnknownScenario
from ..gains.flight_metrics import build_loop, load_scenario_data
from ..loop_config import config_root

AXES = {'roll': 0, 'pitch': 1, 'yaw': 2}


@dataclass
class PulseResult:
    axis: str
    kick_deg_s: float
    outcome: str                 # 'recovered', 'departed', 'not back'
    t_end_s: float
    roll_gap_deg: float          # |roll - undisturbed roll| at the end (nan if departed)
    rate_gap_deg_s: float        # largest |p, q, r - undisturbed| over the last beat
    sync_max_deg: float          # largest synchronization error of the flight


def fly_with_pulse(scenario_data: dict, axis: int, torque_nm: float, t_s: float,
                   duration_s: float, until_s: float | None = None, cfg=None, progress=None):
    """The FlightLog of the scenario with the torque `torque_nm` about body `axis` held
    over [t_s, t_s + duration_s) (0: the undisturbed flight). progress(t): called with the
    simulated time once per control tick."""
    loop = build_loop(scenario_data, cfg=cfg)
    end = until_s if until_s is not None else loop.scenario.duration_s
    rec = _Recorder(loop)
    rec.body(loop)
    torque = np.zeros(3)
    for _ in range(int(round(end / loop.options.control_period_s))):
        torque[axis] = torque_nm if t_s <= loop.t + 1e-9 < t_s + duration_s else 0.0
        loop.sim.set_disturbance(torque_b=tuple(torque))
        rec.tick(loop, loop.step_tick())
        if progress is not None:
            progress(loop.t)
        if loop.event is not None:
            break
    return rec.log(loop)


def classify(log, reference, axis: str, kick_deg_s: float, tol_deg: float = 10.0,
             tol_rate_deg_s: float = 10.0, beat_s: float = 0.11) -> PulseResult:
    sync = float(np.degrees(np.abs(log.sync_errors)).max()) if log.sync_errors.size else 0.0
    if log.termination:
        return PulseResult(axis, kick_deg_s, 'departed', float(log.t[-1]), math.nan, math.nan,
                           sync)
    t_end = float(log.t[-1])
    last = log.t > t_end - beat_s
    roll_gap = abs(math.degrees(log.euler[-1, 0] - reference.euler[-1, 0]))
    rate_gap = float(np.degrees(np.abs(log.rates_body[last] - reference.rates_body[last])).max())
    back = roll_gap <= tol_deg and rate_gap <= tol_rate_deg_s
    return PulseResult(axis, kick_deg_s, 'recovered' if back else 'not back', t_end, roll_gap,
                       rate_gap, sync)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.studies.pulses',
                                 description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='paper_flight',
                    help='a name in config/scenarios/ or a YAML file')
    ap.add_argument('--t', type=float, default=8.0, help='pulse start [s]')
    ap.add_argument('--duration-s', type=float, default=0.1, help='pulse length [s]')
    ap.add_argument('--axis', choices=sorted(AXES), default='pitch')
    ap.add_argument('--kicks-deg-s', type=float, nargs='+', default=[-134.0, -67.0, 67.0, 134.0],
                    help='body-rate change each pulse gives a body at rest [deg/s]')
    ap.add_argument('--tol-deg', type=float, default=10.0)
    ap.add_argument('--tol-rate-deg-s', type=float, default=10.0)
    a = ap.parse_args(argv)
    if a.duration_s <= 0.0:
        ap.error('--duration-s must be > 0')
    cfg = config_root()
    try:
        data = load_scenario_data(scenario_path(a.scenario, cfg))
    except UnknownScenario as error:
        ap.error(str(error))
    axis = AXES[a.axis]
    loop = build_loop(data, cfg=cfg)
    i_axis = float(loop.sim.config.vehicle.inertia[axis, axis])
    # One bar over every flight: the undisturbed one, then one per kick.
    flight_s = loop.scenario.duration_s
    bar = ProgressBar(total=flight_s * (1 + len(a.kicks_deg_s)), unit='s sim',
                      desc=f'{a.axis} pulses on {loop.scenario.name}')
    done = [0.0]

    def progress(t):
        bar.set(done[0] + t)

    def flown(log):
        done[0] += flight_s
        bar.set(done[0])
        return log
    reference = flown(fly_with_pulse(data, axis, 0.0, a.t, a.duration_s, cfg=cfg,
                                     progress=progress))
    if reference.termination:
        bar.close()
        print(f'the undisturbed flight does not fly: {reference.termination}')
        return 1
    results = []
    for kick in a.kicks_deg_s:
        torque = math.radians(kick) * i_axis / a.duration_s
        r = classify(flown(fly_with_pulse(data, axis, torque, a.t, a.duration_s, cfg=cfg,
                                          progress=progress)),
                     reference, a.axis, kick, a.tol_deg, a.tol_rate_deg_s)
        results.append(r)
        if bar.tty:                      # the result line replaces the bar's
            bar.stream.write('\r\x1b[K')
        print(f'{a.axis} kick {kick:+7.1f} deg/s ({torque:+.4f} N m for {a.duration_s:g} s at '
              f'{a.t:g} s): {r.outcome} (end {r.t_end_s:.2f} s, roll gap {r.roll_gap_deg:.2f} '
              f'deg, rate gap {r.rate_gap_deg_s:.1f} deg/s, sync max {r.sync_max_deg:.2g} deg)',
              flush=True)
    bar.close()
    print(json.dumps([r.__dict__ for r in results]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
