"""The CPG's parameters (Table 1, Eq. 1-3): `CpgParameters` (frequency, sigma, the split
cycle's delta, k, lambda, the synchronized ramp, per-joint amplitudes and biases, the
graph's phase offsets), validated when built, and their flat names for ROS parameters
and messages. Numpy only (no rclpy). Part of `cpg_network.network`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .graph import CpgGraph, check_offsets
from .hopf import split_cycle_sigma, validate_split_cycle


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
