"""Lockstep holds whatever runs beside it: the README's stack flown with two CPU hogs
(one per core) busy next to it gives the same flight, bit for bit, as without them, and
its odometry holds exactly the 100 Hz grid (no extra sample where a wait happened to
fall). ROS_DOMAIN_IDs 226-227.
"""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
from nav_msgs.msg import Odometry

import fault_helpers as fh
from cpg_bringup.launcher import Launcher
from test_start_order import odom_row, readme_spec

pytestmark = pytest.mark.skipif(not fh.built(), reason='workspace not built: run make build')

T_END_S = 0.6
HOG = 'import time\nwhile True:\n    sum(i * i for i in range(10000))\n'


def fly(tmp_path, domain, hogs: int):
    procs = [subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(hogs)]
    try:
        with Launcher(tmp_path / f'run{domain}', env=fh.env_for(domain)) as launcher:
            probe = fh.Probe(domain)
            try:
                odom = probe.listen('odom', Odometry)
                launcher.start(readme_spec('flight_sim'))
                probe.wait(lambda: probe.node.count_publishers('/odom') > 0, 30,
                           'the simulator in the graph', launcher.check)
                time.sleep(0.5)
                launcher.start(readme_spec('cpg_network'))
                launcher.start(readme_spec('flight_controller'))
                t0 = time.monotonic()
                probe.wait(lambda: odom and fh.stamp_s(odom[-1][1].header.stamp) >= T_END_S,
                           120, f'odometry at t = {T_END_S} s', launcher.check)
                wall = time.monotonic() - t0
            finally:
                probe.close()
    finally:
        for p in procs:
            p.kill()
            p.wait()
    stamps = [fh.stamp_ns(m.header.stamp) for _, m in odom]
    return {s: odom_row(m) for s, (_, m) in zip(stamps, odom)}, stamps, wall


def test_lockstep_is_the_same_flight_bit_for_bit_under_load(tmp_path):
    quiet, quiet_stamps, quiet_wall = fly(tmp_path, 226, hogs=0)
    loaded, loaded_stamps, loaded_wall = fly(tmp_path, 227, hogs=2)
    print(f'quiet: {len(quiet_stamps)} odometry messages in {quiet_wall:.1f} s wall; with '
          f'2 CPU hogs: {len(loaded_stamps)} in {loaded_wall:.1f} s wall')
    grid = [k * 10_000_000 for k in range(int(T_END_S * 100) + 1)]
    for flight, stamps in ((quiet, quiet_stamps), (loaded, loaded_stamps)):
        extra = sorted(set(stamps) - set(grid) - {s for s in stamps if s > grid[-1]})
        assert not extra, f'odometry off the 100 Hz grid at {extra}'
        assert all(t in flight for t in grid)
    a = np.array([quiet[t] for t in grid])
    b = np.array([loaded[t] for t in grid])
    assert np.max(np.abs(a - b)) == 0.0
