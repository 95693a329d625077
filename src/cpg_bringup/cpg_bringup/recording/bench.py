"""Throughput of the recorder under the stack's message mix: what is sent, what is recorded.

    python -m cpg_bringup.recording.bench --rate 1000 --seconds 5 [--executor events]

Starts the installed ``recorder_node`` (through the launcher) in a fresh bag
directory, then a publisher process that sends the lockstep stack's high-rate
topics (``joint_commands`` JointState, ``odom`` Odometry and ``imu`` Imu as
best-effort sensor data, ``/clock`` best effort, ``aero_wrench``
WrenchStamped, ``cpg_state`` CpgState) at ``--rate`` messages per second
each (0: as fast as the publisher can), stops the recorder with SIGINT and
prints, per topic, sent and recorded counts, the loss, and the recorder's
receive rate and CPU time. Ends with one JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

TOPICS = ('joint_commands', 'odom', 'imu', '/clock', 'aero_wrench', 'cpg_state')
JOINTS = ['right_flap', 'right_pitch', 'right_lead_lag', 'left_flap', 'left_pitch',
          'left_lead_lag']


def _publish(rate: float, seconds: float, out: str) -> int:
    import rclpy
    from builtin_interfaces.msg import Time
    from cpg_interfaces.msg import CpgState
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    reliable = QoSProfile(depth=100)
    clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    spec = {'joint_commands': (JointState, reliable), 'odom': (Odometry, qos_profile_sensor_data),
            'imu': (Imu, qos_profile_sensor_data), '/clock': (Clock, clock_qos),
            'aero_wrench': (WrenchStamped, reliable), 'cpg_state': (CpgState, reliable)}
    pubs = {t: node.create_publisher(c, t, q) for t, (c, q) in spec.items()}
    deadline = time.monotonic() + 20
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print('bench: the recorder did not subscribe to every topic', file=sys.stderr)
            return 1
        time.sleep(0.02)
    time.sleep(0.3)
    js = JointState(name=JOINTS, position=[0.0] * 6, velocity=[0.0] * 6)
    od, im, cl, wr = Odometry(), Imu(), Clock(), WrenchStamped()
    cs = CpgState(joint_names=JOINTS, x=[0.0] * 6, v=[0.0] * 6, position_rad=[0.0] * 6,
                  velocity_rad_s=[0.0] * 6, edge_leaders=JOINTS[:5], edge_followers=JOINTS[1:],
                  sync_errors_rad=[0.0] * 5)
    msgs = {'joint_commands': js, 'odom': od, 'imu': im, '/clock': cl, 'aero_wrench': wr,
            'cpg_state': cs}
    sent = 0
    t0 = time.monotonic()
    i = 0
    while True:
        now = time.monotonic() - t0
        if now >= seconds:
            break
        if rate > 0 and now < i / rate:
            ahead = i / rate - now
            if ahead > 3e-4:  # sleep rather than spin: leave the CPU to the recorder
                time.sleep(ahead - 2e-4)
            continue
        st = Time(sec=i // 1000, nanosec=(i % 1000) * 1_000_000)
        for t, m in msgs.items():
            if t == '/clock':
                m.clock = st
            else:
                m.header.stamp = st
            pubs[t].publish(m)
        sent += 1
        i += 1
    elapsed = time.monotonic() - t0
    time.sleep(0.5)
    with open(out, 'w') as f:
        json.dump({'per_topic': sent, 'elapsed_s': elapsed}, f)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def run(rate: float, seconds: float, domain_id: int = 230, keep: str = None) -> dict:
    import subprocess

    from cpg_bringup.launcher import Launcher, NodeSpec
    work = Path(keep or tempfile.mkdtemp(prefix='recorder_bench_'))
    bag = work / 'bag'
    env = {'ROS_DOMAIN_ID': str(domain_id)}
    with Launcher(work, env=env) as launcher:
        rec = launcher.start(NodeSpec('cpg_bringup', 'recorder_node', name='recorder',
                                      parameters={'output': str(bag)}, stop_order=100))
        with launcher.graph() as g:
            g.wait_for_node('/recorder', timeout=20, check=launcher.check)
        out = work / 'sent.json'
        subprocess.run([sys.executable, '-m', 'cpg_bringup.recording.bench', '--publish',
                        '--rate', str(rate), '--seconds', str(seconds), '--out', str(out)],
                       env=dict(launcher.env), check=True, timeout=seconds + 60)
        pid = rec.popen.pid
        cpu0 = _cpu_s(pid)
        launcher.stop('recorder')
    counts = json.loads((bag / 'counts.json').read_text())
    sent = json.loads(out.read_text())
    per_topic = {}
    for t in TOPICS:
        name = '/' + t.lstrip('/')
        got = counts['topics'].get(name, {}).get('count', 0)
        per_topic[name] = {'sent': sent['per_topic'], 'recorded': got,
                           'lost': sent['per_topic'] - got}
    total_sent = sent['per_topic'] * len(TOPICS)
    total_rec = sum(v['recorded'] for v in per_topic.values())
    return {'rate_per_topic_hz': sent['per_topic'] / sent['elapsed_s'],
            'seconds': sent['elapsed_s'], 'messages_sent': total_sent,
            'messages_recorded': total_rec, 'lost': total_sent - total_rec,
            'msgs_per_s': total_sent / sent['elapsed_s'],
            'recorder_cpu_s_at_stop': cpu0, 'bag_bytes': sum(
                f.stat().st_size for f in bag.glob('*.mcap')),
            'topics': per_topic, 'bag': str(bag)}


def _cpu_s(pid: int):
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.recording.bench',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('--rate', type=float, default=1000.0,
                    help='messages per second per topic (0: as fast as possible)')
    ap.add_argument('--seconds', type=float, default=5.0)
    ap.add_argument('--domain-id', type=int, default=230)
    ap.add_argument('--keep', help='work directory to keep (default: a temporary one)')
    ap.add_argument('--publish', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--out', help=argparse.SUPPRESS)
    opts = ap.parse_args(argv)
    if opts.publish:
        return _publish(opts.rate, opts.seconds, opts.out)
    r = run(opts.rate, opts.seconds, opts.domain_id, opts.keep)
    print(f'{len(TOPICS)} topics at {r["rate_per_topic_hz"]:.0f} Hz each for '
          f'{r["seconds"]:.1f} s: {r["msgs_per_s"]:.0f} msg/s sent, '
          f'{r["messages_recorded"]}/{r["messages_sent"]} recorded, {r["lost"]} lost; '
          f'recorder CPU {r["recorder_cpu_s_at_stop"]} s; bag {r["bag_bytes"] / 1e6:.2f} MB')
    for t, v in r['topics'].items():
        print(f'  {t:<16} sent {v["sent"]:>8} recorded {v["recorded"]:>8} lost {v["lost"]}')
    print(json.dumps({k: v for k, v in r.items() if k != 'topics'}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
