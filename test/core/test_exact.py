"""Tests of topomap_ros.core.exact (smallest n-consistent map by SAT)."""

import itertools

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import exact as exact_module
from topomap_ros.core.environments import grid_environment, history_of, random_traversal
from topomap_ros.core.errors import InputError
from topomap_ros.core.exact import (
    ExactResult, gram_lower_bound, identifiable, solve_exact, solve_exact_history)
from topomap_ros.core.grams import grams_of_graph, grams_of_history
from topomap_ros.core.isomorphism import is_label_isomorphic

# Paper, Table 1 / Fig. 1(b): history, printed 3-grams, environment (aliases 1 and 4).
TABLE1_HISTORY = list('ABCAEDABEACBEDABC')
TABLE1_GRAMS = {tuple(g) for g in (
    'ABA ABC EBA ADA EDA BAB DAB BCB ACB BEB DEB BEA CBC CBE CAC CAE DAD DED '
    'AED EBE EDE EAE ACA AEA').split()}
FIG1B_LABELS = {1: 'A', 2: 'B', 3: 'C', 4: 'A', 5: 'E', 6: 'D'}
FIG1B_EDGES = [(1, 2), (1, 6), (4, 3), (4, 5), (2, 3), (2, 5), (6, 5)]


def labelled(edges, labels):
    G = nx.Graph()
    G.add_nodes_from((v, {'label': lab}) for v, lab in labels.items())
    G.add_edges_from(edges)
    return G


def path(labels):
    return labelled(zip(range(len(labels) - 1), range(1, len(labels))), dict(enumerate(labels)))


def cycle(labels):
    k = len(labels)
    return labelled([(i, (i + 1) % k) for i in range(k)], dict(enumerate(labels)))


def consistent_maps(labels, k, gamma, n, connected=True):
    """Brute force: every graph on k vertices (using all labels) with Grams == gamma."""
    pairs = list(itertools.combinations(range(k), 2))
    out = []
    for lab in itertools.combinations_with_replacement(sorted(labels), k):
        if set(lab) != set(labels):
            continue
        for mask in range(1 << len(pairs)):
            G = labelled([p for b, p in enumerate(pairs) if mask >> b & 1], dict(enumerate(lab)))
            if connected and not nx.is_connected(G):
                continue
            if grams_of_graph(G, n) == gamma:
                out.append(G)
    return out


def iso_classes(graphs):
    classes = []
    for G in graphs:
        if not any(is_label_isomorphic(G, C) for C in classes):
            classes.append(G)
    return classes


def random_connected(rng, nv, n_labels):
    while True:
        G = nx.gnp_random_graph(nv, float(rng.uniform(0.3, 0.8)), seed=int(rng.integers(1 << 30)))
        if nx.is_connected(G):
            break
    nx.set_node_attributes(G, {v: 'ABC'[int(rng.integers(n_labels))] for v in G}, 'label')
    return G


def check_result(res, gamma, n, connected=True):
    assert isinstance(res, ExactResult)
    assert res.status == 'optimal'
    assert res.lower_bound == res.size == res.graph.number_of_nodes()
    assert grams_of_graph(res.graph, n) == gamma
    if connected:
        assert nx.is_connected(res.graph)
    assert res.seconds >= 0 and res.sat_calls >= 1


# --- hand-checked cases -------------------------------------------------------

def test_path_abc_is_its_own_unique_minimum():
    G = path('ABC')
    gamma = grams_of_graph(G, 3)
    res = solve_exact(gamma, 3)
    check_result(res, gamma, 3)
    assert res.size == 3 and res.unique is True
    assert is_label_isomorphic(res.graph, G)
    assert identifiable(G, 3) is True


def test_docstring_example_single_edge():
    res = solve_exact({('A', 'B', 'A'), ('B', 'A', 'B')}, 3)
    assert (res.status, res.size, res.unique) == ('optimal', 2, True)
    assert sorted(d['label'] for _, d in res.graph.nodes(data=True)) == ['A', 'B']
    assert res.graph.number_of_edges() == 1


def test_paper_fig1_grams_give_fig1b_map():
    G = labelled(FIG1B_EDGES, FIG1B_LABELS)
    # Table 1 prints some grams in one direction only; with reversals it is Grams(Fig. 1b).
    gamma = TABLE1_GRAMS | {g[::-1] for g in TABLE1_GRAMS}
    assert gamma == grams_of_graph(G, 3)
    assert solve_exact(TABLE1_GRAMS, 3).status == 'infeasible'
    res = solve_exact(gamma, 3)
    check_result(res, gamma, 3)
    assert res.size == 6 and res.unique is True
    assert is_label_isomorphic(res.graph, G)
    # the two aliases are told apart by their neighbourhoods: 2 vertices labelled A
    assert res.label_lower_bounds == {'A': 2, 'B': 1, 'C': 1, 'D': 1, 'E': 1}


def test_history_wrapper():
    G = labelled(FIG1B_EDGES, FIG1B_LABELS)
    # The 17-step history of Table 1 has no U-turns, so no map reproduces exactly its grams.
    assert solve_exact_history(TABLE1_HISTORY, 3).status == 'infeasible'
    # A long random traversal (U-turns allowed) collects every 5-gram of the environment.
    history = history_of(G, random_traversal(G, 3000, seed=4))
    assert grams_of_history(history, 5) == grams_of_graph(G, 5)
    res = solve_exact_history(history, 5)
    assert res.status == 'optimal' and res.unique is True
    assert is_label_isomorphic(res.graph, G)


def test_fig1_with_1grams_collapses_to_one_vertex_per_label():
    G = labelled(FIG1B_EDGES, FIG1B_LABELS)
    res = solve_exact(grams_of_graph(G, 1), 1)
    assert res.status == 'optimal' and res.size == 5
    assert nx.is_connected(res.graph)
    assert res.unique is False  # 1-grams say nothing about edges
    assert identifiable(G, 1) is False


@pytest.mark.parametrize('labels, connected, minimize_edges, unique, edges', [
    ('AB', True, False, True, 1),
    ('ABC', True, False, False, 2),       # path or triangle (or another path)
    ('ABC', True, True, False, 2),        # trees with different centres
    ('AB', False, False, False, 0),       # with or without the edge
    ('ABC', False, True, True, 0),        # edgeless is the only edge-minimal map
])
def test_1grams(labels, connected, minimize_edges, unique, edges):
    gamma = {(x,) for x in labels}
    res = solve_exact(gamma, 1, connected=connected, minimize_edges=minimize_edges)
    assert res.status == 'optimal' and res.size == len(labels)
    assert res.unique is unique and res.graph.number_of_edges() == edges
    assert grams_of_graph(res.graph, 1) == gamma
    if not unique:
        assert grams_of_graph(res.alternative, 1) == gamma
        assert not is_label_isomorphic(res.graph, res.alternative)
        # the alternative is a second answer to the same question, not any other map
        assert res.alternative.number_of_nodes() == len(labels)
        assert nx.is_connected(res.alternative) or not connected
        if minimize_edges:
            assert res.alternative.number_of_edges() == edges


def test_1grams_without_the_unique_check_say_unchecked():
    res = solve_exact({('A',), ('B',), ('C',)}, 1, check_unique=False)
    assert res.status == 'optimal' and res.size == 3
    assert res.unique is None and res.alternative is None      # was False and a graph


def test_integer_labels_and_solvers():
    G = labelled([(0, 1), (1, 2), (2, 3), (3, 0), (0, 4)], {0: 7, 1: 3, 2: 7, 3: 3, 4: 10})
    gamma = grams_of_graph(G, 3)
    for solver in ('cadical153', 'glucose4', 'minisat22'):
        res = solve_exact(gamma, 3, solver=solver)
        check_result(res, gamma, 3)
        assert {d['label'] for _, d in res.graph.nodes(data=True)} == {3, 7, 10}
        # vertex 2 (7) sees only 3's, a subset of what vertex 0 (7) sees: all merge
        assert res.size == 3 and res.unique is True
        assert is_label_isomorphic(res.graph, path([3, 7, 10]))


@pytest.mark.parametrize('n', [3, 5, 7])
def test_covering_cycle_merges_to_triangle(n):
    # C6 labelled ABCABC covers the triangle ABC: same walks, hence same n-grams for every n.
    G = cycle('ABCABC')
    gamma = grams_of_graph(G, n)
    res = solve_exact(gamma, n)
    check_result(res, gamma, n)
    assert res.size == 3 < G.number_of_nodes()
    assert is_label_isomorphic(res.graph, cycle('ABC'))
    assert res.unique is True
    assert identifiable(G, n) is False


def test_aliases_told_apart_at_5_not_at_3():
    # Path C-C-A-C-A-B-B: 3-grams admit a 5-vertex map, 5-grams need all 7 vertices.
    G = path('CCACABB')
    g3, g5 = grams_of_graph(G, 3), grams_of_graph(G, 5)
    r3, r5 = solve_exact(g3, 3), solve_exact(g5, 5)
    check_result(r3, g3, 3)
    check_result(r5, g5, 5)
    assert (r3.size, r5.size) == (5, 7)
    assert r5.unique is True and is_label_isomorphic(r5.graph, G)
    assert identifiable(G, 3) is False and identifiable(G, 5) is True


def test_non_unique_path_and_triangle():
    # Path A-A-C and triangle A-A-C have the same 3-grams {AAA, AAC, CAA, ACA, CAC}.
    P = path('AAC')
    T = cycle('AAC')
    gamma = grams_of_graph(P, 3)
    assert gamma == grams_of_graph(T, 3)
    res = solve_exact(gamma, 3)
    check_result(res, gamma, 3)
    assert res.size == 3 and res.unique is False
    assert grams_of_graph(res.alternative, 3) == gamma
    assert not is_label_isomorphic(res.graph, res.alternative)
    assert {res.graph.number_of_edges(), res.alternative.number_of_edges()} == {2, 3}
    assert identifiable(P, 3) is False
    # with the edge tie-break the path (fewer edges) is the unique answer
    res = solve_exact(gamma, 3, minimize_edges=True)
    assert res.unique is True and is_label_isomorphic(res.graph, P)
    assert identifiable(P, 3, minimize_edges=True) is True
    assert identifiable(T, 3, minimize_edges=True) is False


def test_unique_labels_are_identifiable():
    G = grid_environment(16, 'half', 1.0, seed=3)
    assert identifiable(G, 3) is True
    assert identifiable(G, 5) is True


def test_grid_result_is_consistent_and_not_larger_than_environment():
    unique_full_size = 0
    for seed, (density, ratio) in enumerate([('full', 0.5), ('half', 0.5), ('minimal', 0.75)]):
        G = grid_environment(25, density, ratio, seed=seed)
        for n in (3, 5):
            gamma = grams_of_graph(G, n)
            res = solve_exact(gamma, n)
            check_result(res, gamma, n)
            assert sum(res.label_lower_bounds.values()) <= res.size <= 25
            if res.unique and res.size == 25:
                # a unique minimum of the environment's size must be the environment
                assert is_label_isomorphic(res.graph, G)
                unique_full_size += 1
    assert unique_full_size >= 1              # the branch above is taken


def test_minimize_edges_drops_redundant_edges():
    G = grid_environment(25, 'full', 0.5, seed=0)
    gamma = grams_of_graph(G, 5)
    plain = solve_exact(gamma, 5)
    fewest = solve_exact(gamma, 5, minimize_edges=True)
    check_result(fewest, gamma, 5)
    assert fewest.size == plain.size
    assert fewest.graph.number_of_edges() <= plain.graph.number_of_edges()
    assert fewest.graph.number_of_edges() <= G.number_of_edges()


def test_disconnected_maps_allowed_on_request():
    # Two disjoint edges A-B and C-D: no connected map has these 3-grams.
    G = labelled([(0, 1), (2, 3)], dict(enumerate('ABCD')))
    gamma = grams_of_graph(G, 3)
    res = solve_exact(gamma, 3, connected=False)
    check_result(res, gamma, 3, connected=False)
    assert res.size == 4 and res.unique is True
    assert identifiable(G, 3) is True  # connectivity defaults to that of G_env
    res = solve_exact(gamma, 3, max_vertices=8)
    assert res.status == 'infeasible' and res.graph is None
    assert res.connectivity_cuts > 0 and res.lower_bound == 9


# --- infeasible input, limits, bad input --------------------------------------

@pytest.mark.parametrize('gamma', [
    {('A', 'B', 'C')},                       # not closed under reversal
    {('A', 'B', 'C'), ('C', 'B', 'A')},      # walk A-B-A of the same path missing
])
def test_infeasible_gram_sets(gamma):
    res = solve_exact(gamma, 3)
    assert res.status == 'infeasible' and res.graph is None and res.size is None
    assert 'not in gamma' in res.reason


def test_infeasible_closed_set_found_by_sat():
    # Closed under reversal and path re-walks, but C-A and C-B never meet (no ACB):
    # only the disconnected map A-C, C-B realises it.
    gamma = {tuple(g) for g in ('ACA', 'CAC', 'BCB', 'CBC')}
    res = solve_exact(gamma, 3, max_vertices=7)
    assert res.status == 'infeasible' and res.lower_bound == 8
    assert res.reason.startswith('no n-consistent map')
    res = solve_exact(gamma, 3, connected=False)
    check_result(res, gamma, 3, connected=False)
    assert res.size == 4 and nx.number_connected_components(res.graph) == 2


def test_max_vertices_below_lower_bound():
    gamma = grams_of_graph(path('ABC'), 3)
    res = solve_exact(gamma, 3, max_vertices=2)
    assert res.status == 'infeasible' and res.lower_bound == 3


def test_time_limit_gives_unknown():
    G = grid_environment(49, 'full', 0.5, seed=1)
    gamma = grams_of_graph(G, 5)
    res = solve_exact(gamma, 5, time_limit=0.0)
    assert res.status == 'unknown' and res.graph is None and res.unique is None
    assert res.lower_bound >= G.number_of_nodes() // 2
    assert identifiable(G, 5, time_limit=0.0) is None


@pytest.mark.parametrize('gamma, n', [
    (set(), 3),
    ({('A', 'B', 'A'), ('A', 'B')}, 3),
    ({('A', 'B', 'A')}, 4),
    ({('A', 'B', 'A')}, 0),
    ({('A', 'B', 'A')}, 5),
    ([('A', ['x'], 'A')], 3),
    ('ABA', 3),
])
def test_bad_input_raises(gamma, n):
    with pytest.raises(InputError):
        solve_exact(gamma, n)


def test_bad_options_raise():
    gamma = grams_of_graph(path('AB'), 3)
    for kw in ({'time_limit': -1}, {'max_vertices': 0}, {'max_vertices': 2.5},
               {'solver': 'no-such-solver'}, {'max_solutions': 0}):
        with pytest.raises(InputError):
            solve_exact(gamma, 3, **kw)
    with pytest.raises(InputError):
        identifiable(nx.Graph(), 3)
    with pytest.raises(InputError):
        identifiable(path('AB'), 2)


@pytest.mark.parametrize('kw', [
    {'max_vertices': np.int64(3)}, {'max_solutions': np.int64(3)},   # were refused with
    {'time_limit': np.int64(5)}, {'time_limit': np.float32(5)},    # "... integer, got 3"
])
def test_numpy_numbers_are_accepted(kw):
    res = solve_exact(grams_of_graph(path('AB'), 3), 3, **kw)
    assert (res.status, res.size, res.unique) == ('optimal', 2, True)


@pytest.mark.parametrize('kw, words', [
    ({'time_limit': '5'}, 'time_limit must be a number'),
    ({'time_limit': float('nan')}, 'time_limit must be >= 0'),
    ({'time_limit': True}, 'time_limit must be a number'),
    ({'max_vertices': True}, 'max_vertices must be an integer >= 1'),
    ({'max_vertices': np.float64(3)}, 'max_vertices must be an integer >= 1'),
    ({'max_solutions': 2.5}, 'max_solutions must be an integer >= 1'),
])
def test_bad_numbers_are_refused(kw, words):
    with pytest.raises(InputError, match=words):
        solve_exact(grams_of_graph(path('AB'), 3), 3, **kw)


@pytest.mark.parametrize('history', [
    [1.0, float('nan'), 1.0, float('nan'), 1.0],   # "optimal" map of 3 with 2 NaN places
    np.array([1.0, np.nan, 1.0, np.nan, 1.0]),
])
def test_nan_labels_are_refused(history):
    with pytest.raises(InputError, match='NaN label'):
        solve_exact_history(history, 1)
    grams = {(1.0,), (float('nan'),), (float('nan'),)}
    with pytest.raises(InputError, match='NaN label'):
        solve_exact(grams, 1)
    with pytest.raises(InputError, match='NaN label'):
        solve_exact({('A', float('nan'), 'A'), (float('nan'), 'A', float('nan'))}, 3)


def test_a_history_must_be_a_sequence():
    with pytest.raises(InputError, match='sequence of labels'):   # was a TypeError
        solve_exact_history(None, 3)


def test_a_disconnected_environment_is_not_identifiable_among_connected_maps():
    # solve_exact proves no connected map of <= |V| vertices exists: that is decided
    # (False), not "undecided within the time limit" (None)
    G = labelled([(0, 1), (2, 3)], dict(enumerate('ABCD')))
    assert identifiable(G, 3, connected=True) is False
    assert identifiable(G, 3) is True          # default: connected as G_env is


def test_isolated_vertex_is_never_identifiable():
    G = path('AB')
    G.add_node(7, label='C')
    assert identifiable(G, 3) is False


def test_lower_bound_per_label():
    G = cycle('ABCABC')
    assert gram_lower_bound(grams_of_graph(G, 3), 3) == {'A': 1, 'B': 1, 'C': 1}
    G = labelled(FIG1B_EDGES, FIG1B_LABELS)
    assert gram_lower_bound(grams_of_graph(G, 3), 3)['A'] == 2


# --- brute-force cross-check -----------------------------------------------------

def test_brute_force_tiny_random_graphs():
    """Optimum size and uniqueness agree with exhaustive search over small maps."""
    rng = np.random.default_rng(20261212)
    nontrivial = 0
    for _ in range(40):
        nv = int(rng.integers(2, 7))
        G = random_connected(rng, nv, int(rng.integers(1, 4)))
        n = int(rng.choice([3, 3, 5]))
        connected = bool(rng.random() < 0.7)
        gamma = grams_of_graph(G, n)
        labels = {d['label'] for _, d in G.nodes(data=True)}
        res = solve_exact(gamma, n, connected=connected)
        check_result(res, gamma, n, connected)
        assert res.size <= nv
        for k in range(len(labels), res.size):  # nothing smaller exists
            nontrivial += 1
            assert not consistent_maps(labels, k, gamma, n, connected)
        if res.size <= 4:
            classes = iso_classes(consistent_maps(labels, res.size, gamma, n, connected))
            assert (len(classes) == 1) == res.unique
    assert nontrivial >= 5


def test_brute_force_perturbed_gram_sets():
    """Gram sets that are not a graph's (one orbit dropped or added) agree with brute force."""
    rng = np.random.default_rng(7)
    outcomes = set()
    for _ in range(25):
        G = random_connected(rng, int(rng.integers(3, 5)), 2)
        n = int(rng.choice([3, 5]))
        gamma = grams_of_graph(G, n)
        orbits = sorted({min(g, g[::-1]) for g in gamma})
        if rng.random() < 0.5 and len(orbits) > 1:
            g = orbits[int(rng.integers(len(orbits)))]
            gamma = gamma - {g, g[::-1]}
        else:
            g = tuple('AB'[int(rng.integers(2))] for _ in range(n))
            gamma = gamma | {g, g[::-1]}
        labels = {x for g in gamma for x in g}
        res = solve_exact(gamma, n, max_vertices=4)
        sizes = [k for k in range(len(labels), 5) if consistent_maps(labels, k, gamma, n)]
        outcomes.add(res.status)
        if res.status == 'infeasible':
            assert not sizes
        else:
            check_result(res, gamma, n)
            assert sizes[0] == res.size
    assert outcomes == {'infeasible', 'optimal'}


def leaves_around_centres(pairs):
    """A path x - C - y per pair: C's half walks C-x, C-y are compatible for these pairs."""
    G = nx.Graph()
    for k, (x, y) in enumerate(pairs):
        G.add_nodes_from([(3 * k, {'label': x}), (3 * k + 1, {'label': 'C'}),
                          (3 * k + 2, {'label': y})])
        G.add_edges_from([(3 * k, 3 * k + 1), (3 * k + 1, 3 * k + 2)])
    return G


def test_label_lower_bound_is_a_largest_incompatible_set_not_a_greedy_one():
    # C's half walks C-x and C-y are compatible (x-C-y is a gram) exactly for the
    # pairs below, a 4-cycle a-b-d-c and a triangle d-e-f.  {b, c, e} are pairwise
    # incompatible, so every map needs three C's; the min-degree greedy finds only two
    # (it takes a, which rules out b and c, and then one of the triangle d, e, f).
    pairs = [('a', 'b'), ('a', 'c'), ('b', 'd'), ('c', 'd'), ('d', 'e'), ('d', 'f'), ('e', 'f')]
    gamma = grams_of_graph(leaves_around_centres(pairs), 3)
    bound = gram_lower_bound(gamma, 3)
    assert bound['C'] == 3
    assert all(bound[x] == 1 for x in 'abcdef')
    # the bound is not tight: a C's neighbours are pairwise compatible, and covering
    # the four cycle edges and the triangle takes five C's, plus one per other label
    res = solve_exact(gamma, 3, connected=False, check_unique=False)
    assert res.label_lower_bounds == bound and res.size == 11


def test_lower_bound_after_a_timeout_is_one_more_than_the_sizes_refuted(monkeypatch):
    # Compatibility of C's neighbours is the 8-cycle a-b-...-h: the per-label bounds
    # give 4 C's + 8 leaves = 12, but a C's neighbours must be pairwise compatible (an
    # edge of the cycle at most) and all 8 edges need a C: the minimum is 16.  Sizes
    # 12 to 15 are refuted one after the other (the last two sizes in one model);
    # stop the search after the K-th refutation and the proved bound must be 12 + K.
    cyc = 'abcdefgh'
    gamma = grams_of_graph(leaves_around_centres(zip(cyc, cyc[1:] + cyc[0])), 3)
    full = solve_exact(gamma, 3, connected=False, check_unique=False)
    assert full.status == 'optimal' and full.size == 16
    assert sum(full.label_lower_bounds.values()) == 12
    solve = exact_module._Clock.solve
    for stop_after in (1, 2, 3, 4):
        refuted = []

        def solve_until_refuted(self, solver, assumptions):
            if len(refuted) == stop_after:
                raise exact_module._Timeout
            answer = solve(self, solver, assumptions)
            if not answer:
                refuted.append(True)
            return answer
        monkeypatch.setattr(exact_module._Clock, 'solve', solve_until_refuted)
        res = solve_exact(gamma, 3, connected=False, check_unique=False)
        assert len(refuted) == stop_after and res.status == 'unknown' and res.graph is None
        assert res.lower_bound == 12 + stop_after


def test_1grams_fit_in_max_vertices_equal_to_the_label_count():
    gamma = {('A',), ('B',), ('C',)}
    res = solve_exact(gamma, 1, max_vertices=3)
    assert res.status == 'optimal' and res.size == 3
    assert solve_exact(gamma, 1, max_vertices=2).status == 'infeasible'


def test_a_long_gram_length_is_solved_without_listing_every_path_walk():
    # the closure pre-check listed the ~n 2^(n-1) walks of a path of n vertices before
    # its size guard: n = 19 took 1.6 GB and ran past the time limit, n = 21 ran out
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    for n in (19, 21, 41):
        res = solve_exact(grams_of_graph(G, n), n, time_limit=5)
        assert (res.status, res.size) == ('optimal', 2), n


def test_the_longest_gram_the_cli_takes_is_solved_within_its_time_limit():
    # counting the path walks exactly took a minute at n = 9999 (n-bit integers), and
    # the edge clauses rescanned every walk string per length: status 'unknown'
    n = 9999
    res = solve_exact({('A',) * n}, n, time_limit=30)
    assert (res.status, res.size, res.unique) == ('optimal', 2, True)
    assert res.seconds < 30


@pytest.mark.parametrize('n', range(1, 30))
def test_path_walk_count_stops_at_its_cap(n):
    cap = 5000
    assert exact_module._count_path_walks(n, cap) == min(exact_module._count_path_walks(n), cap)


def test_maps_are_searched_without_self_loops():
    # as the docstrings say: one A with a loop has exactly the grams {AAA} and one
    # vertex, but the search is over loop-free maps, whose smallest is A - A
    loop = labelled([(0, 0)], {0: 'A'})
    assert grams_of_graph(loop, 3) == {('A', 'A', 'A')}
    res = solve_exact({('A', 'A', 'A')}, 3)
    assert (res.status, res.size, res.unique) == ('optimal', 2, True)
    assert nx.number_of_selfloops(res.graph) == 0 and res.graph.number_of_edges() == 1
    assert grams_of_graph(res.graph, 3) == {('A', 'A', 'A')}
    assert 'loop-free' in solve_exact.__doc__.splitlines()[0]
