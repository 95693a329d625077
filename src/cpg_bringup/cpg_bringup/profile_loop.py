"""Where the in-process closed loop spends its time: cProfile over one scenario's flight.

    python -m cpg_bringup.profile_loop [--scenario paper_flight]

Prints a table of cumulative time per piece of a control tick (profiler overhead
included, so the pieces add up to more than an unprofiled flight takes) and the
flight's unprofiled wall time. docs/performance.md holds a run of it.
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
import time

# (label, file, function) of the pieces of ClosedLoop.step_tick and its recorder.
PIECES = (
    ('whole control tick (ClosedLoop.step_tick)', 'closed_loop.py', 'step_tick'),
    ('  scenario settings at t', 'scenario.py', 'settings_at'),
    ('  odometry conversion (vehicle_state)', 'closed_loop.py', 'vehicle_state'),
    ('  controller command -> CPG parameters', 'closed_loop.py', 'command_to_cpg_parameters'),
    ('  CpgNetwork.set_parameters', 'network.py', 'set_parameters'),
    ('  CpgNetwork.run (a period of CPG steps)', 'network.py', 'run'),
    ('    of which the compiled kernel', '_kernels.py', 'cpg_run'),
    ('  Simulator.run_schedule', 'simulator.py', 'run_schedule'),
    ('    of which the compiled kernel', '_kernels.py', 'run_schedule'),
    ('flight log per tick (wingtips, wrench)', 'closed_loop.py', 'tick'),
)


def main(argv=None) -> int:
    from .loop_config import fly_in_process, load_scenario
    ap = argparse.ArgumentParser(prog='python -m cpg_bringup.profile_loop',
                                 description=__doc__.split('\n')[0])
    ap.add_argument('--scenario', default='paper_flight')
    a = ap.parse_args(argv)
    scenario = load_scenario(a.scenario)
    log, wall = fly_in_process(scenario)      # kernels loaded, warm
    prof = cProfile.Profile()
    prof.enable()
    t0 = time.perf_counter()
    fly_in_process(scenario)
    profiled = time.perf_counter() - t0
    prof.disable()
    cum = {}
    for (path, _, name), (_, _, _, ct, _) in pstats.Stats(prof).stats.items():
        key = (path.rsplit('/', 1)[-1], name)
        cum[key] = max(cum.get(key, 0.0), ct)
    ticks = len(log.param_t)
    print(f'{scenario.name}: {log.t[-1]:g} s simulated, {ticks} control ticks; unprofiled '
          f'{wall:.2f} s wall (real-time factor {log.t[-1] / wall:.1f}), profiled '
          f'{profiled:.2f} s')
    print(f'| piece | cumulative s (profiled) | us per tick |')
    print('| --- | --- | --- |')
    for label, path, name in PIECES:
        ct = cum.get((path, name))
        if ct is not None:
            print(f'| {label.strip()} | {ct:.3f} | {ct / ticks * 1e6:.0f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
