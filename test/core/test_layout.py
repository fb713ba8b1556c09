"""Stable incremental layout of growing maps (display only)."""

import networkx as nx
import numpy as np
import pytest

from topomap_ros.core.errors import InputError
from topomap_ros.core.layout import Layout, incremental_layout
from topomap_ros.core.wean_hall import wean_graph


def _grow(G, start=0):
    """Subgraphs of G growing one BFS vertex at a time."""
    H = nx.Graph()
    for v in nx.bfs_tree(G, start):
        H.add_node(v)
        H.add_edges_from((v, w) for w in G[v] if w in H)
        yield H.copy()


def test_existing_positions_never_move():
    lay = Layout(seed=0)
    history = []
    for H in _grow(wean_graph()):
        history.append(lay.update(H))
    for before, after in zip(history, history[1:]):
        for v, p in before.items():
            assert after[v] == p
    assert set(history[-1]) == set(range(11))


def test_new_vertices_land_near_neighbours_and_apart():
    pos = {}
    for H in _grow(wean_graph()):
        pos = incremental_layout(H, pos, spacing=1.0, seed=1)
    P = np.array([pos[v] for v in range(11)])
    D = np.linalg.norm(P[:, None] - P[None], axis=-1)
    np.fill_diagonal(D, np.inf)
    assert D.min() > 0.5                       # no two vertices on top of each other
    edges = [np.linalg.norm(np.subtract(pos[a], pos[b])) for a, b in wean_graph().edges]
    assert max(edges) < 4.0


def test_fresh_layout_is_seeded_and_scaled():
    G = wean_graph()
    a = incremental_layout(G, seed=3, spacing=2.0)
    b = incremental_layout(G, seed=3, spacing=2.0)
    assert a == b
    lengths = [np.linalg.norm(np.subtract(a[u], a[v])) for u, v in G.edges]
    assert np.median(lengths) == pytest.approx(2.0)


def test_edge_cases():
    assert incremental_layout(nx.Graph()) == {}
    G = nx.Graph()
    G.add_node('a')
    assert incremental_layout(G) == {'a': (0.0, 0.0)}
    G.add_node('b')                             # a vertex without edges goes on a ring
    pos = incremental_layout(G, {'a': (0.0, 0.0)}, seed=0)
    assert pos['a'] == (0.0, 0.0) and np.hypot(*pos['b']) > 0.5
    with pytest.raises(InputError):
        incremental_layout(G, spacing=0.0)


def test_vanished_vertex_comes_back_in_place():
    lay = Layout(seed=2)
    p1 = lay.update(nx.path_graph(4))
    lay.update(nx.path_graph(3))
    p3 = lay.update(nx.path_graph(4))
    assert p3[3] == p1[3]


@pytest.mark.parametrize('kw, words', [
    (dict(spacing='x'), 'spacing must be positive'),          # was a TypeError
    (dict(spacing=-1.0), 'spacing must be positive'),
    (dict(iterations=-1), 'iterations must be an integer'),
    (dict(previous={0: (0.0, 0.0, 0.0)}), 'two finite numbers'),  # was a broadcast error
    (dict(previous={0: (float('nan'), 0.0)}), 'two finite numbers'),  # NaN spread
])
def test_layout_inputs_are_checked(kw, words):
    with pytest.raises(InputError, match=words):
        incremental_layout(nx.path_graph(3), **kw)


def test_layout_object_checks_at_construction():
    with pytest.raises(InputError, match='spacing must be positive'):
        Layout(spacing=-1)                                     # was refused only at update()


def test_without_relaxation_each_new_vertex_sits_one_spacing_from_its_placed_neighbour():
    # a chain 0-1-2-3 grown from 0 alone: 1 is placed next to 0, then 2 next to 1, then
    # 3 next to 2 (the vertex with the most placed neighbours first), each at distance
    # spacing from its anchor
    G = nx.path_graph(4)
    for seed in range(5):
        pos = incremental_layout(G, {0: (0.0, 0.0)}, spacing=2.0, iterations=0, seed=seed)
        for u, v in G.edges:
            assert np.linalg.norm(np.subtract(pos[u], pos[v])) == pytest.approx(2.0)


@pytest.mark.parametrize('spacing', [1.5, 2.0])
def test_a_new_vertex_between_two_fixed_neighbours_relaxes_to_edges_of_one_spacing(spacing):
    # Fruchterman-Reingold forces k^2/d (repulsion) and d^2/k (attraction) with k =
    # spacing balance at d = k; by symmetry the new vertex ends on the perpendicular
    # bisector of its two fixed neighbours at distance spacing from both
    G = nx.Graph([(0, 2), (1, 2)])
    for seed in range(5):
        pos = incremental_layout(G, {0: (-1.0, 0.0), 1: (1.0, 0.0)}, spacing=spacing,
                                 seed=seed)
        assert pos[0] == (-1.0, 0.0) and pos[1] == (1.0, 0.0)
        for fixed in (0, 1):
            d = np.linalg.norm(np.subtract(pos[2], pos[fixed]))
            assert d == pytest.approx(spacing, rel=0.02)
