"""`make bench`: how fast the stack flies, in one process and over ROS, on this machine.

    python -m cpg_bringup.bench [--scenario paper_flight] [--roundtrips 2000]

1. the scenario with the three cores in one process (`ClosedLoop`): real-time factor;
2. the same scenario over the four installed nodes in lockstep (the main job's
   launch, recorder included): real-time factor, and the state deviation between
   the two flights;
3. a bare rclpy ping-pong between two processes (std_msgs/UInt64, reliable,
   SingleThreadedExecutor on both sides): median and p99 round trip.

Ends with one JSON line holding at least `in_process_rtf`, `sim_step_us` (the compiled
simulator step alone, CPU), `ros_lockstep_rtf` and `rclpy_roundtrip_us` (the median). Figures are measured each run, not stored.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import tempfile


def main(argv=None) -> int:
    from cpg_controller.scenario import load_scenario

    from . import command_line, ros_flight
    from .command_line import JobError
    from .loop_config import config_root, fly_in_process, scenario_path
    from .flightlog import from_recording
    from .pingpong import measure_roundtrip
    ap = argparse.ArgumentParser(prog='make bench', description=__doc__.split('\n')[0])
    ap.add_argument('--scenario', default='paper_flight',
                    help='a name in config/scenarios/ or a YAML path (default paper_flight)')
    ap.add_argument('--config-dir', type=pathlib.Path, default=None)
    ap.add_argument('--roundtrips', type=int, default=2000, help='ping-pongs to time')
    ap.add_argument('--domain-id', type=int, default=None,
                    help='ROS_DOMAIN_ID (default: the exported one, else 100 + pid mod 40)')
    a = ap.parse_args(argv)
    try:
        a.config_dir = config_root(a.config_dir)
        scenario_file = scenario_path(a.scenario, a.config_dir)
        domain = command_line.ros_domain_id(a.domain_id, fallback=100 + os.getpid() % 40)
    except (JobError, ValueError) as error:
        print(f'make bench: {error}', file=sys.stderr)
        return 2
    scenario = load_scenario(scenario_file)

    print(f'1/3 {scenario.name} ({scenario.duration_s:g} s) in one process', flush=True)
    proc_log, proc_wall = fly_in_process(scenario, a.config_dir)
    in_rtf = proc_log.t[-1] / proc_wall
    print(f'    {proc_log.t[-1]:.2f} s simulated in {proc_wall:.2f} s wall: '
          f'real-time factor {in_rtf:.2f}', flush=True)

    from cpg_flight_sim.bench import compiled_step_us
    sim_us = compiled_step_us()
    print(f'    the simulator step alone (compiled RK4, 20 blade elements a wing): '
          f'{sim_us:.2f} us CPU per 1-ms step (real-time factor {1e3 / sim_us:.0f})',
          flush=True)

    print(f'2/3 {scenario.name} over ROS (4 processes, lockstep, recorded)', flush=True)
    with tempfile.TemporaryDirectory(prefix='cpg_bench_') as tmp:
        run_dir = pathlib.Path(tmp)
        wall, reached, _ = ros_flight.fly_over_ros(scenario, scenario_file, a.config_dir, run_dir,
                                              domain, timeout_s=30.0)
        ros_log = from_recording(run_dir / 'recording', t_end=scenario.duration_s)
    ros_rtf = reached / wall
    deviation = ros_flight.compare(ros_log, proc_log)
    print(f'    {reached:.2f} s simulated in {wall:.2f} s wall: real-time factor '
          f'{ros_rtf:.2f}; largest state deviation from the in-process flight '
          f'{deviation.get("max_abs_state_deviation", float("nan")):.3g}', flush=True)

    print(f'3/3 rclpy ping-pong, {a.roundtrips} round trips between two processes', flush=True)
    rt = measure_roundtrip(n=a.roundtrips, domain_id=domain + 1)
    print(f'    median {rt["median_us"]:.0f} us, p99 {rt["p99_us"]:.0f} us, max '
          f'{rt["max_us"]:.0f} us, lost {rt["lost"]}', flush=True)

    result = {
        'in_process_rtf': round(in_rtf, 3), 'ros_lockstep_rtf': round(ros_rtf, 3),
        'sim_step_us': round(sim_us, 2),
        'rclpy_roundtrip_us': round(rt['median_us'], 1),
        'rclpy_roundtrip_p99_us': round(rt['p99_us'], 1),
        'ros_vs_in_process_max_deviation': deviation.get('max_abs_state_deviation'),
        'scenario': scenario.name, 'simulated_s': reached,
        'cpus': os.cpu_count(), 'python': platform.python_version(),
    }
    print(json.dumps(result), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
