"""The parts of cpg_network_node that are plain logic, without ROS started: the parameters
it declares (node_params) and its messages (params_from_msg, the builders)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from cpg_network import messages, node_params
from cpg_network.graph import JOINTS_ONE_SEGMENT
from cpg_network.network import CpgParameters, SCALAR_NAMES
from cpg_node_common.contract import Refused


class DeclaringNode:
    def __init__(self, **overrides):
        self.values, self.descriptors, self.overrides = {}, {}, overrides

    def declare_parameter(self, name, value, descriptor):
        self.values[name] = self.overrides.get(name, value)
        self.descriptors[name] = descriptor

    def get_parameter(self, name):
        return SimpleNamespace(value=self.values[name])


def test_declares_the_options_then_the_cpg_parameters_of_the_graph():
    node = DeclaringNode()
    node_params.declare_options(node)
    assert node.values['pacing'] == 'clock' and node.descriptors['pacing'].read_only
    assert node.descriptors['seed'].integer_range[0].from_value == -1
    cfg = node_params.network_config(node)
    names, params = node_params.declare_cpg(node, cfg.graph)
    assert set(SCALAR_NAMES) <= names and f'amplitude_deg.{JOINTS_ONE_SEGMENT[0]}' in names
    assert all(node.descriptors[n].floating_point_range for n in names)
    assert params == CpgParameters.defaults(cfg.graph)
    for bad, words in (({'graph': 'nope'}, "graph = 'nope': unknown"),
                       ({'pacing': 'fast'}, "pacing = 'fast'")):
        node = DeclaringNode(**bad)
        node_params.declare_options(node)
        with pytest.raises(ValueError, match=words):
            node_params.network_config(node)


def full_set(params, stamp_ns=0, period_s=0.01):
    return messages.params_to_msg(params, stamp_ns, period_s)


@pytest.fixture(scope='module')
def graph():
    node = DeclaringNode()
    node_params.declare_options(node)
    return node_params.network_config(node).graph


def test_params_from_msg_takes_a_full_set_and_refuses_a_bad_one_whole(graph):
    base = CpgParameters.defaults(graph)
    want = base.updated(frequency_hz=9.5)
    assert messages.params_from_msg(full_set(want), base, graph) == want
    m = full_set(want)
    m.amplitudes_rad = list(m.amplitudes_rad[:-1]) + [math.nan]
    with pytest.raises(Refused) as exc:
        messages.params_from_msg(m, base, graph)
    assert exc.value.reason == 'out_of_range'
    m = full_set(want)
    m.joint_names = list(m.joint_names[:-1]) + ['tail']
    with pytest.raises(Refused) as exc:
        messages.params_from_msg(m, base, graph)
    assert exc.value.reason == 'bad_names' and 'unknown joint names' in str(exc.value)
    m = full_set(want)
    m.phase_leaders = list(m.phase_leaders) * 20
    with pytest.raises(Refused) as exc:
        messages.params_from_msg(m, base, graph)
    assert exc.value.reason == 'oversized'


def test_the_published_messages():
    names = list(JOINTS_ONE_SEGMENT)
    pos, vel = np.arange(12.0).reshape(2, 6), -np.arange(12.0).reshape(2, 6)
    js = messages.joint_state(1_500_000_000, names, pos[0], vel[0])
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == (1, 500_000_000)
    assert list(js.name) == names and list(js.position) == pos[0].tolist()
    tr = messages.joint_trajectory(2_000_000_000, names, pos, vel, 1_000_000)
    assert len(tr.points) == 2 and tr.points[1].time_from_start.nanosec == 1_000_000
    assert list(tr.points[1].velocities) == vel[1].tolist()
    x = np.ones((6, 2))
    p = SimpleNamespace(frequency_hz=9.0, sigma=1.0)
    st = messages.cpg_state(0, names, ['a'], ['b'], pos[0], vel[0],
                            (x, p, np.zeros(1), np.ones(1)))
    assert st.frequency_hz == 9.0 and list(st.edge_leaders) == ['a'] and list(st.x) == [1.0] * 6
