"""flight_sim_node's command intake: joint commands (JointState) and stretches
(JointTrajectory) checked against their contracts (`contract.JOINT_COMMANDS`,
`contract.JOINT_TRAJECTORY`), told apart by writer, counted, and queued for the pacing.

What is refused, and why, is counted by reason in the node's counters (their sum is
``rejected_total`` on /diagnostics); a command taken before and sent again (the CPG re-sends
a set's commands while the loop waits) is counted as ``repeated``; angles beyond the joint
limits are clamped (as a saturating servo) and counted.

No rclpy (builtin_interfaces for the stamps only): the node hands in the serialized bytes
and the functions that deserialize them, the graph's writers of the topics, a logger and
the clocks; tests give plain stand-ins.
"""
from __future__ import annotations

import bisect
from collections import deque
import time
from typing import Callable, Dict, Optional

from cpg_node_common.stamps import stamp_to_ns
import numpy as np

from . import contract

COMMAND_TOPIC = 'joint_commands'
TRAJECTORY_TOPIC = 'joint_trajectory'
# Why a joint command is refused whole (each a counter on /diagnostics; their sum is
# rejected_total).
REJECT_REASONS = ('oversized', 'missing_name', 'unknown_name', 'duplicate_name',
                  'length_mismatch', 'non_finite', 'stamp_backwards', 'stamp_ahead',
                  'other_writer', 'trajectory_not_lockstep', 'trajectory_times')
REMEMBER = 4096     # accepted commands remembered, to tell a repeat from a refusal
MAX_STREAMS = 32    # writer streams remembered (single_writer)
WRITERS_CHECK_S = 0.05  # the graph is asked for the writers at most this often


def grid_seconds(stamp_ns: int, h_ns: int, h: float) -> float:
    """A stamp in seconds as the simulator counts its own time (k h): a stamp on the
    step grid becomes exactly the float of that step's time, so the velocity
    extrapolation from it (t - stamp) is exactly 0 there, as in the in-process loop;
    stamp_ns * 1e-9 rounds differently and made the two flights drift apart from
    1e-16 (1e-6 by 30 s)."""
    k, rest = divmod(stamp_ns, h_ns)
    return k * h + rest * 1e-9


def system_clock_age_ns(stamp_ns: int, now_ns: Optional[int] = None) -> Optional[int]:
    """Now minus a stamp on the system clock (a producer on the wall clock, the HIL
    case), or None for a stamp in simulated time (more than 60 s away)."""
    age = (time.time_ns() if now_ns is None else now_ns) - stamp_ns
    return age if abs(age) < 60_000_000_000 else None


class Command:
    """A JointState command: held from stamp_ns; lets the simulator integrate the step
    that starts at cover_ns = stamp_ns. raw_pos: the positions before clamping."""

    __slots__ = ('stamp_ns', 'pos', 'vel', 'cover_ns', 'raw_pos')

    def __init__(self, stamp_ns, pos, vel):
        self.stamp_ns = stamp_ns
        self.pos = pos
        self.vel = vel
        self.cover_ns = stamp_ns
        self.raw_pos = pos


class Trajectory:
    """A JointTrajectory's points: times_s (m,) as the simulator counts time, pos, vel
    (m, 8); it covers the steps that start from stamp_ns up to cover_ns (its last point's
    time less one step)."""

    __slots__ = ('stamp_ns', 'end_ns', 'cover_ns', 'times_s', 'pos', 'vel', 'raw_pos')

    def __init__(self, stamp_ns, end_ns, h_ns, times_s, pos, vel):
        self.stamp_ns = stamp_ns
        self.end_ns = end_ns
        self.cover_ns = end_ns - h_ns
        self.times_s = times_s
        self.pos = pos
        self.vel = vel
        self.raw_pos = pos


class CommandIntake:
    """The checks, the writer streams, the repeat memory and the queue of commands.

    counts: the node's counters (this adds to taken, accepted, repeated, the refusal
    reasons and clamped_angles). deserialize_state / deserialize_trajectory: bytes ->
    JointState / JointTrajectory (raising on bytes that are not one). graph_writers:
    () -> [(endpoint gid bytes, node name)] of both command topics (raising while shutting
    down). warn: a logger's warning. `settings` (a :class:`node_params.NodeSettings`) and
    the joint layout (:meth:`set_layout`) are set by the node.
    """

    def __init__(self, counts: Dict[str, int], deserialize_state: Callable,
                 deserialize_trajectory: Callable, graph_writers: Callable,
                 warn: Callable[[str], None], wall_ns: Callable[[], int] = time.time_ns,
                 monotonic: Callable[[], float] = time.monotonic):
        self.counts = counts
        self._deserialize_state = deserialize_state
        self._deserialize_trajectory = deserialize_trajectory
        self._graph_writers = graph_writers
        self._warn = warn
        self._wall_ns = wall_ns
        self._monotonic = monotonic
        self.settings = None
        self.last_refusal = ''
        # single_writer: the first writer of joint_commands (told apart by publication
        # sequence numbers, _writer_ok) and the other writers seen.
        self._streams = {}              # stream id -> its last publication sequence number
        self._stream_ids = 0
        self._ours = None               # the accepted stream
        self.writers = {}               # endpoint gid -> node name, from the graph
        self._writers_at_lock = set()
        self.writer_names = []
        self._writers_checked = 0.0
        self.reset()

    def set_layout(self, names, lo, hi, h_ns: int, h: float) -> None:
        """The vehicle's joints (names in architecture order, limits) and the step."""
        self._names = names
        self._index = {n: i for i, n in enumerate(names)}
        self._lo, self._hi = lo, hi
        self._h_ns, self._h = h_ns, h

    def reset(self) -> None:
        """A new flight (t = 0): no commands, nothing remembered (the writers stay)."""
        self._seen = set()
        self._seen_order = deque()
        self._last_checked = None
        self.cmds = deque()             # accepted commands, for the pacing
        self._last_stamp_ns = None
        self.ages = deque(maxlen=256)   # realtime: command ages on arrival [ns]
        self.last_accepted_wall = None  # monotonic s of the last accepted command

    def stamp_s(self, stamp_ns: int) -> float:
        return grid_seconds(stamp_ns, self._h_ns, self._h)

    # ------------------------------------------------------------ taking
    def take_joint_state(self, raw: bytes, info: Optional[dict], t_ns: int):
        """One serialized JointState at simulated time t_ns: the accepted command (queued),
        or None (refused or a repeat, counted)."""
        cmd = self._intake_joint_state(raw, info, t_ns)
        if cmd is None:
            return None
        self.counts['accepted'] += 1
        self.last_accepted_wall = self._monotonic()
        if self.settings.pacing == 'realtime':
            self.cmds.clear()
            self.cmds.append(cmd)
            # Age on arrival against the system clock; sim-time stamps are skipped.
            age = system_clock_age_ns(cmd.stamp_ns, self._wall_ns())
            if age is not None:
                self.ages.append(age)
        else:
            self.insert_lockstep(cmd)
        return cmd

    def take_joint_trajectory(self, raw: bytes, info: Optional[dict], t_ns: int):
        """One serialized JointTrajectory (lockstep only): the accepted stretch (queued),
        or None."""
        traj = self._intake_joint_trajectory(raw, info, t_ns)
        if traj is None:
            return None
        self.counts['accepted'] += 1
        self.last_accepted_wall = self._monotonic()
        self.insert_lockstep(traj)
        return traj

    def insert_lockstep(self, cmd) -> None:
        """Keep the lockstep commands in stamp order; the same stamp: the newer one wins."""
        cmds = self.cmds
        if not cmds or cmd.stamp_ns > cmds[-1].stamp_ns:
            cmds.append(cmd)
            return
        i = bisect.bisect_left([c.stamp_ns for c in cmds], cmd.stamp_ns)
        if i < len(cmds) and cmds[i].stamp_ns == cmd.stamp_ns:
            cmds[i] = cmd
        else:
            cmds.insert(i, cmd)

    def own_time_ns(self, stamp: int, t_ns: int) -> int:
        """The node's own time a command stamp is measured against: the simulated time;
        in realtime pacing whichever of it and the system clock is nearer the stamp (a
        CPG on /clock stamps in simulated time, one on the wall clock on the system
        clock)."""
        ref = t_ns
        if self.settings.pacing == 'realtime':
            wall = self._wall_ns()
            if abs(stamp - wall) < abs(stamp - ref):
                ref = wall
        return ref

    def refuse(self, reason: str, detail: str = '') -> None:
        self.counts[reason] += 1
        self.last_refusal = f'{reason}: {detail}' if detail else reason

    def _intake_joint_state(self, raw: bytes, info: Optional[dict], t_ns: int):
        """One serialized JointState checked against `contract.JOINT_COMMANDS`: the
        command, or None (refused, counted by reason: its writer's, if it is not the
        accepted writer's, else what is wrong with it). Sizes first, before any work."""
        self.counts['taken'] += 1
        if len(raw) > contract.MAX_MESSAGE_BYTES:
            cmd, reason, detail = None, 'oversized', f'{len(raw)} bytes'
        else:
            cmd, reason, detail = self.check_joint_state(raw, t_ns)
        if not self._take_checked(cmd, reason, detail, info):
            return None
        own = self.own_time_ns(cmd.stamp_ns, t_ns)
        if cmd.stamp_ns <= own + self._ahead_tolerance_ns():
            # A command ahead of the node's time by more than a step of the CPG's promise
            # does not raise the bar for the ones after it.
            self._last_stamp_ns = cmd.stamp_ns if self._last_stamp_ns is None else max(
                self._last_stamp_ns, cmd.stamp_ns)
        return cmd

    def _intake_joint_trajectory(self, raw: bytes, info: Optional[dict], t_ns: int):
        """One serialized JointTrajectory checked against `contract.JOINT_TRAJECTORY`
        (lockstep only): the stretch, or None (refused, counted by reason as a command)."""
        self.counts['taken'] += 1
        if len(raw) > contract.MAX_TRAJECTORY_BYTES:
            traj, reason, detail = None, 'oversized', f'{len(raw)} bytes'
        elif self.settings.pacing != 'lockstep':
            traj, reason, detail = None, 'trajectory_not_lockstep', 'hardware gets joint_commands'
        else:
            traj, reason, detail = self.check_joint_trajectory(raw, t_ns)
        return traj if self._take_checked(traj, reason, detail, info) else None

    def _take_checked(self, item, reason, detail, info) -> bool:
        """What a checked command or stretch goes through, both kinds alike: its writer,
        a repeat (taken before and sent again: the CPG re-sends a set's commands when the
        loop waits; counted as a repeat, not a refusal), a refusal counted by reason; an
        accepted one is remembered and its clamped angles counted. True if accepted."""
        if not self._writer_ok(info, reason is None):
            return False
        if reason == 'stamp_backwards' and self._is_repeat(self._last_checked):
            self.counts['repeated'] += 1
            return False
        if reason is not None:
            self.refuse(reason, detail)
            return False
        self._remember(item)
        nc = int(np.count_nonzero(item.pos != item.raw_pos))
        if nc:
            self.counts['clamped_angles'] += nc
        return True

    def _remember(self, cmd) -> None:
        key = (cmd.stamp_ns, cmd.raw_pos.tobytes(), cmd.vel.tobytes())
        self._seen.add(key)
        self._seen_order.append(key)
        if len(self._seen_order) > REMEMBER:
            self._seen.discard(self._seen_order.popleft())

    def _is_repeat(self, key) -> bool:
        return key is not None and key in self._seen

    # ------------------------------------------------------------ checks
    def check_joint_state(self, raw: bytes, t_ns: int):
        """(command, None, '') or (None, reason, detail) for a serialized JointState."""
        self._last_checked = None
        try:
            msg = self._deserialize_state(raw)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            return None, 'oversized', f'not a JointState: {exc}'
        n = len(msg.name)
        if max(n, len(msg.position), len(msg.velocity), len(msg.effort)) > contract.MAX_JOINTS \
                or len(msg.header.frame_id) > contract.MAX_TEXT \
                or any(len(x) > contract.MAX_TEXT for x in msg.name):
            return None, 'oversized', 'more entries or longer names than any vehicle has'
        idx, reason = self._names_reason(list(msg.name))
        if reason:
            return None, reason, ''
        if len(msg.position) != n or len(msg.velocity) not in (0, n):
            return None, 'length_mismatch', ''
        p = np.asarray(msg.position, dtype=float)
        v = np.asarray(msg.velocity, dtype=float) if len(msg.velocity) else np.zeros(n)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))
                and np.all(np.abs(v) <= contract.MAX_JOINT_RATE_RAD_S)):
            return None, 'non_finite', ''
        pos = np.zeros(8)
        vel = np.zeros(8)
        pos[idx] = p
        vel[idx] = v
        stamp = stamp_to_ns(msg.header.stamp)
        refused = self._stamp_refused(stamp, t_ns, pos, vel)
        if refused:
            return (None,) + refused
        cmd = Command(stamp, np.clip(pos, self._lo, self._hi), vel)
        cmd.raw_pos = pos
        return cmd, None, ''

    def _names_reason(self, names):
        """(joint indices, None) or (None, reason) for a message's joint names."""
        n = len(names)
        if len(set(names)) != n:
            return None, 'duplicate_name'
        if any(x not in self._index for x in names):
            return None, 'unknown_name'
        if n != len(self._names):
            return None, 'missing_name'
        return [self._index[x] for x in names], None

    def check_joint_trajectory(self, raw: bytes, t_ns: int):
        """(stretch, None, '') or (None, reason, detail) for a serialized JointTrajectory."""
        self._last_checked = None
        try:
            msg = self._deserialize_trajectory(raw)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            return None, 'oversized', f'not a JointTrajectory: {exc}'
        names = list(msg.joint_names)
        m = len(msg.points)
        if len(names) > contract.MAX_JOINTS or m > contract.MAX_TRAJECTORY_POINTS \
                or len(msg.header.frame_id) > contract.MAX_TEXT \
                or any(len(x) > contract.MAX_TEXT for x in names):
            return None, 'oversized', f'{len(names)} joints, {m} points'
        idx, reason = self._names_reason(names)
        if reason:
            return None, reason, ''
        n = len(idx)
        if m < 2:
            return None, 'length_mismatch', f'{m} points (at least 2)'
        pos = np.zeros((m, 8))
        vel = np.zeros((m, 8))
        offsets = np.empty(m, dtype=np.int64)
        for i, pt in enumerate(msg.points):
            if len(pt.positions) != n or len(pt.velocities) != n:
                return None, 'length_mismatch', f'point {i}'
            pos[i, idx] = pt.positions
            vel[i, idx] = pt.velocities
            offsets[i] = stamp_to_ns(pt.time_from_start)
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
                and np.all(np.abs(vel) <= contract.MAX_JOINT_RATE_RAD_S)):
            return None, 'non_finite', ''
        if offsets[0] != 0 or np.any(np.diff(offsets) <= 0) \
                or offsets[-1] > contract.MAX_TRAJECTORY_S * 1e9:
            return None, 'trajectory_times', ('time_from_start must start at 0, increase, '
                                              f'and end within {contract.MAX_TRAJECTORY_S:g} s')
        stamp = stamp_to_ns(msg.header.stamp)
        refused = self._stamp_refused(stamp, t_ns, pos, vel)
        if refused:
            return (None,) + refused
        times = np.array([self.stamp_s(int(stamp + o)) for o in offsets])
        traj = Trajectory(stamp, int(stamp + offsets[-1]), self._h_ns, times,
                          np.clip(pos, self._lo, self._hi), vel)
        traj.raw_pos = pos
        return traj, None, ''

    def _ahead_tolerance_ns(self) -> int:
        """How far ahead of the node's time an accepted stamp still counts as the newest
        (the floor for stamp_backwards): realtime, the command timeout (a producer's
        clock a little ahead); lockstep, the whole lead (commands come in stamp order
        and are kept so, the floor is the command in force, _stamp_floor_ns)."""
        s = self.settings
        return int(s.cmd_timeout_s * 1e9) if s.pacing == 'realtime' else s.max_lead_ns

    def _stamp_refused(self, stamp: int, t_ns: int, pos, vel):
        """(reason, detail) if a command or stretch stamped `stamp` is refused by its time,
        else None: behind the floor (stamp_backwards; its content kept for the repeat
        check), or further ahead of the node's own time than max_lead (stamp_ahead)."""
        own = self.own_time_ns(stamp, t_ns)
        if stamp < self._stamp_floor_ns(own):
            self._last_checked = (stamp, pos.tobytes(), vel.tobytes())
            return 'stamp_backwards', ''
        # The lead from the node's own time, never from the last command accepted, so that a
        # chain of commands each a little ahead of the one before cannot walk it forward.
        if stamp > own + self.settings.max_lead_ns:
            return 'stamp_ahead', f'{(stamp - own) * 1e-9:.3f} s ahead'
        return None

    def _stamp_floor_ns(self, own: int) -> int:
        """Commands stamped before this are refused as stamped backwards."""
        if self.settings.pacing == 'lockstep':
            # The command in force at the simulated time: the newest stamped <= t.
            floor = None
            for c in self.cmds:
                if c.stamp_ns <= own:
                    floor = c.stamp_ns
                else:
                    break
            return -1 if floor is None else floor
        return -1 if self._last_stamp_ns is None else self._last_stamp_ns

    # ------------------------------------------------------------ writers
    def _writer_ok(self, info: Optional[dict], valid: bool) -> bool:
        """single_writer: only the accepted writer's commands.

        rclpy's message info has no publisher id, so writers are told apart by their
        publication sequence numbers: each writer numbers its messages 1, 2, 3, ... and a
        reliable keep-all reader gets them in order, so each message continues the one
        stream whose last number is one less (a new writer starts at 1). The accepted
        stream is the first to deliver a valid command. Where two streams have the same
        last number (another writer has sent exactly as many), the message goes to the
        accepted stream only if it is a valid command. Once a writer has left the graph
        (a restarted CPG), the next stream with a valid command is accepted.
        """
        seq = None if info is None else info.get('publication_sequence_number')
        if seq is None or seq <= 0 or not self.settings.single_writer:
            return True                 # no numbers from the middleware: nothing to tell
        heads = self._streams
        candidates = [sid for sid, head in heads.items() if head == seq - 1]
        if self._ours in candidates and (len(candidates) == 1 or valid):
            sid = self._ours
        elif candidates:
            sid = next(c for c in candidates if c != self._ours)
        else:
            self._stream_ids += 1
            sid = self._stream_ids
            if len(heads) >= MAX_STREAMS:   # forget the stream heard from longest ago
                heads.pop(next(k for k in heads if k != self._ours))
        heads.pop(sid, None)
        heads[sid] = seq                # most recent last (dict order)
        if self._ours is None or self._writer_left():
            if valid:
                self._ours = sid
                self.update_writers()
                self._writers_at_lock = set(self.writers)
            return True
        if sid == self._ours:
            return True
        self.refuse('other_writer', f'publication sequence number {seq} (another stream)')
        return False

    def _writer_left(self) -> bool:
        """True if a writer present when the accepted stream was chosen has left the
        graph (looked up at most every 50 ms: a flood of another writer's commands must
        not cost a graph query each)."""
        now = self._monotonic()
        if now - self._writers_checked < WRITERS_CHECK_S:
            return False
        self._writers_checked = now
        self.update_writers()
        if self._writers_at_lock - set(self.writers):
            self._ours = None
            return True
        return False

    def update_writers(self) -> None:
        """The writers of the command topics from the graph (endpoint gid -> node name)."""
        try:
            infos = self._graph_writers()
        except Exception:  # noqa: BLE001 - shutting down
            return
        self.writers = dict(infos)
        names = sorted(set(self.writers.values()))     # a node with both topics: once
        if len(names) > 1 and names != self.writer_names:
            self._warn(
                f'{len(names)} writers on {COMMAND_TOPIC}: {", ".join(names)}; '
                + ('only the first one\'s commands are accepted (single_writer)'
                   if self.settings.single_writer else 'all are accepted (single_writer off)'))
        self.writer_names = names
