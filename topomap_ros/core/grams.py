"""n-grams of histories and of labelled graphs (paper section 3.1).

An *n-gram* is a sequence of ``n`` labels (Definition 2).  ``Grams(H, n)`` is
the set of all contiguous slices of length ``n`` of a history ``H``
(Definition 3); ``Grams(G, n)`` is the set of label sequences of all walks of
``n`` vertices in a labelled graph ``G`` (Definition 4).  Walks may repeat
vertices and may go straight back along the edge they came from (U-turns,
Table 1 of the paper), so a walk is any vertex sequence ``v_0 .. v_{n-1}``
with ``v_i`` adjacent to ``v_{i+1}``.

Graphs are :class:`networkx.Graph` objects whose nodes carry a ``label``
attribute.  The functions here work on hashable (discrete) labels; numeric
fingerprint labels (numpy arrays) are handled through :func:`walk_array`,
which returns vertex indices only, and :func:`history_windows`.

Everything that enumerates walks is vectorised with numpy: walks are grown
column by column with a padded neighbour array, and label sequences are
deduplicated as integer codes (base ``|L|``) whenever they fit in ``int64``.
:func:`count_grams` counts distinct grams without enumerating walks, by a
subset construction over the label automaton of the graph.
"""

from __future__ import annotations

import gc
import logging
import math
from collections.abc import Hashable, Iterable, Sequence
from numbers import Integral
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core._args import (
    float_array, graph, history_list, no_nan_labels, nonnegative_real)
from topomap_ros.core.errors import InputError, TooManyWalks

__all__ = [
    'check_n',
    'check_undirected',
    'gram_length',
    'grams_of_history',
    'grams_of_graph',
    'Grams',
    'gram_array',
    'walk_array',
    'walks_of_adjacency',
    'check_walk_count',
    'count_grams',
    'history_windows',
    'label_index',
    'neighbour_array',
    'count_walks',
    'MAX_WALKS',
]

_log = logging.getLogger(__name__)

#: Most rows (walks, or deduplicated walk prefixes) a listing of walks or grams holds;
#: beyond it :func:`walk_array`, :func:`gram_array` and the consistency check raise
#: :class:`~topomap_ros.core.errors.TooManyWalks` instead of exhausting memory. Their
#: number grows as the degree to the power n - 1: the Wean Hall graph has 534 walks at
#: n = 5, 1.7 million at n = 13 and 13 million at n = 15; a 5 x 5 grid 34 million at
#: n = 13.
MAX_WALKS = 2_000_000


def _check_rows(rows: int, k: int, what: str, listing: str) -> None:
    """Raise TooManyWalks before a listing of walks grows past :data:`MAX_WALKS` rows."""
    if rows > MAX_WALKS:
        raise TooManyWalks(f'the graph has more than {MAX_WALKS:.3g} {what} of {k} vertices, '
                           f'too many to list its {listing}; use a smaller n')


def _walk_rows(nbr: np.ndarray, deg: np.ndarray, n: int, checked: bool = True) -> np.ndarray:
    """Every walk of ``n`` vertices of the padded neighbour array, lexicographic rows.

    With ``checked`` each level's size is compared with :data:`MAX_WALKS` first.
    """
    verts = [np.arange(len(deg), dtype=np.int64)]
    parents: list[np.ndarray | None] = [None]
    for k in range(2, n + 1):
        ends = verts[-1]
        reps = deg[ends]
        if checked:
            _check_rows(int(reps.sum()), k, 'walks', f'walks of {n} vertices')
        nxt = nbr[ends]
        verts.append(nxt[nxt >= 0])  # row-major: neighbours of walk 0 first, ...
        parents.append(np.repeat(np.arange(len(ends), dtype=np.int64), reps))
    return _unroll(verts, parents, np.arange(len(verts[-1]), dtype=np.int64))


def check_n(n: Any) -> int:
    """Validate the gram length ``n``.

    Parameters
    ----------
    n : int
        Gram length.  Must be an odd integer ``>= 1`` (the paper uses
        n = 1, 3, 5, 7, ...; odd lengths give every gram a centre vertex).

    Returns
    -------
    int
        ``n`` as a plain ``int``.

    Raises
    ------
    InputError
        If ``n`` is not an integer, is smaller than 1 or is even.

    Examples
    --------
    >>> check_n(5)
    5
    """
    if isinstance(n, bool) or not isinstance(n, Integral):
        raise InputError(f'n must be an odd integer >= 1, got {n!r}')
    n = int(n)
    if n < 1:
        raise InputError(f'n must be an odd integer >= 1, got {n}')
    if n % 2 == 0:
        raise InputError(f'n must be odd, got {n}')
    return n


def gram_length(grams: Iterable[Sequence[Hashable]]) -> int:
    """Common length of the grams of a gram set.

    Parameters
    ----------
    grams : iterable of sequences
        A non-empty set of grams (tuples of labels).

    Returns
    -------
    int
        The length shared by every gram.

    Raises
    ------
    InputError
        If ``grams`` is not a collection (None, a string) or is empty, an element
        is not a sequence, or the grams do not all have the same length.

    Examples
    --------
    >>> gram_length({('A', 'B', 'A'), ('B', 'A', 'B')})
    3
    """
    if isinstance(grams, (set, frozenset, list, tuple)) and grams \
            and set(map(type, grams)) == {tuple}:  # fast path for the usual case
        lengths = set(map(len, grams))
        if len(lengths) > 1:
            a, b = sorted(lengths)[:2]
            raise InputError(f'grams of mixed lengths: {a} and {b}')
        only = lengths.pop()
        if only == 0:
            raise InputError('grams must not be empty tuples')
        return only
    if isinstance(grams, (str, bytes)) or not isinstance(grams, Iterable):
        raise InputError(f'a gram set must be a collection of tuples of labels, '
                         f'got {type(grams).__name__}')
    length: int | None = None
    for g in grams:
        if isinstance(g, (str, bytes)) or not isinstance(g, Sequence):
            raise InputError(f'a gram must be a tuple of labels, got {g!r}')
        if length is None:
            length = len(g)
        elif len(g) != length:
            raise InputError(
                f'grams of mixed lengths: {length} and {len(g)} (e.g. {g!r})')
    if length is None:
        raise InputError('the gram set is empty')
    if length == 0:
        raise InputError('grams must not be empty tuples')
    return length


def grams_of_history(history: Sequence[Hashable], n: int) -> set[tuple]:
    """``Grams(H, n)``: all contiguous slices of length ``n`` of a history.

    Parameters
    ----------
    history : sequence of hashable
        The label history ``l^1, ..., l^T``.
    n : int
        Gram length (odd, ``>= 1``).

    Returns
    -------
    set of tuple
        The distinct n-grams (at most ``T - n + 1`` of them).

    Raises
    ------
    InputError
        If ``n`` is invalid, the history is not a sequence (None; or a set or dict,
        which have no order), is shorter than ``n``, is a numpy array that is not 1-D,
        or holds unhashable or NaN labels.

    Examples
    --------
    >>> sorted(grams_of_history('ABCAB', 3))
    [('A', 'B', 'C'), ('B', 'C', 'A'), ('C', 'A', 'B')]
    """
    n = check_n(n)
    if isinstance(history, np.ndarray) and history.ndim != 1:
        raise InputError('grams_of_history takes a 1-D sequence of discrete labels; '
                         'use history_windows() for fingerprint histories')
    h = history_list(history)
    if len(h) < n:
        raise InputError(f'history of length {len(h)} is shorter than n={n}')
    try:
        labels = set(h)
    except TypeError as exc:  # unhashable labels
        raise InputError(f'history labels must be hashable: {exc}') from None
    no_nan_labels('the history', labels)
    return {tuple(h[i:i + n]) for i in range(len(h) - n + 1)}


def history_windows(history: np.ndarray, n: int) -> np.ndarray:
    """All length-``n`` windows of a numeric (fingerprint) history.

    Parameters
    ----------
    history : ndarray, shape (T, D) or (T,)
        Fingerprint history; a 1-D history is read as ``D = 1``.
    n : int
        Gram length (odd, ``>= 1``).

    Returns
    -------
    ndarray, shape (T - n + 1, n, D)
        A read-only view, window ``t`` is ``history[t:t + n]``.

    Raises
    ------
    InputError
        If ``n`` is invalid, the history is not numeric (ragged rows, strings), is
        not 1-D or 2-D, has fingerprints of length 0, holds NaN or infinity, or is
        shorter than ``n``.
    """
    n = check_n(n)
    h = float_array('fingerprint history', history)
    if h.ndim == 1:
        h = h[:, None]
    if h.ndim != 2 or h.shape[1] == 0:
        raise InputError(f'fingerprint history must have shape (T, D) with D >= 1, '
                         f'got {h.shape}')
    if h.shape[0] < n:
        raise InputError(f'history of length {h.shape[0]} is shorter than n={n}')
    w = np.lib.stride_tricks.sliding_window_view(h, n, axis=0)  # (T-n+1, D, n)
    return np.swapaxes(w, 1, 2)


def check_undirected(G: nx.Graph) -> None:
    """Refuse a directed graph: a map's walks go both ways.

    ``G.adj`` of a directed graph gives successors only, so its walks would be read one
    way and its grams would not be closed under reversal.

    Parameters
    ----------
    G : networkx.Graph
        The map.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph or is directed.
    """
    if graph('the map', G).is_directed():
        raise InputError('a map must be an undirected graph (its walks go both ways)')


def _node_order(G: nx.Graph, nodes: Sequence[Hashable] | None) -> list:
    check_undirected(G)
    if nodes is None:
        return list(G.nodes)
    order = list(nodes)
    if len(order) != G.number_of_nodes() or set(order) != set(G.nodes):
        raise InputError('nodes must list every node of the graph exactly once')
    return order


def neighbour_array(G: nx.Graph, nodes: Sequence[Hashable] | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Padded neighbour table of a graph.

    Parameters
    ----------
    G : networkx.Graph
        The graph.
    nodes : sequence, optional
        Node order (default ``list(G.nodes)``); indices refer to it.

    Returns
    -------
    nbr : ndarray of int64, shape (N, max_degree)
        ``nbr[i, :deg[i]]`` are the neighbour indices of node ``i`` (sorted),
        the rest is ``-1``.  A self-loop lists the node as its own neighbour.
    deg : ndarray of int64, shape (N,)
        Number of neighbours of each node.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph or is directed, or ``nodes`` is not an ordering
        of ``G.nodes``.
    """
    order = _node_order(G, nodes)
    index = {v: i for i, v in enumerate(order)}
    adj = [sorted(index[w] for w in G.adj[v]) for v in order]
    deg = np.fromiter((len(a) for a in adj), dtype=np.int64, count=len(adj))
    width = int(deg.max()) if len(adj) and deg.max() > 0 else 0
    nbr = np.full((len(adj), width), -1, dtype=np.int64)
    for i, a in enumerate(adj):
        nbr[i, :len(a)] = a
    return nbr, deg


def walk_array(G: nx.Graph, n: int, nodes: Sequence[Hashable] | None = None
               ) -> np.ndarray:
    """All walks of ``n`` vertices (U-turns allowed) as node indices.

    Parameters
    ----------
    G : networkx.Graph
        The graph (labels are not used).
    n : int
        Number of vertices per walk (odd, ``>= 1``).
    nodes : sequence, optional
        Node order; row entries index into it (default ``list(G.nodes)``).

    Returns
    -------
    ndarray of int64, shape (W, n)
        One row per walk, ``W = sum over walks``; rows are in lexicographic
        order of the node indices.  A graph with ``N`` vertices and adjacency
        matrix ``A`` has ``W = 1^T A^(n-1) 1`` walks.

    Raises
    ------
    InputError
        If ``G`` is not an undirected networkx graph, ``n`` is invalid or ``nodes`` is
        not an ordering of ``G.nodes``.
    TooManyWalks
        If there are more than :data:`MAX_WALKS` walks (an ``InputError``).

    Examples
    --------
    >>> walk_array(nx.path_graph(2), 3).tolist()
    [[0, 1, 0], [1, 0, 1]]
    """
    n = check_n(n)
    nbr, deg = neighbour_array(G, nodes)
    return _walk_rows(nbr, deg, n)


def _square(adj: Any, n: Any, dtype: type) -> np.ndarray:
    """``adj`` as a square ``dtype`` matrix; InputError for it or for an n below 1."""
    try:
        raw = np.asarray(adj)
    except (TypeError, ValueError):    # ragged rows
        raw = np.asarray(adj, dtype=object)
    if raw.dtype.kind not in 'biuf':   # text or objects: bool('x') is True, float('x') fails
        raise InputError(f'adjacency must be a matrix of booleans or numbers, got values of '
                         f'type {raw.dtype}')
    if raw.dtype.kind == 'f' and np.isnan(raw).any():
        raise InputError('adjacency holds NaN (an edge or not?)')
    a: np.ndarray = raw.astype(dtype, copy=False)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise InputError(f'adjacency must be a square matrix, got shape {a.shape}')
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f'walks need n >= 1 vertices (an integer), got {n!r}')
    return a


def check_walk_count(adj: np.ndarray, n: int, limit: float | None = MAX_WALKS) -> None:
    """Raise :class:`.TooManyWalks` if ``adj`` has more than ``limit`` walks of ``n``
    vertices (None: no limit), as :func:`walks_of_adjacency` would.

    Parameters
    ----------
    adj : ndarray of bool (K, K)
        Adjacency; a walk may go from ``v`` to ``u`` where ``adj[v, u]``.
    n : int
        Vertices per walk (>= 1).
    limit : float or None
        Most walks allowed (default :data:`MAX_WALKS`); None: no limit.

    Raises
    ------
    InputError
        If ``adj`` is not a square matrix of booleans or numbers (text, NaN), ``n`` is not
        an integer >= 1 or ``limit`` is not None or a number >= 0.
    TooManyWalks
        If there are more than ``limit`` walks.
    """
    adj = _square(adj, n, bool)
    if limit is not None:
        limit = nonnegative_real('limit', limit, finite=False)
    # cheap bound first: the count costs more than listing the few walks of small maps (in
    # logarithms: K ** n is a huge integer to compute for a huge n)
    k = adj.shape[0]
    if limit is not None and k > 1 and n * math.log(k) > math.log(max(limit, 1)):
        count = count_walks(adj, n)
        if count > limit:
            raise TooManyWalks(f'the map has {count:.3g} walks of {n} vertices, more than the '
                               f'{limit:.3g} the consistency check can list; use a smaller n')


def walks_of_adjacency(adj: np.ndarray, n: int, limit: float | None = MAX_WALKS
                       ) -> np.ndarray:
    """All walks of ``n`` vertices (U-turns allowed) of a boolean adjacency matrix.

    :func:`.walk_array` for a matrix instead of a graph (the particle filter's maps).

    Parameters
    ----------
    adj : ndarray of bool (K, K)
        Adjacency matrix; row ``v`` marks the neighbours of vertex ``v``.
    n : int
        Vertices per walk (``>= 1``; even n allowed).
    limit : float or None
        Most walks to list (default :data:`.MAX_WALKS`); None lists any number.

    Returns
    -------
    ndarray of int64 (W, n)
        One row per walk, in lexicographic order of the vertex indices.

    Raises
    ------
    InputError
        If ``adj`` is not a square matrix of booleans or numbers (text, NaN), ``n`` is not
        an integer >= 1 or ``limit`` is not None or a number >= 0.
    TooManyWalks
        If the graph has more than ``limit`` walks of ``n`` vertices (an ``InputError``).
    """
    adj = _square(adj, n, bool)
    k = adj.shape[0]
    check_walk_count(adj, n, limit)
    deg = adj.sum(axis=1)
    rows, cols = np.nonzero(adj)               # row-major: each row's neighbours sorted
    nbr = np.full((k, int(deg.max()) if k else 0), -1, dtype=np.int64)
    nbr[rows, np.arange(len(rows)) - np.repeat(np.cumsum(deg) - deg, deg)] = cols
    return _walk_rows(nbr, deg, n, checked=False)


def _unroll(verts: list[np.ndarray], parents: list, idx: np.ndarray,
            values: np.ndarray | None = None) -> np.ndarray:
    """Rows of the walks ending at ``verts[-1][idx]`` (each level links to its parent).

    Walks are stored as a tree: level ``k`` holds the ``k``-th vertex of every
    walk prefix and the index of its parent prefix, so extending never copies
    whole rows; the rows are assembled once here (``values[v]`` per vertex if
    given, else the vertex index).
    """
    n = len(verts)
    out = np.empty((len(idx), n), dtype=np.int64)
    for k in range(n - 1, -1, -1):
        col = verts[k][idx]
        out[:, k] = col if values is None else values[col]
        if k:
            idx = parents[k][idx]
    return out


def label_index(G: nx.Graph, label: str = 'label',
                nodes: Sequence[Hashable] | None = None) -> tuple[np.ndarray, list]:
    """Integer codes of the node labels.

    Parameters
    ----------
    G : networkx.Graph
        Labelled graph.
    label : str
        Node attribute that holds the label.
    nodes : sequence, optional
        Node order (default ``list(G.nodes)``).

    Returns
    -------
    codes : ndarray of int64, shape (N,)
        ``codes[i]`` indexes ``labels`` for node ``i``.
    labels : list
        The distinct labels, in order of first appearance.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph or is directed, a node has no label, a label is
        unhashable or NaN, or ``nodes`` is not an ordering of ``G.nodes``.
    """
    order = _node_order(G, nodes)
    lookup: dict = {}
    codes = np.empty(len(order), dtype=np.int64)
    for i, v in enumerate(order):
        try:
            lab = G.nodes[v][label]
        except KeyError:
            raise InputError(f'node {v!r} has no {label!r} attribute') from None
        try:
            codes[i] = lookup.setdefault(lab, len(lookup))
        except TypeError:
            raise InputError(
                f'label of node {v!r} is unhashable ({type(lab).__name__}); '
                'numeric labels need walk_array()') from None
    no_nan_labels('the graph', lookup)
    return codes, list(lookup)


def gram_array(G: nx.Graph, n: int, label: str = 'label') -> tuple[np.ndarray, list]:
    """Distinct grams of a graph as an integer array (fast internal form).

    Walks are grown one vertex at a time; after every step the pairs
    (label prefix, end vertex) are deduplicated, so aliased graphs never
    enumerate more than ``distinct prefixes x vertices`` rows.

    Parameters
    ----------
    G : networkx.Graph
        Labelled graph (hashable labels).
    n : int
        Gram length (odd, ``>= 1``).
    label : str
        Node attribute holding the label.

    Returns
    -------
    grams : ndarray of int64, shape (K, n)
        One row per distinct gram, entries index ``labels``; row order is
        unspecified.
    labels : list
        Label list (order of first appearance in ``G.nodes``).

    Raises
    ------
    InputError
        If ``G`` is not an undirected networkx graph, ``n`` is invalid or labels are
        missing, unhashable or NaN.
    TooManyWalks
        If more than :data:`MAX_WALKS` distinct (label prefix, end vertex) pairs of
        some length arise (an ``InputError``; at most the number of walks).
    """
    n = check_n(n)
    codes, labels = label_index(G, label)
    nbr, deg = neighbour_array(G)
    nv = len(codes)
    if nv == 0:
        return np.zeros((0, n), dtype=np.int64), labels
    base = max(len(labels), 1)
    aliased = len(labels) < nv  # unique labels: walks and grams are in bijection
    # Walk prefixes as a tree (see _unroll).  With aliasing, ids[i] is a dense id
    # of prefix i's label sequence (equal ids <=> equal labels, so keys fit in
    # int64 whatever |L| ** n is) and prefixes with equal (labels, end vertex)
    # are merged after every step: they have the same continuations.
    verts = [np.arange(nv, dtype=np.int64)]
    parents: list = [None]
    ids = codes.copy()
    for k in range(2, n + 1):
        ends = verts[-1]
        reps = deg[ends]
        if not aliased:  # walks and grams are one to one
            _check_rows(int(reps.sum()), k, 'walks', f'{n}-grams')
        nxt = nbr[ends]
        nxt = nxt[nxt >= 0]
        if nxt.size == 0:
            return np.zeros((0, n), dtype=np.int64), labels
        parent = np.repeat(np.arange(len(ends), dtype=np.int64), reps)
        if aliased:
            ids = np.unique(ids[parent] * base + codes[nxt], return_inverse=True)[1]
            ids = ids.astype(np.int64, copy=False).reshape(-1)
            _, first = np.unique(ids * nv + nxt, return_index=True)
            if first.size < nxt.size:
                nxt, parent, ids = nxt[first], parent[first], ids[first]
            _check_rows(len(nxt), k, 'distinct (label prefix, end) pairs', f'{n}-grams')
        verts.append(nxt)
        parents.append(parent)
    if aliased:
        idx = np.unique(ids, return_index=True)[1]
    else:
        idx = np.arange(len(verts[-1]), dtype=np.int64)
    return _unroll(verts, parents, idx, codes), labels


def grams_of_graph(G: nx.Graph, n: int, label: str = 'label') -> set[tuple]:
    """``Grams(G, n)``: label sequences of all walks of ``n`` vertices.

    Parameters
    ----------
    G : networkx.Graph
        Labelled graph; node attribute ``label`` holds a hashable label.
    n : int
        Gram length (odd, ``>= 1``).
    label : str
        Node attribute holding the label.

    Returns
    -------
    set of tuple
        The distinct n-grams of ``G`` (tuples of the original labels).
        U-turns are allowed, so ``(A, B, A)`` is a 3-gram of every edge A-B.

    Raises
    ------
    InputError
        If ``G`` is not an undirected networkx graph, ``n`` is invalid or labels are
        missing, unhashable or NaN.

    Examples
    --------
    >>> G = nx.Graph([(0, 1)])
    >>> nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    >>> sorted(grams_of_graph(G, 3))
    [('A', 'B', 'A'), ('B', 'A', 'B')]
    """
    rows, labels = gram_array(G, n, label)
    if rows.shape[0] == 0:
        return set()
    lab = np.empty(len(labels), dtype=object)
    lab[:] = labels
    columns = [lab[rows[:, j]].tolist() for j in range(rows.shape[1])]
    # Building 1e5-1e6 tuples triggers many useless gc passes; pause the collector.
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        return set(zip(*columns))
    finally:
        if was_enabled:
            gc.enable()


def Grams(x: nx.Graph | Sequence[Hashable], n: int) -> set[tuple]:  # noqa: N802 (paper name)
    """``Grams(X, n)`` of the paper: dispatch on graph or history.

    Parameters
    ----------
    x : networkx.Graph or sequence
        A labelled graph (Definition 4) or a label history (Definition 3).
    n : int
        Gram length (odd, ``>= 1``).

    Returns
    -------
    set of tuple
        :func:`grams_of_graph` for a graph, :func:`grams_of_history` otherwise.

    Raises
    ------
    InputError
        On invalid ``n``, a history that is not a sequence (a set) or is shorter than
        ``n``, or unlabelled nodes.
    """
    if isinstance(x, nx.Graph):
        return grams_of_graph(x, n)
    return grams_of_history(x, n)


def count_grams(G: nx.Graph, n: int, label: str = 'label') -> int:
    """Number of distinct n-grams of a graph, without enumerating walks.

    Determinises the label automaton of ``G`` (subset construction): the
    state reached by a label prefix is the set of vertices a walk with that
    label sequence can end at.  Distinct label strings of length ``n`` are in
    bijection with paths of length ``n`` from the start in the determinised
    automaton, so it suffices to carry a count per distinct state and merge
    equal states after every step.  State sets are Python int bitmasks.

    For unique labels every state is a single vertex and the count equals the
    number of walks; with aliasing states merge and the work stays small even
    at ``n = 11`` where the number of walks is astronomically larger.

    Parameters
    ----------
    G : networkx.Graph
        Labelled graph (hashable labels).
    n : int
        Gram length (odd, ``>= 1``).
    label : str
        Node attribute holding the label.

    Returns
    -------
    int
        ``len(grams_of_graph(G, n))``.

    Raises
    ------
    InputError
        If ``G`` is not an undirected networkx graph, ``n`` is invalid or labels are
        missing, unhashable or NaN.

    Examples
    --------
    >>> G = nx.path_graph(3)
    >>> nx.set_node_attributes(G, {0: 'A', 1: 'B', 2: 'A'}, 'label')
    >>> count_grams(G, 3)
    2
    """
    n = check_n(n)
    codes, labels = label_index(G, label)
    order = list(G.nodes)
    index = {v: i for i, v in enumerate(order)}
    # step[v]: label -> bitmask of neighbours of v with that label.
    step: list[dict[int, int]] = []
    for v in order:
        d: dict[int, int] = {}
        for w in G.adj[v]:
            j = index[w]
            c = int(codes[j])
            d[c] = d.get(c, 0) | (1 << j)
        step.append(d)
    states: dict[int, int] = {}
    for j, c in enumerate(codes.tolist()):
        states[c] = states.get(c, 0) | (1 << j)
    counts = {mask: 1 for mask in states.values()}
    trans_cache: dict[int, list[int]] = {}
    for _ in range(n - 1):
        nxt: dict[int, int] = {}
        for mask, cnt in counts.items():
            targets = trans_cache.get(mask)
            if targets is None:
                acc: dict[int, int] = {}
                m = mask
                while m:
                    low = m & -m
                    v = low.bit_length() - 1
                    m ^= low
                    for c, bits in step[v].items():
                        acc[c] = acc.get(c, 0) | bits
                targets = list(acc.values())
                trans_cache[mask] = targets
            for t in targets:
                nxt[t] = nxt.get(t, 0) + cnt
        counts = nxt
        if not counts:
            return 0
    return int(sum(counts.values()))


def count_walks(adj: np.ndarray, n: int) -> float:
    """Number of walks of ``n`` vertices (U-turns allowed), without listing them.

    Parameters
    ----------
    adj : ndarray of bool (K, K)
        Adjacency matrix.
    n : int
        Vertices per walk (``>= 1``).

    Returns
    -------
    float
        The count (a float, so that huge counts compare instead of overflowing): inf past
        the largest float.

    Raises
    ------
    InputError
        If ``adj`` is not a square matrix of booleans or numbers (text, NaN) or ``n`` is
        not an integer >= 1.
    """
    a = _square(adj, n, float)
    ends = np.ones(a.shape[0])
    for step in range(n - 1):
        if step == _STEPPED_WALKS:      # still finite: few walks (a directed matrix's) but a
            return _total(_power_times(a, n - 1 - step, ends))    # huge n: by squaring
        with np.errstate(over='ignore'):                 # inf is the answer then
            nxt = a @ ends
        if not nxt.any() or np.isinf(nxt).any() or np.array_equal(nxt, ends):
            return _total(nxt)          # stays 0, infinite or the same (a map of single edges)
        ends = nxt
    return _total(ends)


#: Steps :func:`count_walks` takes one by one before it squares the matrix; an undirected
#: map with more walks than single edges have grows by sqrt(2) a step: inf after about 2050.
_STEPPED_WALKS = 4096
#: Counts from here on are taken as infinite when squaring (their products would overflow).
_HUGE = 1e300


def _total(ends: np.ndarray) -> float:
    with np.errstate(over='ignore'):                     # a sum past the largest float: inf
        return float(ends.sum())


def _power_times(a: np.ndarray, e: int, v: np.ndarray) -> np.ndarray:
    """``a ** e @ v`` of non-negative ``a`` and ``v`` by squaring, entries past _HUGE inf."""
    p = a
    with np.errstate(over='ignore'):
        while e:
            if e & 1:
                v = np.minimum(p @ v, _HUGE)             # clipped: inf * 0 would be NaN
            e >>= 1
            if e:
                p = np.minimum(p @ p, _HUGE)
    return np.where(v >= _HUGE, np.inf, v)
