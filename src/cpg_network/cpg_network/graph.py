"""Coupling graphs of the CPG network, as data (Dorothy and Chung, Eq. 2, Fig. 2).

A graph has nodes named by joint and directed edges. An `Edge(i, j, delta_rad)` means
"oscillator i hears oscillator j" (j is in the neighbour set N_i of Eq. 2) and the
coupling pulls i to lead j by Delta_ij = delta_rad: on the synchronized limit cycle
theta_i - theta_j = Delta_ij (mod 2 pi), theta = atan2(v, u - a). A bidirectional
coupling is the pair of edges (i, j, Delta) and (j, i, -Delta).

Checks made when a graph is built (each failure raises ValueError naming the node,
pair or cycle at fault):

1. every edge names a joint of the graph, no self-loops, no duplicate edges;
2. balanced: at every node, in-degree (number of neighbours it hears, m_i) equals
   out-degree (number of nodes that hear it);
3. antisymmetry: where both (i, j) and (j, i) are edges, Delta_ij = -Delta_ji (mod 2 pi);
4. cycle consistency: the offsets summed around every cycle of the undirected graph
   vanish mod 2 pi. What is checked: a spanning forest of the undirected multigraph
   (one link per directed edge) is grown breadth-first from the first joint of each
   component, giving every node a potential phi with phi_i - phi_j = Delta_ij along
   tree links; then every non-tree link (i, j) must satisfy
   phi_i - phi_j - Delta_ij = 0 mod 2 pi within 1e-9 rad. Each non-tree link closes
   one fundamental cycle; these cycles are a basis of the graph's cycle space, so the
   condition then holds for every cycle. (The 2-cycles of bidirectional pairs are
   check 3, reported separately.) A failing cycle is named by its joints;
5. connected (weakly): otherwise the network does not synchronize globally.

Offsets can change at run time (Eq. 19-20); `check_offsets` repeats checks 3 and 4
for a new set of per-edge offsets.

Numpy and PyYAML only (no rclpy).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

# Joint order of docs/architecture.md.
JOINTS_ONE_SEGMENT = ('right_flap', 'right_pitch', 'right_lead_lag',
                      'left_flap', 'left_pitch', 'left_lead_lag')
JOINTS_TWO_SEGMENT = JOINTS_ONE_SEGMENT + ('right_wing_fold', 'left_wing_fold')
# The paper's oscillator numbers (Fig. 2, configuration A) for each joint.
PAPER_INDEX = {'right_flap': 1, 'right_pitch': 2, 'right_lead_lag': 3, 'right_wing_fold': 4,
               'left_flap': 5, 'left_pitch': 6, 'left_lead_lag': 7, 'left_wing_fold': 8}

TOLERANCE_RAD = 1e-9


def wrap_angle(x):
    """Wrap to (-pi, pi] (scalar or array)."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)


def _wrap(x: float) -> float:
    """wrap_angle for a Python float."""
    return math.pi - (math.pi - x) % (2.0 * math.pi)


@dataclass(frozen=True)
class Edge:
    """Directed edge j -> i: oscillator `i` hears `j` and leads it by `delta_rad` (Delta_ij)."""

    i: str
    j: str
    delta_rad: float


@dataclass(frozen=True)
class CpgGraph:
    """A validated coupling graph (see the module docstring for the checks).

    joints: node names, in output order. edges: directed edges with their default
    offsets Delta_ij [rad].
    """

    joints: tuple[str, ...]
    edges: tuple[Edge, ...]
    name: str = 'graph'
    _index: dict = field(init=False, repr=False, compare=False)
    _edge_pos: dict = field(init=False, repr=False, compare=False)
    _bfs: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, 'joints', tuple(str(j) for j in self.joints))
        object.__setattr__(self, 'edges', tuple(self.edges))
        self._validate_structure()
        object.__setattr__(self, '_index', {name: n for n, name in enumerate(self.joints)})
        object.__setattr__(self, '_edge_pos',
                           {(e.i, e.j): m for m, e in enumerate(self.edges)})
        object.__setattr__(self, '_bfs', _spanning_forest(self))
        check_offsets(self, [e.delta_rad for e in self.edges])

    # -- structure -------------------------------------------------------------------
    def _validate_structure(self):
        g = self.name
        if len(self.joints) == 0:
            raise ValueError(f'graph {g!r}: no joints; give at least one joint name')
        if len(set(self.joints)) != len(self.joints):
            dup = sorted({j for j in self.joints if self.joints.count(j) > 1})
            raise ValueError(f'graph {g!r}: joint names repeated: {dup}; each joint once')
        known = set(self.joints)
        seen = set()
        for e in self.edges:
            if not isinstance(e, Edge):
                raise ValueError(f'graph {g!r}: edge {e!r} is not an Edge(i, j, delta_rad)')
            for name in (e.i, e.j):
                if name not in known:
                    raise ValueError(
                        f'graph {g!r}: edge ({e.i} hears {e.j}) names unknown joint {name!r}; '
                        f'joints are {list(self.joints)}')
            if e.i == e.j:
                raise ValueError(f'graph {g!r}: self-loop at {e.i!r}; an oscillator cannot hear '
                                 'itself')
            if (e.i, e.j) in seen:
                raise ValueError(f'graph {g!r}: duplicate edge ({e.i} hears {e.j}); give each '
                                 'directed edge once')
            if not math.isfinite(float(e.delta_rad)):
                raise ValueError(f'graph {g!r}: edge ({e.i} hears {e.j}) has offset '
                                 f'{e.delta_rad!r}; must be a finite angle')
            seen.add((e.i, e.j))
        for node in self.joints:
            n_in = sum(1 for e in self.edges if e.i == node)
            n_out = sum(1 for e in self.edges if e.j == node)
            if n_in != n_out:
                raise ValueError(
                    f'graph {g!r} is not balanced at node {node!r}: in-degree {n_in} (hears '
                    f'{[e.j for e in self.edges if e.i == node]}) != out-degree {n_out} (heard '
                    f'by {[e.i for e in self.edges if e.j == node]}); Eq. (2) needs a balanced '
                    'graph (add the missing edges or make the coupling bidirectional)')
        # Weak connectivity.
        comp = _components(self.joints, self.edges)
        if len(comp) > 1:
            raise ValueError(f'graph {g!r} is not connected: components {comp}; couple them so '
                             'that the network synchronizes globally')

    # -- accessors -------------------------------------------------------------------
    def index(self, joint: str) -> int:
        """Position of `joint` in `joints`; ValueError naming the known joints if unknown."""
        try:
            return self._index[joint]
        except KeyError:
            raise ValueError(f'unknown joint {joint!r}; the graph {self.name!r} has '
                             f'{list(self.joints)}') from None

    def edge_index(self, i: str, j: str) -> int | None:
        """Index of edge (i hears j), or None."""
        return self._edge_pos.get((i, j))

    @property
    def offset_keys(self) -> tuple[tuple[str, str], ...]:
        """The independent offsets: each unidirectional edge, each bidirectional pair once.

        A key (i, j) means Delta_ij (i leads j); the pair's other edge gets -Delta_ij.
        """
        keys = []
        for e in self.edges:
            if (e.j, e.i) in keys:
                continue
            keys.append((e.i, e.j))
        return tuple(keys)

    def default_offsets(self) -> dict[tuple[str, str], float]:
        """Default offset per key of `offset_keys` [rad]."""
        return {k: self.edges[self.edge_index(*k)].delta_rad for k in self.offset_keys}

    def edge_offsets(self, offsets: Mapping[tuple[str, str], float]) -> np.ndarray:
        """Per-edge offsets (len(edges),) from offsets keyed by (i, j) [rad].

        A key may name either orientation of a bidirectional pair (the reverse one is
        negated). Keys not given keep the graph's default. ValueError on a key that is no
        edge, or on two keys for one pair that disagree.
        """
        out = np.array([e.delta_rad for e in self.edges], dtype=float)
        given = {}
        for (i, j), value in offsets.items():
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f'phase offset Delta({i}, {j}) = {value!r}: must be finite')
            n = self.edge_index(i, j)
            m = self.edge_index(j, i)
            if n is None and m is None:
                raise ValueError(
                    f'phase offset Delta({i}, {j}): ({i}, {j}) is not an edge of graph '
                    f'{self.name!r}; edges (i hears j) are '
                    f'{[(e.i, e.j) for e in self.edges]}')
            for idx, val in ((n, value), (m, -value)):
                if idx is None:
                    continue
                if idx in given and abs(_wrap(given[idx] - val)) > TOLERANCE_RAD:
                    e = self.edges[idx]
                    raise ValueError(
                        f'phase offsets for the pair ({e.i}, {e.j}) disagree: Delta_ij must '
                        f'equal -Delta_ji (given {math.degrees(given[idx]):.6g} deg and '
                        f'{math.degrees(val):.6g} deg)')
                given[idx] = val
                out[idx] = val
        return out

    def potentials(self, edge_offsets: Sequence[float] | None = None) -> np.ndarray:
        """Phase phi_n of each joint on the synchronized cycle, phi[joints[0]] = 0 [rad].

        phi_i - phi_j = Delta_ij (mod 2 pi) on every edge; e.g. Delta_32 of Eq. (19) is
        phi[right_lead_lag] - phi[right_pitch].
        """
        if edge_offsets is None:
            edge_offsets = [e.delta_rad for e in self.edges]
        phi, _, _ = _spanning_potentials(self, np.asarray(edge_offsets, dtype=float))
        return phi

    def derived_offset(self, i: str, j: str, edge_offsets=None) -> float:
        """theta_i - theta_j on the synchronized cycle, wrapped to (-pi, pi] [rad]."""
        phi = self.potentials(edge_offsets)
        return float(wrap_angle(phi[self.index(i)] - phi[self.index(j)]))


def _components(joints, edges):
    adj = {j: set() for j in joints}
    for e in edges:
        adj[e.i].add(e.j)
        adj[e.j].add(e.i)
    comps, seen = [], set()
    for j in joints:
        if j in seen:
            continue
        stack, comp = [j], []
        seen.add(j)
        while stack:
            n = stack.pop()
            comp.append(n)
            for m in sorted(adj[n]):
                if m not in seen:
                    seen.add(m)
                    stack.append(m)
        comps.append(comp)
    return comps


def _spanning_potentials(graph: CpgGraph, offs: np.ndarray):
    """Potentials on the cached spanning forest; returns (phi, parent, tree_links)."""
    order, parent, tree = graph._bfs
    phi = np.zeros(len(graph.joints))
    for a, b, m, s in order:
        phi[a] = phi[b] + s * offs[m]
    return phi, parent, tree


def _spanning_forest(graph: CpgGraph):
    """BFS spanning forest of the undirected multigraph (one link per directed edge).

    Returns (order, parent, tree): order lists (node, its tree parent, link, sign) in
    discovery order (phi[node] = phi[parent] + sign * Delta[link]); parent[node] is
    (parent, link) or None for a root; tree is the set of tree links.
    """
    n = len(graph.joints)
    idx = {name: k for k, name in enumerate(graph.joints)}
    # Undirected adjacency: link per directed edge; traversing from j to i adds Delta_ij.
    adj = [[] for _ in range(n)]
    for m, e in enumerate(graph.edges):
        a, b = idx[e.i], idx[e.j]
        adj[b].append((a, m, +1))   # phi_a = phi_b + Delta
        adj[a].append((b, m, -1))   # phi_b = phi_a - Delta
    seen = [False] * n
    parent = [None] * n          # (parent node, link)
    tree = set()
    order = []
    for root in range(n):
        if seen[root]:
            continue
        seen[root] = True
        queue = deque([root])
        while queue:
            b = queue.popleft()
            for a, m, s in adj[b]:
                if not seen[a]:
                    seen[a] = True
                    parent[a] = (b, m)
                    tree.add(m)
                    order.append((a, b, m, s))
                    queue.append(a)
    return order, parent, frozenset(tree)


def _path_to_root(parent, node):
    path = [node]
    while parent[node] is not None:
        node = parent[node][0]
        path.append(node)
    return path


def check_offsets(graph: CpgGraph, edge_offsets: Sequence[float]) -> None:
    """Checks 3 (antisymmetry) and 4 (cycle consistency) for per-edge offsets [rad]."""
    offs = np.asarray(edge_offsets, dtype=float)
    if offs.shape != (len(graph.edges),):
        raise ValueError(f'{offs.shape[0] if offs.ndim == 1 else offs.shape} edge offsets for '
                         f'{len(graph.edges)} edges of graph {graph.name!r}')
    if not np.all(np.isfinite(offs)):
        raise ValueError('phase offsets must be finite (NaN or inf given)')
    pos = graph._edge_pos
    for m, e in enumerate(graph.edges):
        r = pos.get((e.j, e.i))
        if r is not None and r > m:
            err = _wrap(float(offs[m] + offs[r]))
            if abs(err) > TOLERANCE_RAD:
                raise ValueError(
                    f'graph {graph.name!r}: bidirectional pair ({e.i}, {e.j}) is not '
                    f'antisymmetric: Delta_{e.i},{e.j} = {math.degrees(offs[m]):.6g} deg, '
                    f'Delta_{e.j},{e.i} = {math.degrees(offs[r]):.6g} deg; Eq. (2) needs '
                    'Delta_ij = -Delta_ji')
    phi, parent, tree = _spanning_potentials(graph, offs)
    pairs_done = set()
    for m, e in enumerate(graph.edges):
        if m in tree:
            continue
        r = pos.get((e.j, e.i))
        if r is not None and (r in tree or frozenset((e.i, e.j)) in pairs_done):
            pairs_done.add(frozenset((e.i, e.j)))
            continue    # The 2-cycle of a pair: checked above.
        pairs_done.add(frozenset((e.i, e.j)))
        a, b = graph.index(e.i), graph.index(e.j)
        err = _wrap(float(phi[a] - phi[b] - offs[m]))
        if abs(err) > TOLERANCE_RAD:
            pa, pb = _path_to_root(parent, a), _path_to_root(parent, b)
            common = next(n for n in pa if n in pb)
            cycle = pb[:pb.index(common) + 1] + list(reversed(pa[:pa.index(common)]))
            names = ' -> '.join(graph.joints[n] for n in cycle + [cycle[0]])
            raise ValueError(
                f'graph {graph.name!r}: phase offsets around the cycle {names} sum to '
                f'{math.degrees(-err):.6g} deg (mod 360), not 0 (closing edge: {e.i} hears '
                f'{e.j}, Delta = {math.degrees(offs[m]):.6g} deg); the offsets along every '
                'cycle must add up to a multiple of 2 pi')


# -- construction and YAML -------------------------------------------------------------
def bidirectional(i: str, j: str, delta_rad: float) -> tuple[Edge, Edge]:
    """The two edges of a bidirectional coupling: i leads j by delta_rad."""
    return Edge(i, j, delta_rad), Edge(j, i, -delta_rad)


def configuration_a(delta_21_rad: float = math.radians(90.0),
                    delta_31_rad: float = math.radians(-90.0),
                    delta_65_rad: float = math.radians(90.0),
                    delta_75_rad: float = math.radians(-90.0),
                    delta_51_rad: float = 0.0) -> CpgGraph:
    """Configuration A of Fig. 2 / Section III, all couplings bidirectional.

    Per wing, flap-pitch (Delta_21, Delta_65) and flap-lead-lag (Delta_31, Delta_75);
    between the wings, flap-flap (Delta_51 = 0: symmetric wings). The paper's text
    does not say which couplings are bidirectional (Fig. 2's caption allows either);
    bidirectional everywhere is chosen: it is balanced by construction and gives the
    fastest synchronization for a given k. The undirected graph is a tree, so no
    cycle constrains the four offsets; Delta_32 = Delta_31 - Delta_21 (Eq. 19) is a
    derived phase difference, not an edge.
    """
    edges = (bidirectional('right_pitch', 'right_flap', delta_21_rad)
             + bidirectional('right_lead_lag', 'right_flap', delta_31_rad)
             + bidirectional('left_pitch', 'left_flap', delta_65_rad)
             + bidirectional('left_lead_lag', 'left_flap', delta_75_rad)
             + bidirectional('left_flap', 'right_flap', delta_51_rad))
    return CpgGraph(JOINTS_ONE_SEGMENT, edges, name='configuration_a')


def two_segment_wing(delta_fold_rad: float = math.radians(-90.0), **kwargs) -> CpgGraph:
    """Configuration A plus `right_wing_fold` (4) and `left_wing_fold` (8), Section V.

    Each fold joint is coupled bidirectionally to its wing's flap, leading it by
    `delta_fold_rad` (Delta_41 = Delta_85). The paper gives no value; -90 deg (the fold
    lags the flap by a quarter cycle, folding on the upstroke) is a placeholder.
    """
    a = configuration_a(**kwargs)
    edges = a.edges + bidirectional('right_wing_fold', 'right_flap', delta_fold_rad) \
        + bidirectional('left_wing_fold', 'left_flap', delta_fold_rad)
    return CpgGraph(JOINTS_TWO_SEGMENT, edges, name='two_segment_wing')


BUILTIN_GRAPHS = {'configuration_a': configuration_a, 'two_segment_wing': two_segment_wing}


def graph_from_mapping(data: Mapping) -> CpgGraph:
    """Build a graph from a mapping (the `graph:` block of a network YAML file).

    Either `{builtin: configuration_a}` (or `two_segment_wing`), or
    `{name: ..., joints: [...], edges: [{i: a, j: b, delta_deg: 90, bidirectional: true}]}`.
    An edge gives `delta_deg` or `delta_rad`; `bidirectional` defaults to true.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f'graph description must be a mapping, got {type(data).__name__}')
    if 'builtin' in data:
        name = data['builtin']
        if name not in BUILTIN_GRAPHS:
            raise ValueError(f'unknown builtin graph {name!r}; known: {sorted(BUILTIN_GRAPHS)}')
        return BUILTIN_GRAPHS[name]()
    unknown = set(data) - {'name', 'joints', 'edges'}
    if unknown:
        raise ValueError(f'graph description: unknown keys {sorted(unknown)}; accepted: '
                         'builtin, or name, joints, edges')
    if 'joints' not in data:
        raise ValueError('graph description needs `joints` (a list of joint names)')
    edges: list[Edge] = []
    for n, ed in enumerate(data.get('edges') or ()):
        if not isinstance(ed, Mapping) or 'i' not in ed or 'j' not in ed:
            raise ValueError(f'graph edge #{n} ({ed!r}) needs keys i, j and delta_deg or '
                             'delta_rad')
        bad = set(ed) - {'i', 'j', 'delta_deg', 'delta_rad', 'bidirectional'}
        if bad:
            raise ValueError(f'graph edge #{n}: unknown keys {sorted(bad)}; accepted: i, j, '
                             'delta_deg or delta_rad, bidirectional')
        if ('delta_deg' in ed) == ('delta_rad' in ed):
            raise ValueError(f'graph edge #{n} ({ed["i"]}, {ed["j"]}): give exactly one of '
                             'delta_deg, delta_rad')
        delta = math.radians(float(ed['delta_deg'])) if 'delta_deg' in ed \
            else float(ed['delta_rad'])
        if bool(ed.get('bidirectional', True)):
            edges.extend(bidirectional(str(ed['i']), str(ed['j']), delta))
        else:
            edges.append(Edge(str(ed['i']), str(ed['j']), delta))
    return CpgGraph(tuple(data['joints']), tuple(edges), name=str(data.get('name', 'graph')))


def graph_to_mapping(graph: CpgGraph) -> dict:
    """Inverse of `graph_from_mapping` (bidirectional pairs folded), for writing YAML."""
    edges = []
    for i, j in graph.offset_keys:
        e = graph.edges[graph.edge_index(i, j)]
        edges.append({'i': i, 'j': j, 'delta_deg': math.degrees(e.delta_rad),
                      'bidirectional': graph.edge_index(j, i) is not None})
    return {'name': graph.name, 'joints': list(graph.joints), 'edges': edges}


def edges_of(pairs: Iterable[tuple[str, str, float]]) -> tuple[Edge, ...]:
    """Directed edges from (i, j, delta_rad) triples (unidirectional)."""
    return tuple(Edge(i, j, d) for i, j, d in pairs)
