"""Stable 2-D layouts of topological maps for display (markers, pictures).

A topological map has no coordinates. For display the vertices need positions, and a map
that grows one vertex at a time (the online particle filter) must not be redrawn from
scratch at every update: vertices that already have a position keep it *exactly*, and only
the new ones are placed — next to their already placed neighbours, then relaxed with a few
Fruchterman-Reingold steps in which the old vertices stay fixed.

The first layout of a graph (no previous positions) is a seeded
:func:`networkx.spring_layout`, scaled so the median edge is ``spacing`` long.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Hashable, Mapping
from numbers import Real
from typing import Any, cast

import networkx as nx
import numpy as np

from topomap_ros.core._args import graph, make_rng, whole
from topomap_ros.core.errors import InputError

__all__ = ['incremental_layout', 'Layout']

Position = tuple[float, float]
SeedLike = int | np.random.Generator | None

# elements of one block of the relaxation's (rows, N) arrays
_BLOCK_ELEMENTS = 1 << 18


def _scale_to_spacing(G: nx.Graph, pos: dict[Hashable, np.ndarray], spacing: float
                      ) -> dict[Hashable, np.ndarray]:
    """Scale positions about their centroid so the median edge length is ``spacing``."""
    if not pos:
        return pos
    lengths = [float(np.linalg.norm(pos[u] - pos[v])) for u, v in G.edges if u != v]
    lengths = [x for x in lengths if x > 0]
    if not lengths:
        return pos
    factor = spacing / float(np.median(lengths))
    centre = np.mean(np.array(list(pos.values())), axis=0)
    return {v: (p - centre) * factor for v, p in pos.items()}


def _fresh_layout(G: nx.Graph, spacing: float, rng: np.random.Generator
                  ) -> dict[Hashable, np.ndarray]:
    nodes = list(G.nodes)
    if len(nodes) == 1:
        return {nodes[0]: np.zeros(2)}
    if G.number_of_edges() == 0:
        # Nothing pulls the vertices together: a row.
        return {v: np.array([i * spacing, 0.0]) for i, v in enumerate(nodes)}
    raw = nx.spring_layout(G, seed=int(rng.integers(2**31 - 1)))
    pos = {v: np.asarray(p, dtype=float) for v, p in raw.items()}
    return _scale_to_spacing(G, pos, spacing)


def _relax(P: np.ndarray, neighbours: list[np.ndarray], movable: np.ndarray,
           spacing: float, iterations: int) -> np.ndarray:
    """Fruchterman-Reingold steps moving only the rows ``movable`` (indices) of ``P``.

    ``neighbours[r]`` holds the indices of the vertices adjacent to ``movable[r]``. Forces
    are computed for the movable rows only (the fixed ones never move), in blocks of rows
    so that memory stays O(block * N); each row's sums are those of the full N x N
    computation, so the result does not depend on the blocks.
    """
    if movable.size == 0 or iterations <= 0:
        return P
    P = P.copy()
    k = spacing
    t0 = 0.5 * spacing
    n = P.shape[0]
    block = max(1, _BLOCK_ELEMENTS // n)
    chunks = []
    for lo in range(0, movable.size, block):
        rows = movable[lo:lo + block]
        nb = neighbours[lo:lo + block]
        r = np.repeat(np.arange(rows.size), [len(x) for x in nb])
        chunks.append((lo, rows, r, np.concatenate(nb).astype(np.intp, copy=False)))
    disp = np.empty((movable.size, 2))
    for it in range(iterations):
        for lo, rows, r, c in chunks:
            delta = P[rows, None, :] - P[None, :, :]                # (b, N, 2)
            dist = np.sqrt((delta ** 2).sum(axis=-1))
            dist[np.arange(rows.size), rows] = k   # delta is 0 there: no self force
            dist = np.maximum(dist, 1e-3 * k)
            A = np.zeros((rows.size, n))
            A[r, c] = 1.0
            rep = (k * k / dist ** 2)[:, :, None] * delta           # along unit * k^2/d
            att = (A * dist / k)[:, :, None] * delta               # along unit * d^2/k
            disp[lo:lo + rows.size] = rep.sum(axis=1) - att.sum(axis=1)
        norm = np.sqrt((disp ** 2).sum(axis=-1))
        t = t0 * (1.0 - it / iterations)
        step = np.where(norm > 0, np.minimum(norm, t) / np.maximum(norm, 1e-12), 0.0)
        P[movable] += disp * step[:, None]
    return P


def _check_layout(spacing: Any, iterations: Any) -> tuple[float, int]:
    """(spacing, iterations) checked: a positive finite number, an integer >= 0."""
    if isinstance(spacing, bool) or not isinstance(spacing, Real) \
            or not (float(spacing) > 0 and math.isfinite(spacing)):
        raise InputError(f'spacing must be positive and finite, got {spacing!r}')
    return float(spacing), whole('iterations', iterations, lo=0)


def _position(node: Hashable, xy: Any) -> np.ndarray:
    """An earlier position as a float (2,) array; InputError unless two finite numbers."""
    try:
        p = np.asarray(xy, dtype=float)
    except (TypeError, ValueError):
        p = np.empty(0)
    if p.shape != (2,) or not np.isfinite(p).all():    # NaN would spread to new vertices
        raise InputError(f'position of {node!r} must be two finite numbers, got {xy!r}')
    return p


def _adjacent(G: nx.Graph, v: Hashable) -> Any:
    """Every vertex joined to ``v`` by an edge, either way round in a directed graph."""
    if G.is_directed():
        D = cast(nx.DiGraph, G)
        return itertools.chain(D.succ[v], D.pred[v])
    return G.adj[v]


def _place(G: nx.Graph, index: dict[Hashable, int], known: dict[Hashable, np.ndarray],
           new: list[Hashable], spacing: float, rng: np.random.Generator
           ) -> dict[Hashable, np.ndarray]:
    """First positions of the ``new`` vertices, one by one, those with the most placed
    neighbours first (ties: the lower ``index``, the vertex's place in ``G.nodes``).

    A heap of (-placed neighbours, node order) with stale entries skipped, a running sum
    for the centre of the placed vertices and a buffer of their positions keep this
    O((N + E) log N), apart from one O(N) pass for each vertex placed without a placed
    neighbour (a new component). The centre is the running sum over the placed vertices
    in placing order divided by their number, which is what numpy's mean over the rows
    computes, so positions are those of placing them by a full scan each time.
    """
    pos = dict(known)
    placed = np.empty((len(index), 2))
    total = np.zeros(2)
    for i, p in enumerate(pos.values()):
        placed[i] = p
        total = total + p
    count = {u: sum(1 for w in G[u] if w in pos and w != u) for u in new}
    heap = [(-count[u], index[u], u) for u in new]
    heapq.heapify(heap)
    # counts rise as vertices are placed: the vertices whose G[u] holds the placed one
    referrers = cast(nx.DiGraph, G).pred if G.is_directed() else G.adj
    while heap:
        negc, _, v = heapq.heappop(heap)
        if v in pos or -negc != count[v]:
            continue                                          # stale entry
        placed_nb = [pos[w] for w in G[v] if w in pos and w != v]
        n = len(pos)
        centre = total / n
        if placed_nb:
            anchor = np.mean(placed_nb, axis=0)
            away = anchor - centre
            norm = float(np.linalg.norm(away))
            angle = math.atan2(away[1], away[0]) if norm > 1e-9 else rng.uniform(0, 2 * math.pi)
            angle += rng.normal(0.0, 0.6)
            p = anchor + spacing * np.array([math.cos(angle), math.sin(angle)])
        else:
            radius = float(np.max(np.linalg.norm(placed[:n] - centre, axis=1))) + spacing
            angle = rng.uniform(0, 2 * math.pi)
            p = centre + radius * np.array([math.cos(angle), math.sin(angle)])
        pos[v] = p
        placed[n] = p
        total = total + p
        for u in referrers[v]:
            if u != v and u not in pos:
                count[u] += 1
                heapq.heappush(heap, (-count[u], index[u], u))
    return pos


def incremental_layout(G: nx.Graph, previous: Mapping[Hashable, Position] | None = None, *,
                       spacing: float = 1.0, iterations: int = 50,
                       seed: SeedLike = None) -> dict[Hashable, Position]:
    """Positions for the vertices of ``G`` that keep the ``previous`` ones where they were.

    Parameters
    ----------
    G : networkx.Graph
        The map (any node ids; labels are ignored).
    previous : mapping node -> (x, y), optional
        Positions of an earlier layout. Every vertex of ``G`` found here keeps its position
        exactly; entries of vertices no longer in ``G`` are ignored.
    spacing : float
        Desired distance between adjacent vertices (the unit of the layout, e.g. metres in
        RViz).
    iterations : int
        Relaxation steps for the new vertices.
    seed : int, numpy.random.Generator or None
        Randomness of the first layout and of the placement of new vertices.

    Returns
    -------
    dict
        node -> (x, y) floats, for every vertex of ``G``.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph, ``spacing`` is not a positive finite number,
        ``iterations`` not an integer >= 0, or a ``previous`` position not two finite
        numbers.

    Notes
    -----
    With M new vertices among N, placing them costs O((N + E) log N) (plus O(N) for each
    one that starts a component of its own) and each relaxation step O(M N): a map update
    that adds a vertex or two stays cheap on large maps. ``bench/bench_layout.py`` times it.

    Examples
    --------
    >>> G = nx.path_graph(3)
    >>> pos = incremental_layout(G, seed=0)
    >>> G.add_edge(2, 3)
    >>> pos2 = incremental_layout(G, pos, seed=0)
    >>> all(pos2[v] == pos[v] for v in range(3))
    True
    """
    spacing, iterations = _check_layout(spacing, iterations)
    rng = make_rng(seed)
    previous = previous or {}
    nodes = list(graph('G', G).nodes)
    if not nodes:
        return {}
    known = {v: _position(v, previous[v]) for v in nodes if v in previous}
    new = [v for v in nodes if v not in known]
    if not new:
        return {v: (float(known[v][0]), float(known[v][1])) for v in nodes}
    if not known:
        pos = _fresh_layout(G, spacing, rng)
        return {v: (float(pos[v][0]), float(pos[v][1])) for v in nodes}

    index = {v: i for i, v in enumerate(nodes)}
    pos = _place(G, index, known, new, spacing, rng)
    P = np.array([pos[v] for v in nodes], dtype=float)
    movable = np.array([index[v] for v in new], dtype=np.intp)
    neighbours = [np.array(sorted({index[w] for w in _adjacent(G, v) if w != v}),
                           dtype=np.intp) for v in new]
    P = _relax(P, neighbours, movable, spacing, iterations)
    out = {v: (float(P[i, 0]), float(P[i, 1])) for v, i in index.items()}
    for v, p in known.items():           # exactly, not merely approximately
        out[v] = (float(p[0]), float(p[1]))
    return out


class Layout:
    """A layout that remembers its positions between updates of a growing map.

    Parameters
    ----------
    spacing : float
        Distance between adjacent vertices.
    iterations : int
        Relaxation steps for new vertices.
    seed : int, numpy.random.Generator or None
        Randomness of all layouts made by this object (one generator, shared by the
        updates).

    Attributes
    ----------
    positions : dict
        node -> (x, y) of every vertex seen so far.

    Examples
    --------
    >>> lay = Layout(seed=1)
    >>> p1 = lay.update(nx.path_graph(2))
    >>> p2 = lay.update(nx.path_graph(3))
    >>> p2[0] == p1[0] and p2[1] == p1[1]
    True
    """

    def __init__(self, spacing: float = 1.0, iterations: int = 50, seed: SeedLike = None
                 ) -> None:
        self.spacing, self.iterations = _check_layout(spacing, iterations)
        self._rng = make_rng(seed)
        self.positions: dict[Hashable, Position] = {}

    def update(self, G: nx.Graph) -> dict[Hashable, Position]:
        """Positions of ``G``'s vertices; previously seen vertices keep theirs.

        Positions of vertices that left the map are remembered, so a vertex that comes
        back (e.g. when another particle becomes the best) reappears where it was.

        Parameters
        ----------
        G : networkx.Graph
            The current map.

        Returns
        -------
        dict
            As :func:`incremental_layout`.

        Raises
        ------
        InputError
            As :func:`incremental_layout` (a bad ``spacing``).
        """
        pos = incremental_layout(G, self.positions, spacing=self.spacing,
                                 iterations=self.iterations, seed=self._rng)
        self.positions.update(pos)
        return pos

    def reset(self) -> None:
        """Forget every position (the next update lays out from scratch)."""
        self.positions = {}
