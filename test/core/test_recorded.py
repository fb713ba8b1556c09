"""Tests of topomap_ros.core.recorded: writing environment files and reading them back."""

import json

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import wean_hall
from topomap_ros.core.errors import InputError
from topomap_ros.core.fingerprints import FingerprintSpace
from topomap_ros.core.particle_filter import VectorSpace
from topomap_ros.core.recorded import RecordedEnvironment, read_environment, write_environment


def assert_same_environment(a, b):
    """Same places in order, same neighbours in order, labels, kind, recordings by part."""
    assert list(a.graph) == list(b.graph)
    assert {v: list(a.graph.adj[v]) for v in a.graph} == {v: list(b.graph.adj[v])
                                                         for v in b.graph}
    assert a.labels == b.labels and a.kind == b.kind and a.space.dim == b.space.dim
    assert len(a.parts) == len(b.parts)
    for pa, pb in zip(a.parts, b.parts):
        assert list(pb) == list(a.graph)
        for v in a.graph:
            np.testing.assert_array_equal(pa[v], pb[v])
            assert pb[v].dtype == np.float64


@pytest.mark.parametrize('kind', ['sonar_radius', 'rgb_hist_5x5x5', 'rgb_channels_3x8',
                                  'sonar_radius+rgb_hist_5x5x5'])
def test_wean_hall_round_trips(tmp_path, kind):
    env = wean_hall.environment(kind)
    back = read_environment(write_environment(env, tmp_path / 'wean.json'))
    assert_same_environment(env, back)
    assert back.name == 'wean.json'
    walk = [0, 1, 2, 3, 6, 9, 10]
    np.testing.assert_array_equal(env.sample(walk, seed=5), back.sample(walk, seed=5))


def test_a_fused_kind_recorded_apart_is_a_list_of_parts(tmp_path):
    path = write_environment(wean_hall.environment('sonar_radius+rgb_hist_5x5x5'),
                             tmp_path / 'fused.json')
    recs = json.loads(path.read_text())['recordings']
    assert isinstance(recs, list) and len(recs) == 2
    assert len(recs[0]['0']) == 13 and len(recs[0]['0'][0]) == 1      # Table 2: 13 radii
    assert len(recs[1]['0']) == 4 and len(recs[1]['0'][0]) == 125     # 4 panoramas


def _ring(ids, space, rows, labels):
    G = nx.Graph()
    G.add_nodes_from(ids)
    # neighbours in an order G.edges() does not list: the file must keep it
    G.add_edges_from([(ids[2], ids[3]), (ids[0], ids[1]), (ids[1], ids[2]),
                      (ids[3], ids[0]), (ids[0], ids[2])])
    return RecordedEnvironment('ring', G, space, ({v: rows(i) for i, v in enumerate(ids)},),
                               labels)


@pytest.mark.parametrize('ids', [[3, 1, 2, 0], ['north', 'b 2', 'ü', '7']])
def test_text_and_integer_ids_round_trip(tmp_path, ids):
    env = _ring(ids, FingerprintSpace('sonar_radius'),
                lambda i: np.array([[1.0 + i], [1.25 + i / 3]]),
                {v: 'xy'[i % 2] for i, v in enumerate(ids)})
    back = read_environment(write_environment(env, tmp_path / 'ring.json'))
    assert_same_environment(env, back)


def test_a_fused_file_of_whole_fingerprints_stays_one_part(tmp_path):
    hist = np.zeros(125)
    hist[3] = 1.0
    env = _ring([0, 1, 2, 3], FingerprintSpace('sonar_radius+rgb_hist_5x5x5'),
                lambda i: np.array([np.r_[1.0 + i, hist], np.r_[2.0 + i, hist]]),
                dict(enumerate('abab')))
    path = write_environment(env, tmp_path / 'f.json')
    assert isinstance(json.loads(path.read_text())['recordings'], dict)
    assert_same_environment(env, read_environment(path))


def test_without_discrete_labels_the_file_has_none(tmp_path):
    """labels None: the nodes get each place's mean recording, read back as no labels."""
    env = _ring([0, 1, 2, 3], VectorSpace(2), lambda i: np.array([[i, 0.0], [i, 2.0]]),
                None)
    path = write_environment(env, tmp_path / 'v.json')
    back = read_environment(path)
    assert_same_environment(env, back)
    assert back.kind == 'vector_2'
    np.testing.assert_array_equal(back.graph.nodes[2]['label'], [2.0, 1.0])


def test_ids_a_file_cannot_name_are_refused_and_nothing_is_written(tmp_path):
    path = tmp_path / 'old.json'
    path.write_text('old')
    for ids in ([(0, 1), 1, 2, 3], [1, '1', 2, 3]):
        env = _ring(ids, FingerprintSpace('sonar_radius'), lambda i: np.array([[1.0]]),
                    None)
        with pytest.raises(InputError, match='ring: node id'):
            write_environment(env, path)
    env = wean_hall.environment('sonar_radius')
    env.graph.graph['bad'] = object()
    with pytest.raises(InputError, match='JSON cannot hold'):
        write_environment(env, path)
    assert path.read_text() == 'old'
    with pytest.raises(InputError, match='does not exist'):
        write_environment(wean_hall.environment('sonar_radius'), tmp_path / 'no' / 'e.json')


def test_a_list_of_recordings_needs_one_object_per_part(tmp_path):
    path = write_environment(wean_hall.environment('sonar_radius+rgb_hist_5x5x5'),
                             tmp_path / 'fused.json')
    doc = json.loads(path.read_text())
    sonar, colour = doc['recordings']
    doc['recordings'] = [colour, sonar]                    # parts in the wrong order
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"part 0 \(sonar_radius\) place '0': recordings are "
                                         r'read as sonar_radius'):
        read_environment(path)
    doc['recordings'] = [sonar]
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match='one object of place id -> list of rows per part of '
                                         r'sonar_radius\+rgb_hist_5x5x5 \(2: '):
        read_environment(path)
    doc['kind'] = 'sonar_radius'
    path.write_text(json.dumps(doc))
    assert read_environment(path).kind == 'sonar_radius'     # one part, as a list of one


def test_sample_draws_each_visit_from_its_places_recordings_part_by_part():
    env = wean_hall.environment('sonar_radius+rgb_hist_5x5x5')
    sonar, hist = env.parts
    walk = [0, 5] * 200
    X = env.sample(walk, seed=1)
    assert X.shape == (400, 126) and X.dtype == np.float64
    for t, p in enumerate(walk):
        assert any(np.array_equal(X[t, :1], r) for r in sonar[p]), t
        assert any(np.array_equal(X[t, 1:], r) for r in hist[p]), t
    at0 = X[::2]
    # uniform draws: every recording of place 0 turns up in 200 visits, each part drawn
    # on its own (more radius-panorama pairs than either part has recordings)
    assert len(np.unique(at0[:, 0])) == len(np.unique(sonar[0][:, 0]))
    assert len(np.unique(at0[:, 1:], axis=0)) == len(np.unique(hist[0], axis=0))
    assert len(np.unique(at0, axis=0)) > max(len(sonar[0]), len(hist[0]))
    np.testing.assert_array_equal(env.sample(walk, seed=1), X)
    assert not np.array_equal(env.sample(walk, seed=2), X)
