"""Round trip of a bare rclpy ping-pong between two processes on this machine.

    from cpg_bringup.pingpong import measure_roundtrip
    measure_roundtrip(n=2000)   # {'median_us': ..., 'p99_us': ..., 'max_us': ..., ...}

    python -m cpg_bringup.pingpong -n 2000 [--executor single|events] [--json]

This process runs the ``ping`` node; a child process (``--pong``) runs the
``pong`` node, which sends every ``std_msgs/UInt64`` it gets on
``pingpong/ping`` back on ``pingpong/pong`` (reliable, keep-last 10). One
message is in flight at a time; the round trip is the wall time from publish
to the callback of the echo, measured with ``time.perf_counter_ns``. Both
processes use the environment of this one (``ROS_DOMAIN_ID``, discovery
settings, the Fast DDS profile), as the stack's nodes do.

Executors: ``single`` (rclpy's SingleThreadedExecutor) by default; ``events``
(rclpy.experimental.EventsExecutor) only with ``spin_once(timeout_sec=...)``,
never ``spin()`` (see shared/ENVIRONMENT.md).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from typing import Dict, Optional

PING, PONG = 'pingpong/ping', 'pingpong/pong'


def _executor(kind: str, context):
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor {kind!r}: accepted are single, events')


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def run_pong(executor: str = 'single') -> int:
    """The echo side (child process); returns at SIGINT/SIGTERM."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import UInt64
    rclpy.init()
    node = rclpy.create_node('pong', start_parameter_services=False)
    pub = node.create_publisher(UInt64, PONG, _qos())
    node.create_subscription(UInt64, PING, pub.publish, _qos())
    ex = _executor(executor, node.context)
    ex.add_node(node)
    print('pong ready', flush=True)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def measure_roundtrip(n: int = 2000, warmup: int = 200, executor: str = 'single',
                      reply_timeout_s: float = 1.0, discovery_timeout_s: float = 20.0,
                      domain_id: Optional[int] = None) -> Dict[str, float]:
    """Median, 99th percentile and maximum round trip [us] of ``n`` ping-pongs.

    :param warmup: exchanges done first and not counted.
    :param executor: ``single`` or ``events`` (both sides).
    :param reply_timeout_s: a ping unanswered this long counts as lost.
    :param domain_id: ROS_DOMAIN_ID for both processes (default: this environment's).
    :returns: ``median_us``, ``p99_us``, ``max_us``, ``mean_us``, ``min_us``, ``n``,
        ``lost``, ``executor``, ``discovery_s``.
    """
    import numpy as np
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import UInt64
    if n < 1:
        raise ValueError(f'n = {n}: must be at least 1')
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    child = subprocess.Popen([sys.executable, '-m', 'cpg_bringup.pingpong', '--pong',
                              '--executor', executor], env=env, stdout=subprocess.PIPE,
                             text=True, start_new_session=True)
    ctx = Context()
    try:
        rclpy.init(context=ctx, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node('ping', context=ctx, start_parameter_services=False)
        pub = node.create_publisher(UInt64, PING, _qos())
        got = {'seq': -1, 't': 0}

        def on_pong(msg):
            got['seq'], got['t'] = msg.data, time.perf_counter_ns()

        node.create_subscription(UInt64, PONG, on_pong, _qos())
        ex = _executor(executor, ctx)
        ex.add_node(node)
        child.stdout.readline()
        t0 = time.monotonic()
        while pub.get_subscription_count() == 0 or node.count_publishers(PONG) == 0:
            if child.poll() is not None:
                raise RuntimeError(f'pong process exited with code {child.returncode}')
            if time.monotonic() - t0 > discovery_timeout_s:
                raise TimeoutError(f'pong not discovered within {discovery_timeout_s} s')
            ex.spin_once(timeout_sec=0.01)
        discovery_s = time.monotonic() - t0
        samples = []
        lost = 0
        msg = UInt64()
        for seq in range(warmup + n):
            msg.data = seq
            sent = time.perf_counter_ns()
            pub.publish(msg)
            deadline = time.monotonic() + reply_timeout_s
            while got['seq'] != seq and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            if got['seq'] != seq:
                lost += 1 if seq >= warmup else 0
                continue
            if seq >= warmup:
                samples.append((got['t'] - sent) / 1000.0)
        node.destroy_node()
        ex.shutdown()
        a = np.asarray(samples) if samples else np.asarray([np.nan])
        return {'median_us': float(np.median(a)), 'p99_us': float(np.percentile(a, 99)),
                'max_us': float(np.max(a)), 'mean_us': float(np.mean(a)),
                'min_us': float(np.min(a)), 'n': len(samples), 'lost': lost,
                'executor': executor, 'discovery_s': discovery_s}
    finally:
        rclpy.try_shutdown(context=ctx)
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGINT)
            try:
                child.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, signal.SIGKILL)
                child.wait(5)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.pingpong',
                                 description='Round trip of a bare rclpy ping-pong between '
                                             'two processes on this machine.')
    ap.add_argument('-n', type=int, default=2000, help='counted exchanges (default 2000)')
    ap.add_argument('--warmup', type=int, default=200)
    ap.add_argument('--executor', choices=('single', 'events'), default='single')
    ap.add_argument('--json', action='store_true', help='print only one JSON line')
    ap.add_argument('--pong', action='store_true', help=argparse.SUPPRESS)
    opts = ap.parse_args(argv)
    if opts.pong:
        return run_pong(opts.executor)
    r = measure_roundtrip(n=opts.n, warmup=opts.warmup, executor=opts.executor)
    if not opts.json:
        print(f'rclpy ping-pong ({r["executor"]} executor, {r["n"]} round trips, '
              f'{r["lost"]} lost): median {r["median_us"]:.0f} us, p99 {r["p99_us"]:.0f} us, '
              f'max {r["max_us"]:.0f} us')
    print(json.dumps({'rclpy_roundtrip_us': r['median_us'], **r}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
