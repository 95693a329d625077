"""Benchmark: cost per step and real-time factor of the simulator (prints figures, asserts none).

    python -m cpg_flight_sim.bench [--seconds 30] [--node-seconds 5] [--no-node]

1. In process, 30 s of open-loop flapping (Table 1 amplitudes, 10 Hz, attitude held so the
   vehicle keeps flying), default step and element count: ``Simulator.step`` called once
   per step from Python (the closed loop's pattern), ``run_schedule`` (one compiled call),
   and the numpy reference right-hand side per evaluation.
2. The node in lockstep: flight_sim_node and a command publisher in one process (one
   SingleThreadedExecutor), 1 kHz commands; simulated s per wall s. Then the installed
   node in its own process, fed from this one.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np


def flap(t, f=10.0):
    """Symmetric flapping: positions, rates (..., 6)."""
    w = 2 * math.pi * f
    a = np.radians([50.0, 30.0, 15.0])
    ph = np.array([0.0, math.pi / 2, 0.0])
    b = np.radians([0.0, 0.0, -5.0])
    t = np.asarray(t, dtype=float)[..., None]
    pos = a * np.sin(w * t + ph) + b
    vel = a * w * np.cos(w * t + ph)
    return np.concatenate([pos, pos], -1), np.concatenate([vel, vel], -1)


def compiled_step_us(seconds: float = 10.0, repeats: int = 3) -> float:
    """The simulator step alone: CPU us per RK4 step of `run_schedule` (one compiled call,
    Hermite-interpolated Table 1 flapping, attitude held), best of `repeats`."""
    from .params import load_vehicle_config
    from .simulator import Simulator
    sim = Simulator(load_vehicle_config(), hold_attitude=True)
    n = int(round(seconds / sim.h))
    t_cmd = np.arange(n + 1) * sim.h
    pos, vel = flap(t_cmd)
    sim.run_schedule(t_cmd[:2], pos[:2], vel[:2], 1, interpolation='hermite')   # compile/load
    best = math.inf
    for _ in range(repeats):
        sim.reset()
        c0 = time.process_time()
        sim.run_schedule(t_cmd, pos, vel, n, interpolation='hermite')
        best = min(best, time.process_time() - c0)
    return best / n * 1e6


def bench_in_process(seconds: float) -> None:
    t0 = time.perf_counter()
    from . import _kernels
    from .params import load_vehicle_config
    from .simulator import Simulator
    cfg = load_vehicle_config()
    sim = Simulator(cfg, hold_attitude=True)
    sim.step(*flap(0.0))                    # load (or compile) the kernels
    t_ready = time.perf_counter() - t0
    print(f'numba: {_kernels.HAVE_NUMBA}; import + kernel load/compile: {t_ready:.2f} s')
    h = sim.h
    n = int(round(seconds / h))
    t_cmd = np.arange(n) * h
    pos, vel = flap(t_cmd)
    print(f'{cfg.vehicle.wing.n_elements} elements per wing, h = {h * 1e3:g} ms, '
          f'{seconds:g} s = {n} RK4 steps ({4 * n} right-hand sides)')

    def timed(fn):
        """(wall s, CPU s) of fn(); best of 3 (the machine may be shared)."""
        best = None
        for _ in range(3):
            sim.reset()
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            r = (time.perf_counter() - w0, time.process_time() - c0)
            best = r if best is None or r[0] < best[0] else best
        return best

    def report(name, wall_cpu):
        w, c = wall_cpu
        print(f'  {name:40s} {w / n * 1e6:7.2f} us/step wall ({c / n * 1e6:7.2f} CPU), '
              f'real-time factor {seconds / w:6.1f}x wall ({seconds / c:6.1f}x CPU)')

    def loop():
        for k in range(n):
            sim.step(pos[k], vel[k])
    report('Simulator.step per step (Python loop):', timed(loop))
    events = []
    report('run_schedule (one compiled call):',
           timed(lambda: events.append(sim.run_schedule(t_cmd, pos, vel, n)[1])))
    print(f'  terminal events: {set(events)}')

    x = sim.state
    jp, jr = sim.joints()
    m = 2000
    t0 = time.perf_counter()
    for _ in range(m):
        sim.rhs(0.0, x, jp, jr)
    el_c = (time.perf_counter() - t0) / m
    ref = Simulator(cfg, backend='numpy', hold_attitude=True)
    t0 = time.perf_counter()
    for _ in range(200):
        ref.rhs(0.0, x, jp, jr)
    el_n = (time.perf_counter() - t0) / 200
    print(f'  one right-hand side from Python: compiled {el_c * 1e6:.2f} us, numpy reference '
          f'{el_n * 1e6:.1f} us')


def bench_node(seconds: float) -> None:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from nav_msgs.msg import Odometry
    from .node import FlightSimNode, ns_to_stamp
    from .params import JOINT_NAMES

    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('CPG_BENCH_DOMAIN_ID', '187')))
    node = FlightSimNode(context=ctx)
    probe = rclpy.create_node('bench_producer', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = probe.create_publisher(JointState, 'joint_commands', qos)
    got = []
    probe.create_subscription(Odometry, 'odom', lambda m: got.append(m), qos)
    end = time.monotonic() + 5
    while time.monotonic() < end and (pub.get_subscription_count() == 0
                                      or node._pub_odom.get_subscription_count() == 0):
        ex.spin_once(timeout_sec=0.01)
    h_ns = 1_000_000
    n = int(round(seconds / 1e-3))
    pos, vel = flap(np.arange(n) * 1e-3)
    msg = JointState()
    msg.name = list(JOINT_NAMES)
    t0 = time.perf_counter()
    k = 0
    batch = 50
    while k < n:
        # keep at most a batch ahead of the simulator: producer and simulator take turns
        while k < n and k < node.simulator.k + batch:
            msg.header.stamp = ns_to_stamp(k * h_ns)
            msg.position = pos[k].tolist()
            msg.velocity = vel[k].tolist()
            pub.publish(msg)
            k += 1
        ex.spin_once(timeout_sec=0.01)
    while node.simulator.k < n and time.perf_counter() - t0 < 10 * seconds + 30:
        ex.spin_once(timeout_sec=0.01)
    el = time.perf_counter() - t0
    sim_s = node.simulator.k * 1e-3
    print(f'node lockstep: {sim_s:g} s simulated in {el:.2f} s wall with 1 kHz JointState '
          f'commands (in one process): real-time factor {sim_s / el:.2f}x, '
          f'{len(got)} odom received')
    ex.shutdown()
    probe.destroy_node()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def bench_node_process(seconds: float) -> None:
    """The installed flight_sim_node in its own process, fed from this one (1 kHz commands,
    at most 50 ahead of the last odom received): simulated s per wall s."""
    import signal
    import subprocess
    from pathlib import Path
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from nav_msgs.msg import Odometry
    from .node import ns_to_stamp
    from .params import JOINT_NAMES
    root = Path(os.environ.get('CPG_FLIGHT_ROOT', Path(__file__).resolve().parents[3]))
    exe = root / 'install' / 'cpg_flight_sim' / 'lib' / 'cpg_flight_sim' / 'flight_sim_node'
    if not exe.exists():
        print(f'node process: {exe} not built; skipped')
        return
    dom = int(os.environ.get('CPG_BENCH_DOMAIN_ID', '188'))
    proc = subprocess.Popen([str(exe), '--ros-args', '--params-file',
                             str(root / 'config' / 'flight_sim.yaml')],
                            env=dict(os.environ, ROS_DOMAIN_ID=str(dom)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=dom)
    probe = rclpy.create_node('bench_producer', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = probe.create_publisher(JointState, 'joint_commands', qos)
    last = [-1]

    def on_odom(m):
        last[0] = max(last[0], (m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec)
                      // 1_000_000)
    probe.create_subscription(Odometry, 'odom', on_odom, qos)
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and (pub.get_subscription_count() == 0 or last[0] < 0):
            ex.spin_once(timeout_sec=0.01)
        n = int(round(seconds / 1e-3))
        pos, vel = flap(np.arange(n) * 1e-3)
        msg = JointState()
        msg.name = list(JOINT_NAMES)
        t0 = time.perf_counter()
        k = 0
        while last[0] < n and time.perf_counter() - t0 < 10 * seconds + 30:
            while k < n and k < last[0] + 50:
                msg.header.stamp = ns_to_stamp(k * 1_000_000)
                msg.position = pos[k].tolist()
                msg.velocity = vel[k].tolist()
                pub.publish(msg)
                k += 1
            ex.spin_once(timeout_sec=0.005)
        el = time.perf_counter() - t0
        sim_s = max(last[0], 0) * 1e-3
        print(f'node lockstep, separate process: {sim_s:g} s simulated in {el:.2f} s wall '
              f'(1 kHz commands from another process): real-time factor {sim_s / el:.2f}x')
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        ex.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=30.0, help='in-process flight [s]')
    ap.add_argument('--node-seconds', type=float, default=5.0, help='node lockstep flight [s]')
    ap.add_argument('--no-node', action='store_true', help='skip the node benchmark')
    a = ap.parse_args(argv)
    bench_in_process(a.seconds)
    if not a.no_node:
        bench_node(a.node_seconds)
        bench_node_process(a.node_seconds)


if __name__ == '__main__':
    main()
