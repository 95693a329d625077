"""The coupled Hopf-oscillator network of Dorothy and Chung, Eq. (2), integrated: `CpgNetwork`.

    x_i' = f(x_i; rho_i, sigma) - k sum_{j in N_i} (x_i - (rho_i / rho_j) R(Delta_ij) x_j)

x_i = (u_i - a_i, v_i) [rad] (Eq. 1, `hopf.py`), R the 2-D rotation, N_i the joints i
hears (`graph.py`). On the synchronized limit cycle |x_i| = rho_i sqrt(sigma) and
theta_i - theta_j = Delta_ij.

Time and ordering (docs/architecture.md): `outputs()` at time t uses the parameters
applied at t (the last `set_parameters` before it); `step(h)` integrates [t, t + h]
with those parameters, by classical fixed-step RK4. With split-cycle frequency
switching (Eq. 3, delta > 0) each step locates the switching times (v_i = 0) inside
it by Newton's method and integrates the smooth pieces separately, so that the
discontinuous right-hand side costs no accuracy.

Continuity of the commands when parameters change (`set_parameters`): the state x is
always kept. A bias change a -> a' of joint i puts the jump a - a' into an output
offset b_i that decays as b' = -lambda b (included in the velocity): the command
u_i = a_i + b_i + x_i1 (through the pattern) is continuous and reaches the new centre
at the convergence rate, as Eq. (1)'s u would, but the oscillator itself is not
touched. Shifting x_i1 instead (u continuous through x) would turn every bias change
into a phase kick of that oscillator alone: a synchronization error of the size of
the change (23 deg at the glide's bias steps), and, while gliding at the rest radius
(small, such as 1e-9 rho), a phase set by the bias history instead of by omega, so that flapping
would come back at an unpredictable phase (docs/cpg_network.md). Changes of rho,
omega, sigma, k, lambda, delta and the offsets leave x (so the commands) continuous;
they change only the right-hand side.

Phase offsets and amplitudes, two ways (`CpgParameters.synchronized_ramp_s`,
docs/cpg_network.md):

* synchronized_ramp_s = 0, the paper's Eq. (2): a new Delta_ij or rho_i takes effect at
  once in the right-hand side and the coupling pulls the oscillators to it. While they
  move, the network lags them: the synchronization residual the paper reports (<= 0.2
  deg), and tens of degrees when a law such as Eq. (19) moves Delta_32 within each beat.
* synchronized_ramp_s = T > 0 (beyond the paper): the offsets and amplitudes in force
  move linearly from where they are to the commanded ones over T, and each oscillator
  turns and scales with its own, x_i' = (Eq. 2 at the values in force) + phi_i' J x_i
  + (rho_i'/rho_i) x_i (phi_i: its phase potential). The synchronized cycle of the
  moving pattern is then an exact solution: the oscillators stay synchronized to the
  values in force however fast these move, and the coupling only has to reject
  disturbances. The potentials are taken with zero mean, which is
  where the coupled network of a balanced, bidirectional graph settles (its mean phase
  does not feel the offsets), so the joints end where Eq. (2) would take them, without
  the transient. `sync_errors` are those to the offsets in force; the commanded ones are
  reached T after each command (a first-order hold when T is the command period).

Numpy only (no rclpy).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from . import _kernels as K
from .graph import CpgGraph, wrap_angle
from .hopf import split_cycle_sigma
from .parameters import REST_RADIUS_FRACTION, CpgParameters
from .pattern import IdentityPattern, Pattern, apply_pattern


class CpgNetwork:
    """Eq. (2) on a graph, integrated by fixed-step RK4.

    graph: a `CpgGraph`. params: `CpgParameters` (default: `CpgParameters.defaults`).
    patterns: pattern per joint name (default identity). state: initial x (N, 2) [rad];
    else rng (numpy Generator): random x_i with components uniform in
    [-1.5 rho_i, 1.5 rho_i]; else the synchronized limit cycle at phase 0 of joint 0, of
    the parameters the network first runs with: `set_parameters` before the first `step`
    starts it again on the new parameters' cycle (at rest, x = 0, if they glide), so that
    a network built with defaults and handed its flight's first parameter set (the CPG
    node's first cpg_parameters, the closed loop's first command) starts where that
    flight starts, not on Table 1's cycle. t: initial time [s].

    split_cycle_switching: what switches Omega in Eq. (3). 'own': every oscillator on the
    sign of its own v_i, literally as Eq. (3) reads for one oscillator. In a coupled
    network the oscillators then run at different Omega at the same instant, the coupling
    fights it and the network period is not 2 pi / omega (for configuration A at 9 Hz and
    delta = 0.2 omega: 2.5 % short). 'common' (default): all oscillators switch together
    on the sign of s = sum_i [R(-phi_i) x_i / rho_i]_2, the second component of the
    network's reference state in the synchronized frame (phi_i: the phase potentials of
    the offsets, phi = 0 at joints[0], the right flap); on the synchronized cycle s is
    v_0 / rho_0. A common Omega(t) commutes with the rotations of Eq. (2), so the network
    stays exactly synchronized, the period is 2 pi / omega and the half-cycles of the
    flap joints are those of Eq. (3); the other joints keep their offsets to the flap in
    the flap's warped phase.

    rest_radius_fraction (default REST_RADIUS_FRACTION = 1e-3): while sigma <= 0
    (gliding) the state decays towards the fixed point like exp(-lambda t), and with sigma
    back at +1 it grows back like exp(+lambda t): left alone, a glide of T seconds would
    take about T seconds to recover (and after about 70 s at lambda = 10 the state
    underflows to exactly 0, from which Eq. 1 never restarts). So while sigma <= 0 each
    |x_i| is kept at least rest_radius_fraction * rho_i (its phase kept): the joints rest
    within 1e-3 rho of their biases (0.05 deg of a 50-deg flap) and flapping returns in
    about ln(1e3) / lambda = 0.23 s at lambda = 30, 0.69 s at lambda = 10, whatever the
    glide's length. This is this project's addition to Eq. (1); 0 turns it off.
    """

    def __init__(self, graph: CpgGraph, params: CpgParameters | None = None,
                 patterns: Mapping[str, Pattern] | None = None, state=None,
                 rng: np.random.Generator | None = None, t: float = 0.0,
                 split_cycle_switching: str = 'common',
                 rest_radius_fraction: float = REST_RADIUS_FRACTION, backend: str = 'compiled'):
        if backend not in ('compiled', 'numpy'):
            raise ValueError(f"backend = {backend!r}; accepted: 'compiled', 'numpy'")
        self.backend = backend
        if split_cycle_switching not in ('common', 'own'):
            raise ValueError(f'split_cycle_switching = {split_cycle_switching!r}; accepted: '
                             "'common', 'own'")
        self.split_cycle_switching = split_cycle_switching
        if not (0.0 <= rest_radius_fraction <= 1e-2):
            raise ValueError(f'rest_radius_fraction = {rest_radius_fraction!r}: accepted '
                             '0 (off) to 1e-2')
        self.rest_radius_fraction = float(rest_radius_fraction)
        self.graph = graph
        n = len(graph.joints)
        self._n = n
        self._hear = np.array([graph.index(e.i) for e in graph.edges], dtype=int)
        self._heard = np.array([graph.index(e.j) for e in graph.edges], dtype=int)
        # Matrix positions of each edge's 2x2 block, entries (00, 01, 10, 11).
        self._blk_rows = (2 * self._hear[:, None] + np.array([0, 0, 1, 1])).ravel()
        self._blk_cols = (2 * self._heard[:, None] + np.array([0, 1, 0, 1])).ravel()
        self._blk_values = np.empty((len(graph.edges), 4))
        self._in_degree = np.bincount(self._hear, minlength=n).astype(float)
        self._rot_rows = np.arange(n) * 2
        self._a0 = np.zeros((2 * n, 2 * n))
        # What the offsets and amplitudes give (`_set_pattern`; the kernels write in place).
        n_edges = len(graph.edges)
        self._lam_inv_rho2, self._pot = np.empty(n), np.empty(n)
        self._ratio, self._offsets = np.empty(n_edges), np.empty(n_edges)
        self._cos, self._sin = np.empty(n_edges), np.empty(n_edges)
        self._ramp_left = 0.0
        # Switching functions of Eq. (3): S (M, 2N), and which one sets each Omega_i; the
        # common one is set with the offsets (`_set_pattern`).
        if split_cycle_switching == 'own':
            self._switch = np.zeros((n, 2 * n))
            self._switch[np.arange(n), 2 * np.arange(n) + 1] = 1.0
            self._owner = np.arange(n)
        else:
            self._owner = np.zeros(n, dtype=int)
            self._switch = np.zeros((1, 2 * n))
        patterns = dict(patterns or {})
        unknown = sorted(set(patterns) - set(graph.joints))
        if unknown:
            raise ValueError(f'patterns given for unknown joints {unknown}; the graph has '
                             f'{list(graph.joints)}')
        self.patterns = tuple(patterns.get(j, IdentityPattern()) for j in graph.joints)
        self._pattern_joints = [k for k, pt in enumerate(self.patterns) if not pt.identity]
        # The compiled kernels cover identity patterns; a pattern layer runs the numpy path.
        self._compiled = backend == 'compiled' and not self._pattern_joints
        if params is None:
            params = CpgParameters.defaults(graph)
        offs = params.validate_for(graph)
        self._params = params
        self._load(params, offs)
        if state is not None:
            x = np.array(state, dtype=float)
            if x.shape != (n, 2) or not np.all(np.isfinite(x)):
                raise ValueError(f'initial state must be a finite ({n}, 2) array, got shape '
                                 f'{x.shape}')
        elif rng is not None:
            x = rng.uniform(-1.5, 1.5, size=(n, 2)) * self._rho[:, None]
        else:
            x = self._synchronized_cycle()
        # The default start follows the parameters the network first runs with (class doc).
        self._on_first_parameters = state is None and rng is None
        # Synchronized ramp (synchronized_ramp_s > 0): the zero-mean phase potentials and the
        # amplitudes in force (self._rho), their targets and rates, the time left (module doc).
        self._phi = self._phi_target = self._gauged_potentials(offs)
        self._rho_target = self._rho
        self._phi_rate, self._rho_rate = np.zeros(n), np.zeros(n)
        self._ramp_left = 0.0
        self._x = x.reshape(-1).copy()
        self._upper = self._switch @ self._x >= 0.0
        self._b = np.zeros(n)
        self.t = float(t)
        self._a_matrix = None

    def _synchronized_cycle(self) -> np.ndarray:
        """x (N, 2) on the synchronized cycle of the current parameters, joint 0 at phase 0
        (at the rest point x = 0 for sigma <= 0)."""
        phi = self.graph.potentials(self._offsets)
        r = self._rho * math.sqrt(max(self._sigma, 0.0))
        return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)

    # -- parameters --------------------------------------------------------------------
    @property
    def parameters(self) -> CpgParameters:
        """The parameters last set (the commanded offsets; see `offsets_in_force`)."""
        return self._params

    @property
    def offsets_in_force(self) -> np.ndarray:
        """Per edge of `graph.edges`: the Delta_ij the coupling uses now [rad], wrapped to
        (-pi, pi]. The commanded ones, except while a synchronized ramp runs (module doc)."""
        return np.asarray(wrap_angle(self._offsets), dtype=float)

    @property
    def amplitudes_in_force(self) -> np.ndarray:
        """Per joint (`joint_names` order): the rho_i Eq. (1) and the coupling use now [rad]."""
        return self._rho.copy()

    def _gauged_potentials(self, offs: np.ndarray) -> np.ndarray:
        """Phase potentials of edge offsets `offs`, shifted to zero mean (module doc)."""
        phi = self.graph.potentials(offs)
        return phi - phi.mean()

    def _apply_in_force(self, amplitudes: bool = True) -> None:
        """Set the right-hand side to the potentials and amplitudes in force (amplitudes=False:
        they did not move), through `_set_pattern` as `_load` does."""
        phi = self._phi
        self._set_pattern(phi[self._hear] - phi[self._heard], phi - phi[0], amplitudes)

    def _set_pattern(self, offs: np.ndarray, ref: np.ndarray, amplitudes: bool = True) -> None:
        """What derives from the edge offsets `offs` and the amplitudes self._rho: the cubic
        term's lambda / rho^2, the coupling blocks k (rho_i/rho_j) R(Delta_ij) of a0, and the
        switching functions of Eq. (3) (`ref`: the offsets' potentials, 0 at joints[0]).
        amplitudes=False keeps the rho-derived terms (only the offsets moved)."""
        rho, n = self._rho, self._n
        self._a_matrix = None
        self._mode_matrices = {}
        self._a0_stale = True             # the dense matrix is built when needed (_matrix)
        if self._compiled:
            K.pattern_from_offsets(np.asarray(offs, dtype=float), np.asarray(ref, dtype=float),
                                   rho, self._kernel_scalars(), self._hear, self._heard,
                                   amplitudes, self._lam_inv_rho2, self._ratio,
                                   self._blk_values, self._cos, self._sin, self._offsets,
                                   self._switch, self._pot)
            return
        if amplitudes:
            self._lam_inv_rho2 = self._lam / (rho * rho)
            self._ratio = rho[self._hear] / rho[self._heard]
        self._kr = self._k * self._ratio
        self._offsets = np.array(offs, dtype=float)
        self._pot = np.asarray(ref, dtype=float).copy()
        c, s = np.cos(offs), np.sin(offs)
        self._cos, self._sin = c, s
        kr = self._kr
        # Each edge has its own block (i != j, no edge twice), entries (00, 01, 10, 11).
        blk = self._blk_values
        np.multiply(kr, c, out=blk[:, 0])
        np.multiply(kr, s, out=blk[:, 2])
        np.negative(blk[:, 2], out=blk[:, 1])
        blk[:, 3] = blk[:, 0]
        # The common switching function of Eq. (3) (the 'own' ones, v_i, never change).
        if self.split_cycle_switching == 'common':
            sw = np.zeros((1, 2 * n))
            sw[0, 0::2] = -np.sin(ref) / rho
            sw[0, 1::2] = np.cos(ref) / rho
            self._switch = sw

    def _load(self, p: CpgParameters, offs: np.ndarray):
        g = self.graph
        n = self._n
        self._rho = np.array([p.amplitudes_rad[j] for j in g.joints])
        self._a = np.array([p.biases_rad[j] for j in g.joints])
        self._lam = p.convergence_rate
        self._sigma = p.sigma
        self._omega = p.omega_rad_s
        self._delta = p.split_cycle_delta_rad_s
        self._sigma_sc = split_cycle_sigma(self._omega, self._delta) if self._delta else 0.0
        self._k = k = p.coupling_gain
        # Linear part without the rotation: lambda sigma I - k m_i I (+ the coupling blocks,
        # `_set_pattern`); the dense matrix of the numpy path is built from them in `_matrix`.
        self._diag = self._lam * self._sigma - k * self._in_degree
        self._set_pattern(offs, self.graph.potentials(offs))

    def set_parameters(self, p: CpgParameters) -> None:
        """Apply `p` from the current time on; raises ValueError (nothing changed) if invalid.

        Keeps the commands continuous (module docstring).
        """
        offs = p.validate_for(self.graph)
        a_old, rho_old = self._a, self._rho
        delta_old, switch_old = self._delta, self._switch.copy()   # the kernels write in place
        self._params = p
        self._load(p, offs)
        target = self._gauged_potentials(offs)
        if self._on_first_parameters:
            # Not yet stepped from the default start: start on these parameters' cycle.
            self._x = self._synchronized_cycle().reshape(-1)
            self._upper = self._switch @ self._x >= 0.0
            self._stop_ramp(target)
            return
        self._b += a_old - self._a         # the oscillators are not touched (module doc)
        if p.synchronized_ramp_s <= 0.0:
            self._stop_ramp(target)        # Eq. (2): in force at once, the coupling pulls
        else:
            # From the values in force to the commanded ones: the pattern's change relative to
            # joint 0, each joint the short way, then the common part taken out (zero mean,
            # module doc). Relative first: a potential that wraps past +-pi moves the mean of
            # the wrapped potentials by 2 pi / N, which is no change of the pattern.
            rel = np.asarray(wrap_angle((target - target[0]) - (self._phi - self._phi[0])),
                             dtype=float)
            turn = rel - rel.mean()
            grow = self._rho - rho_old
            self._rho = rho_old.copy()       # a ramp moves the amplitudes in force in place
            if np.any(turn != 0.0) or np.any(grow != 0.0):
                T = p.synchronized_ramp_s
                self._phi_target, self._rho_target = self._phi + turn, rho_old + grow
                self._phi_rate, self._rho_rate = turn / T, grow / T
                self._ramp_left = T
            elif self._ramp_left > 0.0:
                self._stop_ramp(self._phi)
            self._apply_in_force()
        # The half-cycles of Eq. (3) under the switching function now in force.
        if self._delta and (delta_old == 0.0 or not np.array_equal(switch_old, self._switch)):
            self._upper = self._switch @ self._x >= 0.0

    def _stop_ramp(self, phi: np.ndarray) -> None:
        """No ramp: `phi` and the current rho in force."""
        self._phi = self._phi_target = phi
        self._rho_target = self._rho
        self._phi_rate, self._rho_rate = np.zeros(self._n), np.zeros(self._n)
        self._ramp_left = 0.0

    def _advance_ramp(self, h: float) -> None:
        """Move the potentials and amplitudes in force along their ramp by h, and turn and
        scale each oscillator with them. Over a step they are held, and Eq. (2) with them
        held is x = rho_i R(phi_i) y_i of the network with unit amplitudes and no offsets,
        so the state at the step's end is the ramp's exact solution there (module doc)."""
        rho = self._rho
        amplitudes = bool(np.any(self._rho_rate != 0.0))
        if h >= self._ramp_left * (1.0 - 1e-9):
            turn, rho_new = self._phi_target - self._phi, self._rho_target
            self._phi = self._phi_target
            self._phi_rate, self._rho_rate = np.zeros(self._n), np.zeros(self._n)
            self._ramp_left = 0.0
        else:
            turn, rho_new = self._phi_rate * h, rho + self._rho_rate * h
            self._phi = self._phi + turn
            self._ramp_left -= h
        c, s = np.cos(turn), np.sin(turn)
        if amplitudes:
            scale = rho_new / rho
            c, s = scale * c, scale * s
            self._rho = rho_new
        x1, x2 = self._x[0::2].copy(), self._x[1::2].copy()
        self._x[0::2] = c * x1 - s * x2
        self._x[1::2] = s * x1 + c * x2
        self._apply_in_force(amplitudes)
        if self._delta and self.split_cycle_switching == 'own':
            self._upper = self._switch @ self._x >= 0.0   # v_i turned with x_i

    def _matrix(self, upper: np.ndarray) -> np.ndarray:
        """The linear part of the right-hand side for the half-cycles `upper`."""
        if self._a0_stale:
            # The diagonal and the coupling blocks into the dense matrix.
            a0 = np.zeros((2 * self._n, 2 * self._n))
            a0[np.arange(2 * self._n), np.arange(2 * self._n)] = np.repeat(self._diag, 2)
            a0[self._blk_rows, self._blk_cols] = self._blk_values.ravel()
            self._a0 = a0
            self._a_matrix = None
            self._mode_matrices = {}
            self._a0_stale = False
        if self._delta == 0.0:
            if self._a_matrix is None:
                self._a_matrix = self._with_rotation(np.full(self._n, self._omega))
            return self._a_matrix
        key = upper.tobytes()
        a = self._mode_matrices.get(key)
        if a is None:
            up = upper[self._owner]
            omega = np.where(up, self._omega - self._delta, self._omega + self._sigma_sc)
            a = self._mode_matrices[key] = self._with_rotation(omega)
        return a

    def _with_rotation(self, omega: np.ndarray) -> np.ndarray:
        a = self._a0.copy()
        r = self._rot_rows
        a[r, r + 1] -= omega
        a[r + 1, r] += omega
        return a

    # -- dynamics ----------------------------------------------------------------------
    def _rhs(self, xf: np.ndarray, a: np.ndarray) -> np.ndarray:
        q = xf * xf
        s = np.repeat((q[0::2] + q[1::2]) * self._lam_inv_rho2, 2)
        return a @ xf - s * xf

    def rhs(self, state: np.ndarray | None = None) -> np.ndarray:
        """x' (N, 2) [rad/s] of Eq. (2) at `state` (default: the current state), with the
        offsets and amplitudes in force held (a running synchronized ramp adds its turning
        and scaling, which `outputs` includes in the velocities)."""
        xf = self._x if state is None else np.asarray(state, dtype=float).reshape(-1)
        upper = self._upper if state is None else self._switch @ xf >= 0.0
        return self._rhs(xf, self._matrix(upper)).reshape(self._n, 2)

    def _rk4(self, x, h, a):
        k1 = self._rhs(x, a)
        k2 = self._rhs(x + (0.5 * h) * k1, a)
        k3 = self._rhs(x + (0.5 * h) * k2, a)
        k4 = self._rhs(x + h * k3, a)
        return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)

    def step(self, h: float) -> None:
        """Integrate [t, t + h] with the current parameters (RK4, switching located)."""
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f'step h = {h!r}: must be finite and > 0')
        self._on_first_parameters = False
        if self._compiled:
            status = K.cpg_step(h, *self._kernel_state(), np.empty(self._n), np.empty(2 * self._n),
                                np.empty(2 * self._n), np.empty((7, 2 * self._n)))
            self._after_kernel()
            if status != K.OK:
                raise FloatingPointError(
                    f'CPG state not finite after a step of {h} s at t = {self.t}: step too '
                    f'large for these parameters (see check_step_size)?')
            self.t += h
            return
        x_old, upper_old = self._x, self._upper
        if self._delta == 0.0:
            self._x = self._rk4(self._x, h, self._matrix(self._upper))
        else:
            self._step_switched(h)
        if not np.all(np.isfinite(self._x)):
            self._x, self._upper = x_old, upper_old      # the state stays as it was
            raise FloatingPointError(
                f'CPG state not finite after a step of {h} s at t = {self.t}: step too large '
                f'for these parameters (see check_step_size)?')
        if self._sigma <= 0.0 and self.rest_radius_fraction > 0.0:
            self._floor_radius()
        self._b *= math.exp(-self._lam * h)
        if self._ramp_left > 0.0:
            self._advance_ramp(h)
        self.t += h

    def _rest_velocity(self, xd: np.ndarray) -> None:
        """At the rest floor the state moves along its circle (the floor takes back every
        inward step): drop the inward radial part of x' there, in place, so that the
        velocities stay the derivatives of the motion the outputs make."""
        x1, x2 = self._x[0::2], self._x[1::2]
        r = np.hypot(x1, x2)
        on = (r > 0.0) & (r <= self.rest_radius_fraction * self._rho * (1.0 + 1e-9))
        if np.any(on):
            r_on = np.where(on, r, 1.0)
            radial = np.where(on, (x1 * xd[0::2] + x2 * xd[1::2]) / r_on, 0.0)
            inward = np.minimum(radial, 0.0) / r_on      # x . x' / |x|^2 where inward
            xd[0::2] -= inward * x1
            xd[1::2] -= inward * x2

    def _floor_radius(self) -> None:
        """While gliding, keep |x_i| >= rest_radius_fraction * rho_i (see the class doc)."""
        x1, x2 = self._x[0::2], self._x[1::2]
        r = np.hypot(x1, x2)
        floor = self.rest_radius_fraction * self._rho
        low = r < floor
        if np.any(low):
            phi = self.graph.potentials(self._offsets)
            theta = np.where(r > 0.0, np.arctan2(x2, x1), phi)
            x1[low] = floor[low] * np.cos(theta[low])
            x2[low] = floor[low] * np.sin(theta[low])

    def _step_switched(self, h: float, max_events: int = 64) -> None:
        """RK4 over [t, t + h] with the switching times of Eq. (3) located.

        Each switching function s_m(x) = S[m] . x is linear in x (own: v_i; common: the
        network's reference phase, see `split_cycle_switching`); a sign change of some s_m
        within the step is located by a secant estimate refined by Newton's method on
        s_m(tau) (RK4 from the start of the piece, derivative S[m] . x'), the piece up to
        it is integrated with the old frequencies, and the rest with the new ones.
        """
        x, upper, remaining = self._x, self._upper.copy(), h
        sw = self._switch
        for _ in range(max_events):
            a = self._matrix(upper)
            xn = self._rk4(x, remaining, a)
            s0, sn = sw @ x, sw @ xn
            crossed = np.where(upper, sn < 0.0, sn > 0.0)
            if not np.any(crossed):
                x = xn
                remaining = 0.0
                break
            with np.errstate(divide='ignore', invalid='ignore'):
                tau_est = np.where(crossed, remaining * s0 / (s0 - sn), np.inf)
            tau_est = np.clip(np.nan_to_num(tau_est, nan=0.0), 0.0, remaining)
            m = int(np.argmin(tau_est))
            tau = float(tau_est[m])
            for _ in range(4):
                xt = self._rk4(x, tau, a) if tau > 0.0 else x
                sd = float(sw[m] @ self._rhs(xt, a))
                if sd == 0.0:
                    break
                dtau = -float(sw[m] @ xt) / sd
                tau = min(max(tau + dtau, 0.0), remaining)
                if abs(dtau) < 1e-15:
                    break
            x = self._rk4(x, tau, a) if tau > 0.0 else x
            upper[m] = not upper[m]
            remaining -= tau
            if remaining <= 0.0:
                break
        if remaining > 0.0:
            x = self._rk4(x, remaining, self._matrix(upper))
            upper = sw @ x >= 0.0
        self._x, self._upper = x, upper

    # -- outputs -----------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """x (N, 2) per joint [rad], a copy: the oscillator of Eq. (1), whose command is
        u = a + b + x1 (b: the decaying offset of the last bias changes, module doc)."""
        return self._x.reshape(self._n, 2).copy()

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.graph.joints

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions (N,) [rad], velocities (N,) [rad/s]) at t, in `joint_names` order.

        Velocities are exact time derivatives of the positions along the ODE.
        """
        if self._compiled:
            n = self._n
            pos, vel = np.empty(n), np.empty(n)
            st = self._kernel_state()
            K.cpg_outputs(st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7], st[8], st[9],
                          st[11], st[16], st[15], st[18], np.empty(n), np.empty(2 * n), pos, vel)
            return pos, vel
        xd = self._rhs(self._x, self._matrix(self._upper))
        if self._sigma <= 0.0 and self.rest_radius_fraction > 0.0:
            self._rest_velocity(xd)
        if self._ramp_left > 0.0:
            # The oscillators turn and scale with the ramp: + phi_i' J x_i + rho_i'/rho_i x_i.
            grow = self._rho_rate / self._rho
            x1, x2 = self._x[0::2], self._x[1::2]
            xd[0::2] += grow * x1 - self._phi_rate * x2
            xd[1::2] += grow * x2 + self._phi_rate * x1
        # The oscillator's part (x1, or its pattern), then the bias and its decaying offset.
        osc, osc_dot = self._x[0::2].copy(), xd[0::2].copy()
        for k in self._pattern_joints:
            osc[k], osc_dot[k] = apply_pattern(self.patterns[k], self._x[2 * k:2 * k + 2],
                                               xd[2 * k:2 * k + 2])
        return self._a + self._b + osc, osc_dot - self._lam * self._b

    # -- compiled path -----------------------------------------------------------------
    def _kernel_scalars(self) -> np.ndarray:
        sc = np.empty(K.SC_LEN)
        sc[K.SC_LAM], sc[K.SC_SIGMA], sc[K.SC_OMEGA] = self._lam, self._sigma, self._omega
        sc[K.SC_DELTA], sc[K.SC_SIGMA_SC], sc[K.SC_K] = self._delta, self._sigma_sc, self._k
        sc[K.SC_REST] = self.rest_radius_fraction
        sc[K.SC_RAMP_LEFT] = self._ramp_left
        sc[K.SC_COMMON] = 1.0 if self.split_cycle_switching == 'common' else 0.0
        return sc

    def _kernel_state(self) -> tuple:
        """The arrays the kernels read and update in place (layout: _kernels module doc)."""
        self._sc = self._kernel_scalars()
        return (self._x, self._upper, self._b, self._a, self._sc, self._diag,
                self._lam_inv_rho2, self._blk_values, self._hear, self._heard, self._switch,
                self._owner, self._pot, self._phi, self._phi_target, self._phi_rate, self._rho,
                self._rho_target, self._rho_rate, self._ratio, self._cos, self._sin,
                self._offsets)

    def _after_kernel(self) -> None:
        """Take back what a kernel call changed that lives as Python state."""
        if self._ramp_left > 0.0:
            # the ramp moved the blocks in place; the dense matrix is rebuilt when needed
            self._ramp_left = float(self._sc[K.SC_RAMP_LEFT])
            self._a0_stale = True

    def run(self, n_steps: int, h: float) -> tuple[np.ndarray, np.ndarray]:
        """n_steps steps of h, with the commands along the way: positions and velocities
        (n_steps + 1, N) at t, t + h, ..., t + n_steps h, the last row the end of the period
        under the parameters in force over it (its left limit: the next `set_parameters`
        may change the velocity there, never the position). With the compiled backend this
        is one call; the result is the same as `outputs()` and `step(h)` in turn.

        Raises FloatingPointError as `step` does (the state at the last finite step)."""
        n_steps = int(n_steps)
        if not (h > 0.0 and math.isfinite(h)) or n_steps < 0:
            raise ValueError(f'run: n_steps = {n_steps}, h = {h!r}: need n_steps >= 0 and a '
                             'finite h > 0')
        pos = np.empty((n_steps + 1, self._n))
        vel = np.empty((n_steps + 1, self._n))
        if not self._compiled:
            for i in range(n_steps):
                pos[i], vel[i] = self.outputs()
                self.step(h)
            pos[n_steps], vel[n_steps] = self.outputs()
            return pos, vel
        if n_steps > 0:
            self._on_first_parameters = False
        done, status = K.cpg_run(n_steps, h, *self._kernel_state(), pos, vel)
        self._after_kernel()
        for _ in range(done):
            self.t += h             # as `step` adds it, so that both give the same times
        if status != K.OK:
            raise FloatingPointError(
                f'CPG state not finite after a step of {h} s at t = {self.t}: step too large '
                f'for these parameters (see check_step_size)?')
        return pos, vel

    def sync_errors(self) -> np.ndarray:
        """Per edge of `graph.edges`: first element of x_i - (rho_i/rho_j) R(Delta_ij) x_j [rad].

        The unit is that of x_i, i.e. an angle of joint i (Section III, Fig. 6b); Delta_ij
        are the offsets in force (`offsets_in_force`).
        """
        x1, x2 = self._x[0::2], self._x[1::2]
        i, j = self._hear, self._heard
        return x1[i] - self._ratio * (self._cos * x1[j] - self._sin * x2[j])

    def sync_error_norms(self) -> np.ndarray:
        """Per edge: |x_i - (rho_i/rho_j) R(Delta_ij) x_j| [rad], the non-oscillating size."""
        x = self._x.reshape(self._n, 2)
        xi, xj = x[self._hear], x[self._heard]
        rx = np.stack([self._cos * xj[:, 0] - self._sin * xj[:, 1],
                       self._sin * xj[:, 0] + self._cos * xj[:, 1]], axis=1)
        return np.linalg.norm(xi - self._ratio[:, None] * rx, axis=1)

    def copy(self) -> 'CpgNetwork':
        """An independent copy (state, parameters, time)."""
        other = CpgNetwork.__new__(CpgNetwork)
        other.__dict__.update(self.__dict__)
        other._x = self._x.copy()
        other._upper = self._upper.copy()
        other._b = self._b.copy()
        # The ramp's state, and what a ramp updates in place (the coupling blocks of a0, the
        # block buffer).
        for name in ('_phi', '_phi_target', '_phi_rate', '_rho', '_rho_target', '_rho_rate',
                     '_a0', '_blk_values', '_lam_inv_rho2', '_ratio', '_cos', '_sin',
                     '_offsets', '_pot', '_switch'):
            setattr(other, name, getattr(self, name).copy())
        other._mode_matrices = dict(self._mode_matrices)
        return other


# -- configuration files ---------------------------------------------------------------
