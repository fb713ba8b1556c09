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
    # centred on the origin (the map frame's), not wherever the spring layout put it
    assert np.mean(list(a.values()), axis=0) == pytest.approx([0.0, 0.0], abs=1e-9)


def test_a_fresh_layout_without_edges_is_a_row_one_spacing_apart():
    G = nx.empty_graph('abc')
    assert incremental_layout(G, spacing=2.5, seed=0) == \
        {'a': (0.0, 0.0), 'b': (2.5, 0.0), 'c': (5.0, 0.0)}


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


def _reference_layout(G, previous, *, spacing, iterations, seed):
    """The layout as first written: a full scan of the pending vertices for the next one
    and N x N forces over every vertex (the fast code must give the same floats)."""
    from topomap_ros.core._args import make_rng
    from topomap_ros.core.layout import _fresh_layout, _position
    import math
    rng = make_rng(seed)
    nodes = list(G.nodes)
    known = {v: _position(v, previous[v]) for v in nodes if v in previous}
    new = [v for v in nodes if v not in known]
    if not new:
        return {v: (float(known[v][0]), float(known[v][1])) for v in nodes}
    if not known:
        pos = _fresh_layout(G, spacing, rng)
        return {v: (float(pos[v][0]), float(pos[v][1])) for v in nodes}
    pos = dict(known)
    pending = set(new)
    while pending:
        v = max(sorted(pending, key=nodes.index),
                key=lambda u: sum(1 for w in G[u] if w in pos and w != u))
        placed_nb = [pos[w] for w in G[v] if w in pos and w != v]
        everything = np.array(list(pos.values()))
        centre = everything.mean(axis=0)
        if placed_nb:
            anchor = np.mean(placed_nb, axis=0)
            away = anchor - centre
            norm = float(np.linalg.norm(away))
            angle = math.atan2(away[1], away[0]) if norm > 1e-9 else rng.uniform(0, 2 * math.pi)
            angle += rng.normal(0.0, 0.6)
            p = anchor + spacing * np.array([math.cos(angle), math.sin(angle)])
        else:
            radius = float(np.max(np.linalg.norm(everything - centre, axis=1))) + spacing
            angle = rng.uniform(0, 2 * math.pi)
            p = centre + radius * np.array([math.cos(angle), math.sin(angle)])
        pos[v] = p
        pending.remove(v)
    index = {v: i for i, v in enumerate(nodes)}
    P = np.array([pos[v] for v in nodes], dtype=float)
    A = np.zeros((len(nodes), len(nodes)))
    for u, w in G.edges:
        if u != w:
            A[index[u], index[w]] = A[index[w], index[u]] = 1.0
    movable = np.array([v not in known for v in nodes])
    k, t0 = spacing, 0.5 * spacing
    for it in range(iterations):
        delta = P[:, None, :] - P[None, :, :]
        dist = np.sqrt((delta ** 2).sum(axis=-1))
        np.fill_diagonal(dist, k)
        dist = np.maximum(dist, 1e-3 * k)
        rep = (k * k / dist ** 2)[:, :, None] * delta
        att = (A * dist / k)[:, :, None] * delta
        disp = rep.sum(axis=1) - att.sum(axis=1)
        norm = np.sqrt((disp ** 2).sum(axis=-1))
        t = t0 * (1.0 - it / iterations)
        step = np.where(norm > 0, np.minimum(norm, t) / np.maximum(norm, 1e-12), 0.0)
        P[movable] += disp[movable] * step[movable, None]
    out = {v: (float(P[i, 0]), float(P[i, 1])) for v, i in index.items()}
    for v, p in known.items():
        out[v] = (float(p[0]), float(p[1]))
    return out


def _random_case(rng, trial):
    n = int(rng.integers(2, 40))
    s = int(rng.integers(10**9))
    G = [nx.gnp_random_graph(n, 0.12, seed=s),                       # several components
         nx.random_labeled_tree(n, seed=s),
         nx.gnp_random_graph(n, 0.1, seed=s, directed=True),
         nx.grid_2d_graph(3, max(1, n // 3))][trial % 4]
    if trial % 3 == 0:
        G.add_edges_from((v, v) for v in list(G)[::4])              # self-loops
    nodes = list(G)
    H = G.__class__()                                               # shuffled node order
    H.add_nodes_from(nodes[i] for i in rng.permutation(len(nodes)))
    H.add_edges_from(G.edges)
    keep = rng.choice(len(nodes), int(rng.integers(1, len(nodes))), replace=False)
    previous = {nodes[i]: tuple(rng.normal(size=2) * 3) for i in keep}
    return H, previous


def test_positions_are_bit_equal_to_the_reference_layout():
    # Placement by heap and running centre, and forces for the movable rows only in
    # blocks, compute the same floats as the full scans did
    rng = np.random.default_rng(7)
    for trial in range(60):
        G, previous = _random_case(rng, trial)
        for iterations in (0, 1, 30):
            kw = dict(spacing=1.3, iterations=iterations, seed=trial)
            assert incremental_layout(G, previous, **kw) == \
                _reference_layout(G, previous, **kw), (trial, iterations)


def test_relaxation_in_small_blocks_is_the_same(monkeypatch):
    import topomap_ros.core.layout as layout
    G = nx.gnp_random_graph(50, 0.08, seed=3)
    previous = {0: (0.0, 0.0), 5: (1.0, 1.0)}
    monkeypatch.setattr(layout, '_BLOCK_ELEMENTS', 7)                # one row per block
    assert incremental_layout(G, previous, seed=4) == \
        _reference_layout(G, previous, spacing=1.0, iterations=50, seed=4)


class _Counted:
    """A node id that counts the hashes and comparisons made of it."""
    calls = 0

    def __init__(self, i):
        self.i = i

    def __hash__(self):
        _Counted.calls += 1
        return hash(self.i)

    def __eq__(self, other):
        _Counted.calls += 1
        return isinstance(other, _Counted) and self.i == other.i


@pytest.mark.parametrize('make', [nx.path_graph, lambda n: nx.random_labeled_tree(n, seed=1),
                                  lambda n: nx.grid_2d_graph(10, n // 10)])
def test_placing_many_new_vertices_looks_at_each_vertex_a_bounded_number_of_times(make):
    # was a scan of every pending vertex (and a list.index per vertex) for each vertex
    # placed: ~2500 node hashes/comparisons per vertex or edge on a 120-vertex path
    G = make(120)
    G = nx.relabel_nodes(G, {v: _Counted(i) for i, v in enumerate(G)})
    first = next(iter(G))
    _Counted.calls = 0
    pos = incremental_layout(G, {first: (0.0, 0.0)}, iterations=0, seed=0)
    assert len(pos) == 120 and pos[first] == (0.0, 0.0)
    assert _Counted.calls <= 30 * (G.number_of_nodes() + G.number_of_edges())
