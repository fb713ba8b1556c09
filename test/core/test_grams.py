"""Tests of topomap_ros.core.grams."""

import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from topomap_ros.core import grams as grams_mod
from topomap_ros.core.errors import InputError, TooManyWalks
from topomap_ros.core.grams import (
    Grams, check_n, count_grams, count_walks, gram_array, gram_length, grams_of_graph,
    grams_of_history, history_windows, walk_array, walks_of_adjacency)

# Paper, Table 1: the history and the 3-grams printed next to it.
TABLE1_HISTORY = list('ABCAEDABEACBEDABC')
TABLE1_GRAMS = {tuple(g) for g in (
    'ABA ABC EBA ADA EDA BAB DAB BCB ACB BEB DEB BEA CBC CBE CAC CAE DAD DED '
    'AED EBE EDE EAE ACA AEA').split()}


def labelled(edges, labels):
    G = nx.Graph()
    G.add_nodes_from((v, {'label': lab}) for v, lab in labels.items())
    G.add_edges_from(edges)
    return G


def brute_grams(G, n):
    """Reference: every vertex sequence of length n checked for adjacency."""
    nodes = list(G.nodes)
    out = set()
    for seq in itertools.product(nodes, repeat=n):
        if all(G.has_edge(a, b) for a, b in zip(seq, seq[1:])):
            out.add(tuple(G.nodes[v]['label'] for v in seq))
    return out


def random_labelled(seed, nv=6, p=0.4, k=3):
    rng = np.random.default_rng(seed)
    G = nx.gnp_random_graph(nv, p, seed=int(rng.integers(1 << 30)))
    for v in G:
        G.nodes[v]['label'] = 'ABCDEFG'[int(rng.integers(k))]
    return G


@st.composite
def small_graphs(draw):
    nv = draw(st.integers(1, 6))
    pairs = [(a, b) for a in range(nv) for b in range(a + 1, nv)]
    edges = draw(st.lists(st.sampled_from(pairs), unique=True)) if pairs else []
    k = draw(st.integers(1, 4))
    labels = {v: draw(st.sampled_from('ABCD'[:k])) for v in range(nv)}
    return labelled(edges, labels)


class TestCheckN:
    @pytest.mark.parametrize('n', [1, 3, 5, 11, np.int64(7)])
    def test_valid(self, n):
        assert check_n(n) == int(n)

    @pytest.mark.parametrize('n', [0, -1, 2, 4, 3.0, '3', True, None])
    def test_invalid(self, n):
        with pytest.raises(InputError):
            check_n(n)


class TestGramLength:
    def test_common_length(self):
        assert gram_length({('A', 'B', 'C'), ('C', 'B', 'A')}) == 3

    @pytest.mark.parametrize('grams', [set(), {('A',), ('A', 'B', 'A')}, {'ABC'}, {()}])
    def test_bad(self, grams):
        with pytest.raises(InputError):
            gram_length(grams)


class TestHistory:
    def test_table1_history(self):
        grams = grams_of_history(TABLE1_HISTORY, 3)
        # 15 slices, 12 distinct ones.
        assert grams == {tuple(g) for g in (
            'ABC BCA CAE AED EDA DAB ABE BEA EAC ACB CBE BED').split()}
        # Table 1 prints the 3-grams of the map graph (with U-turns such as A-B-A),
        # not those of this particular history: they differ both ways.
        assert len(TABLE1_GRAMS) == 24
        assert grams - TABLE1_GRAMS == {('A', 'B', 'E'), ('B', 'C', 'A'),
                                        ('B', 'E', 'D'), ('E', 'A', 'C')}
        assert ('A', 'B', 'A') in TABLE1_GRAMS - grams

    def test_at_most_m_minus_n_plus_one(self):
        h = list('ABABABCD')
        assert len(grams_of_history(h, 5)) <= len(h) - 5 + 1
        assert grams_of_history(h, 1) == {('A',), ('B',), ('C',), ('D',)}

    def test_too_short(self):
        with pytest.raises(InputError):
            grams_of_history(['A', 'B'], 3)

    def test_bad_n(self):
        with pytest.raises(InputError):
            grams_of_history(list('ABCD'), 2)

    def test_windows(self):
        h = np.arange(12, dtype=float).reshape(6, 2)
        w = history_windows(h, 3)
        assert w.shape == (4, 3, 2)
        assert np.array_equal(w[1], h[1:4])
        assert history_windows(np.arange(5.0), 5).shape == (1, 5, 1)
        with pytest.raises(InputError):
            history_windows(h, 7)

    @pytest.mark.parametrize('history', [
        [1.0, float('nan'), 1.0, float('nan'), 1.0],   # gave two distinct (nan,) grams
        np.array([1.0, np.nan, 1.0, np.nan, 1.0]),
        ['A', np.float64('nan'), 'A'],
        np.array(['A', float('nan'), 'A'], dtype=object),
    ])
    def test_nan_labels_are_refused(self, history):
        with pytest.raises(InputError, match='NaN label'):
            grams_of_history(history, 1)

    @pytest.mark.parametrize('history', [None, 5])
    def test_a_history_must_be_a_sequence(self, history):
        with pytest.raises(InputError, match='sequence of labels'):   # was a TypeError
            grams_of_history(history, 1)

    @pytest.mark.parametrize('history, words', [
        ([[np.nan], [1.0]], 'NaN or infinite'),             # NaN windows were returned
        ([[1.0], [np.inf]], 'NaN or infinite'),
        (np.zeros((3, 0)), r'D >= 1'),                      # windows of shape (3, 1, 0)
        ([[1.0, 2.0], [1.0]], 'rows of equal length'),      # numpy's ValueError
        ([['a'], ['b']], 'array of numbers'),
    ])
    def test_windows_refuse_bad_histories(self, history, words):
        with pytest.raises(InputError, match=words):
            history_windows(history, 1)


class TestGraph:
    def test_edge_has_uturn_grams(self):
        G = labelled([(0, 1)], {0: 'A', 1: 'B'})
        assert grams_of_graph(G, 3) == {('A', 'B', 'A'), ('B', 'A', 'B')}
        assert grams_of_graph(G, 1) == {('A',), ('B',)}

    def test_isolated_vertex(self):
        G = labelled([], {0: 'A'})
        assert grams_of_graph(G, 1) == {('A',)}
        assert grams_of_graph(G, 3) == set()
        assert walk_array(G, 3).shape == (0, 3)

    def test_empty_graph(self):
        assert grams_of_graph(nx.Graph(), 3) == set()
        assert count_grams(nx.Graph(), 3) == 0

    def test_dispatch(self):
        G = labelled([(0, 1)], {0: 'A', 1: 'B'})
        assert Grams(G, 3) == grams_of_graph(G, 3)
        assert Grams('ABA', 3) == {('A', 'B', 'A')}

    def test_unlabelled_node(self):
        G = nx.path_graph(3)
        with pytest.raises(InputError):
            grams_of_graph(G, 3)

    def test_unhashable_labels(self):
        G = labelled([(0, 1)], {0: np.zeros(2), 1: np.ones(2)})
        with pytest.raises(InputError):
            grams_of_graph(G, 3)
        # walk_array does not look at labels
        assert walk_array(G, 3).tolist() == [[0, 1, 0], [1, 0, 1]]

    @pytest.mark.parametrize('seed', range(12))
    @pytest.mark.parametrize('n', [1, 3, 5])
    def test_matches_brute_force(self, seed, n):
        G = random_labelled(seed)
        assert grams_of_graph(G, n) == brute_grams(G, n)

    def test_unique_labels_count_equals_walks(self):
        G = nx.grid_2d_graph(4, 4)
        nx.set_node_attributes(G, {v: str(v) for v in G}, 'label')
        A = nx.to_numpy_array(G, nodelist=list(G))
        walks = int(np.ones(16) @ np.linalg.matrix_power(A, 4) @ np.ones(16))
        assert len(walk_array(G, 5)) == walks
        assert len(grams_of_graph(G, 5)) == walks

    def test_walk_array_rows_are_walks(self):
        G = random_labelled(3, nv=7, p=0.5)
        nodes = list(G)
        W = walk_array(G, 5)
        assert len({tuple(r) for r in W.tolist()}) == len(W)
        for row in W.tolist():
            assert all(G.has_edge(nodes[a], nodes[b]) for a, b in zip(row, row[1:]))
        # a custom node order permutes the indices
        order = nodes[::-1]
        W2 = walk_array(G, 5, nodes=order)
        assert {tuple(order[i] for i in r) for r in W2.tolist()} == \
            {tuple(nodes[i] for i in r) for r in W.tolist()}
        with pytest.raises(InputError):
            walk_array(G, 5, nodes=nodes[:-1])

    def test_gram_array_codes(self):
        G = random_labelled(5, nv=7, p=0.5)
        rows, labels = gram_array(G, 5)
        assert {tuple(labels[i] for i in r) for r in rows.tolist()} == grams_of_graph(G, 5)
        assert len({tuple(r) for r in rows.tolist()}) == len(rows)

    def test_long_grams_with_aliases(self):
        # 11 ** 11 walks prefixes: ids stay dense, no base ** n codes are formed
        G = nx.cycle_graph(12)
        nx.set_node_attributes(G, {v: f'x{v % 11}' for v in G}, 'label')
        ref = {tuple(G.nodes[v]['label'] for v in w) for w in walk_array(G, 11).tolist()}
        assert grams_of_graph(G, 11) == ref
        assert count_grams(G, 11) == len(ref)

    @pytest.mark.parametrize('seed', range(6))
    def test_walks_of_adjacency_is_walk_array_of_the_matrix(self, seed):
        G = random_labelled(seed, nv=8, p=0.35)
        A = nx.to_numpy_array(G, nodelist=list(G), dtype=bool)
        for n in (1, 3, 5):
            assert np.array_equal(walks_of_adjacency(A, n), walk_array(G, n))
        assert walks_of_adjacency(np.zeros((0, 0), dtype=bool), 3).shape == (0, 3)
        assert walks_of_adjacency(np.zeros((2, 2), dtype=bool), 3).shape == (0, 3)

    def test_listings_past_the_limit_raise_before_allocating(self):
        # 5 x 5 grid: 64 million walks of 13 vertices (gigabytes as rows), 5.4 million of
        # 11; with unique labels each is a gram, so both listings refuse at level 11
        G = nx.convert_node_labels_to_integers(nx.grid_2d_graph(5, 5))
        nx.set_node_attributes(G, {v: f'p{v}' for v in G}, 'label')
        A = nx.to_numpy_array(G)
        for listing in (walk_array, lambda g, n: gram_array(g, n)[0]):
            with pytest.raises(TooManyWalks, match='more than 2e[+]06 walks of 11 vertices'):
                listing(G, 13)
            assert len(listing(G, 9)) == count_walks(A, 9) == 447_228   # under: listed
        # aliased: the limit counts distinct (label prefix, end vertex) pairs, not walks
        nx.set_node_attributes(G, {v: 'AB'[v % 2] for v in G}, 'label')
        assert len(gram_array(G, 13)[0]) == count_grams(G, 13)

    def test_limit_is_the_module_constant(self, monkeypatch):
        G = nx.cycle_graph(6)
        nx.set_node_attributes(G, {v: 'ABC'[v % 3] for v in G}, 'label')
        monkeypatch.setattr(grams_mod, 'MAX_WALKS', 23)   # 6 * 2 ** 2 = 24 walks of 3
        with pytest.raises(TooManyWalks):
            walk_array(G, 3)
        with pytest.raises(TooManyWalks):   # no two walks share labels and end vertex
            gram_array(G, 3)
        monkeypatch.setattr(grams_mod, 'MAX_WALKS', 24)
        assert len(walk_array(G, 3)) == 24
        rows, labels = gram_array(G, 3)
        assert {tuple(labels[i] for i in r) for r in rows.tolist()} == brute_grams(G, 3)

    def test_self_loop(self):
        G = labelled([(0, 0), (0, 1)], {0: 'A', 1: 'B'})
        assert grams_of_graph(G, 3) == brute_grams(G, 3)
        assert count_grams(G, 3) == len(brute_grams(G, 3))

    @settings(max_examples=40, deadline=None)
    @given(small_graphs(), st.sampled_from([1, 3, 5]))
    def test_property_brute_force_and_count(self, G, n):
        ref = brute_grams(G, n)
        assert grams_of_graph(G, n) == ref
        assert count_grams(G, n) == len(ref)
        # grams of a graph are closed under reversal (walks are undirected)
        assert {g[::-1] for g in ref} == ref


def test_nan_graph_labels_are_refused():
    G = labelled([(0, 1), (1, 2)], {0: float('nan'), 1: 1.0, 2: float('nan')})
    for grams_of in (grams_of_graph, gram_array, count_grams):   # two NaN labels before
        with pytest.raises(InputError, match='NaN label'):
            grams_of(G, 3)


class TestCountGrams:
    @pytest.mark.parametrize('seed', range(8))
    @pytest.mark.parametrize('n', [1, 3, 5, 7])
    def test_equals_enumeration(self, seed, n):
        G = random_labelled(seed, nv=8, p=0.35, k=3)
        assert count_grams(G, n) == len(grams_of_graph(G, n))

    def test_grid_unique_labels(self):
        G = nx.grid_2d_graph(5, 5)
        nx.set_node_attributes(G, {v: str(v) for v in G}, 'label')
        A = nx.to_numpy_array(G, nodelist=list(G))
        for n in (3, 7, 11):
            walks = int(round(np.ones(25) @ np.linalg.matrix_power(A, n - 1) @ np.ones(25)))
            assert count_grams(G, n) == walks

    def test_aliased_grid_matches(self):
        rng = np.random.default_rng(7)
        G = nx.grid_2d_graph(6, 6)
        nx.set_node_attributes(G, {v: f'L{rng.integers(18)}' for v in G}, 'label')
        for n in (3, 5, 7):
            assert count_grams(G, n) == len(grams_of_graph(G, n))

    def test_bad_n(self):
        with pytest.raises(InputError):
            count_grams(nx.path_graph(2), 4)


def test_walk_rows_are_lexicographic_whatever_the_edge_insertion_order():
    # networkx keeps neighbours in insertion order: node 0 lists 2 before 1 here
    G = nx.Graph()
    G.add_nodes_from([0, 1, 2])
    G.add_edges_from([(0, 2), (0, 1), (2, 1)])
    assert list(G.adj[0]) == [2, 1]
    for n in (3, 5):
        rows = walk_array(G, n).tolist()
        assert rows == sorted(rows)
        A = nx.to_numpy_array(G, nodelist=[0, 1, 2], dtype=bool)
        assert walks_of_adjacency(A, n).tolist() == rows


def test_a_node_order_that_repeats_a_node_is_refused():
    # same set of nodes as the graph, but one of them twice
    G = labelled([(0, 1), (1, 2)], {0: 'A', 1: 'B', 2: 'C'})
    with pytest.raises(InputError, match='exactly once'):
        walk_array(G, 3, nodes=[0, 1, 2, 2])


def test_count_walks_of_a_huge_n_is_infinite_not_nan():
    # the triangle has 3 * 2 ** (n - 1) walks of n vertices; at n = 2000 that
    # overflows a float, and the zero diagonal must not turn inf into NaN (0 * inf)
    K3 = ~np.eye(3, dtype=bool)
    assert count_walks(K3, 5) == 3 * 2 ** 4
    assert count_walks(K3, 2000) == float('inf')


@pytest.mark.timeout(30)
def test_a_huge_n_is_answered_at_once_not_after_a_huge_power():
    # K ** n of a huge n is an integer of a billion digits (the bound of check_walk_count
    # took minutes), and a map whose walks do not grow (single edges, or a directed chain
    # with a loop: n walks) would take n steps one by one
    n = 10 ** 9 + 1
    path = nx.to_numpy_array(nx.path_graph(5), dtype=bool)
    with pytest.raises(TooManyWalks, match='inf walks'):
        walks_of_adjacency(path, n)
    assert count_walks(np.array([[0, 1], [1, 0]], dtype=bool), n) == 2
    assert count_walks(np.array([[1, 1], [0, 1]], dtype=bool), n) == n + 1
    assert count_walks(np.array([[1, 1], [0, 1]], dtype=bool), 5000) == 5001
    assert count_walks(np.array([[0, 1], [0, 0]], dtype=bool), n) == 0
