"""Bad input to the core's public functions raises the core's InputError with a one-line
message that names the argument, not a numpy, networkx or Python error from deep inside."""

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import (
    consistency, environments, exact, fingerprints, grams, isomorphism, layout, mapio, pf_oracle,
    recorded, sls)
from topomap_ros.core import particle_filter as pf
from topomap_ros.core.errors import InputError

MAP = nx.path_graph(3)
nx.set_node_attributes(MAP, dict(enumerate('ABA')), 'label')
GAMMA = grams.grams_of_graph(MAP, 3)


def one_line(exc_info):
    message = str(exc_info.value)
    assert message and '\n' not in message
    return message


@pytest.mark.parametrize('not_a_graph', [None, [0, 1, 2], np.eye(3)], ids=type)
@pytest.mark.parametrize('call', [
    lambda G: grams.grams_of_graph(G, 3),
    lambda G: grams.gram_array(G, 3),
    lambda G: grams.count_grams(G, 3),
    lambda G: grams.check_undirected(G),
    lambda G: consistency.is_consistent(G, GAMMA, 3),
    lambda G: consistency.grams_within(G, GAMMA, 3),
    lambda G: consistency.walk_label_sequences(G, 0, 3),
    lambda G: isomorphism.is_label_isomorphic(G, MAP),
    lambda G: isomorphism.is_label_isomorphic(MAP, G),
    lambda G: isomorphism.structure_isomorphic(G, MAP),
    lambda G: mapio.map_to_json(G),
], ids=['grams_of_graph', 'gram_array', 'count_grams', 'check_undirected', 'is_consistent',
        'grams_within', 'walk_label_sequences', 'is_label_isomorphic G1',
        'is_label_isomorphic G2', 'structure_isomorphic', 'map_to_json'])
def test_a_map_that_is_not_a_graph_is_refused(call, not_a_graph):
    with pytest.raises(InputError) as exc:
        call(not_a_graph)
    assert 'must be a networkx graph, got ' + type(not_a_graph).__name__ in one_line(exc)


def test_writing_a_map_that_is_not_a_graph_writes_nothing(tmp_path):
    for write in (mapio.write_map_json, mapio.write_graphml):
        with pytest.raises(InputError, match='networkx graph, got list'):
            write(tmp_path / 'map', [0, 1])
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize('history, what', [
    ({'A', 'B', 'C'}, 'got a set, which has no order'),
    (frozenset('AB'), 'got a frozenset, which has no order'),
    ({'A': 0, 'B': 1, 'C': 2}, 'got a dict, which has no order'),
    (None, 'got NoneType'),
    (7, 'got int'),
])
@pytest.mark.parametrize('call', [
    lambda h: grams.grams_of_history(h, 1),
    lambda h: exact.solve_exact_history(h, 1),
    lambda h: pf.induce_pf_labels(h, 1, seed=0),
], ids=['grams_of_history', 'solve_exact_history', 'induce_pf_labels'])
def test_a_history_must_be_an_ordered_sequence(call, history, what):
    with pytest.raises(InputError) as exc:
        call(history)
    assert 'a history must be a sequence of labels' in one_line(exc)
    assert what in str(exc.value)


@pytest.mark.parametrize('gamma', [None, 3, 'ABA', b'AB'])   # text: no set of tuples
def test_a_gram_set_that_is_no_collection_is_refused(gamma):
    with pytest.raises(InputError) as exc:
        grams.gram_length(gamma)
    assert 'a gram set must be a collection of tuples' in one_line(exc)


@pytest.mark.parametrize('adj, match', [
    ('x', 'matrix of booleans or numbers'),
    ([['a', 'b'], ['c', 'd']], 'matrix of booleans or numbers'),
    ([[0, 1], [1]], 'matrix of booleans or numbers'),
    ([[0.0, np.nan], [np.nan, 0.0]], 'adjacency holds NaN'),
])
@pytest.mark.parametrize('call', [grams.count_walks, grams.walks_of_adjacency,
                                  grams.check_walk_count])
def test_an_adjacency_of_text_or_nan_is_refused(call, adj, match):
    # bool('x') and bool(nan) are True: a matrix of text or NaN read as all edges
    with pytest.raises(InputError, match=match) as exc:
        call(adj, 3)
    one_line(exc)


def test_a_walk_limit_that_is_no_number_is_refused():
    adj = nx.to_numpy_array(MAP, dtype=bool)
    for call in (grams.walks_of_adjacency, grams.check_walk_count):
        with pytest.raises(InputError, match="limit must be a number, got 'many'"):
            call(adj, 3, limit='many')
        with pytest.raises(InputError, match='limit must be >= 0'):
            call(adj, 3, limit=-1)
    assert len(grams.walks_of_adjacency(adj, 3, limit=float('inf'))) == 6   # 010 012 101 ...


@pytest.mark.parametrize('bad, match', [([1], 'is unhashable'), (float('nan'), 'NaN label')])
@pytest.mark.parametrize('call', [
    lambda G: consistency.walk_label_sequences(G, 0, 3),
    lambda G: consistency.new_walk_grams(G, 0, 3),
], ids=['walk_label_sequences', 'new_walk_grams'])
def test_walks_refuse_an_unhashable_or_nan_label(call, bad, match):
    # as grams_of_graph does: a list label failed in set(), a NaN one became a label of its
    # own
    G = MAP.copy()
    G.nodes[1]['label'] = bad
    with pytest.raises(InputError, match=match) as exc:
        call(G)
    one_line(exc)
    with pytest.raises(InputError, match=match):
        grams.grams_of_graph(G, 3)


def test_solve_exact_history_names_an_unknown_keyword():
    with pytest.raises(InputError) as exc:
        exact.solve_exact_history(list('ABA'), 1, time_limt=5)
    message = one_line(exc)
    assert 'solve_exact_history got unknown keyword(s) time_limt' in message
    assert 'time_limit' in message


X = np.eye(2)[[0, 1, 0, 1, 0]]


@pytest.mark.parametrize('kwargs, match', [
    (dict(sigma=0.5), r'unknown parameter\(s\) sigma; known: .*sigma_l'),
    (dict(space='sonar'), 'space must be a fingerprint space .* got str'),
    (dict(refine='no'), "refine must be True, False or None, got 'no'"),
    (dict(cluster_starts=1), 'cluster_starts must be True or False, got 1'),
])
def test_induce_pf_refuses_unknown_or_mistyped_arguments(kwargs, match):
    # 'no' is truthy: refine='no' refined; an unknown keyword was a TypeError of
    # ParticleFilter.__init__, a str space an AttributeError
    with pytest.raises(InputError, match=match) as exc:
        pf.induce_pf(X, 1, seed=0, **kwargs)
    one_line(exc)


def test_induce_pf_labels_refuses_a_space_and_unknown_parameters():
    with pytest.raises(InputError, match='space is not a parameter'):
        pf.induce_pf_labels(list('ABABA'), 1, seed=0, space=pf.VectorSpace(2))
    with pytest.raises(InputError, match=r'unknown parameter\(s\) bogus'):
        pf.induce_pf_labels(list('ABABA'), 1, seed=0, bogus=1)
    r = pf.induce_pf_labels(list('ABABA'), 1, seed=0, passes=2, track_consistency=True)
    assert r.graph.number_of_nodes() == 2


def test_a_discrete_space_of_no_labels_is_refused():
    with pytest.raises(InputError, match='must be a sequence of labels, got NoneType'):
        pf.DiscreteSpace(None)


@pytest.mark.parametrize('kind', [None, 5])
def test_is_3d_histogram_kind_refuses_a_kind_that_is_no_string(kind):
    with pytest.raises(InputError, match='a fingerprint kind is a string'):
        fingerprints.is_3d_histogram_kind(kind)


@pytest.mark.parametrize('call', [
    mapio.read_map_json, mapio.read_graphml, mapio.read_grams_file,
    mapio.read_history_file, mapio.read_fingerprints_file,
    lambda p: mapio.write_map_json(p, MAP), lambda p: mapio.write_graphml(p, MAP),
    mapio.replace_target,
], ids=['read_map_json', 'read_graphml', 'read_grams_file', 'read_history_file',
        'read_fingerprints_file', 'write_map_json', 'write_graphml', 'replace_target'])
@pytest.mark.parametrize('path', [None, 3])
def test_a_path_that_is_no_path_is_refused(call, path):
    with pytest.raises(InputError) as exc:
        call(path)
    assert 'a file path must be a string or os.PathLike, got ' in one_line(exc)


@pytest.mark.parametrize('call, name', [
    (exact.solve_exact, 'check_unique'), (exact.solve_exact, 'connected'),
    (exact.solve_exact, 'minimize_edges'), (sls.induce_sls, 'prefer_fewer_edges'),
    (sls.induce_sls, 'require_connected'), (sls.induce_sls, 'keep_graphs'),
], ids=lambda x: getattr(x, '__name__', x))
def test_a_flag_that_is_no_bool_is_refused(call, name):
    # a string is truthy whatever it says: connected='no' asked for a connected map
    with pytest.raises(InputError, match=f"{name} must be True or False, got 'no'") as exc:
        call(GAMMA, 3, **{name: 'no'})
    one_line(exc)
    assert call(GAMMA, 3, **{name: np.bool_(True)}).graph.number_of_nodes() == 2


def test_sls_trial_and_identifiable_refuse_a_flag_that_is_no_bool():
    with pytest.raises(InputError, match="prefer_fewer_edges must be True or False, got 1"):
        sls.sls_trial(GAMMA, 3, seed=0, prefer_fewer_edges=1)
    with pytest.raises(InputError, match="require_connected must be True or False"):
        sls.sls_trial(GAMMA, 3, seed=0, require_connected='yes')
    with pytest.raises(InputError, match="connected must be True, False or None, got 'no'"):
        exact.identifiable(MAP, 3, connected='no')
    with pytest.raises(InputError, match='minimize_edges must be True or False'):
        exact.identifiable(MAP, 3, minimize_edges='no')
    assert exact.identifiable(MAP, 3, connected=np.bool_(True)) is exact.identifiable(MAP, 3)


GRID = environments.grid_environment(9, 'full', 0.5, seed=0)


@pytest.mark.parametrize('call', [
    lambda G: environments.random_traversal(G, 5, seed=0),
    lambda G: environments.history_of(G, [0]),
    lambda G: layout.incremental_layout(G),
    lambda G: pf_oracle.viterbi(G, np.zeros((3, 9))),
    lambda G: pf_oracle.forward_log_likelihood(G, np.zeros((3, 9))),
    lambda G: pf_oracle.visited_subgraph(G, [0]),
], ids=['random_traversal', 'history_of', 'incremental_layout', 'viterbi',
        'forward_log_likelihood', 'visited_subgraph'])
def test_the_experiment_helpers_refuse_a_graph_that_is_none(call):
    with pytest.raises(InputError) as exc:
        call(None)
    assert 'G must be a networkx graph, got NoneType' in one_line(exc)


@pytest.mark.parametrize('call, match', [
    (lambda: environments.history_of(GRID, None), 'the walk must be a sequence of vertices'),
    (lambda: pf_oracle.visited_subgraph(GRID, None), 'the walk must be a sequence of places'),
    (lambda: pf_oracle.vertex_matching(None, None), 'truth must be a sequence of places'),
    (lambda: pf_oracle.partition_accuracy({0, 1}, [0, 1]), 'has no order'),
    (lambda: pf_oracle.vertex_matching([[0]], [[0]]), 'truth holds an unhashable entry'),
    (lambda: pf_oracle.fit_emissions(None), 'database must be a mapping'),
    (lambda: pf_oracle.fit_emissions([np.zeros((3, 2))]), 'database must be a mapping'),
    (lambda: recorded.write_environment(None, 'env.json'), 'must be a RecordedEnvironment'),
], ids=['history_of', 'visited_subgraph', 'vertex_matching', 'partition_accuracy',
        'vertex_matching unhashable', 'fit_emissions None', 'fit_emissions list',
        'write_environment'])
def test_the_experiment_helpers_refuse_bad_sequences_and_containers(call, match, tmp_path,
                                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=match) as exc:
        call()
    one_line(exc)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize('call', [
    pf.normalise_log_weights,
    lambda w: pf.systematic_resample(w, 3, np.random.default_rng(0)),
    lambda w: pf.optimal_resample(w, 3, np.random.default_rng(0)),
], ids=['normalise_log_weights', 'systematic_resample', 'optimal_resample'])
def test_log_weights_of_text_or_bools_are_refused(call):
    for logw in (['a', 'b'], np.array([True, False])):
        with pytest.raises(InputError, match='logw is not numeric') as exc:
            call(logw)
        one_line(exc)


@pytest.mark.parametrize('resample', [pf.systematic_resample, pf.optimal_resample])
def test_resampling_refuses_an_rng_that_is_no_generator(resample):
    # a seed is no generator: 0 failed with "'int' object has no attribute 'random'"
    for rng in (None, 0):
        with pytest.raises(InputError, match='rng must be a numpy.random.Generator'):
            resample(np.log([0.2, 0.3, 0.5]), 3, rng)


@pytest.mark.parametrize('call', [pf.label_scales, pf.label_features])
def test_label_scales_refuse_a_space_that_is_none(call):
    with pytest.raises(InputError, match='space must be a fingerprint space .* NoneType'):
        call(None)


@pytest.mark.parametrize('call', [
    lambda a: pf.map_score(a, X, 1),
    lambda a: pf.refine_assignment(a, X),
], ids=['map_score', 'refine_assignment'])
def test_an_assignment_that_is_no_sequence_is_refused(call):
    for assignment in (None, {0, 1}):
        with pytest.raises(InputError, match='assignment must be a sequence of vertices') as exc:
            call(assignment)
        one_line(exc)
    # any sequence is one: a list, a tuple and an array give the same answer
    walk = [0, 1, 0, 1, 0]
    assert call(walk) == call(tuple(walk)) == call(np.array(walk))


@pytest.mark.parametrize('call', [consistency.hausdorff_distance,
                                  consistency.gram_distance_matrix])
def test_a_distance_that_returns_no_numbers_is_refused(call):
    A = np.zeros((2, 3))
    for bad in (lambda a, b: 'far', lambda a, b: [[None]]):
        with pytest.raises(InputError, match='the values distance returned') as exc:
            call(A, A, distance=bad)
        one_line(exc)


@pytest.mark.parametrize('fingerprints', [[[1.0, 2.0], [1.0]], {'a': 1}, [['a', 'b']]],
                         ids=['ragged', 'dict', 'text'])
def test_fingerprints_that_are_no_array_get_a_short_message(fingerprints):
    # numpy's own message on ragged rows is three sentences long
    with pytest.raises(InputError) as exc:
        pf.induce_pf(fingerprints, 1, seed=0)
    assert one_line(exc).startswith('fingerprints must be an array of numbers with rows of '
                                    'equal length, got ')


def test_the_message_on_mixed_graph_kinds_reads_right():
    with pytest.raises(InputError, match='cannot compare a directed graph with an undirected'):
        isomorphism.structure_isomorphic(nx.DiGraph(MAP), MAP)
    with pytest.raises(InputError, match='cannot compare an undirected graph with a directed'):
        isomorphism.is_label_isomorphic(MAP, nx.DiGraph(MAP))


@pytest.mark.parametrize('call', [consistency.is_consistent, consistency.grams_within])
def test_a_gram_set_given_as_a_string_is_refused(call):
    # 'ABA' was read as three grams of length 1: "the grams have length 1, expected n=3"
    with pytest.raises(InputError, match='gamma must be a set of grams .* not a string'):
        call(MAP, 'ABA', 3)
    assert call(MAP, ['ABA', 'BAB'], 3) is True       # a gram may be a string of labels
