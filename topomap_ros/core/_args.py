"""Checks of arguments the core's modules share: seeds, whole numbers, real numbers.

Each gives the clear :class:`InputError` the core promises where numpy or Python would
raise their own TypeError or ValueError, or silently truncate (``int(2.7)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral, Real
from typing import Any

import numpy as np

from topomap_ros.core.errors import InputError

__all__ = ['make_rng', 'whole', 'real', 'positive_real']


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
    if ints and all(isinstance(x, Integral) and not isinstance(x, bool) and x >= 0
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


def real(name: str, value: Any) -> float:
    """``value`` as a float; InputError for a string, None, a bool or another non-number."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InputError(f'{name} must be a number, got {value!r}')
    return float(value)


def positive_real(name: str, value: Any, *, finite: bool = True) -> float:
    """:func:`real`, and > 0 (and finite unless ``finite=False``)."""
    v = real(name, value)
    if not (v > 0 and (math.isfinite(v) or not finite)):
        raise InputError(f'{name} must be positive{" and finite" if finite else ""}, '
                         f'got {value!r}')
    return v
