"""n-consistency of maps and gram sets (paper sections 3.2 and 5.1.2).

A map ``G`` and a history ``H`` are *n-consistent* iff
``Grams(G, n) == Grams(H, n)`` (Definition 5).  Besides the equality test
this module offers the one-sided test ``Grams(G, n) <= gamma`` that the
stochastic local search keeps as an invariant, an incremental form that only
looks at the walks a new edge or vertex creates, and the Hausdorff distance
between numeric gram sets (Eq. 11 with the maximum norm of Eq. 12) used for
noisy fingerprints.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Iterator
from itertools import chain
from typing import Any, cast

import networkx as nx
import numpy as np

from topomap_ros.core._args import float_array, no_nan_labels, whole
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_n, check_undirected, gram_array, gram_length

__all__ = [
    'is_consistent',
    'grams_within',
    'new_walk_grams',
    'walk_label_sequences',
    'hausdorff_distance',
    'gram_distance_matrix',
]


def _gamma_codes(G: nx.Graph, gamma: Iterable[tuple], n: int, label: str
                 ) -> tuple[np.ndarray, set[tuple], list]:
    """Check gamma, return (graph gram rows, gamma as set, graph labels)."""
    n = check_n(n)
    if isinstance(gamma, (str, bytes)):        # its characters would be grams of length 1
        raise InputError('gamma must be a set of grams (tuples of labels), not a string')
    try:
        gamma = {tuple(g) for g in gamma}      # lists of labels too, as GramIndex takes
    except TypeError:
        raise InputError('gamma must be an iterable of grams (sequences of hashable '
                         'labels)') from None
    if gram_length(gamma) != n:
        raise InputError(f'the grams have length {gram_length(gamma)}, expected n={n}')
    no_nan_labels('gamma', set(chain.from_iterable(gamma)))
    rows, labels = gram_array(G, n, label)
    return rows, gamma, labels


def _rows_to_tuples(rows: np.ndarray, labels: list) -> set[tuple]:
    lab = np.empty(len(labels), dtype=object)
    lab[:] = labels
    return set(zip(*[lab[rows[:, j]].tolist() for j in range(rows.shape[1])]))


def is_consistent(G: nx.Graph, gamma: Iterable[tuple], n: int,
                  label: str = 'label') -> bool:
    """Definition 5: whether ``Grams(G, n) == gamma``.

    Parameters
    ----------
    G : networkx.Graph
        Labelled map graph.
    gamma : iterable of tuple
        Non-empty gram set, e.g. ``Grams(H, n)`` of a history.
    n : int
        Gram length (odd, ``>= 1``); every gram must have this length.
    label : str
        Node attribute holding the label.

    Returns
    -------
    bool
        True iff the map generates exactly the grams in ``gamma``.

    Raises
    ------
    InputError
        On invalid ``n``, a ``G`` that is not an undirected networkx graph, a gram set
        that is a string, empty or of mixed lengths, grams of another length than ``n``,
        or unlabelled nodes.

    Examples
    --------
    >>> G = nx.path_graph(2); nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    >>> is_consistent(G, {('A', 'B', 'A'), ('B', 'A', 'B')}, 3)
    True
    """
    rows, gamma, labels = _gamma_codes(G, gamma, n, label)
    if rows.shape[0] != len(gamma):
        return False
    return _rows_to_tuples(rows, labels) == gamma


def grams_within(G: nx.Graph, gamma: Iterable[tuple], n: int,
                 label: str = 'label') -> bool:
    """Mapping constraint 1 of Algorithm 1: whether ``Grams(G, n) <= gamma``.

    Parameters
    ----------
    G : networkx.Graph
        Labelled map graph.
    gamma : iterable of tuple
        Non-empty gram set.
    n : int
        Gram length (odd, ``>= 1``).
    label : str
        Node attribute holding the label.

    Returns
    -------
    bool
        True iff every n-gram the map generates is in ``gamma``.

    Raises
    ------
    InputError
        As :func:`is_consistent`.
    """
    rows, gamma, labels = _gamma_codes(G, gamma, n, label)
    if rows.shape[0] > len(gamma):
        return False
    return _rows_to_tuples(rows, labels) <= gamma


def walk_label_sequences(G: nx.Graph, start: Hashable, k: int,
                         label: str = 'label') -> set[tuple]:
    """Label sequences of all walks of ``k`` vertices that start at ``start``.

    Walks are grown level by level, merging walks that agree on their label
    sequence and end vertex, so aliasing never multiplies the work.

    Parameters
    ----------
    G : networkx.Graph
        Labelled graph.
    start : node
        First vertex of every walk.
    k : int
        Number of vertices (``>= 1``; any parity).
    label : str
        Node attribute holding the label.

    Returns
    -------
    set of tuple
        Distinct label sequences (each of length ``k``).

    Raises
    ------
    InputError
        If ``k`` is not an integer >= 1, ``start`` is not a node, ``G`` is not a graph
        or is directed, or a node reached has no label or an unhashable or NaN one.
    """
    whole('k', k)
    check_undirected(G)
    if start not in G:
        raise InputError(f'start {start!r} is not a node of the graph')
    lab = G.nodes
    checked: dict = {}         # a node's label, once checked (a walk reaches it many times)

    def label_of(v: Hashable) -> Hashable:
        if v in checked:
            return checked[v]
        try:
            x = lab[v][label]
            hash(x)
        except KeyError:
            raise InputError(f'node {v!r} has no {label!r} attribute') from None
        except TypeError:
            raise InputError(f'label of node {v!r} is unhashable ({type(x).__name__})') from None
        no_nan_labels(f'node {v!r}', (x,))      # a NaN would be a label of its own
        checked[v] = x
        return x
    frontier: dict = {start: {(label_of(start),)}}
    for _ in range(k - 1):
        nxt: dict = {}
        for v, seqs in frontier.items():
            for w in G.adj[v]:
                lw = label_of(w)
                nxt.setdefault(w, set()).update(s + (lw,) for s in seqs)
        frontier = nxt
    out: set[tuple] = set()
    for seqs in frontier.values():
        out |= seqs
    return out


def new_walk_grams(G: nx.Graph, edge_or_vertex: Hashable | tuple[Hashable, Hashable],
                   n: int, label: str = 'label') -> set[tuple]:
    """Grams of the walks that use a given edge (or visit a given vertex).

    This is the incremental consistency check: after adding edge ``(u, v)``
    to a map, the map's new grams are exactly the label sequences of the
    walks that traverse ``(u, v)`` at least once (in either direction), so
    ``Grams(G + e, n) = Grams(G, n) | new_walk_grams(G + e, e, n)``.  A walk
    that traverses the edge from ``u`` to ``v`` at step ``i`` is a reversed
    walk of ``i + 1`` vertices from ``u`` followed by a walk of ``n - 1 - i``
    vertices from ``v``; the function forms these products per split ``i``.

    Parameters
    ----------
    G : networkx.Graph
        Labelled graph that already contains the edge or vertex.
    edge_or_vertex : node or (node, node)
        A node of ``G`` (all walks through it), or an edge ``(u, v)`` of
        ``G``.  A value that is a node is read as a node.
    n : int
        Gram length (odd, ``>= 1``).
    label : str
        Node attribute holding the label.

    Returns
    -------
    set of tuple
        The grams of all n-vertex walks through the edge / vertex.

    Raises
    ------
    InputError
        If ``n`` is invalid, ``edge_or_vertex`` is neither a node nor an edge of ``G``, or
        as :func:`walk_label_sequences` (not a graph, a node without a label, ...).

    Examples
    --------
    >>> G = nx.path_graph(3); nx.set_node_attributes(G, dict(zip(G, 'ABC')), 'label')
    >>> sorted(new_walk_grams(G, (1, 2), 3))
    [('A', 'B', 'C'), ('B', 'C', 'B'), ('C', 'B', 'A'), ('C', 'B', 'C')]
    """
    n = check_n(n)
    try:
        is_node = edge_or_vertex in G
    except TypeError:
        is_node = False
    out: set[tuple] = set()
    if is_node:
        v = edge_or_vertex
        seqs = [walk_label_sequences(G, v, k, label) for k in range(1, n + 1)]
        for i in range(n):
            left = [s[::-1] for s in seqs[i]]        # i + 1 vertices ending at v
            right = [s[1:] for s in seqs[n - 1 - i]]  # n - i vertices from v, minus v
            out.update(a + b for a in left for b in right)
        return out
    try:
        u, v = cast(Any, edge_or_vertex)     # not a pair: caught below
    except (TypeError, ValueError):
        raise InputError(f'{edge_or_vertex!r} is neither a node nor an edge') from None
    if not G.has_edge(u, v):
        raise InputError(f'{edge_or_vertex!r} is neither a node nor an edge of the graph')
    for a, b in ((u, v), (v, u)):
        fa = [walk_label_sequences(G, a, k, label) for k in range(1, n)]
        fb = [walk_label_sequences(G, b, k, label) for k in range(1, n)]
        for i in range(n - 1):
            left = [s[::-1] for s in fa[i]]
            ends = fb[n - 2 - i]
            out.update(x + y for x in left for y in ends)
    return out


def _as_gram_array(X: np.ndarray, name: str) -> np.ndarray:
    A = float_array(name, X)
    if A.ndim == 2:
        A = A[:, :, None]
    if A.ndim != 3:
        raise InputError(f'{name} must have shape (count, n, D) or (count, n), got {A.shape}')
    if A.shape[0] == 0:
        raise InputError(f'{name} is an empty gram set')
    if A.shape[1] == 0 or A.shape[2] == 0:   # nothing to measure a distance on
        raise InputError(f'{name} must have n >= 1 and D >= 1, got shape {A.shape}')
    return A


def _blocks(A: np.ndarray, B: np.ndarray,
            distance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None,
            chunk: int) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(start, block)`` with ``block[i, j] = d(A[start + i], B[j])``."""
    chunk = whole('chunk', chunk)
    A = _as_gram_array(A, 'A')
    B = _as_gram_array(B, 'B')
    if A.shape[1:] != B.shape[1:]:
        raise InputError(f'gram shapes differ: {A.shape[1:]} vs {B.shape[1:]}')
    a, n, D = A.shape
    b = B.shape[0]
    step = max(1, chunk // max(1, b * n * D))
    if distance is None:
        from scipy.spatial.distance import cdist
        Bf = B.reshape(b, n * D)
        for s in range(0, a, step):
            yield s, cdist(A[s:s + step].reshape(-1, n * D), Bf, metric='chebyshev')
        return
    for s in range(0, a, step):
        rows = min(step, a - s)
        d = float_array('the values distance returned',
                        distance(A[s:s + step, None], B[None]), finite=False)
        if d.shape != (rows, b, n):
            raise InputError(f'distance returned shape {d.shape}, expected '
                             f'{(rows, b, n)} (one value per fingerprint pair)')
        if not np.isfinite(d).all():       # a NaN would vanish in the max/min below
            raise InputError('distance returned NaN or infinite values')
        yield s, d.max(axis=2)


def gram_distance_matrix(A: np.ndarray, B: np.ndarray,
                         distance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                         *, chunk: int = 2 ** 22) -> np.ndarray:
    """Pairwise gram distances ``d(alpha, beta)`` of Eq. 12.

    ``d(alpha, beta) = max_k dist(alpha_k, beta_k)``, the maximum over the
    ``n`` positions of a per-fingerprint distance.

    Parameters
    ----------
    A : ndarray, shape (a, n, D) or (a, n)
        First gram set (2-D input means ``D = 1``).
    B : ndarray, shape (b, n, D) or (b, n)
        Second gram set.
    distance : callable, optional
        ``distance(x, y)`` maps fingerprints ``(..., D), (..., D)`` to
        distances ``(...)`` (broadcasting), e.g.
        ``FingerprintSpace.distance``.  Default: ``max |x - y|`` over ``D``,
        which makes ``d`` the maximum norm of Eq. 12.
    chunk : int
        Bound on the number of array elements evaluated at once.

    Returns
    -------
    ndarray, shape (a, b)
        ``out[i, j] = d(A[i], B[j])``.

    Raises
    ------
    InputError
        On empty sets (no grams, ``n = 0`` or ``D = 0``), ragged or non-numeric input,
        non-finite values, mismatched ``n`` / ``D``, a ``chunk`` that is not an
        integer >= 1, or a ``distance`` that does not return one finite value per
        fingerprint pair.
    """
    return np.concatenate([blk for _, blk in _blocks(A, B, distance, chunk)], axis=0)


def hausdorff_distance(A: np.ndarray, B: np.ndarray,
                       distance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                       *, chunk: int = 2 ** 22) -> float:
    """Hausdorff distance of two numeric gram sets (Eq. 11, Eq. 12).

    ``d_H = max(max_a min_b d(a, b), max_b min_a d(b, a))`` with
    ``d(alpha, beta) = max_k dist(alpha_k, beta_k)``.  Evaluated in row
    blocks, so memory stays bounded by ``chunk`` elements.

    Parameters
    ----------
    A : ndarray, shape (a, n, D) or (a, n)
        First gram set, e.g. the windows of a fingerprint history.
    B : ndarray, shape (b, n, D) or (b, n)
        Second gram set, e.g. the grams of a map with mean fingerprints.
    distance : callable, optional
        Per-fingerprint distance ``(..., D), (..., D) -> (...)``; default
        ``max |x - y|`` over ``D`` (then ``d`` is the maximum norm).
    chunk : int
        Bound on the number of array elements evaluated at once.

    Returns
    -------
    float
        The Hausdorff distance (``0`` iff the sets coincide as point sets
        for a metric ``distance``).

    Raises
    ------
    InputError
        On empty sets (no grams, ``n = 0`` or ``D = 0``), ragged or non-numeric input,
        non-finite values, mismatched shapes, a ``chunk`` that is not an integer >= 1,
        or a ``distance`` that does not return one finite value per fingerprint pair.

    Examples
    --------
    >>> A = np.array([[[0.0], [1.0], [0.0]]])
    >>> B = np.array([[[0.0], [1.5], [0.0]], [[0.1], [1.0], [0.0]]])
    >>> hausdorff_distance(A, B)
    0.5
    """
    row_best = 0.0
    col_min = None
    for _, blk in _blocks(A, B, distance, chunk):
        row_best = max(row_best, float(blk.min(axis=1).max()))
        m = blk.min(axis=0)
        col_min = m if col_min is None else np.minimum(col_min, m)
    assert col_min is not None          # _blocks rejects an empty set
    return float(max(row_best, col_min.max()))
