"""The paper's runs behind Fig. 4, Fig. 8 and Fig. 9, as functions the CLI calls.

* `split_cycle_run`: Fig. 4, the split-cycle waveform made two ways on the same
  network (configuration A): frequency switching in the Hopf oscillator (Eq. 3,
  `CpgParameters.split_cycle_delta_rad_s`) and the pattern layer
  (`SplitCyclePattern`, constant omega). Both periods are measured and must be
  2 pi / omega; the falling (top to bottom) and rising halves are measured too.
  `recording_split_cycle` measures the same on the /joint_commands of a recording.
* `slow_dynamics_run`: Section IV / Fig. 8, one flight with a step and a ramp of
  the flapping frequency and of Delta_0 (ramp lengths drawn from a seeded
  generator through `InputSchedule`), then per-wingbeat max/min/mean and
  second-order fits after every change (`analyse_changes`, which also works on
  any FlightLog whose events mark the changes).
* `bias_point` / `sweep_bias`: Fig. 9, one flight per Delta_0 with a step into
  it (or a frequency step at it), fitted per signal, through `run_sweep`.

Flights run in-process (`cpg_bringup.loop_config.fly_in_process`) from the
config/ files: the controller's settings come from config/flight_controller.yaml
and the scenario's own `settings` override the longitudinal ones (`BASE_SETTINGS`),
so that the runs do not depend on gains being tuned there. Every scenario starts
flapping at t = 0 from `INITIAL_STATE` (a near-trim straight flight).
Angles in rad inside, `_deg` in names and on the command line.
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path
import re

import numpy as np

from . import slow_dynamics as sd
from ..loop_config import config_root, fly_in_process

#: The near-trim straight flapping flight (flies ~5.5 m/s, pitch ~16 deg, climbs).
INITIAL_STATE = {'position_ned_m': [0.0, 0.0, -30.0], 'velocity_body_m_s': [5.3, 0.0, 1.6],
                 'euler_deg': [0.0, 17.0, 0.0]}
#: Longitudinal settings of the stable straight flight; lateral ones from the config file.
BASE_SETTINGS = {'mode': 'flapping', 'frequency_hz': 9.0909, 'delta0_deg': -195.0,
                 'k_theta': -3.0, 'k_q': -0.1, 'delta32_limit_deg': 90.0}
DEFAULT_SIGNALS = ('u', 'w', 'pitch')
SIGNAL_AXES = {  # (label, unit, display scale) for sweep_eigenvalues
    'u': ('forward velocity u', 'm/s', 1.0),
    'w': ('vertical velocity w (body, down)', 'm/s', 1.0),
    'pitch': ('pitch angle', 'deg', 180 / math.pi),
}


def config_hash(config_dir) -> str:
    """SHA-256 (16 hex) of the config files a flight reads: a sweep cache key part."""
    h = hashlib.sha256()
    for name in ('flight_controller.yaml', 'vehicle.yaml', 'cpg_network.yaml'):
        p = Path(config_dir) / name
        h.update(name.encode())
        h.update(p.read_bytes() if p.is_file() else b'')
    return h.hexdigest()[:16]


def fly_scenario_mapping(scenario_mapping: dict, config_dir, quiet: bool = False):
    """Fly a scenario mapping in-process from the config files: (FlightLog, wall seconds).

    quiet: no progress bar (sweep workers).
    """
    from cpg_controller.scenario import scenario_from_mapping
    scenario = scenario_from_mapping(scenario_mapping, scenario_mapping.get('name', 'run'))
    return fly_in_process(scenario, config_dir, progress=not quiet)


# --------------------------------------------------------------------------------------
# Fig. 4: split cycle
# --------------------------------------------------------------------------------------


def split_delta(omega_rad_s: float, fraction: float) -> float:
    """delta of Eq. (3) whose falling half is `fraction` of the period: omega (1 - 1/(2 f))."""
    if not 0.5 <= fraction < 1.0:
        raise ValueError(f'split fraction {fraction!r}: Eq. (3) needs 0.5 <= f < 1 '
                         '(delta >= 0 slows the falling half)')
    return omega_rad_s * (1.0 - 1.0 / (2.0 * fraction))


def _run_network(net, joint: str, t_end: float, dt: float):
    k = net.joint_names.index(joint)
    n = int(round(t_end / dt))
    t = np.empty(n + 1)
    y = np.empty(n + 1)
    for i in range(n + 1):
        t[i] = net.t
        y[i] = net.outputs()[0][k]
        if i < n:
            net.step(dt)
    return t, y


def split_cycle_run(frequency_hz: float = 9.0909, fraction: float = 0.625,
                    n_periods: float = 6.0, dt: float = 1e-4, joint: str = 'right_flap',
                    smooth: bool = True) -> dict:
    """Both split-cycle methods of Fig. 4 on configuration A, and their measured periods.

    fraction: share of the period in the falling half (top to bottom of `joint`'s
    stroke, the v > 0 half of Eq. 3). Method 1: Eq. (3) with delta =
    omega (1 - 1/(2 f)), identity patterns. Method 2: delta = 0 and a
    `SplitCyclePattern(f)` on both flap joints (smooth warp by default; smooth=False
    is the piecewise-linear phase, Eq. 3's waveform exactly). Both start on the
    synchronized limit cycle. Returns the waveforms (t, y [rad]) and
    `figures.measure_period` of each, with the expected values.
    """
    from cpg_network.graph import configuration_a
    from cpg_network.hopf import half_cycle_durations
    from cpg_network.network import CpgNetwork, CpgParameters
    from cpg_network.pattern import SplitCyclePattern

    from .figures import measure_period
    graph = configuration_a()
    omega = 2 * math.pi * frequency_hz
    delta = split_delta(omega, fraction)
    period = 2 * math.pi / omega
    t_end = n_periods * period
    base = CpgParameters.defaults(graph, frequency_hz=frequency_hz)
    sw = CpgNetwork(graph, base.updated(split_cycle_delta_rad_s=delta))
    pattern = SplitCyclePattern(fraction, smooth=smooth)
    pt = CpgNetwork(graph, base, patterns={j: pattern for j in graph.joints
                                          if j.endswith('_flap')})
    out = {'frequency_hz': frequency_hz, 'omega_rad_s': omega, 'fraction': fraction,
           'delta_rad_s': delta, 'joint': joint, 'dt_s': dt, 'smooth_pattern': smooth,
           'expected': {'period_s': period, 'falling_s': fraction * period,
                        'rising_s': (1 - fraction) * period}}
    if delta > 0:
        h1, h2 = half_cycle_durations(omega, delta)
        out['expected']['eq3_halves_s'] = [h1, h2]
    for name, net in (('switching', sw), ('pattern', pt)):
        t, y = _run_network(net, joint, t_end, dt)
        m = measure_period(t, y)
        m['period_error_rel'] = m['period_s'] / period - 1.0
        out[name] = {'t': t, 'y': y, 'measured': m}
    return out


def recording_split_cycle(path, joints=('right_flap', 'left_flap'), t0: float | None = None,
                          t1: float | None = None) -> dict:
    """Period and half strokes of the flap joints on a recording's joint commands
    (/joint_commands or /joint_trajectory, `flightlog.joint_commands`).

    The window [t0, t1] (default: the last 2 s) should hold steady flapping.
    The expected period is 1 / the median commanded frequency (/cpg_parameters) if
    recorded.
    """
    from ..flightlog import joint_commands
    from ..recording.reader import load

    from .figures import measure_period
    tables = load(path, topics=['/joint_commands', '/joint_trajectory', '/cpg_parameters'],
                  cache=False)
    joints_rec = joint_commands(tables)
    if joints_rec is None:
        raise ValueError(f'{path}: no /joint_commands or /joint_trajectory in the recording')
    t_all, names, positions, _ = joints_rec
    keep = np.arange(len(t_all))
    t_hi = t_all[-1] if t1 is None else t1
    t_lo = t_hi - 2.0 if t0 is None else t0
    m = (t_all >= t_lo) & (t_all <= t_hi)
    out = {'recording': str(path), 't0_s': float(t_lo), 't1_s': float(t_hi), 'joints': {}}
    cp = tables.get('/cpg_parameters')
    if cp is not None and len(cp):
        f = np.asarray(cp['frequency_hz'], float)
        sel = (cp.t >= t_lo) & (cp.t <= t_hi)
        f_med = float(np.median(f[sel] if sel.any() else f))
        out['frequency_hz'] = f_med
        out['expected_period_s'] = 1.0 / f_med
    for j in joints:
        y = positions[:, list(names).index(j)][keep][m]
        meas = measure_period(t_all[m], y)
        if 'expected_period_s' in out:
            meas['period_error_rel'] = meas['period_s'] / out['expected_period_s'] - 1.0
        out['joints'][j] = {'t': t_all[m], 'y': y, 'measured': meas}
    return out


def recording_split_cycle_figure(res: dict, path) -> Path:
    """The recorded flap joints over the window with their measured periods."""
    from .figures import _figure, _save
    fig = _figure((11, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    for j, r in res['joints'].items():
        m = r['measured']
        ax.plot(r['t'], np.degrees(r['y']), lw=1.2,
                label=f'{j}: T = {m["period_s"]:.5f} s, falling {m["falling_s"]:.4f} s / '
                      f'rising {m["rising_s"]:.4f} s')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('joint command [deg]')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='upper center', bbox_to_anchor=(0.5, -0.15))
    exp = res.get('expected_period_s')
    fig.suptitle('Recorded flap commands (/joint_commands)'
                 + (f': expected period 1/f = {exp:.5f} s' if exp else ''), fontsize=11)
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# Section IV / Fig. 8: steps and ramps of the frequency and of Delta_0
# --------------------------------------------------------------------------------------

_OVER = re.compile(r'over ([0-9.eE+-]+) s')


def change_label(setting: str, c: sd.InputChange, unit: str, scale: float = 1.0) -> str:
    """An event label that holds the whole change: 'delta0 ramp -190 -> -195 deg over 1.23 s'."""
    s = (f'{setting} {c.kind} {c.value_before * scale:.6g} -> {c.value_after * scale:.6g} '
         f'{unit}')
    return s + (f' over {c.duration_s:.6g} s' if c.kind == 'ramp' else '')


def slow_dynamics_schedules(rng: np.random.Generator, *, settle_s: float = 6.0,
                            hold_s: float = 9.0, f0_hz: float = 9.0909,
                            f_step_hz: float = 0.4, bias0_deg: float = -195.0,
                            bias_step_deg: float = 5.0, ramp_s=(0.5, 2.0),
                            inputs=('frequency', 'bias'), kinds=('step', 'ramp')) -> list:
    """([(setting, InputSchedule)], t_last_end + hold_s): for each input a step away and a
    ramp back, one after another (the second value is the flight's duration).

    For each input in `inputs` and each kind in `kinds`: the first change goes from
    the nominal value to nominal + step, the next back (so a step up is followed
    by a ramp down). Changes start `hold_s` after the previous one ended, the
    first at `settle_s`; ramp lengths uniform in `ramp_s` from `rng`.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError('rng must be a numpy.random.Generator (seeded by the caller)')
    t = float(settle_s)
    out = []
    for inp in inputs:
        if inp == 'frequency':
            setting, lo, hi = 'frequency_hz', f0_hz, f0_hz + f_step_hz
        elif inp == 'bias':
            setting, lo, hi = 'delta0', math.radians(bias0_deg), \
                math.radians(bias0_deg + bias_step_deg)
        else:
            raise ValueError(f"input {inp!r}: expected 'frequency' or 'bias'")
        changes = []
        level = lo
        for kind in kinds:
            target = hi if level == lo else lo
            if kind == 'step':
                c = sd.InputChange(t, level, target, 0.0)
            elif kind == 'ramp':
                c = sd.InputSchedule.ramp(t, level, target, rng, *ramp_s).changes[0]
            else:
                raise ValueError(f"kind {kind!r}: expected 'step' or 'ramp'")
            changes.append(c)
            level = target
            t = c.t_end + hold_s
        out.append((setting, sd.InputSchedule(lo, tuple(changes), name=setting)))
    return out, t


def slow_dynamics_scenario(schedules, duration_s: float, name: str = 'slow_dynamics') -> dict:
    """A self-contained scenario mapping: BASE_SETTINGS with the schedules' initial values."""
    settings = dict(BASE_SETTINGS)
    timeline = []
    for setting, sch in schedules:
        deg = setting == 'delta0'
        if deg:
            settings['delta0_deg'] = math.degrees(sch.initial)
        else:
            settings[setting] = sch.initial
        for ev, c in zip(sch.to_timeline(setting, deg=deg), sch.changes):
            ev['label'] = change_label(setting, c, 'deg' if deg else 'Hz',
                                       180 / math.pi if deg else 1.0)
            timeline.append(ev)
    timeline.sort(key=lambda e: e['t'])
    return {'name': name, 'duration_s': float(duration_s), 'initial_state': INITIAL_STATE,
            'settings': settings, 'timeline': timeline}


def changes_from_events(events, labels=None) -> list:
    """[(label, t_start, t_end)] of a log's events; ramps read from 'over X s' in the label.

    labels: the event labels to take (default: those that look like changes:
    containing ' step ' or ' ramp ').
    """
    out = []
    for t, text in events:
        if labels is not None:
            if text not in labels:
                continue
        elif ' step ' not in f' {text} ' and ' ramp ' not in f' {text} ':
            continue
        m = _OVER.search(text)
        d = float(m.group(1)) if m else 0.0
        out.append((text, float(t), float(t) + d))
    if labels is not None:
        missing = set(labels) - {c[0] for c in out}
        if missing:
            raise ValueError(f'no event {sorted(missing)} in the log; events: '
                             + ', '.join(f'{t:g} s {s!r}' for t, s in events))
    return sorted(out, key=lambda c: c[1])


def before_after_windows(changes, t_end: float, settle_s: float):
    """For change k: (before, after) windows: the last half of the hold before and after.

    Before the first change: the last min(settle_s, t_start / 2) seconds.
    """
    out = []
    for k, (_, ts, te) in enumerate(changes):
        prev_end = changes[k - 1][2] if k else max(0.5 * ts, ts - settle_s)
        nxt = changes[k + 1][1] if k + 1 < len(changes) else t_end
        before = (0.5 * (prev_end + ts), ts)
        after = (0.5 * (te + nxt), nxt)
        out.append((before, after))
    return out


def lateral_excursion(log, t0: float, t1: float) -> dict:
    """Max |roll| [deg] over [t0, t1] and when |roll| first exceeded it: the straight-flight check.

    The fits are of the longitudinal slow dynamics; a flight that rolls away
    (a lateral mode diverging) makes them meaningless.
    """
    m = (log.t >= t0) & (log.t <= t1)
    roll = np.degrees(np.abs(np.asarray(log.euler)[m, 0]))
    if not roll.size:
        return {'max_abs_roll_deg': math.nan, 't_max_s': math.nan}
    i = int(np.nanargmax(roll))
    return {'max_abs_roll_deg': float(roll[i]), 't_max_s': float(log.t[m][i])}


def analyse_changes(log, changes, signals=DEFAULT_SIGNALS, r2_min: float = 0.9,
                    settle_s: float = 0.0, lateral_limit_deg: float = 5.0) -> list:
    """Per change and signal: per-wingbeat max/min/mean, fits from the change's end to the next
    change's start, and steady-state means and FFT peaks before/after (`before_after`).

    changes: [(label, t_start, t_end)]. Returns one dict per change (JSON-ready but
    for the '_result' entries, which keep the WingbeatStats and fits for figures).
    """
    t_end = float(log.t[-1])
    windows = before_after_windows(changes, t_end, settle_s)
    out = []
    for k, ((label, ts, te), (before, after)) in enumerate(zip(changes, windows)):
        t1 = changes[k + 1][1] if k + 1 < len(changes) else t_end
        entry = {'label': label, 't_start_s': ts, 't_end_s': te, 'fit_until_s': t1,
                 'kind': 'ramp' if te > ts else 'step', 'signals': {}, '_result': {}}
        lat = lateral_excursion(log, ts, t1)
        lat['limit_deg'] = lateral_limit_deg
        entry['lateral'] = lat
        entry['lateral_ok'] = bool(lat['max_abs_roll_deg'] <= lateral_limit_deg)
        for s in signals:
            t, y, *_ = sd.log_signal(log, s)
            rec = {}
            try:
                res = sd.fit_flight_signal(log, s, te, t1=t1, r2_min=r2_min)
                rec['fits'] = sd.fits_to_dict(res)
                entry['_result'][s] = res
            except ValueError as exc:
                rec['error'] = f'{type(exc).__name__}: {exc}'
            try:
                # peaks from the third bin up: the first two hold the window's trend
                span = min(before[1] - before[0], after[1] - after[0])
                ba = sd.before_after(t, y, before, after, f_min_hz=2.0 / max(span, 1e-9))
                rec['before_after'] = {
                    side: {'window_s': [ba[side]['t0'], ba[side]['t1']],
                           'mean': ba[side]['mean'], 'std': ba[side]['std'],
                           'peaks_hz_amp': ba[side]['peaks']}
                    for side in ('before', 'after')}
                rec['before_after']['delta_mean'] = ba['delta_mean']
            except ValueError as exc:
                rec['before_after'] = {'error': str(exc)}
            entry['signals'][s] = rec
        out.append(entry)
    return out


def fit_lines(entries) -> list[str]:
    """One line per change, signal and set: eigenvalues, y_ss, R^2, NRMSE, ok or FAILED (why)."""
    lines = []
    for e in entries:
        lines.append(f"{e['label']} at {e['t_start_s']:.3f} s (fit {e['t_end_s']:.3f}-"
                     f"{e['fit_until_s']:.3f} s):"
                     + ('' if e.get('lateral_ok', True) else
                        f" LATERAL DIVERGENCE: |roll| reached "
                        f"{e['lateral']['max_abs_roll_deg']:.3g} deg at "
                        f"{e['lateral']['t_max_s']:.2f} s, the fits are not to be trusted"))
        for s, rec in e['signals'].items():
            if 'error' in rec:
                lines.append(f'  {s:>5}: ERROR {rec["error"]}')
                continue
            for k in ('max', 'min', 'mean'):
                f = sd.SecondOrderFit.from_dict(rec['fits'][k])
                lines.append(f'  {s:>5} {k:>4}: {eig_str(f)}  y_ss {f.y_ss:.5g}  '
                             f'R^2 {f.r2:.4f}  nrmse {f.nrmse:.3f}  '
                             + ('ok' if f.success else f'FAILED ({f.reason})'))
    return lines


def eig_str(f) -> str:
    lam = np.asarray(f.eigenvalues)
    if not np.all(np.isfinite(lam)):
        return 'l = (none)'
    if f.kind == 'underdamped':
        return f'l = {lam[0].real:.4g} +- {abs(lam[0].imag):.4g}i 1/s'
    return f'l = {lam[0].real:.4g}, {lam[1].real:.4g} 1/s'


# --------------------------------------------------------------------------------------
# Fig. 9: the bias sweep
# --------------------------------------------------------------------------------------


def bias_point_scenario(point: dict) -> tuple[dict, float]:
    """The flight of one sweep point: (scenario mapping, time of the change).

    change 'bias': Delta_0 = bias - step_deg until settle_s, then a step to `bias`;
    change 'frequency': Delta_0 = bias throughout, a frequency step of step_hz at settle_s.
    """
    b = float(point['bias_deg'])
    settle = float(point['settle_s'])
    settings = dict(BASE_SETTINGS)
    if point['change'] == 'bias':
        settings['delta0_deg'] = b - float(point['step_deg'])
        ev = {'t': settle, 'label': f'delta0 step {b - point["step_deg"]:g} -> {b:g} deg',
              'set': {'delta0_deg': b}}
    elif point['change'] == 'frequency':
        settings['delta0_deg'] = b
        f1 = settings['frequency_hz'] + float(point['step_hz'])
        ev = {'t': settle, 'label': f'frequency_hz step {settings["frequency_hz"]:g} -> '
                                    f'{f1:g} Hz', 'set': {'frequency_hz': f1}}
    else:
        raise ValueError(f"change {point['change']!r}: expected 'bias' or 'frequency'")
    sc = {'name': f'bias_{b:g}', 'duration_s': settle + float(point['record_s']),
          'initial_state': INITIAL_STATE, 'settings': settings, 'timeline': [ev]}
    return sc, settle


def bias_point(point: dict) -> dict:
    """One Fig. 9 sweep point (module level, for run_sweep's workers).

    point: {'bias_deg', 'change', 'step_deg' | 'step_hz', 'settle_s', 'record_s',
    'signals', 'config_dir', 'config_hash'}. Returns {signal: fits_to_dict, ...,
    'flight': {...}}; a flight that leaves the finite state raises (a failed point).
    """
    from . import metrics
    sc, t_change = bias_point_scenario(point)
    log, wall = fly_scenario_mapping(sc, point['config_dir'], quiet=True)
    nf = metrics.nonfinite(log)
    if not nf.get('finite', True):
        raise FloatingPointError(f'the flight went non-finite: {nf}')
    lat = lateral_excursion(log, 0.0, float(log.t[-1]))
    limit = float(point.get('lateral_limit_deg', 5.0))
    if not lat['max_abs_roll_deg'] <= limit:
        raise RuntimeError(f'lateral divergence: |roll| reached {lat["max_abs_roll_deg"]:.3g} '
                           f'deg at {lat["t_max_s"]:.2f} s (limit {limit:g} deg); the '
                           'longitudinal fits would be meaningless')
    out = {}
    for s in point['signals']:
        out[s] = sd.fits_to_dict(sd.fit_flight_signal(log, s, t_change,
                                                      r2_min=point.get('r2_min', 0.9)))
    out['flight'] = {'wall_s': wall, 'simulated_s': float(log.t[-1]),
                     'max_abs_roll_deg': lat['max_abs_roll_deg'],
                     'final_speed_m_s': float(log.speed[-1]),
                     'final_pitch_deg': math.degrees(float(log.euler[-1, 1])),
                     'final_climb_rate_m_s': float(log.climb_rate[-1]),
                     'altitude_change_m': float(log.altitude[-1] - log.altitude[0])}
    return out


def sweep_points(biases_deg, *, change='bias', step_deg=5.0, step_hz=0.4, settle_s=6.0,
                 record_s=12.0, signals=DEFAULT_SIGNALS, config_dir=None,
                 r2_min: float = 0.9, lateral_limit_deg: float = 5.0) -> list:
    """The points of `sweep_bias` (JSON: the cache key covers every field)."""
    cdir = config_root(config_dir)
    common = {'change': change, 'settle_s': float(settle_s), 'record_s': float(record_s),
              'signals': list(signals), 'config_dir': str(cdir.resolve()),
              'config_hash': config_hash(cdir), 'r2_min': float(r2_min),
              'lateral_limit_deg': float(lateral_limit_deg)}
    if change == 'bias':
        common['step_deg'] = float(step_deg)
    else:
        common['step_hz'] = float(step_hz)
    return [dict(common, bias_deg=float(b)) for b in biases_deg]


SWEEP_VERSION = 'paper_runs.bias_point/1'


def slowest(fit) -> tuple[complex, float]:
    """The eigenvalue with the largest real part of a fit (dict or SecondOrderFit) and its
    relative 1-sigma uncertainty."""
    f = fit if isinstance(fit, sd.SecondOrderFit) else sd.SecondOrderFit.from_dict(fit)
    lam = np.asarray(f.eigenvalues)
    if not np.all(np.isfinite(lam)):
        return complex(math.nan, math.nan), math.inf
    k = int(np.argmax(lam.real))
    return complex(lam[k]), float(np.asarray(f.eig_rel_std)[k])


def slow_modes_figure(biases_deg, results, path, signals=DEFAULT_SIGNALS,
                      title: str = 'Slowest eigenvalue and steady state vs Delta_0') -> Path:
    """Companion of `figures.sweep_eigenvalues` on a readable scale: per signal the slowest
    eigenvalue's real part (+- its 1-sigma uncertainty) and the steady state, per set.

    The fast eigenvalue of these fits is often at the resolution limit of one
    sample per wingbeat (and then fails): on the full figure it sets the scale and
    hides the slow mode, which is what the slow dynamics are about. Failed fits
    are drawn as crosses (values not trusted), failed sweep points as grey bands.
    """
    from matplotlib.lines import Line2D

    from .figures import SET_STYLE, _figure, _save
    fig = _figure((4.3 * len(signals) + 1, 6.5))
    axs = fig.subplots(2, len(signals), sharex=True, squeeze=False)
    for j, s in enumerate(signals):
        label, unit, scale = SIGNAL_AXES[s]
        a_re, a_ss = axs[0, j], axs[1, j]
        for n, (b, r) in enumerate(zip(biases_deg, results)):
            if not isinstance(r, dict) or 'error' in r or s not in r:
                for a in (a_re, a_ss):
                    a.axvspan(b - 1, b + 1, color='0.85', zorder=0)
                continue
            for k, dx in (('max', -0.5), ('min', 0.0), ('mean', 0.5)):
                c, mk = SET_STYLE[k]
                f = sd.SecondOrderFit.from_dict(r[s][k])
                lam, rel = slowest(f)
                ok = f.success
                st = dict(color=c, marker=mk if ok else 'x', ls='none', ms=5 if ok else 6,
                          mfc=c if ok else 'none', alpha=1.0 if ok else 0.6)
                if np.isfinite(lam.real):
                    err = abs(lam) * rel if np.isfinite(rel) and rel < 1 else 0.0
                    a_re.errorbar([b + dx], [lam.real], yerr=[err], capsize=2, **st)
                a_ss.plot([b + dx], [f.y_ss * scale], **st)
        a_re.set_title(label)
        a_re.set_ylabel('Re of the slowest eigenvalue [1/s]')
        a_ss.set_ylabel(f'steady state [{unit}]')
        a_ss.set_xlabel('Delta_0 [deg] (sets offset by +-0.5 deg for legibility)')
        for a in (a_re, a_ss):
            a.grid(alpha=0.3)
    handles = [Line2D([], [], color=SET_STYLE[k][0], marker=SET_STYLE[k][1], ls='none',
                      label=f'per-beat {k}') for k in ('max', 'min', 'mean')]
    handles.append(Line2D([], [], color='0.3', marker='x', ls='none',
                          label='fit failed (value not trusted)'))
    fig.legend(handles=handles, fontsize=8, loc='outside lower center', ncol=len(handles))
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)
