"""The flight envelope: periodic orbits on a setpoint grid, each with its per-beat LQR.

For every grid point (airspeed V, climb rate h, heading rate r >= 0, right turns) this
finds the wingbeat map's periodic orbit with constant corrections c* (the setpoint
tracker's five channels: dDelta_0, d_asym, d_rho_ll, dDelta_32, d_rho_flap) whose beat
averages are the setpoint, with the right flap at the section phase at the section:

    z = F(z, c, c),  mean |v| = V,  altitude rate = h,  heading rate = r,  phase(z) = phi_s

(`CorrectionBeatMap`, the closed loop over one beat with the controller's own per-beat
law). Five inputs for three targets leave two free: the lateral channels are chosen of
least norm (a penalty eps * |c_lateral| beside the equations, Gauss-Newton), which makes
the solution unique and the table smooth. Each orbit then gets its LQR gain (`beat_lqr.lqr_gain`,
five inputs) and its body-feedback multipliers; a point is valid when the orbit is found
(residual < 2e-3), every |mu| < 1 and the corrections stay inside the controller's
limits. Along each (V, h), turn rates are reached by continuation from the straight
orbit; the straight orbits from the design trim by continuation over the (V, h) grid.

Run (writes config/envelope.npz, prints the table; progress on stderr):

    python -m cpg_bringup.gains.envelope [--workers 2] [--quick] [--figure FILE]
    python -m cpg_bringup.gains.envelope --describe --figure docs/figures/envelope.png

Left turns are not computed: the controller mirrors the right turns
(cpg_controller.envelope). `--check-mirror` flies one left orbit to confirm the symmetry.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import math
import pathlib
import sys
import time

import numpy as np
from cpg_controller.controller import BEAT_CHANNELS, BEAT_STATES, ControllerSettings, to_people
from cpg_controller.envelope import Envelope
from cpg_flight_sim.simulator import euler_from_state

from ..command_line import workspace_root
from ..orbits.loop_map import ALTITUDE_M
from ..orbits.newton import fd_jacobian
from .beat_lqr import CorrectionBeatMap, flap_phase, lqr_gain

# The table is data of the workspace's config/ (committed), written there.
DEFAULT_OUT = workspace_root() / 'config' / 'envelope.npz'

# The design settings over config/flight_controller.yaml: the main flight's per-beat
# settings (its CPG ramp, Delta_0 the mean Delta_32 of its Eq. 19 orbit), per-tick laws
# off: what the controller flies once the handover is done.
DESIGN = dict(synchronized_ramp_s=0.01, delta0_deg=-147.334556, beat_input_limit_deg=20.0,
              beat_rate_limit_deg=0.0, k_theta=0.0, k_q=0.0, k_r=0.0, k_phi=0.0, k_phi_i=0.0,
              k_p=0.0, k_asym_phi=0.0, k_asym_p=0.0, asym_delta_deg=0.0, yaw_damping=False,
              roll_hold=False, k_f_climb=0.0, hold_frequency=False, mode='flapping')
SECTION_PHASE = 0.0            # the right flap's phase at the section [rad]
LATERAL = (1, 2, 3)            # channels chosen of least norm
PENALTY = 1e-3
TOLERANCE = 2e-3               # orbit residual accepted (Newton stalls at 1e-4 - 5e-4 here)

# Beyond the aim (4.5-7 m/s, -1 to +1.5 m/s, +-110 deg/s) where it is cheap: the climb
# to 2.5 m/s holds the Eq. 19 flight's own climb (2.1-2.4 m/s at 5.5-5.7 m/s), which the
# handover starts from; 130 deg/s and -1.5 m/s probe the edges.
GRID = dict(airspeed=(4.5, 5.0, 5.5, 6.0, 6.5, 7.0),
            climb=(-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5),
            turn_deg=(0.0, 30.0, 60.0, 90.0, 110.0, 130.0))
QUICK = dict(airspeed=(5.3, 6.0), climb=(0.0, 0.6), turn_deg=(0.0, 90.0))


def _file_settings() -> ControllerSettings:
    from ..loop_config import controller_settings
    return controller_settings()


def start_settings() -> ControllerSettings:
    """The main flight's flapping settings before its handover (the file's per-tick laws)."""
    return _file_settings().replace(synchronized_ramp_s=0.01, k_theta=-2.0)


def design_settings() -> ControllerSettings:
    return ControllerSettings.from_mapping(DESIGN, base=_file_settings())


class EnvelopeMap(CorrectionBeatMap):
    """CorrectionBeatMap that also measures the beat's averages: mean |v| over its control
    ticks, altitude rate, heading rate (NED, right turn positive)."""

    def __call__(self, z, c_prev, c) -> np.ndarray:
        try:
            return self._beat(z, c_prev, c)
        except (FloatingPointError, ValueError):   # a Newton trial far off: no beat
            self.averages = np.full(3, np.nan)
            return np.full(self.size, np.nan)

    def _beat(self, z, c_prev, c) -> np.ndarray:
        P = self.map
        loop = P.loop
        self.load_section(z, c_prev, c)
        speed = 0.0
        for _ in range(P.ticks):
            speed += float(np.linalg.norm(loop.sim.state[3:6]))
            loop.step_tick()
            if loop.event is not None:
                self.averages = np.full(3, np.nan)
                return np.full(P.size, np.nan)
        x = loop.sim.state
        T = P.ticks * loop.options.control_period_s
        psi = float(euler_from_state(x)[2])
        self.averages = np.array([speed / P.ticks, -(x[2] + ALTITUDE_M) / T, psi / T])
        return P._read()

    @staticmethod
    def _flap(loop) -> float:
        x = loop.cpg.state[loop.cpg.joint_names.index('right_flap')]
        return math.atan2(x[1], x[0])


def _orbit_samples(F: EnvelopeMap, z, c, ticks_each_side: int = 1):
    """y*(phase) around the section (see EnvelopeMap.samples), phases relative to it."""
    P = F.map
    loop = P.loop
    F.load_section(z, c, c)
    ys, phases = [], []
    unwrapped, at_section = 0.0, None
    for k in range(P.ticks + ticks_each_side):
        if k == P.ticks:
            at_section = unwrapped
        record = k >= P.ticks - ticks_each_side
        before = EnvelopeMap._flap(loop)
        loop.trace_every = 1 if record else 0
        loop.step_tick()
        after = EnvelopeMap._flap(loop)
        step = (after - before) % (2 * math.pi)
        if record:
            tr = loop.last_trace
            n = tr.shape[0] - 1
            for i in range(n):
                e = euler_from_state(tr[i])
                ys.append(np.concatenate([tr[i, 3:6], e[:2], tr[i, 10:13]]))
                phases.append(unwrapped + step * i / n)
        unwrapped += step
    loop.trace_every = 0
    ys.append(P._read()[:BEAT_STATES])
    phases.append(unwrapped)
    return np.asarray(ys), np.asarray(phases) - at_section


@dataclasses.dataclass
class Point:
    target: np.ndarray        # V, h, r_ned
    x: np.ndarray | None      # (z, c)
    residual: float
    gain: np.ndarray | None = None
    mu: float = math.inf
    y_ref: np.ndarray | None = None
    phases: np.ndarray | None = None
    valid: bool = False
    reason: str = ''
    Aa: np.ndarray | None = None      # the section model (linear_section_model)
    Ba: np.ndarray | None = None


def solve_orbit(F: EnvelopeMap, x0: np.ndarray, target, iters: int = 15,
                tol: float = 1e-6) -> tuple[np.ndarray, float]:
    """Gauss-Newton on (z, c): the orbit with the beat averages `target` (V, h, r_ned) and
    the section at SECTION_PHASE, lateral corrections of least norm (module doc). Returns
    (x, largest |residual| of the equations)."""
    n = F.size
    target = np.asarray(target, float)
    eps = np.concatenate([F.map.default_eps(), np.full(BEAT_CHANNELS, 1e-5)])
    pen = np.zeros((len(LATERAL), n + BEAT_CHANNELS))
    for row, ch in enumerate(LATERAL):
        pen[row, n + ch] = PENALTY

    def resid(x):
        z, c = x[:n], x[n:]
        z1 = F(z, c, c)
        if not np.all(np.isfinite(z1)):
            return np.full(n + 4, np.nan)
        ph = (flap_phase(z) - SECTION_PHASE + math.pi) % (2 * math.pi) - math.pi
        return np.concatenate([z1 - z, F.averages - target, [ph]])

    def merit(f, x):
        return float(f @ f + (pen @ x) @ (pen @ x))

    x = np.asarray(x0, float).copy()
    f = resid(x)
    mu = 1e-6
    for _ in range(iters):
        if not np.all(np.isfinite(f)):
            return x, math.inf
        if np.max(np.abs(f)) < tol:
            break
        J = fd_jacobian(resid, x, f, eps)
        # Levenberg-Marquardt: the damping mu grows until the step lowers the merit.
        m0 = merit(f, x)
        for _ in range(10):
            A = np.vstack([J, pen, math.sqrt(mu) * np.eye(x.size)])
            b = -np.concatenate([f, pen @ x, np.zeros(x.size)])
            d = np.linalg.lstsq(A, b, rcond=1e-12)[0]
            xt = x + d
            ft = resid(xt)
            if np.all(np.isfinite(ft)) and merit(ft, xt) < m0:
                mu = max(mu / 4.0, 1e-10)
                break
            mu *= 8.0
        else:
            break
        x, f = xt, ft
        if np.max(np.abs(d)) < 1e-10:
            break
    return x, float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else math.inf


def linear_section_model(F: EnvelopeMap, z, c):
    """The beat map's linearization on the phase section: (A_a, B_a) of the augmented
    state (dz, c_{n-1} - c*).

    F runs a fixed time; the controller's section is at a fixed flap phase instead, and
    it subtracts the orbit's own state at the phase it measures (y*(phase)). So the model
    is F's linearization with the phase direction projected out: with v the orbit's
    tangent (A's eigenvector of multiplier 1, scaled to one radian of flap phase) and e
    the gradient of the flap phase, a deviation dz is slid along the orbit to the
    section, Pi dz = dz - v (e . dz). On (Pi A, Pi B_prev, Pi B) the phase's multiplier
    is 0 instead of 1."""
    from ..orbits.floquet import monodromy
    n, m = z.size, c.size
    A = monodromy(lambda x: F(x, c, c), z, F.map.default_eps())
    w, V = np.linalg.eig(A)
    v = np.real(V[:, int(np.argmin(np.abs(w - 1.0)))])
    e = np.zeros(n)
    rho2 = z[BEAT_STATES] ** 2 + z[BEAT_STATES + 1] ** 2
    e[BEAT_STATES] = -z[BEAT_STATES + 1] / rho2
    e[BEAT_STATES + 1] = z[BEAT_STATES] / rho2
    v = v / (e @ v)
    Pi = np.eye(n) - np.outer(v, e)
    b_prev, b_now = F.input_jacobians(z, c)
    Aa = np.block([[Pi @ A, Pi @ b_prev], [np.zeros((m, n + m))]])
    Ba = np.vstack([Pi @ b_now, np.eye(m)])
    return Aa, Ba


Q_BODY = (1, 1, 1, 10, 10, .1, .1, .1)


def symmetric_mask() -> np.ndarray:
    """(5, 13) ones where a straight orbit's gain may be non-zero: left-right symmetry
    decouples the longitudinal channels (dDelta_0, d_rho_flap) and states from the
    lateral ones, so that the mirrored gain of r = -0 equals the gain of r = +0."""
    lat_cols = set(LATERAL_STATE_INDEX) | {BEAT_STATES + ch for ch in LATERAL}
    mask = np.ones((BEAT_CHANNELS, BEAT_STATES + BEAT_CHANNELS))
    for ch in range(BEAT_CHANNELS):
        for col in range(BEAT_STATES + BEAT_CHANNELS):
            if (ch in LATERAL) != (col in lat_cols):
                mask[ch, col] = 0.0
    return mask


LATERAL_STATE_INDEX = (1, 3, 5, 7)


def output_feedback_lqr(Aa, Ba, n: int, K0: np.ndarray | None = None, r: float = 10.0,
                        q_body=Q_BODY, q_cpg: float = 1e-3, q_input: float = 1.0,
                        mask: np.ndarray | None = None):
    """The per-beat gain on what the controller measures: K_body (m x (8 + m)) on the body
    state and the last corrections, minimizing the LQ cost sum x'Qx + u'Ru from unit
    initial deviations (trace of the cost matrix) over static output feedback.

    Truncating the full-state LQR to the body's columns does not stabilize this map (at
    level flight the truncated loop has |mu| 1.3-1.7), so K_body is optimized directly:
    the spectral radius first where the start is not stabilizing (a soft maximum, BFGS),
    then the LQ cost with its exact gradient, 2 [(R + B'XB) K - B'XA] L restricted to the
    measured columns (X, L: the closed loop's cost and state Lyapunov solutions).
    mask: (m, 8 + m) zeros for entries held at 0 (symmetric_mask for straight orbits).
    Returns (K_body, largest |mu| of the closed loop)."""
    import scipy.linalg
    import scipy.optimize
    N, m = Aa.shape[0], Ba.shape[1]
    cols = list(range(BEAT_STATES)) + list(range(n, n + m))
    Q = np.diag(np.concatenate([np.asarray(q_body, float), np.full(n - BEAT_STATES, q_cpg),
                                np.full(m, q_input)]))
    R = np.eye(m) * r

    def emb(kb):
        K = np.zeros((m, N))
        K[:, cols] = kb.reshape(m, len(cols))
        return K

    def radius(kb):
        return float(np.max(np.abs(np.linalg.eigvals(Aa - Ba @ emb(kb)))))

    if K0 is None:
        X = scipy.linalg.solve_discrete_are(Aa / 1.02, Ba / 1.02, Q, R)
        K = np.linalg.solve(R + Ba.T @ X @ Ba / 1.02 ** 2, Ba.T @ X @ Aa / 1.02 ** 2)
        kb = K[:, cols].ravel()
    else:
        kb = np.asarray(K0, float).ravel()
    keep = np.ones(kb.size) if mask is None else np.asarray(mask, float).ravel()
    kb = kb * keep
    if radius(kb) >= 0.95:
        for beta in (10.0, 40.0):
            def soft(k, beta=beta):
                ev = np.abs(np.linalg.eigvals(Aa - Ba @ emb(k * keep)))
                return float(np.log(np.sum(np.exp(beta * (ev - 1.0)))) / beta)
            kb = keep * scipy.optimize.minimize(soft, kb, method='BFGS',
                                                options=dict(maxiter=200)).x
            if radius(kb) < 0.9:
                break
    if radius(kb) >= 1.0:
        return kb.reshape(m, len(cols)), radius(kb)
    eye = np.eye(N)

    def cost(k):
        K = emb(k)
        Acl = Aa - Ba @ K
        if np.max(np.abs(np.linalg.eigvals(Acl))) >= 0.999:
            return 1e12, np.zeros_like(k)
        X = scipy.linalg.solve_discrete_lyapunov(Acl.T, Q + K.T @ R @ K)
        L = scipy.linalg.solve_discrete_lyapunov(Acl, eye)
        G = 2.0 * ((R + Ba.T @ X @ Ba) @ K - Ba.T @ X @ Aa) @ L
        return float(np.trace(X)), G[:, cols].ravel() * keep

    best = scipy.optimize.minimize(cost, kb, jac=True, method='BFGS',
                                   options=dict(maxiter=300, gtol=1e-6))
    kb = best.x if best.fun < cost(kb)[0] else kb
    return kb.reshape(m, len(cols)), radius(kb)


def ramp_feedforward(Aa, Ba, K, n: int, D, beat_s: float, q_body=Q_BODY, q_cpg: float = 1e-3,
                     q_input: float = 1.0) -> np.ndarray:
    """The corrections that fly a steady sweep of the setpoint through the orbit family
    (model-based feedforward): (5 x 3) per unit rate [rad per (m/s/s, m/s/s, rad/s/s)].

    A reference moving by ds per beat shifts the orbit the per-beat loop regulates to by
    D ds each beat (D = d(z*, c*)/ds, its augmented state's derivative along the table).
    In deviation coordinates xi_{n+1} = (Aa - Ba K) xi_n + Ba u_ff - D ds, so a steady
    sweep leaves the lag xi = (I - A_cl)^-1 (Ba u_ff - D ds): without u_ff it is the lag
    the loop treats as an error (and the longitudinal loop departs on fast sweeps). u_ff
    minimizes that lag in the design's state weights (least squares, five inputs for the
    augmented state). K: (5, 8 + 5) on the body and the last corrections; D: (N, 3)."""
    N, m = Aa.shape[0], Ba.shape[1]
    cols = list(range(BEAT_STATES)) + list(range(n, n + m))
    Kf = np.zeros((m, N))
    Kf[:, cols] = K
    S = np.linalg.inv(np.eye(N) - (Aa - Ba @ Kf))
    w = np.sqrt(np.concatenate([np.asarray(q_body, float), np.full(n - BEAT_STATES, q_cpg),
                                np.full(m, q_input)]))
    M = np.linalg.lstsq(w[:, None] * (S @ Ba), w[:, None] * (S @ D), rcond=None)[0]
    return M * beat_s


def feedforward_table(points: dict, axes, valid: np.ndarray, beat_s: float) -> np.ndarray:
    """ramp_feedforward at every valid point, D by differences of the orbits (z*, c*) to
    the valid neighbours along each axis (central where both are valid). Zero where a
    point has no valid neighbour along an axis."""
    shape = valid.shape
    ff = np.zeros(shape + (BEAT_CHANNELS, 3))
    for idx in zip(*np.nonzero(valid)):
        p = points[idx]
        if p.Aa is None:
            continue
        n = p.x.size - BEAT_CHANNELS
        D = np.zeros((p.x.size, 3))
        for d in range(3):
            lo, hi = list(idx), list(idx)
            lo[d] -= 1
            hi[d] += 1
            lo_ok = lo[d] >= 0 and valid[tuple(lo)]
            hi_ok = hi[d] < shape[d] and valid[tuple(hi)]
            a = lo if lo_ok else list(idx)
            b = hi if hi_ok else list(idx)
            if a == b:
                continue
            xa, xb = points[tuple(a)].x, points[tuple(b)].x
            D[:, d] = (xb - xa) / (axes[d][b[d]] - axes[d][a[d]])
        ff[idx] = ramp_feedforward(p.Aa, p.Ba, p.gain, n, D, beat_s)
        if idx[2] == 0:
            # Straight: by the left-right symmetry the longitudinal corrections are even
            # in the turn rate and the lateral ones odd (one-sided differences from r = 0
            # would leave a step of the longitudinal feedforward where the turn reverses).
            ff[idx][np.ix_([0, 4], [2])] = 0.0
            ff[idx][np.ix_(list(LATERAL), [0, 1])] = 0.0
    return ff


def finish(F: EnvelopeMap, p: Point, settings: ControllerSettings, K0=None,
           fixed=None) -> Point:
    """The point's gain, multipliers, y*(phase) and validity. fixed: a gain (5, 13) to
    keep instead of optimizing one (the table's own, when only its feedforward is
    computed again)."""
    n = F.size
    if p.x is None or not p.residual < TOLERANCE:
        p.reason = f'no orbit (residual {p.residual:.1e})'
        return p
    if abs(p.target[2]) < 1e-12:
        # Straight: symmetric by construction (the solver leaves ~0.1 deg of the lateral
        # corrections where the penalty has not fully converged); the mirror of r = -0
        # must equal r = +0.
        p.x = p.x.copy()
        p.x[n + np.array(LATERAL)] = 0.0
        p.x[list(LATERAL_STATE_INDEX)] = 0.0
    z, c = p.x[:n], p.x[n:]
    limits = np.array([settings.beat_input_limit * 4, math.pi, settings.lead_lag_diff_limit,
                       math.pi, math.radians(30.0)])
    if np.any(np.abs(c) > limits):
        p.reason = f'corrections beyond the limits: c* = {np.round(np.degrees(c), 1)} deg'
        return p
    Aa, Ba = linear_section_model(F, z, c)
    straight = abs(p.target[2]) < 1e-12
    if fixed is not None:
        k = np.asarray(fixed, float)
        Kf = np.zeros((BEAT_CHANNELS, Aa.shape[0]))
        Kf[:, list(range(BEAT_STATES)) + list(range(z.size, z.size + BEAT_CHANNELS))] = k
        mu = float(np.max(np.abs(np.linalg.eigvals(Aa - Ba @ Kf))))
    else:
        k, mu = output_feedback_lqr(Aa, Ba, z.size, K0=K0,
                                    mask=symmetric_mask() if straight else None)
    p.gain, p.mu = k, mu
    p.Aa, p.Ba = Aa, Ba
    p.y_ref, p.phases = _orbit_samples(F, z, c)
    if mu >= 1.0:
        p.reason = f'no stabilizing gain (|mu| {mu:.3f})'
        return p
    p.valid = True
    return p


# The CPG -> simulator path the orbits are computed on: the one the main flight and the
# commanded flights fly (docs/architecture.md); the two paths differ at first order in the
# CPG step, by tenths of a m/s in the orbits.
COMMAND_PATH = 'trajectory'


def _turn_line(args):
    """Continuation in turn rate at one (V, h) from its straight orbit (a worker's job)."""
    from ..closed_loop import command_path
    with command_path(COMMAND_PATH):
        return _turn_line_on_path(args)


def _turn_line_on_path(args):
    x0, v, h, turns, log_prefix = args[:5]
    fixed = args[5] if len(args) > 5 else [None] * len(turns)
    settings = design_settings()
    F = EnvelopeMap(settings)
    out = []
    x = np.asarray(x0, float)
    r_prev = 0.0
    for r in turns:
        # Substeps of at most 15 deg/s: Newton from the last orbit.
        res, q_done, step = 0.0, r_prev, math.radians(15.0)
        while q_done < r - 1e-12 and step > math.radians(2.0):
            q = min(r, q_done + step)
            xt, res = solve_orbit(F, x, (v, h, q))
            if res < TOLERANCE:
                x, q_done = xt, q
            else:
                step *= 0.5          # smaller steps from the last orbit found
        r_prev = r
        p = finish(F, Point(np.array([v, h, r]), x.copy() if res < TOLERANCE else None, res),
                   settings, K0=out[-1].gain if out and out[-1].valid else None,
                   fixed=fixed[len(out)])
        out.append(p)
        print(f'{log_prefix} V {v:.2f} h {h:+.2f} r {math.degrees(r):5.1f}: '
              + ('ok' if p.valid else p.reason) + (f' |mu| {p.mu:.3f}' if p.gain is not None
                                                   else ''), file=sys.stderr, flush=True)
        if not res < TOLERANCE:
            out += [Point(np.array([v, h, rr]), None, math.inf, reason='beyond a lost orbit')
                    for rr in turns[len(out):]]
            break
    return out


def straight_orbits(grid: dict, log) -> dict:
    """The straight orbits over the (V, h) grid, by continuation from the design trim
    (nearest solved neighbour first). Returns {(i, j): x}."""
    from .beat_lqr import design as straight_design
    settings = design_settings()
    F = EnvelopeMap(settings)
    # The start orbit: the main flight's Eq. 19 flapping (the file's per-tick laws, its
    # CPG ramp and k_theta); its constant-offset orbit at the design's Delta_0.
    d = straight_design(start_settings(), delta0=settings.delta0, log=lambda *a: None)
    x_trim = np.concatenate([d.z_star, np.zeros(BEAT_CHANNELS)])
    F(d.z_star, x_trim[F.size:], x_trim[F.size:])
    trim = F.averages
    log(f'design trim: V {trim[0]:.3f} m/s, climb {trim[1]:+.3f} m/s')
    V, H = grid['airspeed'], grid['climb']
    todo = sorted(((i, j) for i in range(len(V)) for j in range(len(H))),
                  key=lambda ij: ((V[ij[0]] - trim[0]) ** 2 + (H[ij[1]] - trim[1]) ** 2))
    solved = {}
    for i, j in todo:
        if solved:
            (i0, j0) = min(solved, key=lambda k: (V[k[0]] - V[i]) ** 2 + (H[k[1]] - H[j]) ** 2)
            x0, start = solved[(i0, j0)], np.array([V[i0], H[j0]])
        else:
            x0, start = x_trim, trim[:2]
        goal = np.array([V[i], H[j]])
        n_sub = max(1, int(math.ceil(np.max(np.abs(goal - start) / [0.25, 0.25]))))
        x, res = x0, 0.0
        for w in np.linspace(0.0, 1.0, n_sub + 1)[1:]:
            q = start + w * (goal - start)
            x, res = solve_orbit(F, x, (q[0], q[1], 0.0))
            if not res < TOLERANCE:
                break
        log(f'straight V {V[i]:.2f} h {H[j]:+.2f}: '
            + (f'c* {np.round(np.degrees(x[F.size:]), 2)} deg' if res < TOLERANCE
               else f'lost (residual {res:.1e})'))
        if res < TOLERANCE:
            solved[(i, j)] = x
    return solved


def compute(grid: dict, workers: int = 2, log=print, models=None,
            gains: Envelope | None = None) -> Envelope:
    """The envelope over `grid`. models: also write every orbit and its section model
    there (.npz). gains: a table over the same grid whose gains are kept (its valid
    points' K; no optimization): the orbits, their models and the feedforward only."""
    from ..closed_loop import command_path
    t0 = time.time()
    V = np.asarray(grid['airspeed'], float)
    H = np.asarray(grid['climb'], float)
    R = np.radians(np.asarray(grid['turn_deg'], float))
    with command_path(COMMAND_PATH):
        straight = straight_orbits(grid, log)
    log(f'{len(straight)} of {V.size * H.size} straight orbits ({time.time() - t0:.0f} s)')
    def kept(i, j):
        if gains is None:
            return [None] * R.size
        return [gains.gain[i, j, m] if gains.valid[i, j, m] else None for m in range(R.size)]
    jobs = [(straight[(i, j)], V[i], H[j], R, f'[{k + 1}/{len(straight)}]', kept(i, j))
            for k, (i, j) in enumerate(sorted(straight))]
    points = {}
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
        for (i, j), line in zip(sorted(straight), pool.map(_turn_line, jobs)):
            for k, p in enumerate(line):
                points[(i, j, k)] = p
    shape = (V.size, H.size, R.size)
    valid = np.zeros(shape, bool)
    c_ref = np.zeros(shape + (BEAT_CHANNELS,))
    gain = np.zeros(shape + (BEAT_CHANNELS, BEAT_STATES + BEAT_CHANNELS))
    mu = np.full(shape, np.inf)
    phases = None
    y_ref = None
    reasons = {}
    for idx, p in points.items():
        if p.y_ref is not None and phases is None:
            phases = p.phases
            y_ref = np.zeros(shape + p.y_ref.shape)
    for idx, p in points.items():
        reasons[str(idx)] = p.reason
        if p.gain is not None:
            mu[idx] = p.mu
        if p.valid:
            valid[idx] = True
            n = p.x.size - BEAT_CHANNELS
            c_ref[idx] = p.x[n:]
            gain[idx] = p.gain
            # Every orbit's samples on the first one's phase grid.
            y_ref[idx] = np.stack([np.interp(phases, p.phases, p.y_ref[:, s])
                                   for s in range(BEAT_STATES)], axis=1)
    if phases is None:
        raise RuntimeError('no orbit of the envelope was found')
    feedforward = feedforward_table(points, (V, H, R), valid,
                                    1.0 / design_settings().frequency_hz)
    people = to_people(design_settings())
    design = {k: people[k] for k in people if not isinstance(people[k], tuple)}
    meta = dict(grid={k: list(v) for k, v in grid.items()}, reasons=reasons,
                seconds=round(time.time() - t0, 1), command_path=COMMAND_PATH,
                command='python -m cpg_bringup.gains.envelope')
    log(f'envelope: {int(valid.sum())} of {valid.size} points valid '
        f'({time.time() - t0:.0f} s)')
    if models is not None:
        np.savez_compressed(models, **{f'{k}_{i}_{j}_{m}': v for (i, j, m), p in points.items()
                                       if p.valid for k, v in (('x', p.x), ('Aa', p.Aa),
                                                               ('Ba', p.Ba), ('K', p.gain))})
    return Envelope(V, H, R, valid, c_ref, y_ref, gain, mu, phases, SECTION_PHASE, design,
                    meta, feedforward=feedforward)


def add_feedforward(path, workers: int = 2, log=print, models=None) -> Envelope:
    """The sweep feedforward of the table in `path`, written into it: its orbits found
    again on its own grid (the same continuation), their section models with the table's
    gains, `feedforward_table`. The references and gains stay as they are."""
    t0 = time.time()
    env = Envelope.load(path)
    V, H, R = env.axes
    grid = dict(airspeed=tuple(V), climb=tuple(H), turn_deg=tuple(np.degrees(R)))
    again = compute(grid, workers=workers, log=log, models=models, gains=env)
    lost = env.valid & ~again.valid
    if np.any(lost):
        log(f'{int(lost.sum())} orbits of the table not found again: their feedforward is 0')
    env.feedforward = np.where(env.valid[..., None, None], again.feedforward, 0.0)
    env.meta['feedforward'] = dict(seconds=round(time.time() - t0, 1),
                                   command='python -m cpg_bringup.gains.envelope '
                                           '--feedforward')
    env.save(path)
    log(f'wrote the feedforward into {path} ({time.time() - t0:.0f} s)')
    return env


def table(env: Envelope) -> str:
    """Markdown: per climb-rate band, per airspeed band, the largest |turn rate| held (every
    cell up to it has its eight orbits valid), and the orbits' multipliers."""
    V, H, R = env.axes
    head = ' | '.join(f'{V[i]:g}-{V[i + 1]:g} m/s' for i in range(V.size - 1))
    lines = [f'| climb rate [m/s] | {head} | orbits valid | largest \\|mu\\| |',
             '| --- |' + ' --- |' * (V.size - 1) + ' --- | --- |']
    for j in range(H.size - 1):
        cells = []
        for i in range(V.size - 1):
            k = 0
            while k < R.size - 1 and env.cells[i, j, k]:
                k += 1
            cells.append(f'+-{math.degrees(R[k]):.0f}' if k else '-')
        valid = env.valid[:, j:j + 2, :]
        mu = env.mu[:, j:j + 2, :][valid]
        lines.append(f'| {H[j]:+.1f} to {H[j + 1]:+.1f} | ' + ' | '.join(cells)
                     + f' | {int(valid.sum())} of {valid.size} | '
                     f'{mu.max() if mu.size else float("nan"):.3f} |')
    b = env.box()
    missing = [f'{V[i]:g} m/s, {H[j]:+g} m/s, {math.degrees(R[k]):.0f} deg/s'
               for i in range(V.size) for j in range(H.size) for k in range(R.size)
               if not env.valid[i, j, k]]
    lines.append('')
    lines.append('Cells: the largest |turn rate| [deg/s] up to which the cell is held (both '
                 'directions).')
    lines.append(f'Held in every combination (`Envelope.box`): airspeed '
                 f'{b["airspeed_m_s"][0]:g}-{b["airspeed_m_s"][1]:g} m/s, climb rate '
                 f'{b["climb_rate_m_s"][0]:+g} to {b["climb_rate_m_s"][1]:+g} m/s, turn rate '
                 f'+-{math.degrees(b["turn_rate_rad_s"][1]):.0f} deg/s. '
                 f'{int(env.valid.sum())} of {env.valid.size} grid orbits valid'
                 + (f'; no orbit found (the straight orbit\'s Newton stalls, and so its '
                    f'turns) at {len(missing)} points: ' + '; '.join(missing[:6])
                    + (' ...' if len(missing) > 6 else '') if missing else '')
                 + f'. Computed in {env.meta.get("seconds", float("nan")):.0f} s on 2 '
                 f'workers, on the {env.meta.get("command_path", "joint_state")} command '
                 'path.')
    return '\n'.join(lines)


def plot(env: Envelope, path) -> None:
    """Per climb rate, the grid over airspeed x turn rate (both turn directions, mirrored):
    each orbit coloured by its largest body-feedback |mu|, crosses where none."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    V, H, R = env.axes
    n = H.size
    cols = 3
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.2 * rows), sharex=True, sharey=True)
    axes = np.atleast_1d(axes).ravel()
    r_all = np.concatenate([-R[::-1], R[1:]])
    sc = None
    for j, h in enumerate(H):
        ax = axes[j]
        for side in (-1, 1):
            for k, r in enumerate(R):
                if side < 0 and k == 0:
                    continue
                for i, v in enumerate(V):
                    x = side * math.degrees(r)
                    if env.valid[i, j, k]:
                        sc = ax.scatter(x, v, c=[env.mu[i, j, k]], vmin=0.6, vmax=1.0,
                                        cmap='viridis', s=60)
                    else:
                        ax.scatter(x, v, marker='x', color='crimson', s=50)
        ax.set_title(f'climb {h:+.1f} m/s', fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[n:]:
        ax.axis('off')
    for ax in axes[-cols:]:
        ax.set_xlabel('turn rate, ENU [deg/s] (+ left)')
    for ax in axes[::cols]:
        ax.set_ylabel('airspeed [m/s]')
    if sc is not None:
        fig.colorbar(sc, ax=axes.tolist(), label='largest |mu| (per-beat loop)', shrink=0.6)
    fig.suptitle('Flight envelope: periodic orbits and their per-beat loops '
                 '(x: no orbit or no stabilizing gain)')
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    del r_all


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=str(DEFAULT_OUT), help='the envelope file (.npz)')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--quick', action='store_true', help='a 2 x 2 x 2 grid (a check)')
    ap.add_argument('--describe', action='store_true',
                    help='no computation: print the table of the file --out and, with '
                         '--figure, draw it')
    ap.add_argument('--figure', default=None, help='draw the envelope (PNG)')
    ap.add_argument('--models', default=None,
                    help='also write every orbit and its section model here (.npz)')
    ap.add_argument('--feedforward', action='store_true',
                    help='keep the table of --out (orbits\' references, gains) and compute '
                         'its sweep feedforward only (the orbits again, no gain design)')
    a = ap.parse_args(argv)
    if a.describe:
        env = Envelope.load(a.out)
        print(table(env))
        if a.figure:
            plot(env, a.figure)
            print(f'wrote {a.figure}', file=sys.stderr)
        return
    grid = QUICK if a.quick else GRID

    def log(msg):
        print(msg, file=sys.stderr, flush=True)
    if a.feedforward:
        add_feedforward(a.out, workers=a.workers, log=log, models=a.models)
        return
    env = compute(grid, workers=a.workers, log=log, models=a.models)
    env.save(a.out)
    log(f'wrote {a.out}')
    if a.figure:
        plot(env, a.figure)
    print(table(env))


if __name__ == '__main__':
    main()
