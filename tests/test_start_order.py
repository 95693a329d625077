"""The README's "Using the nodes" commands, started by hand in every order, fly the
scenario from its initial state, and every order gives the same flight bit for bit.

Each order has a ROS_DOMAIN_ID of its own (195-200). The nodes start one second apart,
so a node's first messages can go out before their readers exist: the lockstep chain must
recover from that by itself (the simulator re-publishes the state it waits at, the
controller re-sends its last set, the CPG sends commands only to a matched reader and
applies a repeated set once).
"""
from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from nav_msgs.msg import Odometry

import fault_helpers as fh
from cpg_bringup.launcher import Launcher, NodeSpec

pytestmark = pytest.mark.skipif(not fh.built(), reason='workspace not built: run make build')

T_END_S = 0.3
ORDERS = list(itertools.permutations(('flight_sim', 'cpg_network', 'flight_controller')))


def readme_spec(name: str) -> NodeSpec:
    """The node as README.md starts it (same files, same -p, no renaming)."""
    cfg = fh.CONFIG
    scenario = str(fh.SCENARIO)
    if name == 'flight_sim':
        return NodeSpec('cpg_flight_sim', 'flight_sim_node', name=name, set_node_name=False,
                        params_files=[str(cfg / 'flight_sim.yaml')],
                        parameters={'scenario_file': scenario})
    if name == 'cpg_network':
        return NodeSpec('cpg_network', 'cpg_network_node', name=name, set_node_name=False,
                        params_files=[str(cfg / 'cpg_network.yaml')])
    return NodeSpec('cpg_controller', 'flight_controller_node', name=name,
                    set_node_name=False, params_files=[str(cfg / 'flight_controller.yaml')],
                    parameters={'scenario_file': scenario, 'use_sim_time': True})


def odom_row(msg: Odometry) -> tuple:
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return (p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z, w.x, w.y, w.z)


_FLIGHTS: dict = {}


def fly_in_order(tmp_path, order, domain) -> dict:
    with Launcher(tmp_path / 'run', env=fh.env_for(domain)) as launcher:
        probe = fh.Probe(domain)
        try:
            odom = probe.listen('odom', Odometry)
            for name in order:
                launcher.start(readme_spec(name))
                if name == 'flight_sim':
                    # The probe must hear t = 0 too (it records, it is not part of the loop).
                    probe.wait(lambda: probe.node.count_publishers('/odom') > 0, 30,
                               'the simulator in the graph', launcher.check)
                time.sleep(1.0)
            probe.wait(lambda: odom and fh.stamp_s(odom[-1][1].header.stamp) >= T_END_S, 60,
                       f'odometry at t = {T_END_S} s', launcher.check)
        finally:
            probe.close()
    return {fh.stamp_ns(m.header.stamp): odom_row(m) for _, m in odom}


@pytest.mark.parametrize('order', ORDERS, ids=['-'.join(o) for o in ORDERS])
def test_readme_commands_fly_in_any_start_order(tmp_path, order):
    flight = fly_in_order(tmp_path, order, 195 + ORDERS.index(order))
    # From the scenario's initial state (paper_flight.yaml: 30 m up, 3.897 m/s forward and
    # 2.25 m/s down in the body, pitched -20 deg), in ENU/FLU on the topic.
    first = flight[0]
    assert first[2] == pytest.approx(30.0)
    assert first[7] == pytest.approx(3.897) and first[9] == pytest.approx(-2.25)
    nose_enu = Rotation.from_quat(first[3:7]).apply([1.0, 0.0, 0.0])   # body x (FLU)
    a = math.radians(20.0)                   # yaw 0 (north = ENU y), 20 deg nose down
    assert nose_enu == pytest.approx([0.0, math.cos(a), -math.sin(a)], abs=1e-12)
    grid = [k * 10_000_000 for k in range(int(T_END_S * 100) + 1)]
    assert all(t in flight for t in grid), 'an odometry sample of the 100 Hz grid is missing'
    rows = np.array([flight[t] for t in grid])
    assert np.all(np.isfinite(rows))
    assert not np.allclose(rows[-1][:3], rows[0][:3]), 'the vehicle did not move'
    if _FLIGHTS:
        ref_order, ref = next(iter(_FLIGHTS.items()))
        ref_rows = np.array([ref[t] for t in grid])
        diff = np.max(np.abs(rows - ref_rows))
        assert diff == 0.0, f'order {order} differs from {ref_order} by {diff:.3g}'
    _FLIGHTS[order] = flight
