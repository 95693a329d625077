"""flight_sim_node in realtime pacing (the hardware-in-the-loop stand-in): integrate to the
wall clock times ``real_time_factor`` with the latest command, a watchdog that puts the
wings in the safe state when commands go stale, and the loop's own timing.

Also the lockstep node's way on after a timeout (``lockstep_on_timeout: continue``): the
same stepping with the held command, forced.

Timing (reported on /diagnostics, `timing.LatencyHistogram`): ``step_lateness`` (how long
after its due wall time each step's state was ready), ``deadline_misses`` (steps later
than ``realtime_deadline_s``), ``command_to_effect`` (a command's stamp on the system clock
to the end of the first step that integrates it).

No rclpy: the node hands in the driver (stepping.SimDriver), the intake, a drain of the
commands queued on its subscription, when the present tick was due, and a logger.
"""
from __future__ import annotations

import time
from typing import Callable, Optional

import numpy as np

from .command_intake import COMMAND_TOPIC, system_clock_age_ns
from .timing import LatencyHistogram

TICK_S = 0.001          # the wall tick realtime steps on
GRID_LEAD_S = 5e-5      # the step grid starts this long before the tick it is set on


class Realtime:
    """The realtime stepping and its statistics.

    driver: stepping.SimDriver; intake: command_intake.CommandIntake (its queue and the
    wall time of the last accepted command); drain(): take the commands queued on the
    subscription; tick_due(now): when the tick running now was due (monotonic s);
    warn: a logger's warning. `settings` is set by the node.
    """

    def __init__(self, driver, intake, counts: dict, drain: Callable[[], None],
                 tick_due: Callable[[float], float], warn: Callable,
                 monotonic: Callable[[], float] = time.monotonic,
                 wall_ns: Callable[[], int] = time.time_ns):
        self.driver, self.intake, self.counts = driver, intake, counts
        self._drain, self._tick_due, self._warn = drain, tick_due, warn
        self._monotonic, self._wall_ns = monotonic, wall_ns
        self.settings = None
        self.reset()

    def reset(self) -> None:
        """A new flight: the time base is set again at the next tick."""
        self.wall0 = None               # monotonic s of step k_wall0 (set at the first tick)
        self.k_wall0 = 0
        self.watchdog = False
        self.stats_wall = self._monotonic()
        self.stats_k = 0
        self.rtf_measured = 0.0
        self.reset_timing()

    def reset_timing(self) -> None:
        self.lateness = LatencyHistogram()
        self.effect = LatencyHistogram()
        self.effect_pending = None      # stamp [ns] of the command applied, effect not timed

    def set_base(self, k: int, wall: float) -> None:
        """Step k is due at monotonic time `wall` (lockstep keeps this at its last step,
        so that a run on after a timeout starts from there)."""
        self.k_wall0, self.wall0 = k, wall

    def run(self, now: float, force: bool = False) -> None:
        """Integrate up to the step due at `now` (wall) with the latest command."""
        d = self.driver
        sim = d.sim
        s = self.settings
        realtime = s.pacing == 'realtime'
        if realtime:
            # Commands that arrived since the last call, taken here rather than left to
            # the executor, which may run this tick first and take them after it: a step
            # later.
            self._drain()
        if self.wall0 is None:
            # The step grid on the tick timer's phase: a boundary 50 us before this tick
            # was due (it runs late, never early), so each tick finds the step that just
            # became due (not up to a tick later).
            self.k_wall0, self.wall0 = sim.k, self._tick_due(now) - GRID_LEAD_S
        target = self.k_wall0 + int((now - self.wall0) * s.rtf / (d.h_ns * 1e-9))
        if target - sim.k > 10 * s.max_steps:   # too far behind: skip ahead in time base
            self.counts['realtime_overruns'] += 1
            self.k_wall0, self.wall0 = sim.k, self._tick_due(now) - GRID_LEAD_S
            target = sim.k
        last = self.intake.last_accepted_wall
        stale = (last is None or now - last > s.cmd_timeout_s)
        if stale and not self.watchdog and realtime and last is not None:
            self.counts['watchdog_trips'] += 1
            self._warn(
                f'watchdog: no {COMMAND_TOPIC} for {s.cmd_timeout_s:g} s (wall); wings to the '
                'safe state')
        self.watchdog = stale and realtime
        k_first = sim.k
        while sim.k < target and not sim.terminated:
            k = sim.k
            d.publish_due(k)
            cmds = self.intake.cmds
            if self.watchdog or not cmds:
                if d.applied != 'safe':
                    sim.set_command(s.safe, np.zeros(8))
                    d.applied = 'safe'
            else:
                cmd = cmds[-1]
                if cmd is not d.applied:
                    t_ns = k * d.h_ns
                    # a stamp far from the simulator's time: apply from now, no extrapolation
                    stamp = cmd.stamp_ns if abs(cmd.stamp_ns - t_ns) <= s.cmd_timeout_s * 1e9 \
                        else t_ns
                    sim.set_command(cmd.pos, cmd.vel, stamp=d.stamp_s(stamp))
                    d.applied = cmd
                    self.effect_pending = cmd.stamp_ns
            n = min(target - k, d.to_next_publish(k), s.max_steps)
            if sim.advance(n) is not None:
                d.on_event()
                return
            if self.effect_pending is not None:
                # The command's stamp to the end of the first step that integrates it.
                age = system_clock_age_ns(self.effect_pending, self._wall_ns())
                self.effect_pending = None
                if age is not None:
                    self.effect.add(age * 1e-9)
        if sim.k > k_first:
            self._time_steps(k_first, sim.k)
        if not sim.terminated:
            d.publish_due(sim.k)

    def _time_steps(self, k_first: int, k_last: int) -> None:
        """Lateness of the states k_first + 1 .. k_last, ready now (realtime pacing)."""
        if self.settings.pacing != 'realtime':
            return
        done = self._monotonic()
        period = self.driver.h_ns * 1e-9 / self.settings.rtf
        for k in range(k_first + 1, k_last + 1):
            self.lateness.add(done - (self.wall0 + (k - self.k_wall0) * period))

    def update_rtf(self, now: float) -> None:
        """The measured real-time factor, over at least a second (wall)."""
        dt = now - self.stats_wall
        if dt >= 1.0:
            k = self.driver.sim.k
            self.rtf_measured = (k - self.stats_k) * self.driver.h_ns * 1e-9 / dt
            self.stats_wall, self.stats_k = now, k

    def deadline_misses(self) -> int:
        return self.lateness.count_above(self.settings.deadline_s)


def tick_due(now: float, until_ns: Optional[int], tick_s: float) -> float:
    """When the tick that runs now was due (monotonic s), from the timer's time until its
    next call (None: `now`, outside a tick)."""
    if until_ns is None:
        return now
    return min(now, now + until_ns * 1e-9 - tick_s)
