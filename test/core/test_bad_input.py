"""Bad input to the core's public functions raises the core's InputError with a one-line
message that names the argument, not a numpy, networkx or Python error from deep inside."""

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import consistency, grams, isomorphism, mapio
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
