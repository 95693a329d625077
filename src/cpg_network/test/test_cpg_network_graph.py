"""Graph validation (balanced, antisymmetric pairs, consistent cycles) and the paper's graphs."""
import math

import pytest

from cpg_network.graph import (CpgGraph, Edge, JOINTS_ONE_SEGMENT, JOINTS_TWO_SEGMENT,
                               bidirectional, configuration_a, graph_from_mapping,
                               graph_to_mapping, two_segment_wing)

D = math.radians


def test_configuration_a():
    g = configuration_a()
    assert g.joints == JOINTS_ONE_SEGMENT
    offs = g.default_offsets()
    assert offs[('right_pitch', 'right_flap')] == pytest.approx(D(90))     # Delta_21
    assert offs[('right_lead_lag', 'right_flap')] == pytest.approx(D(-90))  # Delta_31
    assert offs[('left_pitch', 'left_flap')] == pytest.approx(D(90))       # Delta_65
    assert offs[('left_lead_lag', 'left_flap')] == pytest.approx(D(-90))   # Delta_75
    assert offs[('left_flap', 'right_flap')] == 0.0
    assert len(g.edges) == 10                     # five bidirectional couplings
    # Eq. (19): Delta_32 = Delta_31 - Delta_21 (= -180 deg), Delta_76 likewise.
    assert abs(g.derived_offset('right_lead_lag', 'right_pitch')) == pytest.approx(math.pi)
    assert g.derived_offset('left_lead_lag', 'left_pitch') == pytest.approx(
        g.derived_offset('right_lead_lag', 'right_pitch'))


def test_two_segment_wing():
    g = two_segment_wing()
    assert g.joints == JOINTS_TWO_SEGMENT
    assert g.edge_index('right_wing_fold', 'right_flap') is not None
    assert g.edge_index('left_flap', 'left_wing_fold') is not None


def test_yaml_mapping_round_trip():
    g = configuration_a()
    g2 = graph_from_mapping(graph_to_mapping(g))
    assert set((e.i, e.j) for e in g2.edges) == set((e.i, e.j) for e in g.edges)
    assert graph_from_mapping({'builtin': 'two_segment_wing'}).joints == JOINTS_TWO_SEGMENT


def test_unbalanced_graph_is_refused_naming_the_node():
    # A chain a <- b <- c (a hears b, b hears c): a has in 1 out 0.
    edges = (Edge('a', 'b', 0.0), Edge('b', 'c', 0.0))
    with pytest.raises(ValueError, match=r"not balanced at node 'a'"):
        CpgGraph(('a', 'b', 'c'), edges)


def test_unidirectional_ring_is_balanced_and_its_cycle_is_checked():
    ring = (Edge('b', 'a', D(120)), Edge('c', 'b', D(120)), Edge('a', 'c', D(120)))
    CpgGraph(('a', 'b', 'c'), ring)   # 360 deg: consistent
    bad = (Edge('b', 'a', D(120)), Edge('c', 'b', D(120)), Edge('a', 'c', D(100)))
    with pytest.raises(ValueError, match=r'cycle [abc] -> [abc] -> [abc] -> [abc] sum to -20 deg'):
        CpgGraph(('a', 'b', 'c'), bad)


def test_non_antisymmetric_pair_is_refused_naming_the_pair():
    edges = (Edge('a', 'b', D(90)), Edge('b', 'a', D(80)))
    with pytest.raises(ValueError, match=r"pair \(a, b\) is not antisymmetric"):
        CpgGraph(('a', 'b'), edges)


def test_inconsistent_cycle_of_bidirectional_pairs_is_refused():
    # flap-pitch 90, flap-lead-lag -90 and pitch-lead-lag must be -180 (Eq. 19).
    ok = (bidirectional('p', 'f', D(90)) + bidirectional('l', 'f', D(-90))
          + bidirectional('l', 'p', D(-180)))
    CpgGraph(('f', 'p', 'l'), ok)
    bad = ok[:4] + bidirectional('l', 'p', D(-170))
    with pytest.raises(ValueError, match=r'cycle (f|p|l) -> .* sum to'):
        CpgGraph(('f', 'p', 'l'), bad)


def test_other_structural_errors():
    with pytest.raises(ValueError, match="unknown joint 'z'"):
        CpgGraph(('a', 'b'), bidirectional('a', 'z', 0.0))
    with pytest.raises(ValueError, match='self-loop'):
        CpgGraph(('a',), (Edge('a', 'a', 0.0),))
    with pytest.raises(ValueError, match='not connected'):
        CpgGraph(('a', 'b', 'c'), bidirectional('a', 'b', 0.0))
    with pytest.raises(ValueError, match='duplicate edge'):
        CpgGraph(('a', 'b'), bidirectional('a', 'b', 0.0) + (Edge('a', 'b', 0.0),))
    with pytest.raises(ValueError, match='exactly one of'):
        graph_from_mapping({'joints': ['a', 'b'], 'edges': [{'i': 'a', 'j': 'b'}]})


def test_edge_offsets_accept_either_orientation_and_refuse_non_edges():
    g = configuration_a()
    offs = g.edge_offsets({('right_flap', 'right_pitch'): D(-80)})
    assert offs[g.edge_index('right_pitch', 'right_flap')] == pytest.approx(D(80))
    with pytest.raises(ValueError, match='not an edge'):
        g.edge_offsets({('right_pitch', 'left_pitch'): 0.0})
    with pytest.raises(ValueError, match='disagree'):
        g.edge_offsets({('right_flap', 'right_pitch'): D(-80),
                        ('right_pitch', 'right_flap'): D(70)})
