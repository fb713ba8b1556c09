"""Helpers that the filter (filter.py), the refinement (refine.py) and induce.py share.

The checks of the log target's parameters and of a history, the conversion of an
assignment to an integer walk, the walk term's ``log deg`` lookup and the growth of the
per-vertex arrays. They have a module of their own because filter.py imports refine.py
(:meth:`ParticleFilter.best` refines), so neither can hold what both need.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np

from topomap_ros.core._args import history_list, positive_real, real
from topomap_ros.core.bounds import MAX_SIGMA, MAX_WEIGHT, MIN_SIGMA
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_n
from topomap_ros.core.particle_filter.spaces import _check_magnitude, default_space, label_features


SeedLike = int | np.random.Generator | None


_LOG_DEG = np.log(np.maximum(np.arange(64), 1))


def _log_deg(size: int) -> np.ndarray:
    """``log(max(d, 1))`` for the integer degrees d = 0 .. at least ``size - 1``.

    The walk term's ``dep * log(deg)`` (0 where dep = 0, where deg may be 0) by
    lookup: the filter and the local search evaluate it for every child and candidate
    move, where ufunc calls on a few elements cost more than the arithmetic.
    """
    global _LOG_DEG
    if len(_LOG_DEG) < size:
        _LOG_DEG = np.log(np.maximum(np.arange(2 * size), 1))
    return _LOG_DEG


def _grow(arr: np.ndarray, cap: int, axes: tuple[int, ...]) -> np.ndarray:
    pad = [(0, 0)] * arr.ndim
    for a in axes:
        pad[a] = (0, max(0, cap - arr.shape[a]))
    return np.pad(arr, pad)


def _walk_of_assignment(assignment: Sequence[Hashable], steps: int) -> list[int]:
    """Vertex ids (any hashables) renumbered in order of first use, checked as a walk."""
    a = history_list(assignment, 'the assignment', 'vertices')
    if len(a) != steps:
        raise InputError(f'assignment has {len(a)} steps, history {steps}')
    relabel: dict[Hashable, int] = {}
    try:
        seq = [relabel.setdefault(v, len(relabel)) for v in a]
    except TypeError:
        raise InputError('assignment ids must be hashable') from None
    for i in range(1, len(seq)):
        if seq[i] == seq[i - 1]:     # a map has no self-loops: every step moves
            raise InputError(f'assignment stays at vertex {a[i]!r} at step {i}')
    return seq


def _check_target(psi: Any, sigma_l: Any, walk_weight: Any, edge_cost: Any
                  ) -> tuple[float, float, float, float]:
    """Validated (psi, sigma_l, walk_weight, edge_cost) of the log target (None edge cost: 0)."""
    ec = 0.0 if edge_cost is None else edge_cost
    checks = ((psi, lambda v: 0 < v <= 1, 'psi must be in (0, 1]'),
              (sigma_l, lambda v: MIN_SIGMA <= v <= MAX_SIGMA,
               f'sigma_l must be in [{MIN_SIGMA:g}, {MAX_SIGMA:g}]'),
              (walk_weight, lambda v: 0 <= v <= MAX_WEIGHT,
               f'walk_weight must be in [0, {MAX_WEIGHT:g}]'),
              (ec, lambda v: 0 <= v <= MAX_WEIGHT, f'edge_cost must be in [0, {MAX_WEIGHT:g}]'))
    out = []
    for value, ok, what in checks:
        try:
            good = ok(float(value))
        except (TypeError, ValueError):
            good = False
        if not good:
            raise InputError(f'{what}, got {value!r}')
        out.append(float(value))
    return out[0], out[1], out[2], out[3]


def _check_sigma_c(sigma_c: Any) -> float | None:
    """The consistency sigma in use: None (term off; also for infinity) or a float."""
    if sigma_c is None:
        return None
    v = real('sigma_c', sigma_c)
    if not (MIN_SIGMA <= v <= MAX_SIGMA or v == math.inf):
        raise InputError(f'sigma_c must be in [{MIN_SIGMA:g}, {MAX_SIGMA:g}] (or None), '
                         f'got {sigma_c!r}')
    return None if math.isinf(v) else v


def _check_gram(weight: Any, n: Any, scale: Any) -> tuple[float, int, float]:
    """Validated (gram_weight, gram_n, gram_scale) of the unseen-gram term."""
    weight = 0.0 if weight is None else real('gram_weight', weight)
    if not (0 <= weight <= MAX_WEIGHT):
        raise InputError(f'gram_weight must be in [0, {MAX_WEIGHT:g}], got {weight}')
    return weight, check_n(n), positive_real('gram_scale', scale)



def _check_iters(iters: Any) -> int:
    if isinstance(iters, bool) or not isinstance(iters, (int, np.integer)) or iters < 0:
        raise InputError(f'search_iters must be a non-negative integer, got {iters!r}')
    return int(iters)


def _check_history(fingerprints: Any, space: Any) -> tuple[np.ndarray, Any]:
    try:
        arr = np.asarray(fingerprints, dtype=np.float64)
    except (TypeError, ValueError):     # numpy's message is three sentences on ragged rows
        raise InputError(f'fingerprints must be an array of numbers with rows of equal '
                         f'length, got {type(fingerprints).__name__}') from None
    if arr.ndim == 1 and arr.size and space is not None and space.dim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f'fingerprint history must be a non-empty (T, D) array, '
                         f'got shape {arr.shape}')
    if space is None:
        space = default_space(arr.shape[1])
    arr = space.validate(arr)
    # also for spaces whose validate does not bound the values
    _check_magnitude(arr, 'fingerprint', label_features(space))
    return arr, space
