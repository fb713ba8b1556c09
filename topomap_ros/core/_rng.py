"""One way to turn a ``seed`` argument into a generator, with a clear error."""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Integral
from typing import Any

import numpy as np

from topomap_ros.core.errors import InputError

__all__ = ['make_rng']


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
