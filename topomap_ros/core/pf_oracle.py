"""An oracle for the particle-filter experiments: Viterbi decoding with the true graph.

The oracle knows what no mapping method knows: the environment graph and the noise model
of the fingerprints. It decodes the most likely place sequence of a fingerprint history
with the Viterbi algorithm on a hidden Markov model over the places: uniform transitions
to the neighbours of the current place (the random traversal of the paper's simulation,
section 5.2.2), uniform start, and an emission density per place fitted to the database
recordings of that place. Its share of steps assigned to the right place is a
reference for the partition accuracy a method can hope for from the same fingerprints,
not a bound: the most likely path does not maximise the number of right steps, and the
fitted densities only approximate how the fingerprints are drawn (the experiments' CSVs
hold a few traversals where the filter does better).

Emission models (:func:`fit_emissions`):

* ``'gaussian'`` (default): per place a Gaussian with the place's mean and an isotropic
  variance (the mean squared distance of its recordings to their mean, per component,
  floored), on the fingerprint scaled by :func:`~topomap_ros.core.particle_filter.label_scales`;
  for sonar this is Table 2's mean and variance.
* ``'kde'``: a Gaussian kernel density over the place's recordings with bandwidth
  ``bandwidth`` (in scaled units); with a small bandwidth it degenerates to looking the
  recording up, which is why it is not the default.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence

import networkx as nx
import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.special import logsumexp

from topomap_ros.core._args import float_array, graph, history_list
from topomap_ros.core.errors import InputError

__all__ = ['Emissions', 'fit_emissions', 'viterbi', 'forward_log_likelihood',
           'vertex_matching', 'partition_accuracy', 'visited_subgraph']


class Emissions:
    """Log emission densities of the places (see :func:`fit_emissions`).

    Parameters
    ----------
    places : list
        Place ids, in column order.
    means : ndarray (P, D)
        Mean recording of every place (scaled units).
    variances : ndarray (P,)
        Isotropic variance of every place (scaled units, per component).
    scales : ndarray (D,)
        Per-component divisor applied to observations.
    kde : list of ndarray (k, D), optional
        Scaled recordings per place; given, the density is a Gaussian KDE instead of
        the Gaussian of ``means`` / ``variances``.
    bandwidth : float
        KDE bandwidth (scaled units); only used with ``kde``.
    """

    def __init__(self, places: list[Hashable], means: np.ndarray, variances: np.ndarray,
                 scales: np.ndarray, kde: list[np.ndarray] | None = None,
                 bandwidth: float = 0.0) -> None:
        self.places = places
        self.means = means
        self.variances = variances
        self.scales = scales
        self.kde = kde
        self.bandwidth = bandwidth

    def log_density(self, X: np.ndarray) -> np.ndarray:
        """(T, P) log density of every observation under every place.

        Parameters
        ----------
        X : ndarray (T, D)
            Observations (unscaled).

        Returns
        -------
        ndarray (T, P)
            Columns in ``places`` order.

        Raises
        ------
        InputError
            If ``X`` is not (T, D) with the database's D, or holds NaN or infinity.
        """
        X = float_array('observations', X)
        D = self.means.shape[1]
        if X.ndim != 2 or X.shape[1] != D:
            raise InputError(f'observations must be (T, {D}), got shape {X.shape}')
        Xs = X / self.scales
        if self.kde is None:
            out = np.empty((len(Xs), len(self.places)))
            for j in range(len(self.places)):
                d2 = ((Xs - self.means[j]) ** 2).sum(axis=1)
                v = self.variances[j]
                out[:, j] = -0.5 * d2 / v - 0.5 * D * math.log(2 * math.pi * v)
            return out
        h2 = self.bandwidth ** 2
        out = np.empty((len(Xs), len(self.places)))
        for j, R in enumerate(self.kde):
            d2 = ((Xs[:, None, :] - R[None, :, :]) ** 2).sum(axis=2)
            out[:, j] = (logsumexp(-0.5 * d2 / h2, axis=1) - math.log(len(R))
                         - 0.5 * D * math.log(2 * math.pi * h2))
        return out


def fit_emissions(database: Mapping[Hashable, np.ndarray], *, scales: np.ndarray | None = None,
                  model: str = 'gaussian', bandwidth: float = 0.5,
                  min_variance: float = 1e-4) -> Emissions:
    """Fit the oracle's emission model to a database ``{place: (k, D) recordings}``.

    Parameters
    ----------
    database : mapping
        Recordings per place (e.g. ``wean_hall.database(kind)``).
    scales : ndarray (D,), optional
        Per-component divisor (default 1).
    model : {'gaussian', 'kde'}
        Emission model (module docstring).
    bandwidth : float
        KDE bandwidth in scaled units.
    min_variance : float
        Floor of the per-component variance (scaled units).

    Returns
    -------
    Emissions
        Places in the order of ``database``. The variance is the mean squared
        distance of a place's recordings to their mean per component, with Bessel's
        correction ``k / (k - 1)``, floored at ``min_variance``.

    Raises
    ------
    InputError
        On a database that is no mapping or is empty, a place without recordings,
        places of different D,
        non-finite recordings, ``min_variance`` <= 0, scales that are not D positive
        numbers, an unknown ``model`` or (for ``'kde'``) a bandwidth that is not
        positive.
    """
    if not isinstance(database, Mapping):
        raise InputError(f'database must be a mapping of place to recordings, '
                         f'got {type(database).__name__}')
    places = list(database)
    if not places:
        raise InputError('empty database')
    recs = [np.atleast_2d(np.asarray(database[p], float)) for p in places]
    dim = recs[0].shape[1]
    for p, r in zip(places, recs):
        if r.ndim != 2 or len(r) == 0 or r.shape[1] != dim:
            raise InputError(f'place {p!r}: recordings must be (k >= 1, {dim}), got '
                             f'shape {r.shape}')
        if not np.isfinite(r).all():
            raise InputError(f'place {p!r}: recordings hold NaN or infinity')
    if not min_variance > 0:
        raise InputError(f'min_variance must be > 0, got {min_variance}')
    sc = np.ones(dim) if scales is None else np.asarray(scales, float)
    if sc.shape != (dim,) or not (np.isfinite(sc).all() and (sc > 0).all()):
        raise InputError(f'scales must be {dim} positive numbers, got shape {sc.shape}')
    recs = [r / sc for r in recs]
    means = np.stack([r.mean(axis=0) for r in recs])
    var = np.array([max(min_variance, float(((r - r.mean(0)) ** 2).sum(1).mean()) / dim
                        * len(r) / max(len(r) - 1, 1)) for r in recs])
    if model == 'gaussian':
        return Emissions(places, means, var, sc)
    if model == 'kde':
        if not bandwidth > 0:
            raise InputError(f'bandwidth must be > 0, got {bandwidth}')
        return Emissions(places, means, var, sc, kde=recs, bandwidth=float(bandwidth))
    raise InputError(f"model must be 'gaussian' or 'kde', got {model!r}")


def _hmm(G: nx.Graph, log_emission: np.ndarray, places: Sequence[Hashable] | None
         ) -> tuple[list, np.ndarray, np.ndarray]:
    """(place order, checked emissions (T, P), log transitions (P, P)) of the random walk."""
    order = list(graph('G', G).nodes) if places is None else list(places)
    missing = [v for v in order if v not in G]
    if missing:
        raise InputError(f'places {missing!r} are not vertices of the graph')
    idx = {v: i for i, v in enumerate(order)}
    if len(idx) != len(order):
        raise InputError('places must not repeat')
    P = len(order)
    E = float_array('log_emission', log_emission, finite=False)
    if E.ndim != 2 or E.shape[1] != P or len(E) == 0:
        raise InputError(f'log_emission must be (T, {P}), got {E.shape}')
    if np.isnan(E).any():      # -inf is a log density of 0; NaN is no density at all
        raise InputError('log_emission holds NaN')
    logA = np.full((P, P), -np.inf)
    for v in order:
        nb = [idx[w] for w in G.adj[v] if w in idx and w != v]
        if nb:
            logA[idx[v], nb] = -math.log(len(nb))
    return order, E, logA


def forward_log_likelihood(G: nx.Graph, log_emission: np.ndarray,
                           places: Sequence[Hashable] | None = None) -> float:
    """Log likelihood of an observation sequence under the random walk on ``G``.

    The model of :func:`viterbi` (uniform start, uniform moves to the neighbours, one
    emission column per vertex), summed over all walks with the forward algorithm
    instead of maximised. With ``G`` a candidate map and each vertex given the emission
    density of the place it stands for, it says how well the map explains the
    fingerprints under the true noise model.

    Parameters
    ----------
    G, log_emission, places
        As for :func:`viterbi`: the graph walked on, the (T, P) log density of each
        observation under each of its vertices, and their column order.

    Returns
    -------
    float
        ``log p(x_1 .. x_T)``; ``-inf`` if no walk explains the observations.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph, ``log_emission`` is not (T, P) with T >= 1 and
        P = ``len(places)`` or holds NaN, or a place is not a vertex of ``G``.
    """
    order, E, logA = _hmm(G, log_emission, places)
    alpha = E[0] - math.log(len(order))
    for t in range(1, len(E)):
        alpha = logsumexp(alpha[:, None] + logA, axis=0) + E[t]
    return float(logsumexp(alpha))


def viterbi(G: nx.Graph, log_emission: np.ndarray, places: Sequence[Hashable] | None = None
            ) -> list:
    """Most likely place sequence of an HMM with uniform moves to neighbours.

    Parameters
    ----------
    G : networkx.Graph
        The true environment graph.
    log_emission : ndarray (T, P)
        Log density of each observation under each place (columns in ``places`` order).
    places : sequence, optional
        Column order (default ``list(G.nodes)``).

    Returns
    -------
    list
        The decoded place of every step.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph, ``log_emission`` is not (T, P) with T >= 1 and
        P = ``len(places)`` or holds NaN, a place is not a vertex of ``G``, or no walk on
        ``G`` explains the observations (every path has probability 0).
    """
    order, E, logA = _hmm(G, log_emission, places)
    P = len(order)
    delta = E[0] - math.log(P)
    back = np.zeros((len(E), P), dtype=np.int64)
    for t in range(1, len(E)):
        scores = delta[:, None] + logA
        back[t] = np.argmax(scores, axis=0)
        delta = scores[back[t], np.arange(P)] + E[t]
    if not np.isfinite(delta).any():        # argmax would pick a path that is no walk
        raise InputError('no walk on the graph explains the observations')
    path = [int(np.argmax(delta))]
    for t in range(len(E) - 1, 0, -1):
        path.append(int(back[t, path[-1]]))
    return [order[i] for i in reversed(path)]


def _steps(truth: Sequence[Hashable], assignment: Sequence[Hashable]
           ) -> tuple[list[Hashable], list[Hashable]]:
    """The two sequences as lists; InputError unless non-empty and of equal length."""
    truth = history_list(truth, 'truth', 'places')
    assignment = history_list(assignment, 'the assignment', 'vertices')
    if len(truth) != len(assignment) or not truth:
        raise InputError('truth and assignment must be non-empty and of equal length')
    for name, steps in (('truth', truth), ('assignment', assignment)):
        try:
            set(steps)
        except TypeError as exc:
            raise InputError(f'{name} holds an unhashable entry: {exc}') from None
    return truth, assignment


def vertex_matching(truth: Sequence[Hashable], assignment: Sequence[Hashable]
                    ) -> dict[Hashable, Hashable]:
    """The one-to-one map vertex -> true place pairing with the most agreeing steps.

    A step agrees with a pair when the walk was at the pair's place and the map put it
    at the pair's vertex. The matching maximises the agreeing steps (Hungarian algorithm,
    ``scipy.optimize.linear_sum_assignment``, on the place x vertex contingency table).
    A vertex that shares no step with the place it would get is left unmatched, so when
    places and vertices differ in number (a place split into two vertices, two places
    merged into one) the surplus ones are missing from the result.

    Of equally good matchings the one whose pairs agree first wins: the smallest sum,
    over its pairs, of the rank of the step on which each first agrees. The result thus
    depends on the two sequences only, not on the ids' values or types: relabelling the
    vertices relabels the matching.

    Parameters
    ----------
    truth : sequence
        True place of every step (any hashable ids).
    assignment : sequence
        Map vertex of every step (any hashable ids).

    Returns
    -------
    dict
        Map vertex -> its true place, for the matched vertices (in order of first visit).

    Raises
    ------
    InputError
        If the sequences are not sequences (None, a set), are empty or of different
        lengths, or hold an unhashable entry.

    See Also
    --------
    partition_accuracy : the share of steps this matching gets right.

    Examples
    --------
    >>> vertex_matching([0, 0, 1, 1], ['b', 'b', 'a', 'a'])
    {'b': 0, 'a': 1}
    >>> vertex_matching([0, 0, 0, 0], ['x', 'x', 'y', 'y'])    # a split: a tie, x came first
    {'x': 0}
    >>> vertex_matching([0, 0, 1, 1], ['m', 'm', 'm', 'm'])    # a merge
    {'m': 0}
    """
    truth, assignment = _steps(truth, assignment)
    places = list(dict.fromkeys(truth))
    verts = list(dict.fromkeys(assignment))
    ti = {v: i for i, v in enumerate(places)}
    ai = {v: i for i, v in enumerate(verts)}
    rows = np.fromiter((ti[t] for t in truth), np.intp, len(truth))
    cols = np.fromiter((ai[a] for a in assignment), np.intp, len(assignment))
    C = np.zeros((len(places), len(verts)))
    np.add.at(C, (rows, cols), 1)
    # the rank of each pair's first agreeing step breaks ties; it is scaled below the
    # unit of agreement (W > any sum of k ranks), exact while L * W fits a float's mantissa
    cell = rows * len(verts) + cols
    _, first = np.unique(cell, return_index=True)
    rank = np.zeros(C.size)
    rank[cell[np.sort(first)]] = np.arange(first.size)
    k = min(C.shape)
    W = float(k * first.size + 1)
    cost = -C * W + rank.reshape(C.shape) if len(truth) * W < 2.0 ** 52 else -C
    r, c = linear_sum_assignment(cost)
    pairs = sorted((j, i) for i, j in zip(r, c) if C[i, j] > 0)
    return {verts[j]: places[i] for j, i in pairs}


def partition_accuracy(truth: Sequence[Hashable], assignment: Sequence[Hashable], *,
                       matching: Mapping[Hashable, Hashable] | None = None) -> float:
    """Share of steps assigned to the right place under the best vertex-place matching.

    The matching is :func:`vertex_matching`'s (it maximises the matched counts of the
    contingency table); steps at unmatched vertices count as wrong.

    Parameters
    ----------
    truth : sequence
        True place of every step.
    assignment : sequence
        Map vertex of every step (any hashable ids).
    matching : mapping, optional
        ``vertex_matching(truth, assignment)`` when the caller has it already (it is not
        computed again, nor checked); by default it is computed.

    Returns
    -------
    float
        In ``[0, 1]``.

    Raises
    ------
    InputError
        If the sequences are not sequences (None, a set), are empty or of different
        lengths, or hold an unhashable entry.
    """
    truth, assignment = _steps(truth, assignment)
    if matching is None:
        matching = vertex_matching(truth, assignment)
    right = sum(1 for t, a in zip(truth, assignment) if a in matching and matching[a] == t)
    return right / len(truth)


def visited_subgraph(G: nx.Graph, walk: Sequence[Hashable]) -> nx.Graph:
    """The part of ``G`` a walk used: its places and the corridors it traversed.

    This is what a map of the walk's observations can be compared with: places never
    visited and corridors never walked leave no trace in the observations.

    Parameters
    ----------
    G : networkx.Graph
        The true environment graph.
    walk : sequence
        Place of every step; a step that stays at its place adds no edge (no self-loop).
        Consecutive places are not checked for adjacency in ``G``.

    Returns
    -------
    networkx.Graph
        The visited places with their attributes in ``G`` (in order of first visit) and
        an edge for every move between two different places.

    Raises
    ------
    InputError
        If ``G`` is not a networkx graph, ``walk`` is not a sequence, or a place of the
        walk is not a node of ``G``.

    Examples
    --------
    >>> H = visited_subgraph(nx.cycle_graph(4), [0, 1, 1, 2, 1])
    >>> sorted(H.nodes), sorted(H.edges)
    ([0, 1, 2], [(0, 1), (1, 2)])
    """
    graph('G', G)
    walk = history_list(walk, 'the walk', 'places')
    missing = next((p for p in walk if p not in G), None)
    if missing is not None:
        raise InputError(f'place {missing!r} of the walk is not a node of the graph')
    H: nx.Graph = nx.Graph()
    H.add_nodes_from((p, G.nodes[p]) for p in dict.fromkeys(walk))
    H.add_edges_from((a, b) for a, b in zip(walk, walk[1:]) if a != b)
    return H
