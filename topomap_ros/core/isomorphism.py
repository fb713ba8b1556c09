"""Isomorphism of topological maps (paper section 4.3.2).

An induced map is *correct* when it is isomorphic to the environment graph
with labels preserved: there is a bijection of vertices that maps edges to
edges and every vertex to a vertex with the same label.  Discrete labels are
compared with ``==``; numeric (fingerprint) labels, given as arrays, are
compared with ``numpy.allclose`` within ``atol``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core._args import graph, nonnegative_real
from topomap_ros.core.errors import InputError

__all__ = ['is_label_isomorphic', 'structure_isomorphic']


def _label_match(label: str, atol: float | None
                 ) -> Callable[[dict[str, Any], dict[str, Any]], bool]:
    def match(a: dict[str, Any], b: dict[str, Any]) -> bool:
        if label not in a or label not in b:
            raise InputError(f'every node needs a {label!r} attribute')
        x, y = a[label], b[label]
        discrete = not isinstance(x, np.ndarray) and not isinstance(y, np.ndarray)
        if atol is None and discrete:
            return bool(x == y)
        try:
            xa, ya = np.asarray(x), np.asarray(y)
        except ValueError:      # a nested tuple label, e.g. (1, (2, 3)), is no array
            return discrete and bool(x == y)
        if xa.shape != ya.shape:
            return False
        if xa.dtype.kind in 'biuf' and ya.dtype.kind in 'biuf':
            return bool(np.allclose(xa, ya, rtol=0.0, atol=0.0 if atol is None else atol))
        if discrete:            # as an array, (1, 'a') would be ('1', 'a')
            return bool(x == y)
        return bool(np.array_equal(xa, ya))
    return match


def _check_same_kind(G1: nx.Graph, G2: nx.Graph) -> None:
    """InputError unless both graphs are directed or both undirected (networkx would
    raise its own NetworkXError when they have the same sizes)."""
    graph('G1', G1)
    graph('G2', G2)
    if G1.is_directed() != G2.is_directed():
        kinds = ['a directed' if G.is_directed() else 'an undirected' for G in (G1, G2)]
        raise InputError(f'cannot compare {kinds[0]} graph with {kinds[1]} one '
                         f'(G1 is {type(G1).__name__}, G2 {type(G2).__name__})')


def is_label_isomorphic(G1: nx.Graph, G2: nx.Graph, label: str = 'label',
                        atol: float | None = None) -> bool:
    """Whether two maps are isomorphic with labels preserved.

    Parameters
    ----------
    G1, G2 : networkx.Graph
        Labelled graphs.
    label : str
        Node attribute holding the label.
    atol : float, optional
        Absolute tolerance for numeric labels (scalars or arrays), a finite number
        >= 0; ``None`` compares discrete labels with ``==`` and numeric ones exactly.

    Returns
    -------
    bool
        True iff a label-preserving graph isomorphism exists.

    Raises
    ------
    InputError
        If a graph is not a networkx graph, ``atol`` is not None or a finite number >= 0,
        one graph is directed and the other not, or a node has no label (checked before
        matching, once the two graphs have the same numbers of nodes and edges; graphs
        that differ there are not isomorphic whatever their labels).

    Examples
    --------
    >>> A = nx.path_graph(3); nx.set_node_attributes(A, dict(zip(A, 'XYX')), 'label')
    >>> B = nx.path_graph([5, 6, 7]); nx.set_node_attributes(B, dict(zip(B, 'YXX')), 'label')
    >>> is_label_isomorphic(A, B)
    False
    """
    if atol is not None:   # numpy would warn at a NaN and compare exactly
        atol = nonnegative_real('atol', atol)
    _check_same_kind(G1, G2)
    if G1.number_of_nodes() != G2.number_of_nodes() or \
            G1.number_of_edges() != G2.number_of_edges():
        return False
    try:
        l1 = [d[label] for _, d in G1.nodes(data=True)]
        l2 = [d[label] for _, d in G2.nodes(data=True)]
    except KeyError:
        raise InputError(f'every node needs a {label!r} attribute') from None
    if all(isinstance(x, str) for x in l1 + l2) and sorted(l1) != sorted(l2):
        return False  # cheap necessary condition for discrete labels
    return nx.is_isomorphic(G1, G2, node_match=_label_match(label, atol))


def structure_isomorphic(G1: nx.Graph, G2: nx.Graph) -> bool:
    """Whether two graphs are isomorphic, ignoring labels.

    Parameters
    ----------
    G1, G2 : networkx.Graph
        Graphs.

    Returns
    -------
    bool
        ``networkx.is_isomorphic(G1, G2)``.

    Raises
    ------
    InputError
        If a graph is not a networkx graph, or one is directed and the other not.
    """
    _check_same_kind(G1, G2)
    return nx.is_isomorphic(G1, G2)
