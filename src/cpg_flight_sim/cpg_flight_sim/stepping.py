"""The simulator as flight_sim_node drives it, whichever the pacing (lockstep.py,
realtime.py): the command in force on it, and the publish grid the steps stop at.

No rclpy: publishing and the end of a flight are the node's callbacks.
"""
from __future__ import annotations

from typing import Callable, Dict, Optional

import numpy as np

from .command_intake import Command, grid_seconds


def steps_to_next_publish(every: Dict[str, int], k: int, max_steps: int) -> int:
    """Steps from step k to the next step at which a stream is due (every[s] > 0: each
    every[s]-th step); max_steps when every stream is off."""
    n = None
    for s, e in every.items():
        if e > 0:
            m = e - (k % e)
            n = m if n is None else min(n, m)
    return max_steps if n is None else n


class SimDriver:
    """The simulator, what was last set on it (`applied`: a command, a stretch, 'safe' or
    None) and the node's callbacks: publish_due(k) publishes what is due at step k,
    on_event() reports a terminal event. `settings` (node_params.NodeSettings) is set by
    the node; `sim` and `h_ns` by :meth:`set_simulator`."""

    def __init__(self, publish_due: Callable[[int], None], on_event: Callable[[], None]):
        self.publish_due = publish_due
        self.on_event = on_event
        self.settings = None
        self.sim = None
        self.h_ns = None
        self.applied = None

    def set_simulator(self, sim, h_ns: int) -> None:
        self.sim, self.h_ns = sim, h_ns
        self.applied = None

    @property
    def t_ns(self) -> int:
        """The simulated time [ns] (k h)."""
        return self.sim.k * self.h_ns

    def stamp_s(self, stamp_ns: int) -> float:
        return grid_seconds(stamp_ns, self.h_ns, self.sim.h)

    def to_next_publish(self, k: int) -> int:
        return steps_to_next_publish(self.settings.every, k, self.settings.max_steps)

    def apply(self, cmd: Optional[Command]) -> None:
        """Hold `cmd` from its stamp (lockstep), or the safe state for None (before the
        first command), unless it is held already."""
        if cmd is self.applied and cmd is not None:
            return
        if cmd is None:
            if self.applied == 'safe':
                return
            self.sim.set_command(self.settings.safe, np.zeros(8), stamp=0.0)
            self.applied = 'safe'
            return
        self.sim.set_command(cmd.pos, cmd.vel, stamp=self.stamp_s(cmd.stamp_ns))
        self.applied = cmd
