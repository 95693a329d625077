"""Cost of the CPG core per call: `python -m cpg_network.bench [--steps N]`.

Prints microseconds per `step(1e-3)`, `outputs()` and `sync_errors()` for configuration
A (6 joints) and the two-segment wing (8 joints), with and without split-cycle switching
and pattern-layer joints. Numbers are machine dependent; nothing is asserted.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from .graph import configuration_a, two_segment_wing
from .network import CpgNetwork, CpgParameters
from .pattern import FourierPattern, SplitCyclePattern


def _time_per_call(fn, n):
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def measure(steps: int = 20000) -> list[tuple[str, float, float, float]]:
    rows = []
    for gname, graph in (('configuration_a', configuration_a()),
                         ('two_segment_wing', two_segment_wing())):
        base = CpgParameters.defaults(graph)
        cases = [
            ('identity', base, None),
            ('split-cycle Eq.3 delta=0.2w', base.updated(
                split_cycle_delta_rad_s=0.2 * base.omega_rad_s), None),
            ('2 pattern joints', base, {'right_flap': SplitCyclePattern(0.56),
                                        'left_flap': FourierPattern((0.0, 0.9), (0.0, 0.1))}),
        ]
        for label, params, patterns in cases:
            net = CpgNetwork(graph, params, patterns, rng=np.random.default_rng(0))
            for _ in range(500):
                net.step(1e-3)
            step = _time_per_call(lambda: net.step(1e-3), steps)
            out = _time_per_call(net.outputs, steps // 4)
            sync = _time_per_call(net.sync_errors, steps // 4)
            rows.append((f'{gname}, {label}', step, out, sync))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--steps', type=int, default=20000)
    args = ap.parse_args(argv)
    print(f'{"case":58s} {"step us":>8s} {"outputs us":>10s} {"sync us":>8s}')
    for name, step, out, sync in measure(args.steps):
        print(f'{name:58s} {step:8.1f} {out:10.1f} {sync:8.1f}')


if __name__ == '__main__':
    main()
