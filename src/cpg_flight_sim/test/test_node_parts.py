"""The parts of flight_sim_node that are plain logic, without ROS started: parameters
(node_params), the command intake, the lockstep gate and run planning, the stepping and
realtime helpers. The node over ROS: test_node.py, tests/test_input_contracts.py."""
from collections import deque
import math
from types import SimpleNamespace

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cpg_flight_sim import node_params
from cpg_flight_sim.command_intake import (Command, CommandIntake, grid_seconds,
                                           REJECT_REASONS, system_clock_age_ns)
from cpg_flight_sim.lockstep import next_run, parse_required, StartGate
from cpg_flight_sim.params import JOINT_NAMES
from cpg_flight_sim.realtime import tick_due
from cpg_flight_sim.stepping import steps_to_next_publish

MS = 1_000_000


# ------------------------------------------------------------------ parameters
class DeclaringNode:
    """Stands in for the node in node_params.declare: records the declarations."""

    def __init__(self, overrides=None):
        self.values, self.descriptors, self.overrides = {}, {}, dict(overrides or {})

    def declare_parameter(self, name, value, descriptor):
        self.values[name] = self.overrides.get(name, value)
        self.descriptors[name] = descriptor

    def get_parameter(self, name):
        return SimpleNamespace(value=self.values[name])


@pytest.fixture(scope='module')
def defaults():
    node = DeclaringNode()
    names = node_params.declare(node)
    assert names == list(node.values) and len(names) == len(set(names))
    assert all(node.descriptors[n].description for n in names)
    return dict(node.values)


def test_the_declared_defaults_pass_and_give_the_settings(defaults):
    assert node_params.check(defaults) is None
    s = node_params.NodeSettings.from_values(defaults)
    assert s.pacing == 'lockstep' and s.single_writer          # on by default in lockstep
    assert s.every == {k: 10 for k in node_params.PUB_STREAMS}  # 100 Hz at a 1 ms step
    assert s.max_lead_ns == 1_000_000_000 and s.safe.shape == (8,)
    assert node_params.READ_ONLY <= set(defaults) and node_params.REBUILD <= set(defaults)
    node = DeclaringNode({'pacing': 'realtime'})
    node_params.declare(node)
    assert node.values['single_writer'] is False


@pytest.mark.parametrize('change, words', [
    ({'step_s': 0.0007}, 'odom_rate_hz = 100: the step rate'),
    ({'step_s': 1.0000005e-3}, 'whole number of nanoseconds'),
    ({'pacing': 'fast'}, "accepted 'lockstep' or 'realtime'"),
    ({'lockstep_on_timeout': 'panic'}, "accepted 'wait' or 'continue'"),
    ({'safe_joint_positions_deg': [0.0] * 5}, 'safe_joint_positions_deg must be 6 finite'),
    ({'initial_euler_deg': [0.0, math.nan, 0.0]}, 'initial_euler_deg must be 3 finite'),
    ({'initial_position_ned_m': [0.0, 0.0, 5.0]}, 'below the ground floor'),
    ({'world_frame_id': ''}, 'world_frame_id must not be empty'),
])
def test_check_names_what_is_wrong(defaults, change, words):
    reason = node_params.check(dict(defaults, **change))
    assert reason is not None and words in reason, reason


def test_on_set_refuses_read_only_and_rebuilds_while_flying(defaults):
    ready = SimpleNamespace(k=0, terminated=False, t=0.0)
    flying = SimpleNamespace(k=5, terminated=False, t=0.005)
    assert 'read-only (set it at start-up)' in node_params.on_set_reason(
        {'pacing': 'realtime'}, dict(defaults, pacing='realtime'), ready)
    vals = dict(defaults, step_s=0.002)
    assert node_params.on_set_reason({'step_s': 0.002}, vals, ready) is None
    assert 'read-only while flying (t = 0.005 s)' in node_params.on_set_reason(
        {'step_s': 0.002}, vals, flying)
    assert node_params.on_set_reason({'real_time_factor': 2.0},
                                     dict(defaults, real_time_factor=2.0), flying) is None


def test_build_simulation(defaults):
    built = node_params.build_simulation(defaults)
    assert built.h_ns == MS and built.sim.h == 1e-3 and built.sensor is None
    assert list(built.names) == list(JOINT_NAMES) and not built.two_segment
    assert built.lo.shape == built.hi.shape == (8,) and np.all(built.lo < built.hi)


# ------------------------------------------------------------------ command intake
class Raw(bytes):
    """Serialized bytes that carry their message (the deserializer just hands it out)."""


def raw(msg, size=300):
    r = Raw(b'\0' * size)
    r.msg = msg
    return r


def state(stamp_ns, pos=None, vel=None, names=JOINT_NAMES):
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
    m.name = list(names)
    m.position = [0.1] * len(names) if pos is None else list(pos)
    m.velocity = [] if vel is None else list(vel)
    return m


def trajectory(stamp_ns, offsets_ns, names=JOINT_NAMES):
    m = JointTrajectory()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
    m.joint_names = list(names)
    for o in offsets_ns:
        pt = JointTrajectoryPoint()
        pt.positions = [0.2] * len(names)
        pt.velocities = [0.0] * len(names)
        pt.time_from_start.sec, pt.time_from_start.nanosec = divmod(o, 10 ** 9)
        m.points.append(pt)
    return m


def settings(pacing='lockstep', **kw):
    base = dict(pacing=pacing, single_writer=True, max_lead_ns=10 ** 9, cmd_timeout_s=0.1)
    return SimpleNamespace(**dict(base, **kw))


def make_intake(pacing='lockstep', writers=(), wall_ns=None, **kw):
    counts = {k: 0 for k in ('taken', 'accepted', 'repeated', *REJECT_REASONS,
                             'clamped_angles')}
    warnings = []
    intake = CommandIntake(counts, lambda r: r.msg, lambda r: r.msg, lambda: list(writers),
                           warnings.append, wall_ns=wall_ns or (lambda: 0),
                           monotonic=lambda: 100.0)
    intake.settings = settings(pacing, **kw)
    lo, hi = np.full(8, -1.0), np.full(8, 1.0)
    intake.set_layout(JOINT_NAMES, lo, hi, MS, 1e-3)
    return intake, counts, warnings


def test_lockstep_commands_are_kept_in_stamp_order_and_a_restamp_replaces():
    intake, counts, _ = make_intake()
    for t in (3, 1, 2):
        assert intake.take_joint_state(raw(state(t * MS)), None, 0) is not None
    newer = intake.take_joint_state(raw(state(2 * MS, pos=[0.3] * 6)), None, 0)
    assert [c.stamp_ns for c in intake.cmds] == [MS, 2 * MS, 3 * MS]
    assert intake.cmds[1] is newer and counts['accepted'] == 4 == counts['taken']
    assert intake.last_accepted_wall == 100.0


def test_realtime_holds_the_latest_command_only_and_times_its_age():
    now = 5 * 10 ** 9
    intake, counts, _ = make_intake('realtime', wall_ns=lambda: now)
    intake.take_joint_state(raw(state(now - 2 * MS)), None, 0)
    intake.take_joint_state(raw(state(now - MS)), None, 0)
    assert [c.stamp_ns for c in intake.cmds] == [now - MS]
    assert list(intake.ages) == [2 * MS, MS]


@pytest.mark.parametrize('msg, size, reason', [
    (state(0), 9000, 'oversized'),
    (state(0, names=JOINT_NAMES[:5]), 300, 'missing_name'),
    (state(0, names=list(JOINT_NAMES[:5]) + ['tail']), 300, 'unknown_name'),
    (state(0, names=list(JOINT_NAMES[:5]) + [JOINT_NAMES[0]]), 300, 'duplicate_name'),
    (state(0, pos=[0.0] * 5), 300, 'length_mismatch'),
    (state(0, vel=[0.0] * 3), 300, 'length_mismatch'),
    (state(0, pos=[0.0] * 5 + [math.nan]), 300, 'non_finite'),
    (state(0, vel=[0.0] * 5 + [2e3]), 300, 'non_finite'),
    (state(2 * 10 ** 9), 300, 'stamp_ahead'),
])
def test_a_bad_command_is_refused_whole_by_reason(msg, size, reason):
    intake, counts, _ = make_intake()
    assert intake.take_joint_state(raw(msg, size), None, 0) is None
    assert counts[reason] == 1 and counts['accepted'] == 0 and not intake.cmds
    assert intake.last_refusal.startswith(reason)


def test_clamped_angles_are_counted_and_a_resent_command_is_a_repeat():
    intake, counts, _ = make_intake()
    first = state(0, pos=[2.0, 0, 0, 0, 0, -3.0])
    cmd = intake.take_joint_state(raw(first), None, 0)
    assert counts['clamped_angles'] == 2 and cmd.pos[0] == 1.0 and cmd.raw_pos[0] == 2.0
    intake.take_joint_state(raw(state(5 * MS)), None, 5 * MS)
    # Sent again once the simulator is past it: a repeat, not stamped backwards.
    assert intake.take_joint_state(raw(first), None, 6 * MS) is None
    assert counts['repeated'] == 1 and counts['stamp_backwards'] == 0
    assert intake.take_joint_state(raw(state(0, pos=[0.5] * 6)), None, 6 * MS) is None
    assert counts['stamp_backwards'] == 1


def test_single_writer_refuses_a_second_stream():
    intake, counts, _ = make_intake(writers=[(b'a', '/cpg'), (b'b', '/intruder')])
    for i in range(1, 4):          # two writers, interleaved, each numbering from 1
        assert intake.take_joint_state(raw(state(i * MS)), {'publication_sequence_number': i},
                                       0) is not None
        if i > 1:
            assert intake.take_joint_state(raw(state(i * MS + 1)),
                                           {'publication_sequence_number': i - 1}, 0) is None
    assert counts['other_writer'] == 2 and counts['accepted'] == 3
    intake.update_writers()
    assert intake.writer_names == ['/cpg', '/intruder']


def test_trajectories_lockstep_only_and_their_times():
    intake, counts, _ = make_intake()
    ok = intake.take_joint_trajectory(raw(trajectory(10 * MS, [0, MS, 2 * MS])), None, 10 * MS)
    assert ok is not None and ok.cover_ns == 11 * MS and ok.times_s.tolist() == [
        grid_seconds(t, MS, 1e-3) for t in (10 * MS, 11 * MS, 12 * MS)]
    for offsets in ([MS, 2 * MS], [0, 2 * MS, MS], [0, 2 * 10 ** 9]):
        intake.take_joint_trajectory(raw(trajectory(12 * MS, offsets)), None, 10 * MS)
    assert counts['trajectory_times'] == 3
    intake.take_joint_trajectory(raw(trajectory(12 * MS, [0])), None, 10 * MS)
    assert counts['length_mismatch'] == 1
    rt, counts_rt, _ = make_intake('realtime')
    rt.take_joint_trajectory(raw(trajectory(0, [0, MS])), None, 0)
    assert counts_rt['trajectory_not_lockstep'] == 1


def test_grid_seconds_is_the_simulators_time_and_ages_on_the_system_clock():
    h = 1e-3
    for k in (0, 1, 7, 12345, 30_000):
        assert grid_seconds(k * MS, MS, h) == k * h
    assert grid_seconds(5 * MS + 250, MS, h) == 5 * h + 250e-9
    assert system_clock_age_ns(10, 25) == 15
    assert system_clock_age_ns(0, 61 * 10 ** 9) is None


# ------------------------------------------------------------------ lockstep, stepping
def cmd(stamp_ms, cover_ms=None):
    c = Command(stamp_ms * MS, np.zeros(8), np.zeros(8))
    if cover_ms is not None:
        c.cover_ns = cover_ms * MS
    return c


def test_next_run_waits_runs_to_the_publish_grid_and_stops_at_the_next_command():
    assert next_run(deque(), 0, MS, 100, 10) is None
    q = deque([cmd(0), cmd(3), cmd(5)])
    cur, n, covered = next_run(q, 0, MS, 100, 10)
    assert cur is q[0] and n == 3 and covered          # up to the next command's stamp
    cur, n, _ = next_run(q, 4 * MS, MS, 100, 10)
    assert [c.stamp_ns for c in q] == [3 * MS, 5 * MS] and n == 1
    cur, n, _ = next_run(q, 5 * MS, MS, 100, 2)
    assert cur.stamp_ns == 5 * MS and n == 1            # covers only the step at 5 ms
    assert next_run(q, 6 * MS, MS, 100, 10) is None       # waits for a command >= 6 ms
    assert next_run(q, 6 * MS, MS, 100, 4, force_continue=True)[1:] == (4, False)
    q = deque([cmd(2, cover_ms=9)])                     # a stretch ahead of t
    cur, n, _ = next_run(q, 0, MS, 100, 10)
    assert cur is None and n == 2                        # the safe state up to its start
    cur, n, _ = next_run(q, 2 * MS, MS, 5, 10)
    assert cur is q[0] and n == 5                        # the budget


def test_steps_to_next_publish_and_the_start_gate():
    assert steps_to_next_publish({'odom': 10, 'imu': 4, 'wind': 0}, 7, 99) == 1
    assert steps_to_next_publish({'odom': 10, 'imu': 0}, 10, 99) == 10
    assert steps_to_next_publish({'odom': 0}, 3, 99) == 99
    have = {'/odom': 0}
    counters = {'/odom': lambda: have['/odom'], '/joint_commands': lambda: 1}
    gate = parse_required(['odom=2', '', 'joint_commands=1'], counters)
    assert [(t, n) for t, _, n in gate] == [('/odom', 2), ('/joint_commands', 1)]
    for bad in ('odom', 'odom=two', 'nowhere=1'):
        with pytest.raises(ValueError, match='required_subscribers'):
            parse_required([bad], counters)
    infos, warns, clock = [], [], [0.0]
    g = StartGate(gate, infos.append, lambda text, **kw: warns.append(text),
                  monotonic=lambda: clock[0])
    assert g.closed(1.0) and not warns
    clock[0] = 2.0
    assert g.closed(1.0) and warns == ['lockstep start: still waiting for subscribers: '
                                       '/odom has 0 of 2']
    have['/odom'] = 2
    assert not g.closed(1.0) and infos and not g.closed(1.0)


def test_tick_due():
    assert tick_due(5.0, None, 0.001) == 5.0
    assert tick_due(5.0, 400_000, 0.001) == pytest.approx(5.0 - 0.0006)
    assert tick_due(5.0, 2_000_000, 0.001) == 5.0        # never later than now


def test_the_parts_import_no_rclpy():
    from cpg_node_common.import_check import loaded_packages
    parts = ('node_params', 'command_intake', 'lockstep', 'realtime', 'stepping', 'messages')
    assert loaded_packages([f'cpg_flight_sim.{m}' for m in parts], ['rclpy']) == []
