"""Random grid environments and random traversals (paper section 4.3.1).

Environment graphs have ``side x side`` vertices on a rectangular grid
(25, 36, 49 and 100 vertices in the paper), so every vertex has degree at
most four and the graph is planar.  Three edge densities are simulated:

``'full'``
    every grid edge (``2 side (side - 1)`` edges).
``'half'``
    "half of the edges of a fully connected grid".  A connected graph on
    ``|V|`` vertices needs at least ``|V| - 1`` edges, and on every square
    grid half the grid edges is *fewer* than that (5x5: 40 edges, half is 20,
    but connecting 25 vertices needs 24).  We therefore use
    ``max(round(|E_full| / 2), |V| - 1)`` edges: a uniform random spanning
    tree of the grid (Wilson's algorithm) plus uniformly chosen further grid
    edges up to that count.  On square grids this is always ``|V| - 1``,
    i.e. a random spanning tree (degrees up to 4).  ``n_edges`` overrides the
    count (e.g. ``(|E_full| + |V| - 1) // 2`` for a density halfway between
    minimal and full).
``'minimal'``
    connected with every degree at most two: a Hamiltonian path of the grid.
    It starts from a boustrophedon (snake) path and applies ``4 |V|^1.5 + 100``
    random *backbite* moves (Mansfield 2006), which keep the path
    Hamiltonian and wander through the space of Hamiltonian paths.

Vertices are labelled ``'L0'``, ``'L1'``, ... from a set of
``round(label_ratio * |V|)`` labels (halves rounded up).  With ratio 1 every
vertex has its own label; otherwise every label is used at least once and
the remaining vertices draw labels uniformly, so the number of aliases grows
as the ratio shrinks.

Node ids are ``0 .. |V|-1`` (row-major), node attribute ``pos = (row, col)``.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from numbers import Integral, Real
from typing import Any, Literal

import networkx as nx
import numpy as np

from topomap_ros.core._args import graph, history_list, make_rng, whole
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_undirected

__all__ = [
    'DENSITIES',
    'grid_environment',
    'grid_edges',
    'random_spanning_tree',
    'random_hamiltonian_path',
    'assign_labels',
    'random_traversal',
    'history_of',
]

#: The edge densities of :func:`grid_environment`.
DENSITIES = ('full', 'half', 'minimal')

SeedLike = int | np.random.Generator | None


def _side(n_vertices: int) -> int:
    if isinstance(n_vertices, bool) or not isinstance(n_vertices, Integral):
        raise InputError(f'n_vertices must be an integer, got {n_vertices!r}')
    side = math.isqrt(int(n_vertices))
    if side * side != n_vertices or side < 2:
        raise InputError(
            f'n_vertices must be a square number >= 4 (side x side grid), got {n_vertices}')
    return side


def grid_edges(side: int) -> list[tuple[int, int]]:
    """All edges of a ``side x side`` grid, nodes numbered row-major.

    Parameters
    ----------
    side : int
        Number of rows (= columns).

    Returns
    -------
    list of (int, int)
        ``2 side (side - 1)`` edges ``(u, v)`` with ``u < v``.

    Raises
    ------
    InputError
        If ``side`` is not an integer >= 1.
    """
    side = whole('side', side)
    edges = []
    for r in range(side):
        for c in range(side):
            v = r * side + c
            if c + 1 < side:
                edges.append((v, v + 1))
            if r + 1 < side:
                edges.append((v, v + side))
    return edges


def random_spanning_tree(G: nx.Graph, *, seed: SeedLike = None) -> list[tuple]:
    """Uniform random spanning tree by Wilson's algorithm.

    Parameters
    ----------
    G : networkx.Graph
        A connected undirected graph.
    seed : int, numpy.random.Generator or None
        Random seed.

    Returns
    -------
    list of tuple
        The ``|V| - 1`` tree edges.

    Raises
    ------
    InputError
        If ``G`` is directed, empty or not connected.

    References
    ----------
    D. B. Wilson, "Generating random spanning trees more quickly than the
    cover time", STOC 1996.
    """
    check_undirected(G)
    rng = make_rng(seed)
    nodes = list(G.nodes)
    if not nodes or not nx.is_connected(G):
        raise InputError('random_spanning_tree needs a non-empty connected graph')
    nbrs = {v: list(G.adj[v]) for v in nodes}
    in_tree = {nodes[int(rng.integers(len(nodes)))]}
    nxt: dict = {}
    edges = []
    for start in (nodes[i] for i in rng.permutation(len(nodes))):
        u = start
        while u not in in_tree:  # loop-erased random walk: keep the last exit
            nb = nbrs[u]
            nxt[u] = nb[int(rng.integers(len(nb)))]
            u = nxt[u]
        u = start
        while u not in in_tree:
            in_tree.add(u)
            edges.append((u, nxt[u]))
            u = nxt[u]
    return edges


def random_hamiltonian_path(side: int, *, moves: int | None = None,
                            seed: SeedLike = None) -> list[int]:
    """Random Hamiltonian path of a ``side x side`` grid (backbite moves).

    Parameters
    ----------
    side : int
        Grid side (``>= 1``).
    moves : int, optional
        Number of backbite moves (default ``4 |V|^1.5 + 100``).
    seed : int, numpy.random.Generator or None
        Random seed.

    Returns
    -------
    list of int
        The vertices (row-major ids) in path order; consecutive ones are grid
        neighbours and every vertex appears once.

    Raises
    ------
    InputError
        If ``side`` is not an integer >= 1 or ``moves`` not one >= 0.

    References
    ----------
    N. Madras and G. Slade (backbite move); R. Oliveira and M. Mansfield,
    "Some results for the Hamiltonian walk on the lattice", 2006.
    """
    side = whole('side', side)
    if moves is not None:
        moves = whole('moves', moves, lo=0)
    rng = make_rng(seed)
    nv = side * side
    path: list[int] = []
    for r in range(side):
        cols = range(side) if r % 2 == 0 else range(side - 1, -1, -1)
        path.extend(r * side + c for c in cols)
    if moves is None:
        moves = int(4 * nv ** 1.5) + 100

    def grid_nbrs(v: int) -> list[int]:
        r, c = divmod(v, side)
        out = []
        if r > 0:
            out.append(v - side)
        if r + 1 < side:
            out.append(v + side)
        if c > 0:
            out.append(v - 1)
        if c + 1 < side:
            out.append(v + 1)
        return out

    if nv < 3:
        return path
    for _ in range(moves):
        if rng.integers(2):
            path.reverse()  # operate on the front end
        end = path[0]
        nb = grid_nbrs(end)
        w = nb[int(rng.integers(len(nb)))]
        if w == path[1]:
            continue
        j = path.index(w)
        # Add edge (end, w), drop (path[j-1], w): the new end is path[j-1].
        path[:j] = path[j - 1::-1]
    return path


def assign_labels(n_vertices: int, label_ratio: float, *, seed: SeedLike = None
                  ) -> list[str]:
    """Random vertex labels from ``round(label_ratio * n_vertices)`` labels.

    Parameters
    ----------
    n_vertices : int
        Number of vertices.
    label_ratio : float
        Size of the label set relative to ``n_vertices``, in ``(0, 1]``.
        The count is rounded half up and is at least 1.
    seed : int, numpy.random.Generator or None
        Random seed.

    Returns
    -------
    list of str
        ``labels[v]`` for ``v = 0 .. n_vertices - 1``; every label
        ``'L0' .. 'L{k-1}'`` occurs at least once.

    Raises
    ------
    InputError
        If ``n_vertices`` is not an integer >= 1 or ``label_ratio`` is outside
        ``(0, 1]``.
    """
    n_vertices = whole('n_vertices', n_vertices)
    if isinstance(label_ratio, bool) or not isinstance(label_ratio, Real) \
            or not 0.0 < float(label_ratio) <= 1.0:
        raise InputError(f'label_ratio must be in (0, 1], got {label_ratio!r}')
    rng = make_rng(seed)
    k = max(1, min(n_vertices, int(math.floor(float(label_ratio) * n_vertices + 0.5))))
    codes = np.concatenate([np.arange(k), rng.integers(0, k, n_vertices - k)])
    rng.shuffle(codes)
    return [f'L{int(c)}' for c in codes]


def grid_environment(n_vertices: int,
                     density: Literal['full', 'half', 'minimal'],
                     label_ratio: float, *, seed: SeedLike = None,
                     n_edges: int | None = None) -> nx.Graph:
    """Random labelled grid environment of section 4.3.1.

    Parameters
    ----------
    n_vertices : int
        A square number ``>= 4`` (the paper uses 25, 36, 49, 100).
    density : {'full', 'half', 'minimal'}
        Edge density; see the module docstring for the exact reading.
    label_ratio : float
        Size of the label set relative to ``n_vertices`` (paper: 0.5, 0.75,
        1.0), in ``(0, 1]``.
    seed : int, numpy.random.Generator or None
        Random seed; the same seed gives the same graph.
    n_edges : int, optional
        Only for ``'half'``: the number of edges (``|V| - 1 .. |E_full|``)
        instead of ``max(round(|E_full| / 2), |V| - 1)``.

    Returns
    -------
    networkx.Graph
        Connected graph, nodes ``0 .. n_vertices - 1`` with attributes
        ``label`` (``'L0'`` ...) and ``pos`` (``(row, col)``).

    Raises
    ------
    InputError
        On a non-square vertex count, an unknown density, a bad ratio or a
        bad ``n_edges``.

    Examples
    --------
    >>> G = grid_environment(25, 'full', 1.0, seed=1)
    >>> G.number_of_nodes(), G.number_of_edges()
    (25, 40)
    """
    side = _side(n_vertices)
    if density not in DENSITIES:
        raise InputError(f'density must be one of {DENSITIES}, got {density!r}')
    if n_edges is not None and density != 'half':
        raise InputError("n_edges applies only to density 'half'")
    rng = make_rng(seed)
    full = grid_edges(side)
    if density == 'full':
        edges = full
    elif density == 'half':
        target = max(int(math.floor(len(full) / 2 + 0.5)), n_vertices - 1)
        if n_edges is not None:
            if isinstance(n_edges, bool) or not isinstance(n_edges, Integral) \
                    or not n_vertices - 1 <= n_edges <= len(full):
                raise InputError(
                    f'n_edges must be an integer in [{n_vertices - 1}, {len(full)}], '
                    f'got {n_edges!r}')
            target = int(n_edges)
        grid = nx.Graph(full)
        tree = {tuple(sorted(e)) for e in random_spanning_tree(grid, seed=rng)}
        rest = [e for e in full if e not in tree]
        extra: Any = rng.choice(len(rest), size=target - len(tree), replace=False) \
            if target > len(tree) else []
        edges = sorted(tree | {rest[int(i)] for i in extra})
    else:
        path = random_hamiltonian_path(side, seed=rng)
        edges = list(zip(path[:-1], path[1:]))
    labels = assign_labels(n_vertices, label_ratio, seed=rng)
    G: nx.Graph = nx.Graph()
    for v in range(n_vertices):
        G.add_node(v, label=labels[v], pos=divmod(v, side))
    G.add_edges_from(edges)
    return G


def random_traversal(G: nx.Graph, length: int, *, start: Hashable | None = None,
                     seed: SeedLike = None) -> list:
    """Random walk of ``length`` vertices (the next vertex is a uniform neighbour).

    U-turns are allowed: the walk may go straight back to where it came from.

    Parameters
    ----------
    G : networkx.Graph
        The environment graph.
    length : int
        Number of vertices of the walk (``>= 1``).
    start : node, optional
        First vertex (default: a uniformly chosen vertex).
    seed : int, numpy.random.Generator or None
        Random seed.

    Returns
    -------
    list
        Node ids of the walk.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph or is empty, ``length < 1``, ``start`` is not a
        node, or the walk
        reaches a vertex without neighbours before it is long enough.
    """
    length = whole('length', length)
    if graph('G', G).number_of_nodes() == 0:
        raise InputError('cannot traverse an empty graph')
    rng = make_rng(seed)
    nodes = list(G.nodes)
    if start is None:
        v = nodes[int(rng.integers(len(nodes)))]
    elif start in G:
        v = start
    else:
        raise InputError(f'start {start!r} is not a node of the graph')
    nbrs = {u: list(G.adj[u]) for u in nodes}
    walk = [v]
    draws = rng.random(length - 1)
    for x in draws:
        nb = nbrs[v]
        if not nb:
            raise InputError(f'vertex {v!r} has no neighbours; the walk cannot continue')
        v = nb[int(x * len(nb))]
        walk.append(v)
    return walk


def history_of(G: nx.Graph, walk: Sequence[Hashable], label: str = 'label') -> list:
    """Labels along a walk: the history a robot records.

    Parameters
    ----------
    G : networkx.Graph
        Labelled graph.
    walk : sequence of nodes
        Node ids, e.g. from :func:`random_traversal`.
    label : str
        Node attribute holding the label.

    Returns
    -------
    list
        ``[G.nodes[v][label] for v in walk]``.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph, ``walk`` is not a sequence, or a vertex is not
        in ``G`` or has no label.
    """
    graph('G', G)
    out = []
    for v in history_list(walk, 'the walk', 'vertices'):
        if v not in G:
            raise InputError(f'{v!r} is not a node of the graph')
        try:
            out.append(G.nodes[v][label])
        except KeyError:
            raise InputError(f'node {v!r} has no {label!r} attribute') from None
    return out
