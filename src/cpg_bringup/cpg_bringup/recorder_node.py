"""Topic recorder: the graph's topics (or a chosen set) as raw CDR into a rosbag2-layout MCAP bag.

Run::

    ros2 run cpg_bringup recorder_node --ros-args -p output:=runs/x/recording
    install/cpg_bringup/lib/cpg_bringup/recorder_node --ros-args \
        --params-file config/recorder.yaml -p output:=runs/x/recording

Stop with SIGINT or SIGTERM: the recorder takes what is still queued (up to
``drain_timeout_s``), finishes the MCAP file (summary, indexes) and writes
``metadata.yaml`` and ``counts.json``, then prints the per-topic counts. A
second signal skips the drain. See docs/recording.md for the layout, times and
QoS rules.

Times: ``log_time`` is the receive time (system clock, ns since the epoch,
taken in the callback); ``publish_time`` is the message's ``header.stamp``
when the type starts with a ``std_msgs/Header`` (simulated time under
``use_sim_time``), else the receive time.

Topics are subscribed when their first publisher appears (graph poll every
``discovery_period_s``), with a QoS compatible with every publisher. Topics in
``preset_topics`` (``topic=pkg/msg/Type[@qos]``) are subscribed at start, so
that nothing a node publishes right after it starts is missed.
"""
from __future__ import annotations

import importlib
import re
import signal
import struct
import sys
import time
from datetime import datetime
from typing import Dict, List, Optional

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from cpg_bringup.recording import msgdefs
from cpg_bringup.recording import qos as qos_rules
from cpg_bringup.recording.bag import BagWriter


class ConfigError(ValueError):
    """A parameter value the recorder cannot work with (one line, for the user)."""


def _import_type(type_name: str):
    pkg, kind, name = msgdefs.normalize_type(type_name).split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


class Subscribed:
    __slots__ = ('topic', 'type', 'qos', 'sub', 'has_header')

    def __init__(self, topic, type_name, qos, sub, has_header):
        self.topic, self.type, self.qos, self.sub, self.has_header = (
            topic, type_name, qos, sub, has_header)


class RecorderNode(Node):
    """Subscribes raw to every matching topic and writes what arrives into a BagWriter."""

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        p = self._declare_parameters()
        self._topics_list = list(p['topics'])
        try:
            self._pattern = re.compile(p['topic_pattern']) if p['topic_pattern'] else None
            self._exclude = re.compile(p['exclude_pattern']) if p['exclude_pattern'] else None
        except re.error as exc:
            raise ConfigError(f'topic_pattern/exclude_pattern is not a valid regex: {exc}')
        self._include_hidden = p['include_hidden_topics']
        self._depth = p['queue_depth']
        self.drain_timeout_s = p['drain_timeout_s']
        presets = [self._parse_preset(e.strip()) for e in p['preset_topics'] if e.strip()]
        output = p['output'] or datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        try:
            self.bag = BagWriter(output, chunk_size=p['chunk_size'],
                                 chunk_interval_s=p['chunk_interval_s'],
                                 compression=p['compression'], max_bag_size=p['max_bag_size'],
                                 max_bag_duration_s=p['max_bag_duration_s'])
        except (ValueError, OSError) as exc:
            raise ConfigError(str(exc))
        self._subs: Dict[str, Subscribed] = {}
        self._skipped: Dict[str, str] = {}
        self._warned = set()
        self.received = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # works with use_sim_time as well
        self.create_timer(p['discovery_period_s'], self._discover, clock=steady)
        self.create_timer(p['status_period_s'], self._status, clock=steady)
        self.create_timer(0.1, self.bag.poll, clock=steady)
        self._last_qos_check = 0.0
        self._unoffered = set()  # preset topics whose publishers' QoS is not known yet
        self.get_logger().info(f'recording to {self.bag.bag_dir}')
        for preset in presets:
            self._preset(*preset)
        self._discover()

    def _declare_parameters(self) -> dict:
        def d(name, default, text, rng=None, ptype=None):
            # Read once here: read-only, so that a change at run time is refused with a
            # reason instead of being accepted and silently ignored.
            desc = ParameterDescriptor(description=text, read_only=True)
            if isinstance(rng, FloatingPointRange):
                desc.floating_point_range = [rng]
            elif isinstance(rng, IntegerRange):
                desc.integer_range = [rng]
            if ptype is not None:
                desc.type = ptype
            return self.declare_parameter(name, default, desc).value

        return {
            'output': d('output', '', 'bag directory to create (default rosbag2_<date-time>)'),
            'topics': list(d('topics', [''], 'topics to record (empty: all)',
                             ptype=ParameterType.PARAMETER_STRING_ARRAY) or []),
            'preset_topics': list(d('preset_topics', [''],
                                    'topics subscribed at start, before any publisher: '
                                    'topic=pkg/msg/Type[@reliable|@best_effort|@transient_local]',
                                    ptype=ParameterType.PARAMETER_STRING_ARRAY) or []),
            'topic_pattern': d('topic_pattern', '', 'regex a topic must match (empty: all)'),
            'exclude_pattern': d('exclude_pattern', '', 'regex of topics not to record'),
            'include_hidden_topics': d('include_hidden_topics', False,
                                       'also record topics with a part starting with _'),
            'queue_depth': d('queue_depth', 1000, 'keep-last depth of each subscription',
                             IntegerRange(from_value=1, to_value=100000, step=1)),
            'discovery_period_s': d('discovery_period_s', 0.2,
                                    'period of the topic discovery poll [s]',
                                    FloatingPointRange(from_value=0.01, to_value=10.0)),
            'status_period_s': d('status_period_s', 2.0,
                                 'period of the metadata.yaml/counts.json refresh [s]',
                                 FloatingPointRange(from_value=0.1, to_value=3600.0)),
            'chunk_size': d('chunk_size', 1 << 20,
                            'uncompressed bytes per MCAP chunk (what SIGKILL can lose)',
                            IntegerRange(from_value=1024, to_value=1 << 30, step=1)),
            'chunk_interval_s': d('chunk_interval_s', 1.0,
                                  'close a chunk older than this [s] (0: by size only)',
                                  FloatingPointRange(from_value=0.0, to_value=3600.0)),
            'compression': d('compression', 'zstd', 'chunk compression: zstd, lz4 or none'),
            'max_bag_size': d('max_bag_size', 0, 'split past this many bytes (0: never)',
                              IntegerRange(from_value=0, to_value=1 << 62, step=1)),
            'max_bag_duration_s': d('max_bag_duration_s', 0.0,
                                    'split past this span of receive time [s] (0: never)',
                                    FloatingPointRange(from_value=0.0, to_value=1e9)),
            'drain_timeout_s': d('drain_timeout_s', 2.0,
                                 'on stop, take queued messages for at most this long [s]',
                                 FloatingPointRange(from_value=0.0, to_value=60.0)),
        }

    # -- discovery -----------------------------------------------------------------------
    def _wanted(self, topic: str) -> bool:
        if self._topics_list and [t for t in self._topics_list if t]:
            names = {t if t.startswith('/') else '/' + t for t in self._topics_list if t}
            if topic not in names:
                return False
        if not self._include_hidden and any(part.startswith('_') for part in topic.split('/')):
            return False
        if self._pattern is not None and not self._pattern.search(topic):
            return False
        if self._exclude is not None and self._exclude.search(topic):
            return False
        return True

    def _discover(self):
        now = time.monotonic()
        recheck = now - self._last_qos_check >= 1.0
        if recheck:
            self._last_qos_check = now
        for topic, types in self.get_topic_names_and_types():
            if topic in self._skipped or not self._wanted(topic):
                continue
            if topic in self._subs:
                if recheck or topic in self._unoffered:
                    self._recheck_qos(topic)
                continue
            if len(types) != 1:
                self._skip(topic, f'has {len(types)} types {types}; record one type per topic')
                continue
            self._subscribe(topic, types[0])

    def _parse_preset(self, entry: str):
        """``topic=pkg/msg/Type[@qos]`` -> (topic, type, message class, QoS); ConfigError."""
        spec, _, qos_name = entry.partition('@')
        topic, sep, type_name = spec.partition('=')
        if not sep or not topic or not type_name:
            raise ConfigError(f'preset_topics entry {entry!r}: expected '
                              f'topic=pkg/msg/Type[@reliable|@best_effort|@transient_local]')
        topic = topic if topic.startswith('/') else '/' + topic
        request = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._depth)
        if qos_name in ('', 'reliable'):
            request.reliability = ReliabilityPolicy.RELIABLE
        elif qos_name == 'best_effort':
            request.reliability = ReliabilityPolicy.BEST_EFFORT
        elif qos_name == 'transient_local':
            request.reliability = ReliabilityPolicy.RELIABLE
            request.durability = DurabilityPolicy.TRANSIENT_LOCAL
        else:
            raise ConfigError(f'preset_topics entry {entry!r}: QoS {qos_name!r}; accepted are '
                              f'reliable, best_effort, transient_local')
        try:
            msg_type = _import_type(type_name)
            msgdefs.full_definition(msgdefs.normalize_type(type_name))
        except (ImportError, AttributeError, LookupError, ValueError) as exc:
            raise ConfigError(f'preset_topics entry {entry!r}: type {type_name} '
                              f'unavailable ({exc})')
        return topic, msgdefs.normalize_type(type_name), msg_type, request

    def _preset(self, topic, type_name, msg_type, request):
        self.bag.add_topic(topic, type_name, [])
        has_header = msgdefs.has_header(type_name)
        sub = self.create_subscription(msg_type, topic, self._make_callback(topic, has_header),
                                       request, raw=True)
        self._subs[topic] = Subscribed(topic, msgdefs.normalize_type(type_name), request, sub,
                                       has_header)
        self._unoffered.add(topic)
        self.get_logger().info(
            f'recording {topic} [{type_name}] {request.reliability.short_key}/'
            f'{request.durability.short_key} (preset)')

    def _skip(self, topic, why):
        self._skipped[topic] = why
        self.get_logger().warning(f'not recording {topic}: {why}')

    def _subscribe(self, topic: str, type_name: str):
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return  # only subscribers so far: wait for a publisher to know its QoS
        try:
            msg_type = _import_type(type_name)
            self.bag.add_topic(topic, type_name,
                               qos_rules.offered_profiles(i.qos_profile for i in infos),
                               _hash_of(infos))
        except (ImportError, AttributeError, LookupError, ValueError) as exc:
            self._skip(topic, f'type {type_name} unavailable here ({exc})')
            return
        request = qos_rules.adapt_request_to_offers([i.qos_profile for i in infos], self._depth)
        has_header = msgdefs.has_header(type_name)
        sub = self.create_subscription(msg_type, topic, self._make_callback(topic, has_header),
                                       request, raw=True)
        self._subs[topic] = Subscribed(topic, type_name, request, sub, has_header)
        self.get_logger().info(
            f'recording {topic} [{type_name}] {request.reliability.short_key}/'
            f'{request.durability.short_key}')

    def _recheck_qos(self, topic: str):
        s = self._subs[topic]
        offers = self._learn_offers(topic)
        if offers and not qos_rules.compatible(s.qos, offers):
            request = qos_rules.adapt_request_to_offers(offers, self._depth)
            self.destroy_subscription(s.sub)
            s.sub = self.create_subscription(_import_type(s.type), topic,
                                             self._make_callback(topic, s.has_header),
                                             request, raw=True)
            s.qos = request
            self.get_logger().warning(
                f'{topic}: a publisher with other QoS appeared; now subscribed '
                f'{request.reliability.short_key}/{request.durability.short_key}')

    def _learn_offers(self, topic: str):
        """The publishers' QoS of ``topic``; stored with a preset topic once known."""
        infos = self.get_publishers_info_by_topic(topic)
        offers = [i.qos_profile for i in infos]
        if offers and topic in self._unoffered:
            self._unoffered.discard(topic)
            self.bag.set_offered(topic, qos_rules.offered_profiles(offers))
            if not self.bag.topics[topic].type_hash:
                self.bag.topics[topic].type_hash = _hash_of(infos)
        return offers

    def _make_callback(self, topic: str, has_header: bool):
        write = self.bag.write
        unpack = struct.unpack_from
        unoffered = self._unoffered

        def callback(data):
            # EventsExecutor raises SystemError for (msg, message_info) callbacks in these
            # wheels, so the receive time is taken here (system clock, ns).
            recv = time.time_ns()
            if has_header and len(data) >= 12:
                sec, nsec = unpack('<iI' if data[1] == 1 else '>iI', data, 4)
                pub = max(0, sec * 1_000_000_000 + nsec)
            else:
                pub = recv
            if topic in unoffered:  # a preset topic's first message: store its publishers' QoS
                self._learn_offers(topic)
            write(topic, data, recv, pub)
            self.received += 1

        return callback

    def _status(self):
        self.bag.write_status(complete=False)

    # -- stop ----------------------------------------------------------------------------
    def finish(self) -> Dict[str, int]:
        self.bag.close()
        return self.bag.counts()


def _hash_of(infos) -> str:
    for i in infos:
        h = getattr(i, 'topic_type_hash', None)
        if h is not None and str(h).startswith('RIHS01_'):
            return str(h)
    return ''


def _make_executor(context):
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)


def run(args: Optional[List[str]] = None) -> int:
    """Record until SIGINT/SIGTERM; returns the exit code."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signals = {'n': 0}

    def on_signal(signum, frame):
        signals['n'] += 1

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        try:
            node = RecorderNode()
        except ConfigError as exc:
            print(f'recorder_node: error: {exc}', file=sys.stderr)
            return 2
        # EventsExecutor: only spin_once with a timeout (see ENVIRONMENT.md), so signals are seen.
        executor = _make_executor(node.context)
        executor.add_node(node)
        while signals['n'] == 0:
            executor.spin_once(timeout_sec=0.1)
        # Drain: take what is still queued until quiet for 0.3 s or the timeout.
        deadline = time.monotonic() + node.drain_timeout_s
        last, quiet_since = node.received, time.monotonic()
        while signals['n'] < 2 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if node.received != last:
                last, quiet_since = node.received, time.monotonic()
            elif time.monotonic() - quiet_since > 0.3:
                break
        counts = node.finish()
        total = sum(counts.values())
        print(f'recorder_node: wrote {total} messages on {len(counts)} topics to '
              f'{node.bag.bag_dir}', flush=True)
        for topic, n in counts.items():
            print(f'  {n:9d}  {topic}', flush=True)
        return 0
    finally:
        if node is not None:
            if not node.bag.closed:
                node.bag.close()
            node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)


def main(args: Optional[List[str]] = None) -> None:
    sys.exit(run(args))


if __name__ == '__main__':
    main()
