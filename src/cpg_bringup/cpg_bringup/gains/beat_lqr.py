"""Per-beat state feedback designed by a discrete LQR on the wingbeat map (beyond the paper).

Eq. 19 feeds the body pitch and pitch rate into the lead-lag offsets at every control
tick, and the body pitches +-4 deg and +-250 deg/s within each beat, so the offsets the
CPG is given swing by tens of degrees at the flapping frequency and the coupled
oscillators cannot follow them (docs/gain_search.md, section 4). Here the feedback acts
once per wingbeat instead (`ControllerSettings.beat_feedback`): at the Poincare section
the body state y_n sets four corrections c_n = (dDelta_0, d_asym, d_rho_ll, dDelta_32),
reached linearly over the beat, so the offsets move by at most a few degrees per beat.

The straight design (`design`), all in one process:

1. the flapping orbit with the per-tick laws of the given settings (default: the
   committed straight gains) as a starting point; Delta_0 set to the mean Delta_32 over
   its beat and those laws switched off (`--keep-laws` keeps them);
2. the orbit with constant offsets (c = 0) by Newton shooting on the map
   z_{n+1} = F(z_n, c_{n-1}, c_n) (z: the LoopMap state, body and CPG), optionally with
   its section slid to a given flap phase (`--section-flap-phase-deg`, `--calibrate`);
3. A = dF/dz, B_prev = dF/dc_{n-1}, B = dF/dc_n by central differences; the augmented
   system xi_n = (z_n - z*, c_{n-1} - c*) has A_a = [[A, B_prev], [0, 0]], B_a = [[B], [I]];
4. K from the discrete algebraic Riccati equation on (A_a / rho, B_a / rho) with
   rho = `--discount` slightly above 1, because the CPG's common phase is a multiplier
   of exactly 1 that no input moves (the plain DARE has no stabilizing solution then);
   the closed loop's other multipliers come out well inside 1 anyway;
5. only the body columns of K and those of c_{n-1} are kept (the controller measures the
   body, not the CPG); the multipliers of A_a - B_a K_body are printed beside the full
   state feedback's.

The turn (`turn_path`, `--turn ROLL RATE`): banked constant-offset orbits by continuation
(Newton on the orbit and c* together, with the roll and the mean heading rate as
constraints), each with its own gain, written as scenario events that move y*, c*, the
section phase and K along the path (`--t0`, `--step-s`, `--return-at`); `--scenario-out`
writes a whole scenario around a base one, with `--base-set` settings from t = 0 (how
config/scenarios/paper_flight.yaml was made, its header has the command). `--set` changes
the design's start settings (and is set in the flight at the handover); `--delta0-deg`
gives the constant-offset orbit its Delta_0 where the start orbit's own mean would let
Newton wander off.

Measured (docs/beat_feedback.md): open loop |mu| 2.53 (longitudinal) and 1.11 (lateral);
with K_body every multiplier but the phase's inside 0.86.

Run:  python -m cpg_bringup.gains.beat_lqr [--r 10] [--write FILE] [--turn 40 90 ...]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import sys
import time

import numpy as np
import scipy.linalg

from cpg_controller.controller import BEAT_INPUTS, BEAT_STATES, ControllerSettings

from ..orbits.floquet import find_periodic_orbit, monodromy
from ..orbits.newton import damped_newton
from ..orbits.loop_map import LoopMap
from .beat_scenario import path_timeline, scenario_with_per_beat_turn, settings_yaml
from .correction_map import PER_TICK_LAWS, CorrectionBeatMap
from .floquet_design import SLOW_TRIM, STRAIGHT_GAINS, beat_heading_rate, climb_rate, describe

@dataclasses.dataclass
class Design:
    settings: ControllerSettings     # with beat_feedback on and the designed gain
    z_star: np.ndarray
    orbit_residual: float
    open_loop: np.ndarray            # |multipliers| of A, largest first
    closed_full: np.ndarray          # of A_a - B_a K (full state)
    closed_body: np.ndarray          # of A_a - B_a K_body (what the controller does)
    gain_full: np.ndarray            # K_body, inputs x 12 (what beat_gain holds)


def _sorted_abs(m):
    return np.sort(np.abs(np.linalg.eigvals(m)))[::-1]


def start_settings(overrides: dict | None = None) -> ControllerSettings:
    """The committed straight-flight settings (floquet_design), with overrides."""
    base = ControllerSettings.from_mapping(dict(SLOW_TRIM, **STRAIGHT_GAINS))
    return ControllerSettings.from_mapping(overrides or {}, base=base)


def lqr_gain(F: CorrectionBeatMap, zs: np.ndarray, cs: np.ndarray, r: float = 10.0,
             q_body=(1, 1, 1, 10, 10, .1, .1, .1), q_cpg: float = 1e-3, q_input: float = 1.0,
             discount: float = 1.02, A: np.ndarray | None = None):
    """The per-beat LQR at the orbit (z*, c*) of F: (K_body (inputs x (8 + inputs)),
    |mu| open loop, |mu| full state feedback, |mu| body feedback), each largest first.
    The inputs are cs's channels (4: the `beat_*` law's, 5: the setpoint tracker's). A: the
    monodromy dF/dz at the orbit if already known."""
    m = cs.size
    eps = F.map.default_eps()
    if A is None:
        A = monodromy(lambda x: F(x, cs, cs), zs, eps)
    b_prev, b_now = F.input_jacobians(zs, cs)
    n = zs.size
    Aa = np.block([[A, b_prev], [np.zeros((m, n + m))]])
    Ba = np.vstack([b_now, np.eye(m)])
    Q = np.diag(np.concatenate([np.asarray(q_body, float), np.full(n - BEAT_STATES, q_cpg),
                                np.full(m, q_input)]))
    R = np.eye(m) * r
    Ad, Bd = Aa / discount, Ba / discount
    X = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ X @ Bd, Bd.T @ X @ Ad)
    # In straight flight left-right symmetry decouples the longitudinal and the lateral
    # entries; what is left of the cross terms is finite-difference noise (1e-11): zero it.
    K[np.abs(K) < 1e-8 * np.abs(K).max()] = 0.0
    K_body_full = K.copy()
    K_body_full[:, BEAT_STATES:n] = 0.0
    return (np.hstack([K[:, :BEAT_STATES], K[:, n:]]), _sorted_abs(A),
            _sorted_abs(Aa - Ba @ K), _sorted_abs(Aa - Ba @ K_body_full))


def section_phase(F: CorrectionBeatMap, zs: np.ndarray, cs: np.ndarray) -> float:
    """The section's phase estimate (controller doc): the flap phase at z* plus the mean
    deviation of the oscillators' relative phases from the commanded potentials."""
    F(zs, cs, cs)
    phi = F.potentials()
    x = zs[BEAT_STATES:].reshape(-1, 2)
    theta = np.arctan2(x[:, 1], x[:, 0])
    dev = (theta - theta[0] - phi + math.pi) % (2 * math.pi) - math.pi
    return float(theta[0] + dev.mean())


def design(start: ControllerSettings, r: float = 10.0, q_body=(1, 1, 1, 10, 10, .1, .1, .1),
           q_cpg: float = 1e-3, q_input: float = 1.0, discount: float = 1.02,
           keep_laws: bool = False, rate_limit_deg: float = 0.0, log=print,
           phase=None, delta0: float | None = None) -> Design:
    """The straight design (module doc). phase: the section's flap phase [rad], or a
    function of the constant-offset orbit's own section state that returns it (what
    --calibrate uses: the flight's tick nearest to it), or None (the orbit's own).
    delta0: the constant-offset orbit's Delta_0 [rad] (default: the mean Delta_32 of the
    start orbit's beat; where that orbit is far from the start orbit, Newton can wander
    off to a banked one)."""
    t0 = time.time()
    P = LoopMap(start)
    z = P.settle(beats=60)
    if not np.all(np.isfinite(z)):
        raise RuntimeError('the start settings do not settle to a flapping orbit')
    # Mean Delta_32 over the start orbit's beat: the constant-offset orbit's Delta_0.
    P._load(z)
    d32 = []
    for _ in range(P.ticks):
        P.loop.step_tick()
        o = P.loop.last_command.phase_offsets_rad
        d32.append(o[('right_lead_lag', 'right_flap')] - o[('right_pitch', 'right_flap')])
    d32 = np.unwrap(d32)
    log(f'start orbit: {describe(z)}; Delta_32 {math.degrees(d32.mean()):.2f} deg '
        f'(within the beat {math.degrees(d32.min()):.1f} .. {math.degrees(d32.max()):.1f})')
    settings = start.replace(delta0=float(d32.mean()) if delta0 is None else float(delta0),
                             beat_feedback=True,
                             beat_gain=(0.0,) * (BEAT_INPUTS * (BEAT_STATES + BEAT_INPUTS)),
                             beat_rate_limit=math.radians(rate_limit_deg))
    if not keep_laws:
        settings = settings.replace(**PER_TICK_LAWS)
    F = CorrectionBeatMap(settings)
    zero = np.zeros(BEAT_INPUTS)
    orbit = find_periodic_orbit(lambda x: F(x, zero, zero), z, F.map.default_eps(), tol=1e-8,
                                max_iter=20)
    zs, residual = orbit.x, orbit.residual
    if callable(phase):
        phase = phase(zs)
    if phase is not None:
        x, residual = banked_orbit(F, np.concatenate([zs, zero]), None, None, phase=phase,
                                   iters=12)
        zs = x[:zs.size]
    log(f'constant-offset orbit: {describe(zs)}; flap phase at the section '
        f'{math.degrees(flap_phase(zs)):.2f} deg; residual {residual:.1e} '
        f'({time.time() - t0:.1f} s)')
    k_body, open_loop, closed_full, closed_body = lqr_gain(
        F, zs, zero, r=r, q_body=q_body, q_cpg=q_cpg, q_input=q_input, discount=discount)
    out = settings.replace(beat_gain=tuple(float(v) for v in k_body.ravel()),
                           beat_state_ref=tuple(float(v) for v in zs[:BEAT_STATES]),
                           beat_section_phase=section_phase(F, zs, zero))
    d = Design(out, zs, residual, open_loop, closed_full, closed_body, k_body)
    log(f'open loop |mu|: {np.round(d.open_loop[:6], 3)}')
    log(f'full state feedback |mu|: {np.round(d.closed_full[:6], 3)}')
    log(f'body feedback (the controller) |mu|: {np.round(d.closed_body[:6], 3)} '
        f'({time.time() - t0:.1f} s)')
    return d


def flap_phase(z: np.ndarray) -> float:
    """The right flap oscillator's phase in map state z [rad]."""
    return math.atan2(z[BEAT_STATES + 1], z[BEAT_STATES])


def banked_orbit(F: CorrectionBeatMap, x: np.ndarray, roll: float | None, rate: float | None,
                 iters: int = 8, tol: float = 1e-7, phase: float | None = None):
    """Newton on x = (z, c) for F(z, c, c) = z with the roll at the section and the mean
    heading rate over the beat as given [rad, rad/s] (None: c held, z alone); least
    squares. `phase`: the right flap's phase at the section (with constant inputs every
    point of the orbit is a fixed point of the beat map; this picks the one whose section
    falls where the flight's control ticks do), else free. Returns (x, residual)."""
    n = F.size
    free_c = roll is not None
    eps = np.concatenate([F.map.default_eps(), np.full(BEAT_INPUTS, 1e-5)])[
        :n + (BEAT_INPUTS if free_c else 0)]
    c_fixed = np.asarray(x[n:], float)
    x = np.asarray(x, float)[:eps.size]

    def resid(x):
        z, c = x[:n], (x[n:] if free_c else c_fixed)
        try:
            z1 = F(z, c, c)
        except (ValueError, FloatingPointError):
            return np.full(n + 2 * free_c + (phase is not None), np.nan)
        parts = [z1 - z]
        if free_c:
            parts.append([z[3] - roll, beat_heading_rate(F.map) - rate])
        if phase is not None:
            parts.append([(flap_phase(z) - phase + math.pi) % (2 * math.pi) - math.pi])
        return np.concatenate(parts)

    sol = damped_newton(resid, x, eps, tol=tol, max_iter=iters, backtracks=6,
                        keep_last_trial=True)
    x, res = sol.x, sol.residual
    if not free_c:
        x = np.concatenate([x, c_fixed])
    return x, res


@dataclasses.dataclass
class Waypoint:
    roll: float
    rate: float
    z_star: np.ndarray
    c_star: np.ndarray
    residual: float
    gain: np.ndarray
    closed_body: np.ndarray
    section: float
    speed: float
    climb: float


def turn_path(d: Design, roll: float, rate: float, steps: int = 10, r: float = 10.0,
              log=print, phase: float | None = None) -> list:
    """Banked constant-offset orbits from the straight design's to (roll, rate), in `steps`
    equal steps, each with its LQR gain (for gain scheduling along the path)."""
    F = CorrectionBeatMap(d.settings)
    n = F.size
    x = np.concatenate([d.z_star, np.zeros(BEAT_INPUTS)])
    out = []
    t0 = time.time()
    for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
        x, res = banked_orbit(F, x, s * roll, s * rate)
        if not np.isfinite(res) or res > 2e-3:     # Newton stalls at 1e-4 - 5e-4 here
            log(f'  {s:.2f}: lost the orbit (residual {res:.2g})')
            break
        z, c = x[:n], x[n:]
        if phase is not None:
            # The same orbit (c held), its section slid to the flight's tick phase.
            xs, res = banked_orbit(F, x, None, None, phase=phase, iters=12)
            z = xs[:n]
        k_body, _, _, closed = lqr_gain(F, z, c, r=r)
        F(z, c, c)
        wp = Waypoint(s * roll, s * rate, z.copy(), c.copy(), res, k_body, closed,
                      section_phase(F, z, c), float(np.linalg.norm(z[:3])), climb_rate(z))
        out.append(wp)
        log(f'  {s:.2f}: roll {math.degrees(wp.roll):.1f} deg, heading rate '
            f'{math.degrees(beat_heading_rate(F.map)):.1f} deg/s, V {wp.speed:.2f} m/s, climb '
            f'{wp.climb:.2f} m/s, c* {np.round(np.degrees(c), 2)} deg, |mu| '
            f'{np.round(closed[:3], 3)} (residual {res:.1e}, {time.time() - t0:.0f} s)')
    return out


def flight_phases(scenario_file, until_s: float, settings: dict | None = None
                  ) -> tuple[np.ndarray, float]:
    """Fly a scenario in one process to `until_s` (its settings updated by `settings`): the
    right flap's phase at the control ticks of its last beat [rad] (the flight's tick grid)
    and the mean error of the controller's phase estimate over it (actual - estimate)
    [rad]. It flies on the command path the orbits are designed on (`closed_loop.
    command_path`), whatever the base scenario's own."""
    from ..closed_loop import default_command_path
    from .flight_metrics import fly_ticks
    actual, estimate = fly_ticks(scenario_file, until_s, settings=settings,
                                 command_path=default_command_path())
    k = int(round(1.0 / (start_settings().frequency_hz * 0.01)))
    a, e = np.asarray(actual[-k:]), np.asarray(estimate[-k:])
    err = (a - e + math.pi) % (2 * math.pi) - math.pi
    return a, float(np.mean(err))


def calibrate(scenario_file, until_s: float, natural: float,
              settings: dict | None = None) -> tuple[float, float]:
    """The tick phase of that flight nearest to `natural` (an orbit's own section phase)
    and the estimate's error there: the phase to solve the orbits at, and what to add to
    the controller's section settings (docs/beat_feedback.md)."""
    ticks, err = flight_phases(scenario_file, until_s, settings)
    d = (ticks - natural + math.pi) % (2 * math.pi) - math.pi
    return float(natural + d[np.argmin(np.abs(d))]), err


def calibrated_design(start: ControllerSettings, scenario_file, until_s: float, log=print,
                      scenario_settings: dict | None = None, **kw):
    """`design` with its orbit's section slid to the control-tick phase of a flight (that
    scenario, its settings updated by `scenario_settings`, flown to until_s) and the
    section setting corrected by the estimate's error there. Returns (design, tick phase,
    shift) [rad]; shift: how far the section setting moved from the design's own (the
    same is to be added to each turn waypoint's)."""
    found = {}

    def phase(z):
        """The calibrating flight's tick phase nearest this orbit's own section."""
        found['phase'], found['err'] = calibrate(scenario_file, until_s, flap_phase(z),
                                                 scenario_settings)
        log(f'# {scenario_file} at {until_s:g} s: control ticks at flap phase '
            f"{math.degrees(found['phase']):.2f} deg (the orbit's own section "
            f'{math.degrees(flap_phase(z)):.2f} deg), estimate error '
            f"{math.degrees(found['err']):.2f} deg")
        return found['phase']

    d = design(start, phase=phase, log=log, **kw)
    own = d.settings.beat_section_phase
    d.settings = d.settings.replace(beat_section_phase=found['phase'] - found['err'])
    return d, found['phase'], d.settings.beat_section_phase - own


def flight_figure(log, path, handover_s: float = 4.0) -> float:
    """The flight's synchronization errors (log scale), Delta_32 and attitude; returns the
    largest error after `handover_s` [deg], which it prints in the title."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    e = np.degrees(np.abs(log.sync_errors)).max(axis=1)
    fig, ax = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    ax[0].semilogy(log.cpg_t, np.maximum(e, 1e-6), lw=0.8, color='C3')
    ax[0].axhline(0.2, color='k', ls='--', lw=0.8, label='0.2 deg (the paper)')
    ax[0].axvspan(0.0, handover_s, color='0.9', label='Eq. 19 per tick, then the handover')
    ax[0].set_ylabel('largest |sync error| [deg]')
    ax[0].legend(loc='upper right', fontsize=8)
    ax[1].plot(log.param_t, np.degrees(np.unwrap(log.delta32)), lw=0.8)
    ax[1].set_ylabel('commanded Delta_32 [deg]')
    ax[2].plot(log.t, np.degrees(log.euler[:, 0]), lw=0.8, label='roll')
    ax[2].plot(log.t, np.degrees(log.euler[:, 1]), lw=0.8, label='pitch')
    ax[2].set_ylabel('[deg]')
    ax[2].set_xlabel('t [s]')
    ax[2].legend(loc='upper right', fontsize=8)
    after = log.cpg_t >= handover_s
    worst = float(e[after].max()) if np.any(after) else float('nan')
    ax[0].set_title(f'per-beat feedback from {handover_s:g} s: largest sync error {worst:.3f} deg')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return worst


def _assignments(items) -> dict:
    """NAME=VALUE strings as settings (true/false as booleans, else numbers)."""
    out = {}
    for item in items:
        name, _, value = item.partition('=')
        out[name] = value.lower() == 'true' if value.lower() in ('true', 'false') \
            else float(value)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.gains.beat_lqr',
                                 description=__doc__.splitlines()[0])
    ap.add_argument('--r', type=float, default=10.0, help='input weight R = r I')
    ap.add_argument('--discount', type=float, default=1.02)
    ap.add_argument('--keep-laws', action='store_true',
                    help="keep the start settings' per-tick laws (Eq. 19 etc.) in the loop")
    ap.add_argument('--delta0-deg', type=float, default=None,
                    help="the constant-offset orbit's Delta_0 [deg] (default: the mean "
                         "Delta_32 over the start orbit's beat)")
    ap.add_argument('--rate-limit-deg', type=float, default=0.0,
                    help='beat_rate_limit of the designed settings [deg per beat]; 0: none')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help='override a start setting (people units), e.g. coupling_gain=150; '
                         'with --scenario-out also set in the flight at the handover')
    ap.add_argument('--base-set', action='append', default=[], metavar='NAME=VALUE',
                    help='with --scenario-out: a setting (people units) of the written '
                         "scenario from t = 0, over BASE's; also set in the --calibrate "
                         'flights, e.g. synchronized_ramp_s=0.01')
    ap.add_argument('--write', default=None, help='write the settings block to this file')
    ap.add_argument('--command-path', choices=('trajectory', 'joint_state'), default=None,
                    help="design on this CPG -> simulator command path (docs/architecture.md; "
                         "default: the loops' own, joint_state) and write it into "
                         '--scenario-out; the calibrating flight flies it too')
    ap.add_argument('--scenario-out', nargs=4, default=None,
                    metavar=('BASE', 'NAME', 'HANDOVER_S', 'FILE'),
                    help='with --turn and --return-at: write a whole scenario to FILE, BASE '
                         "(a scenario file) up to --t0 with the handover at HANDOVER_S")
    ap.add_argument('--figure', default=None, metavar='PNG',
                    help='instead of designing: fly config/scenarios/beat_feedback_straight.yaml '
                         'in one process and plot its synchronization errors')
    ap.add_argument('--turn', nargs=2, type=float, default=None,
                    metavar=('ROLL_DEG', 'RATE_DEG_S'),
                    help='also the banked orbits from straight flight to this roll and mean '
                         'heading rate, with their gains, as scenario timeline events')
    ap.add_argument('--steps', type=int, default=10, help='waypoints of the turn path')
    ap.add_argument('--calibrate', nargs=2, default=None, metavar=('SCENARIO', 'T'),
                    help='solve every orbit with its section at the control-tick phase that '
                         'this scenario file flies at T s, and set the section settings from '
                         "its phase estimate's error there")
    ap.add_argument('--section-flap-phase-deg', type=float, default=None,
                    help="the right flap's phase at the section ticks of the flight the "
                         'gains are for (every orbit is then solved with its section there)')
    ap.add_argument('--t0', type=float, default=5.0, help='time of the first turn waypoint')
    ap.add_argument('--step-s', type=float, default=0.4, help='seconds per turn waypoint')
    ap.add_argument('--return-at', type=float, default=None,
                    help='also the way back to the straight orbit from this time')
    ap.add_argument('--return-step-s', type=float, default=None,
                    help='seconds per waypoint on the way back (default: --step-s)')
    a = ap.parse_args(argv)
    if a.command_path is not None:
        from ..closed_loop import command_path
        with command_path(a.command_path):
            return _run(a, argv)
    return _run(a, argv)


def _run(a, argv) -> int:
    """The command's work, with its parsed arguments `a`."""
    if a.figure:
        from ..loop_config import fly_in_process, load_scenario
        log, wall = fly_in_process(load_scenario('beat_feedback_straight'))
        worst = flight_figure(log, a.figure)
        print(f'flown {log.t[-1]:.1f} s in {wall:.1f} s wall; largest sync error after the '
              f'handover {worst:.3f} deg; figure {a.figure}')
        return 0
    over, base_set = _assignments(a.set), _assignments(a.base_set)
    phase = None if a.section_flap_phase_deg is None else math.radians(a.section_flap_phase_deg)
    shift = 0.0
    kw = dict(r=a.r, discount=a.discount, keep_laws=a.keep_laws, rate_limit_deg=a.rate_limit_deg,
              delta0=None if a.delta0_deg is None else math.radians(a.delta0_deg))
    if a.calibrate:
        # The turn's orbits are solved at the same tick phase, their sections shifted alike.
        d, phase, shift = calibrated_design(start_settings(over), a.calibrate[0],
                                            float(a.calibrate[1]),
                                            scenario_settings=base_set, **kw)
    else:
        d = design(start_settings(over), phase=phase, **kw)
    text = settings_yaml(d)
    if a.turn:
        path = turn_path(d, math.radians(a.turn[0]), math.radians(a.turn[1]), steps=a.steps,
                         r=a.r, phase=phase)
        if len(path) < a.steps:
            print('the turn path was lost before its end: no timeline written')
            return 1
        for wp in path:
            wp.section += shift
        text += '# timeline events of the turn path:\n'
        turn = path_timeline(path, a.t0, a.step_s,
                             f'turn to {a.turn[0]:g} deg, {a.turn[1]:g} deg/s')
        if a.return_at is not None:
            straight = Waypoint(0.0, 0.0, d.z_star, np.zeros(BEAT_INPUTS), d.orbit_residual,
                                d.gain_full, d.closed_body, d.settings.beat_section_phase,
                                float(np.linalg.norm(d.z_star[:3])), climb_rate(d.z_star))
            turn += path_timeline(list(reversed(path[:-1])) + [straight], a.return_at,
                                  a.return_step_s or a.step_s, 'back to straight flight')
        text += turn
        if a.scenario_out:
            base, name, handover, out = a.scenario_out
            command = 'python -m cpg_bringup.gains.beat_lqr ' + ' '.join(
                sys.argv[1:] if argv is None else argv)
            pathlib.Path(out).write_text(scenario_with_per_beat_turn(
                base, name, float(handover), a.t0, d, turn, command, over, base_set,
                a.command_path),
                encoding='utf-8')
            print(f'scenario written to {out}')
    print(text, end='')
    if a.write:
        with open(a.write, 'w', encoding='utf-8') as f:
            f.write(text)
        print(f'written to {a.write}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
