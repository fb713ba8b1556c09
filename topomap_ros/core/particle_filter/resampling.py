"""Resampling of the K + 1 children per particle back to N particles (section 5.1.1).

:func:`optimal_resample` (the filter's default) is the stratified optimal resampling of
Fearnhead & Clifford (2003) for exhaustively enumerated discrete children,
:func:`systematic_resample` textbook systematic resampling. Both take log weights and a
generator and know nothing of particles, so they are tested on their own.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from topomap_ros.core._args import float_array, whole
from topomap_ros.core.errors import InputError


def normalise_log_weights(logw: np.ndarray) -> np.ndarray:
    """Normalised weights from log-weights with log-sum-exp; all -inf gives uniform.

    Parameters
    ----------
    logw : ndarray (M,)
        Unnormalised log-weights; ``-inf`` allowed. If any is ``+inf``, those share
        the whole weight equally.

    Returns
    -------
    ndarray (M,)
        Non-negative weights summing to 1.

    Raises
    ------
    InputError
        If ``logw`` is not numeric (text, bools), is empty or holds NaN.
    """
    logw = float_array('logw', logw, finite=False)
    if logw.size == 0:
        raise InputError('no weights to normalise')
    if np.any(np.isnan(logw)):
        raise InputError('log-weights hold NaN')
    top = np.max(logw)
    if not np.isfinite(top):  # every weight is zero (or +inf)
        if top > 0:
            w = (logw == np.inf).astype(float)
            return w / w.sum()
        return np.full(logw.size, 1.0 / logw.size)
    w = np.exp(logw - top)
    return w / w.sum()


def _cumulative(w: np.ndarray) -> np.ndarray:
    cs = np.cumsum(w)
    cs /= cs[-1]
    cs[-1] = 1.0  # round-off must not leave the last bin short of 1 (filterpy PR #186)
    return cs


def _one_per_child(logw: Any) -> np.ndarray:
    """``logw`` as float64 of shape (M,): a 2-D array would be resampled flattened, and
    its flat indices would not index the particles."""
    logw = float_array('logw', logw, finite=False)
    if logw.ndim != 1:
        raise InputError(f'logw must have shape (M,), got {logw.shape}')
    return logw


def _check_rng(rng: Any) -> None:
    if not callable(getattr(rng, 'random', None)):   # its .random() is what is used
        raise InputError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')


def systematic_resample(logw: np.ndarray, size: int, rng: np.random.Generator
                        ) -> np.ndarray:
    """Systematic (low-variance) resampling: indices of ``size`` draws.

    Parameters
    ----------
    logw : ndarray (M,)
        Log-weights (unnormalised; -inf allowed; all -inf resamples uniformly).
    size : int
        Number of draws.
    rng : numpy.random.Generator
        The filter's own generator (one uniform per call).

    Returns
    -------
    ndarray of int64 (size,)
        Sorted indices into ``logw``.

    Raises
    ------
    InputError
        As :func:`normalise_log_weights`, a ``logw`` that is not 1-D, a ``size`` that
        is not an integer >= 1, or an ``rng`` that is no numpy Generator.
    """
    size = whole('size', size)
    _check_rng(rng)
    return _systematic_draw(normalise_log_weights(_one_per_child(logw)), size, rng)


def _systematic_draw(w: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` indices into ``w`` (weights, any positive scale), drawn systematically."""
    cs = _cumulative(w)
    pos = (rng.random() + np.arange(count)) / count
    return np.minimum(np.searchsorted(cs, pos, side='right'), len(w) - 1)


def _thinned(keep: np.ndarray, keep_lw: np.ndarray, pick: np.ndarray, log_c: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """The kept children with their log-weights, then the drawn ones, each ``1 / c``."""
    pick = np.unique(pick)
    idx = np.concatenate([keep, pick])
    lw = np.concatenate([keep_lw, np.full(len(pick), -log_c)])
    lw -= np.logaddexp.reduce(lw)
    return idx, lw


#: :func:`optimal_resample` computes in linear space while every non-zero normalised
#: weight is at least ``size`` times this (then ``c <= 2^960``, and every weight is a
#: normal float64 with all its digits), else from the log-weights.
_LINEAR_MIN_WEIGHT = 2.0 ** -960


def optimal_resample(logw: np.ndarray, size: int, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Fearnhead-Clifford stratified optimal resampling to at most ``size`` particles.

    Children whose normalised weight q_i satisfies ``c q_i >= 1`` are kept with their
    weight; from the others ``size - kept`` are drawn by systematic sampling with
    spacing ``1 / c`` (so none twice), each with weight ``1 / c``; ``c`` solves
    ``sum_i min(1, c q_i) = size``. When at most ``size`` children have non-zero
    weight, all of them are kept with their weights. A child whose normalised weight
    underflows to 0 in float64 (below about ``e^-745``) has weight zero.

    Weights far below the largest (long histories, a tiny ``psi``) are handled in log
    space: there ``1 / tail`` would overflow and subnormal weights have lost digits
    (:func:`_optimal_resample_log`).

    Parameters
    ----------
    logw : ndarray (M,)
        Log-weights (unnormalised; -inf allowed; all -inf counts as uniform).
    size : int
        Largest number of children kept.
    rng : numpy.random.Generator
        The filter's own generator (at most one uniform per call).

    Returns
    -------
    idx : ndarray of int64
        Chosen children (distinct).
    logw_new : ndarray
        Their normalised log-weights (summing to 1 in linear space).

    Raises
    ------
    InputError
        As :func:`normalise_log_weights`, a ``logw`` that is not 1-D, a ``size`` that
        is not an integer >= 1, or an ``rng`` that is no numpy Generator.
    """
    size = whole('size', size)
    _check_rng(rng)
    logw = _one_per_child(logw)
    q = normalise_log_weights(logw)
    alive = np.flatnonzero(q > 0)
    qa = q[alive]
    if qa.min() < size * _LINEAR_MIN_WEIGHT:
        return _optimal_resample_log(logw, q, alive, size, rng)
    if len(alive) <= size:
        return alive, np.log(qa / qa.sum())
    order = alive[np.argsort(-qa, kind='stable')]
    qs = q[order]
    tail = np.cumsum(qs[::-1])[::-1]  # tail[k] = sum_{i >= k} qs[i]
    c = None
    for k in range(size):
        ck = (size - k) / tail[k]
        if ck * qs[k] < 1.0:
            c, kept = ck, k
            break
    if c is None:  # c q_k rounded to 1 at k = size - 1: the rest is below 1e-16 of q_k
        return order[:size], np.log(qs[:size] / qs[:size].sum())
    rest = np.sort(order[kept:])
    pick = rest[_systematic_draw(q[rest], size - kept, rng)]
    return _thinned(order[:kept], np.log(qs[:kept]), pick, math.log(c))


def _optimal_resample_log(logw: np.ndarray, q: np.ndarray, alive: np.ndarray, size: int,
                          rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """:func:`optimal_resample` from the log-weights, for weights of any magnitude.

    ``q = normalise_log_weights(logw)`` and ``alive`` are the children with ``q > 0``.
    Their log-weights are normalised by log-sum-exp (exact to rounding, also where
    ``q`` is subnormal), the tails ``sum_{i >= k} q_i`` are log-sum-exp accumulations,
    and child k (by decreasing weight) is the first one thinned when
    ``(size - k - 1) q_k < sum_{i > k} q_i`` (``c_k q_k < 1`` without the division
    that overflows, nor the cancellation of ``tail_k - q_k``); the systematic draw
    uses the thinned weights relative to their largest.
    """
    la = logw[alive]
    top = float(la.max())
    if math.isfinite(top):
        lq = la - (top + math.log(float(np.exp(la - top).sum())))
    else:  # all -inf (uniform) or +inf entries (equal shares): q is exact
        lq = np.log(q[alive])
    if len(alive) <= size:
        return alive, lq - np.logaddexp.reduce(lq)
    rank = np.argsort(-lq, kind='stable')
    order, lqs = alive[rank], lq[rank]
    log_tail = np.logaddexp.accumulate(lqs[::-1])[::-1]   # log sum_{i >= k} qs[i]
    with np.errstate(divide='ignore'):                     # log 0 = -inf at k = size - 1
        log_more = np.log(size - 1 - np.arange(size))
    kept = int(np.flatnonzero(log_more + lqs[:size] < log_tail[1:size + 1])[0])
    log_c = math.log(size - kept) - float(log_tail[kept])
    rest_rank = np.sort(rank[kept:])                       # the others, in child order
    lr = lq[rest_rank]
    pick = alive[rest_rank][_systematic_draw(np.exp(lr - lr.max()), size - kept, rng)]
    return _thinned(order[:kept], lqs[:kept], pick, log_c)
