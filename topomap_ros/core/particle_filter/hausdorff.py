"""The Hausdorff distance of the consistency term (Eqs. 11-12) from gram-distance tables.

:func:`hausdorff_rows` and :func:`hausdorff_of_adjacency` compute the distance between a
map's walks and the history's grams from ``Dg[v, j, k]``, the distance of vertex v's label
to position k of gram j, a block at a time (``_DISTANCE_BLOCK`` and ``_COVER_BLOCK``
bound the memory); :func:`_windows` reads such a table off the distances to a sequence's
observations. The filter's consistency term and the refinement's unseen-gram
term (:class:`~topomap_ros.core.particle_filter.refine._GramTerm`) use them.
"""

from __future__ import annotations

import math

import numpy as np

from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import walks_of_adjacency


#: Walk-to-gram distances held at once by :func:`hausdorff_rows` (memory bound, 32 MB).
_DISTANCE_BLOCK = 4_000_000


def hausdorff_rows(dg: np.ndarray, walks: np.ndarray, mask: np.ndarray | None = None
                   ) -> float:
    """Hausdorff distance (Eqs. 11-12) from per-vertex gram-position distances.

    Parameters
    ----------
    dg : ndarray (K, G, n)
        ``dg[v, j, k]`` = distance of vertex v's label to position k of gram j.
    walks : ndarray (W, n)
        The map's walks as vertex indices.
    mask : ndarray of bool (W,), optional
        Walks that take part in the map -> grams direction (default all).

    Returns
    -------
    float
        ``max(max_j min_w g, max_w min_j g)`` with ``g[w, j] = max_k dg[w_k, j, k]``;
        0 when there are no grams; inf when there are grams but no walks.
    """
    if dg.shape[1] == 0:
        return 0.0
    if len(walks) == 0:
        return math.inf
    nearest_walk = np.full(dg.shape[1], np.inf)   # per gram, over all walks
    farthest_walk = -np.inf                        # over (masked) walks
    step = max(1, _DISTANCE_BLOCK // dg.shape[1])
    for start in range(0, len(walks), step):
        g = _walk_gram_distances(dg, walks[start:start + step])
        np.minimum(nearest_walk, g.min(axis=0), out=nearest_walk)
        rows = g.min(axis=1)
        if mask is not None:
            rows = rows[mask[start:start + step]]
        if len(rows):
            farthest_walk = max(farthest_walk, float(rows.max()))
    h = float(nearest_walk.max())
    if mask is not None and not mask.any():
        return h
    return max(h, farthest_walk)


def _walk_gram_distances(dg: np.ndarray, walks: np.ndarray) -> np.ndarray:
    """(W, G) max-norm distances (Eq. 12) of every walk to every gram.

    ``dg[v, j, k]`` is the distance of vertex v's label to position k of gram j.
    """
    g = dg[walks[:, 0], :, 0]
    for k in range(1, walks.shape[1]):
        g = np.maximum(g, dg[walks[:, k], :, k])
    return g


#: Bytes of packed coverage bits held at once by :func:`hausdorff_of_adjacency`.
_COVER_BLOCK = 32_000_000

#: Walks times grams up to which :func:`hausdorff_of_adjacency` compares them all: below
#: it the bookkeeping costs more than it saves (Wean Hall map, n = 3 and 5).
_DIRECT_SIZE = 65_536


def hausdorff_of_adjacency(dg: np.ndarray, adj: np.ndarray, n: int,
                           visited: np.ndarray | None = None) -> float:
    """:func:`hausdorff_rows` of all walks of a map, without comparing every walk with
    every gram.

    Equal, to the last bit, to ``hausdorff_rows(dg, W, mask)`` with
    ``W = walks_of_adjacency(adj, n)`` and ``mask = visited[W].all(axis=1)``: both
    take maxima and minima of the same entries of ``dg``, with no arithmetic.

    * Grams -> map: the nearest walk of every gram is a bottleneck path through
      ``n`` layers of the map, found by dynamic programming over the edges
      (O(n E G) instead of O(n W G) for E edges, W walks and G grams).
    * Map -> grams: only a walk farther than ``tau`` from every gram can raise the
      result above ``tau`` (first the other direction's value, then the largest
      exact distance found). Whether a walk has a gram within ``tau`` is a bitwise
      AND of packed per-position bit rows; only the walks that have none are
      compared with every gram, those most likely farthest first, and ``tau``
      rises as they are.

    Parameters
    ----------
    dg : ndarray (K, G, n)
        ``dg[v, j, k]`` = distance of vertex v's label to position k of gram j
        (finite).
    adj : ndarray of bool (K, K)
        The map's adjacency; a walk may go from ``v`` to ``u`` where ``adj[v, u]``.
    n : int
        Vertices per walk (``dg.shape[2]``).
    visited : ndarray of bool (K,), optional
        Vertices whose walks take part in the map -> grams direction (default all).

    Returns
    -------
    float
        As :func:`hausdorff_rows`: 0 when there are no grams; inf when there are grams
        but no walks.

    Raises
    ------
    InputError
        If ``adj`` is not a square matrix, ``n`` not an integer >= 1, or ``dg`` not
        of shape (K, G, n) for the K vertices of ``adj``.
    TooManyWalks
        If the map has more than :data:`~topomap_ros.core.grams.MAX_WALKS` walks of
        ``n`` vertices, as :func:`walks_of_adjacency`.
    """
    walks = walks_of_adjacency(adj, n)
    adj, dg = np.asarray(adj, dtype=bool), np.asarray(dg, dtype=float)
    k = len(adj)
    if dg.ndim != 3 or dg.shape[0] != k or dg.shape[2] != n:
        raise InputError(f'dg must be (K={k}, G, n={n}) distances, got shape {dg.shape}')
    if visited is not None:
        visited = np.asarray(visited, dtype=bool)
        if visited.shape != (k,):
            raise InputError(f'visited must be {k} booleans, got shape {visited.shape}')
    gcount = dg.shape[1]
    if gcount == 0:
        return 0.0
    mask = None if visited is None else visited[walks].all(axis=1)
    if len(walks) * gcount <= _DIRECT_SIZE:       # small: fewer steps the direct way
        return hausdorff_rows(dg, walks, mask)
    tau = _nearest_walk_bound(dg, adj, n)
    if mask is not None:
        walks = walks[mask]
    if len(walks) == 0:
        return tau
    # farthest-looking walks first: no gram is nearer than the nearest per position
    low = dg.min(axis=1)                                          # (K, n)
    bound = low[walks, np.arange(n)].max(axis=1)
    walks = walks[np.argsort(-bound, kind='stable')]
    chunk, tested = 16, None
    step = max(1, _DISTANCE_BLOCK // gcount)
    while len(walks):
        if tau != tested:                        # a higher tau may cover more walks
            walks, tested = walks[~_covered(dg, walks, tau)], tau
            if not len(walks):
                break
        head, walks = walks[:chunk], walks[chunk:]
        for start in range(0, len(head), step):
            g = _walk_gram_distances(dg, head[start:start + step])
            tau = max(tau, float(g.min(axis=1).max()))
        chunk *= 2
    return tau


def _nearest_walk_bound(dg: np.ndarray, adj: np.ndarray, n: int) -> float:
    """``max_j min_w max_k dg[w_k, j, k]`` over all walks w of ``adj`` (inf if none).

    ``best[u]`` is, per gram, the least over walks ending at ``u`` of their largest
    position distance so far; one more step to ``u`` takes the least over ``u``'s
    predecessors, then the max with ``u``'s own distance.
    """
    k, gcount = dg.shape[0], dg.shape[1]
    # adj.T row u lists the predecessors of u: (target, predecessor) pairs by target
    target, pred = np.nonzero(adj.T)
    starts = np.flatnonzero(np.r_[True, target[1:] != target[:-1]]) if len(target) \
        else target
    targets = target[starts]
    step = max(1, _DISTANCE_BLOCK // max(len(pred), k, 1))
    h = -math.inf
    for c0 in range(0, gcount, step):
        best = dg[:, c0:c0 + step, 0]
        for pos in range(1, n):
            reach = np.full_like(best, np.inf)
            if len(pred):
                reach[targets] = np.minimum.reduceat(best[pred], starts, axis=0)
            best = np.maximum(reach, dg[:, c0:c0 + step, pos])
        h = max(h, float(best.min(axis=0).max()))
    return h


def _covered(dg: np.ndarray, walks: np.ndarray, tau: float) -> np.ndarray:
    """Which walks have a gram within ``tau`` at every position (bool per walk)."""
    k, gcount, n = dg.shape
    words = -(-gcount // 64)
    bits = np.zeros((n, k, words * 64), dtype=bool)
    bits[:, :, :gcount] = np.moveaxis(dg <= tau, 2, 0)
    packed = np.packbits(bits, axis=2).view(np.uint64)          # (n, K, words)
    out = np.empty(len(walks), dtype=bool)
    step = max(1, _COVER_BLOCK // (8 * words))
    for start in range(0, len(walks), step):
        rows = walks[start:start + step]
        acc = packed[0][rows[:, 0]]
        for pos in range(1, n):
            acc &= packed[pos][rows[:, pos]]
        out[start:start + step] = acc.any(axis=1)
    return out


def _windows(d: np.ndarray, n: int, count: int) -> np.ndarray:
    """``out[v, j, k] = d[v, j + k]`` for the first ``count`` windows of n columns.

    Distances of labels to a sequence's observations (k, L) read as distances to
    the positions of its grams (its windows), without a copy (a read-only view).
    """
    d = np.ascontiguousarray(d)
    if count > max(0, d.shape[1] - n + 1):       # as_strided does not check its bounds
        raise ValueError(f'{count} windows of {n} do not fit in {d.shape[1]} columns')
    s0, s1 = d.strides
    return np.lib.stride_tricks.as_strided(d, (len(d), count, n), (s0, s1, s1),
                                           writeable=False)
