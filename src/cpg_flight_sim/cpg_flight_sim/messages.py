"""flight_sim_node's outputs: the messages of the simulator's state (REP-103/REP-147 on
every topic: ENU/FLU, converted by `frames`), their publishing per stream, and the
/diagnostics status.

The builders (`odometry`, `imu`, `wrench`, `pose_array`, `vector3`) are plain functions of
numbers (message packages, no rclpy); :class:`StatePublisher` publishes a stream at a step
on publishers the node created (anything with ``publish(msg)``).
"""
from __future__ import annotations

from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu

from cpg_node_common.stamps import ns_to_stamp

from . import frames
from .command_intake import COMMAND_TOPIC, REJECT_REASONS
from .node_params import PUB_STREAMS
from .simulator import ImuReading


def finite(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)


def odometry(stamp, p, q, v, w, world_frame: str, body_frame: str) -> Odometry:
    """Pose of the body (FLU) in the world (ENU), twist in the body (FLU)."""
    m = Odometry()
    m.header.stamp = stamp
    m.header.frame_id = world_frame
    m.child_frame_id = body_frame
    pp, oo = m.pose.pose.position, m.pose.pose.orientation
    pp.x, pp.y, pp.z = float(p[0]), float(p[1]), float(p[2])
    oo.x, oo.y, oo.z, oo.w = (float(a) for a in q)
    tl, ta = m.twist.twist.linear, m.twist.twist.angular
    tl.x, tl.y, tl.z = (float(a) for a in v)
    ta.x, ta.y, ta.z = (float(a) for a in w)
    return m


def imu(stamp, body_frame: str, q, w, f, gyro_var: float, accel_var: float) -> Imu:
    """Orientation (FLU -> ENU), body rate and specific force (FLU), diagonal covariances."""
    m = Imu()
    m.header.stamp = stamp
    m.header.frame_id = body_frame
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = (
        float(a) for a in q)
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (
        float(a) for a in w)
    m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (
        float(a) for a in f)
    m.angular_velocity_covariance[0] = m.angular_velocity_covariance[4] = \
        m.angular_velocity_covariance[8] = gyro_var
    m.linear_acceleration_covariance[0] = m.linear_acceleration_covariance[4] = \
        m.linear_acceleration_covariance[8] = accel_var
    return m


def wrench(stamp, frame: str, F, M) -> WrenchStamped:
    m = WrenchStamped()
    m.header.stamp = stamp
    m.header.frame_id = frame
    m.wrench.force.x, m.wrench.force.y, m.wrench.force.z = (float(a) for a in F)
    m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = (float(a) for a in M)
    return m


def pose_array(stamp, frame: str, points) -> PoseArray:
    """Positions (orientation identity), e.g. the wing tips."""
    m = PoseArray()
    m.header.stamp = stamp
    m.header.frame_id = frame
    for pt in points:
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(a) for a in pt)
        pose.orientation.w = 1.0
        m.poses.append(pose)
    return m


def vector3(stamp, frame: str, v) -> Vector3Stamped:
    m = Vector3Stamped()
    m.header.stamp = stamp
    m.header.frame_id = frame
    m.vector.x, m.vector.y, m.vector.z = (float(a) for a in v)
    return m


class StatePublisher:
    """Each output stream of the simulator at a step, on the node's publishers.

    pubs: stream -> publisher ('odom', 'truth' (ground_truth/odom), 'imu', 'wrench',
    'tips', 'tips_world', 'clock', 'wind'); robot: the RobotStatePublisher ('tf').
    nonfinite(stream): a non-finite output, never published (the node counts and logs
    it). The node sets `settings`, and `sim`, `sensor` and `h_ns` for each simulator.
    """

    def __init__(self, pubs: dict, robot, nonfinite: Callable[[str], None]):
        self.pubs = pubs
        self.robot = robot
        self._nonfinite = nonfinite
        self.settings = None
        self.sim = None
        self.sensor = None
        self.h_ns = None
        self.reset()

    def reset(self) -> None:
        self.last_msgs = {}             # stream -> (publisher, the last message sent)
        self.published = {s: -1 for s in PUB_STREAMS}   # stream -> step it last went out
        self._measurement = None        # (step, state, specific force) of the last sample

    def publish_due(self, k: int) -> None:
        """Every stream due at step k (each every-th step) not yet published at k."""
        for s, every in self.settings.every.items():
            if every > 0 and k % every == 0 and self.published[s] != k:
                self.publish(s, k)

    def republish(self, stream: str) -> None:
        """The last message of `stream` again; the state at t if none went out yet."""
        last = self.last_msgs.get(stream)
        if last is None:
            self.publish(stream, self.sim.k)
            return
        pub, msg = last
        pub.publish(msg)

    def publish(self, stream: str, k: int) -> None:
        """`stream` for the simulator's present state, stamped at step k."""
        self.published[stream] = k
        sim = self.sim
        st = self.settings
        pubs = self.pubs
        stamp = ns_to_stamp(k * self.h_ns)
        if stream == 'clock':
            m = ClockMsg(clock=stamp)
            pubs['clock'].publish(m)
            self.last_msgs['clock'] = (pubs['clock'], m)
            return
        if stream == 'tf':
            self.robot.publish(stamp, sim)
            return
        if stream == 'wind':
            if sim.wind is not None:
                pubs['wind'].publish(vector3(stamp, st.world_frame,
                                             frames.ned_to_enu(sim.wind_ned())))
            return
        meas = self._measure(k) if stream in ('odom', 'imu') and self.sensor is not None \
            else None
        if stream == 'odom':
            if meas is not None:
                self._publish_odometry(pubs['truth'], stamp, sim._x, 'ground_truth_odom')
                self._publish_odometry(pubs['odom'], stamp, meas[0], 'odom')
                return
            self._publish_odometry(pubs['odom'], stamp, sim._x, 'odom')
        elif stream == 'imu':
            r = sim.imu()
            if meas is not None:
                r = ImuReading(angular_velocity=meas[0][10:13], specific_force=meas[1],
                               orientation=meas[0][6:10])
            q = frames.quat_ned_frd_to_enu_flu(r.orientation)
            w = frames.frd_to_flu(r.angular_velocity)
            f = frames.frd_to_flu(r.specific_force)
            gs = sim.imu_noise.gyro_std_rad_s ** 2
            as_ = sim.imu_noise.accel_std_m_s2 ** 2
            if meas is not None:        # the sensor model's white noise on top
                sp = self.sensor.params
                gs += sp.gyro.white_std ** 2
                as_ += sp.accel.white_std ** 2
            if not finite(q, w, f):
                self._nonfinite(stream)
                return
            m = imu(stamp, st.body_frame, q, w, f, gs, as_)
            pubs['imu'].publish(m)
            self.last_msgs['imu'] = (pubs['imu'], m)
        elif stream == 'wrench':
            F, M = sim.aero_wrench()
            F, M = frames.frd_to_flu(F), frames.frd_to_flu(M)
            if not finite(F, M):
                self._nonfinite(stream)
                return
            pubs['wrench'].publish(wrench(stamp, st.body_frame, F, M))
        elif stream == 'wingtips':
            body = sim.wingtips_body()
            tb = frames.frd_to_flu(body)
            tw = frames.ned_to_enu(sim.wingtips_world(body))
            if not finite(tb, tw):
                self._nonfinite(stream)
                return
            for pub, pts, frame in ((pubs['tips'], tb, st.body_frame),
                                    (pubs['tips_world'], tw, st.world_frame)):
                pub.publish(pose_array(stamp, frame, pts))

    def _publish_odometry(self, pub, stamp, x, key: str) -> None:
        """An Odometry of the (13,) NED/FRD state x on pub."""
        p, q, v, w = frames.state_to_enu_flu(x)
        if not finite(p, q, v, w):
            self._nonfinite('odom')
            return
        m = odometry(stamp, p, q, v, w, self.settings.world_frame, self.settings.body_frame)
        pub.publish(m)
        self.last_msgs[key] = (pub, m)

    def _measure(self, k: int):
        """The sensor model's (state, specific force) at step k: sampled at the odom publish
        steps (once each, in order), else the last sample (a state published off the grid:
        at a terminal event, or publish_state_on_wait)."""
        every = self.settings.every['odom']
        if self._measurement is None or (k % every == 0 and self._measurement[0] != k):
            sim = self.sim
            x, f = self.sensor.sample(sim._x, sim.imu().specific_force)
            self._measurement = (k, x, f)
        return self._measurement[1:]


def diagnostics(name: str, sim, h_ns: int, settings, counts: dict, intake, lockstep,
                realtime) -> DiagnosticArray:
    """The simulator's /diagnostics status: the level and message (a terminal event, a
    wait, the watchdog, refusals and writers), then every counter and timing figure."""
    st = DiagnosticStatus()
    st.name = f'{name}: simulator'
    st.hardware_id = 'cpg_flight_sim'
    pacing = settings.pacing
    writers = intake.writer_names
    rejected = sum(counts[k] for k in REJECT_REASONS)
    if sim.terminated:
        st.level = DiagnosticStatus.ERROR
        st.message = sim.event.message
    elif lockstep.wait_reported:
        st.level = DiagnosticStatus.WARN
        st.message = (f'waiting {lockstep.waited_s:.2f} s (wall) for {COMMAND_TOPIC} stamped '
                      f'>= {sim.t:.4f} s')
    elif realtime.watchdog:
        st.level = DiagnosticStatus.WARN
        st.message = (f'watchdog: {COMMAND_TOPIC} stale (> {settings.cmd_timeout_s:g} s); '
                      'wings in the safe state')
    elif rejected or len(writers) > 1:
        st.level = DiagnosticStatus.WARN
        problems = []
        if len(writers) > 1:
            problems.append(
                f'second writer on {COMMAND_TOPIC} ({", ".join(writers)})'
                + ('; only the first one\'s commands accepted' if settings.single_writer
                   else ''))
        if rejected:
            parts = ', '.join(f'{k} {counts[k]}' for k in REJECT_REASONS if counts[k])
            problems.append(f'{rejected} joint command(s) rejected ({parts}); last: '
                            f'{intake.last_refusal}')
        st.message = '; '.join(problems)
    else:
        st.level = DiagnosticStatus.OK
        st.message = 'running' if sim.k > 0 else 'ready'
    waiting = lockstep.wait_since is not None
    kv = [('pacing', pacing), ('sim_time_s', f'{sim.t:.6f}'), ('steps', str(sim.k)),
          ('real_time_factor_measured', f'{realtime.rtf_measured:.3f}'),
          ('rejected_total', str(rejected)), ('watchdog_active', str(realtime.watchdog)),
          ('waiting_for', COMMAND_TOPIC if waiting else ''),
          ('waited_s', f'{lockstep.waited_s:.3f}' if waiting else '0'),
          ('terminal_event', sim.event.message if sim.terminated else ''),
          ('single_writer', str(settings.single_writer)),
          ('writers', str(len(writers))),
          ('writer_names', ', '.join(writers)),
          ('second_writer', str(len(writers) > 1)),
          ('last_refusal', intake.last_refusal)]
    if pacing == 'realtime' and intake.ages:
        a = np.asarray(intake.ages) * 1e-6
        kv += [('command_age_ms_p50', f'{np.percentile(a, 50):.3f}'),
               ('command_age_ms_p99', f'{np.percentile(a, 99):.3f}')]
    if pacing == 'realtime':
        for label, hist in (('step_lateness', realtime.lateness),
                            ('command_to_effect', realtime.effect)):
            kv += [(f'{label}_ms_{p}', f'{1e3 * hist.percentile(q):.3f}' if hist.count
                    else 'n/a') for p, q in (('p50', 50), ('p99', 99))]
            kv += [(f'{label}_ms_max', f'{1e3 * hist.max_s:.3f}')]
        kv += [('steps_timed', str(realtime.lateness.count)),
               ('deadline_misses', str(realtime.deadline_misses())),
               ('commands_timed', str(realtime.effect.count))]
    kv += [(k, str(v)) for k, v in counts.items()]
    st.values = [KeyValue(key=k, value=v) for k, v in kv]
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_stamp(sim.k * h_ns)
    arr.status = [st]
    return arr
