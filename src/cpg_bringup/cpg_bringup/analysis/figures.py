"""The paper's figures (Fig. 4-10) as PNG files, from a `FlightLog` or plain arrays.

matplotlib's object API with the Agg canvas (`matplotlib.figure.Figure`), so
nothing here touches pyplot's global state or needs a display. Every axis is
labelled with its unit; angles are plotted in degrees (the log holds radians);
scenario events are dotted vertical lines. Each function saves the figure and
returns its path (a `pathlib.Path`); parent directories are created.

World axes are NED: the plots show north, east and altitude (= -z, up) so
that up is up; body axes are FRD, with "up" = -z_body where noted.
"""
from __future__ import annotations

import math
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
import numpy as np

from ..flightlog import FlightLog
from . import slow_dynamics as sd

_DEG = 180.0 / math.pi
SET_STYLE = {'max': ('tab:red', '^'), 'min': ('tab:blue', 'v'), 'mean': ('tab:green', 'o')}


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def _figure(figsize) -> Figure:
    fig = Figure(figsize=figsize, layout='constrained')
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path, dpi: int = 110) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def _events(ax, events, label: bool = False, t_range=None) -> None:
    for t, text in events or ():
        if t_range is not None and not (t_range[0] <= t <= t_range[1]):
            continue
        ax.axvline(t, color='0.45', ls=':', lw=1.0, zorder=0)
        if label:
            ax.annotate(text, (t, 1.0), xycoords=('data', 'axes fraction'), xytext=(2, -2),
                        textcoords='offset points', rotation=90, va='top', ha='left',
                        fontsize=7, color='0.3')


def _break_wraps(y_deg):
    """Wrapped angle [deg] with NaN at the +-180 deg jumps, so no vertical lines are drawn."""
    y = np.array(y_deg, float)
    if len(y) > 1:
        jump = np.abs(np.diff(y)) > 180.0
        y[1:][jump] = np.nan
    return y


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f'no {what} in this log', transform=ax.transAxes, ha='center',
            va='center', color='0.4')


def _time_mask(t, t_range):
    t = np.asarray(t)
    if t_range is None:
        return np.ones(t.shape, bool)
    return (t >= t_range[0]) & (t <= t_range[1])


def _title(fig, log: FlightLog | None, title: str) -> None:
    if log is not None and log.termination:
        title = f'{title}  (end: {log.termination})'
    fig.suptitle(title, fontsize=11)


# --------------------------------------------------------------------------------------
# Fig. 5/6: body states
# --------------------------------------------------------------------------------------


def body_states(log: FlightLog, path, title: str = 'Body states', t_range=None) -> Path:
    """Fig. 5/6-style state history: velocities, altitude, body AoA, Euler angles and rates.

    3 x 3 panels: body velocity u, v, w and speed [m/s]; altitude [m]; body
    angle of attack atan2(w, u) [deg]; roll, pitch, yaw (unwrapped) [deg];
    body rates p, q, r [deg/s]. Scenario events are dotted lines (labelled on the top row).
    """
    m = _time_mask(log.t, t_range)
    t = log.t[m]
    fig = _figure((13, 8.5))
    axs = fig.subplots(3, 3, sharex=True)
    ax = axs[0, 0]
    for i, (name, c) in enumerate((('u (forward)', 'tab:blue'), ('v (right)', 'tab:orange'),
                                   ('w (down)', 'tab:green'))):
        ax.plot(t, log.velocity_body[m, i], color=c, lw=0.8, label=name)
    ax.plot(t, log.speed[m], color='k', lw=1.0, label='speed')
    ax.set_ylabel('body velocity [m/s]')
    ax.set_title('velocity (body FRD)')
    ax.legend(fontsize=7, loc='best', ncol=2)
    ax = axs[0, 1]
    ax.plot(t, log.altitude[m], color='tab:brown', lw=0.9)
    ax.set_ylabel('altitude -z [m]')
    ax.set_title('altitude')
    ax = axs[0, 2]
    ax.plot(t, _break_wraps(log.body_angle_of_attack[m] * _DEG), color='tab:purple', lw=0.8)
    ax.set_ylabel('body angle of attack [deg]')
    ax.set_title('body AoA = atan2(w, u)')
    euler = log.euler[m].copy()
    euler[:, 2] = log.yaw_unwrapped()[m]
    for j, (name, sym) in enumerate((('roll', 'phi'), ('pitch', 'theta'), ('yaw', 'psi'))):
        ax = axs[1, j]
        y = euler[:, j] * _DEG
        ax.plot(t, y if j == 2 else _break_wraps(y), color='tab:blue', lw=0.8)
        ax.set_ylabel(f'{name} {sym} [deg]')
        ax.set_title(name + (' (unwrapped)' if j == 2 else ''))
    for j, name in enumerate(('roll rate p', 'pitch rate q', 'yaw rate r')):
        ax = axs[2, j]
        ax.plot(t, log.rates_body[m, j] * _DEG, color='tab:red', lw=0.7)
        ax.set_ylabel(f'{name} [deg/s]')
        ax.set_xlabel('time [s]')
    for i in range(3):
        for j in range(3):
            axs[i, j].grid(alpha=0.3)
            _events(axs[i, j], log.events, label=(i == 0), t_range=(t[0], t[-1])
                    if len(t) else None)
    _title(fig, log, title)
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# Fig. 6b: CPG outputs
# --------------------------------------------------------------------------------------


def _default_zoom(log: FlightLog, n_beats: float = 3.0):
    if len(log.joint_t) < 2:
        return None
    f = float(np.median(log.frequency_hz)) if len(log.frequency_hz) else math.nan
    if not f > 0:
        try:
            f = sd.dominant_frequency(log.joint_t, log.joint_position[:, 0])
        except ValueError:
            return None
    t1 = float(log.joint_t[-1])
    return (max(float(log.joint_t[0]), t1 - n_beats / f), t1)


def cpg_outputs(log: FlightLog, path, title: str = 'CPG outputs', zoom=None) -> Path:
    """Fig. 6b-style: joint commands [deg] per wing (whole flight and a zoom of the last
    wingbeats), synchronization errors of the coupling edges [deg], and the
    controller's CPG parameters (frequency [Hz] with the Hopf parameter sigma;
    phase parameters [deg]).

    zoom: (t0, t1) of the right-hand column; default the last three wingbeats.
    """
    fig = _figure((13, 12))
    gs = fig.add_gridspec(5, 2, width_ratios=(2.2, 1))
    zoom = zoom or _default_zoom(log)
    has_joints = len(log.joint_t) > 0 and log.joint_position.size > 0
    names = list(log.joint_names)
    for row, wing in enumerate(('right', 'left')):
        ax_full = fig.add_subplot(gs[row, 0])
        ax_zoom = fig.add_subplot(gs[row, 1])
        for ax, rng in ((ax_full, None), (ax_zoom, zoom)):
            if not has_joints:
                _no_data(ax, 'joint commands')
                continue
            mk = _time_mask(log.joint_t, rng)
            for name in names:
                if name.startswith(wing + '_'):
                    ax.plot(log.joint_t[mk], log.joint(name)[mk] * _DEG, lw=0.8,
                            label=name[len(wing) + 1:].replace('_', '-'))
            ax.grid(alpha=0.3)
            ax.set_ylabel(f'{wing} wing joints [deg]')
        ax_full.set_title(f'{wing} wing joint commands')
        if zoom:
            ax_zoom.set_title(f'zoom {zoom[0]:.2f}-{zoom[1]:.2f} s')
        if has_joints:
            ax_full.legend(fontsize=7, loc='upper right', ncol=4)
        _events(ax_full, log.events, label=(row == 0))
    ax = fig.add_subplot(gs[2, :])
    if len(log.cpg_t) and log.sync_errors.size:
        # Log scale: the paper's 0.2 deg and round-off (1e-13 deg) must both be readable.
        for i, edge in enumerate(log.sync_edges):
            ax.semilogy(log.cpg_t, np.maximum(np.abs(log.sync_errors[:, i]) * _DEG, 1e-16),
                        lw=0.8, label=edge)
        ax.axhline(0.2, color='k', ls='--', lw=0.8, label='0.2 deg (the paper)')
        ax.legend(fontsize=7, loc='upper right', ncol=4)
    else:
        _no_data(ax, 'CPG synchronization errors')
    ax.set_ylabel('|sync error| [deg]')
    ax.set_title('synchronization errors (Section III: first element of '
                 'x_i - rho_i/rho_j R(Delta_ij) x_j, to the offsets in force)')
    ax.grid(alpha=0.3)
    _events(ax, log.events)
    ax = fig.add_subplot(gs[3, :])
    if len(log.param_t):
        ax.plot(log.param_t, log.frequency_hz, color='k', lw=1.0, label='frequency')
        ax.set_ylabel('flapping frequency [Hz]')
        handles, labels = ax.get_legend_handles_labels()
        if len(log.sigma) == len(log.param_t):
            ax2 = ax.twinx()
            ax2.plot(log.param_t, log.sigma, color='tab:gray', lw=1.0, ls='--',
                     label='sigma (Hopf: +1 flapping, -1 gliding)')
            ax2.set_ylabel('sigma [-]')
            ax2.set_ylim(-1.2, 1.2)
            h2, l2 = ax2.get_legend_handles_labels()
            handles, labels = handles + h2, labels + l2
        ax.legend(handles, labels, fontsize=7, loc='best', ncol=2)
    else:
        _no_data(ax, 'controller parameters')
    ax.set_title('CPG parameters from the controller')
    ax.grid(alpha=0.3)
    _events(ax, log.events)
    ax = fig.add_subplot(gs[4, :], sharex=ax)
    if len(log.param_t):
        for arr, name, c in ((log.delta32, 'delta32 (right wing)', 'tab:blue'),
                             (log.asym_delta, 'asymmetry delta (Eq. 20)', 'tab:red'),
                             (log.lead_lag_diff, 'flapping/lead-lag bias', 'tab:green')):
            if len(arr) == len(log.param_t):
                ax.plot(log.param_t, np.asarray(arr) * _DEG, color=c, lw=0.9, label=name)
        ax.legend(fontsize=7, loc='upper left', ncol=3)
    else:
        _no_data(ax, 'controller parameters')
    ax.set_ylabel('phase parameters [deg]')
    ax.set_xlabel('time [s]')
    ax.grid(alpha=0.3)
    _events(ax, log.events)
    _title(fig, log, title)
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# Fig. 4: split cycle
# --------------------------------------------------------------------------------------


def measure_period(t, y) -> dict:
    """Period of a waveform from its upward crossings of its mean, and its two half-strokes.

    Returns {'period_s', 'period_std_s', 'n_periods', 'falling_s' (max to next
    min), 'rising_s' (min to next max)}; NaN entries if fewer than two crossings.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    x = y - 0.5 * (y.max() + y.min())
    i = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    out = {'period_s': math.nan, 'period_std_s': math.nan, 'n_periods': max(len(tc) - 1, 0),
           'falling_s': math.nan, 'rising_s': math.nan}
    if len(tc) < 2:
        return out
    d = np.diff(tc)
    out['period_s'] = float(d.mean())
    out['period_std_s'] = float(d.std())
    falls, rises = [], []
    for a, b in zip(tc[:-1], tc[1:]):
        k = (t >= a) & (t < b)
        tk, yk = t[k], y[k]
        if len(tk) < 3:
            continue
        t_max, t_min = tk[np.argmax(yk)], tk[np.argmin(yk)]
        if t_min > t_max:
            falls.append(t_min - t_max)
            rises.append((b - a) - (t_min - t_max))
    if falls:
        out['falling_s'] = float(np.mean(falls))
        out['rising_s'] = float(np.mean(rises))
    return out


def split_cycle(t_switch, y_switch, t_pattern, y_pattern, path, expected_period_s=None,
                title: str = 'Split-cycle waveform (Fig. 4)', angle_rad: bool = True,
                n_periods_shown: float = 3.0) -> Path:
    """Fig. 4: the split-cycle waveform by frequency switching (Eq. 3) and by the pattern layer.

    t_*, y_* (n,): the two waveforms (the caller runs the CPG). With
    angle_rad, y is an angle in rad, plotted in deg. Top: both over the last
    `n_periods_shown` periods, each labelled with its measured period and
    half-stroke durations; bottom: both against the phase t / T over one
    period with a sinusoid of the same period for reference.
    """
    scale, unit = (_DEG, 'deg') if angle_rad else (1.0, '')
    fig = _figure((11, 8))
    ax_t, ax_p = fig.subplots(2, 1, height_ratios=(1.15, 1))
    sets = (('frequency switching (Eq. 3)', t_switch, y_switch, 'tab:blue', '-'),
            ('pattern layer', t_pattern, y_pattern, 'tab:red', '--'))
    for name, t, y, c, ls in sets:
        t = np.asarray(t, float)
        y = np.asarray(y, float)
        p = measure_period(t, y)
        T = p['period_s']
        lab = (f'{name}: T = {T:.6f} s (std {p["period_std_s"]:.1e}), '
               f'falling {p["falling_s"]:.4f} s / rising {p["rising_s"]:.4f} s')
        show = t >= t[-1] - n_periods_shown * (T if T == T else (t[-1] - t[0]))
        ax_t.plot(t[show], y[show] * scale, color=c, ls=ls, lw=1.4, label=lab)
        if T == T:
            # last full period, from an upward crossing of the mean
            x = y - 0.5 * (y.max() + y.min())
            ic = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
            if len(ic) >= 2:
                a = t[ic[-2]]
                k = (t >= a) & (t <= a + T)
                ax_p.plot((t[k] - a) / T, y[k] * scale, color=c, ls=ls, lw=1.4, label=name)
                amp = 0.5 * (y.max() - y.min())
                mid = 0.5 * (y.max() + y.min())
                ref_label = 'sinusoid, same period' if name.startswith('freq') else None
                ph = np.linspace(0, 1, 200)
                if ref_label:
                    ax_p.plot(ph, (mid + amp * np.sin(2 * np.pi * ph)) * scale, color='0.6',
                              lw=1.0, ls=':', label=ref_label)
    if expected_period_s:
        ax_t.set_title(f'expected period 2 pi / omega = {expected_period_s:.6f} s')
    ax_t.set_xlabel('time [s]')
    ax_t.set_ylabel(f'joint angle [{unit}]' if unit else 'output')
    ax_t.legend(fontsize=8, loc='upper center', bbox_to_anchor=(0.5, -0.16), ncol=1)
    ax_t.grid(alpha=0.3)
    ax_p.set_xlabel('phase t / T (from an upward crossing of the mean)')
    ax_p.set_ylabel(f'joint angle [{unit}]' if unit else 'output')
    ax_p.set_title('one period against phase')
    ax_p.legend(fontsize=8)
    ax_p.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# Fig. 10: wingtip
# --------------------------------------------------------------------------------------


def shoulder_from_tips(tip_body) -> np.ndarray:
    """Centre [m] (body FRD) of the sphere that best fits wingtip positions (p, 3).

    A rigid wing hinged at the shoulder keeps its tip on a sphere about it
    (algebraic least squares |p|^2 = 2 c.p + k). Raises ValueError if the
    points do not determine a sphere (e.g. a planar path).
    """
    p = np.asarray(tip_body, float)
    A = np.column_stack([2 * p, np.ones(len(p))])
    b = (p * p).sum(axis=1)
    sol, _, rank, sv = np.linalg.lstsq(A, b, rcond=None)
    if rank < 4 or sv[-1] < 1e-9 * sv[0]:
        raise ValueError('wingtip points do not determine a sphere (planar or too few)')
    return sol[:3]


def _steady_window(log: FlightLog, n_beats: float):
    t = log.tip_t
    f = float(np.median(log.frequency_hz)) if len(log.frequency_hz) else math.nan
    if not f > 0:
        f = sd.dominant_frequency(t, log.tip_body[:, 0, 2])
    t1 = float(t[-1])
    return max(float(t[0]), t1 - n_beats / f), t1, f


def wingtip(log: FlightLog, path, t_range=None, n_beats: float = 3.0, shoulder_body=None,
            wing: str = 'right', title: str = 'Wingtip motion (Fig. 10)') -> Path:
    """Fig. 10: wingtip trajectory as Tian et al. (2006) plot it, and its deviation from
    the forward velocity.

    Top row, body frame, tip relative to the shoulder (forward x, outward
    |y|, up = -z_body), over the steady wingbeats (`t_range`, default the last
    `n_beats` beats): side view (x vs up), top view (outward vs x) and front
    view (outward vs up). Bottom row, world frame: the tip path through still
    air (along-track distance vs altitude), and the tip position in a frame
    moving with the body's mean velocity over the window (along-track and
    cross-track deviation vs altitude), i.e. the path minus the mean forward
    motion. Downstroke (tip moving down) and upstroke are coloured apart.

    shoulder_body: (3,) shoulder position in body FRD [m]; default the centre
    of the sphere fitted to the tip positions (exact for a rigid wing hinged
    at the shoulder), else the body origin.
    """
    if len(log.tip_t) < 4:
        fig = _figure((8, 3))
        _no_data(fig.add_subplot(1, 1, 1), 'wingtip positions')
        fig.suptitle(title)
        return _save(fig, path)
    side = 0 if wing == 'right' else 1
    if t_range is None:
        t0, t1, f = _steady_window(log, n_beats)
    else:
        t0, t1 = t_range
        f = float(np.median(log.frequency_hz)) if len(log.frequency_hz) else math.nan
    m = _time_mask(log.tip_t, (t0, t1))
    t = log.tip_t[m]
    tip_b = log.tip_body[m, side]
    shoulder_note = 'given'
    if shoulder_body is None:
        try:
            shoulder_body = shoulder_from_tips(log.tip_body[:, side])
            shoulder_note = 'fitted sphere centre'
        except ValueError:
            shoulder_body = np.zeros(3)
            shoulder_note = 'body origin (no sphere fit)'
    rel = tip_b - np.asarray(shoulder_body, float)
    fwd, out, up = rel[:, 0], np.abs(rel[:, 1]), -rel[:, 2]
    down = np.gradient(up, t) < 0   # downstroke: tip moving down

    def strokes(ax, x, y):
        xd = np.where(down, x, np.nan)
        xu = np.where(~down, x, np.nan)
        ax.plot(xd, y, color='tab:blue', lw=1.5, label='downstroke')
        ax.plot(xu, y, color='tab:orange', lw=1.5, label='upstroke')
        ax.plot(x[:1], y[:1], 'ko', ms=4, label='window start')

    fig = _figure((13, 8.5))
    axs = fig.subplots(2, 3)
    ax = axs[0, 0]
    strokes(ax, fwd, up)
    ax.set_xlabel('forward x_b [m]')
    ax.set_ylabel('up -z_b [m]')
    ax.set_title('side view, body frame (rel. shoulder)')
    ax = axs[0, 1]
    strokes(ax, out, fwd)
    ax.set_xlabel(f'outward |y_b| ({wing}) [m]')
    ax.set_ylabel('forward x_b [m]')
    ax.set_title('top view, body frame (rel. shoulder)')
    ax = axs[0, 2]
    strokes(ax, out, up)
    ax.set_xlabel(f'outward |y_b| ({wing}) [m]')
    ax.set_ylabel('up -z_b [m]')
    ax.set_title('front view, body frame (rel. shoulder)')

    # world frame: along-track axis from the body's mean horizontal velocity
    mb = _time_mask(log.t, (t0, t1))
    tb = log.t[mb]
    pb = log.position_ned[mb]
    v_mean = np.array([np.polyfit(tb, pb[:, i], 1)[0] for i in range(3)]) if len(tb) > 2 \
        else np.zeros(3)
    vh = v_mean[:2]
    along = vh / np.linalg.norm(vh) if np.linalg.norm(vh) > 1e-9 else np.array([1.0, 0.0])
    cross = np.array([-along[1], along[0]])
    tip_w = log.tip_world[m, side]
    p0 = np.array([np.interp(t0, log.t, log.position_ned[:, i]) for i in range(3)])
    rel_w = tip_w - p0
    ax = axs[1, 0]
    strokes(ax, rel_w[:, :2] @ along, -rel_w[:, 2])
    ax.set_xlabel('along-track distance [m]')
    ax.set_ylabel('altitude rel. body at start [m]')
    ax.set_title('tip path through still air (world, not to scale)')
    moving = rel_w - np.outer(t - t0, v_mean)
    ax = axs[1, 1]
    strokes(ax, moving[:, :2] @ along, -moving[:, 2])
    ax.set_xlabel('along-track deviation [m]')
    ax.set_ylabel('up [m]')
    ax.set_title('deviation from mean forward velocity: side')
    ax = axs[1, 2]
    strokes(ax, moving[:, :2] @ cross, -moving[:, 2])
    ax.set_xlabel('cross-track deviation (right +) [m]')
    ax.set_ylabel('up [m]')
    ax.set_title('deviation from mean forward velocity: front')
    for a in axs.flat:
        a.grid(alpha=0.3)
        if a is not axs[1, 0]:
            a.set_aspect('equal', adjustable='datalim')
    axs[0, 0].legend(fontsize=7, loc='best')
    speed = float(np.linalg.norm(v_mean))
    fhz = f'{f:.2f} Hz, ' if f == f else ''
    fig.suptitle(f'{title}: {wing} wing, {t0:.2f}-{t1:.2f} s ({fhz}mean speed '
                 f'{speed:.2f} m/s); shoulder: {shoulder_note} '
                 f'({", ".join(f"{v:.3f}" for v in shoulder_body)}) m FRD', fontsize=10)
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# flight path, ground track
# --------------------------------------------------------------------------------------


def _event_points(log: FlightLog):
    for t, text in log.events:
        if len(log.t) and log.t[0] <= t <= log.t[-1]:
            p = np.array([np.interp(t, log.t, log.position_ned[:, i]) for i in range(3)])
            yield t, text, p


def flight_path_3d(log: FlightLog, path, title: str = '3-D flight path') -> Path:
    """3-D path: north x, east y, altitude -z [m], with start, end and scenario events marked."""
    fig = _figure((9, 7.5))
    ax = fig.add_subplot(1, 1, 1, projection='3d')
    p = log.position_ned
    n, e, h = p[:, 0], p[:, 1], -p[:, 2]
    ax.plot(n, e, h, color='tab:blue', lw=1.2, label='path')
    ax.plot(n, e, np.full_like(h, h.min()), color='0.7', lw=0.8, label='ground shadow')
    ax.scatter([n[0]], [e[0]], [h[0]], color='g', s=30, label='start')
    ax.scatter([n[-1]], [e[-1]], [h[-1]], color='r', s=30, label='end')
    for _, text, q in _event_points(log):
        ax.scatter([q[0]], [q[1]], [-q[2]], color='k', marker='x', s=30)
        ax.text(q[0], q[1], -q[2], ' ' + text, fontsize=7)
    ax.set_xlabel('north x [m]')
    ax.set_ylabel('east y [m]')
    ax.set_zlabel('altitude -z [m]')
    spans = [float(np.ptp(v)) for v in (n, e, h)]
    big = max(max(spans), 1e-6)
    box = [max(v, 0.25 * big) for v in spans]
    ax.set_box_aspect(box)
    ax.zaxis.set_major_locator(MaxNLocator(4))
    if spans[2] > 0 and box[2] > spans[2] * 1.01:
        title += f'  (altitude scale x{box[2] / spans[2]:.1f})'
    ax.legend(fontsize=8, loc='upper left')
    _title(fig, log, title)
    return _save(fig, path)


def ground_track(log: FlightLog, path, title: str = 'Ground track and altitude') -> Path:
    """Left: ground track (east y horizontal, north x up, equal scale) [m]; right: altitude [m]
    and heading [deg] vs time. Start, end and scenario events marked."""
    fig = _figure((13, 5.5))
    ax, ax_h = fig.subplots(1, 2, width_ratios=(1, 1.4))
    p = log.position_ned
    ax.plot(p[:, 1], p[:, 0], color='tab:blue', lw=1.2)
    ax.plot(p[0, 1], p[0, 0], 'go', label='start')
    ax.plot(p[-1, 1], p[-1, 0], 'ro', label='end')
    for _, text, q in _event_points(log):
        ax.plot(q[1], q[0], 'kx')
        ax.annotate(text, (q[1], q[0]), xytext=(4, 4), textcoords='offset points', fontsize=7)
    ax.set_xlabel('east y [m]')
    ax.set_ylabel('north x [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_title('ground track (seen from above)')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax_h.plot(log.t, log.altitude, color='tab:brown', lw=1.0, label='altitude')
    ax_h.set_xlabel('time [s]')
    ax_h.set_ylabel('altitude -z [m]')
    ax_h.grid(alpha=0.3)
    ax_y = ax_h.twinx()
    ax_y.plot(log.t, log.yaw_unwrapped() * _DEG, color='tab:purple', lw=0.8, label='heading')
    ax_y.set_ylabel('heading (unwrapped yaw) [deg]')
    h1, l1 = ax_h.get_legend_handles_labels()
    h2, l2 = ax_y.get_legend_handles_labels()
    ax_h.legend(h1 + h2, l1 + l2, fontsize=8, loc='upper left')
    ax_h.set_title('altitude and heading')
    _events(ax_h, log.events, label=True)
    _title(fig, log, title)
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# Section IV: slow-dynamics fit and the Fig. 9 sweep
# --------------------------------------------------------------------------------------


def _as_fit(x):
    """A SecondOrderFit from a fit, its dict, or None for a missing/errored result."""
    if x is None:
        return None
    if isinstance(x, sd.SecondOrderFit):
        return x
    if isinstance(x, dict) and 'eigenvalues' in x:
        return sd.SecondOrderFit.from_dict(x)
    return None


def _eig_text(fit) -> str:
    if fit is None:
        return 'no fit'
    lam = fit.eigenvalues
    if fit.kind == 'underdamped':
        s = f'l = {lam[0].real:.3g} +- {abs(lam[0].imag):.3g}i 1/s'
    else:
        s = f'l = {lam[0].real:.3g}, {lam[1].real:.3g} 1/s'
    s += f', y_ss = {fit.y_ss:.4g}, R2 = {fit.r2:.4f}'
    if not fit.success:
        s += ' FAILED: ' + fit.reason[:60]
    return s


def slow_dynamics_fit(t, y, stats: sd.WingbeatStats, fits: dict, path, t0: float,
                      ylabel: str = 'signal', title: str = 'Slow dynamics (Fig. 8)',
                      scale: float = 1.0) -> Path:
    """The oscillatory signal, its per-wingbeat max/min/mean, and the fitted second-order curves.

    fits: {'max'|'min'|'mean': SecondOrderFit or its dict}. A failed fit is
    drawn dashed and its legend says why. scale multiplies y for display
    (e.g. 180/pi with ylabel in deg).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    fig = _figure((12, 6))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(t, y * scale, color='0.75', lw=0.6, label='signal')
    tt = np.linspace(t0, t[-1], 800)
    for key in ('max', 'min', 'mean'):
        c, mk = SET_STYLE[key]
        ts, ys = stats.series(key)
        ax.plot(ts, ys * scale, mk, color=c, ms=3.5, mfc='none', label=f'per-beat {key}')
        fit = _as_fit(fits.get(key))
        if fit is not None and np.isfinite(fit.sigma):
            ax.plot(tt, fit.predict(tt) * scale, color=c, lw=1.6,
                    ls='-' if fit.success else '--', label=f'fit {key}: {_eig_text(fit)}')
    ax.axvline(t0, color='k', ls=':', lw=1.0)
    ax.annotate('change (t0)', (t0, 1.0), xycoords=('data', 'axes fraction'),
                xytext=(3, -3), textcoords='offset points', va='top', fontsize=8)
    ax.set_xlabel('time [s]')
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='best')
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def sweep_eigenvalues(bias, results, path, signals=None,
                      bias_label: str = 'flapping/lead-lag phase bias [deg]',
                      bias_scale: float = _DEG,
                      title: str = 'Slow dynamics vs phase bias (Fig. 9)') -> Path:
    """Fig. 9: eigenvalues (real and imaginary parts) and steady-state values of the fits vs bias.

    bias (nb,): the swept values (rad by default; shown times `bias_scale`).
    results: {signal_key: [per-bias entry]} where an entry is
    {'max': fit, 'min': fit, 'mean': fit} (SecondOrderFit or dicts), or
    {'error': ...} / None for a sweep point that failed; or directly the list
    `run_sweep` returns, one {signal_key: {'max': ..., ...}} or {'error': ...} per bias.
    signals: [(key, label, unit, scale)] in column order; default every key
    with no unit. Failed fits are drawn as crosses at their (untrusted) values;
    failed sweep points as grey bands.
    """
    bias = np.asarray(bias, float) * bias_scale
    if isinstance(results, (list, tuple)):
        # run_sweep's list: one {signal: {set: fit}} (or {'error': ...}) per bias
        keys = []
        for r in results:
            if isinstance(r, dict) and 'error' not in r:
                keys += [k for k in r if isinstance(r[k], dict) and k not in keys]
        results = {k: [r if (r is None or 'error' in r) else r.get(k) for r in results]
                   for k in keys}
    if signals is None:
        signals = [(k, k, '', 1.0) for k in results]
    ncol = len(signals)
    fig = _figure((max(4.3 * ncol + 1, 7.5), 9.5))
    axs = np.atleast_2d(fig.subplots(3, ncol, sharex=True, squeeze=False))
    n_fail = {'fit': 0, 'point': 0}
    for j, (key, label, unit, scale) in enumerate(signals):
        entries = results.get(key, [])
        a_re, a_im, a_ss = axs[0, j], axs[1, j], axs[2, j]
        width = (np.ptp(bias) / max(len(bias) - 1, 1) * 0.4) if len(bias) > 1 else 0.5
        for b, ent in zip(bias, entries):
            if ent is None or (isinstance(ent, dict) and 'error' in ent):
                n_fail['point'] += 1
                for a in (a_re, a_im, a_ss):
                    a.axvspan(b - width, b + width, color='0.85', zorder=0)
                continue
            for setname in ('max', 'min', 'mean'):
                c, mk = SET_STYLE[setname]
                fit = _as_fit(ent.get(setname))
                if fit is None or not np.all(np.isfinite(fit.eigenvalues)):
                    n_fail['fit'] += 1
                    continue
                ok = fit.success
                if not ok:
                    n_fail['fit'] += 1
                style = dict(color=c, marker=mk if ok else 'x', ls='none', ms=5 if ok else 6,
                             mfc=c if ok else 'none', alpha=1.0 if ok else 0.6)
                lam = np.asarray(fit.eigenvalues)
                a_re.plot([b, b], lam.real, **style)
                a_im.plot([b], [abs(lam[0].imag)], **style)
                a_ss.plot([b], [fit.y_ss * scale], **style)
        a_re.set_title(label)
        a_re.set_ylabel('Re eigenvalue [1/s]')
        a_im.set_ylabel('|Im eigenvalue| [rad/s]')
        a_ss.set_ylabel(f'steady state [{unit}]' if unit else 'steady state')
        a_ss.set_xlabel(bias_label)
        for a in (a_re, a_im, a_ss):
            a.grid(alpha=0.3)
        a_re.axhline(0.0, color='k', lw=0.6)
    # one legend for the sets and the failure markers
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    handles = [Line2D([], [], color=SET_STYLE[k][0], marker=SET_STYLE[k][1], ls='none',
                      label=f'per-beat {k}') for k in ('max', 'min', 'mean')]
    handles.append(Line2D([], [], color='0.3', marker='x', ls='none',
                          label='fit failed (value not trusted)'))
    handles.append(Patch(color='0.85', label='sweep point failed'))
    fig.legend(handles=handles, fontsize=8, loc='outside lower center',
               ncol=len(handles) if ncol > 1 else 3)
    fig.suptitle(f'{title}\n{n_fail["fit"]} fits failed, {n_fail["point"]} sweep points '
                 'failed', fontsize=11)
    return _save(fig, path)
