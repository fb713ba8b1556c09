"""A PNG picture of a topological map (matplotlib, Agg; no display needed).

Vertices are drawn at a stable layout (:func:`topomap_ros.core.layout.incremental_layout`,
or given positions), coloured by their label (sonar radius in metres, or the dominant bin
of a colour histogram), with their id and a short label summary; the current place is
ringed. Optionally the ground-truth graph is drawn next to the map.

Example
-------
::

    from topomap_ros.core.mapio import read_map_json
    from topomap_ros.draw import draw_map
    G, meta = read_map_json('map.json')
    draw_map(G, 'map.png', current_place=meta.get('current_place'))
"""

from __future__ import annotations

import os
from collections.abc import Hashable, Mapping
from pathlib import Path

import networkx as nx
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from topomap_ros.core.layout import incremental_layout
from topomap_ros.core.mapio import replacing
from topomap_ros.nodes.markers import label_summary

__all__ = ['draw_map']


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


def _draw_graph(ax, G: nx.Graph, pos: Mapping[Hashable, tuple[float, float]], *,
                current_place: Hashable | None, title: str, summaries: bool) -> None:
    for u, v in G.edges:
        (x0, y0), (x1, y1) = pos[u], pos[v]
        ax.plot([x0, x1], [y0, y1], color='0.55', lw=1.5, zorder=1)
    nodes = list(G.nodes)
    if nodes:
        xy = np.array([pos[v] for v in nodes])
        values = [_label_value(G.nodes[v].get('label', '')) for v in nodes]
        ax.scatter(xy[:, 0], xy[:, 1], c=values, cmap='viridis', s=420, zorder=2,
                        edgecolors='k')
        if current_place is not None and current_place in G:
            cx, cy = pos[current_place]
            ax.scatter([cx], [cy], s=900, facecolors='none', edgecolors='tab:orange',
                       linewidths=3, zorder=3)
        for v, (x, y) in zip(nodes, xy):
            ax.text(x, y, str(v), ha='center', va='center', fontsize=8, color='w',
                    zorder=4, fontweight='bold')
            if summaries and 'label' in G.nodes[v]:
                ax.text(x, y - 0.32, label_summary(G.nodes[v]['label']), ha='center',
                        va='top', fontsize=7, zorder=4)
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


def draw_map(G: nx.Graph, path: str | os.PathLike, *,
             positions: Mapping[Hashable, tuple[float, float]] | None = None,
             current_place: Hashable | None = None, title: str | None = None,
             ground_truth: nx.Graph | None = None, seed: int = 0) -> Path:
    """Write a PNG picture of a map.

    Parameters
    ----------
    G : networkx.Graph
        The map (node attribute ``label``: a discrete label -- string, number or tuple --
        or a fingerprint).
    path : str or os.PathLike
        Output PNG; missing folders are created.
    positions : mapping node -> (x, y), optional
        Vertex positions (default: a seeded layout); vertices it leaves out are placed
        around the given ones (:func:`~topomap_ros.core.layout.incremental_layout`).
    current_place : node, optional
        Vertex to ring.
    title : str, optional
        Title of the map panel.
    ground_truth : networkx.Graph, optional
        Drawn in a second panel for comparison.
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
        (see :func:`~topomap_ros.core.mapio.replacing`), or a position is not two finite
        numbers.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    panels = 2 if ground_truth is not None else 1
    fig = Figure(figsize=(6 * panels, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    pos = incremental_layout(G, positions, seed=seed)    # keeps the given positions
    ax = fig.add_subplot(1, panels, 1)
    _draw_graph(ax, G, pos, current_place=current_place, summaries=True,
                title=title or f'map: {G.number_of_nodes()} vertices, '
                               f'{G.number_of_edges()} edges')
    if ground_truth is not None:
        ax2 = fig.add_subplot(1, panels, 2)
        gpos = incremental_layout(ground_truth, seed=seed)
        _draw_graph(ax2, ground_truth, gpos, current_place=None, summaries=False,
                    title=f'ground truth: {ground_truth.number_of_nodes()} places, '
                          f'{ground_truth.number_of_edges()} edges')
    fig.tight_layout()
    with replacing(out) as tmp:          # an earlier picture stays if this fails
        fig.savefig(tmp, format='png')
    return out
