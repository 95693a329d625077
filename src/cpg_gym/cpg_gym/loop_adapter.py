"""Everything cpg_gym touches of the in-process closed loop, in one place.

The environment never reaches into `cpg_bringup.closed_loop.ClosedLoop` itself: it builds
loops, restores them to a start state, sets a policy's corrections and advances them
through this module. When the batched runner (N vehicles in one compiled call) lands, the
body of `advance_batch` is what it replaces; the rest of cpg_gym does not change.

What is touched, and why:

* `ClosedLoop(...)` built from `config/` as `cpg_bringup.loop_config.build_loop` builds it
  (controller settings from `flight_controller.yaml`, the CPG from `cpg_network.yaml`, the
  vehicle from `vehicle.yaml`) and flown through a scenario's warm-up once (`WarmStart`);
  the episodes' loops take its `LoopOptions`, so they fly the scenario's command path.
* `loop.controller` is replaced by a `CorrectedController`, which ClosedLoop calls as it
  calls its FlightController (`set_settings`, `update`, `state`). It adds the policy's
  corrections to the CPG parameters the controller sets (below). This is the hook: no
  line of ClosedLoop, the controller, the CPG or the simulator changes.
* A start state is restored as `cpg_bringup.orbits.loop_map.LoopMap` does it: the
  simulator reset to a (13,) state at t = 0, `loop.tick = 0`, `loop.event = None`, a copy
  of the warm CPG and of the warm controller (its `last_t` cleared, so its first tick
  integrates one control period).

The five corrections (SI, rad and Hz), each where the controller itself would put it:

    0 frequency_hz      f = f_controller + c0 (through the settings, so the controller's
                        wingbeat-phase estimate follows the corrected frequency)
    1 delta0            Delta_0 of Eq. 19 + c1 (settings: Delta_32 = Delta_76 move)
    2 asym              delta of Eq. 20 + c2 (settings: Delta_21 = Delta - delta,
                        Delta_65 = Delta + delta)
    3 lead_lag_diff     rho_3 - rho_ll = rho_ll - rho_7 + c3 (command; the sum with the
                        controller's own difference clipped to lead_lag_diff_limit)
    4 lead_lag_phase    Delta_32 - Delta_76 = 2 c4 (command; the right wing's lead-lag
                        offset + c4, the left's - c4, as the per-beat feedback's 4th input)

A zero correction leaves every number the controller sets as it is, bit for bit (tested).
"""
from __future__ import annotations

import copy
import dataclasses
import math
import pathlib
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from cpg_bringup.closed_loop import ClosedLoop, LoopOptions
from cpg_controller.controller import (ControllerSettings, CpgCommand, FlightController,
                                       VehicleState, wrap_angle)
from cpg_flight_sim.frames import quat_from_euler
from cpg_flight_sim.simulator import euler_from_state

CORRECTION_NAMES = ('frequency_hz', 'delta0', 'asym', 'lead_lag_diff', 'lead_lag_phase_diff')
N_CORRECTIONS = len(CORRECTION_NAMES)
LEAD_LAG_RIGHT = ('right_lead_lag', 'right_flap')
LEAD_LAG_LEFT = ('left_lead_lag', 'left_flap')


def default_config_dir() -> pathlib.Path:
    """The config directory the loops are built from (`cpg_bringup.loop_config`)."""
    from cpg_bringup.loop_config import config_root
    return config_root()


class CorrectedController:
    """A FlightController whose CPG command carries a policy's corrections.

    ClosedLoop calls it as it calls FlightController: `set_settings(s)` every tick with
    the scenario's settings, then `update(vehicle_state) -> CpgCommand`.

    Args:
        controller: the controller to correct (kept; its state is `state`).

    `correction` (N_CORRECTIONS,) SI, set by the environment before a tick.
    """

    def __init__(self, controller: FlightController):
        self.inner = controller
        self.correction = np.zeros(N_CORRECTIONS)
        self._settings = controller.settings
        self._cache = (None, None, None)   # (settings, correction bytes, corrected settings)
        # The frequency the controller holds when the settings say hold_frequency (the
        # correction needs a base to add to; the held value never changes while held).
        st = controller.state
        self._held_hz = st.held_frequency_hz if st.held_frequency_hz is not None \
            else st.frequency_hz

    # -- what ClosedLoop calls ---------------------------------------------------------
    @property
    def state(self):
        return self.inner.state

    @property
    def settings(self) -> ControllerSettings:
        return self._settings

    @property
    def mode(self) -> str:
        return self.inner.mode

    @property
    def last_command(self):
        return self.inner.last_command

    def set_settings(self, settings: ControllerSettings) -> None:
        self._settings = settings

    def update(self, vs: VehicleState, flap_phase=None) -> CpgCommand:
        c = self.correction
        s, key, corrected = self._cache
        if s is not self._settings or key != c.tobytes():
            corrected = self._corrected_settings(self._settings, c)
            self._cache = (self._settings, c.tobytes(), corrected)
        self.inner.set_settings(corrected)
        command = self.inner.update(vs, flap_phase=flap_phase)
        if c[3] != 0.0 or c[4] != 0.0:
            command = self._corrected_command(command, c, self._settings)
        return command

    # -- the corrections ---------------------------------------------------------------
    def _corrected_settings(self, s: ControllerSettings, c: np.ndarray) -> ControllerSettings:
        changes = {}
        if s.hold_frequency:
            # A held frequency becomes the commanded one (k_f_climb 0: no climb feedback
            # while held), so that the correction has a base and the hold survives a
            # correction going back to zero; with c0 = 0 the controller computes the same
            # number as it holds.
            if self._held_hz is None:
                self._held_hz = s.frequency_hz
            changes.update(hold_frequency=False, k_f_climb=0.0,
                           frequency_hz=float(np.clip(self._held_hz + c[0], s.frequency_min_hz,
                                                      s.frequency_max_hz)))
        elif c[0] != 0.0:
            changes['frequency_hz'] = float(np.clip(s.frequency_hz + c[0], s.frequency_min_hz,
                                                    s.frequency_max_hz))
        if c[1] != 0.0:
            changes['delta0'] = s.delta0 + c[1]
        if c[2] != 0.0:
            changes['asym_delta'] = s.asym_delta + c[2]
        return dataclasses.replace(s, **changes) if changes else s

    @staticmethod
    def _corrected_command(command: CpgCommand, c: np.ndarray,
                           s: ControllerSettings) -> CpgCommand:
        amplitudes = dict(command.amplitudes_rad)
        offsets = dict(command.phase_offsets_rad)
        if c[3] != 0.0:
            right, left = amplitudes['right_lead_lag'], amplitudes['left_lead_lag']
            mean, diff = 0.5 * (right + left), 0.5 * (right - left)
            lim = s.lead_lag_diff_limit
            diff = float(np.clip(diff + c[3], -lim, lim))
            amplitudes['right_lead_lag'], amplitudes['left_lead_lag'] = mean + diff, mean - diff
        if c[4] != 0.0:
            offsets[LEAD_LAG_RIGHT] = wrap_angle(offsets[LEAD_LAG_RIGHT] + c[4])
            offsets[LEAD_LAG_LEFT] = wrap_angle(offsets[LEAD_LAG_LEFT] - c[4])
        return dataclasses.replace(command, amplitudes_rad=amplitudes,
                                   phase_offsets_rad=offsets)


@dataclass(frozen=True)
class WarmStart:
    """A flight settled on its orbit, from which every episode starts.

    state: the simulator's (13,) state [p_w NED, v_b FRD, q body->world, omega_b];
    cpg, controller: the CPG network and controller at that instant (copied per episode);
    settings: the controller settings in force there (held fixed during an episode);
    options: the loop's options (its command path: the scenario's, kept for the episodes);
    ticks_per_beat: control ticks in one wingbeat at the settings' frequency.
    """

    state: np.ndarray
    cpg: object
    controller: FlightController
    settings: ControllerSettings
    options: LoopOptions
    control_period_s: float
    ticks_per_beat: int
    config_dir: str
    scenario: str
    warmup_s: float


def _load_config(config_dir: pathlib.Path):
    from cpg_bringup import loop_config
    return (loop_config.controller_settings(config_dir), loop_config.network(config_dir),
            loop_config.vehicle(config_dir))


@lru_cache(maxsize=8)
def warm_start(config_dir: str, scenario: str, warmup_s: float) -> WarmStart:
    """Fly `scenario` (a file under config_dir/scenarios or a path) for warmup_s and keep
    the end state (cached per process: every environment of these arguments shares it).

    warmup_s is rounded to whole wingbeats of the settings in force at its end."""
    from cpg_controller.scenario import load_scenario
    cdir = pathlib.Path(config_dir)
    path = pathlib.Path(scenario)
    if not path.is_file():
        path = cdir / 'scenarios' / (scenario if scenario.endswith('.yaml')
                                     else scenario + '.yaml')
    sc = load_scenario(path)
    settings, network, vehicle = _load_config(cdir)
    loop = ClosedLoop(scenario=sc, settings=settings, vehicle=vehicle, network=network)
    period = loop.options.control_period_s
    final = sc.settings_at(warmup_s, settings)
    if final.mode != 'flapping':
        raise ValueError(f'{path}: at warmup_s = {warmup_s} s the mode is {final.mode!r}; '
                         'the environment starts in flapping flight')
    ticks_per_beat = max(1, int(round(1.0 / (final.frequency_hz * period))))
    n_ticks = int(round(warmup_s / (ticks_per_beat * period))) * ticks_per_beat
    for _ in range(n_ticks):
        loop.step_tick()
        if loop.event is not None:
            raise ValueError(f'{path}: the warm-up flight ended at t = {loop.t:.2f} s '
                             f'({loop.event.message})')
    return WarmStart(state=loop.sim.state, cpg=loop.cpg.copy(),
                     controller=copy.deepcopy(loop.controller),
                     settings=sc.settings_at(loop.t, settings), options=loop.options,
                     control_period_s=period,
                     ticks_per_beat=ticks_per_beat, config_dir=str(cdir), scenario=str(path),
                     warmup_s=loop.t)


class LoopAdapter:
    """One vehicle: a ClosedLoop restored from a WarmStart, flown with corrections."""

    def __init__(self, warm: WarmStart, correct: bool = True):
        from cpg_flight_sim.params import load_vehicle_config
        cdir = pathlib.Path(warm.config_dir)
        vehicle = load_vehicle_config(str(cdir / 'vehicle.yaml'))
        self.warm = warm
        self.correct = correct
        self.loop = ClosedLoop(scenario=None, settings=warm.settings, vehicle=vehicle,
                               network=warm.cpg.copy(), options=warm.options)
        self._flap = self.loop.cpg.joint_names.index('right_flap')
        self.controller: CorrectedController | None = None

    def restore(self, state: np.ndarray) -> None:
        """Back to the warm start with the simulator at `state` ((13,), t = 0)."""
        loop = self.loop
        loop.sim.reset(state=state)
        loop.tick = 0
        loop.event = None
        loop.cpg = self.warm.cpg.copy()
        inner = copy.deepcopy(self.warm.controller)
        inner.state.last_t = None
        if self.correct:
            self.controller = CorrectedController(inner)
            loop.controller = self.controller
        else:
            self.controller = None
            loop.controller = inner

    def set_correction(self, correction: np.ndarray) -> None:
        """Corrections (N_CORRECTIONS,) in SI, in force from the next tick."""
        if self.controller is None:
            if np.any(np.asarray(correction) != 0.0):
                raise ValueError('this adapter was built with correct=False')
            return
        self.controller.correction = np.asarray(correction, dtype=float).copy()

    # -- reading -------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.loop.t

    @property
    def sim_state(self) -> np.ndarray:
        return self.loop.sim.state

    def vehicle_state(self) -> VehicleState:
        """What the controller sees (NED/FRD, through the odometry round trip)."""
        return self.loop.vehicle_state()

    def body_state(self, state: np.ndarray | None = None) -> VehicleState:
        """The controller's quantities read from a simulator state (default: the loop's
        now) directly, NED/FRD; equal to `vehicle_state` to round-off, without the frame
        round trip's cost."""
        x = self.loop.sim.state if state is None else state
        return VehicleState(t=self.loop.t, position_ned_m=x[0:3], velocity_frd_m_s=x[3:6],
                            euler_rad=euler_from_state(x), rates_frd_rad_s=x[10:13])

    def cpg_phase(self) -> float:
        """The right flap oscillator's phase atan2(x2, x1) [rad]."""
        x = self.loop.cpg.state[self._flap]
        return math.atan2(x[1], x[0])

    @property
    def event_message(self) -> str | None:
        """The simulator's terminal event (ground, divergence, non-finite), if any."""
        return None if self.loop.event is None else self.loop.event.message


def state_with_perturbation(base: np.ndarray, du_body=(0.0, 0.0, 0.0),
                            d_euler=(0.0, 0.0, 0.0), d_omega=(0.0, 0.0, 0.0),
                            altitude_m: float | None = None) -> np.ndarray:
    """A (13,) simulator state: `base` with body velocity, Euler angles (roll, pitch, yaw
    added in rad) and body rates perturbed; the position at the origin, `altitude_m` up."""
    x = np.array(base, dtype=float)
    e = euler_from_state(x) + np.asarray(d_euler, dtype=float)
    x[0:2] = 0.0
    if altitude_m is not None:
        x[2] = -float(altitude_m)
    x[3:6] += np.asarray(du_body, dtype=float)
    x[6:10] = quat_from_euler(e[0], e[1], e[2])
    x[10:13] += np.asarray(d_omega, dtype=float)
    return x


def advance_batch(adapters, n_ticks: int, on_tick) -> None:
    """Advance each adapter's loop by up to n_ticks control ticks.

    on_tick(i, state, event) is called after each tick of vehicle i with the simulator's
    (13,) state and its terminal event message (None: flying); it returns True to stop that
    vehicle (its episode or its step ended). None entries are skipped. This is the one
    place where loops are stepped: the batched runner replaces this body (every vehicle's
    ticks in one compiled call, then on_tick over the states it recorded per tick; a
    vehicle stopped early may have flown on, its later ticks are not reported).
    """
    for i, adapter in enumerate(adapters):
        if adapter is None:
            continue
        loop = adapter.loop
        for _ in range(n_ticks):
            loop.step_tick()
            event = loop.event
            if on_tick(i, loop.sim.state, None if event is None else event.message) \
                    or event is not None:
                break
