"""cpg_network_node's parameters: their declaration (descriptors) and what the node reads
at start-up (the network, the pacing, the CPG parameters). Only these functions touch the
node (``declare_parameter``/``get_parameter``); no rclpy import.
"""
from __future__ import annotations

from cpg_node_common.descriptors import described, float_range, int_range

from . import contract
from .graph import BUILTIN_GRAPHS
from .network import CpgParameters, from_flat, NetworkConfig, SCALAR_NAMES, to_flat

PACINGS = ('clock', 'lockstep')
SCALAR_DESCRIPTORS = {n: (text, lo, hi) for n, (text, lo, hi, _) in contract.SCALARS.items()}


def declare_options(node) -> None:
    """The structure (read-only) and the run-time options."""
    # -- structure (read-only) -----------------------------------------------------
    node.declare_parameter('network_file', '', described(
        'network YAML (graph and per-joint patterns, see cpg_network.network.NetworkConfig);'
        ' empty: the builtin `graph` with identity patterns', read_only=True))
    node.declare_parameter('graph', 'configuration_a', described(
        f'builtin graph when network_file is empty: {sorted(BUILTIN_GRAPHS)}',
        read_only=True))
    node.declare_parameter('seed', 0, int_range(
        'initial oscillator state: -1 = on the synchronized limit cycle; otherwise random '
        'from numpy.random.default_rng(seed)', -1, 2 ** 31 - 1, read_only=True))
    node.declare_parameter('step_size_s', 0.001, float_range(
        'fixed RK4 step of the CPG [s]', 1e-5, 0.02, read_only=True))
    node.declare_parameter('pacing', 'clock', described(
        "'clock': timer on the node clock (use_sim_time follows /clock); 'lockstep': run "
        'ahead to the horizon promised by the last cpg_parameters set, then wait',
        read_only=True))
    # -- run-time options ------------------------------------------------------------
    node.declare_parameter('publish_decimation', 1, int_range(
        'publish joint_commands every n-th CPG step (clock pacing; 1 in lockstep, read-only '
        'there)', 1, 1000))
    node.declare_parameter('lockstep_trajectory', False, described(
        'lockstep: publish each stretch as one joint_trajectory message '
        '(points with positions and velocities, interpolated by the simulator) instead '
        'of a joint_commands JointState per step', read_only=True))
    node.declare_parameter('state_decimation', 10, int_range(
        'publish cpg_state every n-th CPG step', 1, 100000))
    node.declare_parameter('wait_for_parameters', False, described(
        'publish nothing before the first cpg_parameters set'))
    node.declare_parameter('input_timeout_s', 1.0, float_range(
        'wall-clock wait for cpg_parameters (lockstep) before reporting it on /diagnostics '
        'and going on with the last parameters [s]', 0.01, 3600.0))
    node.declare_parameter('clock_timer_period_s', 0.0, float_range(
        "period of the clock-pacing timer [s]; each firing integrates up to the clock's "
        'time. 0: one CPG step times publish_decimation (the default; lowest latency). '
        'Larger values save CPU (each rclpy timer wake costs a few hundred us) at the '
        'cost of delivering commands in bursts', 0.0, 0.1, read_only=True))
    node.declare_parameter('diagnostics_period_s', 1.0, float_range(
        'period of the /diagnostics status (wall clock) [s]', 0.05, 60.0))
    node.declare_parameter('max_parameters_lead_s', 1.0, float_range(
        'a cpg_parameters set stamped more than this ahead of the CPG\'s own time '
        '(lockstep) or of the node clock (clock pacing) is refused (stamp_ahead) [s]',
        0.01, 3600.0))


def network_config(node) -> NetworkConfig:
    """The network of `network_file`, else the builtin `graph`; a ValueError names a bad
    one. Also checks `pacing` (a ValueError)."""
    network_file = node.get_parameter('network_file').value
    graph_name = node.get_parameter('graph').value
    if network_file:
        cfg = NetworkConfig.from_yaml(network_file)
    else:
        if graph_name not in BUILTIN_GRAPHS:
            raise ValueError(f'graph = {graph_name!r}: unknown; accepted: '
                             f'{sorted(BUILTIN_GRAPHS)}')
        cfg = NetworkConfig(BUILTIN_GRAPHS[graph_name]())
    pacing = node.get_parameter('pacing').value
    if pacing not in PACINGS:
        raise ValueError(f"pacing = {pacing!r}: accepted 'clock' or 'lockstep'")
    return cfg


def declare_cpg(node, graph):
    """The CPG parameters of `graph` (scalars, amplitude_deg.*, bias_deg.*,
    phase_offset_deg.*), with the defaults' values: (their names, the parameters as given)."""
    # -- CPG parameters ----------------------------------------------------------------
    defaults = to_flat(CpgParameters.defaults(graph), graph)
    names = set(defaults)
    for name in SCALAR_NAMES:
        text, lo, hi = SCALAR_DESCRIPTORS[name]
        node.declare_parameter(name, defaults[name], float_range(text, lo, hi))
    for j in graph.joints:
        node.declare_parameter(f'amplitude_deg.{j}', defaults[f'amplitude_deg.{j}'],
                               float_range(f'oscillation amplitude rho of {j} [deg], > 0',
                                           *contract.AMPLITUDE.range_in_unit))
        node.declare_parameter(f'bias_deg.{j}', defaults[f'bias_deg.{j}'],
                               float_range(f'bias a of {j} [deg]',
                                           *contract.BIAS.range_in_unit))
    for i, j in graph.offset_keys:
        node.declare_parameter(
            f'phase_offset_deg.{i}.{j}', defaults[f'phase_offset_deg.{i}.{j}'],
            float_range(f'phase offset Delta_ij by which {i} leads {j} [deg] (Eq. 2)',
                        *contract.OFFSET.range_in_unit))
    flat = {n: node.get_parameter(n).value for n in names}
    return names, from_flat(flat, graph, CpgParameters.defaults(graph))
