"""Frozen, validated parameters of the flapping-wing vehicle.

Table 1 and the choices the paper leaves open.

Everything is SI and radians inside the dataclasses. The YAML files
(``config/vehicle.yaml``) carry degrees only in keys ending ``_deg``;
:func:`load_vehicle_config` converts them. Invalid values raise
``ValueError`` naming the value, why it is wrong and what is accepted.

Axes are the paper's aerospace axes (body FRD, world NED); see
``docs/frames.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from pathlib import Path
from typing import Any, Mapping, Optional, Tuple

import numpy as np

__all__ = [
    'DickinsonCoefficients', 'WingParams', 'AeroParams', 'VehicleParams',
    'JointLimits', 'InitialState', 'SimOptions', 'ActuatorParams', 'VehicleConfig',
    'JOINT_NAMES', 'JOINT_NAMES_TWO_SEGMENT', 'load_vehicle_config', 'vehicle_config_from_dict',
    'default_vehicle_config_path',
]

#: Joint names in the order of docs/architecture.md (the simulator's internal order).
JOINT_NAMES = ('right_flap', 'right_pitch', 'right_lead_lag', 'left_flap', 'left_pitch',
               'left_lead_lag')
JOINT_NAMES_TWO_SEGMENT = JOINT_NAMES + ('right_wing_fold', 'left_wing_fold')


def _finite(name: str, value: float, *, positive: bool = False, nonneg: bool = False,
            lo: Optional[float] = None, hi: Optional[float] = None) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r} is not a number; a finite real number is accepted')
    if not math.isfinite(v):
        raise ValueError(f'{name} = {v} is not finite; a finite real number is accepted')
    if positive and v <= 0.0:
        raise ValueError(f'{name} = {v} must be > 0')
    if nonneg and v < 0.0:
        raise ValueError(f'{name} = {v} must be >= 0')
    if lo is not None and v < lo:
        raise ValueError(f'{name} = {v} is below the accepted range [{lo}, {hi}]')
    if hi is not None and v > hi:
        raise ValueError(f'{name} = {v} is above the accepted range [{lo}, {hi}]')
    return v


def _vec3(name: str, value: Any) -> Tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r} is not a list of 3 numbers')
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} = {value!r} must be 3 finite numbers [x, y, z]')
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class DickinsonCoefficients:
    """Eq. (6): C_L = cl_offset + cl_amplitude sin(cl_alpha_factor alpha + cl_phase),
    C_D = cd_offset - cd_amplitude cos(cd_alpha_factor alpha + cd_phase), alpha in rad.

    Default numbers: Dickinson, Lehmann and Sane, "Wing rotation and the aerodynamic
    basis of insect flight", Science 284 (1999), as printed in the paper's Eq. (6).
    """

    cl_offset: float = 0.225
    cl_amplitude: float = 1.58
    cl_alpha_factor: float = 2.13
    cl_phase_rad: float = math.radians(-7.2)
    cd_offset: float = 1.92
    cd_amplitude: float = 1.55
    cd_alpha_factor: float = 2.04
    cd_phase_rad: float = math.radians(-9.82)
    source: str = ('Dickinson, Lehmann & Sane, Science 284:1954-1960 (1999), '
                   'fit as printed in Dorothy & Chung Eq. (6)')

    def __post_init__(self) -> None:
        for n in ('cl_offset', 'cl_amplitude', 'cl_alpha_factor', 'cl_phase_rad', 'cd_offset',
                  'cd_amplitude', 'cd_alpha_factor', 'cd_phase_rad'):
            _finite(f'aero.dickinson.{n}', getattr(self, n))

    def lift(self, alpha_rad):
        """C_L(alpha) of Eq. (6)."""
        return self.cl_offset + self.cl_amplitude * np.sin(
            self.cl_alpha_factor * alpha_rad + self.cl_phase_rad)

    def drag(self, alpha_rad):
        """C_D(alpha) of Eq. (6)."""
        return self.cd_offset - self.cd_amplitude * np.cos(
            self.cd_alpha_factor * alpha_rad + self.cd_phase_rad)


CHORD_LAWS = ('uniform', 'linear_taper', 'elliptic')


@dataclass(frozen=True)
class WingParams:
    """One wing (the right one; the left is its mirror image in the body x-z plane).

    span_m: R. chord_m: the mean chord (the wing area is chord_m * span_m for every
    chord law). chord_law: 'uniform' (c = chord_m), 'linear_taper' (tip/root chord =
    taper_ratio) or 'elliptic' (c = 4/pi chord_m sqrt(1 - (r/R)^2)).
    Elements are equal-width strips evaluated at their midpoints (midpoint rule).
    stroke_plane_angle_rad: Theta_s, a rotation of the stroke frame about body y,
    positive nose-up (the downstroke then goes down and forward).
    root_offset_m: d, the right wing root from the c.g., body FRD [m].
    two_segment: Eq. (21)-(22) wing with a fold joint at fold_joint_radius_m = r_1.
    """

    span_m: float = 0.32
    chord_m: float = 0.15
    chord_law: str = 'uniform'
    taper_ratio: float = 1.0
    n_elements: int = 20
    stroke_plane_angle_rad: float = math.radians(20.0)
    root_offset_m: Tuple[float, float, float] = (0.0, 0.03, -0.02)
    two_segment: bool = False
    fold_joint_radius_m: float = 0.16

    def __post_init__(self) -> None:
        _finite('wing.span_m', self.span_m, positive=True, hi=5.0, lo=1e-3)
        _finite('wing.chord_m', self.chord_m, positive=True, hi=5.0, lo=1e-4)
        if self.chord_law not in CHORD_LAWS:
            raise ValueError(f'wing.chord_law = {self.chord_law!r} is unknown; accepted: '
                             f'{", ".join(CHORD_LAWS)}')
        _finite('wing.taper_ratio', self.taper_ratio, lo=0.0, hi=10.0)
        if isinstance(self.n_elements, bool) or int(self.n_elements) != self.n_elements \
                or not 1 <= int(self.n_elements) <= 1000:
            raise ValueError(f'wing.n_elements = {self.n_elements!r} must be an integer in '
                             f'[1, 1000]')
        object.__setattr__(self, 'n_elements', int(self.n_elements))
        _finite('wing.stroke_plane_angle', self.stroke_plane_angle_rad,
                lo=-math.pi / 2, hi=math.pi / 2)
        object.__setattr__(self, 'root_offset_m', _vec3('wing.root_offset_m',
                                                        self.root_offset_m))
        if self.root_offset_m[1] < 0.0:
            raise ValueError(f'wing.root_offset_m = {self.root_offset_m}: this is the RIGHT '
                             'wing root, body y (right) must be >= 0; the left root is its '
                             'mirror image')
        _finite('wing.fold_joint_radius_m', self.fold_joint_radius_m)
        if self.two_segment and not 0.0 < self.fold_joint_radius_m < self.span_m:
            raise ValueError(f'wing.fold_joint_radius_m = {self.fold_joint_radius_m} must lie '
                             f'strictly inside the wing, (0, span_m = {self.span_m})')

    def element_geometry(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Midpoint radii r [m], chords c(r) [m] and widths dr [m], each shape (n_elements,)."""
        n = self.n_elements
        dr = np.full(n, self.span_m / n)
        r = (np.arange(n) + 0.5) * (self.span_m / n)
        return r, self.chord_at(r), dr

    def chord_at(self, r: np.ndarray) -> np.ndarray:
        """Chord c(r) [m] of the chord law, mean chord chord_m."""
        x = np.asarray(r, dtype=float) / self.span_m
        if self.chord_law == 'uniform':
            return np.full_like(x, self.chord_m)
        if self.chord_law == 'linear_taper':
            lam = self.taper_ratio
            c_root = 2.0 * self.chord_m / (1.0 + lam)
            return c_root * (1.0 - (1.0 - lam) * x)
        return 4.0 / math.pi * self.chord_m * np.sqrt(np.clip(1.0 - x * x, 0.0, None))


@dataclass(frozen=True)
class AeroParams:
    """Quasi-steady aerodynamics, Eq. (6)-(8), (12)-(13).

    The paper gives only c_m0 = -0.5; c_l0, c_m_alpha, c_n0 default to 0 (a choice).
    x0_hat: pitch-axis location along the chord as a fraction from the leading edge
    (0.25: quarter chord; Ellington's rotational circulation is proportional to 3/4 - x0_hat).
    enabled = False switches every aerodynamic force and moment off (free-fall tests).
    """

    enabled: bool = True
    air_density_kg_m3: float = 1.225
    x0_hat: float = 0.25
    rotational_lift: bool = True
    c_l0: float = 0.0
    c_m0: float = -0.5
    c_m_alpha: float = 0.0
    c_n0: float = 0.0
    dickinson: DickinsonCoefficients = field(default_factory=DickinsonCoefficients)

    def __post_init__(self) -> None:
        _finite('aero.air_density_kg_m3', self.air_density_kg_m3, nonneg=True, hi=100.0)
        _finite('aero.x0_hat', self.x0_hat, lo=0.0, hi=1.0)
        for n in ('c_l0', 'c_m0', 'c_m_alpha', 'c_n0'):
            _finite(f'aero.{n}', getattr(self, n), lo=-100.0, hi=100.0)


@dataclass(frozen=True)
class VehicleParams:
    """Rigid body, Table 1: m = 0.3 kg, I_b = 0.0012 I_3 kg m^2, plus the wing and aero."""

    mass_kg: float = 0.3
    inertia_kg_m2: Tuple[Tuple[float, float, float], ...] = (
        (0.0012, 0.0, 0.0), (0.0, 0.0012, 0.0), (0.0, 0.0, 0.0012))
    gravity_m_s2: float = 9.81
    wing: WingParams = field(default_factory=WingParams)
    aero: AeroParams = field(default_factory=AeroParams)

    def __post_init__(self) -> None:
        _finite('vehicle.mass_kg', self.mass_kg, positive=True, hi=1e4)
        _finite('vehicle.gravity_m_s2', self.gravity_m_s2, nonneg=True, hi=100.0)
        try:
            inertia = np.asarray(self.inertia_kg_m2, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f'vehicle.inertia_kg_m2 = {self.inertia_kg_m2!r} is not numeric')
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ValueError('vehicle.inertia_kg_m2 must be a 3x3 matrix or 3 principal '
                             f'moments, got {self.inertia_kg_m2!r}')
        if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-15):
            raise ValueError('vehicle.inertia_kg_m2 must be symmetric')
        if np.min(np.linalg.eigvalsh(inertia)) <= 0.0:
            raise ValueError('vehicle.inertia_kg_m2 must be positive definite')
        object.__setattr__(self, 'inertia_kg_m2', tuple(tuple(float(v) for v in row)
                                                        for row in inertia))

    @property
    def inertia(self) -> np.ndarray:
        """I_b as a (3, 3) array [kg m^2], body FRD."""
        return np.array(self.inertia_kg_m2)


@dataclass(frozen=True)
class JointLimits:
    """Joint angle limits [rad] (lower, upper) per joint kind, same for both wings.

    A command beyond a limit is clamped, as a saturating actuator would do.
    """

    flap_rad: Tuple[float, float] = (math.radians(-90.0), math.radians(90.0))
    pitch_rad: Tuple[float, float] = (math.radians(-90.0), math.radians(90.0))
    lead_lag_rad: Tuple[float, float] = (math.radians(-60.0), math.radians(60.0))
    wing_fold_rad: Tuple[float, float] = (math.radians(-150.0), math.radians(150.0))

    def __post_init__(self) -> None:
        for n in ('flap_rad', 'pitch_rad', 'lead_lag_rad', 'wing_fold_rad'):
            lo, hi = getattr(self, n)
            _finite(f'joints.{n}[0]', lo)
            _finite(f'joints.{n}[1]', hi)
            if not lo < hi:
                raise ValueError(f'joints.{n} = ({lo}, {hi}): the lower limit must be below '
                                 'the upper one')

    def arrays(self) -> Tuple[np.ndarray, np.ndarray]:
        """(lower, upper) arrays [rad] in JOINT_NAMES_TWO_SEGMENT order, shape (8,)."""
        kinds = (self.flap_rad, self.pitch_rad, self.lead_lag_rad) * 2 + (self.wing_fold_rad,) * 2
        lo = np.array([k[0] for k in kinds])
        hi = np.array([k[1] for k in kinds])
        return lo, hi


@dataclass(frozen=True)
class ActuatorParams:
    """Optional servo model: first-order lag of bandwidth_rad_s with a rate limit.

    joint_rate = clip(bandwidth * (commanded(t) - joint), -rate_limit, +rate_limit).
    With enabled = False the joints follow the command exactly (position + velocity
    extrapolation from the command's stamp).
    """

    enabled: bool = False
    bandwidth_rad_s: float = 200.0
    rate_limit_rad_s: float = 60.0

    def __post_init__(self) -> None:
        _finite('actuator.bandwidth_rad_s', self.bandwidth_rad_s, positive=True, hi=1e5)
        _finite('actuator.rate_limit_rad_s', self.rate_limit_rad_s, positive=True, hi=1e5)


@dataclass(frozen=True)
class InitialState:
    """Initial rigid-body state: NED position [m], body FRD velocity [m/s],
    Euler angles roll/pitch/yaw [rad] (ZYX), body rates [rad/s]."""

    position_ned_m: Tuple[float, float, float] = (0.0, 0.0, -50.0)
    velocity_body_m_s: Tuple[float, float, float] = (5.0, 0.0, 0.0)
    euler_rad: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    omega_body_rad_s: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for n in ('position_ned_m', 'velocity_body_m_s', 'euler_rad', 'omega_body_rad_s'):
            object.__setattr__(self, n, _vec3(f'initial_state.{n}', getattr(self, n)))


@dataclass(frozen=True)
class SimOptions:
    """Integrator and terminal-event settings.

    step_s: fixed RK4 step h [s]. ground_altitude_m: the altitude floor (altitude = -z_NED);
    crossing it ends the run ('hit the ground'). max_speed_m_s / max_rate_rad_s: beyond
    these the run is declared diverged.
    """

    step_s: float = 1e-3
    ground_altitude_m: float = 0.0
    max_speed_m_s: float = 200.0
    max_rate_rad_s: float = 500.0

    def __post_init__(self) -> None:
        _finite('sim.step_s', self.step_s, positive=True, hi=0.05, lo=1e-6)
        _finite('sim.ground_altitude_m', self.ground_altitude_m)
        _finite('sim.max_speed_m_s', self.max_speed_m_s, positive=True)
        _finite('sim.max_rate_rad_s', self.max_rate_rad_s, positive=True)


@dataclass(frozen=True)
class VehicleConfig:
    """Everything config/vehicle.yaml describes."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    joints: JointLimits = field(default_factory=JointLimits)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    initial_state: InitialState = field(default_factory=InitialState)
    sim: SimOptions = field(default_factory=SimOptions)

    def replace(self, **kw) -> 'VehicleConfig':
        """A copy with top-level fields replaced (dataclasses.replace)."""
        return replace(self, **kw)


# ---------------------------------------------------------------- YAML


def _take(section: Mapping[str, Any], where: str, known: set) -> dict:
    if section is None:
        return {}
    if not isinstance(section, Mapping):
        raise ValueError(f'{where} must be a mapping, got {type(section).__name__}')
    unknown = set(section) - known
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {sorted(unknown)}; accepted: {sorted(known)}')
    return dict(section)


def _deg_pair(name: str, v: Any) -> Tuple[float, float]:
    try:
        lo, hi = v
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {v!r} must be [lower, upper] in degrees')
    return (math.radians(_finite(name, lo)), math.radians(_finite(name, hi)))


def vehicle_config_from_dict(data: Mapping[str, Any]) -> VehicleConfig:
    """Build a :class:`VehicleConfig` from the YAML structure of config/vehicle.yaml.

    Missing keys take the defaults; unknown keys are refused (a typo must not pass silently).
    """
    data = _take(data or {}, 'vehicle config', {'vehicle', 'wing', 'aero', 'joints', 'actuator',
                                                'initial_state', 'sim'})
    w = _take(data.get('wing'), 'wing', {
        'span_m', 'chord_m', 'chord_law', 'taper_ratio', 'n_elements', 'stroke_plane_angle_deg',
        'root_offset_m', 'two_segment', 'fold_joint_radius_m'})
    if 'stroke_plane_angle_deg' in w:
        w['stroke_plane_angle_rad'] = math.radians(
            _finite('wing.stroke_plane_angle_deg', w.pop('stroke_plane_angle_deg')))
    if 'two_segment' in w:
        w['two_segment'] = bool(w['two_segment'])
    wing = WingParams(**w)

    a = _take(data.get('aero'), 'aero', {'enabled', 'air_density_kg_m3', 'x0_hat',
                                         'rotational_lift', 'c_l0', 'c_m0', 'c_m_alpha', 'c_n0',
                                         'dickinson'})
    if 'dickinson' in a:
        dk = _take(a['dickinson'], 'aero.dickinson', {
            'cl_offset', 'cl_amplitude', 'cl_alpha_factor', 'cl_phase_deg', 'cd_offset',
            'cd_amplitude', 'cd_alpha_factor', 'cd_phase_deg', 'source'})
        for k in ('cl_phase_deg', 'cd_phase_deg'):
            if k in dk:
                dk[k.replace('_deg', '_rad')] = math.radians(_finite(f'aero.dickinson.{k}',
                                                                     dk.pop(k)))
        a['dickinson'] = DickinsonCoefficients(**dk)
    for k in ('enabled', 'rotational_lift'):
        if k in a:
            a[k] = bool(a[k])
    aero = AeroParams(**a)

    v = _take(data.get('vehicle'), 'vehicle', {'mass_kg', 'inertia_kg_m2', 'gravity_m_s2'})
    vehicle = VehicleParams(wing=wing, aero=aero, **v)

    j = _take(data.get('joints'), 'joints', {'flap_limits_deg', 'pitch_limits_deg',
                                             'lead_lag_limits_deg', 'wing_fold_limits_deg'})
    joints = JointLimits(**{k.replace('_limits_deg', '_rad'): _deg_pair(f'joints.{k}', val)
                            for k, val in j.items()})
    act = ActuatorParams(**_take(data.get('actuator'), 'actuator',
                                 {'enabled', 'bandwidth_rad_s', 'rate_limit_rad_s'}))
    s0 = _take(data.get('initial_state'), 'initial_state', {
        'position_ned_m', 'velocity_body_m_s', 'euler_deg', 'omega_body_rad_s'})
    init = _initial_state_from(s0)
    sim = SimOptions(**_take(data.get('sim'), 'sim', {'step_s', 'ground_altitude_m',
                                                      'max_speed_m_s', 'max_rate_rad_s'}))
    return VehicleConfig(vehicle=vehicle, joints=joints, actuator=act, initial_state=init,
                         sim=sim)


def _initial_state_from(s0: dict, base: Optional[InitialState] = None) -> InitialState:
    s0 = dict(s0)
    if 'euler_deg' in s0:
        s0['euler_rad'] = tuple(math.radians(x) for x in _vec3('initial_state.euler_deg',
                                                               s0.pop('euler_deg')))
    return replace(base, **s0) if base is not None else InitialState(**s0)


def scenario_initial_state(path: Optional[str], default: InitialState) -> InitialState:
    """The ``initial_state`` section of a scenario file (config/scenarios/*.yaml: keys
    ``position_ned_m``, ``velocity_body_m_s``, ``euler_deg``, ``omega_body_rad_s``, each
    optional) on top of ``default``; ``default`` itself for an empty path or a scenario
    without one. ValueError names the file and what is wrong."""
    if not path:
        return default
    import yaml
    p = Path(path)
    if not p.is_file():
        raise ValueError(f'scenario file {str(p)!r} does not exist')
    try:
        with open(p, 'r', encoding='utf-8') as f:
            data = yaml.safe_load(f) or {}
    except yaml.YAMLError as e:
        raise ValueError(f'{p}: not valid YAML: {e}') from None
    if not isinstance(data, Mapping):
        raise ValueError(f'{p}: a scenario is a mapping (name, duration_s, initial_state, ...)')
    try:
        s0 = _take(data.get('initial_state'), 'initial_state', {
            'position_ned_m', 'velocity_body_m_s', 'euler_deg', 'omega_body_rad_s'})
        return _initial_state_from(s0, default)
    except ValueError as e:
        raise ValueError(f'{p}: {e}') from None


def default_vehicle_config_path() -> Optional[Path]:
    """config/vehicle.yaml: the repository's (via $CPG_FLIGHT_ROOT or the source tree),
    else the installed package share copy; None if neither exists."""
    import os
    candidates = []
    root = os.environ.get('CPG_FLIGHT_ROOT')
    if root:
        candidates.append(Path(root) / 'config' / 'vehicle.yaml')
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidates.append(parent / 'config' / 'vehicle.yaml')
        if (parent / '.git').exists():
            break
    try:  # an installed package's share copy (no ROS client library needed)
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('cpg_flight_sim')) / 'config'
                          / 'vehicle.yaml')
    except Exception:  # noqa: BLE001 - not installed, or no ament index
        pass
    for c in candidates:
        if c.is_file():
            return c
    return None


def load_vehicle_config(path: Optional[str] = None) -> VehicleConfig:
    """Read config/vehicle.yaml (or ``path``) into a validated :class:`VehicleConfig`.

    The file may hold the sections at top level or under a single key ``vehicle_config``.
    """
    import yaml
    p = Path(path) if path else default_vehicle_config_path()
    if p is None:
        raise ValueError('no vehicle config file given and config/vehicle.yaml not found')
    if not p.is_file():
        raise ValueError(f'vehicle config file {str(p)!r} does not exist')
    with open(p, 'r', encoding='utf-8') as f:
        data = yaml.safe_load(f) or {}
    if isinstance(data, Mapping) and set(data) == {'vehicle_config'}:
        data = data['vehicle_config']
    try:
        return vehicle_config_from_dict(data)
    except ValueError as e:
        raise ValueError(f'{p}: {e}') from None
