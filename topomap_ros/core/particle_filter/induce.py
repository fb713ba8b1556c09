"""The filter as functions of a whole history: maps and scores.

:func:`induce_pf` (fingerprints; replay or online, optionally two passes and a
refinement), :func:`induce_pf_labels` (discrete labels) and :func:`map_score` (the log
target of a given assignment, e.g. the ground truth, to tell search failures from model
failures).
"""

from __future__ import annotations

import inspect
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np

from topomap_ros.core._args import flag, history_list
from topomap_ros.core.bounds import MAX_WHITEN_ROUNDS
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_n
from topomap_ros.core.particle_filter.spaces import DiscreteSpace, default_whiten_labels
from topomap_ros.core.particle_filter.common import (
    SeedLike, _check_history, _check_iters, _walk_of_assignment)
from topomap_ros.core.particle_filter.refine import REFINE_ITERS
from topomap_ros.core.particle_filter.filter import PFResult, ParticleFilter


def induce_pf(fingerprints: np.ndarray, n: int, *, mode: str = 'replay',
              particles: int = 10, seed: SeedLike = None, space: Any = None,
              refine: bool | None = None, cluster_starts: bool = False,
              **params: Any) -> PFResult:
    """Induce a topological map from a fingerprint history with the particle filter.

    Parameters
    ----------
    fingerprints : ndarray (T, D)
        The history.
    n : int
        Gram length (odd, >= 1).
    mode : {'replay', 'online'}
        'replay' (the paper's): Gamma = the n-grams of the whole history, then the
        history is replayed; 'online': Gamma grows with the history.
    particles : int
        N, the particles kept after resampling.
    seed : int, Generator or None
        Randomness of the filter (and of the iterated local search).
    space : fingerprint space, optional
        Inferred from D when omitted (:func:`default_space`).
    refine : bool, optional
        Improve the final particles by local search (module docstring). Default: on
        unless ``sigma_c`` is given (the local search does not evaluate the consistency
        term). Never with an ``initial_map``, even when asked for.
    cluster_starts : bool
        With ``refine``, also start the local search from Ward clusterings of the
        labels (as many clusters as the best particle has vertices, +-2), each decoded
        on its own map by the Viterbi move: starts that do not inherit the filter's
        early decisions. Off by default: on 20 colour traversals it raised the share of
        runs whose map scores at least as high as the truth from 13 to 17 but not the
        isomorphic count (1), at 2.5 times the cost.
    **params
        ``search_iters`` (int, default :data:`REFINE_ITERS` = 0): rounds of the
        iterated local search after the refinement (:func:`refine_assignment`),
        seeded from ``seed``; ``passes`` (1 or 2, module docstring); ``deep_search``
        (bool, default True: the look-ahead search with the unseen-gram term, module
        docstring); ``whiten_labels`` (int, default per kind: 1 for the colour and
        fused kinds, else 0 = off (:data:`WHITEN_LABELS`); at most
        :data:`~topomap_ros.core.bounds.MAX_WHITEN_ROUNDS` = 10): rounds of a hard-EM
        label metric after the refinement: the label features are whitened by the
        within-vertex covariance of the refined assignment (:func:`whitened_labels`)
        and the refinement runs again on them from that assignment (module
        docstring). The returned ``log_score`` is that map's score under the usual,
        isotropic label term. The rest are passed to :class:`ParticleFilter` (psi,
        sigma_l, sigma_c, walk_weight, gram_weight, gram_n, gram_scale, distance,
        resampling, prune, initial_map).

    Returns
    -------
    PFResult
        With ``assignment`` (map vertex of every step) and ``consistency`` (Hausdorff
        distance of the map's n-grams to the history's).

    Raises
    ------
    InputError
        Bad history (empty, NaN, wrong length, values beyond :data:`MAX_MAGNITUDE`),
        bad n, T < n, bad mode, a ``space`` that is no fingerprint space, ``refine`` or
        ``cluster_starts`` not a bool, or a bad or unknown parameter.

    Examples
    --------
    >>> x = np.array([[1.2], [2.1], [1.2], [2.1], [1.2]])
    >>> r = induce_pf(x, 1, seed=0)
    >>> r.graph.number_of_nodes()
    2
    """
    n = check_n(n)
    if mode not in ('replay', 'online'):
        raise InputError(f"mode must be 'replay' or 'online', got {mode!r}")
    if space is not None and not (hasattr(space, 'validate') and hasattr(space, 'dim')):
        raise InputError(f'space must be a fingerprint space (DiscreteSpace, VectorSpace, '
                         f'FingerprintSpace, ...), got {type(space).__name__}')
    flag('refine', refine, none=True)
    flag('cluster_starts', cluster_starts)
    _check_params(params)
    arr, space = _check_history(fingerprints, space)
    if len(arr) < n:
        raise InputError(f'history of length {len(arr)} is shorter than n={n}')
    params.setdefault('track_consistency', False)
    passes = params.pop('passes', 1)
    deep_search = flag('deep_search', params.pop('deep_search', True))
    search_iters = _check_iters(params.pop('search_iters', REFINE_ITERS))
    whiten = params.pop('whiten_labels', None)
    if whiten is None:
        whiten = default_whiten_labels(space)
    if isinstance(whiten, (bool, np.bool_)) or not isinstance(whiten, (int, np.integer)) \
            or not 0 <= whiten <= MAX_WHITEN_ROUNDS:
        raise InputError(f'whiten_labels must be an integer in 0..{MAX_WHITEN_ROUNDS}, '
                         f'got {whiten!r}')
    if passes not in (1, 2):
        raise InputError(f'passes must be 1 or 2, got {passes!r}')
    pf = ParticleFilter(space, n=n, particles=particles, seed=seed,
                        gamma_env=arr if mode == 'replay' else None, **params)
    pf.refine_iters = search_iters
    pf.deep_search = bool(deep_search)
    for x in arr:
        pf.update(x)
    if refine is None:
        refine = params.get('sigma_c') is None
    refine = bool(refine) and params.get('initial_map') is None
    if not refine:
        return pf.best()
    extra = _cluster_starts(pf, arr) if cluster_starts else []
    if passes == 2:  # the same filter on the reversed history (a random walk reversed
        # is a random walk of the same graph); its particles, reversed, are extra starts
        back = ParticleFilter(space, n=n, particles=particles, seed=seed,
                              gamma_env=arr[::-1] if mode == 'replay' else None, **params)
        for x in arr[::-1]:
            back.update(x)
        for a in back.final_particles[:pf.refine_starts]:
            rev = a[::-1]
            relabel: dict[int, int] = {}
            extra.append([relabel.setdefault(v, len(relabel)) for v in rev])
    return pf._refined(extra, whiten_rounds=int(whiten))


def _cluster_starts(pf: ParticleFilter, arr: np.ndarray) -> list[list[int]]:
    """Ward clusterings of the label features as extra local-search starts."""
    from scipy.cluster.hierarchy import fcluster, linkage  # noqa: PLC0415
    xs = pf._phi(arr)
    if len(xs) < 3:
        return []
    Z = linkage(xs, method='ward')
    k0 = pf._best_particle().k
    out = []
    for k in range(max(2, k0 - 2), k0 + 3):
        lab = fcluster(Z, k, criterion='maxclust') - 1
        cent = np.stack([xs[lab == c].mean(axis=0) for c in range(lab.max() + 1)])
        a = lab.copy()
        for t in range(1, len(a)):  # no self-loops: move to the nearest other cluster
            if a[t] == a[t - 1]:
                d = ((cent - xs[t]) ** 2).sum(axis=1)
                d[a[t - 1]] = np.inf
                if t + 1 < len(a):
                    d[a[t + 1]] = np.inf
                a[t] = int(np.argmin(d))
        relabel: dict[int, int] = {}
        out.append([relabel.setdefault(int(v), len(relabel)) for v in a])
    return out


#: The keywords of induce_pf's ``**params`` that it reads itself, not ParticleFilter.
_OWN_PARAMS = ('passes', 'deep_search', 'search_iters', 'whiten_labels')


def _check_params(params: dict[str, Any]) -> None:
    """InputError for a keyword neither induce_pf nor :class:`ParticleFilter` takes
    (Python's TypeError would name ``ParticleFilter.__init__``, not what was called)."""
    taken = [p for p in inspect.signature(ParticleFilter).parameters
             if p not in ('space', 'n', 'particles', 'seed', 'gamma_env')]
    unknown = sorted(set(params) - set(taken) - set(_OWN_PARAMS))
    if unknown:
        raise InputError(f'unknown parameter(s) {", ".join(unknown)}; known: '
                         f'{", ".join(sorted(taken + list(_OWN_PARAMS)))}')


def induce_pf_labels(history: Sequence[Hashable], n: int, *, mode: str = 'replay',
                     particles: int = 10, seed: SeedLike = None, **params: Any) -> PFResult:
    """The particle filter on a discrete, noise-free label history (sanity run).

    Labels become one-hot fingerprints of a :class:`DiscreteSpace`; the returned map's
    ``label`` is the most frequent label of each vertex.

    Parameters
    ----------
    history : sequence of hashable
        The label history.
    n : int
        Gram length (odd, >= 1).
    mode, particles, seed, **params
        As for :func:`induce_pf`.

    Returns
    -------
    PFResult
        As :func:`induce_pf`; every vertex also has ``label_vector`` (the label
        frequencies).

    Raises
    ------
    InputError
        On a history that is not a sequence (None, a number, a set), an empty one, a
        ``space`` among ``params``, and as :func:`induce_pf`.
    """
    hist = history_list(history)
    if not hist:
        raise InputError('label history is empty')
    try:
        labels = set(hist)
    except TypeError as err:
        raise InputError(f'labels must be hashable: {err}') from None
    if 'space' in params:
        raise InputError('induce_pf_labels makes the DiscreteSpace of the history\'s labels '
                         'itself: space is not a parameter of it')
    space = DiscreteSpace(sorted(labels, key=str))
    return induce_pf(space.encode(hist), n, mode=mode, particles=particles, seed=seed,
                     space=space, **params)


def map_score(assignment: Sequence[Hashable], fingerprints: np.ndarray, n: int, *,
              space: Any = None, mode: str = 'replay', **params: Any) -> dict[str, float]:
    """Score a given assignment (e.g. the ground truth) with the filter's own log target.

    The result's ``log_score`` is directly comparable with :attr:`PFResult.log_score`
    of a refined run with the same parameters (an unrefined result leaves out the
    unseen-gram term, which is in ``grams`` here): a filter map scoring below the truth
    is a search failure, above it a model failure.

    Parameters
    ----------
    assignment : sequence of hashable
        The map vertex of every step (any ids).
    fingerprints : ndarray (T, D)
        The history.
    n : int
        Gram length (odd, >= 1).
    space : fingerprint space, optional
        Inferred from D when omitted (:func:`default_space`).
    mode : {'replay', 'online'}
        Which grams the Hausdorff distance uses; for the whole history both give the
        history's n-grams.
    **params
        ``psi``, ``sigma_l``, ``sigma_c``, ``walk_weight``, ``edge_cost``,
        ``distance``, ``gram_weight``, ``gram_n``, ``gram_scale``, ``too_many_walks``
        as for :class:`ParticleFilter`; other keys are ignored.

    Returns
    -------
    dict
        ``log_score``, ``label``, ``prior``, ``walk``, ``edges`` (edge prior),
        ``grams`` (unseen-gram term; 0 when ``gram_weight`` is 0), ``consistency_term``,
        ``hausdorff``, ``n_vertices``.

    Raises
    ------
    InputError
        Bad history, length mismatch, an assignment that stays at a vertex, a bad
        ``n`` (in replay mode also ``T < n``), a ``mode`` other than 'replay' or
        'online', or bad parameters.
    """
    if mode not in ('replay', 'online'):
        raise InputError(f"mode must be 'replay' or 'online', got {mode!r}")
    arr, space = _check_history(fingerprints, space)
    seq = _walk_of_assignment(assignment, len(arr))
    params = {k: v for k, v in params.items()
              if k in ('psi', 'sigma_l', 'sigma_c', 'walk_weight', 'edge_cost', 'distance',
                       'gram_weight', 'gram_n', 'gram_scale', 'too_many_walks')}
    pf = ParticleFilter(space, n=n, particles=1, seed=0, track_consistency=True,
                        gamma_env=arr if mode == 'replay' else None, **params)
    pf._hist = arr.copy()
    pf._t = len(arr)
    if mode == 'online' and len(arr) >= n:
        pf._ngram = pf._gram_cap = len(arr) - n + 1     # the windows of _hist
    p = pf._replay_assignment(seq)
    walk = pf._walk_term(p)
    prior = p.nnew * pf._log_psi
    label = -float(p.ss[:p.k].sum()) * pf._inv_var
    cons = p.cons
    edges = -pf.edge_cost * 0.5 * float(p.deg[:p.k].sum())
    grams = pf._gram_of(p)
    return dict(log_score=label + prior + walk + edges + cons + grams, label=label,
                prior=prior, walk=walk, edges=edges, grams=grams, consistency_term=cons,
                hausdorff=p.dh, n_vertices=p.k)
