"""Tests of topomap_ros.core.consistency."""

import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from topomap_ros.core.consistency import (
    gram_distance_matrix, grams_within, hausdorff_distance, is_consistent, new_walk_grams,
    walk_label_sequences)
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import grams_of_graph


def labelled(edges, labels):
    G = nx.Graph()
    G.add_nodes_from((v, {'label': lab}) for v, lab in labels.items())
    G.add_edges_from(edges)
    return G


def random_labelled(seed, nv=7, p=0.35, k=3):
    rng = np.random.default_rng(seed)
    G = nx.gnp_random_graph(nv, p, seed=int(rng.integers(1 << 30)))
    for v in G:
        G.nodes[v]['label'] = 'ABCD'[int(rng.integers(k))]
    return G


def brute_walks(G, n):
    nodes = list(G.nodes)
    for seq in itertools.product(nodes, repeat=n):
        if all(G.has_edge(a, b) for a, b in zip(seq, seq[1:])):
            yield seq


def labels_of(G, seq):
    return tuple(G.nodes[v]['label'] for v in seq)


@st.composite
def graph_and_edge(draw):
    nv = draw(st.integers(2, 6))
    pairs = [(a, b) for a in range(nv) for b in range(a + 1, nv)]
    edges = draw(st.lists(st.sampled_from(pairs), min_size=1, unique=True))
    labels = {v: draw(st.sampled_from('ABC')) for v in range(nv)}
    e = draw(st.sampled_from(edges))
    return labelled(edges, labels), e


PATH_ABC = labelled([(0, 1), (1, 2)], {0: 'A', 1: 'B', 2: 'C'})


class TestConsistency:
    def test_own_grams(self):
        for seed in range(5):
            G = random_labelled(seed)
            for n in (1, 3, 5):
                gamma = grams_of_graph(G, n)
                if gamma:
                    assert is_consistent(G, gamma, n) and grams_within(G, gamma, n)

    def test_extra_and_missing(self):
        gamma = grams_of_graph(PATH_ABC, 3)
        assert not is_consistent(PATH_ABC, gamma | {('C', 'C', 'C')}, 3)
        assert grams_within(PATH_ABC, gamma | {('C', 'C', 'C')}, 3)
        smaller = gamma - {('A', 'B', 'C')}
        assert not is_consistent(PATH_ABC, smaller, 3)
        assert not grams_within(PATH_ABC, smaller, 3)

    def test_fig1c_style_difference(self):
        # 1-consistent graphs that 3-grams tell apart (paper, Figure 1 discussion)
        G = labelled([(0, 1), (1, 2)], {0: 'C', 1: 'A', 2: 'D'})
        H = labelled([(0, 1), (2, 3)], {0: 'C', 1: 'A', 2: 'A', 3: 'D'})
        assert is_consistent(H, grams_of_graph(G, 1), 1)
        assert not is_consistent(H, grams_of_graph(G, 3), 3)
        assert ('C', 'A', 'D') in grams_of_graph(G, 3) - grams_of_graph(H, 3)

    @pytest.mark.parametrize('gamma, n', [
        (set(), 3), ({('A', 'B', 'A'), ('A',)}, 3), ({('A', 'B', 'A')}, 5),
        ({('A', 'B', 'A')}, 2), ({('A', 'B', 'A')}, 0)])
    def test_bad_input(self, gamma, n):
        with pytest.raises(InputError):
            is_consistent(PATH_ABC, gamma, n)
        with pytest.raises(InputError):
            grams_within(PATH_ABC, gamma, n)


class TestIncremental:
    def test_example(self):
        assert new_walk_grams(PATH_ABC, (1, 2), 3) == {
            ('A', 'B', 'C'), ('C', 'B', 'A'), ('B', 'C', 'B'), ('C', 'B', 'C')}
        assert new_walk_grams(PATH_ABC, (2, 1), 3) == new_walk_grams(PATH_ABC, (1, 2), 3)

    @pytest.mark.parametrize('seed', range(8))
    @pytest.mark.parametrize('n', [3, 5])
    def test_edge_matches_brute_force(self, seed, n):
        G = random_labelled(seed)
        for u, v in list(G.edges)[:4]:
            ref = {labels_of(G, w) for w in brute_walks(G, n)
                   if any({a, b} == {u, v} for a, b in zip(w, w[1:]))}
            assert new_walk_grams(G, (u, v), n) == ref
            H = G.copy()
            H.remove_edge(u, v)
            assert grams_of_graph(H, n) | ref == grams_of_graph(G, n)

    @pytest.mark.parametrize('seed', range(5))
    def test_vertex_matches_brute_force(self, seed):
        G = random_labelled(seed)
        for x in list(G)[:3]:
            ref = {labels_of(G, w) for w in brute_walks(G, 5) if x in w}
            got = new_walk_grams(G, x, 5)
            if G.degree(x) == 0:
                assert got == set() and ref == set()
            else:
                assert got == ref
        assert new_walk_grams(labelled([], {0: 'A'}), 0, 1) == {('A',)}

    def test_tuple_nodes_are_nodes(self):
        G = nx.grid_2d_graph(2, 2)
        nx.set_node_attributes(G, {v: str(v) for v in G}, 'label')
        grams = new_walk_grams(G, (0, 0), 3)
        assert all('(0, 0)' in g for g in grams)
        edge = new_walk_grams(G, ((0, 0), (0, 1)), 3)
        assert ('(0, 0)', '(0, 1)', '(1, 1)') in edge

    def test_not_an_edge(self):
        with pytest.raises(InputError):
            new_walk_grams(PATH_ABC, (0, 2), 3)
        with pytest.raises(InputError):
            new_walk_grams(PATH_ABC, 'x', 3)

    def test_walk_label_sequences(self):
        assert walk_label_sequences(PATH_ABC, 0, 3) == {('A', 'B', 'A'), ('A', 'B', 'C')}
        assert walk_label_sequences(PATH_ABC, 1, 2) == {('B', 'A'), ('B', 'C')}

    @settings(max_examples=40, deadline=None)
    @given(graph_and_edge(), st.sampled_from([3, 5]))
    def test_property_adding_an_edge(self, ge, n):
        G, e = ge
        H = G.copy()
        H.remove_edge(*e)
        assert grams_of_graph(H, n) | new_walk_grams(G, e, n) == grams_of_graph(G, n)
        assert new_walk_grams(G, e, n) <= grams_of_graph(G, n)


def hausdorff_reference(A, B, dist):
    d = lambda a, b: max(dist(a[k], b[k]) for k in range(len(a)))  # noqa: E731
    return max(max(min(d(a, b) for b in B) for a in A),
               max(min(d(b, a) for a in A) for b in B))


class TestHausdorff:
    @pytest.mark.parametrize('seed', range(4))
    def test_matches_reference(self, seed):
        rng = np.random.default_rng(seed)
        A = rng.random((7, 5, 3))
        B = rng.random((11, 5, 3))
        ref = hausdorff_reference(A, B, lambda x, y: np.abs(x - y).max())
        assert np.isclose(hausdorff_distance(A, B), ref)
        assert np.isclose(hausdorff_distance(B, A), ref)
        assert np.isclose(hausdorff_distance(A, B, chunk=20), ref)
        M = gram_distance_matrix(A, B)
        assert M.shape == (7, 11)
        assert np.isclose(M[2, 3], np.abs(A[2] - B[3]).max())

    def test_custom_distance(self):
        rng = np.random.default_rng(9)
        A = rng.random((6, 3, 4))
        B = rng.random((5, 3, 4))

        def euclid(x, y):
            return np.sqrt(((x - y) ** 2).sum(axis=-1))
        ref = hausdorff_reference(A, B, lambda x, y: np.sqrt(((x - y) ** 2).sum()))
        assert np.isclose(hausdorff_distance(A, B, distance=euclid), ref)
        assert np.isclose(hausdorff_distance(A, B, distance=euclid, chunk=13), ref)

    def test_identity_subset_and_1d(self):
        A = np.array([[1.0, 2.0, 1.0], [2.0, 1.0, 2.0]])  # (a, n): D = 1
        assert hausdorff_distance(A, A) == 0.0
        assert hausdorff_distance(A, A[:1]) == 1.0
        assert hausdorff_distance(A, A[:, :, None] + 0.25) == 0.25

    def test_bad_input(self):
        A = np.zeros((2, 3, 1))
        with pytest.raises(InputError):
            hausdorff_distance(A, np.zeros((2, 5, 1)))
        with pytest.raises(InputError):
            hausdorff_distance(A, np.zeros((0, 3, 1)))
        with pytest.raises(InputError):
            hausdorff_distance(A, np.full((1, 3, 1), np.nan))
        with pytest.raises(InputError):
            hausdorff_distance(A, np.zeros(3))
        with pytest.raises(InputError):
            hausdorff_distance(A, A, distance=lambda x, y: np.abs(x - y))  # keeps D

    def test_a_distance_returning_nan_is_refused_not_read_as_zero(self):
        A = np.array([[[0.0], [1.0], [0.0]]])
        B = np.array([[[5.0], [5.0], [5.0]]])

        def nan_distance(x, y):
            return np.full(np.broadcast_shapes(x.shape, y.shape)[:-1], np.nan)
        assert hausdorff_distance(A, B) == 5.0
        with pytest.raises(InputError, match='NaN or infinite'):   # was 0.0: "identical"
            hausdorff_distance(A, B, distance=nan_distance)
        with pytest.raises(InputError, match='NaN or infinite'):
            gram_distance_matrix(A, B, distance=nan_distance)

    @pytest.mark.parametrize('measure', [hausdorff_distance, gram_distance_matrix])
    @pytest.mark.parametrize('A, B, kw, words', [
        (np.zeros((1, 3, 0)), np.zeros((2, 3, 0)), {}, 'D >= 1'),      # reshape ValueError
        (np.zeros((1, 0, 2)), np.zeros((2, 0, 2)), {}, 'n >= 1'),
        ([[[0.0], [1.0]], [[0.0]]], np.zeros((1, 2, 1)), {}, 'rows of equal length'),
        (np.zeros((1, 3, 1)), np.zeros((1, 3, 1)), {'chunk': None}, 'chunk must be an integer'),
        (np.zeros((1, 3, 1)), np.zeros((1, 3, 1)), {'chunk': 2.5}, 'chunk must be an integer'),
    ])
    def test_empty_ragged_and_bad_chunk_are_input_errors(self, measure, A, B, kw, words):
        with pytest.raises(InputError, match=words):
            measure(A, B, **kw)


def test_maps_must_be_undirected_and_walk_inputs_are_checked():
    D = nx.DiGraph([(0, 1), (1, 2)])
    nx.set_node_attributes(D, dict(zip(D, 'ABC')), 'label')
    with pytest.raises(InputError, match='undirected'):   # was True, for directed walks
        is_consistent(D, {('A', 'B', 'C')}, 3)
    with pytest.raises(InputError, match='undirected'):
        walk_label_sequences(D, 0, 3)
    P = nx.path_graph(3)
    with pytest.raises(InputError, match="node 0 has no 'label'"):
        walk_label_sequences(P, 0, 2)
    with pytest.raises(InputError, match="node 0 has no 'label'"):
        new_walk_grams(P, 0, 3)
    nx.set_node_attributes(P, dict(zip(P, 'ABA')), 'label')
    with pytest.raises(InputError, match='start 9 is not a node'):
        walk_label_sequences(P, 9, 3)
    with pytest.raises(InputError, match='k must be an integer >= 1'):
        walk_label_sequences(P, 0, 2.5)


def test_is_consistent_takes_grams_as_lists():
    P = nx.path_graph(2)
    nx.set_node_attributes(P, {0: 'A', 1: 'B'}, 'label')
    assert is_consistent(P, [['A', 'B', 'A'], ['B', 'A', 'B']], 3)   # was a TypeError
    assert grams_within(P, [['A', 'B', 'A'], ['B', 'A', 'B'], ['A', 'A', 'A']], 3)
    with pytest.raises(InputError, match='iterable of grams'):
        is_consistent(P, [[['A'], 'B', 'A']], 3)



def test_nan_labels_in_gamma_are_refused():
    P = nx.path_graph(2)
    nx.set_node_attributes(P, {0: 1.0, 1: 2.0}, 'label')
    nan = float('nan')
    for check in (is_consistent, grams_within):
        with pytest.raises(InputError, match='NaN label'):   # was False: a NaN gram
            check(P, {(1.0, 2.0, 1.0), (2.0, 1.0, 2.0), (nan, 1.0, nan)}, 3)
    P.nodes[0]['label'] = nan
    with pytest.raises(InputError, match='NaN label'):
        is_consistent(P, {(1.0, 2.0, 1.0)}, 3)
