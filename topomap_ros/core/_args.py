"""Checks of arguments the core's modules share: seeds, whole numbers, real numbers,
numeric arrays and discrete labels.

Each gives the clear :class:`InputError` the core promises where numpy or Python would
raise their own TypeError or ValueError, or silently truncate (``int(2.7)``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence, Set as AbstractSet
from numbers import Integral, Real
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core.errors import InputError

__all__ = ['make_rng', 'whole', 'real', 'positive_real', 'nonnegative_real', 'float_array',
           'refuse_non_numbers', 'fingerprint_array', 'no_nan_labels', 'graph',
           'history_list', 'flag']


def make_rng(seed: Any) -> np.random.Generator:
    """``numpy.random.default_rng(seed)`` for the seeds the core documents.

    Parameters
    ----------
    seed : None, int >= 0, sequence of int >= 0, SeedSequence, BitGenerator or Generator
        None draws fresh entropy; a Generator is used as it is.

    Returns
    -------
    numpy.random.Generator

    Raises
    ------
    InputError
        For anything else (a float, a negative integer, a bool, a string), which numpy
        would refuse with its own TypeError or ValueError.
    """
    if seed is None or isinstance(seed, (np.random.Generator, np.random.BitGenerator,
                                         np.random.SeedSequence)):
        return np.random.default_rng(seed)
    ints = list(seed) if isinstance(seed, Sequence) and not isinstance(seed, str) else [seed]
    if ints and all(isinstance(x, Integral) and not isinstance(x, bool) and int(x) >= 0
                    for x in ints):
        return np.random.default_rng(seed)
    raise InputError(f'seed must be None, an integer >= 0 or a numpy Generator, '
                     f'got {seed!r}')


def whole(name: str, value: Any, lo: int | None = 1) -> int:
    """``value`` as an int (>= ``lo`` unless None); InputError for a float, bool or less.

    Parameters
    ----------
    name : str
        How the message names the argument.
    value : object
        The argument.
    lo : int or None
        Smallest value allowed; None: any integer.

    Returns
    -------
    int

    Raises
    ------
    InputError
        If ``value`` is not an integer (numpy integers count) or is below ``lo``.
    """
    if isinstance(value, bool) or not isinstance(value, Integral) or \
            (lo is not None and value < lo):
        bound = '' if lo is None else f' >= {lo}'
        raise InputError(f'{name} must be an integer{bound}, got {value!r}')
    return int(value)


def real(name: str, value: Any, *, finite: bool = False) -> float:
    """``value`` as a float (numpy numbers count); InputError for a non-number.

    A string, None or a bool is refused; with ``finite`` so are NaN and infinity.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InputError(f'{name} must be a number, got {value!r}')
    v = float(value)
    if finite and not math.isfinite(v):
        raise InputError(f'{name} must be finite, got {value!r}')
    return v


def _signed(name: str, value: Any, strict: bool, finite: bool) -> float:
    v = real(name, value)
    # written so that NaN fails both comparisons
    if not ((v > 0 if strict else v >= 0) and (math.isfinite(v) or not finite)):
        raise InputError(f'{name} must be {"positive" if strict else ">= 0"}'
                         f'{" and finite" if finite else ""}, got {value!r}')
    return v


def positive_real(name: str, value: Any, *, finite: bool = True) -> float:
    """:func:`real`, and > 0 (and finite unless ``finite=False``)."""
    return _signed(name, value, True, finite)


def nonnegative_real(name: str, value: Any, *, finite: bool = True) -> float:
    """:func:`real`, and >= 0 (and finite unless ``finite=False``); NaN is refused."""
    return _signed(name, value, False, finite)


def refuse_non_numbers(name: str, value: Any) -> None:
    """Refuse what numpy would turn into floats without being numbers.

    ``np.asarray(['1.0'], float)`` reads the text, ``[True]`` reads as 1.0 and a masked
    array gives its hidden data.

    Raises
    ------
    InputError
        For text or bool values, or a masked array with a masked entry.
    """
    if np.ma.isMaskedArray(value) and np.ma.getmaskarray(value).any():
        raise InputError(f'{name} has masked values')
    try:
        dtype = np.asarray(value).dtype
    except (TypeError, ValueError):   # ragged: the conversion to float says so
        return
    if dtype.kind in 'bUSV':
        raise InputError(f'{name} is not numeric (values of type {dtype}): expected an '
                         f'array of numbers')
    if dtype.kind == 'O' or isinstance(value, (list, tuple)):
        # numpy reads text in an object array, and a bool among floats, as numbers
        try:
            kinds = set(map(type, np.asarray(value, dtype=object).ravel().tolist()))
        except (TypeError, ValueError):
            return
        bad = sorted(t.__name__ for t in kinds
                     if issubclass(t, (bool, np.bool_, str, bytes, type(None))))
        if bad:
            raise InputError(f'{name} is not numeric (values of type {", ".join(bad)}): '
                             f'expected an array of numbers')


def float_array(name: str, value: Any, *, finite: bool = True) -> np.ndarray:
    """``value`` as a float64 array; InputError where numpy would raise its own error.

    Parameters
    ----------
    name : str
        How the message names the argument.
    value : array_like
        Numbers, nested in lists of equal length (or an array).
    finite : bool
        Also refuse NaN and infinity.

    Returns
    -------
    numpy.ndarray
        float64, no copy if ``value`` already is one.

    Raises
    ------
    InputError
        For ragged rows, strings, bools, None and other non-numbers, a masked entry, or
        (with ``finite``) a NaN or infinite entry.
    """
    refuse_non_numbers(name, value)
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f'{name} must be an array of numbers with rows of equal length, '
                         f'got {type(value).__name__}') from None
    if finite and not np.isfinite(a).all():
        raise InputError(f'{name} holds NaN or infinite values')
    return a


def fingerprint_array(x: Any, dim: int, kind: str) -> np.ndarray:
    """One fingerprint (D,) or a history (T, D) of fingerprints of ``kind`` as float64.

    The checks every fingerprint space starts with (the kind's own value checks follow).

    Raises
    ------
    InputError
        If ``x`` is not numeric, empty, not 1-D/2-D, not ``dim`` long, or holds NaN or
        infinity.
    """
    refuse_non_numbers('fingerprint', x)
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f'fingerprint is not numeric: {exc}') from None
    if arr.size == 0:
        raise InputError(f'empty fingerprint (shape {arr.shape}) for kind {kind!r}')
    if arr.ndim not in (1, 2):
        raise InputError(f'fingerprints must be (D,) or (T, D), got shape {arr.shape}')
    if arr.shape[-1] != dim:
        raise InputError(f'fingerprint length {arr.shape[-1]} does not match kind '
                         f'{kind!r} (D = {dim})')
    if not np.all(np.isfinite(arr)):
        raise InputError('fingerprint holds NaN or infinity')
    return arr


def no_nan_labels(what: str, labels: Iterable[Any]) -> None:
    """Refuse a NaN among discrete labels.

    NaN is unequal even to itself, so every NaN would be a label of its own: a history
    ``[1, nan, 1, nan]`` would give two different NaN grams and a map with two NaN
    places.

    Parameters
    ----------
    what : str
        What holds the labels, for the message (``'history'``, ``'gram set'``).
    labels : iterable
        The labels (hashable); pass the distinct ones where they are at hand.

    Raises
    ------
    InputError
        If a label is NaN (a float, numpy or Decimal NaN: anything unequal to itself).
    """
    for x in labels:
        if x != x:
            raise InputError(f'{what} holds a NaN label ({x!r}); NaN equals no label, '
                             f'not even itself')


def graph(name: str, value: Any) -> nx.Graph:
    """``value`` if it is a networkx graph; InputError for anything else.

    Without it a list or None fails deep inside (``'list' object has no attribute
    'is_directed'``).

    Raises
    ------
    InputError
        If ``value`` is not a ``networkx.Graph`` (or a subclass).
    """
    if not isinstance(value, nx.Graph):
        raise InputError(f'{name} must be a networkx graph, got {type(value).__name__}')
    return value


def history_list(history: Any, what: str = 'a history', of: str = 'labels') -> list:
    """The steps of a history (labels, or vertices of a walk), in order, as a list.

    Parameters
    ----------
    history : sequence of hashable
        A list, tuple, string, 1-D array or iterator.
    what, of : str
        How the message names it and its steps (``'the walk'``, ``'vertices'``).

    Returns
    -------
    list

    Raises
    ------
    InputError
        If ``history`` is not iterable (None, a number) or has no order (a set, a
        dict: its grams would depend on the order Python happens to keep).
    """
    if isinstance(history, (AbstractSet, Mapping)):
        raise InputError(f'{what} must be a sequence of {of} in the order observed, '
                         f'got a {type(history).__name__}, which has no order')
    try:
        return list(history)
    except TypeError:
        raise InputError(f'{what} must be a sequence of {of}, '
                         f'got {type(history).__name__}') from None


def flag(name: str, value: Any, *, none: bool = False) -> bool | None:
    """``value`` as a bool (numpy's count); InputError for anything else.

    A string would be truthy whatever it says (``'no'``, ``'false'``), a number a guess.

    Parameters
    ----------
    name : str
        How the message names the argument.
    value : object
        The argument.
    none : bool
        Also allow None (returned as None).

    Returns
    -------
    bool or None

    Raises
    ------
    InputError
        If ``value`` is not True or False (or None, with ``none``).
    """
    if none and value is None:
        return None
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f'{name} must be True{", False or None" if none else " or False"}, '
                         f'got {value!r}')
    return bool(value)
