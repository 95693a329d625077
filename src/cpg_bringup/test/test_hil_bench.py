"""hil_bench's latency arithmetic on synthetic samples (the bench itself runs in
tests/test_faults.py::test_hil_bench_runs_and_prints_one_json_line)."""
import math
import os

import numpy as np
import pytest

from cpg_bringup import hil_bench
from cpg_bringup.hil_bench import effect_latencies


def test_effect_latency_from_the_stamp_and_from_the_wire():
    """Commands every 5 ms, received 0.8 ms after their stamp; the bias switches on at the
    command stamped 0.100 s and off at 0.200 s; the wingtips (1 kHz, received 0.3 ms after
    their step) show it from the first step after the command arrived + 1 ms."""
    bias = math.radians(10.0)
    cmds, tips = [], []
    for k in range(0, 60):
        stamp = 0.005 * k
        on = 0.1 <= stamp < 0.2
        cmds.append((stamp + 0.0008, stamp, bias if on else 0.0))
    for k in range(300):
        t = 0.001 * k
        # effect: a command's bias shows from the first step at least 1 ms after its arrival
        on = (0.1 + 0.0008 + 0.001) <= t < (0.2 + 0.0008 + 0.001)
        tips.append((t + 0.0003, k * 1_000_000, 0.05 if on else 0.0))
    lat, n = effect_latencies(cmds, tips, bias)
    wire, _ = effect_latencies(cmds, tips, bias, since='wire')
    assert n == 2 and lat.size == 2 and wire.size == 2
    # first step with t >= 0.1018 is 0.102, received at 0.1023: 2.3 ms after the stamp,
    # 1.5 ms after the command was received
    assert lat == pytest.approx([0.0023, 0.0023], abs=1e-9)
    assert wire == pytest.approx([0.0015, 0.0015], abs=1e-9)
    assert np.all(wire < lat)


def test_sim_timing_from_diagnostics_values():
    """The simulator's own figures as the bench reads them off /diagnostics ('n/a' before
    any sample)."""
    from cpg_bringup.hil_bench import _sim_timing
    out = _sim_timing({'step_lateness_ms_p50': '0.150', 'step_lateness_ms_p99': '0.900',
                       'step_lateness_ms_max': '3.000', 'command_to_effect_ms_p50': 'n/a',
                       'steps_timed': '2000', 'deadline_misses': '5', 'commands_timed': '0'})
    assert out['step_lateness_ms'] == {'p50': 0.15, 'p99': 0.9, 'max': 3.0}
    assert out['command_to_effect_ms'] == {'p50': None, 'p99': None, 'max': None}
    assert out['miss_fraction'] == pytest.approx(5 / 2000) and out['commands_timed'] == 0
    assert _sim_timing({})['miss_fraction'] is None


def test_refuses_a_cpu_it_may_not_pin_to(capsys):
    # One line naming the value and what is accepted, exit 2, before any node starts.
    bad = max(os.sched_getaffinity(0)) + 1
    assert hil_bench.main(['--pin-sim-cpu', str(bad), '--seconds', '1']) == 2
    err = capsys.readouterr().err
    assert f'--pin-sim-cpu {bad}' in err and 'give one of them' in err
    assert err.count('\n') == 1
