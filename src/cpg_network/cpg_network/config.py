"""A CPG network from configuration: `NetworkConfig` (graph, pattern, parameters as a
mapping or a YAML file), the ROS parameter file's values (`parameters_from_ros_yaml`) and
`default_network`. Numpy only (no rclpy). Part of `cpg_network.network`.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .graph import CpgGraph, configuration_a, graph_from_mapping, graph_to_mapping
from .integrator import CpgNetwork
from .parameters import CpgParameters, flat_names, from_flat
from .pattern import Pattern, pattern_from_mapping


@dataclass(frozen=True)
class NetworkConfig:
    """Graph and per-joint patterns, as a network YAML file gives them.

    File format (all keys optional; default: configuration A, identity patterns):

        graph: {builtin: configuration_a}     # or {name, joints, edges} (graph.py)
        patterns:
          right_flap: identity
          left_flap: {type: split_cycle, first_half_fraction: 0.6}
    """

    graph: CpgGraph = field(default_factory=configuration_a)
    patterns: Mapping[str, Pattern] = field(default_factory=dict)

    def __post_init__(self):
        unknown = sorted(set(self.patterns) - set(self.graph.joints))
        if unknown:
            raise ValueError(f'patterns for unknown joints {unknown}; the graph has '
                             f'{list(self.graph.joints)}')
        object.__setattr__(self, 'patterns', MappingProxyType(dict(self.patterns)))

    @classmethod
    def from_mapping(cls, data: Mapping | None) -> 'NetworkConfig':
        data = dict(data or {})
        bad = set(data) - {'graph', 'patterns'}
        if bad:
            raise ValueError(f'network config: unknown keys {sorted(bad)}; accepted: graph, '
                             'patterns')
        graph = graph_from_mapping(data['graph']) if 'graph' in data else configuration_a()
        pats = {str(j): pattern_from_mapping(v) for j, v in (data.get('patterns') or {}).items()}
        return cls(graph, pats)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> 'NetworkConfig':
        import yaml
        with open(path, encoding='utf-8') as f:
            try:
                data = yaml.safe_load(f)
            except yaml.YAMLError as exc:
                raise ValueError(f'{path}: not valid YAML: {exc}') from None
        return cls.from_mapping(data)

    def to_mapping(self) -> dict:
        return {'graph': graph_to_mapping(self.graph),
                'patterns': {j: p.to_mapping() for j, p in self.patterns.items()}}

    def make_network(self, params: CpgParameters | None = None, state=None,
                     rng: np.random.Generator | None = None, t: float = 0.0) -> CpgNetwork:
        return CpgNetwork(self.graph, params, self.patterns, state=state, rng=rng, t=t)


def parameters_from_ros_yaml(path: str | os.PathLike, graph: CpgGraph,
                             node_name: str = 'cpg_network') -> CpgParameters:
    """CPG parameters from a node parameter file (`cpg_network: ros__parameters: ...`).

    Reads the flat names of `flat_names` (nested YAML mappings are joined with dots);
    other node parameters (step size, pacing, ...) are ignored. Missing values keep
    `CpgParameters.defaults(graph)`.
    """
    import yaml
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f) or {}
    section = data.get(node_name, data.get('/**', {})) or {}
    flat: dict = {}

    def walk(prefix, value):
        if isinstance(value, Mapping):
            for k, v in value.items():
                walk(f'{prefix}.{k}' if prefix else str(k), v)
        else:
            flat[prefix] = value

    walk('', section.get('ros__parameters', {}))
    known = set(flat_names(graph))
    return from_flat({k: v for k, v in flat.items() if k in known}, graph,
                     CpgParameters.defaults(graph))


def default_network(config_file: str | os.PathLike | None = None,
                    params_file: str | os.PathLike | None = None, state=None,
                    rng: np.random.Generator | None = None) -> CpgNetwork:
    """The network as the node builds it: network config YAML (default configuration A)
    and parameters from a node parameter file (default Table 1)."""
    cfg = NetworkConfig.from_yaml(config_file) if config_file else NetworkConfig()
    params = parameters_from_ros_yaml(params_file, cfg.graph) if params_file else None
    return cfg.make_network(params, state=state, rng=rng)
