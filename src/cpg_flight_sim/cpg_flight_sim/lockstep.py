"""flight_sim_node in lockstep (docs/architecture.md): the start gate, and the pump that
integrates only as far as the commands held cover.

At step k (time t = k h) the node publishes what is due at t, and integrates [t, t + h]
only once it holds a command stamped >= t, using the latest one stamped <= t (before the
first command: the safe state). While it waits, the wall tick (:meth:`Lockstep.tick`)
republishes the last state now and then, reports a wait longer than ``input_timeout_s``
and, with ``lockstep_on_timeout: continue``, lets the node run on with the held command.

No rclpy: the node hands in the driver (stepping.SimDriver), the command queue (the
intake's), its publishing and logging callbacks.
"""
from __future__ import annotations

import time
from typing import Callable, List, Optional, Tuple

from .command_intake import COMMAND_TOPIC, Trajectory

WAIT_PUBLISH_S = 0.02   # a wait longer than this (wall) publishes odom/imu/clock for t
WAIT_REPUBLISH_S = 0.5  # ... and republishes them this often (wall) while the wait lasts
STATE_STREAMS = ('odom', 'imu', 'clock')


def parse_required(entries, counters: dict) -> List[Tuple[str, Callable[[], int], int]]:
    """[(topic, count, n)] from 'topic=N' entries (required_subscribers); counters: topic
    (absolute name) -> a function counting its matched readers (an output) or writers (the
    command input). A ValueError names a bad entry."""
    gate = []
    for entry in entries:
        if not entry:
            continue
        topic, sep, n = entry.partition('=')
        name = topic if topic.startswith('/') else '/' + topic
        if not sep or not n.strip().isdigit() or name not in counters:
            raise ValueError(
                f"required_subscribers: {entry!r} is not 'topic=N' with one of "
                f"{', '.join(sorted(counters))} and a whole number N")
        gate.append((name, counters[name], int(n)))
    return gate


class StartGate:
    """Lockstep start: closed (nothing published, no step) until every required topic
    has its matched readers (writers for the command input)."""

    def __init__(self, gate, info: Callable, warn: Callable,
                 monotonic: Callable[[], float] = time.monotonic):
        self._gate = list(gate)
        self._info, self._warn, self._monotonic = info, warn, monotonic
        self._since = monotonic()

    def closed(self, input_timeout_s: float) -> bool:
        """True while a required subscriber has not matched yet (lockstep start gate)."""
        if not self._gate:
            return False
        missing = [(topic, have, n) for topic, have, n in
                   ((topic, count(), n) for topic, count, n in self._gate) if have < n]
        if not missing:
            self._info('lockstep start: every required subscriber has matched')
            self._gate = []
            return False
        waited = self._monotonic() - self._since
        if waited > input_timeout_s:
            self._warn(
                'lockstep start: still waiting for subscribers: ' + ', '.join(
                    f'{t} has {have} of {n}' for t, have, n in missing),
                throttle_duration_sec=5.0)
        return True


def next_run(cmds, t_ns: int, h_ns: int, budget: int, to_publish: int,
             force_continue: bool = False) -> Optional[tuple]:
    """What to integrate from t_ns: (command in force or None, steps, covered), or None to
    wait for a command.

    Drops the commands superseded at t_ns from the front of `cmds` (stamp order). Covered
    (a command covers the step at t_ns): the run ends at the next publish step (to_publish
    steps on), at the step budget, after the last step the commands cover and before the
    next command's stamp. Not covered: None, or with force_continue (run on with the one
    held) a run to the next publish step.
    """
    while len(cmds) > 1 and cmds[1].stamp_ns <= t_ns:
        cmds.popleft()
    if not cmds or cmds[-1].cover_ns < t_ns:
        if not force_continue:
            return None
        cur = cmds[0] if cmds and cmds[0].stamp_ns <= t_ns else None
        return cur, min(budget, to_publish), False
    cur = cmds[0] if cmds[0].stamp_ns <= t_ns else None
    nxt = (cmds[1].stamp_ns if len(cmds) > 1 else
           (cmds[0].stamp_ns if cur is None else None))
    last = cmds[-1].cover_ns
    n = min(budget, to_publish, (last - t_ns) // h_ns + 1)
    if nxt is not None:
        n = min(n, -(-(nxt - t_ns) // h_ns))
    return cur, max(1, int(n)), True


class Lockstep:
    """The lockstep pump and its wait bookkeeping.

    driver: stepping.SimDriver. queue: () -> the intake's command deque. publish(s, k),
    republish(s) and published(s) (the last step s went out at): the node's publishing.
    report(): publish /diagnostics now. `settings` is set by the node.
    """

    def __init__(self, driver, queue: Callable, counts: dict, publish: Callable,
                 republish: Callable, published: Callable, report: Callable,
                 warn: Callable, monotonic: Callable[[], float] = time.monotonic):
        self.driver = driver
        self._queue = queue
        self.counts = counts
        self._publish, self._republish, self._published = publish, republish, published
        self._report, self._warn = report, warn
        self.command_topic = COMMAND_TOPIC   # its full name, set by the node
        self._monotonic = monotonic
        self.settings = None
        self.gate: Optional[StartGate] = None
        self.reset()

    def reset(self) -> None:
        self.throttle0 = None           # (wall s, step) the lockstep cap counts from
        self.wait_since = None          # wall s the present wait started at
        self.wait_reported = False
        self.waited_s = 0.0
        self.last_heartbeat = self._monotonic()

    def gate_closed(self) -> bool:
        return self.gate is not None and self.gate.closed(self.settings.input_timeout_s)

    def pump(self, force_continue: bool = False) -> None:
        """Publish and integrate as far as the commands held allow (at most max_steps)."""
        if self.gate_closed():
            return
        d = self.driver
        sim = d.sim
        budget = self.settings.max_steps
        cap = None
        if self.settings.lockstep_rtf > 0.0:
            now = self._monotonic()
            if self.throttle0 is None:
                self.throttle0 = (now, sim.k)
            cap = self.throttle0[1] + int((now - self.throttle0[0]) * self.settings.lockstep_rtf
                                          / sim.h)
        while budget > 0 and not sim.terminated:
            k = sim.k
            t_ns = k * d.h_ns
            d.publish_due(k)
            run = next_run(self._queue(), t_ns, d.h_ns, budget, d.to_next_publish(k),
                           force_continue)
            if run is None:
                if self.wait_since is None:
                    self.wait_since = self._monotonic()
                return
            cur, n, covered = run
            if covered:
                self.wait_since = None
                self.wait_reported = False
            if cap is not None:
                if k >= cap:
                    return                      # slow motion: the wall timer resumes
                n = min(n, cap - k)
            if isinstance(cur, Trajectory):
                # Interpolated between its points (the last one extrapolated beyond it).
                _, ev = sim.run_schedule(cur.times_s, cur.pos, cur.vel, n,
                                         interpolation='hermite')
                d.applied = cur
            else:
                d.apply(cur)
                ev = sim.advance(n)
            budget -= n
            if ev is not None:
                d.on_event()
                return

    def tick(self, now: float) -> str:
        """The wall tick in lockstep: 'gate' (the start gate is closed), 'running' (not
        waiting), 'waiting', or 'continue' (timed out with lockstep_on_timeout: continue:
        the node runs on with the held command on the wall clock)."""
        if self.gate_closed():
            return 'gate'
        if self.wait_since is None:
            self.pump()                    # start-up, and what a budget left over
        if self.wait_since is None:
            return 'running'
        s = self.settings
        k = self.driver.sim.k
        waited = now - self.wait_since
        self.waited_s = waited
        if waited > WAIT_PUBLISH_S and s.state_on_wait:
            # the state for t, also where no stream is due (a consumer whose tick
            # is off the publish grid); timing decides where, so it is opt-in
            for stream in STATE_STREAMS:
                if self._published(stream) != k:
                    self._publish(stream, k)
        if waited > WAIT_PUBLISH_S and now - self.last_heartbeat > WAIT_REPUBLISH_S:
            # Now and then the last state published again, the same messages: a
            # consumer that joined late gets it; one that has it sees a repeat
            # (the controller then re-sends its last set, which the CPG applies
            # once). Never a new sample: where the wait falls depends on timing.
            self.last_heartbeat = now
            for stream in STATE_STREAMS:
                self._republish(stream)
        if waited > s.input_timeout_s:
            if not self.wait_reported:
                self.counts['lockstep_timeouts'] += 1
                self._warn(
                    f'lockstep: waited {waited:.2f} s (wall) for {COMMAND_TOPIC} '
                    f'stamped >= t = {self.driver.sim.t:.4f} s (from the producer of '
                    f'{self.command_topic}); '
                    + ('running on with the held command' if s.on_timeout ==
                       'continue' else 'still waiting'))
                self.wait_reported = True
                self._report()
            if s.on_timeout == 'continue':
                return 'continue'
        return 'waiting'
