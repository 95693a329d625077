"""Fault injection on the installed nodes, run as processes through the Launcher.

Each test has a ROS_DOMAIN_ID of its own (180-187) and flies a few seconds of simulated
time. What is injected and what must happen (docs/faults.md has the figures):

* the CPG killed mid-flight in realtime pacing: the simulator's watchdog puts the wings in
  the safe state and says so on /diagnostics; a restarted CPG's commands flow again;
* the CPG killed in lockstep: the simulator stops time, waits, and reports the wait on
  /diagnostics and in its log naming joint_commands; a CPG restarted in lockstep gets the
  flight going again;
* the controller killed: the CPG reports the timeout, holds its last parameters, and the
  commands (and the flight) go on;
* malformed joint_commands (NaN, inf, wrong lengths, unknown, missing and duplicate names,
  stamps going backwards, a stamp 1000 s ahead): every one refused and counted by reason
  on /diagnostics, and the flight identical to a clean one, bit for bit; the same at 10x
  the CPG's rate;
* invalid parameter sets sent to every node through /<node>/set_parameters: each refused
  with a reason, the value unchanged.

The recorder's own faults are tested in src/cpg_bringup/test/test_recorder.py:
``test_sigint_finishes_a_valid_file_with_counts`` (SIGINT: a valid, complete file) and
``test_sigkill_leaves_every_complete_chunk_readable`` (SIGKILL: every closed chunk reads).
"""
from __future__ import annotations

import math
import os
import signal
import threading
import time

import numpy as np
import pytest
from cpg_interfaces.msg import CpgParameters, CpgState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

import fault_helpers as fh
from cpg_bringup.launcher import Launcher, recorder_spec

pytestmark = pytest.mark.skipif(not fh.built(), reason='workspace not built: run make build')

JOINTS = ['right_flap', 'right_pitch', 'right_lead_lag', 'left_flap', 'left_pitch',
          'left_lead_lag']
WARN = DiagnosticStatus.WARN


def kill(launcher: Launcher, name: str) -> float:
    """SIGKILL a node's process group (no clean-up at all); returns the wall time."""
    proc = launcher.procs[name]
    proc.stopping = True            # expected: check() must not report it
    os.killpg(proc.popen.pid, signal.SIGKILL)
    proc.popen.wait(5)
    return time.monotonic()


def clock_s(box) -> float:
    return fh.stamp_s(box[-1][1].clock) if box else -1.0


def tips(msg: PoseArray) -> np.ndarray:
    return np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses])


# --------------------------------------------------------------------------- realtime CPG
def test_realtime_cpg_killed_watchdog_safe_state_then_restart(tmp_path):
    domain = 180
    with Launcher(tmp_path / 'run', env=fh.env_for(domain)) as launcher:
        probe = fh.Probe(domain)
        try:
            cmds = probe.listen('/joint_commands', JointState)
            diags = probe.listen('/diagnostics', DiagnosticArray)
            wing = probe.listen('/wingtips', PoseArray)
            launcher.start(fh.sim_spec('realtime', command_timeout_s=0.1))
            cpg = fh.cpg_spec('clock', use_sim_time=True)
            launcher.start(cpg)
            probe.wait(lambda: len(cmds) > 300, 30, 'commands from the CPG', launcher.check)
            # Before the first command the wings are in the safe state (watchdog active,
            # not counted as a trip); a status taken as commands start may still say so.
            def flowing():
                kv = (fh.last_status(diags, 'simulator') or [0, {}])[1]
                return kv.get('accepted', '0') != '0' and kv.get('watchdog_active') == 'False'
            probe.wait(flowing, 10, 'simulator status with commands flowing', launcher.check)
            st = fh.last_status(diags, 'simulator')
            assert st[1]['watchdog_trips'] == '0'

            t_kill = kill(launcher, 'cpg_network')

            def tripped():
                s = fh.last_status(diags, 'simulator')
                return s is not None and s[0] > t_kill and s[1]['watchdog_active'] == 'True'
            probe.wait(tripped, 5, 'watchdog report on /diagnostics', launcher.check)
            t_report, kv, level, message = fh.last_status(diags, 'simulator')
            assert level == WARN and 'safe state' in message and int(kv['watchdog_trips']) == 1
            print(f'watchdog reported {t_report - t_kill:.3f} s after the kill')
            # Wings held in the safe state (all joints 0): the wingtips stop moving.
            time.sleep(0.3)
            held = [tips(m) for t, m in list(wing) if t > t_report + 0.05]
            assert len(held) >= 10
            assert np.max(np.abs(np.array(held) - held[-1])) < 1e-9
            assert 'watchdog: no joint_commands' in fh.log_text(launcher, 'flight_sim')

            n_before = len(cmds)
            t_restart = time.monotonic()
            launcher.start(cpg)
            probe.wait(lambda: len(cmds) > n_before + 200, 60, 'commands after the restart',
                       launcher.check)
            t_flow = cmds[n_before][0]

            def recovered():
                s = fh.last_status(diags, 'simulator')
                return s is not None and s[0] > t_flow and s[1]['watchdog_active'] == 'False'
            probe.wait(recovered, 5, 'watchdog released', launcher.check)
            # Until the killed CPG's lease runs out (2 s, config/fastdds_localhost.xml) the
            # graph shows two writers, and the status says so; then it is OK.
            probe.wait(lambda: fh.last_status(diags, 'simulator')[2] == DiagnosticStatus.OK,
                       5, 'status OK after the restart', launcher.check)
            s = fh.last_status(diags, 'simulator')
            assert int(s[1]['watchdog_trips']) == 1
            time.sleep(0.3)
            moving = [tips(m) for t, m in list(wing) if t > s[0]]
            assert np.ptp(np.array(moving)[:, 0, 2]) > 0.01        # right tip flaps again
            print(f'commands again {t_flow - t_restart:.2f} s after the restart')
        finally:
            probe.close()


# --------------------------------------------------------------------------- lockstep CPG
def lockstep_stack(launcher, sim=None, cpg=None, odom_readers=1, command_writers=1):
    """The main job's order: the CPG and the controller first (they wait for their inputs),
    then, once their publishers show in the graph, the simulator behind its start gate."""
    launcher.start(fh.cpg_spec('lockstep', **(cpg or {})))
    launcher.start(fh.controller_spec())
    with launcher.graph() as g:
        launcher.wait_until(lambda: g.publishers('/joint_commands') and
                            g.publishers('/cpg_parameters'), 30.0, 'CPG and controller')
    # joint_commands=N: the CPG's writer (and a test's own) matched before the first step.
    launcher.start(fh.sim_spec('lockstep', required_subscribers=[
        f'odom={odom_readers}', f'joint_commands={command_writers}'],
                               **(sim or {})))


def test_lockstep_cpg_killed_simulator_waits_and_reports(tmp_path):
    domain = 181
    with Launcher(tmp_path / 'run', env=fh.env_for(domain)) as launcher:
        probe = fh.Probe(domain)
        try:
            clock = probe.listen('/clock', Clock, fh.BEST_EFFORT)
            diags = probe.listen('/diagnostics', DiagnosticArray)
            lockstep_stack(launcher, sim={'input_timeout_s': 0.5})
            probe.wait(lambda: clock_s(clock) > 0.5, 40, 'simulated time 0.5 s',
                       launcher.check)
            t_kill = kill(launcher, 'cpg_network')

            def waiting():
                s = fh.last_status(diags, 'simulator')
                return s is not None and s[0] > t_kill and s[1]['lockstep_timeouts'] == '1'
            probe.wait(waiting, 5, 'lockstep wait report', launcher.check)
            t_report, kv, _, message = fh.last_status(diags, 'simulator')
            assert kv['waiting_for'] == 'joint_commands' and int(kv['lockstep_timeouts']) == 1
            assert message.startswith('waiting') and 'joint_commands' in message
            t_sim = float(kv['sim_time_s'])
            time.sleep(1.0)                               # time stands still meanwhile
            kv = fh.last_status(diags, 'simulator')[1]
            assert float(kv['sim_time_s']) == t_sim and float(kv['waited_s']) > 1.0
            # /clock stands still too: the last one published (on its 100 Hz grid), again
            # now and then, never a new sample where the wait happens to fall.
            assert t_sim - 0.01 < clock_s(clock) <= t_sim
            log = fh.log_text(launcher, 'flight_sim')
            assert 'lockstep: waited' in log and 'for joint_commands' in log
            assert 'producer of /joint_commands' in log and 'still waiting' in log
            print(f'wait reported {t_report - t_kill:.2f} s after the kill at t = {t_sim} s')
        finally:
            probe.close()


def test_lockstep_cpg_restarted_the_flight_resumes(tmp_path):
    """A CPG restarted in lockstep: the flight should go on from where it stopped."""
    domain = 187
    with Launcher(tmp_path / 'run', env=fh.env_for(domain)) as launcher:
        probe = fh.Probe(domain)
        try:
            clock = probe.listen('/clock', Clock, fh.BEST_EFFORT)
            diags = probe.listen('/diagnostics', DiagnosticArray)
            lockstep_stack(launcher, sim={'input_timeout_s': 0.5})
            probe.wait(lambda: clock_s(clock) > 0.5, 40, 'simulated time 0.5 s',
                       launcher.check)
            kill(launcher, 'cpg_network')
            time.sleep(0.5)
            t_stuck = clock_s(clock)
            launcher.start(fh.cpg_spec('lockstep'))
            # The controller re-sends its last set when the simulator re-publishes the
            # state it waits at, so the new CPG (wait_for_parameters) gets one. The bound
            # covers the new process's start (importing rclpy, discovering its peers): 5 s
            # timed out once in CI on a loaded machine.
            probe.wait(lambda: clock_s(clock) > t_stuck + 0.1, 30,
                       'simulated time moving after the restart', launcher.check)
            print(f'stopped at t = {t_stuck:.3f} s; moving again after the restart')
        finally:
            probe.close()


# --------------------------------------------------------------------------- controller
def test_controller_killed_cpg_holds_last_parameters(tmp_path):
    domain = 182
    with Launcher(tmp_path / 'run', env=fh.env_for(domain)) as launcher:
        probe = fh.Probe(domain)
        try:
            clock = probe.listen('/clock', Clock, fh.BEST_EFFORT)
            diags = probe.listen('/diagnostics', DiagnosticArray)
            cmds = probe.listen('/joint_commands', JointState)
            sets = probe.listen('/cpg_parameters', CpgParameters)
            states = probe.listen('/cpg_state', CpgState)
            lockstep_stack(launcher, cpg={'input_timeout_s': 0.5})
            probe.wait(lambda: clock_s(clock) > 0.8, 40, 'simulated time 0.8 s',
                       launcher.check)
            probe.wait(lambda: fh.last_status(diags, 'cpg_network') is not None, 5,
                       'a CPG status', launcher.check)
            timeouts_before = int(fh.last_status(diags, 'cpg_network')[1]['timeouts'])
            t_kill = kill(launcher, 'flight_controller')
            # Sets published just before the kill may still be on their way to the probe:
            # the last one is the last to arrive once nothing more has for 0.3 s.
            n, end = len(sets), time.monotonic() + 3.0
            while time.monotonic() < end:
                time.sleep(0.3)
                if len(sets) == n:
                    break
                n = len(sets)
            last_set = sets[-1][1]
            t_last_set = fh.stamp_s(last_set.header.stamp)

            def timed_out():
                s = fh.last_status(diags, 'cpg_network')
                return s is not None and s[0] > t_kill and s[2] == WARN
            probe.wait(timed_out, 5, 'CPG timeout report', launcher.check)
            _, kv, _, message = fh.last_status(diags, 'cpg_network')
            assert int(kv['timeouts']) == timeouts_before + 1
            assert 'holding the last parameters' in message
            assert 'cpg_parameters' in message
            # Commands go on, well past the last promise (t_last_set + period_s).
            horizon = t_last_set + last_set.period_s
            probe.wait(lambda: fh.stamp_s(cmds[-1][1].header.stamp) > horizon + 1.0, 20,
                       '1 s of commands after the last parameter set', launcher.check)
            probe.wait(lambda: clock_s(clock) > horizon + 0.5, 20,   # the simulator follows
                       'the simulator following the commands', launcher.check)
            after = [m for _, m in list(states) if fh.stamp_s(m.header.stamp) > horizon + 0.1]
            assert after and all(m.frequency_hz == pytest.approx(last_set.frequency_hz) and
                                 m.sigma == pytest.approx(last_set.sigma) for m in after)
            assert len(sets) and fh.stamp_s(sets[-1][1].header.stamp) == t_last_set
        finally:
            probe.close()


# --------------------------------------------------------------------------- bad input
def malformed(kind: str, stamp_ns: int) -> JointState:
    """One refused joint command of the given kind (all others valid)."""
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    m.name = list(JOINTS)
    m.position = [0.1] * 6
    m.velocity = [0.0] * 6
    if kind == 'nan':
        m.position[2] = math.nan
    elif kind == 'inf':
        m.velocity[4] = math.inf
    elif kind == 'short_position':
        m.position = [0.1] * 5
    elif kind == 'long_velocity':
        m.velocity = [0.0] * 7
    elif kind == 'unknown_name':
        m.name[3] = 'left_tail'
    elif kind == 'missing_name':
        m.name = m.name[:5]
        m.position, m.velocity = m.position[:5], m.velocity[:5]
    elif kind == 'duplicate_name':
        m.name[5] = 'left_flap'
    elif kind == 'backwards':
        pass                        # valid, stamped before what the simulator holds
    elif kind == 'far_ahead':       # valid, stamped 1000 s ahead of the simulated time
        m.header.stamp.sec += 1000
    return m


KINDS = {'nan': 'non_finite', 'inf': 'non_finite', 'short_position': 'length_mismatch',
         'long_velocity': 'length_mismatch', 'unknown_name': 'unknown_name',
         'missing_name': 'missing_name', 'duplicate_name': 'duplicate_name',
         'backwards': 'stamp_backwards', 'far_ahead': 'stamp_ahead'}
FLIGHT_S = 1.5
FLOOD_FROM_S = 0.2
# The flooded flight at most at this real-time factor: the flooder (one Python thread,
# ~10 CPG commands' worth of publishing per command) keeps its multiple on a loaded
# 2-core machine at 0.2 (at 0.5 it fell to 4.4x there).
FLOOD_PACING = 0.2
# Wall-clock timeouts long enough that a loaded machine cannot trip them: a flight then
# stays deterministic however slow it gets (the CPG's default 1 s free-run would not).
PATIENT = {'input_timeout_s': 60.0}


def fly(tmp_path, domain, rate_multiple: float, patient: bool = True,
        single_writer: bool = True):
    """A lockstep flight of FLIGHT_S simulated seconds; with rate_multiple > 0, malformed
    commands (every kind in turn) at that multiple of the CPG's command rate from
    FLOOD_FROM_S on. Returns (odom by stamp, final simulator status, flood figures).
    single_writer False: the simulator checks the flooder's commands one by one (with it,
    the default in lockstep, they are refused as another writer's)."""
    timeouts = dict(PATIENT) if patient else {}
    sim = dict(timeouts, single_writer=single_writer)
    if rate_multiple > 0:
        # Paced: a free-running flight on a fast machine sends more commands per second
        # than one Python publisher can multiply; at most FLOOD_PACING simulated s per wall
        # s keeps the flood at its multiple anywhere. Lockstep results do not depend on it.
        sim['lockstep_real_time_factor'] = FLOOD_PACING
    with Launcher(tmp_path / f'run{domain}', env=fh.env_for(domain)) as launcher:
        probe = fh.Probe(domain)
        try:
            clock = probe.listen('/clock', Clock, fh.BEST_EFFORT)
            diags = probe.listen('/diagnostics', DiagnosticArray)
            odom = probe.listen('/odom', Odometry)
            cmds = probe.listen('/joint_commands', JointState)
            pub = probe.publisher(JointState, '/joint_commands')
            lockstep_stack(launcher, sim=sim, cpg=timeouts, odom_readers=2,
                           command_writers=2)
            probe.wait(lambda: clock_s(clock) > FLOOD_FROM_S, 40, 'the flight to start',
                       launcher.check)
            figures = {}
            stop = threading.Event()
            thread = None
            if rate_multiple > 0:
                n0, t0, c0 = len(cmds), time.monotonic(), clock_s(clock)
                time.sleep(0.3)
                rate = (len(cmds) - n0) / (time.monotonic() - t0)
                per_sim_s = (len(cmds) - n0) / (clock_s(clock) - c0)
                # The probe would receive the flood too (and spend the flooder's CPU on it).
                probe.stop_listening(cmds)
                sent = {k: 0 for k in KINDS}
                figures.update(cpg_rate_hz=rate, sent=sent)

                def flooder():
                    # Locked to the CPG's rate: rate_multiple messages per CPG command (the
                    # commands counted by the simulated time they cover), so that a flight
                    # the flood slows down is flooded at the same multiple, not more.
                    kinds = list(KINDS)
                    # built once: making a JointState costs about as much as publishing it
                    msgs = [malformed(kind, 100_000_000) for kind in kinds]   # 0.1 s: past
                    start, clock0, i = time.monotonic(), clock_s(clock), 0
                    while not stop.is_set():
                        due = rate_multiple * per_sim_s * (clock_s(clock) - clock0)
                        if i >= due:
                            time.sleep(0.0005)
                            continue
                        j = i % len(kinds)
                        pub.publish(msgs[j])
                        sent[kinds[j]] += 1
                        i += 1
                    wall = time.monotonic() - start
                    figures['achieved_hz'] = i / wall
                    figures['flood_s'] = wall
                    figures['multiple'] = i / max(1e-9, per_sim_s * (clock_s(clock) - clock0))
                thread = threading.Thread(target=flooder, daemon=True)
                thread.start()
            t_fly = time.monotonic()
            try:
                probe.wait(lambda: clock_s(clock) > FLIGHT_S, 60, f'{FLIGHT_S} s of flight',
                           launcher.check)
            finally:
                stop.set()
                if thread is not None:
                    thread.join(5)
            figures['rtf'] = (FLIGHT_S - FLOOD_FROM_S) / (time.monotonic() - t_fly)
            # The last counts reach /diagnostics (period 0.5 s); with a flood, until every
            # message sent is counted or 3 s have passed.
            time.sleep(0.6)
            status = fh.last_status(diags, 'simulator')
            end = time.monotonic() + 3.0
            total = sum(figures.get('sent', {}).values())
            while (int(status[1]['rejected_total']) < total and time.monotonic() < end):
                time.sleep(0.25)
                status = fh.last_status(diags, 'simulator')
            by_stamp = {}
            for _, m in list(odom):
                p, q, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
                by_stamp[fh.stamp_ns(m.header.stamp)] = (
                    p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.linear.x, v.linear.y, v.linear.z,
                    v.angular.x, v.angular.y, v.angular.z)
            return by_stamp, status, figures
        finally:
            probe.close()


@pytest.fixture(scope='module')
def clean_flight(tmp_path_factory):
    return fly(tmp_path_factory.mktemp('clean'), 183, 0.0)


def largest_difference(a: dict, b: dict):
    common = sorted(set(a) & set(b))
    assert common and common[-1] >= int(1.4e9), 'the flights do not overlap'
    return len(common), max(max(abs(x - y) for x, y in zip(a[s], b[s])) for s in common)


def test_malformed_commands_are_refused_counted_and_the_flight_unchanged(tmp_path,
                                                                         clean_flight):
    """Every kind of malformed command in turn, one per CPG command (the flood below is
    ten)."""
    clean, clean_status, _ = clean_flight
    flooded, status, figures = fly(tmp_path, 184, 1.0, single_writer=False)
    kv, sent = status[1], figures['sent']
    print(f"CPG {figures['cpg_rate_hz']:.0f} commands/s; malformed "
          f"{figures['achieved_hz']:.0f}/s ({figures['multiple']:.2f}x the CPG's commands), "
          f"{sum(sent.values())} sent; counters {kv}")
    assert clean_status[1]['rejected_total'] == '0'
    assert int(kv['rejected_total']) == sum(sent.values())    # every one taken, refused
    for counter in set(KINDS.values()):
        assert int(kv[counter]) == sum(n for k, n in sent.items() if KINDS[k] == counter)
    assert status[2] == WARN and 'rejected' in status[3]
    n, diff = largest_difference(clean, flooded)
    print(f'{n} odometry samples compared, largest difference {diff:g}')
    assert diff == 0.0                                   # lockstep: bit for bit


def test_flood_at_10x_is_refused_and_counted(tmp_path, clean_flight):
    """Malformed commands at 10x the CPG's rate, from a second writer, with the default
    timeouts and single_writer: every one is taken, refused as another writer's and
    counted, and the flight is the one without them, bit for bit (the
    simulator drains its keep-all reader on each callback: the flood neither evicts the
    CPG's commands nor holds them back)."""
    clean, _, _ = clean_flight
    flooded, status, figures = fly(tmp_path, 186, 10.0, patient=False)
    kv, sent = status[1], figures['sent']
    total = sum(sent.values())
    print(f"CPG {figures['cpg_rate_hz']:.0f} commands/s before the flood; flood "
          f"{figures['multiple']:.1f}x the CPG's commands, {figures['achieved_hz']:.0f}/s "
          f"for {figures['flood_s']:.1f} s, {total} sent; flight at real-time factor "
          f"{figures['rtf']:.2f}; counters {kv}")
    assert figures['multiple'] > 0.9 * 10.0, 'the flooder fell behind'
    # What reaches the simulator is refused and counted by reason, none of it accepted
    # (one accepted command per step: the CPG's). The flooder's own keep-last writer
    # drops what the back-pressured reader has not acknowledged, so fewer than were
    # sent may arrive.
    # With single_writer (the lockstep default) they are all another writer's.
    taken = int(kv['rejected_total'])
    assert 0.5 * total < taken <= total
    # The flight goes on while the status is read: the command for the step in hand may
    # be accepted already; and when a wait makes the CPG send a period's commands again,
    # the one stamped at the command in force counts as accepted once more (on a loaded
    # machine, a few per thousand steps). None of the flood's is: they are all counted as
    # another writer's below.
    steps = int(kv['steps'])
    assert steps <= int(kv['accepted']) <= steps + 1 + steps // 100
    assert int(kv['other_writer']) == taken
    assert kv['second_writer'] == 'True' and '/fault_probe' in kv['writer_names']
    assert kv['terminal_event'] == ''
    assert kv['lockstep_timeouts'] == '0'
    n, diff = largest_difference(clean, flooded)
    print(f'{n} odometry samples compared, largest difference {diff:g}; the simulator '
          f'took and refused {taken} of {total} ({100 * taken / total:.1f} %)')
    assert diff == 0.0                                       # lockstep: bit for bit


# --------------------------------------------------------------------------- parameters
P = Parameter
INVALID = {
    'flight_sim': [
        (P('step_s', value=0.0007), 'read-only while flying'),
        (P('odom_rate_hz', value=300.0), 'whole multiple'),
        (P('pacing', value='realtime'), 'read-only'),
        (P('lockstep_on_timeout', value='later'), "'wait' or 'continue'"),
        (P('safe_joint_positions_deg', value=[0.0] * 5), 'finite angles'),
        (P('safe_joint_positions_deg', value=[math.nan] * 6), 'finite angles'),
        (P('initial_position_ned_m', value=[0.0, 0.0, 10.0]), 'read-only while flying'),
        (P('world_frame_id', value=''), 'must not be empty'),
        (P('real_time_factor', value=1000.0), 'range'),
        (P('step_s', value='fast'), 'type'),
        (P('vehicle_config', value='/nonexistent/vehicle.yaml'), 'read-only while flying'),
    ],
    'cpg_network': [
        (P('split_cycle_delta_rad_s', value=40.0), 'omega / 2'),
        (P('frequency_hz', value=0.0), 'range'),
        (P('frequency_hz', value=math.nan), ''),
        (P('amplitude_deg.right_flap', value=-5.0), 'range'),
        (P('pacing', value='clock'), 'read-only'),
        (P('step_size_s', value=0.002), 'read-only'),
        (P('publish_decimation', value=0), 'range'),
        (P('publish_decimation', value=2), 'lockstep pacing'),
        (P('sigma', value=5.0), 'range'),
        (P('coupling_gain', value='strong'), 'type'),
    ],
    'flight_controller': [
        (P('frequency_hz', value=math.nan), ''),
        (P('k_theta', value=math.inf), ''),
        (P('mode', value='hover'), 'mode'),
        # Below the frequency in force (after the scenario's event at t = 1.5 s) or in
        # force later (before it): refused either way, by whichever check sees it.
        (P('frequency_max_hz', value=5.0), ("scenario's event at t = 1.5 s",
                                             'must lie in [frequency_min_hz')),
        (P('period_s', value=0.02), 'read-only'),
        (P('scenario_file', value='/tmp/other.yaml'), 'read-only'),
        (P('amp_flap_deg', value=100.0), 'range'),
        (P('yaw_damping', value='yes'), 'type'),
        (P('beat_gain', value=[0.1] * 5), 'must be 48 finite numbers'),
        (P('beat_state_ref', value=[math.nan] * 8), 'finite'),
        (P('beat_rate_limit_deg', value=-1.0), ''),
    ],
    'recorder': [
        (P('chunk_size', value=10), ''),
        (P('queue_depth', value=0), ''),
        (P('compression', value='bogus'), 'read-only'),
        (P('output', value='/tmp/elsewhere'), 'read-only'),
        (P('discovery_period_s', value='often'), ''),
    ],
}


def test_invalid_parameters_are_refused_with_a_reason_and_change_nothing(tmp_path):
    domain = 185
    with Launcher(tmp_path / 'run', env=fh.env_for(domain)) as launcher:
        launcher.start(recorder_spec(str(tmp_path / 'rec'), params_file=str(
            fh.CONFIG / 'recorder.yaml')))
        lockstep_stack(launcher)
        probe = fh.Probe(domain)
        try:
            clock = probe.listen('/clock', Clock, fh.BEST_EFFORT)
            probe.wait(lambda: clock_s(clock) > 0.1, 40, 'the flight to start',
                       launcher.check)
            failures = []
            for node, cases in INVALID.items():
                names = sorted({p.name for p, _ in cases})
                before = probe.get_parameters(node, names)
                results = probe.set_parameters(node, [p for p, _ in cases])
                for (p, expected), res in zip(cases, results):
                    print(f'{node}.{p.name} = {p.value!r}: successful={res.successful} '
                          f'reason={res.reason!r}')
                    options = (expected,) if isinstance(expected, str) else expected
                    if res.successful or not res.reason or not any(
                            e in res.reason for e in options):
                        failures.append((node, p.name, p.value, res.successful, res.reason))
                after = probe.get_parameters(node, names)
                for n in names:
                    same = (before[n] == after[n]) or (
                        isinstance(before[n], float) and math.isnan(before[n]) and
                        math.isnan(after[n]))
                    if not same:
                        failures.append((node, n, 'changed', before[n], after[n]))
            launcher.check()                         # and every node is still up
            assert not failures, failures
        finally:
            probe.close()


# --------------------------------------------------------------------------- HIL bench
def test_hil_bench_runs_and_prints_one_json_line(tmp_path):
    """The realtime bench end to end, briefly: figures present (their values are measured
    and reported, docs/faults.md, not asserted)."""
    import json
    import subprocess
    import sys
    proc = subprocess.run(
        [sys.executable, '-m', 'cpg_bringup.hil_bench', '--seconds', '3', '--toggle-s', '0.25',
         '--command-rate-hz', '200', '--domain-id', '188', '--out', str(tmp_path / 'hil')],
        capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    print(proc.stdout)
    assert result['lateness_ms']['n'] > 1000 and result['lateness_ms']['p50'] is not None
    assert result['effect_latency_ms']['n'] >= 5 and result['toggles'] >= 10
    assert result['command_rate_measured_hz'] == pytest.approx(200.0, rel=0.05)
    assert 0.0 <= result['miss_fraction'] <= 1.0 and result['terminal_event'] == ''
    own = result['sim_timing']                 # the simulator's own clock, from /diagnostics
    # Counts, not rates: a loaded machine runs the realtime simulator late, and then times
    # fewer of the commands (they are still counted and reported).
    assert own['steps_timed'] > 1000 and own['commands_timed'] >= 5
    assert 0.0 < own['step_lateness_ms']['p50'] <= own['step_lateness_ms']['p99']
    assert 0.0 < own['command_to_effect_ms']['p50'] <= own['command_to_effect_ms']['p99']
