"""The closed loop's Poincare map over one wingbeat, in reduced coordinates.

With the flapping frequency held (k_f_climb = 0 or hold_frequency), the loop in
flapping flight is invariant under horizontal translation, altitude and heading
(no term of the model depends on them), so those are dropped. The map's state:

    z = [u, v, w (body FRD, m/s), roll, pitch (rad), p, q, r (rad/s), CPG x (2 N)]

at a fixed wingbeat phase (the start of a beat: t = n / f). The CPG's common phase
is one direction of z; its multiplier is 1 (a shift along the orbit).

One evaluation builds the loop at z (position 0, heading 0, t = 0), runs one
wingbeat of control ticks and reads z back. The CPG is built at z with the offsets in
force that the section tick's command sets (a primer, a throwaway controller in the
same state, computes it), so that the map is a function of z alone: with an offset
ramp (CpgParameters.synchronized_ramp_s) the offsets in force are state the next command
ramps from, and taking them from the previous evaluation's last command would make the
map depend on the call before.
"""
from __future__ import annotations

import math

import numpy as np
from cpg_controller.controller import ControllerSettings, FlightController
from cpg_flight_sim.frames import quat_from_euler
from cpg_flight_sim.simulator import euler_from_state
from cpg_network.network import CpgNetwork

from ..closed_loop import ClosedLoop, command_to_cpg_parameters

BODY_NAMES = ('u', 'v', 'w', 'roll', 'pitch', 'p', 'q', 'r')
LATERAL = (1, 3, 5, 7)          # v, roll, p, r
LONGITUDINAL = (0, 2, 4, 6)     # u, w, pitch, q
ALTITUDE_M = 1000.0


class LoopMap:
    """P(z): one wingbeat of the closed loop (controller settings fixed).

    Args:
        settings: controller settings in flapping mode (frequency held by construction).
        beats: wingbeats per map evaluation (1: the Poincare map).
    """

    def __init__(self, settings: ControllerSettings, beats: int = 1, vehicle=None):
        loop = ClosedLoop(settings=settings, vehicle=vehicle)
        period = 1.0 / settings.frequency_hz
        ticks = period / loop.options.control_period_s
        if abs(ticks - round(ticks)) > 1e-9:
            raise ValueError(f'the wingbeat period {period} s must be a whole number of '
                             f'control periods ({loop.options.control_period_s} s)')
        self.use_loop(loop, int(round(ticks)) * beats)
        self.settings = settings

    def use_loop(self, loop: ClosedLoop, ticks: int | None = None) -> None:
        """Evaluate the map on `loop` (its CPG network sets the state's size), `ticks`
        control ticks an evaluation (default: as before)."""
        self.loop = loop
        if ticks is not None:
            self.ticks = ticks
        self.graph = loop.cpg.graph
        self.n_cpg = 2 * len(self.graph.joints)
        self.size = 8 + self.n_cpg

    @property
    def settings(self) -> ControllerSettings:
        return self.loop.base_settings

    @settings.setter
    def settings(self, value: ControllerSettings) -> None:
        """Change the gains (the frequency must keep a whole number of ticks per beat)."""
        self.loop.base_settings = value.replace(mode='flapping', k_f_climb=0.0)

    def _load(self, z: np.ndarray, controller: FlightController | None = None,
              primer: FlightController | None = None):
        """The loop at z with `controller` (default: a new one of the settings); the CPG's
        parameters, offsets in force included, are those of `primer`'s command at z
        (default: another new one; a caller that passes a controller passes its primer)."""
        z = np.asarray(z, dtype=float)
        x = np.zeros(13)
        x[2] = -ALTITUDE_M          # far above the ground floor; altitude is cyclic
        x[3:6] = z[0:3]
        x[6:10] = quat_from_euler(z[3], z[4], 0.0)
        x[10:13] = z[5:8]
        loop = self.loop
        loop.sim.reset(state=x)
        loop.tick = 0
        loop.event = None
        period = loop.options.control_period_s
        loop.controller = controller or FlightController(self.settings, period_s=period)
        primer = primer or FlightController(self.settings, period_s=period)
        params = command_to_cpg_parameters(primer.update(loop.vehicle_state()),
                                           loop._cpg_base)
        loop.cpg = CpgNetwork(self.graph, params, state=z[8:].reshape(-1, 2))

    def _read(self) -> np.ndarray:
        loop = self.loop
        x = loop.sim.state
        e = euler_from_state(x)
        return np.concatenate([x[3:6], e[0:2], x[10:13], loop.cpg.state.reshape(-1)])

    def __call__(self, z: np.ndarray) -> np.ndarray:
        self._load(z)
        for _ in range(self.ticks):
            self.loop.step_tick()
            if self.loop.event is not None:
                return np.full(self.size, np.nan)
        return self._read()

    def settle(self, z0: np.ndarray | None = None, beats: int = 60) -> np.ndarray:
        """Run the loop `beats` wingbeats from z0 (default: 5 m/s level, CPG on its cycle)."""
        if z0 is None:
            z0 = self.initial_guess()
        z = np.asarray(z0, dtype=float)
        for _ in range(beats):
            z = self(z)
            if not np.all(np.isfinite(z)):
                break
        return z

    def initial_guess(self, speed_m_s: float = 5.0) -> np.ndarray:
        self.loop.sim.reset()
        cpg = CpgNetwork(self.graph, self.loop.cpg.parameters)
        z = np.zeros(self.size)
        z[0] = speed_m_s
        z[8:] = cpg.state.reshape(-1)
        return z

    def default_eps(self) -> np.ndarray:
        eps = np.full(self.size, 1e-5)
        eps[0:3] = 1e-4
        return eps


def describe_multiplier(vector: np.ndarray) -> str:
    """Which body states a Floquet eigenvector mostly moves ('longitudinal', 'lateral', 'cpg')."""
    v = np.abs(vector)
    body = v[:8]
    lat = np.linalg.norm(body[list(LATERAL)])
    lon = np.linalg.norm(body[list(LONGITUDINAL)])
    cpg = np.linalg.norm(v[8:])
    kind = max((lat, 'lateral'), (lon, 'longitudinal'), (cpg, 'cpg'))[1]
    return kind


def wingbeat_settings(frequency_hz: float, control_period_s: float = 0.01) -> float:
    """The nearest frequency whose period is a whole number of control periods."""
    ticks = max(1, round(1.0 / (frequency_hz * control_period_s)))
    return 1.0 / (ticks * control_period_s)


__all__ = ['LoopMap', 'describe_multiplier', 'wingbeat_settings', 'BODY_NAMES', 'LATERAL',
           'LONGITUDINAL', 'math']
