"""A PNG picture of a topological map (matplotlib, Agg; no display needed).

Vertices are drawn at a stable layout (:func:`topomap_ros.core.layout.incremental_layout`,
or given positions), coloured by their label (sonar radius in metres, or the dominant bin
of a colour histogram), with their id and a short label summary (placed clear of the
other summaries and vertices); the current place is ringed. Optionally the ground-truth
graph is drawn next to the map; given a matching of map vertices to places as well
(:func:`topomap_ros.core.pf_oracle.vertex_matching`), each matched vertex is drawn where
the truth's panel has its place and in its place's colour, unmatched vertices (the second
half of a split place) and places (the lost half of a merged pair) are grey / white, and
corridors that one graph has and the other lacks between matched places are dashed red.

Example
-------
::

    from topomap_ros.core.mapio import read_map_json
    from topomap_ros.draw import draw_map
    G, meta = read_map_json('map.json')
    draw_map(G, 'map.png', current_place=meta.get('current_place'))

and against a ground truth ``T`` visited as ``truth`` (the map's ``meta['assignment']``
gives the vertex of every step)::

    from topomap_ros.core.pf_oracle import vertex_matching
    draw_map(G, 'map.png', ground_truth=T,
             matching=vertex_matching(truth, meta['assignment']))
"""

from __future__ import annotations

import os
from collections.abc import Hashable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import networkx as nx
import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from topomap_ros._cli_util import floor_size, map_size
from topomap_ros.core.errors import InputError
from topomap_ros.core.layout import incremental_layout
from topomap_ros.core.mapio import replacing
from topomap_ros.nodes.markers import label_summary

__all__ = ['draw_map', 'stored_layout', 'picture_format', 'PICTURE_FORMATS']

#: What a picture can be written as, by the name's suffix (none: PNG).
PICTURE_FORMATS = ('png', 'svg', 'pdf')

# marker area (points^2) of a vertex, and its radius in points
_VERTEX_SIZE = 420
_VERTEX_RADIUS = float(np.sqrt(_VERTEX_SIZE)) / 2
_SUMMARY_FONT = 6.5
_EDGE = '0.55'
_DIFF = 'tab:red'            # a corridor one graph has and the other lacks
_NO_PLACE = '0.8'            # a map vertex matched to no place
_NO_VERTEX = 'white'         # a place matched to no vertex
_RING_SIZE = 900             # marker area of the current place's ring
# the places' colours: tab10 then its light tab20 halves, without the greys (which
# stand for "no match")
_PLACE_COLOURS = ([colormaps['tab10'](i) for i in range(10) if i != 7]
                  + [colormaps['tab20'](2 * i + 1) for i in range(10) if i != 7])


def _label_value(label: object) -> float:
    """The colour value of a label: a fingerprint's radius or peak, a discrete label's text."""
    if not isinstance(label, (list, np.ndarray)):
        # discrete (a string, number or tuple): by its text, stable across runs (no hash())
        return float(sum(map(ord, label_summary(label))) % 97)
    arr = np.asarray(label, dtype=float).reshape(-1)
    if arr.size == 0:
        return 0.0
    if arr.size in (1, 126):
        return float(arr[0])
    return float(np.argmax(arr))


def _summary(label: object) -> str:
    """The picture's label summary: :func:`~topomap_ros.nodes.markers.label_summary`, but
    a histogram shows its two largest bins (the largest alone is the same for nearly every
    place, a grey wall) and a fused fingerprint its radius and bins on two lines."""
    if not isinstance(label, (list, np.ndarray)):
        return label_summary(label)
    arr = np.asarray(label, dtype=float).reshape(-1)
    if arr.size <= 1:
        return label_summary(label)
    radius = arr.size == 126                      # sonar_radius + rgb_hist_5x5x5
    hist = arr[1:] if radius else arr
    top = np.argsort(-hist, kind='stable')[:2]
    bins = f'peaks {" ".join(str(int(i)) for i in top)}'
    return f'{arr[0]:.2f} m\n{bins}' if radius else bins


@dataclass
class _Comparison:
    """How a map and its ground truth correspond under a matching (see :func:`_compare`)."""

    vertex_colour: dict = field(default_factory=dict)
    place_colour: dict = field(default_factory=dict)
    map_only: set = field(default_factory=set)       # map edges the truth lacks
    truth_only: set = field(default_factory=set)     # truth edges the map lacks


def _check_matching(G: nx.Graph, truth: nx.Graph, matching: Mapping) -> dict:
    """``matching`` as a dict, checked: map vertices to distinct ground-truth nodes."""
    match = dict(matching)
    if bad := [v for v in match if v not in G]:
        raise InputError(f'matching: {bad[0]!r} is no vertex of the map')
    if bad := [p for p in match.values() if p not in truth]:
        raise InputError(f'matching: {bad[0]!r} is no node of the ground truth')
    if len(set(match.values())) != len(match):
        raise InputError('matching: two vertices are matched to the same place')
    return match


def _compare(G: nx.Graph, truth: nx.Graph, matching: Mapping) -> _Comparison:
    """Colours and differing edges of a map and its truth under a matching.

    Each place gets a colour of a qualitative colormap (tab10's and then tab20's light
    colours, without grey; they repeat beyond 18), in the truth's node order, or white
    when no vertex is matched to it; a matched vertex gets its place's colour, an
    unmatched vertex grey. An edge between two matched vertices whose places are not
    adjacent is in ``map_only``; an edge between two places whose vertices are not
    adjacent in ``truth_only`` (edges as frozensets of their two ends).
    """
    match = _check_matching(G, truth, matching)
    matched_places = set(match.values())
    place_colour = {p: _PLACE_COLOURS[i % len(_PLACE_COLOURS)] if p in matched_places
                    else _NO_VERTEX
                    for i, p in enumerate(truth.nodes)}
    vertex_colour = {v: place_colour[match[v]] if v in match else _NO_PLACE for v in G}
    vertex_of = {p: v for v, p in match.items()}
    map_only = {frozenset((u, v)) for u, v in G.edges
                if u != v and u in match and v in match and not truth.has_edge(match[u], match[v])}
    truth_only = {frozenset((p, q)) for p, q in truth.edges
                  if p != q and p in vertex_of and q in vertex_of
                  and not G.has_edge(vertex_of[p], vertex_of[q])}
    return _Comparison(vertex_colour, place_colour, map_only, truth_only)


def _matched_positions(G: nx.Graph, matching: Mapping,
                       truth_pos: Mapping[Hashable, tuple[float, float]],
                       positions: Mapping[Hashable, tuple[float, float]] | None
                       ) -> dict[Hashable, tuple[float, float]]:
    """Given map positions: each matched vertex at its place's, then ``positions`` (which
    win); the vertices left out are for the layout to place around them."""
    pos = {v: tuple(truth_pos[p]) for v, p in matching.items() if v in G and p in truth_pos}
    pos.update(positions or {})
    return pos


def _text_colour(colour) -> str:
    """Black on a light face, white on a dark one."""
    r, g, b = to_rgb(colour)
    return 'k' if 0.299 * r + 0.587 * g + 0.114 * b > 0.6 else 'w'


def _draw_graph(ax, G: nx.Graph, pos: Mapping[Hashable, tuple[float, float]], *,
                current_place: Hashable | None, title: str, summaries: bool,
                colours: Mapping | None = None, dashed: set = frozenset()) -> list:
    """Draw ``G`` at ``pos`` on ``ax``; the summary texts drawn, with their vertex's position.

    ``colours`` (node -> colour) replaces the label colouring; edges in ``dashed``
    (frozensets) are drawn dashed red.
    """
    for u, v in G.edges:
        (x0, y0), (x1, y1) = pos[u], pos[v]
        if frozenset((u, v)) in dashed:
            ax.plot([x0, x1], [y0, y1], color=_DIFF, lw=1.8, ls='--', zorder=1)
        else:
            ax.plot([x0, x1], [y0, y1], color=_EDGE, lw=1.5, zorder=1)
    nodes = list(G.nodes)
    placed = []
    if nodes:
        xy = np.array([pos[v] for v in nodes])
        if colours is None:
            values = [_label_value(G.nodes[v].get('label', '')) for v in nodes]
            ax.scatter(xy[:, 0], xy[:, 1], c=values, cmap='viridis', s=_VERTEX_SIZE,
                       zorder=2, edgecolors='k')
            ink = ['w'] * len(nodes)
        else:
            faces = [colours[v] for v in nodes]
            ax.scatter(xy[:, 0], xy[:, 1], c=faces, s=_VERTEX_SIZE, zorder=2, edgecolors='k')
            ink = [_text_colour(c) for c in faces]
        if current_place is not None and current_place in G:
            cx, cy = pos[current_place]
            ax.scatter([cx], [cy], s=_RING_SIZE, facecolors='none', edgecolors='tab:orange',
                       linewidths=3, zorder=3)
        for v, (x, y), c in zip(nodes, xy, ink):
            ax.text(x, y, str(v), ha='center', va='center', fontsize=8, color=c,
                    zorder=4, fontweight='bold')
            if summaries and 'label' in G.nodes[v]:
                t = ax.text(x, y - 0.32, _summary(G.nodes[v]['label']), ha='center',
                            va='top', fontsize=_SUMMARY_FONT, zorder=4, linespacing=1.0)
                placed.append(((float(x), float(y)), t))
    ax.set_title(title)
    ax.set_aspect('equal')
    if nodes:
        # at least 0.6 around the vertices: a lone vertex or a row of them spans nothing
        # in y, and margins alone left its summary (0.32 below) off the picture
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        pad = np.maximum(0.15 * (hi - lo), 0.6)
        ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
        ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    else:
        ax.margins(0.15)
    ax.axis('off')
    return placed


def _overlap(a, b) -> float:
    """Area shared by two display boxes (x0, y0, x1, y1)."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0.0


# where a summary may go around its vertex: (dx, dy) in vertex radii, alignment
_SPOTS = [((0, -1), 'center', 'top'), ((0, 1), 'center', 'bottom'),
          ((1, 0), 'left', 'center'), ((-1, 0), 'right', 'center'),
          ((0.8, -0.8), 'left', 'top'), ((-0.8, -0.8), 'right', 'top'),
          ((0.8, 0.8), 'left', 'bottom'), ((-0.8, 0.8), 'right', 'bottom')]


def _place_summaries(fig, ax, placed: list, vertices: list, ring=None) -> None:
    """Move each summary to the first spot around its vertex where it covers no other
    summary placed so far, no vertex (nor the ring at ``ring``) and nothing outside the
    figure (else to the spot covering least). Run after the layout of the figure is final."""
    renderer = fig.canvas.get_renderer()
    ax.apply_aspect()            # the 'equal' box, else done only when drawing
    r = (_VERTEX_RADIUS + 1.5) * fig.dpi / 72
    to_data = ax.transData.inverted()
    centres = ax.transData.transform(np.reshape(vertices, (-1, 2)))
    discs = [(x - r, y - r, x + r, y + r) for x, y in centres]
    ring_box = ()
    if ring is not None:
        x, y = ax.transData.transform(ring)
        q = (np.sqrt(_RING_SIZE) / 2 + 2) * fig.dpi / 72
        ring_box = ((x - q, y - q, x + q, y + q),)
    W, H = fig.bbox.width, fig.bbox.height
    taken = []
    for (x, y), text in placed:
        cx, cy = ax.transData.transform((x, y))
        # the other vertices' squares (a diagonal spot clips its own square's corner,
        # not the round vertex)
        others = [d for d, (ox, oy) in zip(discs, centres) if (ox, oy) != (cx, cy)]
        best = None
        for (dx, dy), ha, va in _SPOTS:
            text.set_position(to_data.transform((cx + dx * r, cy + dy * r)))
            text.set_ha(ha)
            text.set_va(va)
            e = text.get_window_extent(renderer)
            box = (e.x0, e.y0, e.x1, e.y1)
            area = (e.width * e.height) or 1.0
            cost = sum(_overlap(box, o) for o in (*taken, *others, *ring_box))
            cost += max(area - _overlap(box, (0, 0, W, H)), 0.0)
            if best is None or cost < best[0]:
                best = (cost, (dx, dy), ha, va, box)
            if cost < 0.5:           # under half a pixel: round-off of the areas
                break
        _, (dx, dy), ha, va, box = best
        text.set_position(to_data.transform((cx + dx * r, cy + dy * r)))
        text.set_ha(ha)
        text.set_va(va)
        taken.append(box)


def _legend(ax, line: str, marker: str, face) -> None:
    """The comparison's legend under a panel."""
    handles = [Line2D([], [], color=_DIFF, ls='--', lw=1.8, label=line),
               Line2D([], [], ls='', marker='o', markersize=9, markerfacecolor=face,
                      markeredgecolor='k', label=marker)]
    ax.legend(handles=handles, loc='upper center', bbox_to_anchor=(0.5, 0.0), ncol=2,
              fontsize=7.5, frameon=False, handlelength=2.5)


def stored_layout(G: nx.Graph) -> dict[Hashable, tuple[float, float]] | None:
    """The nodes' own ``pos`` attributes, scaled to a mean edge length of 1, or None.

    A ground truth often knows where its places are (the Wean Hall graph's ``pos`` is
    the floor plan): drawn there, it reads like the building, where a seeded layout may
    run a corridor behind a place. None unless every node has a ``pos`` of two finite
    numbers and the graph has an edge of non-zero length.
    """
    pos = {}
    for v, p in G.nodes(data='pos'):
        try:
            x, y = (float(c) for c in p)
        except (TypeError, ValueError):
            return None
        if not (np.isfinite(x) and np.isfinite(y)):
            return None
        pos[v] = (x, y)
    lengths = [float(np.hypot(pos[u][0] - pos[v][0], pos[u][1] - pos[v][1]))
               for u, v in G.edges if u != v]
    unit = float(np.mean(lengths)) if lengths else 0.0
    if not pos or unit <= 0:
        return None
    return {v: (x / unit, y / unit) for v, (x, y) in pos.items()}


def picture_format(path: str | os.PathLike) -> str:
    """The format a picture named ``path`` is written in: its suffix, PNG if it has none.

    Raises
    ------
    InputError
        For a suffix other than those of :data:`PICTURE_FORMATS` (a ``.jpg`` would
        otherwise hold a PNG).
    """
    suffix = Path(path).suffix.lower().lstrip('.')
    if not suffix:
        return 'png'
    if suffix not in PICTURE_FORMATS:
        raise InputError(f'{path}: a picture is written as '
                         f'{", ".join("." + f for f in PICTURE_FORMATS)} (or without a suffix, '
                         f'as PNG), not .{suffix}')
    return suffix


def draw_map(G: nx.Graph, path: str | os.PathLike, *,
             positions: Mapping[Hashable, tuple[float, float]] | None = None,
             current_place: Hashable | None = None, title: str | None = None,
             ground_truth: nx.Graph | None = None,
             matching: Mapping[Hashable, Hashable] | None = None, seed: int = 0) -> Path:
    """Write a PNG picture of a map.

    Parameters
    ----------
    G : networkx.Graph
        The map (node attribute ``label``: a discrete label -- string, number or tuple --
        or a fingerprint).
    path : str or os.PathLike
        Output picture, in the format of its suffix (:func:`picture_format`: PNG, SVG or
        PDF); missing folders are created.
    positions : mapping node -> (x, y), optional
        Vertex positions (default: a seeded layout, or with a ``matching`` the positions
        of the matched places); vertices it leaves out are placed around the given ones
        (:func:`~topomap_ros.core.layout.incremental_layout`).
    current_place : node, optional
        Vertex to ring.
    title : str, optional
        Title of the map panel.
    ground_truth : networkx.Graph, optional
        Drawn in a second panel for comparison, at its nodes' ``pos`` when every node
        has one (:func:`stored_layout`; the Wean Hall graph's floor plan), else at a
        seeded layout.
    matching : mapping map vertex -> ground-truth node, optional
        Which place each map vertex stands for, one-to-one (e.g.
        :func:`~topomap_ros.core.pf_oracle.vertex_matching`); needs ``ground_truth``.
        Each matched vertex is drawn at its place's position and both in the place's
        colour; unmatched vertices are grey, places without a vertex white, and edges
        between matched places that only one of the graphs has are dashed red. Without
        it the vertices are coloured by their labels and the panels laid out apart.
    seed : int
        Seed of the layout(s).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        If ``path`` (or a link's target) is not a regular file, e.g. a FIFO or a device
        (see :func:`~topomap_ros.core.mapio.replacing`), has a suffix of no picture
        format (:func:`picture_format`), a position is not two finite
        numbers, or ``matching`` names a vertex not in ``G``, a node not in
        ``ground_truth``, one node twice, or comes without ``ground_truth``.
    """
    fmt = picture_format(path)
    if matching is not None:
        if ground_truth is None:
            raise InputError('a matching needs the ground_truth it matches to')
        comparison = _compare(G, ground_truth, matching)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    panels = 2 if ground_truth is not None else 1
    fig = Figure(figsize=(6 * panels, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    if ground_truth is not None:
        gpos = incremental_layout(ground_truth, stored_layout(ground_truth), seed=seed)
    if matching is not None:
        positions = _matched_positions(G, matching, gpos, positions)
    pos = incremental_layout(G, positions, seed=seed)    # keeps the given positions
    ax = fig.add_subplot(1, panels, 1)
    drawn = [(ax, G, pos, _draw_graph(
        ax, G, pos, current_place=current_place, summaries=True,
        colours=comparison.vertex_colour if matching is not None else None,
        dashed=comparison.map_only if matching is not None else frozenset(),
        title=title or f'map: {map_size(G.number_of_nodes(), G.number_of_edges())}'))]
    if ground_truth is not None:
        ax2 = fig.add_subplot(1, panels, 2)
        drawn.append((ax2, ground_truth, gpos, _draw_graph(
            ax2, ground_truth, gpos, current_place=None, summaries=False,
            colours=comparison.place_colour if matching is not None else None,
            dashed=comparison.truth_only if matching is not None else frozenset(),
            # as the text output says it (topomap evaluate, the demo's report)
            title='ground truth: ' + floor_size(ground_truth.number_of_nodes(),
                                                ground_truth.number_of_edges()))))
    if matching is not None:
        _legend(ax, 'corridor the truth lacks', 'no place matched', _NO_PLACE)
        _legend(ax2, 'corridor the map lacks', 'no vertex matched', _NO_VERTEX)
        # one frame for both: a place and its vertex at the same spot of their panels
        lo = np.minimum([ax.get_xlim()[0], ax.get_ylim()[0]],
                        [ax2.get_xlim()[0], ax2.get_ylim()[0]])
        hi = np.maximum([ax.get_xlim()[1], ax.get_ylim()[1]],
                        [ax2.get_xlim()[1], ax2.get_ylim()[1]])
        for a in (ax, ax2):
            a.set_xlim(lo[0], hi[0])
            a.set_ylim(lo[1], hi[1])
    fig.tight_layout()
    ring = pos[current_place] if current_place is not None and current_place in G else None
    for i, (a, graph, p, placed) in enumerate(drawn):
        _place_summaries(fig, a, placed, [p[v] for v in graph], ring if i == 0 else None)
    with replacing(out) as tmp:          # an earlier picture stays if this fails
        fig.savefig(tmp, format=fmt)
    return out
