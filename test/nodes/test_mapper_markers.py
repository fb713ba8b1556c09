"""The mapper's marker arrays: a MarkerCache gives the same arrays and reuses markers."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

pytest.importorskip('visualization_msgs')

from topomap_ros.core.layout import Layout  # noqa: E402
from topomap_ros.nodes.markers import (  # noqa: E402
    EDGE_NS, LABEL_NS, PLACE_NS, MarkerCache, label_summary, map_markers)


def _growing_maps(steps: int = 12, seed: int = 0) -> list[tuple[nx.Graph, int]]:
    """Maps that grow by a vertex or an edge per step; labels drift; current moves."""
    rng = np.random.default_rng(seed)
    G = nx.Graph()
    G.add_node(0, label=np.array([1.0]))
    out = []
    cur = 0
    for t in range(steps):
        if t % 3 == 0 or G.number_of_nodes() < 3:
            v = G.number_of_nodes()
            G.add_node(v, label=np.array([rng.uniform(0.5, 3.0)]))
            G.add_edge(cur, v)
            cur = v
        else:
            u, v = rng.choice(G.number_of_nodes(), 2, replace=False)
            G.add_edge(int(u), int(v))
            cur = int(v)
        G.nodes[cur]['label'] = G.nodes[cur]['label'] + 0.01   # the visited label moves
        out.append((G.copy(), cur))
    return out


def test_cached_markers_equal_uncached_and_are_reused():
    lay = Layout(spacing=1.0, seed=0)
    cache = MarkerCache()
    arrays = []
    reused = 0
    for i, (G, cur) in enumerate(_growing_maps()):
        pos = lay.update(G)
        plain = map_markers(G, pos, current_place=cur, tag=str(i))
        cached = map_markers(G, pos, current_place=cur, tag=str(i), cache=cache)
        assert cached == plain
        if arrays:
            before = {id(m) for m in arrays[-1][1].markers}
            reused += sum(id(m) in before for m in cached.markers)
        arrays.append((plain, cached))
    assert reused > 0                               # unchanged vertices were not rebuilt
    for plain, cached in arrays:                    # later calls changed no earlier array
        assert cached == plain
    assert len(cache) == len(arrays[-1][1].markers) - 1     # all but the DELETEALL


def test_cache_follows_frame_and_removed_vertices():
    G = nx.path_graph(3)
    nx.set_node_attributes(G, {v: np.array([float(v)]) for v in G}, 'label')
    pos = {v: (float(v), 0.0) for v in G}
    cache = MarkerCache()
    a = map_markers(G, pos, current_place=0, cache=cache)
    b = map_markers(G, pos, current_place=0, frame_id='odom', cache=cache)
    assert all(m.header.frame_id == 'odom' for m in b.markers)
    assert all(m.header.frame_id == 'map' for m in a.markers)
    G.remove_node(2)
    c = map_markers(G, {v: pos[v] for v in G}, current_place=1, frame_id='odom', cache=cache)
    assert c == map_markers(G, {v: pos[v] for v in G}, current_place=1, frame_id='odom')
    assert len(cache) == 2 * G.number_of_nodes() + 1     # spheres, texts, one edge list


def test_integer_vertex_ids_are_the_marker_ids_and_edges_join_their_ends():
    G = nx.Graph([(0, 3), (3, 7)])
    nx.set_node_attributes(G, {v: np.array([1.0 + v]) for v in G}, 'label')
    pos = {0: (0.0, 0.0), 3: (1.0, 0.5), 7: (2.0, -1.0)}
    arr = map_markers(G, pos, current_place=3)
    spheres = {m.id: m for m in arr.markers if m.ns == PLACE_NS}
    texts = {m.id: m for m in arr.markers if m.ns == LABEL_NS}
    assert set(spheres) == set(texts) == {0, 3, 7}     # the vertex ids, gaps and all
    for v, (x, y) in pos.items():
        assert (spheres[v].pose.position.x, spheres[v].pose.position.y) == (x, y)
    assert spheres[3].scale.x > spheres[0].scale.x == spheres[7].scale.x
    [edges] = [m for m in arr.markers if m.ns == EDGE_NS]
    pts = [(p.x, p.y) for p in edges.points]
    segments = {frozenset(pts[i:i + 2]) for i in range(0, len(pts), 2)}
    assert len(pts) == 4
    assert segments == {frozenset((pos[u], pos[v])) for u, v in G.edges}
    # a vertex leaving the map does not renumber the others
    G.remove_node(0)
    later = map_markers(G, {v: pos[v] for v in G}, current_place=7)
    assert {m.id for m in later.markers if m.ns == PLACE_NS} == {3, 7}


def test_label_summary_of_each_kind():
    hist = np.eye(1, 125, 7)[0]
    assert label_summary('A') == 'A'
    assert label_summary([1.234]) == '1.23 m'
    assert label_summary(hist) == 'hist[125] peak 7'
    # fused: the radius, then the peak of the histogram part (bin 7, not the radius)
    assert label_summary(np.r_[2.5, hist]) == '2.50 m, hist peak 7'


def test_label_summary_of_discrete_tuple_and_number_labels():
    # was: ValueError for ('door', 'red'); (0, 1) read as a 2-bin histogram, 3 as 3 m
    assert label_summary(('door', 'red')) == '["door","red"]'
    assert label_summary((0, (1, 'x'))) == '[0,[1,"x"]]'
    assert label_summary(3) == '3' and label_summary(2.5) == '2.5'
    assert label_summary(np.array([3.0])) == '3.00 m'     # a fingerprint stays one


def test_markers_of_a_map_with_tuple_labels_name_them():
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: ('door', 'red'), 1: 'B'}, 'label')
    arr = map_markers(G, {0: (0.0, 0.0), 1: (1.0, 0.0)}, current_place=0)
    texts = {m.id: m.text for m in arr.markers if m.ns == LABEL_NS}
    assert texts == {0: '0: ["door","red"]', 1: '1: B'}


def test_stamp_and_scale_reach_every_marker_and_a_cache_follows_them():
    from builtin_interfaces.msg import Time
    G = nx.path_graph(3)
    nx.set_node_attributes(G, {v: np.array([1.0 + v]) for v in G}, 'label')
    pos = {v: (float(v), 0.0) for v in G}
    cache = MarkerCache()
    for stamp, scale in ((Time(sec=5, nanosec=7), 0.3), (Time(sec=6, nanosec=0), 0.3),
                         (Time(sec=6, nanosec=0), 0.5)):
        arr = map_markers(G, pos, current_place=1, stamp=stamp, scale=scale, cache=cache)
        assert arr == map_markers(G, pos, current_place=1, stamp=stamp, scale=scale)
        assert all(m.header.stamp == stamp for m in arr.markers)
        spheres = {m.id: m for m in arr.markers if m.ns == PLACE_NS}
        texts = [m for m in arr.markers if m.ns == LABEL_NS]
        assert spheres[0].scale.x == pytest.approx(scale)
        assert spheres[1].scale.x == pytest.approx(1.6 * scale)      # the current place
        assert all(t.scale.z == pytest.approx(0.7 * scale) for t in texts)
        assert all(t.pose.position.z == pytest.approx(1.5 * scale) for t in texts)  # above
    # without a stamp: zero time, RViz's "latest"
    assert all(m.header.stamp == Time() for m in map_markers(G, pos).markers)


def test_ids_a_marker_cannot_hold_are_renumbered():
    # Marker.id is an int32: a negative or a larger id is numbered by position instead
    G = nx.Graph([(-1, 2**31)])
    nx.set_node_attributes(G, {v: 'A' for v in G}, 'label')
    arr = map_markers(G, {-1: (0.0, 0.0), 2**31: (1.0, 0.0)})
    texts = {m.id: m.text for m in arr.markers if m.ns == LABEL_NS}
    assert texts == {0: '-1: A', 1: f'{2**31}: A'}


def test_an_empty_fingerprint_label_is_a_question_mark():
    assert label_summary([]) == '?' and label_summary(np.zeros(0)) == '?'
