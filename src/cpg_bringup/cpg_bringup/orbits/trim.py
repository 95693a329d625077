"""Trim of steady level flapping flight (Dorothy and Chung, Section IV, Fig. 7).

For a desired forward speed V, find the flapping frequency f and the bias Delta_0
of the lead-lag/pitch phase difference (Eq. 19) that give steady level flight: a
periodic orbit of the closed loop whose mean climb rate over a wingbeat is zero
and whose mean horizontal speed is V.

    python -m cpg_bringup.orbits.trim --speeds 4 5 6 7 8 --out runs/trim

Choices (docs/trim.md):

* The longitudinal pitch feedback of Eq. 19 stays on, with K = k_theta and the
  pitch-rate term k_q of config/flight_controller.yaml (lateral gains too). The
  body pitch then settles by itself on the orbit; it is an output of the trim,
  not an unknown. Pitch drift over a beat is zero by construction of the orbit.
* Unknowns: (f, Delta_0), the orbit z* (body velocity, attitude, rates and the
  CPG state at the start of a beat) and its period T' (the loop is autonomous; the
  CPG's common period differs slightly from 1/f). Equations, solved together by
  Newton with a finite-difference Jacobian (`solve_trim_joint`):
      P_T'(z) - z = 0                               (periodic orbit)
      r1 = mean climb rate over the beat            [m/s]   (-> 0)
      r2 = mean horizontal speed over the beat - V  [m/s]   (-> 0)
  both means from the position change over the beat on the orbit. The start is an
  orbit found by settling and shooting at a guess (START_GUESS), then continuation
  in speed (`trim_table`).
* A continuous frequency needs a whole number of control ticks per beat: N =
  round(T / 10 ms) ticks, the control period stretched to T / N (within 5 % of
  the 10 ms of the main loop), ten CPG steps per tick and the simulator's RK4 step
  equal to the CPG step (about 1 ms, like the main loop's).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import pathlib
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from cpg_controller.controller import ControllerSettings
from cpg_flight_sim.params import load_vehicle_config
from cpg_flight_sim.simulator import euler_from_state

from ..closed_loop import ClosedLoop, LoopOptions
from .floquet import monodromy, radius_without_trivial
from .loop_map import ALTITUDE_M, LoopMap
from .newton import damped_newton

NOMINAL_CONTROL_PERIOD_S = 0.01
CPG_STEPS_PER_TICK = 10
def default_settings(path: str | pathlib.Path | None = None) -> ControllerSettings:
    """The controller's settings from flight_controller.yaml (the main job's gains):
    `path`, else the config directory's (`loop_config.config_root`)."""
    from ..loop_config import controller_settings, controller_settings_from_params_file
    return controller_settings_from_params_file(path) if path else controller_settings()


def beat_timing(frequency_hz: float) -> tuple[int, float, float]:
    """(ticks per beat N, control period T/N, CPG/simulator step) for a frequency."""
    period = 1.0 / frequency_hz
    ticks = max(1, int(round(period / NOMINAL_CONTROL_PERIOD_S)))
    control = period / ticks
    return ticks, control, control / CPG_STEPS_PER_TICK


class TrimBeatMap(LoopMap):
    """The one-wingbeat Poincare map at any frequency (LoopMap's state z), the period a
    parameter (`period_s`): the map of the trims and of their Floquet multipliers.
    (Not gains.beat_lqr.CorrectionBeatMap, whose inputs are the per-beat corrections.)

    After each call, `last` holds the beat's means: climb rate [m/s, up],
    horizontal speed [m/s], body pitch [rad], body u and w [m/s].
    """

    def __init__(self, settings: ControllerSettings, beats: int = 1, vehicle=None,
                 period_s: float | None = None):
        f = settings.frequency_hz
        period = 1.0 / f if period_s is None else float(period_s)
        self.ticks_per_beat, control, step = beat_timing(1.0 / period)
        base = vehicle if vehicle is not None else load_vehicle_config()
        base = dataclasses.replace(base, sim=dataclasses.replace(base.sim, step_s=step))
        options = LoopOptions(control_period_s=control, cpg_step_s=step, record_joints=False)
        self.use_loop(ClosedLoop(settings=settings, vehicle=base, options=options),
                      self.ticks_per_beat * beats)
        self.settings = settings
        self.period_s = period
        self.beats = beats
        self.last: dict = {}

    def __call__(self, z: np.ndarray) -> np.ndarray:
        if not np.all(np.isfinite(z)):
            self.last = {}
            return np.full(self.size, np.nan)
        self._load(z)
        pitch = 0.0
        for _ in range(self.ticks):
            try:
                self.loop.step_tick()
            except FloatingPointError:       # a Newton trial far off the CPG's cycle
                self.last = {}
                return np.full(self.size, np.nan)
            if self.loop.event is not None:
                self.last = {}
                return np.full(self.size, np.nan)
            pitch += euler_from_state(self.loop.sim.state)[1]
        x = self.loop.sim.state
        duration = self.period_s * self.beats
        self.last = {
            'climb_m_s': float((-x[2] - ALTITUDE_M) / duration),
            'speed_m_s': float(math.hypot(x[0], x[1]) / duration),
            'pitch_rad': pitch / self.ticks,
        }
        return self._read()

    def means(self, z: np.ndarray) -> dict:
        """The beat's means starting from z (one evaluation)."""
        self(z)
        return dict(self.last)


@dataclass
class OrbitResult:
    z: np.ndarray
    period_s: float               # the orbit's period T' (the CPG's, close to 1/f)
    residual: float               # |P_T'(z) - z| inf norm
    converged: bool
    means: dict
    message: str
    iterations: int = 0


def _free_states(z: np.ndarray) -> np.ndarray:
    """The phase condition: the indices of z that Newton moves, all but the leading flap
    oscillator's CPG coordinate that moves fastest at z, which is held."""
    fixed = 8 if abs(z[8]) < abs(z[9]) else 9
    return np.array([j for j in range(z.size) if j != fixed])


def shoot(settings: ControllerSettings, z0: np.ndarray, period0: float | None = None,
          tol: float = 1e-8, max_iter: int = 15) -> OrbitResult:
    """Periodic orbit by Newton shooting with the period as an unknown.

    The loop is autonomous: the CPG's phase offsets move with the body pitch (Eq. 19),
    and the network's common frequency then differs slightly from f (measured: about
    1e-3 rad of flap phase per beat at 9 Hz), so a map over exactly 1/f has no fixed
    point. Unknowns: z (one CPG coordinate of the leading flap oscillator held, the
    phase condition) and the period T'; equations P_T'(z) - z = 0. `newton.damped_newton`
    with forward differences, eight halvings at most, stopping when none lowers the
    residual.
    """
    z = np.asarray(z0, float).copy()
    T = 1.0 / settings.frequency_hz if period0 is None else float(period0)
    n = z.size
    free = _free_states(z)
    eps = np.concatenate([TrimBeatMap(settings).default_eps()[free], [1e-6]])   # T' [s]

    @functools.lru_cache(maxsize=4)
    def beat_map(period):               # the map over `period`, kept for the z columns
        return TrimBeatMap(settings, period_s=period)

    def unpack(y):
        zz = z.copy()
        zz[free] = y[:n - 1]
        return zz, y[n - 1]

    def F(y):
        zz, TT = unpack(y)
        return beat_map(TT)(zz) - zz

    r = damped_newton(F, np.concatenate([z[free], [T]]), eps, tol=tol, max_iter=max_iter,
                      backtracks=8, rcond=1e-12)
    z, T = unpack(r.x)
    it, res = r.iterations, r.residual
    if not np.isfinite(res):
        return OrbitResult(z, T, math.inf, False, {}, 'the map left the finite states', it)
    means = beat_map(T).means(z)
    ok = r.converged
    msg = (f'converged in {it} Newton iterations' if ok else
           f'not converged: residual {res:.3g} after {it} iterations')
    return OrbitResult(z, T, res, ok, means, msg, it)


def periodic_orbit(settings: ControllerSettings, z0: np.ndarray | None = None,
                   period0: float | None = None, settle: int = 40, tol: float = 1e-8,
                   max_iter: int = 15) -> OrbitResult:
    """The orbit for settings (frequency and Delta_0 included): settle, then shoot."""
    P = TrimBeatMap(settings)
    z = P.initial_guess(5.0) if z0 is None else np.asarray(z0, float)
    for _ in range(settle):
        z_next = P(z)
        if not np.all(np.isfinite(z_next)):
            return OrbitResult(z, math.nan, math.inf, False, {},
                               'the settling run ended (ground, limits or CPG)')
        z = z_next
    return shoot(settings, z, period0, tol=tol, max_iter=max_iter)


@dataclass
class TrimPoint:
    speed_m_s: float
    frequency_hz: float
    delta0_deg: float
    converged: bool
    climb_residual_m_s: float
    speed_residual_m_s: float
    orbit_residual: float
    pitch_deg: float
    u_m_s: float
    w_m_s: float
    iterations: int
    wall_s: float
    message: str
    floquet_radius: float = math.nan
    z: list = field(default_factory=list)
    period_s: float = math.nan

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def trim_settings(base: ControllerSettings, frequency_hz: float, delta0_deg: float):
    return base.replace(mode='flapping', k_f_climb=0.0, frequency_hz=float(frequency_hz),
                        delta0=math.radians(delta0_deg))


def solve_trim_joint(speed: float, base: ControllerSettings, frequency_hz: float,
                     delta0_deg: float, z0: np.ndarray, period0: float, tol: float = 1e-6,
                     max_iter: int = 12, log=None):
    """Newton on every unknown at once: (z, T', f, Delta_0) for P_T'(z) = z, mean climb 0,
    mean horizontal speed V. Needs a start near the answer (a neighbouring trim).
    `newton.damped_newton` with forward differences, the full step capped at 0.3 Hz and
    5 deg (the map is only locally smooth), eight halvings at most, stopping when none
    lowers the residual.

    Returns a dict: z, period_s, frequency_hz, delta0_deg, residual (the equations' vector),
    means (the beat's), iterations, converged, message.
    """
    z = np.asarray(z0, float).copy()
    n = z.size
    free = _free_states(z)
    eps_z = TrimBeatMap(base).default_eps()
    eps = np.concatenate([eps_z[free], [1e-6, 1e-4, 1e-3]])   # T' [s], f [Hz], Delta_0 [deg]
    means_at = {}                     # the beat means at each point F was evaluated

    def unpack(y):
        zz = z.copy()
        zz[free] = y[:n - 1]
        return zz, y[n - 1], y[n], y[n + 1]

    def F(y):
        zz, T, f, d0 = unpack(y)
        if not (np.isfinite(T) and T > 0 and 2.0 < f < 20.0):
            return np.full(n + 2, np.nan)
        P = TrimBeatMap(trim_settings(base, f, d0), period_s=T)
        out = P(zz)
        if not P.last:
            return np.full(n + 2, np.nan)
        means_at[y.tobytes()] = dict(P.last)
        return np.concatenate([out - zz, [P.last['climb_m_s'], P.last['speed_m_s'] - speed]])

    def limit(step):
        return min(1.0, 0.3 / max(abs(step[n]), 1e-12), 5.0 / max(abs(step[n + 1]), 1e-12))

    def report(it, y, res, lam):
        _, _, f, d0 = unpack(y)
        log(f'  V {speed:.2f}: joint Newton {it}: f {f:.4f} Hz Delta_0 {d0:.3f} deg '
            f'residual {res:.2e} (step {lam:g})')

    y0 = np.concatenate([z[free], [period0, frequency_hz, delta0_deg]])
    sol = damped_newton(F, y0, eps, tol=tol, max_iter=max_iter, backtracks=8, rcond=1e-12,
                        limit_step=limit, callback=report if log else None)
    zz, T, f, d0 = unpack(sol.x)
    it, res, ok = sol.iterations, sol.residual, sol.converged
    return dict(z=zz, period_s=float(T), frequency_hz=float(f), delta0_deg=float(d0),
                residual=sol.f, means=means_at.get(sol.x.tobytes(), {}), iterations=it,
                converged=ok,
                message=(f'converged in {it} joint Newton iterations' if ok else
                         f'not converged: residual {res:.3g} after {it} joint iterations'))


def floquet_radius(point: TrimPoint, base: ControllerSettings) -> tuple[float, np.ndarray]:
    """Largest |mu| without the trivial (CPG phase) multiplier at the trimmed orbit."""
    P = TrimBeatMap(trim_settings(base, point.frequency_hz, point.delta0_deg),
                period_s=point.period_s)
    z = np.asarray(point.z, float)
    M = monodromy(P, z, P.default_eps(), central=True)
    mu = np.linalg.eigvals(M)
    mu = mu[np.argsort(-np.abs(mu))]
    return radius_without_trivial(mu), mu


# Start of the continuation: a level trim near 6 m/s found with the gains of
# config/flight_controller.yaml (measured, docs/trim.md).
START_GUESS = (7.44, -168.86)
MAX_SPEED_STEP = 0.5              # continuation sub-step [m/s]


def _point(speed, sol, base, t0, with_floquet=True) -> TrimPoint:
    m = sol['means']
    r = sol['residual']
    n = len(sol['z'])
    point = TrimPoint(
        speed_m_s=float(speed), frequency_hz=sol['frequency_hz'], delta0_deg=sol['delta0_deg'],
        converged=sol['converged'],
        climb_residual_m_s=float(r[n]) if np.all(np.isfinite(r)) else math.nan,
        speed_residual_m_s=float(r[n + 1]) if np.all(np.isfinite(r)) else math.nan,
        orbit_residual=float(np.max(np.abs(r[:n]))) if np.all(np.isfinite(r)) else math.inf,
        pitch_deg=math.degrees(m.get('pitch_rad', math.nan)),
        u_m_s=float(sol['z'][0]), w_m_s=float(sol['z'][2]), iterations=sol['iterations'],
        wall_s=time.monotonic() - t0, message=sol['message'],
        z=[float(v) for v in sol['z']], period_s=sol['period_s'])
    if with_floquet and point.converged:
        point.floquet_radius, _ = floquet_radius(point, base)
    return point


def trim_table(speeds, base: ControllerSettings | None = None, guess=START_GUESS,
               with_floquet: bool = True, log=print) -> list[TrimPoint]:
    """Trims for each speed by continuation from `guess` (f [Hz], Delta_0 [deg]).

    The orbit at the guess is found (settling, shooting); its speed is the start of a
    continuation in speed (sub-steps of MAX_SPEED_STEP), each step solved by joint
    Newton from the previous trim. Points are returned in the order of `speeds`; a
    failed point is reported (converged False, message) and the march on that side
    stops there.
    """
    base = base or default_settings()
    t0 = time.monotonic()
    o = periodic_orbit(trim_settings(base, *guess), None, settle=60)
    if not o.converged:
        fail = TrimPoint(math.nan, guess[0], guess[1], False, math.nan, math.nan, o.residual,
                         math.nan, math.nan, math.nan, 0, time.monotonic() - t0,
                         f'no periodic orbit at the start guess: {o.message}')
        return [dataclasses.replace(fail, speed_m_s=float(v)) for v in speeds]
    v0 = o.means['speed_m_s']
    if log:
        log(f'start: f {guess[0]:.3f} Hz, Delta_0 {guess[1]:.2f} deg -> orbit at '
            f'{v0:.3f} m/s, climb {o.means["climb_m_s"]:+.3f} m/s ({o.message})')
    start = dict(z=o.z, period_s=o.period_s, frequency_hz=guess[0], delta0_deg=guess[1])
    wanted = sorted(set(float(v) for v in speeds))
    up = [v for v in wanted if v >= v0]
    down = [v for v in wanted if v < v0][::-1]
    done: dict[float, TrimPoint] = {}
    for side in (up, down):
        cur, v_cur = dict(start), v0
        for target in side:
            n_sub = max(1, int(math.ceil(abs(target - v_cur) / MAX_SPEED_STEP - 1e-9)))
            ok = True
            ts = time.monotonic()
            for k in range(1, n_sub + 1):
                v = v_cur + (target - v_cur) * k / n_sub
                sol = solve_trim_joint(v, base, cur['frequency_hz'], cur['delta0_deg'],
                                       cur['z'], cur['period_s'])
                if not sol['converged']:
                    ok = False
                    break
                cur = sol
            point = _point(target if ok else v, sol, base, ts, with_floquet)
            point.speed_m_s = float(target)
            done[target] = point
            if log:
                log(f'V {target:5.2f} m/s: f {point.frequency_hz:.4f} Hz, Delta_0 '
                    f'{point.delta0_deg:.3f} deg, pitch {point.pitch_deg:.2f} deg, '
                    f'{point.message} ({point.wall_s:.1f} s)')
            if not ok:
                break
            v_cur = target
        for target in side:
            if target not in done:
                done[target] = TrimPoint(target, math.nan, math.nan, False, math.nan, math.nan,
                                         math.inf, math.nan, math.nan, math.nan, 0, 0.0,
                                         'not attempted: the continuation failed before it')
    return [done[float(v)] for v in speeds]


def check_run(point: TrimPoint, base: ControllerSettings | None = None, beats: int = 10):
    """Independent check of a trim: the main loop's own timing (10 ms control, 1 ms
    steps, ClosedLoop as the nodes fly it), started on the orbit, flown for `beats`
    wingbeats; mean climb rate and horizontal speed over the whole beats."""
    from cpg_flight_sim.frames import quat_from_euler
    from cpg_network.network import CpgNetwork
    base = base or default_settings()
    loop = ClosedLoop(settings=trim_settings(base, point.frequency_hz, point.delta0_deg))
    z = np.asarray(point.z, float)
    x = np.zeros(13)
    x[2] = -ALTITUDE_M
    x[3:6] = z[0:3]
    x[6:10] = quat_from_euler(z[3], z[4], 0.0)
    x[10:13] = z[5:8]
    loop.sim.reset(state=x)
    loop.cpg = CpgNetwork(loop.cpg.graph, loop.cpg.parameters, state=z[8:].reshape(-1, 2))
    duration = beats * point.period_s
    n = int(round(duration / loop.options.control_period_s))
    for _ in range(n):
        loop.step_tick()
        if loop.event is not None:
            return dict(climb_m_s=math.nan, speed_m_s=math.nan, duration_s=loop.t,
                        message=loop.event.message)
    s = loop.sim.state
    return dict(climb_m_s=float((-s[2] - ALTITUDE_M) / loop.t),
                speed_m_s=float(math.hypot(s[0], s[1]) / loop.t), duration_s=loop.t,
                message='ok')


def fig7_trend(points):
    """The speed range over which Fig. 7's trends hold between neighbouring converged
    trims (faster: higher frequency and lower Delta_0): (v_lo, v_hi) of the longest such
    run of consecutive speeds, or None when no pair of neighbours shows both."""
    pts = sorted((p for p in points if p.converged), key=lambda p: p.speed_m_s)
    best, start = None, 0
    for i in range(1, len(pts) + 1):
        ok = i < len(pts) and pts[i].frequency_hz > pts[i - 1].frequency_hz \
            and pts[i].delta0_deg < pts[i - 1].delta0_deg
        if not ok:
            if i - 1 > start and (best is None or
                                  i - 1 - start > best[1] - best[0]):
                best = (start, i - 1)
            start = i
    return None if best is None else (pts[best[0]].speed_m_s, pts[best[1]].speed_m_s)


def trend_line(points) -> str:
    rng = fig7_trend(points)
    conv = sorted(p.speed_m_s for p in points if p.converged)
    if rng is None:
        return "Fig. 7's trends (faster: higher frequency, lower Delta_0): not seen"
    lo, hi = rng
    line = (f"Fig. 7's trends (faster: higher frequency, lower Delta_0) hold from {lo:g} to "
            f'{hi:g} m/s')
    if conv and conv[0] < lo:
        line += (f'; below {lo:g} m/s they reverse (slow flight needs more flapping again: '
                 'the back side of the power curve, docs/trim.md)')
    return line


def format_table(points) -> str:
    head = (f'{"V m/s":>6} {"f Hz":>8} {"D0 deg":>9} {"pitch deg":>9} {"climb res":>10} '
            f'{"speed res":>10} {"orbit res":>9} {"conv":>4} {"|mu|max":>8}  note')
    lines = [head]
    for p in points:
        lines.append(
            f'{p.speed_m_s:6.2f} {p.frequency_hz:8.4f} {p.delta0_deg:9.3f} {p.pitch_deg:9.2f} '
            f'{p.climb_residual_m_s:10.2e} {p.speed_residual_m_s:10.2e} {p.orbit_residual:9.1e} '
            f'{"yes" if p.converged else "no":>4} {p.floquet_radius:8.4f}  '
            f'{"" if p.converged else p.message}')
    return '\n'.join(lines)


def plot_table(points, path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    ok = [p for p in points if p.converged]
    bad = [p for p in points if not p.converged]
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    v = [p.speed_m_s for p in ok]
    for a, key, label in ((ax[0], 'frequency_hz', 'flapping frequency f [Hz]'),
                          (ax[1], 'delta0_deg', r'phase-difference bias $\Delta_0$ [deg]'),
                          (ax[2], 'pitch_deg', 'mean body pitch [deg]')):
        a.plot(v, [getattr(p, key) for p in ok], 'o-', label='trimmed (level, steady)')
        a.set_xlabel('forward speed V [m/s]')
        a.set_ylabel(label)
        a.grid(True, alpha=0.3)
        for p in bad:
            a.axvline(p.speed_m_s, color='r', ls=':', lw=1)
    if bad:
        ax[0].plot([], [], 'r:', label='not converged')
    ax[0].legend(loc='best', fontsize=8)
    fig.suptitle('Trim for steady level flight (Eq. 19 pitch feedback on; cf. Fig. 7)')
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--speeds', type=float, nargs='+', default=[4, 5, 6, 7, 8],
                    help='target forward speeds [m/s]')
    ap.add_argument('--out', default=None,
                    help='output folder, trim.json and trim.png (default runs/trim of the '
                         'workspace)')
    ap.add_argument('--config', default=None, help='flight_controller.yaml (default: config/)')
    ap.add_argument('--guess', type=float, nargs=2, default=START_GUESS,
                    metavar=('F_HZ', 'DELTA0_DEG'), help='start of the continuation')
    ap.add_argument('--no-floquet', action='store_true', help='skip the multipliers')
    ap.add_argument('--check', action='store_true',
                    help='fly each trim in the main loop (10 ms control) and print its means')
    args = ap.parse_args(argv)
    base = default_settings(args.config)
    from ..command_line import default_out
    out = pathlib.Path(args.out) if args.out else default_out('trim')
    out.mkdir(parents=True, exist_ok=True)
    print(f'trim: K = {base.k_theta:g} rad/rad, K_q = {base.k_q:g} rad/(rad/s), speeds '
          f'{args.speeds} m/s', flush=True)
    t0 = time.monotonic()
    points = trim_table(args.speeds, base, tuple(args.guess), not args.no_floquet,
                        log=lambda m: print(m, flush=True))
    checks = []
    if args.check:
        for p in points:
            c = check_run(p, base) if p.converged else None
            checks.append(c)
            if c:
                print(f'check V {p.speed_m_s:.2f}: main-loop timing, 10 beats: climb '
                      f'{c["climb_m_s"]:+.4f} m/s, speed {c["speed_m_s"]:.4f} m/s', flush=True)
    print(format_table(points))
    print(trend_line(points))
    data = dict(k_theta=base.k_theta, k_q=base.k_q, guess=list(args.guess),
                wall_s=time.monotonic() - t0, points=[p.as_dict() for p in points],
                checks=checks)
    (out / 'trim.json').write_text(json.dumps(data, indent=1, default=float))
    plot_table(points, out / 'trim.png')
    n_bad = sum(not p.converged for p in points)
    print(f'wrote {out / "trim.json"} and {out / "trim.png"}; {len(points) - n_bad} of '
          f'{len(points)} converged ({time.monotonic() - t0:.1f} s)')
    return 0 if n_bad == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
