"""Exceptions of the topomap core.

``InputError`` marks bad user input (a CLI turns it into one line on stderr and
exit code 2). An induction that finds no map is not an error: its result says so
(e.g. ``SLSResult.success``). ``TooManyWalks`` is the ``InputError`` of a map whose
walks of n vertices are too many to list for the consistency check (an n too large for
the map).
"""

__all__ = ['TopomapError', 'InputError', 'TooManyWalks']


class TopomapError(Exception):
    """Base class of all errors raised by topomap_ros."""


class InputError(TopomapError, ValueError):
    """Malformed or inconsistent input: bad file, bad n, mixed gram lengths, ..."""


class TooManyWalks(InputError):
    """The map has more walks of n vertices than the consistency check can list."""

