"""Commanded flight: random setpoint sequences in the envelope, flown and judged.

A sequence is a scenario: straight flapping flight from near the Eq. 19 orbit under the
per-tick laws, setpoint control on from t = 0 (the controller hands over to the
envelope's tracker after `setpoint_capture_s`), then `steps` setpoint steps of 5-6 s each:
left and right turns, a step straight across from one turn to the other, the airspeed
and climb-rate edges of the envelope's box, and a glide and back.

Judging (the same function for an in-process FlightLog and for a recording's /odom):
the wingbeat-averaged climb rate (altitude change over one beat), heading rate (ENU,
yaw change over one beat) and airspeed (mean |v| over one beat) against the step's
setpoint. A flapping step meets the tracking requirement when, from at most SETTLE_S
after the step until the next one, climb is within 0.15 m/s, heading rate within
max(8 deg/s, 10 %) and airspeed within 0.3 m/s; a glide step when it does not tumble.
Over the whole flight |roll| <= 75 deg, and from the handover on the CPG's largest
synchronization error <= 0.2 deg.

Run:  python -m cpg_bringup.commanded [--sequences 20] [--steps 6] [--seed 1]
                                      [--out runs/commanded] [--figure FILE]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import sys
import time

import numpy as np

BEAT_S = 0.11                      # the wingbeat (1 / 9.09 Hz)
SETTLE_S = 3.0
CLIMB_TOL = 0.15                   # [m/s]
RATE_TOL = math.radians(8.0)       # [rad/s], or 10 % of the setpoint
RATE_REL = 0.10
SPEED_TOL = 0.3                    # [m/s]
ROLL_LIMIT = math.radians(75.0)
SYNC_LIMIT = math.radians(0.2)
START_S = 5.0                      # the first step (after the capture and the handover)

# Near the Eq. 19 orbit of config/flight_controller.yaml (beat_feedback_straight's start).
INITIAL_STATE = {'position_ned_m': [0.0, 0.0, -100.0], 'velocity_body_m_s': [5.74, 0.0, 0.54],
                 'euler_deg': [0.0, 17.5, 0.0], 'omega_body_rad_s': [0.0, -4.11, 0.0]}
SETTINGS = {'mode': 'flapping', 'frequency_hz': 1.0 / BEAT_S, 'synchronized_ramp_s': 0.01,
            'k_theta': -2.0, 'setpoint_control': True, 'setpoint_capture_s': 2.0,
            'setpoint_airspeed': 5.8, 'setpoint_climb_rate': 0.0}
# The glide: the main flight's glide settings (config/scenarios/paper_flight_eq19.yaml).
GLIDE = {'amp_lead_lag_deg': 45.0, 'bias_lead_lag_deg': 16.0, 'bias_pitch_deg': -10.0}
FLAP = {'amp_lead_lag_deg': 15.0, 'bias_lead_lag_deg': -5.0, 'bias_pitch_deg': 0.0}


@dataclasses.dataclass
class Step:
    t: float
    mode: str
    airspeed_m_s: float
    climb_rate_m_s: float
    turn_rate_deg_s: float

    def event(self) -> dict:
        sp = {'mode': self.mode, 'airspeed_m_s': round(self.airspeed_m_s, 4),
              'climb_rate_m_s': round(self.climb_rate_m_s, 4),
              'turn_rate_deg_s': round(self.turn_rate_deg_s, 3)}
        return {'t': round(self.t, 3), 'label': self.label(), 'setpoint': sp,
                **({'set': GLIDE} if self.mode == 'gliding' else {})}

    def label(self) -> str:
        if self.mode == 'gliding':
            return 'glide'
        return (f'V {self.airspeed_m_s:.2f} h {self.climb_rate_m_s:+.2f} '
                f'r {self.turn_rate_deg_s:+.0f}')


def random_sequence(rng: np.random.Generator, box: dict, steps: int = 6,
                    glide: bool = True, t0: float = START_S) -> list:
    """`steps` setpoint steps of 5-6 s inside `box` (Envelope.box(): per axis (lo, hi),
    turn rate in rad/s): one of them straight across from a turn to the opposite one, one
    at an airspeed or climb edge, one a glide (and the next flapping again)."""
    v_lo, v_hi = box['airspeed_m_s']
    h_lo, h_hi = box['climb_rate_m_s']
    r_max = math.degrees(box['turn_rate_rad_s'][1])
    m = 0.02           # stay a little inside the box's edges (the interpolation's)
    kinds = ['turn', 'across', 'edge', 'random']
    if glide and steps >= 4:
        kinds.append('glide')
    kinds += ['random'] * max(0, steps - len(kinds))
    order = list(rng.permutation(kinds[:steps]))
    if 'glide' in order and order.index('glide') == steps - 1:
        order[-1], order[-2] = order[-2], order[-1]     # the glide is followed by flapping
    if 'across' in order and order.index('across') == 0:
        order[0], order[1] = order[1], order[0]
    out, t, last_r = [], t0, 0.0
    for kind in order:
        v = rng.uniform(v_lo + m, v_hi - m)
        h = rng.uniform(h_lo + m, h_hi - m)
        r = rng.uniform(-r_max + 1, r_max - 1)
        if kind == 'turn':
            r = rng.choice([-1, 1]) * rng.uniform(0.5 * r_max, r_max - 1)
        elif kind == 'across':
            if abs(last_r) < 0.3 * r_max:
                out[-1].turn_rate_deg_s = last_r = rng.choice([-1, 1]) * rng.uniform(
                    0.6 * r_max, r_max - 1)
            r = -last_r
        elif kind == 'edge':
            if rng.random() < 0.5:
                v = (v_lo + m) if rng.random() < 0.5 else (v_hi - m)
            else:
                h = (h_lo + m) if rng.random() < 0.5 else (h_hi - m)
        mode = 'gliding' if kind == 'glide' else 'flapping'
        out.append(Step(t, mode, v, h, 0.0 if mode == 'gliding' else r))
        last_r = out[-1].turn_rate_deg_s
        t += rng.uniform(5.0, 6.0)
    out.append(Step(t, 'end', 0, 0, 0))        # the end of the last step
    return out


def sequence_scenario(steps: list, name: str = 'commanded') -> dict:
    timeline = []
    prev = 'flapping'
    for s in steps[:-1]:
        e = s.event()
        if s.mode == 'flapping' and prev == 'gliding':
            e['set'] = FLAP
        timeline.append(e)
        prev = s.mode
    return {'name': name, 'duration_s': round(steps[-1].t, 3), 'initial_state': INITIAL_STATE,
            'settings': dict(SETTINGS), 'command_path': 'trajectory', 'timeline': timeline}


# -- judging ---------------------------------------------------------------------------
def beat_averages(t, position_ned, velocity_body, euler):
    """Trailing one-beat averages at each sample from one beat on: (t, climb [m/s],
    heading rate ENU [rad/s], airspeed [m/s])."""
    t = np.asarray(t, float)
    dt = np.median(np.diff(t))
    k = max(1, int(round(BEAT_S / dt)))
    alt = -np.asarray(position_ned)[:, 2]
    yaw = np.unwrap(np.asarray(euler)[:, 2])
    speed = np.linalg.norm(np.asarray(velocity_body), axis=1)
    span = t[k:] - t[:-k]
    climb = (alt[k:] - alt[:-k]) / span
    rate = -(yaw[k:] - yaw[:-k]) / span                # NED yaw rate -> ENU heading rate
    c = np.concatenate([[0.0], np.cumsum(speed)])
    airspeed = (c[k + 1:] - c[1:-k]) / k               # samples (i-k, i]
    return t[k:], climb, rate, airspeed


@dataclasses.dataclass
class StepResult:
    label: str
    mode: str
    t: float
    settle_s: float | None       # None: never settled
    climb_error: float           # largest |error| after settling (or over the step)
    rate_error_deg_s: float
    speed_error: float
    ok: bool


def judge(t, position_ned, velocity_body, euler, steps: list, sync=None,
          handover_s: float | None = None) -> dict:
    """Per-step settling time and steady error, and the flight's roll and sync checks.
    sync: (t, largest error per sample [rad]) or None."""
    ta, climb, rate, speed = beat_averages(t, position_ned, velocity_body, euler)
    roll_max = float(np.max(np.abs(np.asarray(euler)[:, 0])))
    results = []
    for s, nxt in zip(steps[:-1], steps[1:]):
        w = (ta >= s.t) & (ta < nxt.t)
        if s.mode == 'gliding':
            ok = bool(np.all(np.abs(np.asarray(euler)[(np.asarray(t) >= s.t)
                                                      & (np.asarray(t) < nxt.t), 0])
                             < ROLL_LIMIT))
            results.append(StepResult(s.label(), s.mode, s.t, None, math.nan, math.nan,
                                      math.nan, ok))
            continue
        r_sp = math.radians(s.turn_rate_deg_s)
        e_c = np.abs(climb[w] - s.climb_rate_m_s)
        e_r = np.abs(rate[w] - r_sp)
        e_v = np.abs(speed[w] - s.airspeed_m_s)
        inside = (e_c <= CLIMB_TOL) & (e_r <= max(RATE_TOL, RATE_REL * abs(r_sp))) & (
            e_v <= SPEED_TOL)
        tw = ta[w]
        # The first sample from which every later one of the step is inside.
        bad = np.nonzero(~inside)[0]
        first = 0 if bad.size == 0 else bad[-1] + 1
        settle = None if first >= tw.size else float(tw[first] - s.t)
        after = slice(first, None) if settle is not None else slice(None)
        ok = settle is not None and settle <= SETTLE_S
        results.append(StepResult(
            s.label(), s.mode, s.t, settle, float(e_c[after].max()) if e_c.size else math.nan,
            float(np.degrees(e_r[after].max())) if e_r.size else math.nan,
            float(e_v[after].max()) if e_v.size else math.nan, ok))
    sync_max = None
    if sync is not None and handover_s is not None:
        st, se = sync
        mask = np.asarray(st) >= handover_s
        sync_max = float(np.max(se[mask])) if np.any(mask) else None
    return {'steps': [dataclasses.asdict(r) for r in results],
            'roll_max_deg': math.degrees(roll_max),
            'roll_ok': roll_max <= ROLL_LIMIT,
            'sync_max_deg': None if sync_max is None else math.degrees(sync_max),
            'sync_ok': sync_max is None or sync_max <= SYNC_LIMIT,
            'fraction_ok': float(np.mean([r.ok for r in results])) if results else 0.0}


def fly_in_process(scenario_data: dict):
    """The sequence flown by the cores in one process (the main job's loop)."""
    from .gains.flight_metrics import build_loop
    loop = build_loop(scenario_data)
    log = loop.run()
    return loop, log


def judge_log(log, steps: list, handover_s: float | None = None) -> dict:
    sync = (log.cpg_t, np.max(np.abs(log.sync_errors), axis=1)) if log.sync_errors.size \
        else None
    return judge(log.t, log.position_ned, log.velocity_body, log.euler, steps, sync=sync,
                 handover_s=handover_s)


def _print_result(i, res, out=sys.stdout):
    for s in res['steps']:
        settle = '  -  ' if s['settle_s'] is None else f"{s['settle_s']:5.2f}"
        print(f"  seq {i:2d} t {s['t']:5.1f} {s['label']:<26} settle {settle} s  err climb "
              f"{s['climb_error']:.3f} m/s rate {s['rate_error_deg_s']:.1f} deg/s speed "
              f"{s['speed_error']:.3f} m/s  {'ok' if s['ok'] else 'FAIL'}", file=out)
    print(f"  seq {i:2d}: roll max {res['roll_max_deg']:.1f} deg, sync max "
          f"{res['sync_max_deg'] if res['sync_max_deg'] is None else round(res['sync_max_deg'], 3)}"
          f" deg, {100 * res['fraction_ok']:.0f} % of steps ok", file=out)


def run(n_sequences: int, steps: int, seed: int, out_dir=None, figure=None,
        log=print) -> dict:
    from cpg_controller.envelope import load_default
    env = load_default()
    box = env.box()
    rng = np.random.default_rng(seed)
    all_steps, flights = [], []
    t0 = time.time()
    for i in range(n_sequences):
        seq = random_sequence(rng, box, steps=steps)
        data = sequence_scenario(seq, f'commanded_{seed}_{i}')
        loop, flog = fly_in_process(data)
        handover = SETTINGS['setpoint_capture_s'] + 1.0
        res = judge_log(flog, seq, handover_s=handover)
        res['scenario'] = data
        res['termination'] = flog.termination
        flights.append(res)
        all_steps += res['steps']
        _print_result(i, res)
        log(f'[{i + 1}/{n_sequences}] {time.time() - t0:.0f} s')
        if figure is not None and i == 0:
            plot(flog, seq, figure)
    ok = [s['ok'] for s in all_steps]
    flapping = [s for s in all_steps if s['mode'] == 'flapping']
    summary = {
        'sequences': n_sequences, 'steps': len(all_steps), 'seed': seed,
        'fraction_ok': float(np.mean(ok)) if ok else 0.0,
        'flights_ok': float(np.mean([f['roll_ok'] and f['sync_ok'] and
                                     all(s['ok'] for s in f['steps']) for f in flights])),
        'settle_s_max': max((s['settle_s'] for s in flapping if s['settle_s'] is not None),
                            default=None),
        'roll_max_deg': max(f['roll_max_deg'] for f in flights),
        'sync_max_deg': max((f['sync_max_deg'] for f in flights
                             if f['sync_max_deg'] is not None), default=None),
        'box': {k: list(v) for k, v in box.items()},
        'flights': flights,
    }
    print(f"{summary['steps']} steps in {n_sequences} sequences: "
          f"{100 * summary['fraction_ok']:.1f} % meet the tracking requirement; "
          f"largest settling time {summary['settle_s_max']} s, largest |roll| "
          f"{summary['roll_max_deg']:.1f} deg, largest sync error {summary['sync_max_deg']} deg")
    if out_dir is not None:
        out = pathlib.Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'commanded.json').write_text(json.dumps(summary, indent=1))
        print(f'wrote {out / "commanded.json"}')
    return summary


def plot(flog, steps: list, path) -> None:
    """Commanded vs flown: climb rate, heading rate, airspeed, roll."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    ta, climb, rate, speed = beat_averages(flog.t, flog.position_ned, flog.velocity_body,
                                           flog.euler)
    fig, ax = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    tt = [s.t for s in steps]

    def stairs(a, values):
        a.step(tt, values + [values[-1]], where='post', color='k', lw=1.2, label='commanded')
    flap = [s for s in steps[:-1]]
    stairs(ax[0], [s.climb_rate_m_s if s.mode == 'flapping' else np.nan for s in flap])
    ax[0].plot(ta, climb, lw=0.8, label='flown (beat average)')
    ax[0].set_ylabel('climb [m/s]')
    stairs(ax[1], [s.turn_rate_deg_s if s.mode == 'flapping' else np.nan for s in flap])
    ax[1].plot(ta, np.degrees(rate), lw=0.8)
    ax[1].set_ylabel('heading rate\nENU [deg/s]')
    stairs(ax[2], [s.airspeed_m_s if s.mode == 'flapping' else np.nan for s in flap])
    ax[2].plot(ta, speed, lw=0.8)
    ax[2].set_ylabel('airspeed [m/s]')
    ax[3].plot(flog.t, np.degrees(flog.euler[:, 0]), lw=0.8)
    ax[3].set_ylabel('roll [deg]')
    ax[3].set_xlabel('t [s]')
    for s in steps[:-1]:
        for a in ax:
            a.axvline(s.t, color='0.8', lw=0.6)
        if s.mode == 'gliding':
            for a in ax:
                a.axvspan(s.t, steps[steps.index(s) + 1].t, color='0.93')
    ax[0].legend(loc='upper right', fontsize=8)
    fig.suptitle('Commanded vs flown (one random setpoint sequence, in one process)')
    fig.tight_layout()
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sequences', type=int, default=20)
    ap.add_argument('--steps', type=int, default=6)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--out', default='runs/commanded', help='directory for commanded.json')
    ap.add_argument('--figure', default=None, help='commanded vs flown of the first sequence')
    ap.add_argument('--write-scenario', default=None,
                    help='only write the first sequence as a scenario file (for make run)')
    a = ap.parse_args(argv)
    if a.write_scenario:
        from cpg_controller.envelope import load_default
        import yaml
        seq = random_sequence(np.random.default_rng(a.seed), load_default().box(), a.steps)
        pathlib.Path(a.write_scenario).write_text(yaml.safe_dump(sequence_scenario(seq),
                                                                 sort_keys=False))
        print(f'wrote {a.write_scenario}')
        return 0
    summary = run(a.sequences, a.steps, a.seed, a.out, a.figure,
                  log=lambda m: print(m, file=sys.stderr, flush=True))
    return 0 if summary['fraction_ok'] == 1.0 else 1


if __name__ == '__main__':
    sys.exit(main())
