"""The wingbeat map with per-beat corrections as its input (beyond the paper):
F(z, c_prev, c), one beat of the closed loop from the section state z, the corrections
ramping from c_prev to c through the controller's own per-beat law. The map the per-beat
LQR (`beat_lqr`) and the envelope (`envelope`) are designed on.
"""
from __future__ import annotations

import numpy as np

from cpg_controller.controller import BEAT_CHANNELS, ControllerSettings, FlightController

from ..orbits.loop_map import LoopMap


# The per-tick laws the per-beat design replaces (set to 0 / off unless --keep-laws).
PER_TICK_LAWS = dict(k_theta=0.0, k_q=0.0, yaw_damping=False, roll_hold=False)


class _Injected(FlightController):
    """The controller with the section's target given (the map's input), not computed."""

    def __init__(self, settings, period_s, target):
        super().__init__(settings, period_s)
        self._injected = _channels(target)

    def _beat_target(self, vs, last):
        return self._injected


def _channels(c) -> np.ndarray:
    """Corrections as the controller's BEAT_CHANNELS-vector (the channels not given: 0)."""
    out = np.zeros(BEAT_CHANNELS)
    c = np.asarray(c, float)
    out[:c.size] = c
    return out


class CorrectionBeatMap:
    """F(z, c_prev, c): one wingbeat of the closed loop from the section state z (LoopMap
    coordinates), the corrections ramping from c_prev to c through the controller's own
    per-beat law (the section at the map's first tick). (Not orbits.trim.TrimBeatMap, the
    trims' map at any frequency.)"""

    def __init__(self, settings: ControllerSettings, vehicle=None):
        self.map = LoopMap(settings.replace(beat_feedback=True), vehicle=vehicle)
        self.size = self.map.size

    @property
    def settings(self) -> ControllerSettings:
        return self.map.settings

    def load_section(self, z, c_prev, c) -> None:
        """The loop at the section state z, its controller given c as this beat's target
        after c_prev (the offsets in force at the section: those of c_prev)."""
        P = self.map

        def controller(target):
            ctl = _Injected(P.settings, P.loop.options.control_period_s, target)
            ctl.state.beat_target = _channels(c_prev)
            # The phase estimate on the section at the first tick.
            ctl.state.cpg_phase = P.settings.beat_section_phase
            return ctl
        P._load(z, controller=controller(c), primer=controller(c_prev))

    def input_jacobians(self, z, c, h: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dc_prev, dF/dc) at (z, c, c) by central differences of step h."""
        m = np.size(c)
        b_prev = np.column_stack([(self(z, c + d, c) - self(z, c - d, c)) / (2 * h)
                                  for d in np.eye(m) * h])
        b_now = np.column_stack([(self(z, c, c + d) - self(z, c, c - d)) / (2 * h)
                                 for d in np.eye(m) * h])
        return b_prev, b_now

    def __call__(self, z, c_prev, c) -> np.ndarray:
        P = self.map
        loop = P.loop
        self.load_section(z, c_prev, c)
        for _ in range(P.ticks):
            loop.step_tick()
            if loop.event is not None:
                return np.full(P.size, np.nan)
        return P._read()

    def potentials(self) -> np.ndarray:
        """Phase potentials of the last command's offsets, per CPG joint [rad]."""
        P = self.map
        cpg = P.loop.cpg
        offs = cpg.parameters.validate_for(cpg.graph)
        return cpg.graph.potentials(offs)
