"""The closed loop in one process: controller, CPG network and simulator cores composed.

No ROS: the three cores are called in the schedule of docs/architecture.md, so the
flight is the one the three nodes fly over topics in lockstep:

    for each control tick t_c = n T_c:
        state(t_c) -> odometry numbers (ENU/FLU, the simulator node's conversion)
                   -> VehicleState (NED/FRD, the controller node's conversion)
        command = controller.update(...)           (settings of the scenario at t_c)
        cpg.set_parameters(command)
        for each CPG step t in [t_c, t_c + T_c): (position, velocity) at t; cpg.step()
        sim.run_schedule(those commands)            (each held from its stamp)

The odometry round trip through the ROS frames is kept on purpose: the numbers
the controller sees are then the same bits the controller node computes from an
Odometry message.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from cpg_controller.controller import ControllerSettings, CpgCommand, FlightController
from cpg_controller.ros_frames import odometry_arrays_to_state
from cpg_controller.scenario import Scenario
from cpg_flight_sim import frames
from cpg_flight_sim.params import (JOINT_NAMES, JOINT_NAMES_TWO_SEGMENT, InitialState,
                                   VehicleConfig)
from cpg_flight_sim.simulator import Simulator
from cpg_network.graph import configuration_a
from cpg_network.network import CpgNetwork, CpgParameters

from .flightlog import FlightLog


def initial_state_from_scenario(values: dict, base: InitialState | None = None) -> InitialState:
    """InitialState from a scenario's `initial_state` mapping (keys as in vehicle.yaml)."""
    base = base or InitialState()
    known = {'position_ned_m', 'velocity_body_m_s', 'euler_deg', 'omega_body_rad_s'}
    unknown = set(values) - known
    if unknown:
        raise ValueError(f'initial_state: unknown keys {sorted(unknown)}; accepted: '
                         f'{sorted(known)}')
    euler = values.get('euler_deg')
    return InitialState(
        position_ned_m=values.get('position_ned_m', base.position_ned_m),
        velocity_body_m_s=values.get('velocity_body_m_s', base.velocity_body_m_s),
        euler_rad=tuple(math.radians(e) for e in euler) if euler is not None
        else base.euler_rad,
        omega_body_rad_s=values.get('omega_body_rad_s', base.omega_body_rad_s))


def command_to_cpg_parameters(command: CpgCommand, base: CpgParameters) -> CpgParameters:
    """The controller's command as the CPG core's parameters (what the CPG node does)."""
    return base.updated(
        frequency_hz=command.frequency_hz, sigma=command.sigma,
        split_cycle_delta_rad_s=command.split_cycle_delta_rad_s,
        coupling_gain=command.coupling_gain, convergence_rate=command.convergence_rate,
        synchronized_ramp_s=command.synchronized_ramp_s,
        amplitudes_rad=command.amplitudes_rad, biases_rad=command.biases_rad,
        phase_offsets_rad=command.phase_offsets_rad)


# A scenario's command_path -> the simulator's interpolation between command points.
INTERPOLATION = {'trajectory': 'hermite', 'joint_state': 'hold'}
# The command path of loops whose scenario names none (see `command_path`).
_DEFAULT_PATH = ['joint_state']


def default_command_path() -> str:
    """The command path of loops that name none here (see `command_path`)."""
    return _DEFAULT_PATH[-1]


@contextlib.contextmanager
def command_path(path: str):
    """Within the block, closed loops without a path of their own (no LoopOptions
    interpolation, no scenario `command_path`) fly `path`: 'trajectory' or 'joint_state'
    (the default, on which the trim, stability and gain tools' committed results were
    computed). A design tool uses it to design on the path its scenario will fly
    (`beat_lqr --command-path`)."""
    if path not in INTERPOLATION:
        raise ValueError(f'command path {path!r}; accepted: {", ".join(INTERPOLATION)}')
    _DEFAULT_PATH.append(path)
    try:
        yield
    finally:
        _DEFAULT_PATH.pop()


@dataclass
class LoopOptions:
    """control_period_s: the controller's period; cpg_step_s: the CPG's RK4 step (a multiple
    of the simulator's); command_interpolation: how the simulator follows the CPG's points
    between them, 'hermite' (cubic, through each period's points including its end: the
    lockstep JointTrajectory path) or 'hold' (each point extrapolated by its rate: the
    per-step JointState path, first order in the CPG step); None: the scenario's
    `command_path`, else the `command_path` block's, else 'hold'."""

    control_period_s: float = 0.01
    cpg_step_s: float = 0.001
    record_joints: bool = True
    command_interpolation: str | None = None

    def __post_init__(self):
        if self.command_interpolation not in (None, 'hermite', 'hold'):
            raise ValueError(f'command_interpolation = {self.command_interpolation!r}; '
                             "accepted: 'hermite', 'hold'")


class ClosedLoop:
    """The composed loop. Build, then `run(duration)`, or step it tick by tick.

    Args:
        scenario: the timeline (settings over time, initial state); None: fixed settings.
        settings: base controller settings (the scenario acts on top of them).
        vehicle: simulator VehicleConfig (default config/vehicle.yaml).
        network: a CpgNetwork (default configuration A with Table 1 values).
        disturbances: wind (the simulator's) and sensor models (what the controller reads,
            sampled once per control period); None or all off: still air, exact sensors.
    """

    def __init__(self, scenario: Scenario | None = None,
                 settings: ControllerSettings | None = None,
                 vehicle: VehicleConfig | None = None, network: CpgNetwork | None = None,
                 options: LoopOptions | None = None, backend: str = 'compiled',
                 disturbances=None):
        options = options or LoopOptions()
        if options.command_interpolation is None:
            path = scenario.command_path if scenario is not None else None
            path = path or default_command_path()
            options = dataclasses.replace(options, command_interpolation=INTERPOLATION[path])
        self.options = o = options
        self.scenario = scenario
        self.base_settings = settings or ControllerSettings()
        d = disturbances
        self.sim = Simulator(vehicle, backend=backend, wind=d.wind if d is not None else None)
        self._sensors = _sensor_model(d, o.control_period_s)
        self._measured = None               # (tick, state) of the last sensor sample
        if scenario is not None and scenario.initial_state:
            self.sim.reset(initial=initial_state_from_scenario(
                scenario.initial_state, self.sim.config.initial_state))
        self.controller = FlightController(self._settings_at(0.0), period_s=o.control_period_s)
        self.cpg = network if network is not None else CpgNetwork(configuration_a())
        self._cpg_base = self.cpg.parameters
        ratio = o.control_period_s / o.cpg_step_s
        self._cpg_per_tick = int(round(ratio))
        sim_ratio = o.cpg_step_s / self.sim.h
        if abs(ratio - self._cpg_per_tick) > 1e-9 or abs(sim_ratio - round(sim_ratio)) > 1e-9:
            raise ValueError(f'the control period {o.control_period_s} s must be a multiple of '
                             f'the CPG step {o.cpg_step_s} s, itself a multiple of the '
                             f'simulator step {self.sim.h} s')
        self._sim_per_cpg = int(round(sim_ratio))
        names = self.cpg.joint_names
        # A CPG with the fold oscillators drives the two-segment wing's 8 joints.
        sim_joints = JOINT_NAMES_TWO_SEGMENT if set(JOINT_NAMES_TWO_SEGMENT) <= set(names) \
            else JOINT_NAMES
        self.sim_joint_names = tuple(sim_joints)
        self._to_sim = np.array([names.index(j) for j in sim_joints])
        self.tick = 0
        self.last_command: CpgCommand | None = None
        self.event = None
        # The right flap's phase as cpg_state reports it at the last tick (t, rad): what
        # the controller node has from the CPG when it computes the next command.
        self._flap = self.cpg.joint_names.index('right_flap')
        self.flap_sample = None
        # > 0: the simulator state every trace_every steps of the last tick (last_trace).
        self.trace_every = 0
        self.last_trace = None

    # -- schedule --------------------------------------------------------------------
    def _settings_at(self, t: float) -> ControllerSettings:
        if self.scenario is None:
            return self.base_settings
        return self.scenario.settings_at(t, self.base_settings)

    @property
    def t(self) -> float:
        return self.tick * self.options.control_period_s

    def vehicle_state(self):
        """What the controller reads at this tick: the odometry (through the sensor model,
        sampled once per tick, when there is one)."""
        x = self.sim.state
        if self._sensors is not None:
            if self._measured is None or self._measured[0] != self.tick:
                self._measured = (self.tick, self._sensors.sample(x)[0])
            x = self._measured[1]
        return odometry_arrays_to_state(self.t, *frames.state_to_enu_flu(x))

    def step_tick(self):
        """One control period. Returns the command table the simulator followed."""
        o = self.options
        t = self.t
        self.controller.set_settings(self._settings_at(t))
        command = self.controller.update(self.vehicle_state(), flap_phase=self.flap_sample)
        self.last_command = command
        self.cpg.set_parameters(command_to_cpg_parameters(command, self._cpg_base))
        x = self.cpg.state[self._flap]
        self.flap_sample = (t, math.atan2(x[1], x[0]))
        # The synchronization errors as the CPG node publishes them (cpg_state): the state
        # at the tick, with the parameters that take effect there.
        self.sync_at_tick = (self.cpg.t, self.cpg.sync_errors())
        n = self._cpg_per_tick
        # The period's points, its end included (the left limit under these parameters).
        p, v = self.cpg.run(n, o.cpg_step_s)
        pos, vel = p[:, self._to_sim], v[:, self._to_sim]
        # Stamps from step counts, as the simulator computes its own time (k h): an
        # accumulated CPG time drifts (1e-12 s by 8 s), past the simulator's stamp
        # tolerance, and would shift every command by a step (the nodes stamp in ns).
        k0 = self.tick * n * self._sim_per_cpg
        cmd_t = (k0 + np.arange(n + 1) * self._sim_per_cpg) * self.sim.h
        if o.command_interpolation == 'hermite':
            trace, event = self.sim.run_schedule(cmd_t, pos, vel, n * self._sim_per_cpg,
                                                 record_every=self.trace_every,
                                                 interpolation='hermite')
        else:
            trace, event = self.sim.run_schedule(cmd_t[:n], pos[:n], vel[:n],
                                                 n * self._sim_per_cpg,
                                                 record_every=self.trace_every)
        if self.trace_every:
            self.last_trace = trace
        self.tick += 1
        if event is not None:
            self.event = event
        return cmd_t[:n], pos[:n], vel[:n]

    def run(self, duration_s: float | None = None, progress=None) -> FlightLog:
        """Fly for duration_s (default: the scenario's) and return the FlightLog."""
        duration = duration_s if duration_s is not None else (
            self.scenario.duration_s if self.scenario is not None else 10.0)
        n_ticks = int(round(duration / self.options.control_period_s))
        rec = _Recorder(self)
        rec.body(self)
        for k in range(n_ticks):
            cmd = self.step_tick()
            rec.tick(self, cmd)
            if self.event is not None:
                break
            if progress is not None and k % 100 == 0:
                progress(self.t, duration)
        return rec.log(self)

    # -- full state (for Floquet and regions of attraction) --------------------------
    def get_full_state(self):
        return (self.sim.state, self.sim.actuator_state, self.cpg.state.copy(),
                self.cpg.t, dataclasses.replace(self.controller.state), self.tick)


def _sensor_model(disturbances, period_s):
    """The SensorModel of `disturbances` sampled every period_s, or None (exact sensors)."""
    if disturbances is None or not disturbances.sensors.enabled:
        return None
    from cpg_flight_sim.sensors import SensorModel
    return SensorModel(disturbances.sensors, period_s)


class _Recorder:
    """Collects the loop's series at the control rate (joints at the CPG rate)."""

    def __init__(self, loop: ClosedLoop):
        self.t, self.x = [], []
        self.jt, self.jp, self.jv = [], [], []
        self.pt, self.freq, self.sigma, self.d32, self.asym, self.dll = [], [], [], [], [], []
        self.sync, self.st = [], []
        self.jpos, self.jrate = [], []
        self.record_joints = loop.options.record_joints

    def body(self, loop: ClosedLoop):
        """The state and the joints at the tick; the wrench and wingtips there are computed
        from them once, at the end (`Simulator.outputs_along`)."""
        self.t.append(loop.t)
        self.x.append(loop.sim.state)
        jp, jr = loop.sim.joints()
        self.jpos.append(jp)
        self.jrate.append(jr)

    def tick(self, loop: ClosedLoop, cmd):
        c = loop.last_command
        t_c = loop.t - loop.options.control_period_s
        self.pt.append(t_c)
        self.freq.append(c.frequency_hz)
        self.sigma.append(c.sigma)
        o = c.phase_offsets_rad
        self.d32.append(o[('right_lead_lag', 'right_flap')] - o[('right_pitch', 'right_flap')])
        self.asym.append(0.5 * (o[('left_pitch', 'left_flap')] - o[('right_pitch', 'right_flap')]))
        a = c.amplitudes_rad
        self.dll.append(0.5 * (a['right_lead_lag'] - a['left_lead_lag']))
        st, sync = loop.sync_at_tick
        self.sync.append(sync)
        self.st.append(st)
        if self.record_joints:
            self.jt.append(cmd[0])
            self.jp.append(cmd[1])
            self.jv.append(cmd[2])
        self.body(loop)

    def log(self, loop: ClosedLoop) -> FlightLog:
        x = np.array(self.x)
        t = np.array(self.t)
        from cpg_flight_sim.simulator import euler_from_state
        euler = np.array([euler_from_state(s) for s in x])
        steps = np.rint(t / loop.sim.h).astype(np.int64) if loop.sim.wind is not None else None
        wf, wm, tips_b, tips_w = loop.sim.outputs_along(x, np.array(self.jpos),
                                                        np.array(self.jrate), steps=steps)
        g = loop.cpg.graph
        events = []
        if loop.scenario is not None:
            events = [(e.t, e.label) for e in loop.scenario.events]
        return FlightLog(
            t=t, position_ned=x[:, 0:3], velocity_body=x[:, 3:6], euler=euler,
            rates_body=x[:, 10:13],
            joint_t=np.concatenate(self.jt) if self.jt else np.zeros(0),
            joint_names=loop.sim_joint_names,
            joint_position=np.concatenate(self.jp) if self.jp else np.zeros((0, 6)),
            joint_velocity=np.concatenate(self.jv) if self.jv else np.zeros((0, 6)),
            cpg_t=np.array(self.st), sync_edges=tuple(f'{e.i}->{e.j}' for e in g.edges),
            sync_errors=np.array(self.sync),
            param_t=np.array(self.pt), frequency_hz=np.array(self.freq),
            sigma=np.array(self.sigma), delta32=np.array(self.d32),
            asym_delta=np.array(self.asym), lead_lag_diff=np.array(self.dll),
            wrench_t=t, aero_force_body=wf, aero_moment_body=wm,
            tip_t=t, tip_body=tips_b, tip_world=tips_w,
            events=events,
            termination=loop.event.message if loop.event is not None else '')
