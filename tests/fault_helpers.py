"""Helpers of the fault-injection suite (tests/test_faults.py): the stack's node specs, a
probe node spinning in a thread of its own, /diagnostics look-ups.

A helper module rather than a conftest.py: the workspace runs every package's tests in one
pytest process, where a second conftest.py at this level would clash.
"""
from __future__ import annotations

import math
import pathlib
import threading
import time

from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy

from cpg_bringup.launcher import NodeSpec
from cpg_bringup.private_node import PrivateNode

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
SCENARIO = CONFIG / 'scenarios' / 'paper_flight.yaml'
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def built() -> bool:
    """True if the four nodes are installed (make build)."""
    return all((ROOT / 'install' / pkg / 'lib' / pkg / exe).exists() for pkg, exe in (
        ('cpg_flight_sim', 'flight_sim_node'), ('cpg_network', 'cpg_network_node'),
        ('cpg_controller', 'flight_controller_node'), ('cpg_bringup', 'recorder_node')))


def env_for(domain: int) -> dict:
    return {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


# Paper-flight initial state, as main_job passes it to the simulator.
INITIAL = {'initial_position_ned_m': [0.0, 0.0, -30.0],
           'initial_velocity_body_m_s': [5.3, 0.0, 1.6],
           'initial_euler_deg': [0.0, 17.0, 0.0]}


def sim_spec(pacing: str, **parameters) -> NodeSpec:
    params = dict(INITIAL, pacing=pacing, diagnostics_period_s=0.2)
    params.update(parameters)
    return NodeSpec('cpg_flight_sim', 'flight_sim_node', name='flight_sim',
                    params_files=[str(CONFIG / 'flight_sim.yaml')], parameters=params,
                    stop_order=2)


def cpg_spec(pacing: str, **parameters) -> NodeSpec:
    params = {'pacing': pacing, 'diagnostics_period_s': 0.2,
              'wait_for_parameters': pacing == 'lockstep'}
    params.update(parameters)
    return NodeSpec('cpg_network', 'cpg_network_node', name='cpg_network',
                    params_files=[str(CONFIG / 'cpg_network.yaml')], parameters=params,
                    stop_order=1)


def controller_spec(**parameters) -> NodeSpec:
    params = {'scenario_file': str(SCENARIO), 'use_sim_time': True}
    params.update(parameters)
    return NodeSpec('cpg_controller', 'flight_controller_node', name='flight_controller',
                    params_files=[str(CONFIG / 'flight_controller.yaml')], parameters=params,
                    stop_order=0)


def stamp_s(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Probe(PrivateNode):
    """A node in a context of its own (domain `domain`), spun by a background thread.

    `listen(topic, type, qos)` returns a list that fills with (receive monotonic time, msg).
    """

    def __init__(self, domain: int, name: str = 'fault_probe'):
        super().__init__(name, domain)
        self.lock = threading.Lock()
        self._subscriptions = {}
        self.spin_in_background(0.02)

    def listen(self, topic, msg_type, qos=RELIABLE) -> list:
        box = []

        def on_msg(msg):
            box.append((time.monotonic(), msg))
        with self.lock:
            self._subscriptions[id(box)] = self.node.create_subscription(
                msg_type, topic, on_msg, qos)
        return box

    def stop_listening(self, box: list) -> None:
        """Stop filling `box` (a list `listen` returned); what it holds stays. (In the
        spinning thread: destroyed from here, the subscription broke that thread's
        executor once, and the probe stopped hearing anything.)"""
        sub = self._subscriptions.pop(id(box))
        self.in_spin_thread(lambda: self.node.destroy_subscription(sub))

    def publisher(self, msg_type, topic, qos=RELIABLE):
        with self.lock:
            return self.node.create_publisher(msg_type, topic, qos)

    def wait(self, predicate, timeout: float, what: str, check=None) -> None:
        end = time.monotonic() + timeout
        while not predicate():
            if check is not None:
                check()
            if time.monotonic() > end:
                raise TimeoutError(f'{what} not within {timeout:g} s')
            time.sleep(0.02)

    def _result(self, future, timeout):
        self.wait(future.done, timeout, 'parameter service answer')
        return future.result()

    def set_parameters(self, node_name: str, params: list, timeout: float = 10.0):
        """SetParameters on /<node_name>/set_parameters; returns the list of SetParametersResult
        (one call per parameter, so that each is judged on its own)."""
        client = AsyncParameterClient(self.node, node_name)
        if not client.wait_for_services(timeout_sec=timeout):
            raise TimeoutError(f'parameter services of {node_name} not up')
        out = []
        for p in params:
            res = self._result(client.set_parameters([p]), timeout)
            out.append(res.results[0])
        return out

    def get_parameters(self, node_name: str, names: list, timeout: float = 10.0) -> dict:
        client = AsyncParameterClient(self.node, node_name)
        if not client.wait_for_services(timeout_sec=timeout):
            raise TimeoutError(f'parameter services of {node_name} not up')
        res = self._result(client.get_parameters(names), timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}



def statuses(diag_box, name_part: str) -> list:
    """(receive time, {key: value}, level, message) of each DiagnosticStatus whose name holds
    `name_part`, in arrival order."""
    out = []
    for t, arr in list(diag_box):
        for st in arr.status:
            if name_part in st.name:
                out.append((t, {kv.key: kv.value for kv in st.values}, st.level, st.message))
    return out


def last_status(diag_box, name_part: str):
    s = statuses(diag_box, name_part)
    return s[-1] if s else None


def finite(*values) -> bool:
    return all(math.isfinite(v) for v in values)


def log_text(launcher, name: str) -> str:
    return launcher.log_path(name).read_text(errors='replace')
