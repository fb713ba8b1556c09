"""Tests of ``topomap evaluate``: a map against the ground truth, as the demo reports it."""

import json

import networkx as nx
import numpy as np
import pytest

from _cli_run import assert_one_line_error, run

from topomap_ros.core import mapio, wean_hall
from topomap_ros.core.environments import random_traversal
from topomap_ros.core.errors import InputError
from topomap_ros.core.isomorphism import structure_isomorphic
from topomap_ros.core.pf_oracle import partition_accuracy, vertex_matching, visited_subgraph


def labelled(edges, labels):
    G = nx.Graph(edges)
    nx.set_node_attributes(G, labels, 'label')
    return G


def _files(tmp_path, G, assignment, truth, places):
    m, t, p = tmp_path / 'm.json', tmp_path / 't.json', tmp_path / 'places.txt'
    mapio.write_map_json(m, G, n=3, assignment=assignment)
    mapio.write_map_json(t, truth)
    p.write_text(''.join(f'{x}\n' for x in places))
    return m, t, p


def _split(tmp_path):
    """A 4-cycle walk whose place 3 the map split in two (vertices 9 and 3)."""
    truth = labelled([(0, 1), (1, 2), (2, 3), (3, 0)], dict(enumerate('ABCD')))
    G = labelled([(0, 1), (1, 2), (2, 9), (9, 0), (2, 3), (3, 0)],
                 {0: 'A', 1: 'B', 2: 'C', 3: 'D', 9: 'D'})
    return _files(tmp_path, G, [0, 1, 2, 9, 0, 1, 2, 3, 0], truth,
                  [0, 1, 2, 3, 0, 1, 2, 3, 0])


def _evaluate(argv, capsys):
    code, out, err = run(['evaluate', *argv, '--json'], capsys)
    assert code == 0, err
    assert out.count('\n') == 1                 # one object on one line
    return json.loads(out)


# ----------------------------------------------------------------- hand-built maps

def test_a_split_place_text_report(tmp_path, capsys):
    m, t, p = _split(tmp_path)
    code, out, err = run(['evaluate', m, '--truth', t, '--true-places', p], capsys)
    assert (code, err) == (0, '')
    # place 3's two visits went to vertices 9 and 3, one each: a tie, 9 came first, so 3
    # is unmatched and its step (the 8th) is the one wrong step of 9
    assert out == (f'map {m}: 5 vertices, 6 edges\n'
                   f'ground truth {t}: 4 places, 4 corridors\n'
                   'visited part of the ground truth (the places and corridors of the true '
                   'walk): 4 places, 4 corridors\n'
                   'isomorphic to the visited part of the ground truth: no\n'
                   'partition accuracy: 0.889 (8 of 9 steps)\n'
                   '  vertex   0: place   0   visits   3\n'
                   '  vertex   1: place   1   visits   2\n'
                   '  vertex   2: place   2   visits   2\n'
                   '  vertex   3: place   -   visits   1\n'
                   '  vertex   9: place   3   visits   1\n')


def test_a_split_place_json_report(tmp_path, capsys):
    m, t, p = _split(tmp_path)
    r = _evaluate([m, '--truth', t, '--true-places', p], capsys)
    assert r == {
        'map': {'file': str(m), 'vertices': 5, 'edges': 6},
        'truth': {'file': str(t), 'places': 4, 'corridors': 4},
        'compared_with': 'visited', 'visited': {'places': 4, 'corridors': 4},
        'isomorphic': False, 'steps': 9, 'partition_accuracy': pytest.approx(8 / 9),
        'vertices': [{'vertex': 0, 'place': 0, 'visits': 3},
                     {'vertex': 1, 'place': 1, 'visits': 2},
                     {'vertex': 2, 'place': 2, 'visits': 2},
                     {'vertex': 3, 'place': None, 'visits': 1},
                     {'vertex': 9, 'place': 3, 'visits': 1}]}


def test_merged_places_with_string_vertices(tmp_path, capsys):
    # places 1 and 3 of a 4-cycle merged into vertex 'b': 2 of its 3 steps are place 1,
    # so the step at place 3 is the one wrong step of 7
    truth = labelled([(0, 1), (1, 2), (2, 3), (3, 0)], dict(enumerate('ABCB')))
    G = labelled([('a', 'b'), ('b', 'c')], {'a': 'A', 'b': 'B', 'c': 'C'})
    m, t, p = _files(tmp_path, G, list('abcbabc'), truth, [0, 1, 2, 3, 0, 1, 2])
    r = _evaluate([m, '--truth', t, '--true-places', p], capsys)
    assert (r['isomorphic'], r['steps'], r['visited']) == (False, 7, {'places': 4,
                                                                      'corridors': 4})
    assert r['partition_accuracy'] == pytest.approx(6 / 7)
    assert r['vertices'] == [{'vertex': 'a', 'place': 0, 'visits': 2},
                             {'vertex': 'b', 'place': 1, 'visits': 3},
                             {'vertex': 'c', 'place': 2, 'visits': 2}]
    code, out, _ = run(['evaluate', m, '--truth', t, '--true-places', p], capsys)
    assert code == 0 and 'partition accuracy: 0.857 (6 of 7 steps)\n' in out
    assert '  vertex   b: place   1   visits   3\n' in out


def test_a_right_map_of_part_of_the_truth_is_isomorphic_to_the_visited_part_only(
        tmp_path, capsys):
    # the truth has a spur 2-4 the walk never took, and the walk stays at 1 once
    truth = labelled([(0, 1), (1, 2), (2, 3), (3, 0), (2, 4)], dict(enumerate('ABCDE')))
    G = labelled([(10, 11), (11, 12), (12, 13), (13, 10)], dict(zip(range(10, 14), 'ABCD')))
    m, t, p = _files(tmp_path, G, [10, 11, 11, 12, 13, 10, 11], truth,
                     [0, 1, 1, 2, 3, 0, 1])
    r = _evaluate([m, '--truth', t, '--true-places', p], capsys)
    assert (r['truth'], r['visited']) == ({'file': str(t), 'places': 5, 'corridors': 5},
                                          {'places': 4, 'corridors': 4})
    assert (r['isomorphic'], r['partition_accuracy']) == (True, 1.0)
    assert [(v['vertex'], v['place']) for v in r['vertices']] == [(10, 0), (11, 1), (12, 2),
                                                                  (13, 3)]
    code, out, _ = run(['evaluate', m, '--truth', t, '--true-places', p], capsys)
    assert 'isomorphic to the visited part of the ground truth: yes\n' in out
    assert 'partition accuracy: 1.000 (7 of 7 steps)\n' in out
    # without the true places: the whole truth, which has the spur, and no accuracy
    code, out, err = run(['evaluate', m, '--truth', t], capsys)
    assert (code, err) == (0, '')
    assert out == (f'map {m}: 4 vertices, 4 edges\n'
                   f'ground truth {t}: 5 places, 5 corridors\n'
                   'no --true-places: the map is compared with the whole ground truth, and '
                   'there is no partition accuracy\n'
                   'isomorphic to the whole ground truth: no\n')
    r = _evaluate([m, '--truth', t], capsys)
    assert r == {'map': {'file': str(m), 'vertices': 4, 'edges': 4},
                 'truth': {'file': str(t), 'places': 5, 'corridors': 5},
                 'compared_with': 'whole', 'visited': None, 'isomorphic': False,
                 'steps': None, 'partition_accuracy': None, 'vertices': None}
    truth.remove_node(4)                        # the same map and the whole truth: yes
    mapio.write_map_json(t, truth)
    assert _evaluate([m, '--truth', t], capsys)['isomorphic'] is True


def test_a_map_without_assignment_is_evaluated_against_the_whole_truth(tmp_path, capsys):
    # as the mapper saves its GraphML: no assignment, and none needed without true places
    m, t, _ = _split(tmp_path)
    G, _ = mapio.read_map_json(m)
    g = tmp_path / 'm.graphml'
    mapio.write_graphml(g, G)
    r = _evaluate([g, '--truth', t], capsys)
    assert (r['map'], r['compared_with'], r['isomorphic']) == (
        {'file': str(g), 'vertices': 5, 'edges': 6}, 'whole', False)


# ----------------------------------------------------------------- a filter's map

@pytest.mark.parametrize('suffix', ['.json', '.graphml'])
def test_a_pf_map_of_a_wean_hall_traversal(tmp_path, capsys, suffix):
    # a real map: the filter on fused sonar + colour fingerprints of a random walk
    full = wean_hall.wean_graph()
    walk = random_traversal(full, 60, seed=0)
    np.save(tmp_path / 'f.npy',
            wean_hall.sample_fingerprints(walk, 'sonar_radius+rgb_hist_5x5x5', seed=0))
    m, t, p = tmp_path / f'm{suffix}', tmp_path / 'wean.json', tmp_path / 'walk.json'
    code, _, err = run(['induce', '--fingerprints', tmp_path / 'f.npy', '--n', 3,
                        '--particles', 10, '--seed', 0, '--out', m], capsys)
    assert code == 0, err
    mapio.write_map_json(t, full)
    p.write_text(json.dumps(walk))
    r = _evaluate([m, '--truth', t, '--true-places', p], capsys)

    M = mapio.read_graphml(m) if suffix == '.graphml' else mapio.read_map_json(m)[0]
    assignment = (M.graph if suffix == '.graphml' else mapio.read_map_json(m)[1])['assignment']
    visited = visited_subgraph(full, walk)
    assert r['map'] == {'file': str(m), 'vertices': M.number_of_nodes(),
                        'edges': M.number_of_edges()}
    assert r['truth'] == {'file': str(t), 'places': 11, 'corridors': 13}
    assert r['visited'] == {'places': visited.number_of_nodes(),
                            'corridors': visited.number_of_edges()}
    assert r['isomorphic'] == structure_isomorphic(M, visited)
    assert r['steps'] == 60
    assert r['partition_accuracy'] == partition_accuracy(walk, assignment)
    matching = vertex_matching(walk, assignment)
    assert r['vertices'] == [{'vertex': v, 'place': matching.get(v),
                              'visits': assignment.count(v)} for v in sorted(M)]

    code, out, err = run(['evaluate', m, '--truth', t, '--true-places', p], capsys)
    assert (code, err) == (0, '')
    lines = out.splitlines()
    assert lines[3] == ('isomorphic to the visited part of the ground truth: '
                        + ('yes' if r['isomorphic'] else 'no'))
    right = sum(matching.get(a) == w for a, w in zip(assignment, walk))
    assert lines[4] == f'partition accuracy: {right / 60:.3f} ({right} of 60 steps)'
    assert len(lines) == 5 + M.number_of_nodes()
    # '-' exactly for the vertices the matching leaves out
    assert [line.split()[3] == '-' for line in lines[5:]] == [v not in matching
                                                             for v in sorted(M)]


# ----------------------------------------------------------------- bad input -> exit 2

@pytest.mark.parametrize('case, words', [
    ('no map file', ['nothing.json']),
    ('no truth file', ['nothing.json']),
    ('no true-places file', ['nothing.txt']),
    ('malformed truth', ['t.json']),
    ('no truth option', ['--truth']),
    ('no assignment', ['m.json', 'no "assignment"']),
    ('graphml without assignment', ['m.graphml', 'not in the GraphML one']),
    ('fewer places', ['places.txt: 8 true places, but', 'assigns 9 steps']),
    ('more places', ['places.txt: 10 true places, but']),
    ('unknown place', ["step 2 is at 'Z', which is not a node of the ground truth"]),
    ('not adjacent', ["places.txt: steps 1 and 2 are at '1' and '3', which are not "
                      'adjacent in the ground truth']),
    ('assignment not in map', ['m.json', 'assignment entry 7', 'not a node of the map']),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, case, words):
    m, t, p = _split(tmp_path)
    argv = ['evaluate', m, '--truth', t, '--true-places', p]
    if case == 'no map file':
        argv[1] = tmp_path / 'nothing.json'
    elif case == 'no truth file':
        argv[3] = tmp_path / 'nothing.json'
    elif case == 'no true-places file':
        argv[5] = tmp_path / 'nothing.txt'
    elif case == 'malformed truth':
        t.write_text('{"nodes": [')
    elif case == 'no truth option':
        argv = ['evaluate', m, '--true-places', p]
    elif case == 'no assignment':
        G, _ = mapio.read_map_json(m)
        mapio.write_map_json(m, G)
    elif case == 'graphml without assignment':
        G, _ = mapio.read_map_json(m)
        argv[1] = tmp_path / 'm.graphml'
        mapio.write_graphml(argv[1], G)
    elif case == 'fewer places':
        p.write_text('0\n1\n2\n3\n0\n1\n2\n3\n')
    elif case == 'more places':
        p.write_text('0\n1\n2\n3\n0\n1\n2\n3\n0\n1\n')
    elif case == 'unknown place':
        p.write_text('0\n1\nZ\n3\n0\n1\n2\n3\n0\n')
    elif case == 'not adjacent':
        p.write_text('0\n1\n3\n3\n0\n1\n2\n3\n0\n')
    else:
        G, meta = mapio.read_map_json(m)
        G.add_node(7, label='D')                # written with the vertex, then removed
        mapio.write_map_json(m, G, n=3, assignment=[0, 1, 2, 9, 0, 1, 2, 7, 0])
        data = json.loads(m.read_text())
        data['nodes'] = [v for v in data['nodes'] if v['id'] != 7]
        m.write_text(json.dumps(data))
    for json_flag in ([], ['--json']):          # the same error, and nothing on stdout
        code, out, err = run(argv + json_flag, capsys)
        assert_one_line_error(code, err, *words)
        assert out == ''


@pytest.mark.parametrize('command', ['evaluate', 'draw'])
def test_a_true_place_naming_two_truth_nodes_is_refused(tmp_path, capsys, command):
    # truth nodes 1 and '1': the file's "1" could be either (both fit the walk here), so
    # neither is taken silently
    truth = labelled([(0, 1), (1, 2), (2, '1'), ('1', 0)], {0: 'A', 1: 'B', 2: 'C', '1': 'D'})
    G = labelled([(0, 1), (1, 2), (2, 3), (3, 0)], dict(enumerate('ABCD')))
    m, t, p = _files(tmp_path, G, [0, 3, 2, 3, 0], truth, [0, 1, 2, 1, 0])
    picture = tmp_path / 'm.png'
    argv = [command, m, '--truth', t, '--true-places', p]
    code, out, err = run(argv + (['--out', picture] if command == 'draw' else []), capsys)
    assert_one_line_error(code, err, "places.txt: step 1 is at '1'", "two nodes of that text",
                          "1 and '1'")
    assert out == '' and not picture.exists()


def test_help_lists_evaluate(capsys):
    code, out, _ = run(['--help'], capsys)
    assert code == 0 and 'evaluate' in out
    code, out, _ = run(['evaluate', '--help'], capsys)
    assert code == 0 and '--true-places' in out and '--json' in out


def test_visited_subgraph_refuses_a_place_the_graph_lacks():
    with pytest.raises(InputError, match="place 'x' of the walk is not a node"):
        visited_subgraph(nx.path_graph(3), [0, 1, 'x'])


def test_the_text_report_says_1_edge_and_1_step(tmp_path, capsys):
    # was: '1 edges', '1 corridors', '(1 of 1 steps)'
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    m, t, p = tmp_path / 'm.json', tmp_path / 't.json', tmp_path / 'p.txt'
    mapio.write_map_json(m, G, n=1, assignment=[0])
    mapio.write_map_json(t, G)
    p.write_text('0\n')
    code, out, err = run(['evaluate', m, '--truth', t, '--true-places', p], capsys)
    assert (code, err) == (0, '')
    lines = out.splitlines()
    assert lines[:3] == [f'map {m}: 2 vertices, 1 edge',
                         f'ground truth {t}: 2 places, 1 corridor',
                         'visited part of the ground truth (the places and corridors of the true '
                         'walk): 1 place, 0 corridors'], out
    assert lines[4] == 'partition accuracy: 1.000 (1 of 1 step)', out
