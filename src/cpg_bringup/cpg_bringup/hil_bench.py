"""Hardware-in-the-loop pacing bench: the installed flight_sim_node in realtime pacing at
1 kHz physics, fed by the installed cpg_network_node (clock pacing, wall clock).

    python -m cpg_bringup.hil_bench [--seconds 60] [--command-rate-hz 1000] [--domain-id 198]

Prints p50/p99/max and one JSON line (last line of the output). First the simulator's own
figures (``sim_timing``, from its /diagnostics, restarted by ``flight_sim/reset_timing``
once the run has settled): how late each step's state was ready after its due wall time,
deadline misses beyond ``--sim-deadline-ms``, and command-to-effect from a command's stamp
to the end of the first step that integrates it. Then the cross-check, all at
one subscriber (this process, EventsExecutor in a thread of its own, receive times on the
system clock, the clock the CPG stamps its commands with when not on simulated time):

* lateness of the physics: the simulator publishes ``wingtips`` at every step (1 kHz for
  the bench), stamped k h; this process takes the freshest one (best effort, depth 1), so
  it samples the steps rather than reading a backlog. In realtime pacing step k is due at
  wall time w0 + k h / rtf. The lateness of a sample of step k is
  ``recv_k - k h / rtf - min_j(recv_j - j h / rtf)``: how much later than the earliest-seen
  offset the newest state reached a subscriber. It includes the DDS hop and this
  process's wake-up, so it bounds the simulator's own lateness from above.
  The node steps on a 1 ms wall timer, so up to 1 ms is by design; a step is a deadline
  miss here when later than ``--deadline-ms`` (default 3 ms: the tick, a step and the hop).
  The node's own counters (realtime_overruns: time base reset when more than
  10 x max_steps_per_callback behind; measured real-time factor; watchdog trips) come
  from /diagnostics.
* command-to-effect latency: every ``--toggle-s`` the bench moves the CPG's
  ``bias_deg.right_flap`` between 0 and ``--bias-deg`` (SetParameters). The CPG starts on
  its symmetric limit cycle, so right_flap - left_flap is the bias (within a fraction of a
  degree); the bias enters the output additively, so the first command after the change
  carries all of it. With equal joint angles the wings are mirror images, so the distance
  between the right wingtip and the mirrored left one (``wingtips``, body FLU) is ~0
  before and ~5 cm after the command takes effect. Latency = receive time of the first
  wingtips message showing the new bias (3 in a row) - header stamp of the first joint
  command carrying it. The CPG (wall clock) stamps a command with the time of its step
  and publishes it when its timer reaches that time, so the latency spans: the CPG's
  timer lag, the hop to the simulator, the wait for its next 2 ms tick, the step, and the
  hop to a subscriber of the state. ``command_stamp_to_probe_ms`` is the first two alone
  (the same commands seen here).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import pathlib
import sys
import tempfile
import threading
import time

import numpy as np

from .launcher import LaunchError, Launcher, NodeDied, NodeSpec, resolve_executable
from .loop_config import config_root
from .private_node import PrivateNode


def _percentiles(x) -> dict:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return {'n': 0, 'p50': None, 'p99': None, 'max': None}
    return {'n': int(x.size), 'p50': float(np.percentile(x, 50)),
            'p99': float(np.percentile(x, 99)), 'max': float(np.max(x))}


class _Probe(PrivateNode):
    """Subscriber of wingtips, joint_commands and /diagnostics; parameter client of the CPG."""

    def __init__(self, domain: int):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseArray
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        super().__init__('hil_bench_probe', domain, events=True)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.tips = []        # (recv, stamp_ns, asymmetry [m])
        self.cmds = []        # (recv, stamp [s], right_flap - left_flap [rad])
        self.diag = {}
        # The freshest state only (best effort, depth 1): a subscriber that falls behind
        # skips samples instead of reading a backlog, so a late sample is a late simulator.
        fresh = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(PoseArray, 'wingtips', self._on_tips, fresh)
        self.node.create_subscription(JointState, 'joint_commands', self._on_cmd, qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.params = AsyncParameterClient(self.node, 'cpg_network')
        from std_srvs.srv import Trigger
        self.reset_timing = self.node.create_client(Trigger, 'flight_sim/reset_timing')
        self.spin_in_background(0.05)

    def _on_tips(self, msg):
        t = time.time()
        r, left = msg.poses[0].position, msg.poses[1].position
        asym = math.sqrt((r.x - left.x) ** 2 + (r.y + left.y) ** 2 + (r.z - left.z) ** 2)
        self.tips.append((t, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                          asym))

    def _on_cmd(self, msg):
        t = time.time()
        try:
            i, j = msg.name.index('right_flap'), msg.name.index('left_flap')
            self.cmds.append((t, msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                              msg.position[i] - msg.position[j]))
        except ValueError:
            pass

    def _on_diag(self, msg):
        for st in msg.status:
            self.diag[st.name] = ({kv.key: kv.value for kv in st.values}, st.level, st.message)

    def set_bias(self, deg: float, timeout: float = 5.0) -> bool:
        from rclpy.parameter import Parameter
        fut = self.params.set_parameters([Parameter('bias_deg.right_flap', value=float(deg))])
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.002)
        return fut.done() and fut.result().results[0].successful

    def restart_sim_timing(self, timeout: float = 5.0) -> None:
        """The simulator's own timing statistics from now on (~/reset_timing)."""
        from std_srvs.srv import Trigger
        if not self.reset_timing.wait_for_service(timeout_sec=timeout):
            raise TimeoutError('flight_sim/reset_timing did not come up')
        fut = self.reset_timing.call_async(Trigger.Request())
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.002)
        if not (fut.done() and fut.result().success):
            raise TimeoutError('flight_sim/reset_timing did not answer')
        self.diag.clear()

    def sim_diagnostics(self, timeout: float = 5.0) -> dict:
        """The simulator's next /diagnostics values (after this call)."""
        self.diag.clear()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for name, (values, _, _) in list(self.diag.items()):
                if 'simulator' in name:
                    return values
            time.sleep(0.01)
        raise TimeoutError('no /diagnostics from the simulator')



def physics_lateness(tips, h_s: float, rtf: float) -> np.ndarray:
    """Lateness [s] of each observed step (see the module docstring)."""
    recv = np.array([t for t, _, _ in tips])
    k_s = np.array([s for _, s, _ in tips], dtype=np.int64) * 1e-9
    offset = recv - k_s / rtf
    return offset - np.min(offset)


def effect_latencies(cmds, tips, bias_rad: float, hold: int = 3, since: str = 'stamp'
                     ) -> tuple:
    """(latencies [s], changes seen): per bias change, the receive time of the first
    wingtips message showing it minus, with since='stamp', the stamp of the first command
    carrying it (the CPG on the wall clock: its stamp is the step's scheduled time, the
    earliest it can be published), or with since='wire', the time this process received
    that command (the simulator's share as one subscriber on the bus sees it: the CPG's
    own lateness left out). A state counts once `hold` samples in a row show it."""
    if len(cmds) < hold or len(tips) < hold:
        return np.array([]), 0
    c_t = np.array([s for _, s, _ in cmds])          # the command's time (its stamp)
    c_recv = np.array([r for r, _, _ in cmds])
    c_on = np.array([d for _, _, d in cmds]) > 0.5 * bias_rad
    w_t = np.array([t for t, _, _ in tips])
    asym = np.array([a for _, _, a in tips])
    # Two clusters: ~0 (equal biases: mirror images) and the asymmetry with the bias on.
    w_on = asym > 0.5 * np.percentile(asym, 90)
    changes = [i for i in np.nonzero(c_on[1:] != c_on[:-1])[0] + 1
               if np.all(c_on[i:i + hold] == c_on[i])]
    out = []
    for i in changes:
        t_c, new = (c_t[i] if since == 'stamp' else c_recv[i]), c_on[i]
        first = int(np.searchsorted(w_t, t_c))
        for j in range(first, len(w_t) - hold):
            if w_t[j] > t_c + 0.5:
                break
            if np.all(w_on[j:j + hold] == new):
                out.append(w_t[j] - t_c)
                break
    return np.array(out), len(changes)


def _sim_timing(values: dict) -> dict:
    """The simulator's own timing figures from its /diagnostics values (floats, ms)."""
    def num(key):
        v = values.get(key)
        try:
            return float(v)
        except (TypeError, ValueError):
            return None
    out = {f'{name}_ms': {p: num(f'{name}_ms_{p}') for p in ('p50', 'p99', 'max')}
           for name in ('step_lateness', 'command_to_effect')}
    steps, misses = num('steps_timed'), num('deadline_misses')
    out.update(steps_timed=steps, deadline_misses=misses, commands_timed=num('commands_timed'),
               miss_fraction=(misses / steps) if steps else None)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.hil_bench', description=__doc__
                                 .split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=60.0, help='measured wall seconds')
    ap.add_argument('--command-rate-hz', type=float, default=1000.0,
                    help='joint_commands rate of the CPG (1 kHz CPG step / publish_decimation)')
    ap.add_argument('--deadline-ms', type=float, default=3.0,
                    help='deadline of a step as this subscriber sees it (the tick, the step '
                         'and the hop)')
    ap.add_argument('--sim-deadline-ms', type=float, default=1.0,
                    help="the simulator's own deadline (its realtime_deadline_s): a step's "
                         'state ready later than this after its due time is a miss')
    ap.add_argument('--toggle-s', type=float, default=0.2, help='period of the bias changes')
    ap.add_argument('--bias-deg', type=float, default=10.0)
    ap.add_argument('--domain-id', type=int, default=None,
                    help='ROS_DOMAIN_ID (default: the exported one, else 198)')
    ap.add_argument('--nice', type=int, default=0,
                    help='run the simulator, the CPG and this process at niceness N (negative: '
                         'higher priority than the rest of the machine; needs CAP_SYS_NICE)')
    ap.add_argument('--rt-priority', type=int, default=0,
                    help='run the simulator, the CPG and this process under SCHED_FIFO at '
                         'priority N (1-99; as `chrt -f N`, needs CAP_SYS_NICE; 0: normal '
                         'scheduling). What a HIL rig does; the kernel keeps 5 %% for the rest')
    ap.add_argument('--pin-sim-cpu', type=int, default=-1,
                    help='run the simulator alone on this CPU (as `taskset -c N`) and the CPG '
                         'and this process on the others: cores not shared, as a HIL rig '
                         'would (-1: no pinning)')
    ap.add_argument('--out', type=pathlib.Path, default=None,
                    help='folder for the node logs (default: a temporary folder)')
    a = ap.parse_args(argv)
    from .command_line import ros_domain_id
    try:
        a.domain_id = ros_domain_id(a.domain_id, fallback=198)
    except ValueError as error:
        print(f'hil_bench: {error}', file=sys.stderr)
        return 2
    decimation = 1000.0 / a.command_rate_hz
    if a.command_rate_hz <= 0 or abs(decimation - round(decimation)) > 1e-9:
        print(f'hil_bench: --command-rate-hz {a.command_rate_hz:g}: must be 1000 / n Hz '
              '(the CPG steps at 1 kHz)', file=sys.stderr)
        return 2
    if not 0 <= a.rt_priority <= 99:
        print(f'hil_bench: --rt-priority {a.rt_priority}: must be 1-99 (SCHED_FIFO) or 0',
              file=sys.stderr)
        return 2
    cpus = os.sched_getaffinity(0)
    if a.pin_sim_cpu >= 0 and (a.pin_sim_cpu not in cpus or len(cpus) < 2):
        print(f'hil_bench: --pin-sim-cpu {a.pin_sim_cpu}: this process may use CPUs '
              f'{sorted(cpus)}; give one of them, with at least one left for the rest',
              file=sys.stderr)
        return 2
    if a.rt_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.rt_priority))
        except PermissionError:
            print('hil_bench: --rt-priority needs CAP_SYS_NICE (root, or `setcap '
                  'cap_sys_nice+ep` on the interpreter); run without it', file=sys.stderr)
            return 2
    out = a.out or pathlib.Path(tempfile.mkdtemp(prefix='hil_bench-'))
    try:
        result = run(a, int(round(decimation)), out)
    except (LaunchError, NodeDied, TimeoutError) as exc:
        print(f'hil_bench: {exc}', file=sys.stderr)
        return 2
    lat, eff = result['lateness_ms'], result['effect_latency_ms']

    def f(v):
        return 'n/a' if v is None else f'{v:.3f}'
    print(f"physics 1 kHz, realtime; commands {result['command_rate_measured_hz']:.0f} Hz "
          f"(CPG clock pacing, wall clock); {result['seconds']:.0f} s")
    own = result['sim_timing']
    sl, ce = own['step_lateness_ms'], own['command_to_effect_ms']
    print(f"the simulator's own clock: step lateness [ms] over {own['steps_timed']:.0f} steps: "
          f"p50 {f(sl['p50'])}  p99 {f(sl['p99'])}  max {f(sl['max'])}; deadline misses "
          f"(> {result['sim_deadline_ms']:g} ms) {own['deadline_misses']:.0f} = "
          f"{100 * (own['miss_fraction'] or 0.0):.3f} %")
    print(f"  command-to-effect [ms] over {own['commands_timed']:.0f} commands (stamp to the "
          f"end of the first step integrating it): p50 {f(ce['p50'])}  p99 {f(ce['p99'])}  "
          f"max {f(ce['max'])}")
    print('cross-check by one subscriber on the bus (its DDS hop and wake-up included):')
    print(f"step lateness [ms] over {lat['n']} sampled steps: p50 {f(lat['p50'])}  "
          f"p99 {f(lat['p99'])}  max {f(lat['max'])}; deadline misses (> {a.deadline_ms:g} "
          f"ms) {result['deadline_misses']} = {100 * result['miss_fraction']:.3f} % of the "
          f"samples")
    print(f"command-to-effect [ms] over {eff['n']} of {result['toggles']} changes: "
          f"p50 {f(eff['p50'])}  p99 {f(eff['p99'])}  max {f(eff['max'])} (from the "
          "command's stamp)")
    wire = result['wire_to_effect_ms']
    print(f"  of which the simulator's share, from the command on the wire (received here) "
          f"to its effect received here: p50 {f(wire['p50'])}  p99 {f(wire['p99'])}  max "
          f"{f(wire['max'])}")
    print(f"simulator: commands arrive {result['sim_command_age_ms_p50']} ms (p50), "
          f"{result['sim_command_age_ms_p99']} ms (p99) after their stamp (its last 256)")
    print(f"simulator: measured real-time factor {result['sim_rtf_measured']}, "
          f"realtime_overruns {result['realtime_overruns']}, watchdog_trips "
          f"{result['watchdog_trips']}, terminal event {result['terminal_event']!r}")
    print(json.dumps(result))
    return 0


def run(a, decimation: int, out: pathlib.Path) -> dict:
    env = {'ROS_DOMAIN_ID': str(a.domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    cfg = config_root()
    sim = NodeSpec('cpg_flight_sim', 'flight_sim_node', name='flight_sim',
                   params_files=[str(cfg / 'flight_sim.yaml')],
                   parameters={'pacing': 'realtime', 'step_s': 0.001, 'wingtips_rate_hz': 1000.0,
                               'hold_attitude': True,   # no controller: keep it flying
                               'initial_position_ned_m': [0.0, 0.0, -100000.0],
                               'diagnostics_period_s': 0.5,
                               'realtime_deadline_s': a.sim_deadline_ms * 1e-3}, stop_order=2)
    cpg = NodeSpec('cpg_network', 'cpg_network_node', name='cpg_network',
                   params_files=[str(cfg / 'cpg_network.yaml')],
                   parameters={'pacing': 'clock', 'seed': -1, 'publish_decimation': decimation,
                               'wait_for_parameters': False, 'use_sim_time': False},
                   stop_order=1)
    prefix = []
    if a.nice:
        os.nice(a.nice)                       # this process (the subscriber) as well
        prefix += ['nice', '-n', str(a.nice)]
    if a.rt_priority:
        # Before the probe's threads exist, so that they inherit the policy (on Linux it
        # is per thread); chrt does the same for the nodes and their DDS threads.
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.rt_priority))
        prefix += ['chrt', '-f', str(a.rt_priority)]
    sim_prefix, cpg_prefix = list(prefix), list(prefix)
    if a.pin_sim_cpu >= 0:
        rest = sorted(os.sched_getaffinity(0) - {a.pin_sim_cpu})
        os.sched_setaffinity(0, rest)         # before the probe's threads, which inherit it
        sim_prefix = ['taskset', '-c', str(a.pin_sim_cpu)] + sim_prefix
        cpg_prefix = ['taskset', '-c', ','.join(map(str, rest))] + cpg_prefix
    if sim_prefix or cpg_prefix:
        sim, cpg = (dataclasses.replace(spec, command=pre + [str(resolve_executable(
            spec.package, spec.executable))]) for spec, pre in ((sim, sim_prefix),
                                                                  (cpg, cpg_prefix)))
    bias = math.radians(a.bias_deg)
    with Launcher(out, env=env) as launcher:
        os.environ['ROS_DOMAIN_ID'] = str(a.domain_id)
        probe = _Probe(a.domain_id)
        try:
            launcher.start(sim)
            launcher.start(cpg)
            launcher.wait_until(lambda: len(probe.cmds) > 50 and len(probe.tips) > 50, 30.0,
                                'commands and wingtips')
            if not probe.params.wait_for_services(timeout_sec=10.0):
                raise TimeoutError('the CPG parameter services did not come up')
            time.sleep(3.0)                   # settle (discovery, start-up backlog)
            probe.restart_sim_timing()
            n_tips0, n_cmds0 = len(probe.tips), len(probe.cmds)
            t0 = time.time()
            on = False
            next_toggle = t0 + a.toggle_s
            while time.time() - t0 < a.seconds:
                launcher.check()
                if time.time() >= next_toggle:
                    on = not on
                    probe.set_bias(a.bias_deg if on else 0.0)
                    next_toggle += a.toggle_s
                time.sleep(0.005)
            t1 = time.time()
            sim_diag = probe.sim_diagnostics()
            time.sleep(0.6)
            tips = [x for x in probe.tips[n_tips0:] if x[0] <= t1]
            cmds = [x for x in probe.cmds[n_cmds0:] if x[0] <= t1]
            np.savez(out / 'hil_bench_samples.npz', tips=np.array(tips), cmds=np.array(cmds))
        finally:
            probe.close()
    rtf = 1.0
    lateness = physics_lateness(tips, 1e-3, rtf)
    misses = int(np.count_nonzero(lateness > a.deadline_ms * 1e-3))
    stamps = np.array([s for _, s, _ in tips], dtype=np.int64)
    expected = int((stamps[-1] - stamps[0]) // 1_000_000) + 1 if len(stamps) else 0
    latencies, toggles = effect_latencies(cmds, tips, bias)
    wire, _ = effect_latencies(cmds, tips, bias, since='wire')
    transport = np.array([r - st for r, st, _ in cmds])    # CPG stamp -> this subscriber
    return {
        'bench': 'hil_bench', 'seconds': t1 - t0, 'physics_hz': 1000.0,
        'command_rate_setting_hz': a.command_rate_hz,
        'command_rate_measured_hz': len(cmds) / (t1 - t0),
        'deadline_ms': a.deadline_ms, 'sim_deadline_ms': a.sim_deadline_ms,
        'steps_observed': int(len(tips)),
        'steps_not_sampled': int(expected - len(np.unique(stamps))),
        'deadline_misses': misses, 'miss_fraction': misses / max(1, len(tips)),
        'late_over_2ms_fraction': float(np.mean(lateness > 2e-3)) if len(tips) else None,
        'lateness_ms': {k: (v * 1e3 if isinstance(v, float) else v)
                        for k, v in _percentiles(lateness).items()},
        'effect_latency_ms': {k: (v * 1e3 if isinstance(v, float) else v)
                              for k, v in _percentiles(latencies).items()},
        'toggles': toggles,
        'wire_to_effect_ms': {k: (v * 1e3 if isinstance(v, float) else v)
                              for k, v in _percentiles(wire).items()},
        'command_stamp_to_probe_ms': {k: (v * 1e3 if isinstance(v, float) else v)
                                      for k, v in _percentiles(transport).items()},
        'sim_timing': _sim_timing(sim_diag),
        'sim_rtf_measured': sim_diag.get('real_time_factor_measured'),
        'realtime_overruns': sim_diag.get('realtime_overruns'),
        'sim_command_age_ms_p50': sim_diag.get('command_age_ms_p50'),
        'sim_command_age_ms_p99': sim_diag.get('command_age_ms_p99'),
        'watchdog_trips': sim_diag.get('watchdog_trips'),
        'terminal_event': sim_diag.get('terminal_event'),
        'load_average_1min': os.getloadavg()[0], 'cpus': os.cpu_count(), 'nice': a.nice,
        'rt_priority': a.rt_priority,
        'logs': str(out / 'logs'),
    }


if __name__ == '__main__':
    sys.exit(main())
