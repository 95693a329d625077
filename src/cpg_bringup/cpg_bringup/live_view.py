"""`live_view`: the flight, live, in the Foxglove app (a Foxglove WebSocket server, foxglove-sdk).

Open ``ws://127.0.0.1:8765`` (the default ``port``) in Foxglove (*Open connection* ->
*Foxglove WebSocket*) and load ``config/foxglove_layout.json``.

What it serves:

* each topic of ``topics`` once a publisher appears, as the ROS 2 message itself: schema
  encoding ``ros2msg`` (the ``.msg`` definition text with its nested types, as the
  recorder writes them) and message encoding ``cdr`` (the received bytes, untouched), as
  ``foxglove_bridge`` serves a ROS graph. By default ``/tf``, ``/robot_description`` (the
  3D panel draws the URDF from it), ``/odom`` (body states), ``/cpg_state`` (CPG
  outputs), ``/cpg_parameters`` and ``/flight_mode`` (the controller's commands),
  ``/flight_setpoint`` (the commanded setpoint, when a node publishes one),
  ``/aero_wrench_right`` and ``/aero_wrench_left``; fewer readers cost the flight less;
* ``/live_view/trail`` (foxglove.SceneUpdate, frame ``odom``): the c.g.'s path, as
  entities ``trail_<k>`` of TRAIL_CHUNK points (an update carries the chunks that changed
  and deletes those that fell off the end);
* ``/live_view/wing_forces`` (foxglove.SceneUpdate, frame ``base_link``): an arrow per wing
  for its aerodynamic force (``aero_wrench_right``/``_left``), from the wing's second-moment
  radius on its pitch axis, ``force_scale_m_per_n`` long per newton.

Never in the way of a lockstep flight: every subscription is best effort with depth 1
(the view exerts no back-pressure: a publisher never waits for it, and what it has not
taken is overwritten), except transient-local topics (``robot_description``,
``flight_mode``: reliable, depth 1, so it gets the latched sample). Callbacks only keep the
latest bytes per topic; a wall-clock timer at ``display_rate_hz`` sends what changed since
the last tick (the latest state, not every sample) and the derived scenes. Messages carry
the simulated time as their log time (the header stamp, for /tf the first transform's), and
the server announces the simulated time (Foxglove's ``time`` capability), so the app's
clock is the flight's.

It also runs at a lower CPU priority (``nice``, default +10), so where the CPU is short the
flight's nodes get it first; what it cannot take in time is simply not shown.

Latched topics (``robot_description``, ``flight_mode``) are sent again when a client
subscribes and every ``latched_resend_s``, so a Foxglove app that connects late still draws
the vehicle.
"""

from __future__ import annotations

import json
import math
import os
import struct
import threading
import time
from typing import Dict, Optional
import xml.etree.ElementTree as ET

import foxglove
from foxglove.channels import SceneUpdateChannel
from foxglove.messages import (ArrowPrimitive, Color, LinePrimitive, LinePrimitiveLineType,
                               Point3, Pose, Quaternion, SceneEntity, SceneEntityDeletion,
                               SceneUpdate, Timestamp, Vector3)
from foxglove.websocket import Capability, ServerListener
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from cpg_bringup.recording import msgdefs
from cpg_bringup.viz.scene import chain_pose, second_moment_radius, Trail, wing_force_arrows

DEFAULT_TOPICS = ['/tf', '/robot_description', '/odom', '/cpg_state', '/cpg_parameters',
                  '/flight_mode', '/flight_setpoint', '/aero_wrench_right',
                  '/aero_wrench_left']
TRAIL_CHUNK = 200        # trail points per scene entity: an update resends the last chunk
DEFAULT_R2_M = 0.18      # arrows before a robot_description has arrived
TRAIL_TOPIC = '/live_view/trail'
FORCES_TOPIC = '/live_view/wing_forces'
_COLORS = {'right': Color(r=0.9, g=0.2, b=0.2, a=1.0), 'left': Color(r=0.2, g=0.45, b=0.9, a=1.0)}


def _float_desc(text, lo, hi, read_only=False):
    return ParameterDescriptor(description=text, read_only=read_only, floating_point_range=[
        FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)])


def _int_desc(text, lo, hi, read_only=False):
    return ParameterDescriptor(description=text, read_only=read_only, integer_range=[
        IntegerRange(from_value=int(lo), to_value=int(hi), step=1)])


def _stamp_ns(data: bytes, kind: str) -> Optional[int]:
    """Simulated time of a CDR message: its header stamp ('header'), its first transform's
    ('tf'), else None."""
    try:
        if kind == 'header' and len(data) >= 12:
            sec, nsec = struct.unpack_from('<iI', data, 4)
        elif kind == 'tf' and len(data) >= 16 and struct.unpack_from('<I', data, 4)[0] > 0:
            sec, nsec = struct.unpack_from('<iI', data, 8)
        else:
            return None
    except struct.error:
        return None
    return sec * 1_000_000_000 + nsec


class _Listener(ServerListener):
    """Marks a latched topic for sending again when a client subscribes to it."""

    def __init__(self):
        self.lock = threading.Lock()
        self.subscribed = set()

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.subscribed.add(channel.topic)


class _Forwarded:
    __slots__ = ('topic', 'type', 'channel', 'sub', 'stamp', 'latched')

    def __init__(self, topic, type_name, channel, sub, stamp, latched):
        self.topic, self.type, self.channel, self.sub = topic, type_name, channel, sub
        self.stamp, self.latched = stamp, latched


class LiveViewNode(Node):
    """The live view (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('live_view', **kwargs)
        self._declare()
        g = self.get_parameter
        self._host = g('host').value
        if not self._host:
            raise ValueError("host = '': give an address to bind to, e.g. 127.0.0.1")
        self._wanted = [t if t.startswith('/') else '/' + t for t in g('topics').value if t]
        if int(g('nice').value) > 0:
            try:
                os.nice(int(g('nice').value))
            except OSError as exc:                   # not allowed here: run at the same priority
                self.get_logger().warning(f'nice: {exc}')
        self._apply(dict((n, g(n).value) for n in self._tunable))
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._ctx = foxglove.Context()
        self._listener = _Listener()
        try:
            self._server = foxglove.start_server(
                name='cpg flapping flight', host=self._host, port=int(g('port').value),
                capabilities=[Capability.Time], server_listener=self._listener,
                context=self._ctx)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise ValueError(f'cannot serve on {self._host}:{g("port").value}: {exc}') from None
        self.port = self._server.port
        self.url = f'ws://{self._host}:{self.port}'
        self._trail_channel = SceneUpdateChannel(TRAIL_TOPIC, context=self._ctx)
        self._forces_channel = SceneUpdateChannel(FORCES_TOPIC, context=self._ctx)
        self._fwd: Dict[str, _Forwarded] = {}
        self._latest: Dict[str, bytes] = {}
        self._dirty = set()
        self._sim_ns = 0
        self._last_resend = 0.0
        self._r2 = None
        self._trail_sent = 0
        self._trail_ids = set()
        self.sent = {}
        self.ticks = 0
        self._discovery = self.create_timer(float(g('discovery_period_s').value),
                                            self._discover, clock=self._wall)
        self._display = self.create_timer(1.0 / self._rate, self._tick, clock=self._wall)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._on_post_set)
        self._discover()
        print(f'live view: {self.url}  (Foxglove: Open connection -> Foxglove WebSocket; '
              'layout config/foxglove_layout.json)', flush=True)

    # ------------------------------------------------------------ parameters
    def _declare(self):
        d = self.declare_parameter
        d('host', '127.0.0.1', ParameterDescriptor(
            description='address the WebSocket server binds to (127.0.0.1: this machine '
                        'only; 0.0.0.0: every interface)', read_only=True))
        d('port', 8765, _int_desc('WebSocket port (Foxglove default 8765; 0: a free port, '
                                  'printed at start)', 0, 65535, read_only=True))
        d('topics', DEFAULT_TOPICS, ParameterDescriptor(
            description='ROS topics served as they are (ros2msg schema, CDR), each once a '
                        'publisher appears', read_only=True))
        d('discovery_period_s', 0.5, _float_desc(
            'how often the graph is polled for the topics [s]', 0.05, 10.0, read_only=True))
        d('nice', 10, _int_desc(
            'niceness added to this process at start (os.nice): where the CPU is short, the '
            "flight's nodes get it first", 0, 19, read_only=True))
        self._tunable = ('display_rate_hz', 'trail_points', 'trail_spacing_m',
                         'force_scale_m_per_n', 'latched_resend_s')
        d('display_rate_hz', 60.0, _float_desc(
            'wall-clock rate at which the latest state is sent [Hz]', 1.0, 240.0))
        d('trail_points', 3000, _int_desc('points kept in the trajectory trail (0: no trail)',
                                          0, 100000))
        d('trail_spacing_m', 0.05, _float_desc('distance between trail points [m]',
                                               0.001, 100.0))
        d('force_scale_m_per_n', 0.1, _float_desc(
            'length of a wing-force arrow per newton [m/N]', 0.0, 10.0))
        d('latched_resend_s', 2.0, _float_desc(
            'robot_description and flight_mode are sent again this often [s, wall]',
            0.1, 60.0))

    def _apply(self, vals):
        self._rate = float(vals['display_rate_hz'])
        self._scale = float(vals['force_scale_m_per_n'])
        self._resend_s = float(vals['latched_resend_s'])
        old = getattr(self, '_trail', None)
        self._trail = Trail(int(vals['trail_points']), float(vals['trail_spacing_m']))
        for p in (old.points if old is not None else []):
            self._trail.add(p)

    def _on_set(self, params):
        for p in params:
            if p.name in self._tunable and isinstance(p.value, float) \
                    and not math.isfinite(p.value):
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} = {p.value}: must be finite')
        return SetParametersResult(successful=True)

    def _on_post_set(self, params):
        if any(p.name in self._tunable for p in params):
            self._apply({n: self.get_parameter(n).value for n in self._tunable})
            if any(p.name == 'display_rate_hz' for p in params):
                self.destroy_timer(self._display)
                self._display = self.create_timer(1.0 / self._rate, self._tick,
                                                  clock=self._wall)

    # ------------------------------------------------------------ topics
    def _discover(self):
        missing = [t for t in self._wanted if t not in self._fwd]
        if not missing:
            return
        types = dict(self.get_topic_names_and_types())
        for topic in missing:
            if topic not in types or not types[topic]:
                continue
            type_name = msgdefs.normalize_type(types[topic][0])
            try:
                text = msgdefs.full_definition(type_name)
                msg_type = _import_type(type_name)
            except Exception as exc:  # noqa: BLE001 - a type this process cannot load
                self.get_logger().warning(f'{topic}: not served ({exc})',
                                          throttle_duration_sec=30.0)
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:                # only subscribers so far (the recorder's presets)
                continue
            latched = all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            if latched:
                qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            else:
                qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                 reliability=ReliabilityPolicy.BEST_EFFORT)
            channel = foxglove.Channel(
                topic, message_encoding='cdr', context=self._ctx,
                schema=foxglove.Schema(name=type_name, encoding='ros2msg',
                                       data=text.encode()))
            sub = self.create_subscription(msg_type, topic, self._callback(topic), qos,
                                           raw=True)
            stamp = 'tf' if type_name == 'tf2_msgs/msg/TFMessage' else (
                'header' if msgdefs.has_header(type_name) else None)
            self._fwd[topic] = _Forwarded(topic, type_name, channel, sub, stamp, latched)
            self.sent[topic] = 0

    def _callback(self, topic):
        latest, dirty = self._latest, self._dirty

        def on_message(data):
            latest[topic] = data
            dirty.add(topic)
        return on_message

    # ------------------------------------------------------------ display
    def _tick(self):
        self.ticks += 1
        now = time.monotonic()
        with self._listener.lock:
            again = self._listener.subscribed
            self._listener.subscribed = set()
        if TRAIL_TOPIC in again and '/odom' in self._latest:
            self._dirty.add('/odom')            # a new client: the whole trail once
        if now - self._last_resend > self._resend_s:
            self._last_resend = now
            again |= {t for t, f in self._fwd.items() if f.latched}
        dirty = self._dirty | {t for t in again if t in self._latest}
        self._dirty.clear()          # the same set object: the callbacks hold it
        stamps = {}
        for topic in dirty:
            f = self._fwd.get(topic)
            if f is None:
                continue
            data = self._latest[topic]
            ns = _stamp_ns(data, f.stamp) if f.stamp else None
            if ns is not None:
                self._sim_ns = max(self._sim_ns, ns)
            stamps[topic] = ns
        for topic, ns in stamps.items():
            self._fwd[topic].channel.log(self._latest[topic],
                                         log_time=ns if ns is not None else self._sim_ns)
            self.sent[topic] += 1
        if self._sim_ns:
            self._server.broadcast_time(self._sim_ns)
        try:
            if '/odom' in stamps:
                self._draw_trail(self._latest['/odom'], full=TRAIL_TOPIC in again)
            if '/tf' in stamps or '/aero_wrench_right' in stamps:
                self._draw_forces()
        except Exception as exc:  # noqa: BLE001 - a malformed message must not stop the view
            self.get_logger().warning(f'scene not drawn: {exc}', throttle_duration_sec=10.0)

    def _draw_trail(self, data: bytes, full: bool = False):
        """The trail as entities of TRAIL_CHUNK points: an update sends the chunks that
        changed (or all of them, for a client that just subscribed) and deletes those
        that fell off the end, so its size does not grow with the trail."""
        m = deserialize_message(data, Odometry)
        p = m.pose.pose.position
        if not self._trail.add((p.x, p.y, p.z)) and not full:
            return
        ts = _timestamp(self._sim_ns)
        frame = m.header.frame_id or 'odom'
        color = Color(r=1.0, g=0.75, b=0.1, a=1.0)
        chunks = self._trail.chunks(TRAIL_CHUNK, 0 if full else self._trail_sent)
        entities = [SceneEntity(
            timestamp=ts, frame_id=frame, id=f'trail_{k}', lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineStrip, thickness=2.0, scale_invariant=True,
                color=color, points=[Point3(x=x, y=y, z=z) for x, y, z in seg])])
            for k, seg in chunks]
        oldest = self._trail.first_chunk(TRAIL_CHUNK)
        gone = sorted(k for k in self._trail_ids if k < oldest)
        self._trail_ids = {k for k in self._trail_ids if k >= oldest} | {k for k, _ in chunks}
        self._trail_sent = self._trail.count
        self._trail_channel.log(SceneUpdate(
            deletions=[SceneEntityDeletion(timestamp=ts, id=f'trail_{k}') for k in gone],
            entities=entities), log_time=self._sim_ns)

    def _draw_forces(self):
        from tf2_msgs.msg import TFMessage
        if not all(k in self._latest for k in ('/tf', '/aero_wrench_right',
                                                '/aero_wrench_left')):
            return
        tf = deserialize_message(self._latest['/tf'], TFMessage)
        links = {t.child_frame_id: (t.header.frame_id,
                                    (t.transform.translation.x, t.transform.translation.y,
                                     t.transform.translation.z),
                                    (t.transform.rotation.x, t.transform.rotation.y,
                                     t.transform.rotation.z, t.transform.rotation.w))
                 for t in tf.transforms}
        forces = []
        for topic in ('/aero_wrench_right', '/aero_wrench_left'):
            w = deserialize_message(self._latest[topic], WrenchStamped)
            base = w.header.frame_id or 'base_link'      # the body frame (FLU)
            forces.append((w.wrench.force.x, w.wrench.force.y, w.wrench.force.z))
        poses = [chain_pose(links, f'{s}_wing', base) for s in ('right', 'left')]
        if any(p is None for p in poses):
            return
        if self._r2 is None:
            self._r2 = self._wing_r2()
        ts = _timestamp(self._sim_ns)
        arrows = []
        for (origin, q, length), side in zip(
                wing_force_arrows(poses, forces, self._r2, self._scale), ('right', 'left')):
            arrows.append(ArrowPrimitive(
                pose=Pose(position=Vector3(x=float(origin[0]), y=float(origin[1]),
                                           z=float(origin[2])),
                          orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])),
                shaft_length=max(length - 0.02, 0.0), shaft_diameter=0.006,
                head_length=min(0.02, length), head_diameter=0.015, color=_COLORS[side]))
        self._forces_channel.log(SceneUpdate(entities=[SceneEntity(
            timestamp=ts, frame_id=base, id='wing_forces', arrows=arrows)]),
            log_time=self._sim_ns)

    def _wing_r2(self) -> float:
        """r_2 of the vehicle flown, from the URDF's blade-element strips (the right wing's;
        outer-segment strips counted at their radius along the unfolded span)."""
        import numpy as np
        from std_msgs.msg import String

        from cpg_flight_sim.robot_model import parse_urdf
        data = self._latest.get('/robot_description')
        if data is None:
            return DEFAULT_R2_M
        try:
            model = parse_urdf(deserialize_message(data, String).data)
        except (ValueError, AttributeError, ET.ParseError):
            return DEFAULT_R2_M
        fold = {j.name: j for j in model.joints}.get('right_wing_fold')
        r1 = abs(fold.xyz[1]) if fold is not None else 0.0
        strips = [(abs(s[1][1]), s[3]) for s in model.visuals.get('right_wing', ())]
        strips += [(r1 + abs(s[1][1]), s[3]) for s in model.visuals.get('right_wing_outer', ())]
        if not strips:
            return DEFAULT_R2_M
        r = np.array([s[0] for s in strips])
        c = np.array([s[1][0] for s in strips])
        dr = np.array([s[1][1] for s in strips])
        return second_moment_radius(r, c, dr)

    def close(self):
        self._server.stop()

    def stats(self) -> dict:
        return {'ticks': self.ticks, 'sent': dict(self.sent), 'url': self.url}


def _timestamp(ns: int) -> Timestamp:
    return Timestamp(sec=int(ns // 1_000_000_000), nsec=int(ns % 1_000_000_000))


def _import_type(type_name: str):
    import importlib
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _make_executor(context):
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = LiveViewNode()
        # EventsExecutor: spin_once with a timeout only (ENVIRONMENT.md).
        executor = _make_executor(node.context)
        executor.add_node(node)
        while rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f'live_view: invalid configuration: {" ".join(str(exc).split())}', flush=True)
        raise SystemExit(2)
    except Exception:  # noqa: BLE001
        if node is None or rclpy.ok(context=node.context):
            raise
    finally:
        if node is not None:
            print('live_view_stats ' + json.dumps(node.stats()), flush=True)
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
