"""flight_sim_node in-process: a fresh rclpy Context per test, its own ROS_DOMAIN_ID."""

import math
import os
import time

import numpy as np
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
DOMAIN_ID = 163

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseArray, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from cpg_flight_sim.node import FlightSimNode, ns_to_stamp, ros_to_state  # noqa: E402
from cpg_flight_sim.params import JOINT_NAMES, load_vehicle_config  # noqa: E402
from cpg_flight_sim.simulator import Simulator  # noqa: E402

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def flap(t, f=10.0):
    w = 2 * math.pi * f
    a = np.radians([50.0, 30.0, 15.0])
    ph = np.array([0.0, math.pi / 2, 0.0])
    b = np.radians([0.0, 0.0, -5.0])
    pos = a * np.sin(w * t + ph) + b
    vel = a * w * np.cos(w * t + ph)
    return np.concatenate([pos, pos]), np.concatenate([vel, vel])


def joint_msg(stamp_ns, pos, vel, names=JOINT_NAMES):
    m = JointState()
    m.header.stamp = ns_to_stamp(stamp_ns)
    m.name = list(names)
    m.position = [float(v) for v in pos]
    m.velocity = [float(v) for v in vel]
    return m


def odom_state(m):
    p = m.pose.pose.position
    q = m.pose.pose.orientation
    v = m.twist.twist.linear
    w = m.twist.twist.angular
    return ros_to_state([p.x, p.y, p.z], [q.x, q.y, q.z, q.w], [v.x, v.y, v.z],
                        [w.x, w.y, w.z])


class Harness:
    def __init__(self, overrides=()):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN_ID)
        self.node = FlightSimNode(context=self.ctx, parameter_overrides=list(overrides))
        self.probe = rclpy.create_node('probe', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.probe)
        self.odom, self.imu, self.diags, self.tips, self.wrench, self.clock = \
            [], [], [], [], [], []
        self.probe.create_subscription(Odometry, 'odom', self.odom.append, RELIABLE)
        self.probe.create_subscription(Imu, 'imu', self.imu.append, BEST_EFFORT)
        self.probe.create_subscription(PoseArray, 'wingtips', self.tips.append, RELIABLE)
        self.probe.create_subscription(WrenchStamped, 'aero_wrench', self.wrench.append,
                                       RELIABLE)
        self.probe.create_subscription(ClockMsg, '/clock', self.clock.append, BEST_EFFORT)
        self.probe.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.pub = self.probe.create_publisher(JointState, 'joint_commands', RELIABLE)

    def spin(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.002)
            if until is not None and until():
                return True
        return False

    def wait_matched(self):
        assert self.spin(5.0, lambda: self.pub.get_subscription_count() > 0
                         and self.node._pub_odom.get_subscription_count() > 0)

    def last_diag(self):
        return self.diags[-1].status[0] if self.diags else None

    def close(self):
        self.ex.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def harness():
    made = []

    def make(**overrides):
        h = Harness([Parameter(k, value=v) for k, v in overrides.items()])
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()


@pytest.mark.parametrize('every', [1, 3])
def test_lockstep_reproduces_the_in_process_simulation(harness, every):
    """Commands every step, or every 3rd step (held and extrapolated in between)."""
    h = harness()
    h.wait_matched()
    n = 400
    cmds = {k: flap(k * 1e-3) for k in range(0, n, every)}
    for k, (p, v) in cmds.items():
        h.pub.publish(joint_msg(k * 1_000_000, p, v))
    n_end = max(cmds) + 1
    assert h.spin(20.0, lambda: any(m.header.stamp.nanosec == n_end * 1_000_000
                                    for m in h.odom))
    # the same commands in process
    sim = Simulator(load_vehicle_config())
    ref = {0: sim.state}
    for k in range(n_end):
        if k in cmds:
            sim.set_command(*cmds[k], stamp=(k * 1_000_000) * 1e-9)
        sim.step()
        ref[sim.k] = sim.state
    got = {(m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec) // 1_000_000: odom_state(m)
           for m in h.odom}
    assert set(range(0, n_end, 10)) <= set(got)
    worst = 0.0
    for k in range(0, n_end, 10):
        x, r = got[k], ref[k]
        if np.dot(x[6:10], r[6:10]) < 0:
            x[6:10] *= -1
        worst = max(worst, np.max(np.abs(x - r) / (1.0 + np.abs(r))))
    assert worst < 1e-9, worst
    assert h.node.simulator.t == pytest.approx(n_end * 1e-3)
    # the other streams came with the state
    assert h.spin(1.0, lambda: h.tips and h.wrench and h.clock)
    assert len(h.tips[-1].poses) == 2 and h.tips[-1].header.frame_id == 'base_link'
    assert h.odom[-1].header.frame_id == 'odom' and h.odom[-1].child_frame_id == 'base_link'


def trajectory_msg(stamp_ns, points, h_ns=1_000_000, names=JOINT_NAMES):
    m = JointTrajectory()
    m.header.stamp = ns_to_stamp(stamp_ns)
    m.joint_names = list(names)
    for i, (p, v) in enumerate(points):
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in p]
        pt.velocities = [float(x) for x in v]
        pt.time_from_start.nanosec = i * h_ns
        m.points.append(pt)
    return m


def test_lockstep_trajectories_are_interpolated_as_in_process(harness):
    """A control period's points per JointTrajectory (ends included), Hermite-interpolated:
    the node's flight is the in-process run_schedule(interpolation='hermite') bit for bit
    (the same arithmetic), and not the held-command flight."""
    h = harness()
    h.probe.pub_traj = h.probe.create_publisher(JointTrajectory, 'joint_trajectory', RELIABLE)
    assert h.spin(5.0, lambda: h.probe.pub_traj.get_subscription_count() > 0
                  and h.node._pub_odom.get_subscription_count() > 0)
    periods, n = 30, 10
    for c in range(periods):
        k0 = c * n
        pts = [flap((k0 + i) * 1e-3) for i in range(n + 1)]
        h.probe.pub_traj.publish(trajectory_msg(k0 * 1_000_000, pts))
    n_end = periods * n
    assert h.spin(20.0, lambda: any(m.header.stamp.nanosec == n_end * 1_000_000
                                    for m in h.odom))
    sim = Simulator(load_vehicle_config())
    held = Simulator(load_vehicle_config())
    for c in range(periods):
        k0 = c * n
        t = np.array([(k0 + i) * sim.h for i in range(n + 1)])
        pv = [flap(x) for x in t]
        pos, vel = np.array([p for p, _ in pv]), np.array([v for _, v in pv])
        sim.run_schedule(t, pos, vel, n, interpolation='hermite')
        held.run_schedule(t[:n], pos[:n], vel[:n], n)
    got = {(m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec) // 1_000_000: odom_state(m)
           for m in h.odom}
    x, r = got[n_end], sim.state
    if np.dot(x[6:10], r[6:10]) < 0:
        x[6:10] *= -1
    assert np.max(np.abs(x - r) / (1.0 + np.abs(r))) < 1e-12
    assert np.max(np.abs(held.state[3:6] - r[3:6])) > 1e-6    # the interpolation matters
    assert h.node.counts()['accepted'] == periods


def test_node_survives_malformed_joint_states(harness):
    h = harness()
    h.wait_matched()
    p, v = flap(0.0)
    names = list(JOINT_NAMES)
    bad = []
    m = joint_msg(0, p, v, names[:5])
    bad.append(m)                                              # missing name
    m = joint_msg(0, list(p) + [0.0], list(v) + [0.0], names + ['tail'])
    bad.append(m)                                              # unknown name
    m = joint_msg(0, p, v)
    m.position = m.position[:4]
    bad.append(m)                                              # length mismatch
    m = joint_msg(0, p, v)
    m.position[2] = float('nan')
    bad.append(m)                                              # NaN
    m = joint_msg(0, p, v)
    m.velocity[0] = float('inf')
    bad.append(m)                                              # inf
    m = joint_msg(0, p, v, [names[0]] * 6)
    bad.append(m)                                              # duplicates
    bad.append(JointState())                                   # empty
    k = 0
    for rep in range(20):
        for b in bad:
            b.header.stamp = ns_to_stamp(k * 1_000_000)
            h.pub.publish(b)
        pos, vel = flap(k * 1e-3)
        if rep % 5 == 4:
            pos = pos.copy()
            pos[0] = 3.0                                       # beyond the flap limit: clamp
        h.pub.publish(joint_msg(k * 1_000_000, pos, vel))
        if rep % 7 == 6:
            h.pub.publish(joint_msg((k - 3) * 1_000_000, pos, vel))   # stamp backwards
        if rep % 9 == 8:
            h.pub.publish(joint_msg(k * 1_000_000 + 10**12, pos, vel))  # 1000 s ahead
        k += 5
    assert h.spin(10.0, lambda: h.node.counts()['accepted'] == 20
                  and h.node.simulator.k == 96)
    c = h.node.counts()
    assert c['missing_name'] == 40 and c['unknown_name'] == 20
    assert c['length_mismatch'] == 20 and c['non_finite'] == 40
    assert c['duplicate_name'] == 20 and c['stamp_backwards'] == 2
    assert c['stamp_ahead'] == 2          # refused, so the commands after them still count
    assert c['clamped_angles'] == 4
    assert h.spin(5.0, lambda: len(h.diags) > 0)
    d = h.last_diag()
    vals = {kv.key: kv.value for kv in d.values}
    assert int(vals['rejected_total']) == 144
    assert h.odom and all(np.all(np.isfinite(odom_state(m))) for m in h.odom)
    assert np.all(np.isfinite(h.node.simulator.state))


def test_invalid_parameters_are_refused_with_a_reason(harness):
    h = harness()
    r = h.node.set_parameters([Parameter('odom_rate_hz', value=300.0)])[0]
    assert not r.successful and 'whole' in r.reason
    r = h.node.set_parameters([Parameter('vehicle_config', value='/nonexistent.yaml')])[0]
    assert not r.successful and 'does not exist' in r.reason
    r = h.node.set_parameters([Parameter('pacing', value='realtime')])[0]
    assert not r.successful and 'read-only' in r.reason
    r = h.node.set_parameters([Parameter('initial_position_ned_m', value=[0.0, 0.0, 5.0])])[0]
    assert not r.successful and 'below the ground' in r.reason
    r = h.node.set_parameters([Parameter('safe_joint_positions_deg', value=[1.0, 2.0])])[0]
    assert not r.successful and 'safe_joint_positions_deg' in r.reason
    r = h.node.set_parameters([Parameter('odom_rate_hz', value=50.0)])[0]
    assert r.successful
    r = h.node.set_parameters([Parameter('initial_velocity_body_m_s', value=[3.0, 0.0, 0.0])])[0]
    assert r.successful and h.node.simulator.state[3] == 3.0


def test_reset_service_and_lockstep_wait_report(harness):
    h = harness(input_timeout_s=0.1)
    h.wait_matched()
    for k in range(30):
        h.pub.publish(joint_msg(k * 1_000_000, *flap(k * 1e-3)))
    assert h.spin(5.0, lambda: h.node.simulator.k == 30)
    assert h.spin(3.0, lambda: h.diags and 'waiting' in h.last_diag().message)
    assert 'joint_commands' in h.last_diag().message
    assert h.node.counts()['lockstep_timeouts'] == 1
    cli = h.probe.create_client(Trigger, 'flight_sim/reset')
    assert cli.wait_for_service(timeout_sec=3.0)
    fut = cli.call_async(Trigger.Request())
    assert h.spin(3.0, lambda: fut.done())
    assert fut.result().success and h.node.simulator.k == 0


def test_realtime_watchdog_and_ground_event(harness):
    h = harness(pacing='realtime', real_time_factor=5.0, command_timeout_s=0.02,
                initial_position_ned_m=[0.0, 0.0, -10.0], initial_velocity_body_m_s=[0.0, 0.0,
                                                                                   0.0])
    h.wait_matched()
    h.pub.publish(joint_msg(0, *flap(0.0)))
    assert h.spin(10.0, lambda: h.node.simulator.terminated)
    ev = h.node.simulator.event
    assert ev.kind == 'ground' and 'hit the ground' in ev.message
    assert h.node.counts()['watchdog_trips'] >= 1
    assert h.spin(3.0, lambda: h.diags and h.last_diag().level == DiagnosticStatus.ERROR)
    assert 'hit the ground' in h.last_diag().message
    assert all(np.all(np.isfinite(odom_state(m))) for m in h.odom)


def test_two_segment_vehicle_takes_the_fold_joints(harness, tmp_path):
    import yaml
    cfg = tmp_path / 'vehicle_two_segment.yaml'
    cfg.write_text(yaml.safe_dump({'wing': {'two_segment': True, 'fold_joint_radius_m': 0.16}}))
    h = harness(vehicle_config=str(cfg))
    h.wait_matched()
    names8 = list(JOINT_NAMES) + ['right_wing_fold', 'left_wing_fold']
    p, v = flap(0.0)
    h.pub.publish(joint_msg(0, p, v))                                   # 6 names: missing
    h.pub.publish(joint_msg(0, list(p) + [0.3, 0.3], list(v) + [1.0, 1.0], names8))
    assert h.spin(5.0, lambda: h.node.simulator.k == 1)
    c = h.node.counts()
    assert c['missing_name'] == 1 and c['accepted'] == 1
    jp, _ = h.node.simulator.joints()
    assert jp[6] == pytest.approx(0.3 + 1e-3) and jp[7] == pytest.approx(0.3 + 1e-3)


def test_stamp_ahead_is_measured_from_the_nearer_clock_never_the_last_command(harness):
    """Realtime pacing with sim-time stamps (a CPG on /clock): one stamped 1000 s ahead is
    refused (ahead of the simulated time, however far behind the system clock it is);
    wall-clock stamps are taken. In lockstep a chain of commands each 0.6 s after the one
    before (each within the 1-s lead of the one before) is accepted only as far as the
    lead from the simulated time reaches (issue 21, case 4: measured from the newest
    accepted command, the chain went through)."""
    h = harness(pacing='realtime', initial_position_ned_m=[0.0, 0.0, -10000.0],
                hold_attitude=True)
    h.wait_matched()
    p, v = flap(0.0)
    for stamp in (0, 10**12, 1_000_000, time.time_ns(), time.time_ns() + 2 * 10**9):
        h.pub.publish(joint_msg(stamp, p, v))
    assert h.spin(5.0, lambda: h.node.counts()['accepted'] + h.node.counts()['stamp_ahead']
                  == 5)
    c = h.node.counts()
    assert c['stamp_ahead'] == 2 and c['accepted'] == 3
    # lockstep, held at t = 0 by its start gate (no odometry reader matches 5)
    h2 = harness(required_subscribers=['odom=5'])
    h2.wait_matched()
    for k in range(5):
        h2.pub.publish(joint_msg(k * 600_000_000, p, v))   # 0.6 s apart: 2.4 s ahead at last
    assert h2.spin(5.0, lambda: h2.node.counts()['accepted'] +
                   h2.node.counts()['stamp_ahead'] == 5)
    c = h2.node.counts()
    assert h2.node.simulator.k == 0
    assert c['accepted'] == 2 and c['stamp_ahead'] == 3


def test_realtime_loop_times_itself(harness):
    """Realtime pacing reports how late each step's state was ready and each command's
    stamp-to-effect time on /diagnostics; ~/reset_timing starts them again. Commands
    stamped on the system clock every 5 ms (as a CPG on the wall clock)."""
    h = harness(pacing='realtime', initial_position_ned_m=[0.0, 0.0, -10000.0],
                hold_attitude=True, diagnostics_period_s=0.1, realtime_deadline_s=0.002)
    h.wait_matched()

    def run(seconds):
        end = time.monotonic() + seconds
        sent = 0
        while time.monotonic() < end:
            p, v = flap(time.time())
            h.pub.publish(joint_msg(time.time_ns(), p, v))
            sent += 1
            h.spin(0.005)
        return sent

    def values():
        n = len(h.diags)
        assert h.spin(2.0, lambda: len(h.diags) > n)
        return {kv.key: kv.value for kv in h.last_diag().values}

    run(1.0)
    vals = values()
    steps, timed = int(vals['steps']), int(vals['steps_timed'])
    assert 0 < timed <= steps                          # every step integrated is timed
    lat50, lat99, lat_max = (float(vals[f'step_lateness_ms_{p}']) for p in ('p50', 'p99', 'max'))
    assert 0.0 < lat50 <= lat99 <= lat_max
    assert 0 <= int(vals['deadline_misses']) <= timed
    commands = int(vals['commands_timed'])
    assert 0 < commands <= int(vals['accepted'])
    eff50, eff99 = float(vals['command_to_effect_ms_p50']), float(vals['command_to_effect_ms_p99'])
    assert 0.0 < eff50 <= eff99 < 1000.0               # on the system clock, not sim time
    client = h.probe.create_client(Trigger, 'flight_sim/reset_timing')
    assert client.wait_for_service(timeout_sec=5.0)
    fut = client.call_async(Trigger.Request())
    assert h.spin(5.0, fut.done) and fut.result().success
    vals = values()
    assert int(vals['steps_timed']) < timed and int(vals['steps']) >= steps
