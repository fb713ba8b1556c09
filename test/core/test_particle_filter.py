"""Tests of the section-5 particle filter (topomap_ros.core.particle_filter)."""

import itertools
import math
import re

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import particle_filter as pf_mod
from topomap_ros.core.particle_filter import filter as pf_filter
from topomap_ros.core.particle_filter import hausdorff as pf_hausdorff
from topomap_ros.core.particle_filter import refine as pf_refine
from topomap_ros.core import wean_hall as wh
from topomap_ros.core.consistency import hausdorff_distance
from topomap_ros.core.environments import random_traversal
from topomap_ros.core.errors import InputError, TooManyWalks
from topomap_ros.core.fingerprints import FingerprintSpace
from topomap_ros.core.grams import grams_of_history, history_windows, walk_array
from topomap_ros.core.isomorphism import structure_isomorphic
from topomap_ros.core.particle_filter import (
    DiscreteSpace, ParticleFilter, VectorSpace, hausdorff_rows, induce_pf, induce_pf_labels,
    count_walks, map_score, normalise_log_weights, optimal_resample, refine_assignment,
    systematic_resample, walks_of_adjacency)
from topomap_ros.core.pf_oracle import (fit_emissions, forward_log_likelihood,
                                        partition_accuracy, vertex_matching, viterbi)

SONAR = FingerprintSpace('sonar_radius')
COLOUR = FingerprintSpace('rgb_hist_5x5x5')


def _visited(G, walk):
    H = nx.Graph()
    H.add_edges_from((a, b) for a, b in zip(walk[:-1], walk[1:]))
    return H


def _separated_history(seed, length=100, spread=0.03):
    """Wean Hall traversal with well separated 1-D fingerprints (0.3 m apart)."""
    G = wh.wean_graph()
    rng = np.random.default_rng(seed)
    walk = random_traversal(G, length, seed=rng)
    means = 1.0 + 0.3 * np.arange(11)
    X = (means[walk] + spread * rng.standard_normal(length))[:, None]
    return G, walk, X


def _wean_history(seed, length, kind='rgb_hist_5x5x5'):
    """A random Wean Hall traversal and database fingerprints, both from one generator."""
    rng = np.random.default_rng(seed)
    walk = random_traversal(wh.wean_graph(), length, seed=rng)
    return walk, wh.sample_fingerprints(walk, kind, seed=rng)


# ------------------------------------------------------------------------ resampling

def test_systematic_resample_is_proportional_and_sorted():
    rng = np.random.default_rng(0)
    logw = np.log(np.array([0.1, 0.2, 0.3, 0.4]))
    idx = systematic_resample(logw, 1000, rng)
    assert np.all(np.diff(idx) >= 0)
    counts = np.bincount(idx, minlength=4)
    assert np.all(np.abs(counts - [100, 200, 300, 400]) <= 1)


def test_systematic_resample_all_zero_weights_is_uniform():
    rng = np.random.default_rng(1)
    idx = systematic_resample(np.full(5, -np.inf), 5, rng)
    assert sorted(idx.tolist()) == [0, 1, 2, 3, 4]
    w = normalise_log_weights(np.full(3, -np.inf))
    assert np.allclose(w, 1 / 3)


def test_systematic_resample_never_runs_past_the_last_bin():
    # weights whose float cumulative sum ends below 1: the last bin must still be hit
    w = np.full(10, 0.1)
    assert np.cumsum(w)[-1] < 1.0                       # 0.9999999999999999
    assert pf_mod._cumulative(w.copy())[-1] == 1.0
    w3 = np.array([0.1, 0.2, 0.7])

    class Top:                                           # the largest uniform numpy draws
        def random(self):
            return 1.0 - 2 ** -53
    idx = systematic_resample(np.log(w3), 3, Top())
    assert idx.tolist() == [2, 2, 2]                     # positions 0.33, 0.67, 1 - 1e-16
    rng = np.random.default_rng(2)
    for _ in range(200):
        idx = systematic_resample(np.log(w), 10, rng)
        assert idx.max() <= 9 and len(idx) == 10


def test_infinite_log_weights_share_all_the_mass():
    assert normalise_log_weights(np.array([0.0, np.inf, np.inf])).tolist() == [0.0, 0.5, 0.5]


def test_log_weights_extreme_values_and_nan():
    w = normalise_log_weights(np.array([-1e6, -1e6 - 1, -np.inf]))
    assert np.isclose(w.sum(), 1.0) and w[2] == 0.0 and w[0] > w[1]
    with pytest.raises(InputError):
        normalise_log_weights(np.array([0.0, np.nan]))


@pytest.mark.parametrize('size', [-1, 0, 2.5, True])
def test_resamplers_refuse_a_size_that_is_no_count(size):
    rng = np.random.default_rng(0)
    for resample in (systematic_resample, optimal_resample):   # were M - 1 or 3 draws
        with pytest.raises(InputError, match='size must be an integer >= 1'):
            resample(np.array([0.0, -1.0, -2.0, -3.0]), size, rng)


@pytest.mark.parametrize('logw', [
    [[0.0, 1.0], [2.0, 3.0]],      # optimal: IndexError; systematic: flattened indices
    np.zeros((2, 2)),
    np.full((2, 2), -np.inf),
    0.0,
])
def test_resamplers_refuse_logw_that_is_not_one_dimensional(logw):
    rng = np.random.default_rng(0)
    for resample in (systematic_resample, optimal_resample):
        with pytest.raises(InputError, match=r'logw must have shape \(M,\)'):
            resample(logw, 2, rng)


def test_optimal_resample_keeps_big_weights_and_draws_no_duplicates():
    rng = np.random.default_rng(3)
    logw = np.log(np.array([0.5, 0.3] + [0.2 / 50] * 50))
    for _ in range(20):
        idx, lw = optimal_resample(logw, 10, rng)
        assert len(idx) == 10 and len(set(idx.tolist())) == 10
        assert 0 in idx and 1 in idx
        assert np.isclose(np.exp(lw).sum(), 1.0)
    idx, lw = optimal_resample(np.log([0.6, 0.4]), 10, rng)  # fewer children than N
    assert sorted(idx.tolist()) == [0, 1]
    idx, _ = optimal_resample(np.full(30, -np.inf), 10, rng)  # all-zero guard
    assert len(idx) == 10


# ------------------------------------------------------------------------ bad input

@pytest.mark.parametrize('bad', [np.array([np.nan]), np.array([np.inf]), np.array([1.0, 2.0]),
                                 np.array([]), np.array([[1.0]]), 'abc'])
def test_update_rejects_bad_fingerprints(bad):
    pf = ParticleFilter(SONAR, n=3, seed=0)
    with pytest.raises(InputError):
        pf.update(bad)


@pytest.mark.parametrize('space', [SONAR, VectorSpace(1)], ids=['sonar', 'vector'])
@pytest.mark.parametrize('bad, words', [
    (['1.0'], 'not numeric (values of type <U3)'), ([True], 'not numeric (values of type bool)'),
    (np.ma.masked_array([1.0], mask=[True]), 'masked values')])
def test_update_rejects_what_numpy_would_read_as_numbers(space, bad, words):
    # numpy reads '1.0' and True as 1.0, and a masked array by its hidden data
    pf = ParticleFilter(space, n=3, seed=0)
    with pytest.raises(InputError, match=re.escape(words)):
        pf.update(bad)
    assert pf.t == 0
    pf.update(np.ma.masked_array([1.0], mask=[False]))
    assert pf.t == 1


def test_the_oracle_refuses_nan_observations_and_emissions():
    emissions = fit_emissions({p: np.asarray(r, float).reshape(-1, 1)
                               for p, r in wh.sonar_recordings().items()})
    with pytest.raises(InputError, match='NaN or infinite'):
        emissions.log_density(np.array([[1.2], [np.nan]]))
    with pytest.raises(InputError, match='log_emission holds NaN'):
        viterbi(wh.wean_graph(), np.full((3, 11), np.nan))


def test_induce_rejects_bad_histories_and_parameters():
    with pytest.raises(InputError):
        induce_pf(np.empty((0, 1)), 3)
    with pytest.raises(InputError):
        induce_pf(np.array([[1.0], [np.nan], [2.0]]), 1)
    with pytest.raises(InputError):
        induce_pf(np.ones((3, 125)), 3, space=SONAR)  # wrong length for the kind
    with pytest.raises(InputError):
        induce_pf(np.ones((4, 1)), 4)  # even n
    with pytest.raises(InputError):
        induce_pf(np.ones((2, 1)), 3)  # shorter than n
    with pytest.raises(InputError):
        induce_pf(np.ones((5, 1)), 3, mode='sideways')
    with pytest.raises(InputError):
        induce_pf(np.ones((5, 1)), 3, psi=0.0)
    with pytest.raises(InputError):
        ParticleFilter(SONAR, particles=0)
    with pytest.raises(InputError):
        ParticleFilter(SONAR, n=3).best()  # nothing seen yet


# ------------------------------------------------------------------------- recovery

@pytest.mark.parametrize('seed', [0, 1, 2])
@pytest.mark.parametrize('mode', ['replay', 'online'])
def test_recovers_wean_graph_with_separated_fingerprints(seed, mode):
    G, walk, X = _separated_history(seed)
    res = induce_pf(X, 5, mode=mode, seed=seed, space=SONAR, psi=0.05, refine=False)
    assert structure_isomorphic(res.graph, _visited(G, walk))
    assert partition_accuracy(walk, res.assignment) == 1.0
    assert len(res.assignment) == len(walk)
    assert all(res.graph.nodes[v]['count'] >= 1 for v in res.graph)
    assert sum(res.graph.nodes[v]['count'] for v in res.graph) == len(walk)


@pytest.mark.parametrize('seed', [3, 4])
def test_discrete_labels_unique_recover_exactly(seed):
    G = wh.wean_graph()
    walk = random_traversal(G, 80, seed=seed)
    res = induce_pf_labels([f'p{v}' for v in walk], 3, seed=seed)
    assert structure_isomorphic(res.graph, _visited(G, walk))
    assert {res.graph.nodes[v]['label'] for v in res.graph} == {f'p{v}' for v in set(walk)}


@pytest.mark.parametrize('kind,seeds,margin', [('sonar_radius', (11, 12, 13, 14), 0.05),
                                               ('rgb_hist_5x5x5', (11, 12, 13), 0.1)])
def test_wean_database_partitions_beat_clustering_the_labels_alone(kind, seeds, margin):
    """On the aliased database the map is not always isomorphic (results/README.md),
    but the neighbourhoods must add to what the labels say: the filter's partition
    beats 11-means of the fingerprints (and a 2-vertex map) on every traversal, and
    on average by ``margin``."""
    from scipy.cluster.vq import kmeans2
    G = wh.wean_graph()
    gains = []
    for s in seeds:
        rng = np.random.default_rng(s)
        walk = random_traversal(G, 100, seed=rng)
        X = wh.sample_fingerprints(walk, kind, seed=rng)
        res = induce_pf(X, 5, seed=s, space=FingerprintSpace(kind))
        acc = partition_accuracy(walk, res.assignment)
        clusters = kmeans2(X, 11, seed=s, minit='++')[1]
        base = max(partition_accuracy(walk, list(clusters)),
                   partition_accuracy(walk, [t % 2 for t in range(len(walk))]))
        assert acc > base, (s, acc, base)
        gains.append(acc - base)
        assert 8 <= res.graph.number_of_nodes() <= 14       # 11 places
    assert np.mean(gains) >= margin, gains


def test_same_seed_same_result_and_reset_repeats():
    _, _, X = _separated_history(5, length=40, spread=0.2)  # ambiguous on purpose
    a = induce_pf(X, 3, seed=7, space=SONAR, refine=False)
    b = induce_pf(X, 3, seed=7, space=SONAR, refine=False)
    assert a.assignment == b.assignment and a.log_score == b.log_score
    pf = ParticleFilter(SONAR, n=3, seed=7, gamma_env=X, track_consistency=False)
    first = [pf.update(x).current_place for x in X]
    pf.reset()
    assert pf.t == 0 and pf.history.shape == (0, 1)
    second = [pf.update(x).current_place for x in X]
    assert first == second


def test_online_steps_report_place_size_and_consistency():
    _, walk, X = _separated_history(6, length=30)
    pf = ParticleFilter(SONAR, n=3, seed=0)
    steps = [pf.update(x) for x in X]
    assert [s.t for s in steps] == list(range(30))
    assert steps[0].n_vertices == 1 and steps[0].new_vertex
    assert all(np.isfinite(s.consistency) and s.consistency >= 0 for s in steps)
    assert steps[-1].n_vertices == len(set(walk))
    assert pf.history.shape == (30, 1)
    best = pf.best()
    assert best.current_place == steps[-1].current_place
    assert best.assignment[-1] == best.current_place


def test_initial_map_is_continued():
    G, walk, X = _separated_history(8, length=60)
    first = induce_pf(X[:40], 3, seed=0, space=SONAR, mode='online', refine=False)
    pf = ParticleFilter(SONAR, n=3, seed=0, initial_map=first.graph)
    for x in X[40:]:
        pf.update(x)
    res = pf.best()
    assert set(first.graph.nodes) <= set(res.graph.nodes)
    # the continuation re-uses the saved vertices for already mapped places
    seen = set(walk[:40])
    for t, v in enumerate(walk[40:]):
        if v in seen:
            assert res.assignment[t] in first.graph.nodes
    with pytest.raises(InputError):
        ParticleFilter(SONAR, initial_map=nx.Graph([(0, 1)]))  # no labels


# ------------------------------------------------- continuing from a map and its history

def _gram_reference(graph, X, n):
    """Hausdorff distance (Eqs. 11-12) of ``graph`` to the n-grams of the whole history X,
    computed from scratch (every vertex counts as visited)."""
    nodes = list(graph.nodes)
    labels = np.array([np.asarray(graph.nodes[v]['label'], float) for v in nodes])
    grams = np.swapaxes(np.lib.stride_tricks.sliding_window_view(X, n, axis=0), 1, 2)
    dg = np.asarray(SONAR.distance(labels[:, None, None, :], grams[None]), dtype=float)
    adj = nx.to_numpy_array(graph, nodelist=nodes, dtype=bool)
    return pf_mod.hausdorff_of_adjacency(dg, adj, n)


@pytest.mark.parametrize('params', [dict(track_consistency=True),
                                    dict(track_consistency=False), dict(sigma_c=1.0)])
def test_a_filter_continued_with_its_prior_history_measures_the_whole_history(params):
    # the mapper's re-induction: a replayed map, then online from it; Gamma must be the
    # n-grams of the whole history, not only of what came after the replay
    _, _, X = _separated_history(8, length=60)
    first = induce_pf(X[:40], 3, seed=0, space=SONAR)
    pf = ParticleFilter(SONAR, n=3, particles=5, seed=0, initial_map=first.graph,
                        prior_history=X[:40], prior_assignment=first.assignment, **params)
    assert (pf.t, pf.gamma_size, pf.history.shape) == (0, 38, (0, 1))
    start = pf.best()
    assert start.consistency == pytest.approx(first.consistency, rel=1e-9, abs=1e-12)
    steps = [pf.update(x) for x in X[40:]]
    assert [s.t for s in steps] == list(range(20))
    assert (pf.t, pf.gamma_size) == (20, 58)          # the windows across the seam too
    np.testing.assert_array_equal(pf.history, X[40:])
    res = pf.best()
    assert len(res.assignment) == 20
    assert res.consistency == pytest.approx(_gram_reference(res.graph, X, 3), rel=1e-9)
    pf.reset()                                        # back to the map and its history
    assert (pf.t, pf.gamma_size) == (0, 38)


def test_observations_are_the_prior_and_own_history_as_a_read_only_view():
    # the mapper keeps no copy of its history: it reads this one
    _, _, X = _separated_history(8, length=200)
    first = induce_pf(X[:40], 3, seed=0, space=SONAR)
    pf = ParticleFilter(SONAR, n=3, particles=5, seed=0, initial_map=first.graph,
                        prior_history=X[:40], prior_assignment=first.assignment)
    np.testing.assert_array_equal(pf.observations, X[:40])
    for x in X[40:60]:
        pf.update(x)
    early = pf.observations
    assert np.shares_memory(early, pf._hist) and not early.flags.writeable
    with pytest.raises(ValueError):
        early[0, 0] = 1.0
    for x in X[60:]:                   # the array grows (a new one): the view stays
        pf.update(x)
    np.testing.assert_array_equal(early, X[:60])
    np.testing.assert_array_equal(pf.observations, X)
    with pytest.raises(RuntimeError):
        _failing_update(pf, X[0])
    np.testing.assert_array_equal(pf.observations, X)     # a failed update adds none
    pf.reset()
    np.testing.assert_array_equal(pf.observations, X[:40])
    np.testing.assert_array_equal(early, X[:60])


def _failing_update(pf: ParticleFilter, x: np.ndarray) -> None:
    real = pf._select

    def select(*args, **kwargs):
        raise RuntimeError('injected')
    pf._select = select
    try:
        pf.update(x)
    finally:
        pf._select = real


def test_a_filter_continued_from_its_prior_walk_scores_the_whole_history_as_one_run():
    # departures, label spread and new vertices of the prior walk are the continued
    # particle's own: its score is the one-run score of the joined assignment
    for seed in (0, 1, 5):
        _, _, X = _separated_history(seed, length=60)
        first = induce_pf(X[:40], 3, seed=0, space=SONAR)
        pf = ParticleFilter(SONAR, n=3, particles=10, seed=0, initial_map=first.graph,
                            prior_history=X[:40], prior_assignment=first.assignment)
        for x in X[40:]:
            pf.update(x)
        res = pf.best()
        joined = list(first.assignment) + list(res.assignment)
        whole = map_score(joined, X, 3, space=SONAR, mode='online')
        assert res.log_score == pytest.approx(whole['log_score'], rel=1e-9)


def test_a_filter_continued_from_its_prior_walk_goes_on_from_its_last_place():
    X = np.array([[1.0], [2.0]] * 10)
    first = induce_pf(X, 3, seed=0, space=SONAR)
    last = first.assignment[-1]
    pf = ParticleFilter(SONAR, n=3, particles=5, seed=0, initial_map=first.graph,
                        prior_history=X, prior_assignment=first.assignment)
    assert pf.best().current_place == last
    res = (pf.update(np.array([3.0])), pf.best())[1]
    new = res.assignment[0]
    assert new not in first.graph and res.graph.has_edge(last, new)
    # without the prior walk the current place is unknown: the new place stays apart
    alone = ParticleFilter(SONAR, n=3, particles=5, seed=0, initial_map=first.graph)
    alone.update(np.array([3.0]))
    assert alone.best().graph.degree(alone.best().assignment[0]) == 0


def test_prior_vertices_count_as_visited_only_with_the_prior_assignment():
    # A vertex the prior history never visited (first.graph plus an isolated stranger)
    # is left out of the map -> grams direction, like an unvisited initial-map vertex.
    _, _, X = _separated_history(8, length=40)
    first = induce_pf(X, 3, seed=0, space=SONAR)
    G = first.graph.copy()
    G.add_node(99, label=np.array([7.5]), count=1)    # far from every observation
    G.add_edge(99, first.assignment[0])
    kw = dict(n=3, particles=2, seed=0, initial_map=G, prior_history=X)
    with_a = ParticleFilter(SONAR, prior_assignment=first.assignment, **kw).best()
    assert with_a.consistency == pytest.approx(first.consistency, rel=1e-9, abs=1e-12)
    # without it no prior vertex counts as visited: no walk is compared with the grams
    without = ParticleFilter(SONAR, **kw).best()
    assert without.consistency != with_a.consistency


def test_a_prior_history_is_checked():
    _, _, X = _separated_history(8, length=20)
    first = induce_pf(X, 3, seed=0, space=SONAR)
    G, a = first.graph, first.assignment
    with pytest.raises(InputError, match='online mode'):
        ParticleFilter(SONAR, n=3, gamma_env=X, prior_history=X)
    with pytest.raises(InputError, match='needs prior_history and initial_map'):
        ParticleFilter(SONAR, n=3, prior_history=X, prior_assignment=a)
    with pytest.raises(InputError, match='19 entries, prior_history 20'):
        ParticleFilter(SONAR, n=3, initial_map=G, prior_history=X, prior_assignment=a[1:])
    with pytest.raises(InputError, match='vertex 1234'):
        ParticleFilter(SONAR, n=3, initial_map=G, prior_history=X,
                       prior_assignment=[1234] + a[1:])
    with pytest.raises(InputError, match='prior_history must be'):
        ParticleFilter(SONAR, n=3, initial_map=G, prior_history=np.ones((20, 2)))
    with pytest.raises(InputError):
        ParticleFilter(SONAR, n=3, initial_map=G, prior_history=-X)   # negative radii
    # a space from the prior history's width, as from gamma_env's
    assert ParticleFilter(n=3, prior_history=X).gamma_size == 18


# ------------------------------------------------------------ an update that raises

def _state(pf):
    return (pf.t, pf.gamma_size, pf.history.tolist(), pf.final_particles,
            pf._rng.bit_generator.state)


def test_too_many_walks_leaves_the_filter_unchanged_and_can_be_mapped_without_the_term():
    # n = 61 with sigma_c: once a gram exists every child map of three or more places has
    # over MAX_WALKS walks of 61 vertices, so its consistency term cannot be computed
    _, X = _wean_history(5, 64, kind='sonar_radius')
    kw = dict(n=61, particles=3, seed=0, sigma_c=1.0)
    pf, twin = ParticleFilter(SONAR, **kw), ParticleFilter(SONAR, **kw)
    for x in X[:60]:
        pf.update(x)
        twin.update(x)
    before = _state(pf)
    with pytest.raises(TooManyWalks):
        pf.update(X[60])
    assert _state(pf) == before                # not half updated: t, Gamma, particles, rng
    with pytest.raises(TooManyWalks):
        pf.update(X[60])                       # the same step fails the same way
    for x in X[60:]:
        step = pf.update(x, use_consistency=False)
        assert math.isnan(step.consistency)
        other = twin.update(x, use_consistency=False)   # never failed
        assert step == other
    assert (pf.t, pf.gamma_size) == (64, 4)
    assert pf.final_particles == twin.final_particles
    assert math.isnan(pf.best().consistency)


def test_an_update_that_fails_after_resampling_restores_the_generator(monkeypatch):
    _, _, X = _separated_history(3, length=30)
    pf = ParticleFilter(SONAR, n=3, particles=4, seed=7)
    twin = ParticleFilter(SONAR, n=3, particles=4, seed=7)
    for x in X[:10]:
        pf.update(x)
        twin.update(x)
    real, calls = pf_filter.optimal_resample, []

    def failing_once(*args, **kwargs):
        out = real(*args, **kwargs)            # the generator has been drawn from
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError('injected bug')
        return out

    monkeypatch.setattr(pf_filter, 'optimal_resample', failing_once)
    before = _state(pf)
    with pytest.raises(RuntimeError, match='injected'):
        pf.update(X[10])
    assert _state(pf) == before
    for x in X[10:]:
        assert pf.update(x) == twin.update(x)
    assert pf.best().assignment == twin.best().assignment


@pytest.mark.parametrize('count', [1e300, 2**64, float('inf')])
def test_an_initial_map_count_beyond_the_counters_is_refused(count):
    # before: OverflowError (a corrupt map file ended the mapper node)
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: np.array([1.0]), 1: np.array([2.0])}, 'label')
    G.nodes[1]['count'] = count
    with pytest.raises(InputError, match='vertex 1: .*count'):
        ParticleFilter(SONAR, n=1, initial_map=G)
    G.nodes[1]['count'] = 2**53                    # the largest accepted
    ParticleFilter(SONAR, n=1, initial_map=G)


@pytest.mark.parametrize('label', ['a', ('door', 'red')])
def test_an_initial_map_of_discrete_labels_is_refused_as_such(label):
    # before: "fingerprint is not numeric (values of type <U1)" (an environment file
    # given to the mapper as initial_map)
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: label, 1: label}, 'label')
    with pytest.raises(InputError, match=r'^initial map vertex 0 has the discrete label '
                                         r'.*not a fingerprint'):
        ParticleFilter(SONAR, n=1, initial_map=G)


def test_a_directed_initial_map_is_refused():
    # its adjacency would give successors only: the walks back would be missing
    D = nx.DiGraph([(0, 1)])
    nx.set_node_attributes(D, {0: np.array([1.0]), 1: np.array([2.0])}, 'label')
    with pytest.raises(InputError, match='undirected'):
        ParticleFilter(SONAR, n=1, initial_map=D)


@pytest.mark.parametrize('nan', [float('nan'), np.nan, np.float32('nan')])
def test_nan_discrete_labels_are_refused(nan):
    # every NaN is unequal to every other: each would be a label of its own
    with pytest.raises(InputError, match='NaN'):
        induce_pf_labels([1.0, nan, 1.0, nan, 1.0], 1, seed=0)
    with pytest.raises(InputError, match='NaN'):
        DiscreteSpace(['a', nan])


# ---------------------------------------------------------------- consistency term

@pytest.mark.parametrize('seed', range(4))
def test_incremental_hausdorff_equals_reference(seed):
    rng = np.random.default_rng(seed)
    G = nx.gnm_random_graph(6, 8, seed=seed)
    G.add_edges_from((i, i + 1) for i in range(5))  # connected
    walk = random_traversal(G, 25, seed=rng)
    n = 3
    X = rng.random((25, 125))
    X /= X.sum(axis=1, keepdims=True)
    for mode in ('replay', 'online'):
        pf = ParticleFilter(COLOUR, n=n, seed=0, track_consistency=True,
                            gamma_env=X if mode == 'replay' else None)
        seq = {v: i for i, v in enumerate(dict.fromkeys(walk))}
        pf._hist = X.copy()
        pf._t = len(X)
        if mode == 'online':
            pf._ngram = pf._gram_cap = len(X) - n + 1    # grams: the windows of _hist
        p = pf._replay_assignment([seq[v] for v in walk])
        M = nx.Graph()
        order = list(seq)
        for v in order:
            M.add_node(v)
        M.add_edges_from((a, b) for a, b in zip(walk[:-1], walk[1:]))
        W = walk_array(M, n, order)
        means = np.stack([X[np.array(walk) == v].mean(axis=0) for v in order])
        ref = hausdorff_distance(history_windows(X, n), means[W], distance=COLOUR.distance)
        assert math.isclose(p.dh, ref, rel_tol=1e-9, abs_tol=1e-12)


def test_hausdorff_rows_against_brute_force():
    rng = np.random.default_rng(9)
    adj = np.zeros((4, 4), dtype=bool)
    for a, b in [(0, 1), (1, 2), (2, 3), (3, 0)]:
        adj[a, b] = adj[b, a] = True
    W = walks_of_adjacency(adj, 3)
    assert len(W) == int(np.ones(4) @ np.linalg.matrix_power(adj.astype(int), 2) @ np.ones(4))
    dg = rng.random((4, 7, 3))
    g = np.array([[max(dg[w[k], j, k] for k in range(3)) for j in range(7)] for w in W])
    assert hausdorff_rows(dg, W) == pytest.approx(max(g.min(0).max(), g.min(1).max()))
    # a mask leaves walks out of the map -> grams direction only: vertex 3 is far
    # from every gram, so only the walks through it decide that direction
    dg = rng.random((4, 7, 3)) * 0.1
    dg[3] += 5.0
    g = np.array([[max(dg[w[k], j, k] for k in range(3)) for j in range(7)] for w in W])
    mask = ~(W == 3).any(axis=1)                 # as the filter's unvisited vertices
    want = max(g.min(0).max(), g[mask].min(1).max())
    assert want < 1.0 < hausdorff_rows(dg, W)
    assert hausdorff_rows(dg, W, mask) == pytest.approx(want)
    assert hausdorff_rows(dg, W, np.zeros(len(W), bool)) == pytest.approx(g.min(0).max())


@pytest.mark.parametrize('n', [1, 3, 5, 8])
def test_count_walks_counts_what_walks_of_adjacency_lists(n):
    rng = np.random.default_rng(n)
    upper = np.triu(rng.random((7, 7)) < 0.4, 1)
    adj = upper | upper.T
    assert count_walks(adj, n) == len(walks_of_adjacency(adj, n, limit=None))


@pytest.mark.parametrize('adj, n, words', [
    (~np.eye(2, dtype=bool), 0, 'n >= 1'),            # were rows of 1 vertex
    (~np.eye(2, dtype=bool), -3, 'n >= 1'),
    (~np.eye(2, dtype=bool), 2.0, 'an integer'),
    (np.ones((2, 3), dtype=bool), 2, 'square matrix'),  # was an IndexError
])
def test_walk_listing_and_counting_check_their_input(adj, n, words):
    for f in (walks_of_adjacency, count_walks):
        with pytest.raises(InputError, match=words):
            f(adj, n)


@pytest.mark.parametrize('kw, words', [
    (dict(prune='x'), 'prune must be a number'),           # were TypeErrors
    (dict(temperature='x'), 'temperature must be a number'),
    (dict(gram_scale='x'), 'gram_scale must be a number'),
    (dict(sigma_c='x'), 'sigma_c must be a number'),        # was taken until the first update
    (dict(max_scored=2.5), 'max_scored must be an integer'),  # was truncated to 2
    (dict(gamma_env=np.array(1.0)), 'gamma_env must be'),    # was an IndexError
])
def test_filter_options_of_the_wrong_type_are_input_errors(kw, words):
    with pytest.raises(InputError, match=words):
        ParticleFilter(n=3, **kw)


def test_vector_space_length_must_be_a_whole_number():
    for dim in (2.7, 0, True):                              # 2.7 was truncated to 2
        with pytest.raises(InputError, match='an integer >= 1'):
            VectorSpace(dim)


def test_vector_space_distance_is_the_largest_component_difference():
    space = VectorSpace(3)
    assert space.kind == 'vector_3' and pf_mod.default_space(3).kind == 'vector_3'
    assert space.distance(np.array([0.0, 0.0, 0.0]), np.array([1.0, -2.0, 0.5])) == 2.0
    A = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    B = np.array([[0.5, -0.25, 3.0]])
    np.testing.assert_array_equal(space.distance(A[:, None], B[None]), [[3.0], [2.0]])


def test_walks_beyond_the_limit_are_refused_not_listed():
    adj = nx.to_numpy_array(wh.wean_graph()).astype(bool)
    ones = np.ones(len(adj))                     # walks of 13 places: 1 A^12 1
    assert count_walks(adj, 13) == ones @ np.linalg.matrix_power(adj.astype(int), 12) @ ones
    assert count_walks(adj, 13) == 1722574
    with pytest.raises(TooManyWalks, match='1.72e[+]06 walks of 13 vertices'):
        walks_of_adjacency(adj, 13, limit=1e6)
    assert isinstance(TooManyWalks('x'), InputError)


def test_hausdorff_rows_in_blocks_equals_all_at_once(monkeypatch):
    rng = np.random.default_rng(4)
    upper = np.triu(rng.random((6, 6)) < 0.5, 1)
    adj = upper | upper.T
    W = walks_of_adjacency(adj, 4)
    dg = rng.random((6, 9, 4))
    mask = rng.random(len(W)) < 0.3
    whole = hausdorff_rows(dg, W), hausdorff_rows(dg, W, mask)
    blocks = _block_sizes(monkeypatch)
    monkeypatch.setattr(pf_hausdorff, '_DISTANCE_BLOCK', 20)        # blocks of 2 walks
    assert (hausdorff_rows(dg, W), hausdorff_rows(dg, W, mask)) == whole
    assert max(blocks) == 2 and sum(blocks) == 2 * len(W)


def _block_sizes(monkeypatch):
    """The walks per call of the walk-to-gram distances, as the list they are added to."""
    sizes, real = [], pf_hausdorff._walk_gram_distances

    def spy(dg, walks):
        sizes.append(len(walks))
        return real(dg, walks)
    monkeypatch.setattr(pf_hausdorff, '_walk_gram_distances', spy)
    return sizes


def _no_direct_way(monkeypatch):
    """hausdorff_of_adjacency never compares every walk with every gram (unless there
    are no walks); the calls that did, as the list they are added to."""
    monkeypatch.setattr(pf_hausdorff, '_DIRECT_SIZE', 0)
    direct, real = [], pf_hausdorff.hausdorff_rows

    def spy(dg, walks, mask=None):
        if len(walks):
            direct.append(len(walks))
        return real(dg, walks, mask)
    monkeypatch.setattr(pf_hausdorff, 'hausdorff_rows', spy)
    return direct


def _random_map_case(rng):
    """A random small map (self-loops, isolated vertices) with gram distances and a
    visited set; a third of the cases with few distinct distances, so ties abound."""
    k, n, g = int(rng.integers(1, 8)), int(rng.integers(1, 6)), int(rng.integers(0, 60))
    upper = np.triu(rng.random((k, k)) < rng.random(), 0 if rng.random() < 0.3 else 1)
    adj = upper | upper.T
    if rng.random() < 0.3:
        dg = rng.integers(0, 4, (k, g, n)).astype(float)
    else:
        dg = rng.random((k, g, n)) * rng.choice([0.1, 1.0, 10.0])
    visited = rng.random(k) < 0.7 if rng.random() < 0.5 else None
    return dg, adj, n, visited


def test_hausdorff_of_adjacency_equals_the_all_walks_comparison_exactly(monkeypatch):
    direct = _no_direct_way(monkeypatch)
    rng = np.random.default_rng(11)
    seen = {'inf': 0, 'masked': 0, 'map_side': 0}
    for _ in range(1500):
        dg, adj, n, visited = _random_map_case(rng)
        W = walks_of_adjacency(adj, n)
        mask = None if visited is None else visited[W].all(axis=1)
        want = hausdorff_rows(dg, W, mask)
        assert pf_mod.hausdorff_of_adjacency(dg, adj, n, visited) == want
        seen['inf'] += math.isinf(want)
        seen['masked'] += mask is not None and 0 < mask.sum() < len(W)
        if len(W) and dg.shape[1]:   # the map -> grams side decides the result
            g = pf_mod._walk_gram_distances(dg, W)
            seen['map_side'] += g.min(axis=0).max() < want
    assert min(seen.values()) >= 20, seen       # the cases exercised every branch
    assert direct == []


def test_hausdorff_of_adjacency_in_blocks_and_on_a_large_map(monkeypatch):
    direct = _no_direct_way(monkeypatch)
    rng = np.random.default_rng(5)
    cases = [_random_map_case(rng) for _ in range(200)]
    whole = [pf_mod.hausdorff_of_adjacency(*c) for c in cases]
    blocks = _block_sizes(monkeypatch)
    monkeypatch.setattr(pf_hausdorff, '_DISTANCE_BLOCK', 7)
    monkeypatch.setattr(pf_hausdorff, '_COVER_BLOCK', 8)            # one walk per block
    assert [pf_mod.hausdorff_of_adjacency(*c) for c in cases] == whole
    assert direct == [] and max(blocks) <= 7
    adj = np.ones((30, 30), dtype=bool)                       # 30^5 walks: too many
    with pytest.raises(TooManyWalks):
        pf_mod.hausdorff_of_adjacency(np.zeros((30, 4, 5)), adj, 5)
    for shape in [(3, 4, 5), (4, 4, 3), (4, 4)]:              # not (K=4, G, n=5)
        with pytest.raises(InputError, match='dg must be'):
            pf_mod.hausdorff_of_adjacency(np.zeros(shape), np.eye(4, dtype=bool), 5)
    for visited in ([True] * 3, np.ones((4, 1), bool)):
        with pytest.raises(InputError, match='visited must be'):
            pf_mod.hausdorff_of_adjacency(np.zeros((4, 4, 5)), np.eye(4, dtype=bool), 5,
                                          visited)
    # nested lists work as arrays do
    dg, adj, n, visited = cases[0]
    assert pf_mod.hausdorff_of_adjacency(dg.tolist(), adj.tolist(), n,
                                         None if visited is None else visited.tolist()) \
        == whole[0]


@pytest.mark.parametrize('kind', ['sonar_radius', 'rgb_hist_5x5x5'])
@pytest.mark.parametrize('mode', ['online', 'replay', 'replay-grams'])
def test_tracked_tables_are_the_history_windows_distances(kind, mode, monkeypatch):
    # The filter reads each table off per-observation distances when Gamma is a
    # history's windows (online, or replay from a history); the values must be those
    # of every label against every gram, and the reported distance that of every walk
    # against every gram. Grams given as such are compared one by one.
    direct = _no_direct_way(monkeypatch)
    walk = random_traversal(wh.wean_graph(), 80, seed=2)
    X = wh.sample_fingerprints(walk, kind, seed=2)
    gamma = {'online': None, 'replay': X,
             'replay-grams': np.ascontiguousarray(history_windows(X, 5))}[mode]
    pf = ParticleFilter(FingerprintSpace(kind), n=5, particles=10, seed=0, gamma_env=gamma)
    assert (pf._gamma_steps is None) == (mode != 'replay')
    for x in X:
        step = pf.update(x)
        # Gamma: the grams given, else (online) the windows of the history so far
        grams = pf._gamma[:pf._ngram] if gamma is not None else \
            np.array([X[j:j + 5] for j in range(pf._ngram)]).reshape(pf._ngram, 5, X.shape[1])
        for p in pf._particles:
            want = pf._dg_rows(pf._means(p), grams)
            assert np.array_equal(p.table(pf._ngram), want)
        best = pf._best_particle()
        want = pf._dg_rows(pf._means(best), grams)
        walks = walks_of_adjacency(best.adj[:best.k, :best.k], 5)
        assert step.consistency == (hausdorff_rows(want, walks) if pf._ngram else 0.0)
    assert direct == []


def test_an_n_too_large_for_the_map_is_a_clear_error_not_an_exhausted_memory():
    walk = random_traversal(wh.wean_graph(), 100, seed=1)
    X = wh.sample_fingerprints(walk, 'sonar_radius', seed=1)
    with pytest.raises(TooManyWalks, match='use a smaller n'):
        induce_pf(X, 41, seed=0, space=SONAR)
    # or the map without its Hausdorff distance, when that is only reported
    res = induce_pf(X, 41, seed=0, space=SONAR, too_many_walks='nan')
    assert math.isnan(res.consistency) and len(res.assignment) == 100
    assert math.isnan(map_score(walk, X, 41, space=SONAR, too_many_walks='nan')['hausdorff'])
    with pytest.raises(TooManyWalks):            # in the weights it cannot be left out
        induce_pf(X, 41, seed=0, space=SONAR, sigma_c=0.5, too_many_walks='nan')
    with pytest.raises(InputError, match="too_many_walks must be 'raise' or 'nan'"):
        ParticleFilter(SONAR, n=3, too_many_walks='skip')


def test_sigma_c_puts_the_hausdorff_term_in_the_weights():
    _, walk, X = _separated_history(10, length=40)
    res = induce_pf(X, 3, seed=0, space=SONAR, sigma_c=0.5, refine=False)
    score = map_score(res.assignment, X, 3, space=SONAR, sigma_c=0.5)
    assert score['consistency_term'] == pytest.approx(-(res.consistency / 0.5) ** 2)
    assert score['log_score'] == pytest.approx(res.log_score)
    assert structure_isomorphic(res.graph, _visited(wh.wean_graph(), walk))


def test_custom_distance_is_used_for_grams():
    calls = []

    def dist(a, b):
        calls.append(1)
        return np.abs(np.asarray(a) - np.asarray(b)).max(axis=-1)
    _, _, X = _separated_history(12, length=20)
    res = induce_pf(X, 3, seed=0, space=SONAR, distance=dist, refine=False)
    assert calls and np.isfinite(res.consistency) and res.consistency > 0
    # the sonar space's own distance is this one; twice it doubles the Hausdorff distance
    plain = induce_pf(X, 3, seed=0, space=SONAR, refine=False)
    double = induce_pf(X, 3, seed=0, space=SONAR, distance=lambda a, b: 2 * dist(a, b),
                       refine=False)
    assert plain.assignment == res.assignment == double.assignment
    assert res.consistency == pytest.approx(plain.consistency)
    assert double.consistency == pytest.approx(2 * res.consistency)


# ------------------------------------------------------------- objective bookkeeping

@pytest.mark.parametrize('kind', ['sonar_radius', 'rgb_hist_5x5x5'])
def test_filter_log_score_equals_map_score_of_its_assignment(kind):
    G = wh.wean_graph()
    rng = np.random.default_rng(21)
    walk = random_traversal(G, 60, seed=rng)
    space = FingerprintSpace(kind)
    X = wh.sample_fingerprints(walk, kind, seed=rng)
    res = induce_pf(X, 5, seed=1, space=space, refine=False)
    # the unrefined filter's target has no unseen-gram term (only the refinement uses it)
    assert map_score(res.assignment, X, 5, space=space, gram_weight=0.0)['log_score'] == \
        pytest.approx(res.log_score, rel=1e-9, abs=1e-9)
    ref = induce_pf(X, 5, seed=1, space=space, refine=True)
    full = map_score(ref.assignment, X, 5, space=space)
    assert full['log_score'] == pytest.approx(ref.log_score, rel=1e-9, abs=1e-9)
    start = map_score(res.assignment, X, 5, space=space)['log_score']
    assert ref.log_score >= start - 1e-9
    a, s = refine_assignment(res.assignment, X, space=space)
    assert s >= start - 1e-9
    assert map_score(a, X, 5, space=space)['log_score'] == pytest.approx(s)


def test_discrete_space_round_trip_and_errors():
    s = DiscreteSpace(['A', 'B', 'C'])
    X = s.encode(['A', 'C'])
    assert X.tolist() == [[1, 0, 0], [0, 0, 1]]
    assert s.decode(np.array([0.2, 0.5, 0.3])) == 'B'
    assert s.distance(X[0], X[1]) == 1.0
    with pytest.raises(InputError):
        s.encode(['Z'])
    with pytest.raises(InputError):
        VectorSpace(0)


# ------------------------------------------------------------------------- oracle

def test_oracle_decodes_wean_colour_traversal_well():
    G = wh.wean_graph()
    walk, X = _wean_history(5, 100)
    from topomap_ros.core.particle_filter import label_scales
    em = fit_emissions(wh.database('rgb_hist_5x5x5'), scales=label_scales(COLOUR))
    path = viterbi(G, em.log_density(X), em.places)
    assert partition_accuracy(walk, path) >= 0.95
    assert all(G.has_edge(a, b) for a, b in zip(path[:-1], path[1:]))


def test_forward_log_likelihood_sums_over_all_walks():
    G = nx.Graph([('a', 'b'), ('b', 'c'), ('c', 'a'), ('c', 'd')])
    order = ['a', 'b', 'c', 'd']
    E = np.random.default_rng(4).normal(size=(5, 4))
    total = 0.0
    for seq in itertools.product(range(4), repeat=5):   # brute force over walks
        if all(G.has_edge(order[u], order[v]) for u, v in zip(seq[:-1], seq[1:])):
            p = 1 / 4 * math.exp(E[0, seq[0]])
            for t in range(1, 5):
                p *= math.exp(E[t, seq[t]]) / G.degree(order[seq[t - 1]])
            total += p
    assert forward_log_likelihood(G, E, order) == pytest.approx(math.log(total), rel=1e-12)
    # no walk can explain an observation no vertex emits
    E[2] = -np.inf
    assert forward_log_likelihood(G, E, order) == -math.inf
    with pytest.raises(InputError):
        forward_log_likelihood(G, E[:, :3], order)


def test_oracle_inputs_are_checked():
    em = fit_emissions({0: [[1.0], [1.1]], 1: [[2.0], [2.1]]})
    with pytest.raises(InputError, match=r'observations must be \(T, 1\)'):
        em.log_density(np.ones((2, 3)))          # was broadcast into numbers
    with pytest.raises(InputError, match='observations must be'):
        em.log_density(np.array([1.0, 2.0]))
    G = nx.Graph()
    G.add_nodes_from([0, 1])
    with pytest.raises(InputError, match='no walk on the graph'):   # was [0, 0, 0]
        viterbi(G, np.zeros((3, 2)))
    with pytest.raises(InputError, match=r'places \[5\] are not vertices'):
        viterbi(nx.path_graph(2), np.zeros((3, 2)), places=[0, 5])
    for database, words in (({0: np.ones((0, 1)), 1: [[1.0]]}, 'recordings must be'),
                            ({0: [[1.0]], 1: [[1.0, 2.0]]}, 'recordings must be'),
                            ({0: [[np.nan]]}, 'NaN')):
        with pytest.raises(InputError, match=words):
            fit_emissions(database)
    with pytest.raises(InputError, match='min_variance must be > 0'):
        fit_emissions({0: [[1.0]]}, min_variance=0)
    for scales, shape in (([1.0, 2.0], r'\(2,\)'), ([0.0], r'\(1,\)'), ([-1.0], r'\(1,\)'),
                          ([np.inf], r'\(1,\)')):
        with pytest.raises(InputError, match=f'scales must be 1 positive numbers, got shape '
                                             f'{shape}'):
            fit_emissions({0: [[1.0]]}, scales=scales)


def test_partition_accuracy_uses_best_matching():
    assert partition_accuracy([0, 1, 0, 2], ['a', 'b', 'a', 'c']) == 1.0
    assert partition_accuracy([0, 1, 0, 1], ['a', 'a', 'a', 'a']) == 0.5
    with pytest.raises(InputError):
        partition_accuracy([0], [])


def test_partition_accuracy_of_a_matching_given_is_that_of_its_own():
    walk, path = [0, 1, 0, 1, 2, 2], ['m', 'm', 'm', 'n', 'n', 'k']
    matching = vertex_matching(walk, path)
    assert partition_accuracy(walk, path, matching=matching) \
        == partition_accuracy(walk, path) == 4 / 6
    # the matching given is the one counted (not computed again)
    assert partition_accuracy(walk, path, matching={'m': 1}) == 1 / 6
    with pytest.raises(InputError, match='equal length'):
        partition_accuracy(walk, path[:-1], matching=matching)


def test_vertex_matching_of_a_split_a_merge_and_the_best_pairing():
    # place 0 split into a and c (2 steps each): a agreed first, c is left over
    assert vertex_matching([0, 0, 1, 1, 0, 0], ['a', 'a', 'b', 'b', 'c', 'c']) \
        == {'a': 0, 'b': 1}
    # places 0 and 1 merged into m (2 steps each): m goes with 0, where it agreed first
    assert vertex_matching([0, 1, 0, 1, 2], ['m', 'm', 'm', 'm', 'n']) == {'m': 0, 'n': 2}
    assert vertex_matching([1, 0, 1, 0, 2], ['m', 'm', 'm', 'm', 'n']) == {'m': 1, 'n': 2}
    # the maximum, not a greedy pick: 2 -> 0 and 1 -> 1 agree on 3 of 5 steps
    assert vertex_matching([0, 0, 0, 1, 1], [2, 2, 1, 1, 2]) == {2: 0, 1: 1}
    # a vertex that shares no step with any place left is not paired with one
    assert vertex_matching([0, 0, 1], ['a', 'a', 'a']) == {'a': 0}
    with pytest.raises(InputError):
        vertex_matching([0, 1], [0])


def test_vertex_matching_breaks_ties_by_first_agreement_not_by_the_ids():
    # one vertex for two equally visited places: the first one, whatever the ids sort to
    assert vertex_matching([5, 5, 3, 3], ['x'] * 4) == {'x': 5}
    assert vertex_matching([3, 3, 5, 5], ['x'] * 4) == {'x': 3}
    # relabelling the vertices (other values and types) relabels the matching
    rng = np.random.default_rng(4)
    for _ in range(20):
        truth = rng.integers(0, 3, 8).tolist()
        assignment = rng.integers(0, 3, 8).tolist()
        names = {0: 'c', 1: (0, 1), 2: -7}
        m = vertex_matching(truth, assignment)
        assert vertex_matching(truth, [names[a] for a in assignment]) \
            == {names[v]: p for v, p in m.items()}


def test_vertex_matching_is_the_best_and_first_agreeing_of_all_pairings():
    # brute force over every one-to-one pairing of small random cases
    rng = np.random.default_rng(0)
    for _ in range(40):
        truth = rng.integers(0, 3, 7).tolist()
        assignment = rng.integers(0, 4, 7).tolist()
        places, verts = list(dict.fromkeys(truth)), list(dict.fromkeys(assignment))
        steps = list(zip(truth, assignment))
        first = list(dict.fromkeys(steps))        # pairs in order of first agreement

        def score(m):
            return (sum(m.get(a) == t for t, a in steps),
                    -sum(first.index((p, v)) for v, p in m.items()))
        best = max(score({v: p for v, p in zip(vs, ps) if (p, v) in first})
                   for vs in itertools.permutations(verts, min(len(verts), len(places)))
                   for ps in itertools.permutations(places, len(vs)))
        m = vertex_matching(truth, assignment)
        assert score(m) == best
        assert all((p, v) in first for v, p in m.items())
        assert partition_accuracy(truth, assignment) == best[0] / len(truth)


def test_psi_and_sigma_l_can_be_changed_between_updates():
    pf = ParticleFilter(SONAR, n=3, seed=0)
    pf.update(np.array([1.0]))
    pf.psi = 0.5
    pf.sigma_l = 2.0
    assert pf._log_psi == pytest.approx(math.log(0.5)) and pf._inv_var == pytest.approx(0.25)
    assert pf.params['psi'] == 0.5 and pf.params['sigma_l'] == 2.0
    pf.update(np.array([2.0]))
    with pytest.raises(InputError):
        pf.psi = 0.0
    with pytest.raises(InputError):
        pf.sigma_l = -1.0



def test_step_score_follows_parameter_changes():
    # the filter keeps each particle's score; a change of psi, sigma_l or the walk
    # weight between updates must give the score of the new parameters
    X = np.array([[1.0], [2.0], [1.1], [3.0], [2.1]])
    pf = ParticleFilter(SONAR, n=3, seed=0, gamma_env=X)
    for x in X[:4]:
        pf.update(x)
    pf.psi, pf.sigma_l, pf.walk_weight = 0.3, 1.7, 0.4
    step = pf.update(X[4])
    best = pf.best()
    fresh = map_score(best.assignment, X, 3, space=SONAR, psi=0.3, sigma_l=1.7,
                      walk_weight=0.4)
    assert step.log_score == pytest.approx(fresh['log_score'], rel=1e-12)
    pf.psi = 0.9  # no update since: the kept scores must not be used
    best = pf.best()
    assert best.log_score == pytest.approx(
        map_score(best.assignment, X, 3, space=SONAR, psi=0.9, sigma_l=1.7,
                  walk_weight=0.4)['log_score'], rel=1e-12)

def test_edge_cost_enters_filter_and_map_score_alike():
    walk, X = _wean_history(31, 60)
    res = induce_pf(X, 5, seed=2, space=COLOUR, edge_cost=2.0)
    sc = map_score(res.assignment, X, 5, space=COLOUR, edge_cost=2.0)
    assert sc['edges'] == pytest.approx(-2.0 * res.graph.number_of_edges())
    assert sc['log_score'] == pytest.approx(res.log_score)


def test_cluster_starts_never_score_worse():
    walk, X = _wean_history(41, 60)
    a = induce_pf(X, 5, seed=3, space=COLOUR)
    b = induce_pf(X, 5, seed=3, space=COLOUR, cluster_starts=True)
    assert b.log_score >= a.log_score - 1e-9
    b2 = induce_pf(X, 5, seed=3, space=COLOUR, passes=2)
    assert b2.log_score >= a.log_score - 1e-9


# ------------------------------------------------------------------- search (refinement)

def _coarse_start(walk, size=3):
    """The truth with places merged in groups of ``size`` (0-2, 3-5, ...), no self-loops."""
    a = np.array(walk) // size
    for t in range(1, len(a)):
        if a[t] == a[t - 1]:
            a[t] += 20
    return a


def test_reassign_sweep_closed_form_deltas_equal_the_total():
    from topomap_ros.core.particle_filter import _Partition, label_features
    G = wh.wean_graph()
    rng = np.random.default_rng(5)
    walk = random_traversal(G, 80, seed=rng)
    for kind, space in (('sonar_radius', SONAR), ('rgb_hist_5x5x5', COLOUR)):
        X = wh.sample_fingerprints(walk, kind, seed=rng)
        for k, ec in ((3, 0.0), (12, 2.0), (30, 0.0)):
            a = rng.integers(0, k, len(X))
            for t in range(1, len(a)):
                while a[t] == a[t - 1]:
                    a[t] = rng.integers(0, k)
            part = _Partition(label_features(space)(X), a, 1.0, math.log(0.05), 1.0, ec)
            before = part.total()
            predicted, improved = part.sweep_reassign(before, exact=False)
            assert improved and predicted > before
            assert predicted == pytest.approx(part.total(), abs=1e-8)
            assert not np.any(part.a[1:] == part.a[:-1])


def test_refinement_never_scores_below_its_start():
    walk, X = _wean_history(17, 70)
    starts = [list(walk), list(_coarse_start(walk)),
              induce_pf(X, 5, seed=1, space=COLOUR, refine=False).assignment]
    for a in starts:
        s_start = map_score(a, X, 5, space=COLOUR)['log_score']
        _, s_plain = refine_assignment(a, X, space=COLOUR)
        out, s_ils = refine_assignment(a, X, space=COLOUR, iters=5, seed=3)
        assert s_plain >= s_start - 1e-9
        assert s_ils >= s_plain - 1e-9
        assert s_ils == pytest.approx(map_score(out, X, 5, space=COLOUR)['log_score'])
        assert all(x != y for x, y in zip(out[:-1], out[1:]))


def test_refinement_takes_any_ids_and_refuses_a_start_that_stays():
    walk, X = _wean_history(17, 40)
    floats = [0.5 + 0.01 * v for v in walk]           # were truncated: 0.5 and 0.51 merged
    names = [f'place {v}' for v in walk]
    want = refine_assignment(walk, X, space=COLOUR)
    assert refine_assignment(floats, X, space=COLOUR) == want
    assert refine_assignment(names, X, space=COLOUR)[1] == pytest.approx(want[1])
    stay = list(walk)
    stay[5] = stay[4]
    with pytest.raises(InputError, match='stays at vertex .* at step 5'):   # was accepted
        refine_assignment(stay, X, space=COLOUR)
    with pytest.raises(InputError, match='assignment has 39 steps, history 40'):
        refine_assignment(walk[:-1], X, space=COLOUR)


def test_iterated_search_undoes_merges_that_the_local_search_keeps():
    # well separated 1-D places merged in fives: the greedy local search stops at
    # 84 % of the steps right, the iterated search recovers the true partition
    G, walk, X = _separated_history(0, spread=0.03)
    a0 = _coarse_start(walk, 5)
    plain, s_plain = refine_assignment(a0, X, space=SONAR)
    ils, s_ils = refine_assignment(a0, X, space=SONAR, iters=15, seed=2)
    truth = map_score(walk, X, 5, space=SONAR)['log_score']
    assert partition_accuracy(walk, plain) < 0.9 and s_plain < truth - 10
    assert partition_accuracy(walk, ils) == 1.0
    assert s_ils == pytest.approx(truth)


def test_search_iters_in_induce_pf_is_seeded_and_checked():
    walk, X = _wean_history(23, 60)
    a = induce_pf(X, 5, seed=4, space=COLOUR)
    b = induce_pf(X, 5, seed=4, space=COLOUR, search_iters=4)
    c = induce_pf(X, 5, seed=4, space=COLOUR, search_iters=4)
    assert b.log_score >= a.log_score - 1e-9
    assert b.assignment == c.assignment and b.log_score == c.log_score
    assert b.log_score == pytest.approx(map_score(b.assignment, X, 5, space=COLOUR)['log_score'])
    for bad in (-1, 1.5, True, 'x'):
        with pytest.raises(InputError):
            induce_pf(X, 5, seed=4, space=COLOUR, search_iters=bad)
    with pytest.raises(InputError):
        refine_assignment(walk, X, space=COLOUR, iters=-2)


def test_untracked_consistency_matches_tracked_online():
    # The mapper runs without per-particle consistency tracking and asks best() for
    # the published map's Hausdorff distance at every step; that must equal the
    # tracked value and keep working as the history's grams outgrow the first tables.
    space = FingerprintSpace('sonar_radius')
    walk = random_traversal(wh.wean_graph(), 150, seed=1)
    X = wh.sample_fingerprints(walk, 'sonar_radius', seed=1)
    untracked = ParticleFilter(space, n=5, particles=10, seed=0, track_consistency=False)
    tracked = ParticleFilter(space, n=5, particles=10, seed=0, track_consistency=True)
    for x in X:
        untracked.update(x)
        tracked.update(x)
        a, b = untracked.best(), tracked.best()
        assert a.assignment == b.assignment
        assert a.consistency == b.consistency     # the same distances, to the bit


# ------------------------------------------------------------------ unseen-gram term

def _label_walk_grams(adj, labels, n):
    """Label sequences of all walks of n vertices of a boolean adjacency (brute force)."""
    out = []

    def extend(path):
        if len(path) == n:
            out.append(tuple(labels[v] for v in path))
            return
        for w in np.flatnonzero(adj[path[-1]]):
            extend(path + [int(w)])
    for v in range(len(adj)):
        extend([v])
    return out


@pytest.mark.parametrize('merge', [None, (0, 8), (1, 4)])
def test_gram_term_counts_the_map_walks_the_history_never_showed(merge):
    from topomap_ros.core.particle_filter import _GramTerm, label_features
    from topomap_ros.core.wean_hall import LOOKALIKE_LABELS as LOOKALIKES_DISCRETE
    walk = random_traversal(wh.wean_graph(), 120, seed=8)
    labels = [LOOKALIKES_DISCRETE[p] for p in walk]
    space = DiscreteSpace(sorted(set(LOOKALIKES_DISCRETE.values())))
    xs = label_features(space)(space.encode(labels))
    a = np.array(walk)
    if merge:
        a[a == merge[1]] = merge[0]
    verts = sorted(set(a.tolist()))
    idx = np.array([verts.index(v) for v in a])
    adj = np.zeros((len(verts), len(verts)), bool)
    adj[idx[:-1], idx[1:]] = True
    adj |= adj.T
    mu = np.stack([xs[idx == i].mean(axis=0) for i in range(len(verts))])
    lab = {i: LOOKALIKES_DISCRETE[v] for i, v in enumerate(verts)}
    seen = grams_of_history(labels, 3)
    unseen = sum(g not in seen for g in _label_walk_grams(adj, lab, 3))
    # sigma_l 0.5: one wrong position is a squared distance of 2 / 0.25 = 8 = saturation
    term = _GramTerm(xs, 3, weight=1.5, scale=8.0, inv_var=4.0)
    assert term.value(mu, adj) == pytest.approx(-1.5 * unseen)
    if merge:  # merging look-alikes creates walks across their neighbourhoods
        truth_idx = np.array([sorted(set(walk)).index(v) for v in walk])
        tadj = np.zeros((11, 11), bool)
        tadj[truth_idx[:-1], truth_idx[1:]] = True
        tadj |= tadj.T
        tmu = np.stack([xs[truth_idx == i].mean(axis=0) for i in range(11)])
        assert term.value(mu, adj) < term.value(tmu, tadj)


def test_gram_term_enters_refinement_and_map_score_alike():
    walk, X = _wean_history(37, 80)
    off = map_score(walk, X, 5, space=COLOUR, gram_weight=0.0)
    on = map_score(walk, X, 5, space=COLOUR, gram_weight=2.0)
    assert off['grams'] == 0.0 and on['grams'] < 0.0
    assert on['log_score'] == pytest.approx(off['log_score'] + on['grams'])
    a, s = refine_assignment(walk, X, space=COLOUR, gram_weight=2.0)
    assert s >= on['log_score'] - 1e-9
    assert map_score(a, X, 5, space=COLOUR, gram_weight=2.0)['log_score'] == pytest.approx(s)
    res = induce_pf(X, 5, seed=4, space=COLOUR, gram_weight=2.0)
    assert res.params['gram_weight'] == 2.0
    assert map_score(res.assignment, X, 5, space=COLOUR, gram_weight=2.0)['log_score'] == \
        pytest.approx(res.log_score)


@pytest.mark.parametrize('bad', [dict(gram_weight=-1.0), dict(gram_weight=float('nan')),
                                 dict(gram_scale=0.0), dict(gram_n=2)])
def test_gram_parameters_are_checked(bad):
    X = np.array([[1.2], [2.1], [1.2], [2.1], [1.2]])
    with pytest.raises(InputError):
        induce_pf(X, 1, space=SONAR, **bad)
    with pytest.raises(InputError):
        refine_assignment([0, 1, 0, 1, 0], X, space=SONAR, **bad)


@pytest.mark.parametrize('seed', [1397135628, 401703394])
def test_gram_term_recovers_colour_traversals_the_plain_refinement_misses(seed):
    # two of the fig10 traversals (seed 0) that the refinement without the term gets
    # wrong (the refinement alone: no second round on a whitened metric)
    from topomap_ros.core.pf_oracle import visited_subgraph
    from topomap_ros.experiments._pf_common import traversal
    walk, X = traversal('rgb_hist_5x5x5', 100, seed)
    truth = visited_subgraph(wh.wean_graph(), walk)
    plain = induce_pf(X, 5, seed=seed, space=COLOUR, gram_weight=0.0, whiten_labels=0)
    full = induce_pf(X, 5, seed=seed, space=COLOUR, whiten_labels=0)
    assert not structure_isomorphic(plain.graph, truth)
    assert structure_isomorphic(full.graph, truth)
    assert partition_accuracy(walk, full.assignment) > partition_accuracy(walk, plain.assignment)


def test_split_through_a_shared_neighbour_undoes_a_look_alike_merge():
    # 1 and 4 of Wean Hall both border 2: with the same label, their merge joins all
    # their visits through 2; only the split that ignores the links through 2 undoes it
    from topomap_ros.core.particle_filter import _Partition, label_features
    G, walk, X = _separated_history(3, length=150, spread=0.03)
    X = X.copy()
    w = np.array(walk)
    X[w == 4] += (1.0 + 0.3 * 1) - (1.0 + 0.3 * 4)   # 4 looks like 1
    merged = w.copy()
    merged[merged == 4] = 1
    xs = label_features(SONAR)(X)
    part = _Partition(xs, merged, 1.0, math.log(0.05), 1.0)
    idx = np.flatnonzero(part.a == 1)
    assert part._visit_groups(idx).max() == 0     # one group over all neighbours
    groups = part._visit_groups(idx, (2,))
    assert groups.max() == 1
    # visits that touch a neighbour other than 2 are grouped by place; a U-turn
    # 2 -> v -> 2 is equally likely at 1 or 4 (same label, same degree)
    crossing = np.array([not (w[t - 1] == 2 and t + 1 < len(w) and w[t + 1] == 2)
                         for t in idx])
    assert {frozenset(w[idx[crossing & (groups == g)]].tolist()) for g in (0, 1)} == \
        {frozenset([1]), frozenset([4])}
    before = part.total()
    score, improved = part.sweep_split(before)
    assert improved and score > before
    truth = _Partition(xs, w, 1.0, math.log(0.05), 1.0).total()
    assert score >= truth - 1e-9      # as good as the truth (the U-turns are a tie)


def _coupled_merge():
    """A separated history where 4 looks like 1 and 7 like 5, and both pairs merged.

    1-5 and 4-7 are edges, so the merged map has one edge for the two. Returns the walk,
    the label features and the merged assignment.
    """
    from topomap_ros.core.particle_filter import label_features
    _, walk, X = _separated_history(0, length=120, spread=0.03)
    X = X.copy()
    w = np.array(walk)
    X[w == 4] += 0.3 * (1 - 4)
    X[w == 7] += 0.3 * (5 - 7)
    merged = w.copy()
    merged[merged == 4] = 1
    merged[merged == 7] = 5
    return walk, label_features(SONAR)(X), merged


def test_deep_search_undoes_a_coupled_look_alike_merge():
    # 4 looks like 1 and 7 like 5; 1-5 and 4-7 are edges, so merging both pairs makes
    # one edge of the two: undoing one merge alone lowers the score, the greedy local
    # search stays merged, the look-ahead split (then a local search) undoes both
    from topomap_ros.core.particle_filter import _GramTerm, _Partition
    walk, xs, merged = _coupled_merge()
    gram = _GramTerm(xs, 3, 1.0, 8.0, 1.0)

    def partition(a):
        return _Partition(xs, np.unique(a, return_inverse=True)[1], 1.0, math.log(0.05),
                          1.0, 0.0, gram)
    truth = partition(np.array(walk)).total()
    part = partition(merged)
    greedy = part.local_search()
    greedy_acc = partition_accuracy(walk, part.compact_assignment())
    assert greedy < truth - 1.0
    deep = part.deep_search(greedy)
    assert deep >= truth - 1e-9
    assert deep == pytest.approx(part.total())
    assert partition_accuracy(walk, part.compact_assignment()) > greedy_acc + 0.05


def _missed_then_recovered(kind: str, seed: int, missing: dict, recovering: dict):
    """induce_pf on a 100-step Wean Hall traversal with two sets of options: the first
    map is not isomorphic to the visited truth, the second is, and the second's log_score
    is its map_score (the usual label term)."""
    from topomap_ros.core.pf_oracle import visited_subgraph
    from topomap_ros.experiments._pf_common import traversal
    walk, X = traversal(kind, 100, seed)
    truth = visited_subgraph(wh.wean_graph(), walk)
    space = FingerprintSpace(kind)
    missed = induce_pf(X, 5, seed=seed, space=space, **missing)
    recovered = induce_pf(X, 5, seed=seed, space=space, **recovering)
    assert not structure_isomorphic(missed.graph, truth)
    assert structure_isomorphic(recovered.graph, truth)
    assert map_score(recovered.assignment, X, 5, space=space)['log_score'] == \
        pytest.approx(recovered.log_score)
    return missed, recovered


@pytest.mark.parametrize('seed', [2471122328, 3864314740])
def test_deep_search_recovers_fused_traversals_the_greedy_refinement_misses(seed):
    # two of the pf-ablations fused traversals (seed 0); the refinement alone
    greedy, deep = _missed_then_recovered('sonar_radius+rgb_hist_5x5x5', seed,
                                          {'deep_search': False, 'whiten_labels': 0},
                                          {'whiten_labels': 0})
    assert deep.log_score > greedy.log_score


def test_deep_search_flag_is_checked():
    X = np.array([[1.2], [2.1], [1.2], [2.1], [1.2]])
    with pytest.raises(InputError):
        induce_pf(X, 1, space=SONAR, deep_search='yes')


@pytest.mark.parametrize('seed', [1582765735, 47291947])
def test_whitened_label_metric_recovers_colour_traversals_missed_without_it(seed):
    # two of the fig10 tuning traversals (seed 1) whose map without it is wrong; the
    # result is scored with the usual isotropic label term
    _missed_then_recovered('rgb_hist_5x5x5', seed, {'whiten_labels': 0}, {'whiten_labels': 1})


@pytest.mark.parametrize('kind, rounds', [('rgb_hist_5x5x5', 1),
                                          ('sonar_radius+rgb_hist_5x5x5', 1),
                                          ('rgb_chroma_5x5x5', 1), ('sonar_radius', 0)])
def test_whiten_labels_defaults_to_the_kinds_rounds(kind, rounds):
    from topomap_ros.core.particle_filter import default_whiten_labels
    from topomap_ros.experiments._pf_common import traversal
    space = FingerprintSpace(kind)
    assert default_whiten_labels(space) == rounds
    _, X = traversal(kind, 60, 1582765735)
    got = induce_pf(X, 5, seed=3, space=space)
    assert list(got.assignment) == list(induce_pf(X, 5, seed=3, space=space,
                                                  whiten_labels=rounds).assignment)
    assert default_whiten_labels(VectorSpace(3)) == 0    # no kind: off


def test_whitened_labels_keep_the_unit_and_weigh_down_the_within_vertex_directions():
    from topomap_ros.core.particle_filter import whitened_labels
    rng = np.random.default_rng(0)
    a = np.repeat(np.arange(6), 20)
    means = np.zeros((6, 5))
    means[:, 0] = np.arange(6) * 2.0            # the vertices differ along axis 0 ...
    xs = means[a] + rng.normal(size=(len(a), 5)) * [0.2, 3.0, 1.0, 1.0, 1.0]
    z = whitened_labels(xs, a)                  # ... their observations along axis 1

    def within(f):
        m = np.stack([f[a == v].mean(axis=0) for v in range(6)])
        return float(((f - m[a]) ** 2).sum()), m
    ss_x, mx = within(xs)
    ss_z, mz = within(z)
    assert ss_z == pytest.approx(ss_x)
    gap = lambda m, ss: float(((m[1] - m[0]) ** 2).sum()) / (ss / len(a))  # noqa: E731
    assert gap(mz, ss_z) > 5 * gap(mx, ss_x)
    # 1-D features and assignments without a repeated vertex are left alone
    np.testing.assert_allclose(whitened_labels(xs[:, :1], a), xs[:, :1])
    np.testing.assert_allclose(whitened_labels(xs[:3], [0, 1, 2]), xs[:3])


@pytest.mark.parametrize('bad', [-1, 11, 1.5, True, 'one'])
def test_whiten_labels_rounds_are_checked(bad):
    X = np.array([[1.2], [2.1], [1.2], [2.1], [1.2]])
    with pytest.raises(InputError, match='whiten_labels'):
        induce_pf(X, 1, space=SONAR, whiten_labels=bad)


def test_link_groups_join_items_through_shared_ends_except_skipped():
    from topomap_ros.core.particle_filter import _link_groups
    ends = [[0, 3], [3], [6, 9], [2, 6], [2]]
    feats = np.array([[0.0], [0.1], [5.0], [5.1], [4.9]])
    # [0, 3], [3] form one component, [6, 9], [2, 6], [2] another
    g = _link_groups(ends, feats)
    assert len({g[0], g[1]}) == 1 and len({g[2], g[3], g[4]}) == 1 and g[0] != g[2]
    # skipping 6 cuts [6, 9] from [2, 6]; [2] follows [2, 6]
    g = _link_groups(ends, feats, skip=(6,))
    assert g.max() == 2 and g[3] == g[4] and g[2] not in (g[0], g[3])
    # an item with only skipped ends joins the group with the nearest feature mean
    g = _link_groups(ends, feats, skip=(2, 6))
    assert g[4] == g[2] and g[3] == g[2]


def test_pair_split_candidates_include_the_unmerged_coupled_pair():
    # the coupled merge of the deep-search test: one of the pair splits of the merged
    # edge (1/4)-(5/7) is (nearly) the true partition
    from topomap_ros.core.particle_filter import _Partition
    walk, xs, merged = _coupled_merge()
    part = _Partition(xs, np.unique(merged, return_inverse=True)[1], 1.0, math.log(0.05), 1.0)
    start = partition_accuracy(walk, part.compact_assignment())
    cands = part._pair_splits(10 ** 6)
    assert cands and all(len(c) == len(walk) for c in cands)
    best = max(partition_accuracy(walk, c.tolist()) for c in cands)
    assert start < 0.9 and best >= 0.97


@pytest.mark.parametrize('seed', [2078861726, 31145354])
def test_pair_splits_recover_colour_traversals_the_single_splits_miss(seed, monkeypatch):
    # two of the fig10 traversals (seed 0): chains of merged look-alike pairs (the
    # refinement alone)
    from topomap_ros.core.pf_oracle import visited_subgraph
    from topomap_ros.experiments._pf_common import traversal
    walk, X = traversal('rgb_hist_5x5x5', 100, seed)
    truth = visited_subgraph(wh.wean_graph(), walk)
    full = induce_pf(X, 5, seed=seed, space=COLOUR, whiten_labels=0)
    monkeypatch.setattr(pf_refine, 'PAIR_SPLITS', 0)
    single = induce_pf(X, 5, seed=seed, space=COLOUR, whiten_labels=0)
    assert not structure_isomorphic(single.graph, truth)
    assert structure_isomorphic(full.graph, truth)
    assert full.log_score > single.log_score


@pytest.mark.parametrize('kwargs', [dict(psi=0), dict(psi=1.5), dict(sigma_l=0),
                                    dict(sigma_l=float('inf')), dict(walk_weight=-1),
                                    dict(edge_cost=float('nan')), dict(psi='x')])
def test_bad_target_parameters_are_input_errors(kwargs):
    X = np.array([[1.0], [2.0], [1.0], [2.0]])
    with pytest.raises(InputError, match=next(iter(kwargs))):
        refine_assignment([0, 1, 0, 1], X, space=SONAR, **kwargs)
    with pytest.raises(InputError, match=next(iter(kwargs))):
        ParticleFilter(SONAR, n=3, **kwargs)


def test_unhashable_labels_and_unknown_score_mode_are_input_errors():
    with pytest.raises(InputError, match='hashable'):
        induce_pf_labels([['a'], ['b']], 3)
    X = np.array([[1.0], [2.0], [1.0], [2.0]])
    with pytest.raises(InputError, match='mode'):
        map_score([0, 1, 0, 1], X, 3, space=SONAR, mode='replayed')


# ------------------------------------------------------- magnitudes and long histories

@pytest.mark.filterwarnings('error')
def test_optimal_resample_weights_far_below_the_largest():
    # the tail sum e^-720 made c = 1 / tail overflow (RuntimeWarning), and the
    # float loop then kept the two largest instead of thinning the second slot
    logw = np.array([0.0, -720.0, -725.0, -730.0])
    rest = np.logaddexp.reduce(logw[1:])
    picks = []
    for seed in range(400):
        idx, lw = optimal_resample(logw, 2, np.random.default_rng(seed))
        assert idx[0] == 0 and len(idx) == 2 and idx[1] in (1, 2, 3)
        # the thinned slot weighs the whole rest: 1 / c = sum_{i >= 1} q_i
        assert np.allclose(lw, [-np.logaddexp(0.0, rest), rest - np.logaddexp(0.0, rest)],
                           rtol=0, atol=1e-12)
        picks.append(int(idx[1]))
    # drawn in proportion to their weights: 1 : e^-5 : e^-10
    assert 0.97 < picks.count(1) / len(picks) < 1.0 and picks.count(3) <= 2


@pytest.mark.filterwarnings('error')
def test_negligible_children_do_not_change_the_resampling():
    # Children 730 nats below the rest (subnormal weights) send the resampling through
    # its log-space path; it must choose what the linear path chooses without them.
    base = np.log(np.array([0.5, 0.3] + [0.2 / 50] * 50))
    tiny = np.full(5, -730.0)
    for seed in range(50):
        idx, lw = optimal_resample(base, 10, np.random.default_rng(seed))
        idx2, lw2 = optimal_resample(np.concatenate([tiny, base]), 10,
                                     np.random.default_rng(seed))
        assert (idx2 - 5).tolist() == idx.tolist()
        assert np.allclose(lw2, lw, rtol=0, atol=1e-12)
    for m in (3, 12):   # fewer children than N: all kept, log weights exact
        logw = np.array([0.0] + [-730.0] * (m - 1))
        idx, lw = optimal_resample(logw, 12, np.random.default_rng(0))
        assert idx.tolist() == list(range(m))
        assert np.allclose(lw, logw - np.logaddexp.reduce(logw), rtol=0, atol=1e-12)


@pytest.mark.filterwarnings('error')
def test_long_histories_and_a_tiny_psi_raise_no_warnings():
    # 3000 steps (were RuntimeWarning: overflow in scalar divide once the children's
    # weights span more than about 708 nats) and psi = 1e-320 (log psi = -737: a new
    # vertex's weight is subnormal)
    r = induce_pf_labels(['A', 'B'] * 1500, 3, seed=0)
    assert r.graph.number_of_nodes() == 2 and r.graph.number_of_edges() == 1
    r = induce_pf_labels(['A', 'B'] * 50, 3, seed=0, psi=1e-320)
    assert r.graph.number_of_nodes() == 2 and r.graph.number_of_edges() == 1
    rng = np.random.default_rng(0)
    X = np.array([[0.0, 0.0], [5.0, 5.0]] * 1500) + rng.normal(0, 0.1, (3000, 2))
    r = induce_pf(X, 3, seed=0, refine=False)
    assert r.graph.number_of_nodes() == 2 and r.graph.number_of_edges() == 1


@pytest.mark.parametrize('space, x', [
    (VectorSpace(2), [1e155, 2.0]),                  # its square overflowed
    (VectorSpace(2), [-1.01e100, 2.0]),
    (VectorSpace(2, scale=1e-3), [1e98, 0.0]),        # 1e101 in units of the scale
    (VectorSpace(1, scale=1e-300), [1e10]),           # overflows when scaled
    (DiscreteSpace(['a', 'b']), [1e300, 0.0]),
])
def test_values_beyond_max_magnitude_are_refused_at_validation(space, x):
    with pytest.raises(InputError, match='too large: at most 1e\\+100'):
        space.validate(x)
    with pytest.raises(InputError, match='too large'):
        space.validate(np.array([x, x]))
    with pytest.raises(InputError, match='too large'):
        ParticleFilter(space, n=3).update(np.array(x))
    space.validate(np.clip(x, -1e100 * space.scale, 1e100 * space.scale))


def test_huge_fingerprints_are_an_input_error_not_a_crash():
    # was: RuntimeWarnings, then TypeError 'NoneType' object is not iterable (refinement)
    mag = np.array([[w * 1e155 + 1, 2.0] for w in [0, 1] * 5])
    for call in (lambda: induce_pf(mag, 3, seed=0),
                 lambda: refine_assignment([0, 1] * 5, mag),
                 lambda: map_score([0, 1] * 5, mag, 3),
                 lambda: ParticleFilter(VectorSpace(2), n=3, gamma_env=mag)):
        with pytest.raises(InputError, match='magnitude 1e\\+155 is too large'):
            call()
    grams = np.stack([mag[:3], mag[1:4]])          # (G, n, D) grams
    with pytest.raises(InputError, match='gamma_env value of magnitude'):
        ParticleFilter(VectorSpace(2), n=3, gamma_env=grams)


def test_spaces_without_bounds_are_checked_in_the_filter():
    class Loose:      # a duck-typed space whose validate only converts
        dim, scale = 2, 1.0

        def validate(self, x):
            return np.asarray(x, dtype=float)

        def distance(self, a, b):
            return np.abs(np.asarray(a) - np.asarray(b)).max(axis=-1)

    pf = ParticleFilter(Loose(), n=3, seed=0)
    pf.update(np.array([1.0, 2.0]))
    with pytest.raises(InputError, match='too large'):
        pf.update(np.array([1e200, 2.0]))
    with pytest.raises(InputError, match='too large'):
        induce_pf(np.array([[1.0, 2.0], [1e200, 2.0], [1.0, 2.0]]), 1, space=Loose())


@pytest.mark.filterwarnings('error')
def test_values_up_to_max_magnitude_work():
    X = np.array([[w * 1e100 + 1, 2.0] for w in [0, 1] * 5])
    r = induce_pf(X, 3, seed=0)
    assert r.graph.number_of_nodes() == 2 and r.graph.number_of_edges() == 1
    assert r.assignment[0::2] == [r.assignment[0]] * 5 != r.assignment[1::2]


def test_refinement_falls_back_to_the_best_particle_without_a_finite_score(monkeypatch, caplog):
    # best_a stayed None when every start scored -inf or NaN: TypeError in the replay
    X = np.array([[1.0], [2.0], [1.0], [2.0], [1.0], [2.0]])
    pf = ParticleFilter(SONAR, n=3, seed=0, gamma_env=X)
    for x in X:
        pf.update(x)
    plain = pf.best()
    monkeypatch.setattr(pf_mod._Partition, 'total', lambda self: math.nan)
    with caplog.at_level('WARNING', logger=pf_mod.__name__):
        refined = pf.best(refine=True)
    assert 'no start has a finite score' in caplog.text
    assert refined.assignment == plain.assignment
    assert refined.log_score == plain.log_score


# ------------------------------------------------------------- found by mutation testing

@pytest.mark.parametrize('kw', [dict(), dict(edge_cost=2.0), dict(walk_weight=0.5, psi=0.2),
                                dict(weights='sequential'), dict(sigma_c=0.3),
                                dict(sigma_c=0.3, weights='sequential')])
def test_children_upper_bounds_equal_a_fresh_score_of_every_child(kw):
    # the vectorised O(D) deltas of _expand (label, prior, walk and edge terms) must give
    # each child's log target exactly as scoring the child's own statistics afresh
    # ('fresh'), or the parent's weight times pi_t(child) / pi_{t-1}(parent) ('sequential');
    # the child's consistency term is added later. With sigma_c, 'fresh' once subtracted
    # the parent's term too, favouring the children of less consistent parents.
    rng = np.random.default_rng(8)
    walk = random_traversal(wh.wean_graph(), 25, seed=rng)
    X = wh.sample_fingerprints(walk, 'sonar_radius', seed=rng)
    pf = ParticleFilter(SONAR, n=3, seed=0, **kw)
    checked, conses = 0, set()
    for x in X:
        x = np.asarray(x, float)
        xs = pf._phi(x)
        ub, parents, targets, _, labs = pf._expand(xs)
        for i in range(len(ub)):
            parent = pf._particles[parents[i]]
            if targets[i] == parent.cur:
                assert ub[i] == -np.inf                 # no self-loops
                continue
            child = pf._child_state(parent, int(targets[i]), x, xs, float(labs[i]))
            want = pf._log_pi_static(child)
            if pf.weights == 'sequential':
                want += parent.logw - (pf._log_pi_static(parent) + parent.cons)
            assert ub[i] == pytest.approx(want, rel=1e-9, abs=1e-9)
            checked += 1
            conses.add(parent.cons)
        pf.update(x)
    assert checked > 200
    assert len(conses) > 5 or 'sigma_c' not in kw     # the term did vary across parents


def test_fit_emissions_variance_has_bessels_correction_and_a_floor():
    em = fit_emissions({'a': [[0.0], [2.0]], 'b': [[5.0]]}, min_variance=1e-3)
    assert em.means.ravel().tolist() == [1.0, 5.0]
    # mean squared distance 1, times k / (k - 1) = 2; one recording: the floor
    assert em.variances.tolist() == [2.0, 1e-3]
    two_d = fit_emissions({0: [[0.0, 0.0], [2.0, 4.0]]})   # per component: (1 + 4) / 2 * 2
    assert two_d.variances.tolist() == [5.0]


def test_gaussian_and_kde_densities_are_normalised_densities():
    from scipy.stats import multivariate_normal
    rng = np.random.default_rng(3)
    db = {p: rng.normal(p, 0.5, size=(4 + p, 3)) for p in range(3)}
    scales = np.array([1.0, 2.0, 0.5])
    X = rng.normal(1.0, 1.0, size=(6, 3))
    em = fit_emissions(db, scales=scales)
    ld = em.log_density(X)
    for j in range(3):
        ref = multivariate_normal(em.means[j], em.variances[j] * np.eye(3)).logpdf(X / scales)
        assert np.allclose(ld[:, j], ref, rtol=0, atol=1e-9)
    kde = fit_emissions(db, scales=scales, model='kde', bandwidth=0.7)
    lk = kde.log_density(X)
    for j in range(3):
        R = db[j] / scales
        ref = np.log(np.mean([multivariate_normal(r, 0.49 * np.eye(3)).pdf(X / scales)
                              for r in R], axis=0))
        assert np.allclose(lk[:, j], ref, rtol=0, atol=1e-9)


def test_oracle_ignores_self_loops_and_refuses_repeated_places():
    G = nx.Graph([('a', 'b'), ('b', 'c'), ('c', 'a'), ('c', 'd')])
    L = G.copy()
    L.add_edge('c', 'c')                       # consecutive visits are distinct places
    E = np.random.default_rng(4).normal(size=(6, 4))
    order = ['a', 'b', 'c', 'd']
    assert forward_log_likelihood(L, E, order) == pytest.approx(
        forward_log_likelihood(G, E, order), rel=1e-12)
    E2 = np.full((4, 4), -10.0)
    E2[:, 2] = 0.0                             # every observation looks like c
    path = viterbi(L, E2, order)
    assert all(u != v for u, v in zip(path[:-1], path[1:]))
    with pytest.raises(InputError, match='places must not repeat'):
        viterbi(G, np.zeros((3, 4)), places=['a', 'b', 'a', 'c'])


@pytest.mark.parametrize('resampling', ['optimal', 'systematic'])
def test_temperature_divides_the_log_weights_before_resampling(monkeypatch, resampling):
    # "Tempering: resampling uses weights ** (1 / T)"
    seen = []
    for name in ('optimal_resample', 'systematic_resample'):
        real_fn = getattr(pf_filter, name)

        def spy(logw, size, rng, _real=real_fn):
            seen.append(np.array(logw, copy=True))
            return _real(logw, size, rng)
        monkeypatch.setattr(pf_filter, name, spy)
    _, _, X = _separated_history(2, length=12)
    pf = ParticleFilter(SONAR, n=3, seed=0, temperature=4.0, resampling=resampling)
    for x in X:
        ub = pf._expand(pf._phi(np.asarray(x, float)))[0]
        pf.update(x)
        assert np.allclose(seen[-1], ub / 4.0, rtol=1e-12, atol=0)
    assert len(seen) == len(X)


def test_reassign_sweep_removes_a_singleton_vertex_by_hand():
    # x = 0, 5, 0, 5, 0, 5 with the third 0 on a vertex of its own (2): moving it to
    # vertex 0 (same label) drops one vertex (+ -log psi) and vertex 1's second edge
    # (its 2 departures pay log 1 instead of log 2); the closed-form gain must say so
    from topomap_ros.core.particle_filter import _Partition
    xs = np.array([[0.0], [5.0], [0.0], [5.0], [0.0], [5.0]])
    part = _Partition(xs, np.array([0, 1, 0, 1, 2, 1]), 1.0, math.log(0.05), 1.0)
    before = part.total()
    assert before == pytest.approx(3 * math.log(0.05) - 2 * math.log(2))
    predicted, improved = part.sweep_reassign(before, exact=False)
    assert improved and part.a.tolist() == [0, 1, 0, 1, 0, 1]
    assert predicted == pytest.approx(2 * math.log(0.05))
    assert part.total() == pytest.approx(predicted)


def test_step_log_score_with_sigma_c_is_the_map_score_of_the_best_particle():
    # with sigma_c the consistency term -(d_H / sigma_c)^2 enters the weights and the
    # reported score; online, map_score of the best particle's assignment agrees
    _, _, X = _separated_history(4, length=14)
    pf = ParticleFilter(SONAR, n=3, seed=0, sigma_c=0.2)
    for t, x in enumerate(X):
        step = pf.update(x)
        if t < 3:
            continue
        a = pf._best_particle().assign
        ref = map_score(a, X[:t + 1], 3, space=SONAR, mode='online', sigma_c=0.2,
                        gram_weight=0.0)
        assert step.consistency == pytest.approx(ref['hausdorff'])
        assert step.log_score == pytest.approx(ref['log_score'], rel=1e-9, abs=1e-9)


# the screens skip candidates by a vectorised bound; they must change no decision

def _random_partitions(rng, n_maps=6):
    """Partitions of Wean Hall histories (sonar, colour): coarse, random and split ones."""
    from topomap_ros.core.particle_filter import label_features
    G = wh.wean_graph()
    for kind, space in (('sonar_radius', SONAR), ('rgb_hist_5x5x5', COLOUR)):
        for _ in range(n_maps):
            walk = random_traversal(G, 80, seed=rng)
            X = label_features(space)(wh.sample_fingerprints(walk, kind, seed=rng))
            a = np.array(walk)
            a[rng.random(len(a)) < 0.5] += 11        # most places split in two
            k = int(rng.integers(3, 14))
            b = rng.integers(0, k, len(a))           # and a random map
            for cand in (a, _coarse_start(walk), b):
                cand = cand.copy()
                for t in range(1, len(cand)):
                    while cand[t] == cand[t - 1]:
                        cand[t] = rng.integers(0, cand.max() + 2)
                yield X, np.unique(cand, return_inverse=True)[1]


@pytest.mark.parametrize('sweep', ['sweep_reassign', 'sweep_merge'])
def test_screened_sweeps_make_the_moves_of_the_unscreened_ones(sweep):
    from topomap_ros.core.particle_filter import _GramTerm, _Partition
    rng = np.random.default_rng(11)
    changed = 0
    for X, a in _random_partitions(rng):
        gram = _GramTerm(X, 3, 1.0, 8.0, 1.0)
        for lw, ec, g in ((1.0, 0.0, None), (0.6, 2.0, None), (0.0, 0.0, None),
                          (1.0, 0.0, gram)):
            out = []
            for screen in (True, False):
                part = _Partition(X, a, 1.0, math.log(0.05), lw, ec, g)
                part.screen = screen
                out.append((getattr(part, sweep)(part.total()), part.a.copy()))
            assert out[0][0] == out[1][0]
            assert np.array_equal(out[0][1], out[1][1])
            changed += bool(out[0][0][1])
    assert changed >= 40  # the sweeps did move (out of 144 cases)


def test_merge_screen_closed_form_equals_the_rebuilt_score():
    from topomap_ros.core.particle_filter import _Partition
    rng = np.random.default_rng(12)
    checked = 0
    for X, a in _random_partitions(rng, n_maps=3):
        for lw, ec in ((1.0, 0.0), (0.6, 2.0)):
            part = _Partition(X, a, 1.0, math.log(0.05), lw, ec)
            base = part.total()
            alive = np.flatnonzero(part.c > 0).tolist()
            pairs = [(u, v) for i, u in enumerate(alive) for v in alive[i + 1:]
                     if part.N[u, v] == 0]
            for (u, v) in pairs:
                new_a = part.a.copy()
                new_a[new_a == v] = u
                merged = _Partition(X, new_a, 1.0, math.log(0.05), lw, ec).total()
                # the screen keeps exactly the merges that score above a threshold
                for thr in (merged - base - 1e-3, merged - base + 1e-3):
                    keep = part._merge_screen([(u, v)], base + thr - 1e-9)[0]
                    assert keep == (thr < merged - base)
                checked += 1
    assert checked > 200


def test_reassign_screen_gains_equal_the_rebuilt_scores():
    # the screen's best gain of every step = the best score change of moving that step
    # to another vertex (not its neighbours') or a new one, rebuilt from scratch
    from topomap_ros.core.particle_filter import _Partition, _log_deg
    rng = np.random.default_rng(13)
    checked = 0
    for X, a in itertools.islice(_random_partitions(rng, n_maps=2), 0, None, 2):
        for lw, ec in ((1.0, 0.0), (0.6, 2.0)):
            part = _Partition(X, a, 1.0, math.log(0.05), lw, ec)
            base = part.total()
            free = part._free_vertex()
            part._ensure(free)
            alive = np.flatnonzero(part.c > 0)
            cb = part.c[alive]
            best, margin = part._reassign_screen(
                0, part.T, free, alive, part.s1[alive] / cb[:, None], cb / (cb + 1) * part.inv_var,
                (part.N > 0).sum(axis=1), np.inf, _log_deg(part.T + 4))
            assert best.shape == margin.shape == (part.T,)
            for t in range(0, part.T, 7):
                nb = {int(part.a[s]) for s in (t - 1, t + 1) if 0 <= s < part.T}
                targets = [int(b) for b in alive if b != part.a[t] and b not in nb]
                if part.c[part.a[t]] > 1:
                    targets.append(free)
                scores = []
                for b in targets:
                    new_a = part.a.copy()
                    new_a[t] = b
                    scores.append(_Partition(X, new_a, 1.0, math.log(0.05), lw, ec).total())
                want = max(scores, default=-np.inf) - base
                assert best[t] == pytest.approx(want, abs=1e-6)
                checked += 1
    assert checked > 100


def _reassign_by_rebuilding(part, window=np.inf):
    """The single-step sweep done naively: each step in turn, each target rebuilt."""
    from topomap_ros.core.particle_filter import _Partition
    for t in range(part.T):
        base = part.total()
        u = int(part.a[t])
        nb = {int(part.a[s]) for s in (t - 1, t + 1) if 0 <= s < part.T}
        targets = [int(b) for b in np.flatnonzero(part.c > 0) if b != u and b not in nb]
        if part.c[u] > 1:
            targets.append(part._free_vertex())
        best, best_b = 1e-9, None
        for b in targets:
            new_a = part.a.copy()
            new_a[t] = b
            gain = _Partition(part.xs, new_a, part.inv_var, part.log_psi, part.lw,
                              part.edge_cost).total() - base
            if gain > best:
                best, best_b = gain, b
        if best_b is not None:
            part.a[t] = best_b
            part.rebuild()


def test_reassign_sweep_makes_the_moves_of_a_step_by_step_rebuilt_sweep():
    # an independent reference for the screened runs: sparse moves (coarse or split
    # truths) and dense ones (random maps), with and without the edge prior
    from topomap_ros.core.particle_filter import _Partition
    rng = np.random.default_rng(14)
    moved = 0
    for X, a in _random_partitions(rng, n_maps=2):
        X, a = X[:60], np.unique(a[:60], return_inverse=True)[1]
        for ec in (0.0, 2.0):
            part = _Partition(X, a, 1.0, math.log(0.05), 1.0, ec)
            part.sweep_reassign(part.total(), window=np.inf)
            ref = _Partition(X, a, 1.0, math.log(0.05), 1.0, ec)
            _reassign_by_rebuilding(ref)
            assert np.array_equal(part.a, ref.a)
            moved += int((part.a != a).sum())
    assert moved > 100


@pytest.mark.parametrize('resampling', ['optimal', 'systematic'])
def test_children_that_are_all_infinitely_inconsistent_are_still_resampled(resampling):
    # an edgeless map has no walk of 3 vertices: every child's consistency term is -inf,
    # and more children (9 per particle) than max_scored (3 N) are scored
    G = nx.Graph()
    for i in range(8):
        G.add_node(i, label=np.array([0.5 + 0.2 * i]), count=1)
    X = np.array([[0.5], [0.7], [0.5], [0.9], [0.7]])
    pf = ParticleFilter(SONAR, n=3, particles=2, seed=0, sigma_c=0.5, initial_map=G,
                        gamma_env=X, resampling=resampling)
    step = pf.update(X[0])
    assert pf.t == 1 and step.current_place == 0  # the vertex whose label is X[0]


def test_sequential_weights_are_tempered_once_not_at_every_step():
    # with every child kept, the carried SMC weight is the target pi_t itself, however
    # the resampling was tempered
    X = np.array([[0.5], [1.0], [0.55], [1.02], [0.52]])
    for T in (1.0, 2.0):
        pf = ParticleFilter(SONAR, n=1, particles=1000, seed=0, weights='sequential',
                            temperature=T, prune=np.inf)
        for x in X:
            pf.update(x)
        lp = np.array([pf._log_pi_static(p) for p in pf._particles])
        lw = np.array([p.logw for p in pf._particles])
        np.testing.assert_allclose(lw, lp - np.logaddexp.reduce(lp), atol=1e-9)


def test_new_vertex_is_reported_for_new_vertices_only_with_an_initial_map():
    # an initial-map vertex of count 1 visited for the first time is not a new vertex
    G = nx.Graph([(0, 1)])
    G.add_node(0, label=np.array([1.0]), count=1)
    G.add_node(1, label=np.array([2.0]), count=1)
    pf = ParticleFilter(SONAR, n=1, particles=5, seed=0, initial_map=G)
    assert not pf.update(np.array([1.0])).new_vertex      # vertex 0 of the map
    step = pf.update(np.array([5.0]))                     # nothing like it in the map
    assert step.new_vertex and step.n_vertices == 3


def test_chroma_kinds_have_the_colour_defaults_and_their_own_measured_spreads():
    from topomap_ros.core.particle_filter import (DEFAULTS, HELLINGER_SCALES, LABEL_SCALES,
                                                  default_params, label_features)
    chroma = FingerprintSpace('rgb_chroma_5x5x5')
    fused = FingerprintSpace('sonar_radius+rgb_chroma_5x5x5')
    assert default_params(chroma) == DEFAULTS['rgb_hist_5x5x5']
    assert default_params(fused) == DEFAULTS['sonar_radius+rgb_hist_5x5x5']
    # the spreads, recomputed as LABEL_SCALES says: pooled RMS distance to the place mean
    db = wh.database('rgb_chroma_5x5x5')
    for f, table in ((lambda h: h, LABEL_SCALES), (np.sqrt, HELLINGER_SCALES)):
        sq = np.concatenate([((f(r) - f(r).mean(0)) ** 2).sum(1) for r in db.values()])
        assert math.sqrt(sq.mean()) == pytest.approx(table['rgb_chroma_5x5x5'], abs=1e-3)
    # a histogram: the label term takes it in the Hellinger embedding
    h = db[0][0]
    assert np.allclose(label_features(chroma)(h), np.sqrt(h) / 0.039)
    x = np.concatenate([[1.5], h])
    phi = label_features(fused)(x)
    assert np.allclose(phi[1:], np.sqrt(h) / (0.039 * math.sqrt(2)))
    assert phi[0] == pytest.approx(1.5 / (0.095 * math.sqrt(2)))


def test_a_step_reports_a_consistency_when_the_filter_computes_one_and_nan_otherwise():
    # sigma_c weights the particles by it: computed at every step whatever
    # track_consistency says, and reported; neither: NaN
    _, _, X = _separated_history(6, length=20)
    weighted = ParticleFilter(SONAR, n=3, seed=0, sigma_c=1.0, track_consistency=False)
    steps = [weighted.update(x) for x in X]
    assert all(np.isfinite(s.consistency) and s.consistency >= 0 for s in steps)
    assert steps[-1].consistency == pytest.approx(weighted.best().consistency, abs=1e-12)
    untracked = ParticleFilter(SONAR, n=3, seed=0, track_consistency=False)
    assert all(np.isnan(untracked.update(x).consistency) for x in X)


@pytest.mark.parametrize('first, kind', [([1.2], 'sonar_radius'), ([0.5, 2.0], 'vector_2')])
def test_a_filter_without_a_space_takes_it_from_the_first_fingerprint(first, kind):
    pf = ParticleFilter(n=3, seed=0)
    step = pf.update(first)
    assert pf.space.kind == kind and step.t == 0 and step.n_vertices == 1
    np.testing.assert_array_equal(pf.history, [first])


@pytest.mark.parametrize('first, words', [
    ([], r'one fingerprint \(D,\) expected, got shape \(0,\)'),
    ([[1.0]], r'got shape \(1, 1\)'),
    (['x'], 'fingerprint is not numeric'),
])
def test_a_filter_without_a_space_refuses_a_first_fingerprint_of_no_length(first, words):
    pf = ParticleFilter(n=3, seed=0)
    with pytest.raises(InputError, match=words):
        pf.update(first)
    assert pf.space is None and pf.t == 0
