"""Tests of topomap_ros.core.isomorphism."""

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core.environments import grid_environment
from topomap_ros.core.errors import InputError
from topomap_ros.core.isomorphism import is_label_isomorphic, structure_isomorphic


def relabelled_copy(G, seed):
    rng = np.random.default_rng(seed)
    perm = rng.permutation(G.number_of_nodes())
    mapping = {v: int(perm[i]) + 1000 for i, v in enumerate(G)}
    return nx.relabel_nodes(G, mapping)


def test_permuted_copy_is_isomorphic():
    G = grid_environment(25, 'half', 0.5, seed=2)
    H = relabelled_copy(G, 1)
    assert is_label_isomorphic(G, H) and structure_isomorphic(G, H)


def test_label_swap_breaks_label_isomorphism():
    G = nx.path_graph(3)
    nx.set_node_attributes(G, dict(zip(G, 'ABA')), 'label')
    H = nx.path_graph(3)
    nx.set_node_attributes(H, dict(zip(H, 'AAB')), 'label')
    assert structure_isomorphic(G, H)
    assert not is_label_isomorphic(G, H)


def test_same_labels_different_structure():
    G = nx.cycle_graph(4)
    nx.set_node_attributes(G, dict(zip(G, 'ABAB')), 'label')
    H = nx.star_graph(3)
    nx.set_node_attributes(H, dict(zip(H, 'ABAB')), 'label')
    assert not structure_isomorphic(G, H) and not is_label_isomorphic(G, H)
    K = nx.path_graph(4)
    nx.set_node_attributes(K, dict(zip(K, 'ABAB')), 'label')
    assert not is_label_isomorphic(G, K)


def test_numeric_labels_with_tolerance():
    G = nx.path_graph(3)
    nx.set_node_attributes(G, {0: np.array([1.0, 2.0]), 1: np.array([0.0, 0.0]),
                               2: np.array([5.0, 5.0])}, 'label')
    H = nx.relabel_nodes(G, {0: 2, 2: 0})
    for v in H:
        H.nodes[v]['label'] = H.nodes[v]['label'] + 0.01
    assert not is_label_isomorphic(G, H)
    assert is_label_isomorphic(G, H, atol=0.05)
    assert not is_label_isomorphic(G, H, atol=0.001)
    # scalar floats
    A = nx.path_graph(2)
    nx.set_node_attributes(A, {0: 1.0, 1: 2.0}, 'label')
    B = nx.path_graph(2)
    nx.set_node_attributes(B, {0: 2.001, 1: 1.0}, 'label')
    assert is_label_isomorphic(A, B, atol=0.01) and not is_label_isomorphic(A, B)


def test_missing_label():
    G = nx.path_graph(2)
    with pytest.raises(InputError):
        is_label_isomorphic(G, G.copy())


def test_labels_compare_with_equality():
    A = nx.path_graph(2)
    nx.set_node_attributes(A, {0: 1, 1: 2}, 'label')
    B = nx.path_graph(2)
    nx.set_node_attributes(B, {0: 2.0, 1: 1.0}, 'label')
    assert is_label_isomorphic(A, B)
    assert not is_label_isomorphic(A, nx.path_graph(3))


@pytest.mark.parametrize('atol, words', [
    (float('nan'), 'atol must be >= 0 and finite'),   # was True, with a numpy warning
    (-0.1, 'atol must be >= 0'),
    (np.inf, 'atol must be >= 0 and finite'),
    ('x', 'atol must be a number'),                    # TypeError
])
def test_atol_must_be_a_finite_number_at_least_0(atol, words):
    G = nx.path_graph(1)
    nx.set_node_attributes(G, {0: np.array([1.0])}, 'label')
    with pytest.raises(InputError, match=words):
        is_label_isomorphic(G, G, atol=atol)
    H = nx.path_graph(1)
    nx.set_node_attributes(H, {0: np.array([1.05])}, 'label')
    assert is_label_isomorphic(G, H, atol=np.float32(0.1))


def one_edge(a, b):
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: a, 1: b}, 'label')
    return G


def test_tolerance_is_absolute_not_relative_to_the_label_size():
    G = one_edge(np.array([100.0]), np.array([200.0]))
    H = one_edge(np.array([100.5]), np.array([200.0]))
    assert not is_label_isomorphic(G, H, atol=0.1)    # 0.5 apart: more than 0.1
    assert is_label_isomorphic(G, H, atol=0.5)


def test_numeric_labels_without_tolerance_compare_exactly():
    G = one_edge(np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    H = one_edge(np.array([1.0, 2.0 + 1e-12]), np.array([3.0, 4.0]))
    assert is_label_isomorphic(G, G.copy())
    assert not is_label_isomorphic(G, H)
    assert is_label_isomorphic(G, H, atol=1e-9)


def test_array_labels_of_different_lengths_never_match():
    # [1] would broadcast against [1, 1]; a fingerprint of another length differs
    G = one_edge(np.array([1.0]), np.array([2.0]))
    H = one_edge(np.array([1.0, 1.0]), np.array([2.0]))
    assert not is_label_isomorphic(G, H)
    assert not is_label_isomorphic(G, H, atol=0.5)


def test_non_numeric_array_labels_compare_element_by_element():
    G = one_edge(np.array(['a', 'b']), np.array(['c', 'd']))
    H = one_edge(np.array(['a', 'x']), np.array(['c', 'd']))
    assert is_label_isomorphic(G, G.copy())
    assert not is_label_isomorphic(G, H)


@pytest.mark.parametrize('first, second', [(nx.DiGraph, nx.Graph), (nx.Graph, nx.DiGraph),
                                           (nx.MultiDiGraph, nx.MultiGraph)])
def test_a_directed_and_an_undirected_graph_are_an_input_error(first, second):
    # was: networkx's NetworkXError ("not of the same type") when the sizes agree
    A, B = first([(0, 1), (1, 2)]), second([(0, 1), (1, 2)])
    for G in (A, B):
        nx.set_node_attributes(G, 'x', 'label')
    for compare in (is_label_isomorphic, structure_isomorphic):
        with pytest.raises(InputError, match='directed graph with a(n)? .*directed one'):
            compare(A, B)
    A.add_edge(2, 3)                          # the sizes differ: still the caller's mix-up
    A.nodes[3]['label'] = 'x'
    with pytest.raises(InputError, match='directed'):
        is_label_isomorphic(A, B)
    assert is_label_isomorphic(A, A.copy()) and structure_isomorphic(B, B.copy())


def test_a_multigraph_still_compares_with_a_graph():
    A = nx.path_graph(3)
    nx.set_node_attributes(A, 'x', 'label')
    assert is_label_isomorphic(nx.MultiGraph(A), A) and structure_isomorphic(nx.MultiGraph(A), A)


def test_tuple_labels_compare_with_equality_also_with_a_tolerance():
    # numpy reads (1, 'a') as the strings ('1', 'a'), and cannot read (1, (2, 3)) at all
    G = one_edge((1, 'a'), (1, (2, 3)))
    assert is_label_isomorphic(G, G.copy(), atol=0.1)
    assert not is_label_isomorphic(G, one_edge(('1', 'a'), (1, (2, 3))), atol=0.1)
    assert not is_label_isomorphic(G, one_edge(np.array([1.0]), np.array([2.0])))
    assert not is_label_isomorphic(G, one_edge(np.array([1.0]), np.array([2.0])), atol=0.1)
