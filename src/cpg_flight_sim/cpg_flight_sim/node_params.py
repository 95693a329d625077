"""flight_sim_node's parameters: their declaration (descriptors), their validation, and
what the node reads from them (:class:`NodeSettings`, :func:`build_simulation`).

Only :func:`declare` touches the node (``declare_parameter``/``get_parameter``); the rest
is plain values in, plain values out (no rclpy): the on-set check refuses exactly what
:func:`check` and :func:`on_set_reason` say, with their reason.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Dict, Optional

from cpg_node_common.descriptors import described, float_range, int_range
import numpy as np

from .disturbances import (SENSOR_NAMES, SENSOR_TERMS, SENSOR_UNITS, sensor_param_name,
                           sensor_params_from, WIND_NAMES, wind_params_from)
from .params import (ActuatorParams, InitialState, JOINT_NAMES, JOINT_NAMES_TWO_SEGMENT,
                     load_vehicle_config, scenario_initial_state)
from .sensors import CHANNELS as SENSOR_CHANNELS, LIMITS as SENSOR_LIMITS, SensorModel
from .simulator import ImuNoise, Simulator

PUB_STREAMS = ('odom', 'imu', 'wrench', 'wingtips', 'clock', 'tf', 'wind')
# Changes to these rebuild the simulator (reset to t = 0): read-only while flying.
REBUILD = {*WIND_NAMES, *SENSOR_NAMES, 'vehicle_config', 'step_s', 'actuator_enabled',
           'actuator_bandwidth_rad_s', 'actuator_rate_limit_rad_s', 'imu_gyro_noise_std_rad_s',
           'imu_accel_noise_std_m_s2', 'noise_seed', 'initial_position_ned_m',
           'initial_velocity_body_m_s', 'initial_euler_deg', 'initial_omega_body_rad_s',
           'hold_attitude'}
READ_ONLY = {'pacing', 'scenario_file'}


def declare(node) -> list:
    """Declare every parameter of flight_sim_node on `node`, with its descriptor; the names,
    in declaration order. The vehicle config and the scenario are read on the way (their
    values are the defaults of the parameters after them): a ValueError names a bad one."""
    names = []

    def d(name, value, descriptor):
        names.append(name)
        return node.declare_parameter(name, value, descriptor)
    d('vehicle_config', '', described(
        "vehicle YAML (config/vehicle.yaml layout); '' = the repository's/installed "
        'config/vehicle.yaml'))
    path = node.get_parameter('vehicle_config').value
    try:
        cfg = load_vehicle_config(path or None)
    except ValueError as exc:
        raise ValueError(f'vehicle_config: {exc}') from None
    d('scenario_file', '', described(
        "scenario YAML (config/scenarios/); its initial_state is the default of the "
        "initial_* parameters (a params file or -p still wins); '' = the vehicle "
        "config's initial state", read_only=True))
    try:
        init = scenario_initial_state(node.get_parameter('scenario_file').value,
                                      cfg.initial_state)
    except ValueError as exc:
        raise ValueError(f'scenario_file: {exc}') from None
    d('step_s', float(cfg.sim.step_s), float_range(
        'RK4 step h [s]; a whole number of nanoseconds; must divide every publish period '
        'and the command period (default: vehicle config sim.step_s)', 1e-5, 0.01))
    d('pacing', 'lockstep', described("'lockstep' (deterministic) or 'realtime' (wall clock "
                                  'x real_time_factor)', read_only=True))
    d('required_subscribers', [''], described(
        "lockstep: publish nothing and do not start until each listed output has that "
        "many matched subscribers, as 'topic=N' (e.g. 'odom=2'), and joint_commands=N "
        "that many matched publishers; [''] = start at once. A recorder then holds the "
        'flight from t = 0 and no first command is lost', read_only=True))
    pacing = node.get_parameter('pacing').value
    d('single_writer', pacing == 'lockstep', described(
        'accept joint_commands from the first writer only (while it lives); a second '
        'writer is reported on /diagnostics either way (default: on in lockstep)'))
    d('publish_state_on_wait', False, described(
        'lockstep: a wait longer than 20 ms (wall) also publishes odom, imu and /clock '
        'at the time waited at where they are not due, for a consumer whose tick is off '
        'their publish grid (a controller period not a multiple of the odom period). '
        'Where waits fall depends on the machine, so these extra samples do too; off '
        '(the default), a consumer must tick on the grid'))
    d('real_time_factor', 1.0, float_range('realtime pacing: simulated s per wall s',
                                           0.01, 100.0))
    d('lockstep_real_time_factor', 0.0, float_range(
        'lockstep: at most this many simulated s per wall s (slow motion: the same '
        'flight, slower); 0 = as fast as the loop allows', 0.0, 100.0))
    for name, default, what in (('odom_rate_hz', 100.0, 'odom'), ('imu_rate_hz', 100.0,
                                                                   'imu'),
                                ('wrench_rate_hz', 100.0, 'aero_wrench'),
                                ('wingtips_rate_hz', 100.0, 'wingtips, wingtips_world'),
                                ('clock_rate_hz', 100.0, '/clock'),
                                ('tf_rate_hz', 100.0, '/tf, joint_states, '
                                 'aero_wrench_right, aero_wrench_left'),
                                ('wind_rate_hz', 100.0, 'wind (only while the wind is '
                                 'on)')):
        d(name, default, float_range(
            f'publish rate of {what} in simulated time [Hz]; 0 = off; 1/(rate h) must be '
            'a whole number', 0.0, 1e5))
    d('diagnostics_period_s', 1.0, float_range('period of /diagnostics (wall clock) [s]',
                                               0.05, 60.0))
    d('input_timeout_s', 2.0, float_range(
        'lockstep: wall-clock wait for joint_commands before it is reported [s]',
        0.01, 3600.0))
    d('lockstep_on_timeout', 'wait', described(
        "lockstep, after input_timeout_s: 'wait' (stay deterministic) or 'continue' "
        '(run on with the held command at the wall clock rate)'))
    d('command_timeout_s', 0.1, float_range(
        'realtime watchdog: commands older than this (wall) put the wings in the safe '
        'state [s]', 0.001, 60.0))
    d('max_command_lead_s', 1.0, float_range(
        'a command stamped more than this ahead of its time reference and of the '
        'newest accepted stamp is refused (stamp_ahead): one such stamp, accepted, '
        'would make every real command after it "stamped backwards". Reference: the '
        'simulated time; in realtime pacing, whichever of it and the system clock is '
        'nearer the stamp [s]', 0.05, 3600.0))
    d('safe_joint_positions_deg', [0.0] * 6, described(
        'safe wing state (6 or 8 joint angles, architecture order) [deg]: watchdog '
        'target and the command before the first one'))
    d('actuator_enabled', bool(cfg.actuator.enabled), described(
        'servo model (first-order lag + rate limit) between command and joint'))
    d('actuator_bandwidth_rad_s', float(cfg.actuator.bandwidth_rad_s), float_range(
        'servo model bandwidth [rad/s]', 0.1, 1e5))
    d('actuator_rate_limit_rad_s', float(cfg.actuator.rate_limit_rad_s), float_range(
        'servo model rate limit [rad/s]', 0.01, 1e5))
    d('imu_gyro_noise_std_rad_s', 0.0, float_range('IMU rate noise std [rad/s]', 0.0, 10.0))
    d('imu_accel_noise_std_m_s2', 0.0, float_range('IMU specific-force noise std [m/s^2]',
                                                   0.0, 100.0))
    d('noise_seed', 0, int_range('seed of the IMU noise generator', 0, 2 ** 31 - 1))
    arr = None
    d('initial_position_ned_m', list(init.position_ned_m), described(
        'initial c.g. position, world NED [m] (default: vehicle config)', ptype=arr))
    d('initial_velocity_body_m_s', list(init.velocity_body_m_s), described(
        'initial velocity, body FRD [m/s]', ptype=arr))
    d('initial_euler_deg', [math.degrees(a) for a in init.euler_rad], described(
        'initial roll, pitch, yaw (aerospace ZYX, NED) [deg]', ptype=arr))
    d('initial_omega_body_rad_s', list(init.omega_body_rad_s), described(
        'initial body rate, FRD [rad/s]', ptype=arr))
    d('hold_attitude', False, described('freeze the attitude (forces-only runs)'))
    # Wind (cpg_flight_sim.wind; docs/robustness.md): off by default.
    d('wind_steady_enu_m_s', [0.0, 0.0, 0.0], described(
        'steady wind, world ENU (east, north, up) [m/s], the velocity of the air'))
    d('wind_turbulence', 'none', described(
        "Dryden turbulence (MIL-F-8785C low altitude): 'none', 'light', 'moderate', "
        "'severe' (W20 = 15, 30, 45 kt)"))
    d('wind_turbulence_w20_m_s', 0.0, float_range(
        'W20, the wind speed 20 ft above ground setting the turbulence intensity '
        '(sigma_w = 0.1 W20) [m/s]; 0 = the level of wind_turbulence', 0.0, 50.0))
    d('wind_turbulence_airspeed_m_s', 5.0, float_range(
        "airspeed V turning the Dryden spatial spectra into time (frozen turbulence) "
        '[m/s]: the vehicle\'s flight speed', 0.1, 100.0))
    d('wind_turbulence_altitude_m', 50.0, float_range(
        'altitude of the Dryden scale lengths and intensities [m] (clamped to 10-1000 ft)',
        0.0, 10000.0))
    d('wind_turbulence_heading_deg', 0.0, float_range(
        'compass heading (clockwise from north) of the turbulence u axis where the '
        'steady wind has no horizontal part [deg]', -360.0, 360.0))
    d('wind_seed', 0, int_range('seed of the turbulence stream', 0, 2 ** 31 - 1))
    d('wind_gusts', [0.0], described(
        '1-cosine gusts, 5 numbers each: start [s], duration [s], amplitude east, north, '
        'up [m/s] (w = A/2 (1 - cos(2 pi (t - t0)/T)) for t0 <= t <= t0 + T); [0.0] = '
        'none', ptype=arr))
    # Sensor model of odom and imu (cpg_flight_sim.sensors): off by default.
    for c in SENSOR_CHANNELS:
        unit, what = SENSOR_UNITS[c]
        for t, _, text in SENSOR_TERMS:
            d(sensor_param_name(c, t), 0.0, float_range(
                f'{what}: {text} [{unit.replace("_", "/", 1)}'
                + ('/sqrt(s)' if t == 'walk' else '') + ']', 0.0, SENSOR_LIMITS[c]))
    d('sensor_delay_s', 0.0, float_range(
        'odom/imu delivered this late (the state sampled then, stamped now) [s]; a whole '
        'number of odom periods', 0.0, 1.0))
    d('sensor_seed', 0, int_range('seed of the sensor noise stream', 0, 2 ** 31 - 1))
    d('world_frame_id', 'odom', described('frame_id of the world (ENU)'))
    d('body_frame_id', 'base_link', described('frame_id of the body (FLU)'))
    d('realtime_deadline_s', 0.001, float_range(
        'realtime: a step whose state is ready later than this after its due wall time '
        'is a deadline miss (default one 1 kHz step) [s]', 1e-5, 1.0))
    d('max_steps_per_callback', 2000, int_range(
        'lockstep/realtime: most steps integrated in one callback', 1, 1000000))
    return names


def check(vals) -> Optional[str]:
    """Why the parameter values `vals` (name -> value, every parameter) are unacceptable,
    or None."""
    try:
        cfg = load_vehicle_config(vals['vehicle_config'] or None)
    except ValueError as exc:
        return f'vehicle_config: {exc}'
    h = float(vals['step_s'])
    h_ns = round(h * 1e9)
    if abs(h_ns - h * 1e9) > 1e-3 or h_ns <= 0:
        return f'step_s = {h} must be a whole number of nanoseconds'
    for s in PUB_STREAMS:
        rate = float(vals[f'{s}_rate_hz'])
        if rate == 0.0:
            continue
        n = 1.0 / (rate * h) if rate * h > 0.0 else math.inf
        if not math.isfinite(n) or n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6:
            return (f'{s}_rate_hz = {rate:g}: the step rate {1 / h:g} Hz must be a whole '
                    f'multiple of it (accepted: {1 / h:g} / n Hz, or 0 = off)')
    if vals['pacing'] not in ('lockstep', 'realtime'):
        return f"pacing = {vals['pacing']!r}: accepted 'lockstep' or 'realtime'"
    if vals['lockstep_on_timeout'] not in ('wait', 'continue'):
        return (f"lockstep_on_timeout = {vals['lockstep_on_timeout']!r}: accepted 'wait' "
                "or 'continue'")
    safe = list(vals['safe_joint_positions_deg'])
    n_j = 8 if cfg.vehicle.wing.two_segment else 6
    if len(safe) not in (6, n_j) or not all(math.isfinite(v) for v in safe):
        return (f'safe_joint_positions_deg must be {n_j} finite angles (or 6 with the fold '
                f'joints at 0), got {safe}')
    for n in ('initial_position_ned_m', 'initial_velocity_body_m_s', 'initial_euler_deg',
              'initial_omega_body_rad_s'):
        v = list(vals[n])
        if len(v) != 3 or not all(math.isfinite(a) for a in v):
            return f'{n} must be 3 finite numbers, got {v}'
    try:
        ActuatorParams(enabled=bool(vals['actuator_enabled']),
                       bandwidth_rad_s=vals['actuator_bandwidth_rad_s'],
                       rate_limit_rad_s=vals['actuator_rate_limit_rad_s'])
        init = initial_from(vals)
        alt = -init.position_ned_m[2]
        if alt < cfg.sim.ground_altitude_m:
            return (f'initial_position_ned_m: altitude {alt:g} m is below the ground '
                    f'floor {cfg.sim.ground_altitude_m:g} m (NED z is down: use z < 0)')
    except ValueError as exc:
        return str(exc)
    for f in ('world_frame_id', 'body_frame_id'):
        if not vals[f]:
            return f'{f} must not be empty'
    try:
        wind_params_from(vals)
        sensors = sensor_params_from(vals)
    except ValueError as exc:
        return str(exc)
    if sensors.enabled:
        odom, imu = float(vals['odom_rate_hz']), float(vals['imu_rate_hz'])
        if odom <= 0.0 or imu not in (0.0, odom):
            return ('the sensor model samples once per odom period and both odom and imu '
                    f'carry that sample: odom_rate_hz (= {odom:g}) must be > 0 and '
                    f'imu_rate_hz (= {imu:g}) equal to it or 0')
        try:
            sensors.delay_samples(1.0 / odom)
        except ValueError as exc:
            return str(exc)
    return None


def initial_from(vals) -> InitialState:
    return InitialState(position_ned_m=tuple(vals['initial_position_ned_m']),
                        velocity_body_m_s=tuple(vals['initial_velocity_body_m_s']),
                        euler_rad=tuple(math.radians(a) for a in vals['initial_euler_deg']),
                        omega_body_rad_s=tuple(vals['initial_omega_body_rad_s']))


def on_set_reason(changes: dict, vals: dict, sim: Optional[Simulator]) -> Optional[str]:
    """Why a SetParameters of `changes` (this node's names -> new values) is refused, or
    None: read-only names, a rebuild while flying (`sim` has started and not ended), then
    :func:`check` of every value with the changes (`vals`)."""
    for n in changes:
        if n in READ_ONLY:
            return f'{n} is read-only (set it at start-up)'
    rebuild = sorted(set(changes) & REBUILD)
    if rebuild and sim is not None and sim.k > 0 and not sim.terminated:
        return (f'{", ".join(rebuild)}: read-only while flying (t = {sim.t:.3f} s): '
                'a change rebuilds the simulator, which would restart the flight at t = 0 '
                'under the running CPG and controller; set it before the flight starts '
                'or restart the node with the new value')
    return check(vals)


@dataclass(frozen=True)
class NodeSettings:
    """What the node runs by, from checked parameter values (:meth:`from_values`)."""

    pacing: str
    single_writer: bool
    state_on_wait: bool
    rtf: float                  # realtime: simulated s per wall s
    lockstep_rtf: float         # lockstep: at most this (0 = no cap)
    input_timeout_s: float
    on_timeout: str             # lockstep: 'wait' or 'continue'
    cmd_timeout_s: float
    max_lead_ns: int
    deadline_s: float
    max_steps: int
    world_frame: str
    body_frame: str
    diag_period_s: float
    every: Dict[str, int]       # stream -> publish every n-th step (0 = off)
    safe: np.ndarray            # (8,) safe joint angles [rad]

    @classmethod
    def from_values(cls, vals) -> 'NodeSettings':
        h = float(vals['step_s'])
        every = {}
        for s in PUB_STREAMS:
            rate = float(vals[f'{s}_rate_hz'])
            every[s] = 0 if rate == 0.0 else int(round(1.0 / (rate * h)))
        safe = np.radians(np.asarray(vals['safe_joint_positions_deg'], dtype=float))
        return cls(
            pacing=vals['pacing'], single_writer=bool(vals['single_writer']),
            state_on_wait=bool(vals['publish_state_on_wait']),
            rtf=float(vals['real_time_factor']),
            lockstep_rtf=float(vals['lockstep_real_time_factor']),
            input_timeout_s=float(vals['input_timeout_s']),
            on_timeout=vals['lockstep_on_timeout'],
            cmd_timeout_s=float(vals['command_timeout_s']),
            max_lead_ns=round(float(vals['max_command_lead_s']) * 1e9),
            deadline_s=float(vals['realtime_deadline_s']),
            max_steps=int(vals['max_steps_per_callback']),
            world_frame=vals['world_frame_id'], body_frame=vals['body_frame_id'],
            diag_period_s=float(vals['diagnostics_period_s']), every=every,
            safe=np.concatenate([safe, np.zeros(8 - safe.shape[0])]))


@dataclass(frozen=True)
class Simulation:
    """The simulator built from the parameters, and the joint layout of its vehicle."""

    sim: Simulator
    sensor: Optional[SensorModel]   # the sensor model of odom and imu, None when off
    h_ns: int
    two_segment: bool
    names: tuple                    # joint names, architecture order
    lo: np.ndarray                  # joint limits [rad]
    hi: np.ndarray


def build_simulation(vals) -> Simulation:
    """The simulator of checked parameter values `vals` (at t = 0)."""
    cfg = load_vehicle_config(vals['vehicle_config'] or None)
    act = ActuatorParams(enabled=bool(vals['actuator_enabled']),
                         bandwidth_rad_s=vals['actuator_bandwidth_rad_s'],
                         rate_limit_rad_s=vals['actuator_rate_limit_rad_s'])
    cfg = cfg.replace(actuator=act, initial_state=initial_from(vals))
    h = float(vals['step_s'])
    h_ns = int(round(h * 1e9))
    noise = ImuNoise(float(vals['imu_gyro_noise_std_rad_s']),
                     float(vals['imu_accel_noise_std_m_s2']))
    sim = Simulator(cfg, step_s=h_ns * 1e-9, hold_attitude=bool(
        vals['hold_attitude']), imu_noise=noise,
        rng=np.random.default_rng(int(vals['noise_seed'])), wind=wind_params_from(vals))
    sensors = sensor_params_from(vals)
    sensor = SensorModel(sensors, 1.0 / float(vals['odom_rate_hz'])) \
        if sensors.enabled else None
    two = cfg.vehicle.wing.two_segment
    lo, hi = cfg.joints.arrays()
    return Simulation(sim, sensor, h_ns, two, JOINT_NAMES_TWO_SEGMENT if two else JOINT_NAMES,
                      lo, hi)
