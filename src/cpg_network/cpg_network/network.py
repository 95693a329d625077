"""The coupled Hopf-oscillator network of Dorothy and Chung, Eq. (2), with its parameters.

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
import os
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from . import _kernels as K
from .graph import CpgGraph, check_offsets, configuration_a, graph_from_mapping, \
    graph_to_mapping, wrap_angle
from .hopf import split_cycle_sigma, validate_split_cycle
from .pattern import IdentityPattern, Pattern, apply_pattern, pattern_from_mapping

DEFAULT_FREQUENCY_HZ = 9.0
# Table 1 of the paper, by joint kind (the fold joint's 30 deg is this project's choice).
TABLE1_AMPLITUDE_DEG = {'flap': 50.0, 'pitch': 30.0, 'lead_lag': 15.0, 'wing_fold': 30.0}
TABLE1_BIAS_DEG = {'flap': 0.0, 'pitch': 0.0, 'lead_lag': -5.0, 'wing_fold': 0.0}
TABLE1_COUPLING_GAIN = 50.0
TABLE1_CONVERGENCE_RATE = 10.0
# While gliding each |x_i| is kept >= this * rho_i (CpgNetwork, docs/cpg_network.md).
REST_RADIUS_FRACTION = 1e-3
MAX_SYNCHRONIZED_RAMP_S = 10.0
# The scalar CPG parameters (CpgParameters fields, flat names, message fields).
SCALAR_NAMES = ('frequency_hz', 'sigma', 'split_cycle_delta_rad_s', 'coupling_gain',
                'convergence_rate', 'synchronized_ramp_s')


def joint_kind(joint: str) -> str:
    """'flap', 'pitch', 'lead_lag' or 'wing_fold' for `right_flap` etc., else the name."""
    for side in ('right_', 'left_'):
        if joint.startswith(side):
            return joint[len(side):]
    return joint


def _finite(name, value, accepted):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r}: not a number; accepted: {accepted}') from None
    if not math.isfinite(value):
        raise ValueError(f'{name} = {value!r}: must be finite (no NaN or inf); accepted: '
                         f'{accepted}')
    return value


@dataclass(frozen=True)
class CpgParameters:
    """Parameters of the network (mirrors cpg_interfaces/CpgParameters). SI units, rad.

    frequency_hz: omega / (2 pi) > 0. sigma: bifurcation parameter (+1 flapping, -1
    gliding). split_cycle_delta_rad_s: delta of Eq. (3), 0 <= delta < omega / 2.
    coupling_gain: k >= 0. convergence_rate: lambda > 0. synchronized_ramp_s: 0 (Eq. 2: new
    offsets and amplitudes take effect at once and the coupling pulls) or the time over
    which those in force ramp to new ones with the oscillators turned and scaled along
    (module doc), 0 <= T <= 10 s. amplitudes_rad: rho_i > 0 by joint. biases_rad: a_i by joint.
    phase_offsets_rad: Delta_ij keyed by (i, j), i leads j; a key may name either
    orientation of a bidirectional pair.

    Validated when built (ValueError says which value, why, what is accepted); the match
    with a graph (every joint given, every offset an edge, cycles consistent) is checked
    by `validate_for(graph)`, which `CpgNetwork` calls.
    """

    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    sigma: float = 1.0
    split_cycle_delta_rad_s: float = 0.0
    coupling_gain: float = TABLE1_COUPLING_GAIN
    convergence_rate: float = TABLE1_CONVERGENCE_RATE
    synchronized_ramp_s: float = 0.0
    amplitudes_rad: Mapping[str, float] = field(default_factory=dict)
    biases_rad: Mapping[str, float] = field(default_factory=dict)
    phase_offsets_rad: Mapping[tuple, float] = field(default_factory=dict)

    def __post_init__(self):
        s = object.__setattr__
        s(self, 'frequency_hz', _finite('frequency_hz', self.frequency_hz, 'a value > 0 Hz'))
        if self.frequency_hz <= 0.0:
            raise ValueError(f'frequency_hz = {self.frequency_hz!r}: omega must be > 0; '
                             'accepted: a frequency > 0 Hz')
        s(self, 'sigma', _finite('sigma', self.sigma, '+1 flapping, -1 gliding'))
        s(self, 'coupling_gain', _finite('coupling_gain', self.coupling_gain, 'k >= 0'))
        if self.coupling_gain < 0.0:
            raise ValueError(f'coupling_gain k = {self.coupling_gain!r}: must be >= 0')
        s(self, 'convergence_rate',
          _finite('convergence_rate', self.convergence_rate, 'lambda > 0'))
        if self.convergence_rate <= 0.0:
            raise ValueError(f'convergence_rate lambda = {self.convergence_rate!r}: must be > 0 '
                             '(Eq. 1 needs lambda > 0)')
        s(self, 'synchronized_ramp_s', _finite('synchronized_ramp_s', self.synchronized_ramp_s,
                                         '0 (Eq. 2) to 10 s'))
        if not 0.0 <= self.synchronized_ramp_s <= MAX_SYNCHRONIZED_RAMP_S:
            raise ValueError(f'synchronized_ramp_s = {self.synchronized_ramp_s!r} s: accepted '
                             f"0 (the paper's Eq. 2) to {MAX_SYNCHRONIZED_RAMP_S:g} s")
        s(self, 'split_cycle_delta_rad_s',
          _finite('split_cycle_delta_rad_s', self.split_cycle_delta_rad_s,
                  '0 <= delta < omega / 2'))
        validate_split_cycle(self.omega_rad_s, self.split_cycle_delta_rad_s)
        amps = {}
        for j, v in dict(self.amplitudes_rad).items():
            v = _finite(f'amplitude of {j}', v, 'rho > 0 rad')
            if v <= 0.0:
                raise ValueError(f'amplitude of {j} = {v!r} rad: rho must be > 0')
            amps[str(j)] = v
        biases = {str(j): _finite(f'bias of {j}', v, 'a finite angle in rad')
                  for j, v in dict(self.biases_rad).items()}
        offs = {}
        for key, v in dict(self.phase_offsets_rad).items():
            if not (isinstance(key, tuple) and len(key) == 2):
                raise ValueError(f'phase offset key {key!r}: must be a pair (leader i, '
                                 'follower j)')
            offs[(str(key[0]), str(key[1]))] = _finite(
                f'phase offset Delta({key[0]}, {key[1]})', v, 'a finite angle in rad')
        s(self, 'amplitudes_rad', MappingProxyType(amps))
        s(self, 'biases_rad', MappingProxyType(biases))
        s(self, 'phase_offsets_rad', MappingProxyType(offs))

    @property
    def omega_rad_s(self) -> float:
        return 2.0 * math.pi * self.frequency_hz

    @classmethod
    def defaults(cls, graph: CpgGraph, **overrides) -> 'CpgParameters':
        """Table 1 values for the joints of `graph`, its default offsets, 9 Hz."""
        amps = {j: math.radians(TABLE1_AMPLITUDE_DEG.get(joint_kind(j), 30.0))
                for j in graph.joints}
        biases = {j: math.radians(TABLE1_BIAS_DEG.get(joint_kind(j), 0.0))
                  for j in graph.joints}
        p = cls(amplitudes_rad=amps, biases_rad=biases,
                phase_offsets_rad=graph.default_offsets())
        return p.updated(**overrides) if overrides else p

    def updated(self, **changes) -> 'CpgParameters':
        """A copy with `changes`; the mappings are merged key by key (partial updates)."""
        kw = {f: getattr(self, f) for f in SCALAR_NAMES}
        maps = {'amplitudes_rad': dict(self.amplitudes_rad),
                'biases_rad': dict(self.biases_rad),
                'phase_offsets_rad': dict(self.phase_offsets_rad)}
        for name, value in changes.items():
            if name in maps:
                if name == 'phase_offsets_rad':
                    for (i, j), v in dict(value).items():
                        # A key in the other orientation replaces the stored one.
                        maps[name].pop((j, i), None)
                        maps[name][(i, j)] = v
                else:
                    maps[name].update(dict(value))
            elif name in kw:
                kw[name] = value
            else:
                raise ValueError(f'unknown CPG parameter {name!r}; accepted: '
                                 f'{sorted(list(kw) + list(maps))}')
        return CpgParameters(**kw, **maps)

    def validate_for(self, graph: CpgGraph) -> np.ndarray:
        """Check against `graph`; returns the per-edge offsets (len(graph.edges),) [rad]."""
        known = set(graph.joints)
        for name, m in (('amplitude', self.amplitudes_rad), ('bias', self.biases_rad)):
            unknown = sorted(set(m) - known)
            if unknown:
                raise ValueError(f'{name} given for unknown joints {unknown}; the graph '
                                 f'{graph.name!r} has {list(graph.joints)}')
            missing = [j for j in graph.joints if j not in m]
            if missing:
                raise ValueError(f'{name} missing for joints {missing}; give one per joint of '
                                 f'{list(graph.joints)}')
        offs = graph.edge_offsets(self.phase_offsets_rad)
        check_offsets(graph, offs)
        return offs


# -- flat (ROS-style) parameter names -------------------------------------------------


def flat_names(graph: CpgGraph) -> list[str]:
    """The flat names of every CPG parameter for `graph` (as the node declares them)."""
    names = list(SCALAR_NAMES)
    names += [f'amplitude_deg.{j}' for j in graph.joints]
    names += [f'bias_deg.{j}' for j in graph.joints]
    names += [f'phase_offset_deg.{i}.{j}' for i, j in graph.offset_keys]
    return names


def to_flat(p: CpgParameters, graph: CpgGraph) -> dict[str, float]:
    """Flat mapping (degrees in `_deg` names) of `p` for `graph`."""
    out = {n: float(getattr(p, n)) for n in SCALAR_NAMES}
    for j in graph.joints:
        out[f'amplitude_deg.{j}'] = math.degrees(p.amplitudes_rad[j])
        out[f'bias_deg.{j}'] = math.degrees(p.biases_rad[j])
    offs = graph.edge_offsets(p.phase_offsets_rad)
    for i, j in graph.offset_keys:
        out[f'phase_offset_deg.{i}.{j}'] = math.degrees(offs[graph.edge_index(i, j)])
    return out


def from_flat(values: Mapping[str, float], graph: CpgGraph, base: CpgParameters) -> CpgParameters:
    """`base` updated by flat-named values (see `flat_names`); ValueError on unknown names."""
    changes: dict = {}
    amps, biases, offs = {}, {}, {}
    for name, v in values.items():
        if name in SCALAR_NAMES:
            changes[name] = v
        elif name.startswith('amplitude_deg.'):
            amps[name.split('.', 1)[1]] = math.radians(_finite(name, v, 'degrees'))
        elif name.startswith('bias_deg.'):
            biases[name.split('.', 1)[1]] = math.radians(_finite(name, v, 'degrees'))
        elif name.startswith('phase_offset_deg.'):
            parts = name.split('.')
            if len(parts) != 3:
                raise ValueError(f'{name}: expected phase_offset_deg.<leader>.<follower>')
            offs[(parts[1], parts[2])] = math.radians(_finite(name, v, 'degrees'))
        else:
            raise ValueError(f'unknown CPG parameter name {name!r}')
    if amps:
        changes['amplitudes_rad'] = amps
    if biases:
        changes['biases_rad'] = biases
    if offs:
        changes['phase_offsets_rad'] = offs
    p = base.updated(**changes)
    p.validate_for(graph)
    return p


MIN_STEPS_PER_CYCLE = 20
MAX_STIFFNESS_STEP = 1.0


def check_step_size(p: CpgParameters, graph: CpgGraph, h: float) -> None:
    """Refuse parameters that a fixed RK4 step h would integrate badly or unstably.

    Needs at least MIN_STEPS_PER_CYCLE steps per cycle (omega h <= 2 pi / 20; the
    faster split-cycle half counted) and h (2 k m_max + 2 lambda) <= 1, a bound on the
    fastest decay rate (coupling: k times the largest Laplacian eigenvalue, at most
    2 m_max; radial: 2 lambda) well inside RK4's real stability limit 2.78.
    """
    omega_max = p.omega_rad_s + (split_cycle_sigma(p.omega_rad_s, p.split_cycle_delta_rad_s)
                                 if p.split_cycle_delta_rad_s else 0.0)
    steps = 2.0 * math.pi / (omega_max * h)
    if steps < MIN_STEPS_PER_CYCLE:
        raise ValueError(
            f'frequency_hz = {p.frequency_hz:.6g} (fastest Omega {omega_max:.6g} rad/s) with '
            f'step {h:.6g} s gives {steps:.3g} steps per cycle; at least '
            f'{MIN_STEPS_PER_CYCLE} are needed: lower the frequency or the split-cycle delta, '
            'or use a smaller step')
    m_max = max((sum(1 for e in graph.edges if e.i == j) for j in graph.joints), default=0)
    stiff = h * (2.0 * p.coupling_gain * m_max + 2.0 * p.convergence_rate)
    if stiff > MAX_STIFFNESS_STEP:
        raise ValueError(
            f'coupling_gain k = {p.coupling_gain:.6g} and convergence_rate lambda = '
            f'{p.convergence_rate:.6g} are too stiff for the step {h:.6g} s: '
            f'h (2 k m_max + 2 lambda) = {stiff:.3g} with m_max = {m_max} must be <= '
            f'{MAX_STIFFNESS_STEP}; accepted: k <= '
            f'{(MAX_STIFFNESS_STEP / h - 2.0 * p.convergence_rate) / (2.0 * max(m_max, 1)):.4g} '
            'at this lambda, or a smaller step')


# -- the network ------------------------------------------------------------------------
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
@dataclass(frozen=True)
class NetworkConfig:
    """Graph and per-joint patterns, as a network YAML file gives them.

    File format (all keys optional; default: configuration A, identity patterns):

        graph: {builtin: configuration_a}     # or {name, joints, edges} (graph.py)
        patterns:
          right_flap: identity
          left_flap: {type: split_cycle, first_half_fraction: 0.6}
    """

    graph: CpgGraph = field(default_factory=configuration_a)
    patterns: Mapping[str, Pattern] = field(default_factory=dict)

    def __post_init__(self):
        unknown = sorted(set(self.patterns) - set(self.graph.joints))
        if unknown:
            raise ValueError(f'patterns for unknown joints {unknown}; the graph has '
                             f'{list(self.graph.joints)}')
        object.__setattr__(self, 'patterns', MappingProxyType(dict(self.patterns)))

    @classmethod
    def from_mapping(cls, data: Mapping | None) -> 'NetworkConfig':
        data = dict(data or {})
        bad = set(data) - {'graph', 'patterns'}
        if bad:
            raise ValueError(f'network config: unknown keys {sorted(bad)}; accepted: graph, '
                             'patterns')
        graph = graph_from_mapping(data['graph']) if 'graph' in data else configuration_a()
        pats = {str(j): pattern_from_mapping(v) for j, v in (data.get('patterns') or {}).items()}
        return cls(graph, pats)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> 'NetworkConfig':
        import yaml
        with open(path, encoding='utf-8') as f:
            try:
                data = yaml.safe_load(f)
            except yaml.YAMLError as exc:
                raise ValueError(f'{path}: not valid YAML: {exc}') from None
        return cls.from_mapping(data)

    def to_mapping(self) -> dict:
        return {'graph': graph_to_mapping(self.graph),
                'patterns': {j: p.to_mapping() for j, p in self.patterns.items()}}

    def make_network(self, params: CpgParameters | None = None, state=None,
                     rng: np.random.Generator | None = None, t: float = 0.0) -> CpgNetwork:
        return CpgNetwork(self.graph, params, self.patterns, state=state, rng=rng, t=t)


def parameters_from_ros_yaml(path: str | os.PathLike, graph: CpgGraph,
                             node_name: str = 'cpg_network') -> CpgParameters:
    """CPG parameters from a node parameter file (`cpg_network: ros__parameters: ...`).

    Reads the flat names of `flat_names` (nested YAML mappings are joined with dots);
    other node parameters (step size, pacing, ...) are ignored. Missing values keep
    `CpgParameters.defaults(graph)`.
    """
    import yaml
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f) or {}
    section = data.get(node_name, data.get('/**', {})) or {}
    flat: dict = {}

    def walk(prefix, value):
        if isinstance(value, Mapping):
            for k, v in value.items():
                walk(f'{prefix}.{k}' if prefix else str(k), v)
        else:
            flat[prefix] = value

    walk('', section.get('ros__parameters', {}))
    known = set(flat_names(graph))
    return from_flat({k: v for k, v in flat.items() if k in known}, graph,
                     CpgParameters.defaults(graph))


def default_network(config_file: str | os.PathLike | None = None,
                    params_file: str | os.PathLike | None = None, state=None,
                    rng: np.random.Generator | None = None) -> CpgNetwork:
    """The network as the node builds it: network config YAML (default configuration A)
    and parameters from a node parameter file (default Table 1)."""
    cfg = NetworkConfig.from_yaml(config_file) if config_file else NetworkConfig()
    params = parameters_from_ros_yaml(params_file, cfg.graph) if params_file else None
    return cfg.make_network(params, state=state, rng=rng)
