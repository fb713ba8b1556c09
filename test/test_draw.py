"""Tests of the PNG picture of a map (topomap_ros.draw)."""

import os
import stat

import networkx as nx
import numpy as np
import pytest

pytest.importorskip('visualization_msgs')   # label summaries come from the marker module

from matplotlib.figure import Figure  # noqa: E402

from topomap_ros.core import mapio  # noqa: E402
from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.draw import (  # noqa: E402
    _draw_graph, _label_value, draw_map, picture_format, stored_layout)

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def _cycle(labels):
    G = nx.cycle_graph(len(labels))
    nx.set_node_attributes(G, dict(enumerate(labels)), 'label')
    return G


def test_draw_map_writes_a_png_in_a_new_folder(tmp_path):
    path = tmp_path / 'new' / 'sub' / 'map.png'
    assert draw_map(_cycle('ABCA'), path, current_place=2) == path
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_draw_map_with_fingerprints_ground_truth_and_a_current_place_not_in_the_map(tmp_path):
    # sonar radii and colour histograms as labels; a current place the map does not have
    # (a vertex merged away) is not ringed rather than an error
    hist = np.full(125, 1 / 125)
    G = _cycle([np.array([1.5]), np.array([2.5]), hist])
    path = tmp_path / 'map.png'
    draw_map(G, path, current_place=7, ground_truth=_cycle('ABCD'), title='t')
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_draw_map_writes_through_a_link_and_refuses_a_fifo(tmp_path):
    # was: the link was replaced by the picture, and so was the FIFO
    target = tmp_path / 'pictures' / 'map.png'
    target.parent.mkdir()
    target.write_bytes(b'old')
    link = tmp_path / 'map.png'
    link.symlink_to('pictures/map.png')
    draw_map(_cycle('AB'), link)
    assert link.is_symlink() and target.read_bytes()[:8] == PNG_MAGIC
    fifo = tmp_path / 'fifo.png'
    os.mkfifo(fifo)
    with pytest.raises(InputError, match='is a FIFO'):
        draw_map(_cycle('AB'), fifo)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def _drawn(G, current_place):
    """The texts and rings (centres) that _draw_graph puts on an Axes."""
    ax = Figure().add_subplot()
    pos = {v: (float(i), 0.0) for i, v in enumerate(G)}
    _draw_graph(ax, G, pos, current_place=current_place, title='t', summaries=True)
    rings = [tuple(c.get_offsets()[0]) for c in ax.collections if c.get_sizes()[0] == 900]
    return {t.get_text() for t in ax.texts}, rings, pos


def test_draw_map_draws_tuple_and_number_labels_as_discrete_labels(tmp_path):
    # was: ValueError from np.asarray(('door', 'red'), float); (0, 1) and 7 were drawn as
    # a 2-bin histogram and a 7 m sonar radius
    G = _cycle([('door', 'red'), (0, (1, 'x')), 7, 'A'])
    path = draw_map(G, tmp_path / 'map.png', current_place=0)
    assert path.read_bytes()[:8] == PNG_MAGIC
    texts, rings, pos = _drawn(G, 0)
    assert {'["door","red"]', '[0,[1,"x"]]', '7', 'A'} <= texts
    assert rings == [pos[0]]
    # coloured by their text, as strings are: stable, and 7 as '7'
    assert _label_value(('door', 'red')) == _label_value('["door","red"]')
    assert _label_value(7) == _label_value('7')


def test_the_current_place_of_a_map_with_tuple_ids_is_ringed_after_reading(tmp_path):
    # was: meta['current_place'] stayed the list [0, 1], which is no node: no ring drawn
    G = nx.grid_2d_graph(2, 2)
    nx.set_node_attributes(G, {v: f'L{v[0]}' for v in G}, 'label')
    path = mapio.write_map_json(tmp_path / 'm.json', G, n=1, assignment=[(0, 0), (0, 1)],
                                extra={'current_place': (0, 1)})
    H, meta = mapio.read_map_json(path)
    assert meta['current_place'] == (0, 1) and meta['current_place'] in H
    assert meta['assignment'][-1] == meta['current_place']
    _, rings, pos = _drawn(H, meta['current_place'])
    assert rings == [pos[(0, 1)]]


@pytest.mark.parametrize('G', [_cycle('A').subgraph([0]).copy(),
                               nx.relabel_nodes(nx.empty_graph(3), {0: 'a'})])
def test_a_lone_vertex_or_a_row_keeps_its_summary_on_the_picture(G, tmp_path, recwarn):
    # before: no y extent, so the y limits were a hair around the row; the summaries
    # (0.32 below) fell off the figure and tight_layout warned
    nx.set_node_attributes(G, {v: [1.11] for v in G}, 'label')
    ax = Figure().add_subplot()
    pos = {v: (float(i), 0.0) for i, v in enumerate(G)}
    _draw_graph(ax, G, pos, current_place=None, title='t', summaries=True)
    lo, hi = ax.get_ylim()
    summaries = [t for t in ax.texts if t.get_text() == '1.11 m']
    assert len(summaries) == len(G)
    assert all(lo < t.get_position()[1] < hi for t in summaries)
    draw_map(G, tmp_path / 'map.png', ground_truth=G)
    assert not [w for w in recwarn if 'ight layout' in str(w.message)]


def test_positions_for_some_vertices_place_the_others_around_them(tmp_path, monkeypatch):
    # before: KeyError 1 for a mapping that left vertices out
    import topomap_ros.draw as draw
    seen = {}
    real = draw._draw_graph

    def spy(ax, G, pos, **kwargs):
        seen.setdefault('pos', dict(pos))
        return real(ax, G, pos, **kwargs)
    monkeypatch.setattr(draw, '_draw_graph', spy)
    G = nx.path_graph(3)
    nx.set_node_attributes(G, {0: 'A', 1: 'B', 2: 'A'}, 'label')
    out = draw.draw_map(G, tmp_path / 'm.png', positions={0: (5.0, -2.0)})
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert seen['pos'][0] == (5.0, -2.0) and set(seen['pos']) == {0, 1, 2}


def _split_and_merge():
    """A truth path 0-1-2-3 and a map where place 0 is split (vertices 'a', 'x'), places
    2 and 3 merged (vertex 'c'), and a corridor 'a'-'c' the truth lacks."""
    T = nx.path_graph(4)
    G = nx.Graph([('a', 'b'), ('b', 'c'), ('x', 'b'), ('a', 'c')])
    nx.set_node_attributes(G, {v: [1.0 + i] for i, v in enumerate(G)}, 'label')
    return G, T, {'a': 0, 'b': 1, 'c': 2}


def _spy(monkeypatch):
    import topomap_ros.draw as draw
    calls = []
    real = draw._draw_graph

    def spy(ax, G, pos, **kwargs):
        calls.append((dict(pos), kwargs))
        return real(ax, G, pos, **kwargs)
    monkeypatch.setattr(draw, '_draw_graph', spy)
    return calls


def test_a_matching_colours_vertices_by_their_place_and_finds_the_differing_corridors():
    from topomap_ros.draw import _NO_PLACE, _NO_VERTEX, _compare
    G, T, match = _split_and_merge()
    c = _compare(G, T, match)
    assert all(c.vertex_colour[v] == c.place_colour[p] for v, p in match.items())
    assert len({c.place_colour[p] for p in (0, 1, 2)}) == 3
    assert c.vertex_colour['x'] == _NO_PLACE and c.place_colour[3] == _NO_VERTEX
    assert _NO_PLACE not in (c.place_colour[p] for p in (0, 1, 2))
    assert c.map_only == {frozenset('ac')}            # places 0 and 2 are not adjacent
    assert c.truth_only == set()                      # 2-3: place 3 has no vertex
    c = _compare(G, T, {'a': 0, 'b': 1, 'x': 2})      # x-b is 2-1; c is unmatched
    assert c.map_only == set() and c.truth_only == set()
    c = _compare(nx.Graph([('a', 'b')]), T, {'a': 0, 'b': 2})
    assert c.map_only == {frozenset('ab')} and c.truth_only == set()
    c = _compare(nx.Graph([('a', 'b'), ('b', 'c')]), T, {'a': 0, 'c': 1, 'b': 2})
    assert c.truth_only == {frozenset((0, 1))}       # vertices a and c are not adjacent


@pytest.mark.parametrize('matching, message', [
    ({'q': 0}, "'q' is no vertex of the map"), ({'a': 9}, '9 is no node of the ground truth'),
    ({'a': 0, 'b': 0}, 'two vertices are matched to the same place')])
def test_a_bad_matching_is_an_input_error(matching, message, tmp_path):
    G, T, _ = _split_and_merge()
    with pytest.raises(InputError, match=message):
        draw_map(G, tmp_path / 'm.png', ground_truth=T, matching=matching)
    with pytest.raises(InputError, match='needs the ground_truth'):
        draw_map(G, tmp_path / 'm.png', matching={'a': 0})
    assert not (tmp_path / 'm.png').exists()


def test_draw_map_puts_matched_vertices_where_their_places_are(tmp_path, monkeypatch):
    # before: the two panels were laid out apart, in unrelated colours
    G, T, match = _split_and_merge()
    calls = _spy(monkeypatch)
    draw_map(G, tmp_path / 'm.png', ground_truth=T, matching=match, current_place='x')
    (pos, kw), (tpos, tkw) = calls
    assert all(pos[v] == tpos[p] for v, p in match.items())
    assert all(np.isfinite(pos['x'])) and pos['x'] not in tpos.values()
    assert all(kw['colours'][v] == tkw['colours'][p] for v, p in match.items())
    assert kw['dashed'] == {frozenset('ac')} and tkw['dashed'] == set()
    # given positions still win over the matched ones
    calls.clear()
    draw_map(G, tmp_path / 'm.png', ground_truth=T, matching=match, positions={'a': (9, 9)})
    assert calls[0][0]['a'] == (9, 9) and calls[0][0]['b'] == calls[1][0][1]


def test_without_a_matching_the_panels_are_drawn_as_before(tmp_path, monkeypatch):
    from topomap_ros.core.layout import incremental_layout
    G, T, _ = _split_and_merge()
    calls = _spy(monkeypatch)
    draw_map(G, tmp_path / 'm.png', ground_truth=T, seed=3)
    (pos, kw), (tpos, tkw) = calls
    assert pos == incremental_layout(G, seed=3) and tpos == incremental_layout(T, seed=3)
    assert kw['colours'] is None and tkw['colours'] is None      # coloured by label
    assert not kw['dashed'] and not tkw['dashed']


def test_picture_summaries_show_two_histogram_peaks_and_a_fused_label_on_two_lines():
    from topomap_ros.draw import _summary
    hist = np.zeros(125)
    hist[[31, 62, 7]] = [0.5, 0.3, 0.2]
    assert _summary(hist) == 'peaks 31 62'
    assert _summary(np.concatenate([[1.234], hist])) == '1.23 m\npeaks 31 62'
    assert _summary([1.5]) == '1.50 m' and _summary(('door', 'red')) == '["door","red"]'


def test_summaries_of_crowded_vertices_do_not_overlap():
    # before: each summary sat 0.32 below its vertex and ran into its neighbours'
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from topomap_ros.draw import _place_summaries
    hist = np.eye(1, 126, 32)[0] + 2.0 * np.eye(1, 126, 1)[0]
    G = nx.cycle_graph(7)
    nx.set_node_attributes(G, {v: hist for v in G}, 'label')
    # the demo's scale (about 5 units across the panel), vertices half a unit apart
    pos = {0: (0.0, 0.0), 1: (0.5, 0.0), 2: (1.0, 0.1), 3: (0.0, 0.6), 4: (0.5, 0.7),
           5: (1.0, 0.6), 6: (4.0, 4.0)}
    fig = Figure(figsize=(6, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    placed = _draw_graph(ax, G, pos, current_place=None, title='t', summaries=True)
    fig.tight_layout()
    _place_summaries(fig, ax, placed, list(pos.values()))
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for _, t in placed]
    assert len(boxes) == 7
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    r = np.sqrt(420) / 2 * fig.dpi / 72                  # a vertex's radius in pixels
    for x, y in ax.transData.transform(list(pos.values())):
        # the box's point nearest to the vertex is off its disc
        assert all(np.hypot(np.clip(x, b.x0, b.x1) - x, np.clip(y, b.y0, b.y1) - y) > r
                   for b in boxes)


def test_a_ground_truth_with_positions_is_drawn_at_them_scaled(tmp_path, monkeypatch):
    # the Wean Hall graph knows its floor plan; a seeded layout ran the 1-2 corridor
    # behind place 5
    from topomap_ros.core import wean_hall
    T = wean_hall.wean_graph()
    layout = stored_layout(T)
    plan = wean_hall.POSITIONS
    unit = np.mean([np.hypot(*np.subtract(plan[u], plan[v])) for u, v in T.edges])
    assert set(layout) == set(T)
    assert all(np.allclose(layout[v], np.divide(plan[v], unit)) for v in T)
    calls = _spy(monkeypatch)
    draw_map(_cycle('ABCD'), tmp_path / 'm.png', ground_truth=T)
    assert calls[1][0] == layout


@pytest.mark.parametrize('change', ['one without', 'not a pair', 'nan', 'all at one spot'])
def test_positions_that_cannot_lay_out_a_ground_truth_are_not_used(change):
    T = nx.path_graph(3)
    nx.set_node_attributes(T, {0: (0.0, 0.0), 1: (2.0, 0.0), 2: (2.0, 2.0)}, 'pos')
    assert stored_layout(T) == {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (1.0, 1.0)}
    if change == 'one without':
        del T.nodes[2]['pos']
    elif change == 'not a pair':
        T.nodes[2]['pos'] = (1.0,)
    elif change == 'nan':
        T.nodes[2]['pos'] = (1.0, float('nan'))
    else:
        nx.set_node_attributes(T, (1.0, 1.0), 'pos')
    assert stored_layout(T) is None


@pytest.mark.parametrize('name, magic', [('m.svg', b'<?xml'), ('m.PDF', b'%PDF'),
                                         ('m.png', PNG_MAGIC), ('m', PNG_MAGIC)])
def test_the_picture_format_is_the_names_suffix(tmp_path, name, magic):
    # before: always PNG, whatever the name said
    draw_map(_cycle('ABCA'), tmp_path / name)
    assert (tmp_path / name).read_bytes().startswith(magic)


def test_a_suffix_of_no_picture_format_is_refused_before_drawing(tmp_path):
    assert picture_format('a/b.svg') == 'svg' and picture_format('map') == 'png'
    with pytest.raises(InputError, match=r'm\.jpg: a picture is written as .png, .svg, .pdf'):
        draw_map(_cycle('ABCA'), tmp_path / 'new' / 'm.jpg')
    assert not (tmp_path / 'new').exists()


def test_the_panel_titles_say_corridors_for_the_truth_and_1_edge(tmp_path):
    # was 'ground truth: 4 places, 4 edges' while the text output says corridors, and
    # 'map: 2 vertices, 1 edges'
    import re
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    path = tmp_path / 'm.svg'
    draw_map(G, path, ground_truth=_cycle('ABCD'))
    # matplotlib's SVG draws text as paths, each after a comment with the text
    texts = re.findall(r'<!-- (.*?) -->', path.read_text())
    assert 'map: 2 vertices, 1 edge' in texts, texts
    assert 'ground truth: 4 places, 4 corridors' in texts, texts
