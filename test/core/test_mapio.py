"""Tests of topomap_ros.core.mapio: map JSON / GraphML round trips and input readers."""

import json
import os
import re
import socket
import stat
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import mapio, wean_hall
from topomap_ros.core.errors import InputError
from _nx_compat import node_link_graph


def _discrete_map():
    G = nx.Graph([(0, 1), (1, 2), (2, 0), (2, 3)])
    nx.set_node_attributes(G, {0: 'A', 1: 'B', 2: 'A', 3: 'C'}, 'label')
    return G


def _fingerprint_map():
    G = nx.path_graph(3)
    for v in G:
        G.nodes[v]['label'] = np.array([v + 0.25, -1.5, 1e-3 * v])
    return G


# ------------------------------------------------------------------ map JSON

def test_map_to_json_is_node_link_with_edges_key_and_plain_types():
    G = _fingerprint_map()
    G.nodes[0]['pos'] = (np.int64(1), np.int64(2))
    d = mapio.map_to_json(G, n=np.int64(5), assignment=[np.int32(0), np.int64(1), 2, 1],
                          extra={'schema': 'topomap_ros/map/1', 'weight': np.float32(0.5),
                                 'current_place': np.int64(1)})
    text = json.dumps(d, allow_nan=False)        # plain JSON types only
    back = json.loads(text)
    assert 'edges' in back and 'links' not in back
    assert back['directed'] is False
    assert back['n'] == 5 and back['assignment'] == [0, 1, 2, 1]
    assert back['current_place'] == 1 and back['weight'] == 0.5
    assert back['nodes'][0]['label'] == [0.25, -1.5, 0.0]
    assert back['nodes'][0]['pos'] == [1, 2]
    # readable by plain networkx as the design promises
    H = node_link_graph(back)
    assert sorted(H.edges) == [(0, 1), (1, 2)]


def test_map_json_round_trip_discrete(tmp_path):
    G = _discrete_map()
    path = mapio.write_map_json(tmp_path / 'm.json', G, n=3, assignment=[0, 1, 2, 3],
                                extra={'schema': 'topomap_ros/map/1'})
    H, meta = mapio.read_map_json(path)
    assert nx.utils.graphs_equal(G, H)
    assert dict(H.nodes(data='label')) == {0: 'A', 1: 'B', 2: 'A', 3: 'C'}
    assert meta == {'n': 3, 'assignment': [0, 1, 2, 3], 'schema': 'topomap_ros/map/1'}


def test_map_json_round_trip_fingerprints(tmp_path):
    G = _fingerprint_map()
    H, meta = mapio.read_map_json(mapio.write_map_json(tmp_path / 'f.json', G))
    assert meta == {}
    for v in G:
        lab = H.nodes[v]['label']
        assert isinstance(lab, np.ndarray) and lab.dtype == np.float64
        assert np.array_equal(lab, G.nodes[v]['label'])      # exact: repr round trip


def test_map_to_json_nan_becomes_null_and_tuple_ids_round_trip():
    G = nx.Graph([((0, 0), (0, 1))])
    nx.set_node_attributes(G, 'X', 'label')
    d = mapio.map_to_json(G, extra={'consistency': float('nan')})
    assert d['consistency'] is None
    H = mapio.map_from_json(json.loads(json.dumps(d)))
    assert set(H.nodes) == {(0, 0), (0, 1)}


def test_map_to_json_arrays_plain_and_non_finite_entries_null():
    G = nx.Graph([(0, 1)])
    G.nodes[0]['label'] = np.array([0.5, 1.5], dtype=np.float32)
    G.nodes[0]['score'] = np.array([0.5, np.nan, -np.inf], dtype=np.float32)
    G.nodes[1]['label'] = 'B'
    G.nodes[1]['grid'] = np.array([[1, 2], [3, 4]], dtype=np.int16)
    G.nodes[1]['mask'] = np.array([True, False])
    d = mapio.map_to_json(G)
    nodes = {v['id']: v for v in d['nodes']}
    assert nodes[0]['label'] == [0.5, 1.5] and nodes[0]['score'] == [0.5, None, None]
    assert nodes[1]['grid'] == [[1, 2], [3, 4]] and nodes[1]['mask'] == [True, False]
    assert [type(x) for x in nodes[1]['grid'][0] + nodes[1]['mask']] == [int, int, bool, bool]
    json.dumps(d, allow_nan=False)               # plain JSON types only


@pytest.mark.parametrize('label, words', [
    (None, 'has no "label"'),
    (np.array([1.0, np.nan]), 'non-empty flat array of finite numbers'),
    (np.array([[1.0, 2.0]]), 'non-empty flat array'),
    (np.array([]), 'non-empty flat array'),
    ('', 'empty string'),
    (float('inf'), 'not a finite number'),
])
def test_map_to_json_refuses_labels_the_reader_would_refuse(tmp_path, label, words):
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: 'A'}, 'label')
    if label is not None:
        G.nodes[1]['label'] = label
    with pytest.raises(InputError, match=words):     # was written, then unreadable
        mapio.write_map_json(tmp_path / 'm.json', G)
    assert not (tmp_path / 'm.json').exists()


@pytest.mark.parametrize('n', [4, 2.7, 'x', 0])
def test_map_to_json_refuses_an_n_that_is_no_gram_length(n):
    with pytest.raises(InputError, match='n must be'):   # was 4, 2 and a ValueError
        mapio.map_to_json(_discrete_map(), n=n)


def test_map_to_json_rejects_directed_and_structure_keys():
    with pytest.raises(InputError, match='undirected'):
        mapio.map_to_json(nx.DiGraph([(0, 1)]))
    with pytest.raises(InputError, match='nodes'):
        mapio.map_to_json(_discrete_map(), extra={'nodes': []})


@pytest.mark.parametrize('where, key', [('node', 'id'), ('edge', 'source'),
                                        ('edge', 'target')])
def test_map_to_json_refuses_attributes_the_file_uses_for_its_structure(tmp_path, where, key):
    # they were overwritten by the node id / edge ends and silently lost
    G = _discrete_map()
    (G.nodes[0] if where == 'node' else G.edges[next(iter(G.edges))])[key] = 'mine'
    with pytest.raises(InputError, match=f"'?{key}'? is taken"):
        mapio.map_to_json(G)
    with pytest.raises(InputError, match=f"'?{key}'? is taken"):
        mapio.write_map_json(tmp_path / 'm.json', G)
    assert list(tmp_path.iterdir()) == []


def test_map_from_json_does_not_share_the_callers_lists():
    data = {'graph': {'tags': ['a']}, 'nodes': [{'id': 0, 'label': 'A', 'pos': [0.0, 1.0]},
                                                 {'id': 1, 'label': 'B'}],
            'edges': [{'source': 0, 'target': 1, 'via': [2]}]}
    G = mapio.map_from_json(data)
    G.nodes[0]['pos'][0] = 99.0
    G.edges[0, 1]['via'].append(3)
    G.graph['tags'].append('b')
    assert data['nodes'][0]['pos'] == [0.0, 1.0]          # was [99.0, 1.0]
    assert data['edges'][0]['via'] == [2] and data['graph']['tags'] == ['a']


def test_map_from_json_accepts_legacy_links_key():
    d = mapio.map_to_json(_discrete_map())
    d['links'] = d.pop('edges')
    assert mapio.map_from_json(d).number_of_edges() == 4


@pytest.mark.parametrize('mutate, message', [
    (lambda d: d.pop('nodes'), 'no "nodes"'),
    (lambda d: d.pop('edges'), 'no "edges"'),
    (lambda d: d.update(directed=True), 'undirected'),
    (lambda d: d['nodes'][1].pop('label'), 'node 1 has no "label"'),
    (lambda d: d['nodes'][1].update(label={'a': 1}), 'label must be'),
    (lambda d: d['nodes'][1].update(label=[1, 'x']), 'list of numbers'),
    (lambda d: d['edges'].append({'source': 0, 'target': 99}), 'unknown node 99'),
    (lambda d: d['nodes'].append({'id': 0, 'label': 'Z'}), 'duplicate node id 0'),
    (lambda d: d.update(graph='x'), '"graph" must be an object'),
    (lambda d: d.update(nodes={}), '"nodes" and "edges" must be lists'),
    (lambda d: d['nodes'].append(7), 'node #4 is not an object with an "id"'),
    (lambda d: d['edges'].append(1), 'edge #4 is not an object with "source" and "target"'),
])
def test_map_from_json_errors(mutate, message):
    d = json.loads(json.dumps(mapio.map_to_json(_discrete_map())))
    mutate(d)
    with pytest.raises(InputError, match=message):
        mapio.map_from_json(d, source='m.json')


@pytest.mark.parametrize('extra, message', [
    ({'source': 0, 'target': 1}, 'edge 0-1 is listed twice (edges #0 and #4)'),
    ({'source': 1, 'target': 0, 'w': 2}, 'edge 1-0 is listed twice (edges #0 and #4)'),
    ({'source': 3, 'target': 2}, 'edge 3-2 is listed twice (edges #3 and #4)'),
])
def test_map_from_json_refuses_an_edge_listed_twice(extra, message, tmp_path):
    # was: merged into one edge (the later attributes winning) although multigraph false
    d = json.loads(json.dumps(mapio.map_to_json(_discrete_map())))
    d['edges'].append(extra)
    with pytest.raises(InputError, match=re.escape(f'm.json: {message}')):
        mapio.map_from_json(d, source='m.json')
    p = tmp_path / 'm.json'
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=re.escape(message)):
        mapio.read_map_json(p)


def test_map_from_json_refuses_a_self_loop_listed_twice():
    G = _discrete_map()
    G.add_edge(3, 3)
    d = json.loads(json.dumps(mapio.map_to_json(G)))
    assert mapio.map_from_json(d).has_edge(3, 3)              # once is a map
    d['edges'].append({'source': 3, 'target': 3})
    with pytest.raises(InputError, match=re.escape('edge 3-3 is listed twice')):
        mapio.map_from_json(d)


def test_read_map_json_file_errors(tmp_path):
    with pytest.raises(InputError, match='no such file'):
        mapio.read_map_json(tmp_path / 'missing.json')
    bad = tmp_path / 'bad.json'
    bad.write_text('{"nodes": [}')
    with pytest.raises(InputError, match=r'bad\.json: malformed JSON at line 1'):
        mapio.read_map_json(bad)
    notmap = tmp_path / 'list.json'
    notmap.write_text('[1, 2]')
    with pytest.raises(InputError, match='expected a JSON object'):
        mapio.read_map_json(notmap)
    badn = tmp_path / 'n.json'
    badn.write_text(json.dumps({**mapio.map_to_json(_discrete_map()), 'n': 'three'}))
    with pytest.raises(InputError, match='"n" must be an integer'):
        mapio.read_map_json(badn)


def test_write_map_json_missing_folder(tmp_path):
    with pytest.raises(InputError, match='does not exist'):
        mapio.write_map_json(tmp_path / 'no' / 'm.json', _discrete_map())


# ------------------------------------------------------------------ GraphML

def test_graphml_round_trip_fingerprints_and_pos(tmp_path):
    G = _fingerprint_map()
    nx.set_node_attributes(G, {v: (v, 2 * v) for v in G}, 'pos')
    G.graph['n'] = 5
    path = mapio.write_graphml(tmp_path / 'g.graphml', G)
    text = path.read_text()
    assert '<graphml' in text and 'json_attributes' in text
    H = mapio.read_graphml(path)
    assert sorted(H.nodes) == [0, 1, 2] and sorted(H.edges) == [(0, 1), (1, 2)]
    assert H.graph == {'n': 5}
    for v in G:
        assert np.array_equal(H.nodes[v]['label'], G.nodes[v]['label'])
        assert H.nodes[v]['pos'] == (v, 2 * v)


def test_graphml_round_trip_discrete_and_tuple_ids(tmp_path):
    G = nx.grid_2d_graph(2, 2)
    nx.set_node_attributes(G, {v: f'L{v[0]}' for v in G}, 'label')
    H = mapio.read_graphml(mapio.write_graphml(tmp_path / 'g.graphml', G))
    assert nx.utils.graphs_equal(G, H)


@pytest.mark.parametrize('edges, labels', [
    ([(1, '1'), ('1', 2)], {1: 'A', '1': 'B', 2: 'C'}),      # was: 1 and '1' merged
    ([('007', '8')], {'007': 'A', '8': 'B'}),                # was: ids 7 and 8
    ([((1, 2), '[1]')], {(1, 2): 'A', '[1]': 'B'}),          # was: '[1]' became (1,)
])
def test_graphml_keeps_every_node_and_its_id_type(tmp_path, edges, labels):
    G = nx.Graph(edges)
    nx.set_node_attributes(G, labels, 'label')
    H = mapio.read_graphml(mapio.write_graphml(tmp_path / 'g.graphml', G))
    assert nx.utils.graphs_equal(G, H)
    assert sorted(map(repr, H.nodes)) == sorted(map(repr, G.nodes))


def test_graphml_mixed_label_kinds_round_trip_and_maps_are_undirected(tmp_path):
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: 'A', 1: np.array([1.0, 2.0])}, 'label')
    H = mapio.read_graphml(mapio.write_graphml(tmp_path / 'g.graphml', G))
    assert H.nodes[0]['label'] == 'A'               # was: "not valid JSON" on reading
    assert np.array_equal(H.nodes[1]['label'], [1.0, 2.0])
    with pytest.raises(InputError, match='simple undirected'):
        mapio.write_graphml(tmp_path / 'd.graphml', nx.DiGraph([(0, 1)]))


@pytest.mark.parametrize('node_ids, ids, words', [
    ('float', ['0', '1'], 'node_ids must be int, str or json'),
    ('int', ['0', 'x'], "node id 'x' is not an integer"),
    ('json', ['0', '[1'], "node id '\\[1' is not valid JSON"),
])
def test_read_graphml_refuses_node_ids_it_cannot_decode(tmp_path, node_ids, ids, words):
    H = nx.Graph([tuple(ids)])
    nx.set_node_attributes(H, dict(zip(ids, 'AB')), 'label')
    H.graph['node_ids'] = node_ids
    nx.write_graphml(H, tmp_path / 'g.graphml')
    with pytest.raises(InputError, match=words):
        mapio.read_graphml(tmp_path / 'g.graphml')


def test_read_graphml_refuses_a_directed_graph(tmp_path):
    nx.write_graphml(nx.DiGraph([('0', '1')]), tmp_path / 'd.graphml')
    with pytest.raises(InputError, match='must be undirected and simple'):
        mapio.read_graphml(tmp_path / 'd.graphml')


def test_graphml_of_another_program_with_digit_ids_reads_them_as_ints(tmp_path):
    path = tmp_path / 'other.graphml'
    H = nx.Graph([('0', '1')])
    nx.set_node_attributes(H, {'0': 'A', '1': 'B'}, 'label')
    nx.write_graphml(H, path)                        # no node_ids attribute
    assert sorted(mapio.read_graphml(path).nodes) == [0, 1]


def test_read_graphml_errors(tmp_path):
    with pytest.raises(InputError, match='no such file'):
        mapio.read_graphml(tmp_path / 'x.graphml')
    bad = tmp_path / 'bad.graphml'
    bad.write_text('<graphml><graph')
    with pytest.raises(InputError, match='not valid GraphML'):
        mapio.read_graphml(bad)


# ------------------------------------------------------------------ gram files

def test_read_grams_file(tmp_path):
    p = tmp_path / 'g.txt'
    p.write_text('A B A\n\n  B  A\tB \nA B A\n')
    grams, n = mapio.read_grams_file(p)
    assert n == 3
    assert grams == {('A', 'B', 'A'), ('B', 'A', 'B')}
    p.write_text('A\nB\n')                      # 1-grams: the shortest odd length
    assert mapio.read_grams_file(p) == ({('A',), ('B',)}, 1)


@pytest.mark.parametrize('content, message', [
    ('A B A\nB A B\nA B\n', r'line 3 has 2 labels, but line 1 has 3'),
    ('', 'no n-grams'),
    ('\n  \n', 'no n-grams'),
    ('A B\nB A\n', r'n-grams must have odd length n >= 1, got length 2'),
])
def test_read_grams_file_errors(tmp_path, content, message):
    p = tmp_path / 'g.txt'
    p.write_text(content)
    with pytest.raises(InputError, match=message):
        mapio.read_grams_file(p)


def test_read_grams_file_missing_and_binary(tmp_path):
    with pytest.raises(InputError, match=r'nope\.txt: no such file'):
        mapio.read_grams_file(tmp_path / 'nope.txt')
    p = tmp_path / 'bin.txt'
    p.write_bytes(b'\xff\xfe\x00A')
    with pytest.raises(InputError, match='not UTF-8'):
        mapio.read_grams_file(p)
    with pytest.raises(InputError, match='is a directory'):
        mapio.read_grams_file(tmp_path)


# ------------------------------------------------------------------ histories

def test_read_history_text_and_json(tmp_path):
    t = tmp_path / 'h.txt'
    t.write_text('A\n B \n\nC\nA\n')
    assert mapio.read_history_file(t) == ['A', 'B', 'C', 'A']
    j = tmp_path / 'h.json'
    j.write_text('["A", "B", 3, "A"]')
    assert mapio.read_history_file(j) == ['A', 'B', '3', 'A']
    k = tmp_path / 'h.lst'          # JSON detected by content too
    k.write_text('  ["x", "y"]')
    assert mapio.read_history_file(k) == ['x', 'y']


@pytest.mark.parametrize('name, content, message', [
    ('h.json', '["A", ', 'malformed JSON'),
    ('h.json', '{"a": 1}', 'must be a list of labels'),
    ('h.json', '["A", ["B"]]', 'entry 1 must be a string or number'),
    ('h.json', '["A", true]', 'entry 1 must be a string or number'),
    ('h.json', '["A", ""]', 'entry 1 is an empty label'),
    ('h.json', '["A", NaN]', 'entry 1 is not finite'),
    ('h.json', '[]', 'empty'),
    ('h.txt', '\n\n', 'empty'),
])
def test_read_history_errors(tmp_path, name, content, message):
    p = tmp_path / name
    p.write_text(content)
    with pytest.raises(InputError, match=message):
        mapio.read_history_file(p)


@pytest.mark.parametrize('content, history', [
    ('[A]\n[B]\n[A]\n', ['[A]', '[B]', '[A]']),    # was: "malformed JSON"
    ('[1]\n[2]\n', ['[1]', '[2]']),                 # lines, not one JSON list
    ('[A\n', ['[A']),
    ('["x",\n "y"]\n', ['x', 'y']),                 # the whole content is a JSON list
    ('{"a": 1}\n', ['{"a": 1}']),                    # JSON, but not a list: text
])
def test_a_text_history_is_json_only_when_its_whole_content_is_a_list(tmp_path, content,
                                                                      history):
    p = tmp_path / 'h.txt'
    p.write_text(content)
    assert mapio.read_history_file(p) == history


def test_a_json_history_that_is_not_json_says_how_to_give_text(tmp_path):
    p = tmp_path / 'h.json'
    p.write_text('[A]\n[B]\n')
    with pytest.raises(InputError, match=r'h\.json: malformed JSON at line 1 column 2.*'
                                         r'a history of one label per line needs another '
                                         r'name, e\.g\. \.txt'):
        mapio.read_history_file(p)


# ------------------------------------------------------------------ deep JSON

_DEEP = '[' * 100_000 + ']' * 100_000          # past the decoder's own recursion limit


def _nested(depth):
    return '[' * depth + ']' * depth


@pytest.mark.parametrize('text', [
    _DEEP,
    '{"fingerprints": ' + _DEEP + '}',
    '{"nodes": [], "edges": [], "graph": {"x": ' + _nested(900) + '}}',   # parses; deepcopy
    '{"nodes": [{"id": ' + _nested(900) + ', "label": "A"}], "edges": []}',  # did not
])
@pytest.mark.parametrize('reader', [mapio.read_map_json, mapio.read_history_file,
                                    mapio.read_fingerprints_file])
def test_deeply_nested_json_is_an_input_error_in_every_reader(tmp_path, text, reader):
    # before: RecursionError (a traceback, and exit 1 = "not isomorphic" in the CLI)
    p = tmp_path / 'deep.json'
    p.write_text(text)
    with pytest.raises(InputError, match=re.escape(f'{p}: JSON nested more than '
                                                   f'{mapio.MAX_JSON_DEPTH} levels deep')):
        reader(p)


def test_json_nested_up_to_the_limit_is_read(tmp_path):
    p = tmp_path / 'm.json'
    attr = _nested(mapio.MAX_JSON_DEPTH - 2)      # inside {"graph": {"x": ...}}
    p.write_text('{"nodes": [{"id": 0, "label": "A"}], "edges": [], "graph": {"x": '
                 + attr + '}}')
    G, _ = mapio.read_map_json(p)
    assert list(G.nodes) == [0]


# ------------------------------------------------------------------ fingerprints

def test_read_fingerprints_json_and_npy(tmp_path):
    rows = [[0.5, 1.0], [2, 3.25], [4.0, -1.0]]
    j = tmp_path / 'f.json'
    j.write_text(json.dumps({'fingerprints': rows}))
    F = mapio.read_fingerprints_file(j)
    assert F.dtype == np.float64 and F.shape == (3, 2)
    assert np.array_equal(F, np.array(rows, dtype=float))
    n = tmp_path / 'f.npy'
    np.save(n, np.arange(6, dtype=np.float32).reshape(3, 2))
    G = mapio.read_fingerprints_file(n)
    assert G.dtype == np.float64 and np.array_equal(G, np.arange(6.0).reshape(3, 2))


@pytest.mark.parametrize('content, message', [
    ('{"fingerprints": [[1, 2], [3]]}', 'fingerprint 1 has 1 values, fingerprint 0 has 2'),
    ('{"fingerprints": [[1, NaN]]}', 'fingerprint 0 has a non-finite value'),
    ('{"fingerprints": [[1, 2], [Infinity, 2]]}', 'fingerprint 1 has a non-finite value'),
    ('{"fingerprints": []}', 'empty'),
    ('{"fingerprints": [[], []]}', 'zero length'),
    ('{"fingerprints": [[1, "a"]]}', 'non-number'),
    ('{"fingerprints": [1, 2]}', 'fingerprint 0 is not a list'),
    ('{"fp": [[1]]}', 'expected a JSON object'),
    ('[[1, 2]]', 'expected a JSON object'),
    ('{"fingerprints": [[1, 2]', 'malformed JSON'),
    # before: OverflowError from numpy
    ('{"fingerprints": [[1], [' + '9' * 400 + ']]}',
     'f.json: fingerprint 1 has an integer at position 0 beyond the range of a float'),
    ('{"fingerprints": [[' + '9' * 308 + ', -' + '9' * 309 + ']]}',
     'fingerprint 0 has an integer at position 1 beyond'),
])
def test_read_fingerprints_json_errors(tmp_path, content, message):
    p = tmp_path / 'f.json'
    p.write_text(content)
    with pytest.raises(InputError, match=message):
        mapio.read_fingerprints_file(p)


@pytest.mark.parametrize('array, message', [
    (np.array([[1.0, np.nan]]), 'non-finite'),
    (np.array([[np.inf]]), 'non-finite'),
    (np.zeros((0, 3)), 'empty'),
    (np.zeros(4), r'shape \(T, D\)'),
    (np.zeros((2, 2, 2)), r'shape \(T, D\)'),
    (np.array([['a', 'b']]), 'numeric array'),
])
def test_read_fingerprints_npy_errors(tmp_path, array, message):
    p = tmp_path / 'f.npy'
    np.save(p, array)
    with pytest.raises(InputError, match=message):
        mapio.read_fingerprints_file(p)


def test_read_fingerprints_npy_missing_and_corrupt(tmp_path):
    with pytest.raises(InputError, match='no such file'):
        mapio.read_fingerprints_file(tmp_path / 'x.npy')
    p = tmp_path / 'c.npy'
    p.write_bytes(b'not an npy file at all')
    with pytest.raises(InputError, match='not a .npy file .no NumPy header') as exc:
        mapio.read_fingerprints_file(p)
    assert 'pickle' not in str(exc.value)      # what np.load says of a file with no header
    p.write_text('{"fingerprints": [[1.0]]}')  # JSON under a .npy name
    with pytest.raises(InputError, match='a JSON history needs a name not ending in .npy'):
        mapio.read_fingerprints_file(p)
    p.write_bytes(b'')
    with pytest.raises(InputError, match='not a .npy file .no NumPy header'):
        mapio.read_fingerprints_file(p)
    p.write_bytes(b'\x93NUMPY\x01\x00')           # the header cut short
    with pytest.raises(InputError, match='not a readable .npy'):
        mapio.read_fingerprints_file(p)
    o = tmp_path / 'o.npy'
    np.save(o, np.array([{'a': 1}], dtype=object), allow_pickle=True)
    with pytest.raises(InputError, match='not a readable .npy'):
        mapio.read_fingerprints_file(o)


def test_input_error_is_value_error():
    assert issubclass(InputError, ValueError)


# ------------------------------------------------------------------ writing safely

def test_replacing_keeps_the_old_file_when_the_write_fails(tmp_path):
    target = tmp_path / 'out.txt'
    target.write_text('old')
    with pytest.raises(RuntimeError):
        with mapio.replacing(target) as tmp:
            tmp.write_text('half of the ne')
            raise RuntimeError('disk full')
    assert target.read_text() == 'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.txt']   # no temp left
    with mapio.replacing(target) as tmp:
        tmp.write_text('new')
    assert target.read_text() == 'new'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.txt']
    assert target.stat().st_mode & 0o777 == 0o666 & ~mapio._UMASK   # not mkstemp's 0600


def test_replacing_all_replaces_every_file_or_none(tmp_path, monkeypatch):
    a, b = tmp_path / 'a.json', tmp_path / 'b.graphml'
    a.write_text('old a')

    def left():
        return sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(RuntimeError):
        with mapio.replacing_all([a, b]) as (ta, tb):
            ta.write_text('new a')
            raise RuntimeError('the second write failed')
    assert a.read_text() == 'old a' and left() == ['a.json']
    real_replace = os.replace

    def second_fails(src, dst):
        if Path(dst) == b:
            raise PermissionError(13, 'Permission denied')
        return real_replace(src, dst)
    monkeypatch.setattr(os, 'replace', second_fails)
    with pytest.raises(PermissionError):
        with mapio.replacing_all([a, b]) as (ta, tb):
            ta.write_text('new a')
            tb.write_text('new b')
    monkeypatch.undo()
    assert a.read_text() == 'old a' and left() == ['a.json']    # a put back
    with mapio.replacing_all([a, b]) as (ta, tb):
        ta.write_text('new a')
        tb.write_text('new b')
    assert (a.read_text(), b.read_text()) == ('new a', 'new b')
    assert left() == ['a.json', 'b.graphml']


def test_replacing_all_names_the_folder_it_cannot_write_in(tmp_path, monkeypatch):
    # mkstemp's PermissionError names no file: a ~/save_map reply said only
    # "Permission denied"
    def refused(*args, **kwargs):
        raise PermissionError(13, 'Permission denied')
    monkeypatch.setattr(mapio.tempfile, 'mkstemp', refused)
    with pytest.raises(PermissionError) as info:
        with mapio.replacing_all([tmp_path / 'm.json', tmp_path / 'm.graphml']):
            pass
    assert info.value.filename == str(tmp_path) and str(tmp_path) in str(info.value)
    monkeypatch.undo()
    with pytest.raises(FileNotFoundError) as info:   # still a missing folder's error
        with mapio.replacing_all([tmp_path / 'no' / 'm.json']):
            pass
    assert info.value.filename == str(tmp_path / 'no')


def test_write_replacing_names_the_file_and_turns_os_errors_into_input_errors(tmp_path):
    target = tmp_path / 'out.txt'
    assert mapio.write_replacing(target, lambda tmp: tmp.write_text('x')) == target
    assert target.read_text() == 'x'
    with pytest.raises(InputError, match=r'^--out a/b.txt: folder .*nowhere does not exist$'):
        mapio.write_replacing(tmp_path / 'nowhere' / 'b.txt', lambda tmp: None,
                              name='--out a/b.txt')

    def fails(tmp):
        raise PermissionError(13, 'Permission denied')
    with pytest.raises(InputError, match=r'out.txt: cannot write \(Permission denied\)$'):
        mapio.write_replacing(target, fails)
    assert target.read_text() == 'x'
    assert [p.name for p in tmp_path.iterdir()] == ['out.txt']


def test_a_map_write_that_fails_midway_leaves_the_earlier_map(tmp_path, monkeypatch):
    path = mapio.write_map_json(tmp_path / 'm.json', _discrete_map(), n=3)
    before = path.read_text()
    real = Path.write_text

    def full_disk(self, text, *args, **kwargs):
        real(self, text[:10], *args, **kwargs)
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(Path, 'write_text', full_disk)
    with pytest.raises(InputError, match='No space left on device'):
        mapio.write_map_json(path, _fingerprint_map(), n=5)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ['m.json']


def _temp_files(*folders):
    return [q.name for f in folders for q in f.iterdir() if q.name.endswith('.tmp')]


@pytest.mark.parametrize('write', [
    lambda path: mapio.write_map_json(path, _discrete_map(), n=3),
    lambda path: mapio.write_graphml(path, _discrete_map()),
])
def test_a_write_through_a_symbolic_link_replaces_its_target(tmp_path, write):
    # was: the link was replaced by a regular file and its target kept the old map
    real = tmp_path / 'real'
    real.mkdir()
    (real / 'm.out').write_text('old')
    link = tmp_path / 'link.out'
    link.symlink_to('real/m.out')
    again = tmp_path / 'again.out'            # a link to a link
    again.symlink_to('link.out')
    write(again)
    assert link.is_symlink() and again.is_symlink()
    assert (real / 'm.out').read_text() != 'old'
    assert 'A' in (real / 'm.out').read_text()
    dangling = tmp_path / 'new.out'           # as open(): a link to no file creates it
    dangling.symlink_to('real/new.out')
    write(dangling)
    assert dangling.is_symlink() and (real / 'new.out').is_file()
    assert _temp_files(tmp_path, real) == []


def _fifo(path):
    os.mkfifo(path)


def _socket(path):
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(path))
    sock.close()                  # the entry stays after close


@pytest.mark.parametrize('make, kind, check', [
    (_fifo, 'a FIFO', stat.S_ISFIFO),
    (_socket, 'a socket', stat.S_ISSOCK),
    (Path.mkdir, 'a directory', stat.S_ISDIR),
])
@pytest.mark.parametrize('via_link', [False, True])
def test_a_writer_refuses_to_replace_what_is_not_a_regular_file(tmp_path, make, kind, check,
                                                                 via_link):
    # was: the FIFO (socket, device) was replaced by a regular file
    entry = tmp_path / 'entry'
    make(entry)
    path = entry
    if via_link:
        path = tmp_path / 'm.json'
        path.symlink_to(entry)
    for write in (lambda: mapio.write_map_json(path, _discrete_map()),
                  lambda: mapio.write_graphml(path, _discrete_map()),
                  lambda: mapio.write_replacing(path, lambda tmp: tmp.write_text('x'),
                                                name='--out x')):
        with pytest.raises(InputError, match=f'is {kind}'):
            write()
        assert check(os.lstat(entry).st_mode)
        assert path.is_symlink() == via_link
    with pytest.raises(InputError, match=f'^{re.escape(str(path))}: is {kind}'):
        with mapio.replacing(path):
            pass
    assert _temp_files(tmp_path) == []


def test_rewriting_a_file_keeps_its_permission_bits(tmp_path):
    # was: every rewrite gave the file the umask's bits (0644), e.g. made a private map
    # readable by everyone
    path = mapio.write_map_json(tmp_path / 'm.json', _discrete_map())
    os.chmod(path, 0o600)
    mapio.write_map_json(path, _discrete_map(), n=3)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    os.chmod(path, 0o640)
    link = tmp_path / 'link.graphml'
    link.symlink_to('m.json')
    mapio.write_graphml(link, _discrete_map())
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    assert stat.S_IMODE(mapio.write_map_json(tmp_path / 'new.json', _discrete_map())
                        .stat().st_mode) == 0o666 & ~mapio._UMASK


@pytest.mark.parametrize('node, words', [
    ('{"id": {"a": 1}, "label": "A"}', 'node id {"a": 1} is not a string, number or list'),
    ('{"id": null, "label": "A"}', 'node id null'),
    ('{"id": 0, "label": NaN}', 'NaN is not a finite number'),
    ('{"id": 0, "label": [1.0, NaN]}', 'NaN is not a finite number'),
    ('{"id": 0, "label": ""}', 'label is the empty string'),
    ('{"id": 0, "label": 1' + '0' * 5000 + '}', 'malformed JSON'),
    ('{"id": 0, "label": [1.0, 9' + '9' * 400 + ']}', 'integer beyond the range of a float'),
])
def test_map_json_refuses_ids_and_labels_a_map_cannot_have(tmp_path, node, words):
    # before: a traceback (unhashable id, a 5000-digit int) or silently wrong results
    path = tmp_path / 'm.json'
    path.write_text('{"nodes": [' + node + '], "edges": []}')
    with pytest.raises(InputError, match=re.escape(words)):
        mapio.read_map_json(path)


def test_text_inputs_may_start_with_a_byte_order_mark(tmp_path):
    path = tmp_path / 'g.grams'
    path.write_bytes('\ufeffA B A\nB A B\n'.encode())
    gamma, n = mapio.read_grams_file(path)
    assert n == 3 and ('A', 'B', 'A') in gamma


def test_fingerprint_file_errors_name_what_the_path_is(tmp_path):
    (tmp_path / 'd.npy').mkdir()
    with pytest.raises(InputError, match='is a directory'):
        mapio.read_fingerprints_file(tmp_path / 'd.npy')
    np.savez(tmp_path / 'x.npz', a=np.ones((3, 1)))   # was "not UTF-8 text"
    with pytest.raises(InputError, match='an .npz archive'):
        mapio.read_fingerprints_file(tmp_path / 'x.npz')


# ------------------------------------------------------------------ tuple labels

def _tuple_label_map():
    G = nx.path_graph(4)
    nx.set_node_attributes(G, {0: ('door', 'red'), 1: (0, 1), 2: ('a', (1, 2.5)), 3: 'plain'},
                           'label')
    return G


def _write_read(fmt, path, G):
    if fmt == 'json':
        return mapio.read_map_json(mapio.write_map_json(path, G, n=1))[0]
    return mapio.read_graphml(mapio.write_graphml(path, G))


@pytest.mark.parametrize('fmt', ['json', 'graphml'])
def test_tuple_labels_come_back_as_the_same_tuples(tmp_path, fmt):
    from topomap_ros.core.grams import grams_of_graph
    G = _tuple_label_map()
    # was: GraphML "a list label must be a list of numbers"; JSON (0, 1) -> array([0., 1.])
    H = _write_read(fmt, tmp_path / f'm.{fmt}', G)
    assert dict(H.nodes(data='label')) == dict(G.nodes(data='label'))
    assert all(type(H.nodes[v]['label']) is type(G.nodes[v]['label']) for v in G)
    assert all('label_encoding' not in d for _, d in H.nodes(data=True))
    assert grams_of_graph(H, 3) == grams_of_graph(G, 3)       # was: unhashable ndarray


def test_tuple_labels_are_strings_in_the_file_and_fingerprints_stay_lists(tmp_path):
    G = _tuple_label_map()
    G.add_edge(3, 4)
    G.nodes[4]['label'] = np.array([0.5, 1.0])
    G.add_edge(4, 5)
    G.nodes[5]['label'] = '[0,1]'              # a string that looks like a tagged label
    path = mapio.write_map_json(tmp_path / 'm.json', G)
    nodes = {v['id']: v for v in json.loads(path.read_text())['nodes']}
    # the fixed format: a discrete label is a string, a list of floats a fingerprint
    assert nodes[0]['label'] == '["door","red"]' and nodes[1]['label'] == '[0,1]'
    assert nodes[0]['label_encoding'] == 'json-tuple'
    assert nodes[4]['label'] == [0.5, 1.0] and 'label_encoding' not in nodes[4]
    assert nodes[5]['label'] == '[0,1]' and 'label_encoding' not in nodes[5]
    H, _ = mapio.read_map_json(path)
    assert H.nodes[1]['label'] == (0, 1) and H.nodes[5]['label'] == '[0,1]'
    assert isinstance(H.nodes[4]['label'], np.ndarray)
    # and GraphML with array labels too (every label is then JSON-encoded)
    K = mapio.read_graphml(mapio.write_graphml(tmp_path / 'm.graphml', G))
    assert K.nodes[1]['label'] == (0, 1) and K.nodes[5]['label'] == '[0,1]'
    assert np.array_equal(K.nodes[4]['label'], [0.5, 1.0])


@pytest.mark.parametrize('fmt', ['json', 'graphml'])
@pytest.mark.parametrize('label, words', [
    (('a', float('nan')), 'holds nan'),
    (('a', None), 'holds None'),
    (('a', b'x'), "holds b'x'"),
    (['door', 'red'], 'a list label must be a list of numbers'),    # lists are fingerprints
])
def test_labels_the_reader_would_refuse_are_not_written(tmp_path, fmt, label, words):
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: label}, 'label')
    if fmt == 'graphml' and isinstance(label, list):
        G.nodes[0]['label'] = np.array([1.0])    # a structured label: all are decoded
    path = tmp_path / f'm.{fmt}'
    write = mapio.write_map_json if fmt == 'json' else mapio.write_graphml
    with pytest.raises(InputError, match=re.escape(words)):   # was: written, then unreadable
        write(path, G)
    assert list(tmp_path.iterdir()) == []


def test_the_tuple_tag_cannot_be_faked_or_lost(tmp_path):
    G = nx.path_graph(1)
    G.nodes[0].update(label='A', label_encoding='json-tuple')
    with pytest.raises(InputError, match='marks tuple labels'):
        mapio.map_to_json(G)
    G.nodes[0].update(label=('A',), label_encoding='mine')
    with pytest.raises(InputError, match="'label_encoding' is taken"):
        mapio.write_graphml(tmp_path / 'm.graphml', G)
    G.nodes[0].update(label='A', label_encoding='utf-8')     # any other value: an attribute
    H, _ = mapio.read_map_json(mapio.write_map_json(tmp_path / 'm.json', G))
    assert H.nodes[0] == {'label': 'A', 'label_encoding': 'utf-8'}
    bad = tmp_path / 'bad.json'
    bad.write_text('{"nodes": [{"id": 0, "label": "door", "label_encoding": "json-tuple"}],'
                   ' "edges": []}')
    with pytest.raises(InputError, match="label 'door' is not the JSON text of a list"):
        mapio.read_map_json(bad)


def test_maps_in_the_format_written_so_far_still_read(tmp_path):
    # as the mapper saves a fingerprint map and `topomap induce` a discrete one
    path = tmp_path / 'saved.json'
    path.write_text(json.dumps({
        'directed': False, 'multigraph': False, 'graph': {},
        'nodes': [{'label': [1.2, 0.5], 'count': 3, 'id': 0},
                  {'label': [2.1, 0.25], 'count': 2, 'id': 1}],
        'edges': [{'source': 0, 'target': 1}], 'n': 3, 'assignment': [0, 1, 0, 1],
        'schema': 'topomap_ros/map/1', 'current_place': 1, 'weight': None,
        'consistency': 0.1, 'kind': 'sonar_radius'}))
    G, meta = mapio.read_map_json(path)
    assert np.array_equal(G.nodes[0]['label'], [1.2, 0.5]) and G.nodes[1]['count'] == 2
    assert meta['assignment'] == [0, 1, 0, 1] and meta['n'] == 3
    legacy = tmp_path / 'legacy.json'
    legacy.write_text('{"nodes": [{"id": "a", "label": "A"}, {"id": "b", "label": "[1]"}],'
                      ' "links": [{"source": "a", "target": "b"}], "assignment": ["a", "b"]}')
    G, meta = mapio.read_map_json(legacy)
    assert dict(G.nodes(data='label')) == {'a': 'A', 'b': '[1]'}
    assert meta == {'assignment': ['a', 'b']}


# ------------------------------------------------------------------ values JSON cannot hold

def _attr_graph():
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    return G


class _Stamp:
    pass


@pytest.mark.parametrize('change, kw, where', [
    (None, {'extra': {'when': _Stamp()}}, "extra 'when'"),
    (None, {'extra': {'meta': {'runs': [1, _Stamp()]}}}, "extra 'meta'['runs'][1]"),
    (None, {'assignment': [0, _Stamp()]}, 'assignment entry 1'),
    (lambda G: G.nodes[1].update(stamp=_Stamp()), {}, "node 1 attribute 'stamp'"),
    (lambda G: G.edges[0, 1].update(w=1 + 2j), {}, "edge 0-1 attribute 'w'"),
    (lambda G: G.graph.update(tag=b'x'), {}, "graph attribute 'tag'"),
])
def test_a_value_json_cannot_hold_is_an_input_error_naming_where(tmp_path, change, kw, where):
    G = _attr_graph()
    if change is not None:
        change(G)
    with pytest.raises(InputError, match=re.escape(where) + ': JSON cannot hold'):
        mapio.map_to_json(G, **kw)       # was: returned the object (extra) or TypeError
    path = mapio.write_map_json(tmp_path / 'm.json', _attr_graph(), n=3)
    before = path.read_text()
    with pytest.raises(InputError, match=re.escape(where)):   # was: a raw TypeError
        mapio.write_map_json(path, G, **kw)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ['m.json']  # no temporary file left


@pytest.mark.parametrize('change, where', [
    (lambda G: G.nodes[1].update(stamp=_Stamp()), "node 1 attribute 'stamp': GraphML"),
    (lambda G: G.nodes[1].update(stamps=[_Stamp()]), "node 1 attribute 'stamps'[0]: JSON"),
])
def test_write_graphml_names_a_value_it_cannot_hold_and_keeps_the_old_file(tmp_path, change,
                                                                           where):
    path = mapio.write_graphml(tmp_path / 'm.graphml', _attr_graph())
    before = path.read_text()
    G = _attr_graph()
    change(G)
    with pytest.raises(InputError, match=re.escape(where)):   # was: NetworkXError, TypeError
        mapio.write_graphml(path, G)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ['m.graphml']


# ------------------------------------------------------------------ assignment and n

def test_assignment_of_tuple_node_ids_names_the_nodes_after_reading(tmp_path):
    G = nx.Graph([((0, 0), (0, 1))])
    nx.set_node_attributes(G, {(0, 0): 'A', (0, 1): 'B'}, 'label')
    path = mapio.write_map_json(tmp_path / 'a.json', G, n=3,
                                assignment=[(0, 0), (np.int64(0), 1), [0, 0]])
    H, meta = mapio.read_map_json(path)
    assert meta['assignment'] == [(0, 0), (0, 1), (0, 0)]    # was: lists, naming no node
    assert all(v in H for v in meta['assignment'])


@pytest.mark.parametrize('kw, words', [
    ({'assignment': [0, 1, 5]}, 'assignment entry 2 (5) is not a node of the map'),
    ({'assignment': [0, '1']}, "assignment entry 1 ('1') is not a node"),
    ({'assignment': 7}, 'assignment must be a sequence of node ids'),
    ({'extra': {'assignment': [9]}}, 'assignment entry 0 (9) is not a node'),
    ({'extra': {'n': 2}}, 'n must be odd'),
    ({'n': 3, 'extra': {'n': 5}}, 'n is given twice'),
])
def test_map_to_json_refuses_an_assignment_or_n_the_reader_would_refuse(kw, words):
    with pytest.raises(InputError, match=re.escape(words)):
        mapio.map_to_json(_attr_graph(), **kw)


@pytest.mark.parametrize('top, words', [
    ({'n': 2}, '"n" must be an odd gram length >= 1, got 2'),        # was: accepted
    ({'n': 0}, '"n" must be an odd gram length >= 1, got 0'),
    ({'n': True}, '"n" must be an integer'),
    ({'assignment': [0, 5]}, 'assignment entry 1 (5) is not a node of the map'),   # was: accepted
    ({'assignment': [0, '1']}, 'assignment entry 1 ("1") is not a node'),
    ({'assignment': [[0, 1]]}, 'assignment entry 0 ([0, 1]) is not a node'),
    ({'assignment': [None]}, 'assignment entry 0 (null) is not a node'),
    ({'assignment': [{'id': 0}]}, 'assignment entry 0 ({"id": 0}) is not a node'),
    ({'assignment': {'0': 0}}, '"assignment" must be a list of node ids, got dict'),
])
def test_read_map_json_is_as_strict_as_the_writer(tmp_path, top, words):
    path = tmp_path / 'm.json'
    path.write_text(json.dumps({**mapio.map_to_json(_attr_graph()), **top}))
    with pytest.raises(InputError, match=re.escape(words)):
        mapio.read_map_json(path)


# ------------------------------------------------------------------ found by mutation testing

def test_a_json_history_entry_of_white_space_only_is_an_empty_label(tmp_path):
    # a label of blanks would be no word of an n-gram file (a text history drops it too)
    p = tmp_path / 'h.json'
    p.write_text('["A", "  \\t"]')
    with pytest.raises(InputError, match='entry 1 is an empty label'):
        mapio.read_history_file(p)


def test_graphml_keeps_bool_node_ids_apart_from_ints(tmp_path):
    # True == 1 in Python, but a bool id must come back as a bool, not be refused
    G = nx.Graph([(True, 2)])
    nx.set_node_attributes(G, {True: 'A', 2: 'B'}, 'label')
    H = mapio.read_graphml(mapio.write_graphml(tmp_path / 'b.graphml', G))
    assert sorted(H.nodes, key=repr) == [2, True]
    assert {type(v) for v in H.nodes} == {bool, int}
    assert H.nodes[True]['label'] == 'A' and H.has_edge(True, 2)


def test_graphml_of_another_program_with_negative_digit_ids_reads_them_as_ints(tmp_path):
    path = tmp_path / 'other.graphml'
    H = nx.Graph([('-1', '0'), ('0', '1')])
    nx.set_node_attributes(H, {'-1': 'A', '0': 'B', '1': 'C'}, 'label')
    nx.write_graphml(H, path)                        # no node_ids attribute
    G = mapio.read_graphml(path)
    assert sorted(G.nodes) == [-1, 0, 1] and G.has_edge(-1, 0)


def test_a_multigraph_is_refused_by_the_writers_and_the_reader(tmp_path):
    M = nx.MultiGraph([(0, 1), (0, 1)])
    nx.set_node_attributes(M, {0: 'A', 1: 'B'}, 'label')
    with pytest.raises(InputError, match='simple undirected'):
        mapio.map_to_json(M)
    with pytest.raises(InputError, match='simple undirected'):
        mapio.write_graphml(tmp_path / 'm.graphml', M)
    data = {**mapio.map_to_json(_discrete_map()), 'multigraph': True}
    with pytest.raises(InputError, match='undirected and simple'):
        mapio.map_from_json(data)


def test_json_nested_one_level_past_the_limit_is_refused(tmp_path):
    # the counterpart of test_json_nested_up_to_the_limit_is_read: one more level
    p = tmp_path / 'm.json'
    attr = _nested(mapio.MAX_JSON_DEPTH - 1)      # innermost list at depth MAX + 1
    p.write_text('{"nodes": [{"id": 0, "label": "A"}], "edges": [], "graph": {"x": '
                 + attr + '}}')
    with pytest.raises(InputError, match=f'nested more than {mapio.MAX_JSON_DEPTH} levels'):
        mapio.read_map_json(p)


def test_a_map_nested_deeper_than_read_map_json_reads_is_not_written(tmp_path):
    # the writer's limit is the reader's: what it writes, read_map_json reads back
    def nested(depth):
        x: list = []
        for _ in range(depth - 1):
            x = [x]
        return x
    G = _discrete_map()
    G.graph['x'] = nested(mapio.MAX_JSON_DEPTH - 2)    # the file's deepest level: MAX
    H, _ = mapio.read_map_json(mapio.write_map_json(tmp_path / 'ok.json', G))
    assert H.graph['x'] == G.graph['x']
    G.graph['x'] = nested(mapio.MAX_JSON_DEPTH - 1)
    with pytest.raises(InputError, match=re.escape(
            f"map 'graph': lists and objects nested more than {mapio.MAX_JSON_DEPTH} "
            'levels deep in the file')):
        mapio.map_to_json(G)
    with pytest.raises(InputError, match='nested more than'):
        mapio.write_map_json(tmp_path / 'deep.json', G)
    assert not (tmp_path / 'deep.json').exists()


# ------------------------------------------------------------------ non-finite numbers

@pytest.mark.parametrize('text, token', [
    ('{"nodes": [{"id": NaN, "label": "A"}], "edges": []}', 'NaN'),
    ('{"nodes": [{"id": 1e400, "label": "A"}], "edges": []}', '1e400'),     # parses as inf
    ('{"nodes": [{"id": [0, -Infinity], "label": "A"}], "edges": []}', '-Infinity'),
    ('{"nodes": [{"id": 0, "label": "A"}], "edges": [{"source": 0, "target": Infinity}]}',
     'Infinity'),
    ('{"nodes": [{"id": 0, "label": "A"}], "edges": [], "assignment": [0, NaN]}', 'NaN'),
    ('{"nodes": [{"id": 0, "label": "A"}], "edges": [], "current_place": -1e999}', '-1e999'),
])
def test_read_map_json_refuses_non_finite_numbers(tmp_path, text, token):
    # was: NaN and inf were node ids, assignment entries and edge ends (a NaN id names no
    # node, not even itself), and writing the map again turned them into null
    path = tmp_path / 'm.json'
    path.write_text(text)
    with pytest.raises(InputError, match=re.escape(f'{path}: {token} is not a finite number')):
        mapio.read_map_json(path)


@pytest.mark.parametrize('node, edge, words', [
    (float('nan'), None, 'node id nan is not a finite number'),
    ([0, float('inf')], None, 'node id inf is not a finite number'),
    (0, float('-inf'), 'node id -inf is not a finite number'),
])
def test_map_from_json_refuses_non_finite_node_ids(node, edge, words):
    # map_from_json gets data parsed elsewhere too (a topic's JSON, json.loads allows NaN)
    data = {'nodes': [{'id': node, 'label': 'A'}],
            'edges': [] if edge is None else [{'source': node, 'target': edge}]}
    with pytest.raises(InputError, match=re.escape(words)):
        mapio.map_from_json(data)


@pytest.mark.parametrize('node', [float('nan'), float('inf'), np.float64('-inf'),
                                  (0, float('nan')), ((1, float('inf')), 2)])
def test_the_writers_refuse_a_non_finite_node_id(tmp_path, node):
    # was: map_to_json wrote it as null, write_graphml as "null" (files the readers refuse)
    G = nx.Graph([(node, 1)])
    nx.set_node_attributes(G, {node: 'A', 1: 'B'}, 'label')
    with pytest.raises(InputError, match=re.escape(f'node id {node!r} is not finite')):
        mapio.map_to_json(G)
    for name, write in (('m.json', mapio.write_map_json), ('m.graphml', mapio.write_graphml)):
        path = tmp_path / name
        path.write_text('old')
        with pytest.raises(InputError, match='is not finite'):
            write(path, G)
        assert path.read_text() == 'old'


# ------------------------------------------------------------------ deep JSON in GraphML

def _raw_graphml(path, ids=('0', '1'), node_ids='str', json_attributes='', **attrs):
    """A GraphML file as another program (or a hand edit) may write it: no checks."""
    H = nx.Graph([tuple(ids)])
    nx.set_node_attributes(H, dict(zip(ids, 'AB')), 'label')
    for name, value in attrs.items():
        H.nodes[ids[0]][name] = value
    if node_ids:
        H.graph['node_ids'] = node_ids
    if json_attributes:
        H.graph['json_attributes'] = json_attributes
    nx.write_graphml(H, path)
    return path


@pytest.mark.parametrize('kw, where', [
    ({'json_attributes': 'node:label', 'label': _DEEP}, "node '0' attribute 'label'"),
    ({'json_attributes': 'node:x', 'x': _DEEP}, "node '0' attribute 'x'"),
    ({'json_attributes': 'node:x', 'x': _nested(500)}, "node '0' attribute 'x'"),   # was read
    ({'ids': (_DEEP, '1'), 'node_ids': 'json'}, 'node id'),
    ({'ids': (_DEEP, '1'), 'node_ids': None, 'json_attributes': 'node:@id'}, 'node id'),
    ({'label_encoding': 'json-tuple', 'label': _nested(500)}, "node '0'"),
])
def test_read_graphml_refuses_json_nested_deeper_than_the_json_reader_does(tmp_path, kw,
                                                                              where):
    # was: a RecursionError traceback (and exit 1, "not isomorphic", in the CLI), or a
    # 500-level value accepted that a map JSON file may not hold
    path = _raw_graphml(tmp_path / 'deep.graphml', **kw)
    with pytest.raises(InputError, match=re.escape(where) + '.*' + re.escape(
            f'JSON nested more than {mapio.MAX_JSON_DEPTH} levels deep')) as err:
        mapio.read_graphml(path)
    assert len(str(err.value)) < 400 and '\n' not in str(err.value)     # one short line


def test_read_graphml_reads_json_nested_up_to_the_limit(tmp_path):
    path = _raw_graphml(tmp_path / 'ok.graphml', json_attributes='node:x',
                        x=_nested(mapio.MAX_JSON_DEPTH))
    G = mapio.read_graphml(path)
    depth, x = 0, G.nodes['0']['x']
    while isinstance(x, list):
        depth, x = depth + 1, x[0] if x else None
    assert depth == mapio.MAX_JSON_DEPTH


def test_read_graphml_refuses_an_integer_json_cannot_read(tmp_path):
    # was: ValueError (more than 4300 digits) as a traceback
    path = _raw_graphml(tmp_path / 'big.graphml', json_attributes='node:x', x='1' * 5000)
    with pytest.raises(InputError, match="node '0' attribute 'x' is not valid JSON"):
        mapio.read_graphml(path)


def _deep_list(depth):
    x = []
    for _ in range(depth - 1):
        x = [x]
    return x


def test_the_writers_refuse_values_nested_deeper_than_the_readers_take(tmp_path):
    # was: written, then refused by the reader (or, for GraphML, read only up to 1000)
    G = _discrete_map()
    G.nodes[0]['x'] = _deep_list(mapio.MAX_JSON_DEPTH + 1)
    with pytest.raises(InputError, match="node 0 attribute 'x': nested more than "):
        mapio.write_graphml(tmp_path / 'm.graphml', G)
    with pytest.raises(InputError, match="map 'nodes': lists and objects nested more than"):
        mapio.write_map_json(tmp_path / 'm.json', G)
    assert list(tmp_path.iterdir()) == []
    G.nodes[0]['x'] = _deep_list(mapio.MAX_JSON_DEPTH)      # as deep as GraphML reads
    H = mapio.read_graphml(mapio.write_graphml(tmp_path / 'm.graphml', G))
    assert H.nodes[0]['x'] == G.nodes[0]['x']
    G.nodes[0]['x'] = _deep_list(mapio.MAX_JSON_DEPTH - 3)   # file: {"nodes": [{"x": ...
    H, _ = mapio.read_map_json(mapio.write_map_json(tmp_path / 'm.json', G))
    assert H.nodes[0]['x'] == G.nodes[0]['x']


# ------------------------------------------------------------------ GraphML of other programs

@pytest.mark.parametrize('ids', [
    ('1', '01'),            # was: both int 1, one node with a self-loop, label 'B' lost
    ('1', '²'),             # was: '²'.isdigit(), then int('²') raised ValueError
    ('1', '+1'), ('2', '1_0'), ('-0', '0'), ('7', '1' * 5000),
])
def test_graphml_of_another_program_keeps_ids_that_are_not_plain_integers(tmp_path, ids):
    path = _raw_graphml(tmp_path / 'other.graphml', ids=ids, node_ids=None)
    G = mapio.read_graphml(path)
    assert sorted(G.nodes) == sorted(ids)
    assert dict(G.nodes(data='label')) == dict(zip(ids, 'AB'))
    assert list(G.edges) == [ids] and nx.number_of_selfloops(G) == 0


@pytest.mark.parametrize('node_ids, ids, words', [
    ('int', ('1', '01'), "node id '01' is not an integer as write_graphml writes them"),
    ('json', ('1', '1.0'), "node ids '1' and '1.0' are both the node 1"),
    ('json', ('[1]', '[1 ]'), "node ids '[1]' and '[1 ]' are both the node (1,)"),
])
def test_read_graphml_refuses_two_ids_that_would_be_one_node(tmp_path, node_ids, ids, words):
    # was: the two nodes merged silently (one label lost, a self-loop made)
    path = _raw_graphml(tmp_path / 'g.graphml', ids=ids, node_ids=node_ids)
    with pytest.raises(InputError, match=re.escape(words)):
        mapio.read_graphml(path)


# ------------------------------------------------------------------ strings XML cannot hold

_XML_HOSTILE = ['a\x01b', '\x00', '\ud800', 'x\udfffy', '\ufffe', '\uffff', 'a\rb', '\r\n',
                '\x1b[0m']


@pytest.mark.parametrize('text', _XML_HOSTILE)
@pytest.mark.parametrize('where', ['label', 'node', 'edge', 'graph', 'id', 'tuple'])
def test_graphml_strings_xml_cannot_hold_round_trip_exactly(tmp_path, text, where):
    # was: a malformed file written "successfully" over the good one, or '\r' read as '\n'
    G = _discrete_map()
    if where == 'label':
        G.nodes[1]['label'] = text
    elif where == 'node':
        G.nodes[1]['note'] = text
    elif where == 'edge':
        G.edges[0, 1]['note'] = text
    elif where == 'graph':
        G.graph['note'] = text
    elif where == 'id':
        G = nx.relabel_nodes(G, {v: f'v{v}' for v in G})
        G = nx.relabel_nodes(G, {'v1': text})
    else:
        G.nodes[1]['label'] = ('door', text)
    path = mapio.write_graphml(tmp_path / 'm.graphml', G)
    assert nx.read_graphml(path) is not None           # well-formed XML for any reader
    H = mapio.read_graphml(path)
    assert nx.utils.graphs_equal(G, H)
    assert sorted(map(repr, H.nodes)) == sorted(map(repr, G.nodes))


def test_graphml_refuses_attribute_names_it_cannot_hold_and_keeps_the_old_file(tmp_path):
    path = mapio.write_graphml(tmp_path / 'm.graphml', _discrete_map())
    before = path.read_text()
    for change, words in [
            (lambda G: G.nodes[0].update({'a\x01': 1}), "node attribute 'a\\x01'"),
            (lambda G: G.edges[0, 1].update({'a,b': [1]}), "edge attribute 'a,b'"),
            (lambda G: G.graph.update({'note,x': 'a\x01'}), "graph attribute 'note,x'")]:
        G = _discrete_map()
        change(G)
        with pytest.raises(InputError, match=re.escape(words)):
            mapio.write_graphml(path, G)
        assert path.read_text() == before
    assert [q.name for q in tmp_path.iterdir()] == ['m.graphml']


# ------------------------------------------------------------------ one set of label rules

_NX_VERSION = tuple(int(x) for x in nx.__version__.split('.')[:2])
_BAD_LABELS = [
    (float('nan'), 'label nan is not a finite number'),
    (float('-inf'), 'label -inf is not a finite number'),
    (np.float32('inf'), 'label inf is not a finite number'),
    ('', 'label is the empty string'),
    (True, 'label must be a string or a list of floats, got True'),
    (np.bool_(False), 'label must be a string or a list of floats, got False'),
    (None, 'has no "label"'),
]


@pytest.mark.parametrize('fmt', ['json', 'graphml'])
@pytest.mark.parametrize('label, words', _BAD_LABELS)
def test_both_writers_refuse_the_same_labels(tmp_path, fmt, label, words):
    # was: write_graphml checked labels only when some label was a vector
    G = _discrete_map()
    if label is None:
        del G.nodes[1]['label']
    else:
        G.nodes[1]['label'] = label
    path = tmp_path / f'm.{fmt}'
    path.write_text('old')
    write = mapio.write_map_json if fmt == 'json' else mapio.write_graphml
    with pytest.raises(InputError, match=re.escape(f'node 1{":" if label is not None else ""}'
                                                   f' {words}')):
        write(path, G)
    assert path.read_text() == 'old'


@pytest.mark.parametrize('label, words', [(label, words) for label, words in _BAD_LABELS
                                          if not isinstance(label, np.generic)])
def test_read_graphml_refuses_the_labels_map_json_refuses(tmp_path, label, words):
    # was: NaN, inf, '' and bool labels read as they were, a missing label too
    H = nx.Graph([('0', '1')])
    H.nodes['0']['label'] = 'A'
    if label is not None:
        H.nodes['1']['label'] = label
    H.graph['node_ids'] = 'str'
    path = tmp_path / 'm.graphml'
    nx.write_graphml(H, path)
    if label == '' and _NX_VERSION < (3, 4):
        words = 'has no "label"'        # older networkx reads an empty value as none
    with pytest.raises(InputError, match=re.escape(f"{path}: node '1'") + '.*'
                       + re.escape(words)):
        mapio.read_graphml(path)


def test_map_json_needs_no_particular_networkx_node_link_signature(monkeypatch):
    # a ROS install's networkx may predate node_link_data(edges=...) (Ubuntu 24.04: 3.2)
    G = nx.Graph([(0, 1), (1, 2)])
    nx.set_node_attributes(G, {0: 'A', 1: 'B', 2: 'A'}, 'label')
    G.edges[0, 1]['w'] = 2
    want = {'directed': False, 'multigraph': False, 'graph': {},
            'nodes': [{'label': 'A', 'id': 0}, {'label': 'B', 'id': 1}, {'label': 'A', 'id': 2}],
            'edges': [{'w': 2, 'source': 0, 'target': 1}, {'source': 1, 'target': 2}]}

    def networkx_3_2(G, *, source='source', target='target', name='id', key='key',
                     link='links'):
        raise AssertionError('map_to_json must not depend on node_link_data')
    monkeypatch.setattr(nx, 'node_link_data', networkx_3_2)
    data = mapio.map_to_json(G, n=3)
    assert {k: data[k] for k in want} == want
    back = mapio.map_from_json(data)
    assert sorted(back.edges) == sorted(G.edges) and back.nodes[1]['label'] == 'B'


def _reordered_neighbours() -> nx.Graph:
    """A graph whose neighbour lists are not those of adding ``G.edges`` in order."""
    G = nx.Graph()
    G.add_nodes_from((v, {'label': str(v)}) for v in range(6))
    G.add_edges_from([(0, 1), (4, 2), (2, 3), (1, 2), (5, 4), (3, 0), (1, 5)])
    G.remove_edge(2, 3)
    G.add_edge(3, 2)                # re-added: last in both neighbour lists
    assert ({v: list(G.adj[v]) for v in G}
            != {v: list(nx.Graph(list(G.edges)).adj[v]) for v in G})   # G.edges order
    return G


def test_a_map_file_keeps_every_nodes_neighbour_order(tmp_path):
    """Read back, every node lists its neighbours as in the graph written (a random walk
    draws from that list): the edges are written in an order that gives it."""
    G = _reordered_neighbours()
    want = {v: list(G.adj[v]) for v in G}
    back = mapio.read_map_json(mapio.write_map_json(tmp_path / 'm.json', G))[0]
    assert list(back) == list(G) and {v: list(back.adj[v]) for v in back} == want
    again = tmp_path / 'again.json'
    mapio.write_map_json(again, back)
    assert again.read_text() == (tmp_path / 'm.json').read_text()


def test_a_graphml_file_keeps_every_nodes_neighbour_order(tmp_path):
    """As map JSON (before: edges went node by node, so place 3 of Wean Hall, whose
    neighbours are 5, 6, 2, came back as 2, 5, 6 and a seeded walk took other steps)."""
    G = _reordered_neighbours()
    G.edges[0, 1]['weight'] = 2.5
    G.edges[1, 5]['via'] = [1.0, 2.0]          # stored as JSON
    back = mapio.read_graphml(mapio.write_graphml(tmp_path / 'm.graphml', G))
    assert list(back) == list(G)
    assert {v: list(back.adj[v]) for v in back} == {v: list(G.adj[v]) for v in G}
    assert back.edges[0, 1] == {'weight': 2.5} and back.edges[1, 5] == {'via': [1.0, 2.0]}
    truth = wean_hall.wean_graph()
    back = mapio.read_graphml(mapio.write_graphml(tmp_path / 'w.graphml', truth))
    assert list(back.adj[3]) == list(truth.adj[3]) == [5, 6, 2]
    again = tmp_path / 'again.graphml'
    mapio.write_graphml(again, back)
    assert again.read_text() == (tmp_path / 'w.graphml').read_text()
