"""Shared by the command-line tools: usage errors as one line and exit code 2."""

from __future__ import annotations

import argparse
import errno
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from topomap_ros.core.bounds import (MAX_PARTICLES, MAX_SIGMA, MAX_WEIGHT, MAX_WHITEN_ROUNDS,
                                     MIN_SIGMA)

__all__ = ['EXIT_INPUT', 'one_line_parser', 'int_arg', 'float_arg', 'integer_arg', 'count_arg',
           'odd_arg',
           'positive_arg', 'non_negative_arg', 'sigma_arg', 'weight_arg', 'whiten_arg', 'seed_arg',
           'particles_arg', 'length_arg', 'count_upto', 'writable_dir', 'probe_writable',
           'Distinct', 'split_ros_args', 'rcl_text', 'warn', 'plural', 'map_size',
           'floor_size', 'not_stdout', 'picture_arg',
           'MAX_PARTICLES', 'MAX_LENGTH', 'MIN_RATE', 'MAX_RATE', 'discard_stdout',
           'MAX_RESTARTS', 'MAX_GRAPHS']

EXIT_INPUT = 2


def warn(message: str, tool: str = 'topomap') -> None:
    """One warning line on stderr, ``<tool>: warning: <message>``; the run goes on."""
    print(f'{tool}: warning: {message}', file=sys.stderr)


def plural(count: Any, noun: str, many: str | None = None) -> str:
    """``count`` and ``noun``, in the plural (``many``, else ``noun + 's'``) unless ``count``
    is 1 (or its text ``'1'``, as diagnostics carry values): ``1 edge``, ``2 edges``,
    ``1 vertex``, ``0 vertices``; a count that is no number (``'?'``) takes the plural."""
    return f'{count} {noun if str(count) == "1" else many or noun + "s"}'


def map_size(vertices: Any, edges: Any) -> str:
    """``3 vertices, 1 edge``: a map's size as the summaries say it."""
    return f'{plural(vertices, "vertex", "vertices")}, {plural(edges, "edge")}'


def floor_size(places: Any, corridors: Any) -> str:
    """``11 places, 1 corridor``: a ground truth's size as the summaries say it."""
    return f'{plural(places, "place")}, {plural(corridors, "corridor")}'


def one_line_parser(tool: str) -> type[argparse.ArgumentParser]:
    """An ArgumentParser class whose usage errors are ``<tool>: error: ...`` on one line.

    Subcommand parsers made by ``add_subparsers`` inherit the class, so their errors
    are one line too.
    """

    class OneLineParser(argparse.ArgumentParser):
        def error(self, message: str) -> NoReturn:
            self.exit(EXIT_INPUT, f'{tool}: error: {message} (see: {self.prog} --help)\n')

    return OneLineParser


def _checked(convert: Callable[[str], Any], noun: str, ok: Callable[[Any], bool],
             what: str) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected {noun}, got {text!r}') from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f'expected {what}, got {text!r}')
        return value
    return parse


def int_arg(ok: Callable[[int], bool], what: str) -> Callable[[str], int]:
    """An argparse type: an integer for which ``ok`` holds (else "expected WHAT")."""
    return _checked(int, 'an integer', ok, what)


def float_arg(ok: Callable[[float], bool], what: str) -> Callable[[str], float]:
    """An argparse type: a finite float for which ``ok`` holds (else "expected WHAT")."""
    # NaN fails every comparison in ``ok``; infinity is refused here
    return _checked(float, 'a number', lambda v: ok(v) and not math.isinf(v), what)


#: Any integer, range checked later: 'expected an integer' as for the checked options,
#: not argparse's 'invalid int value'.
integer_arg = int_arg(lambda v: True, 'an integer')
#: Counts (traversals, graphs, trials, ...): an integer >= 1.
count_arg = int_arg(lambda v: v >= 1, 'an integer >= 1')
#: Gram lengths: odd, so that every gram has a centre vertex.
odd_arg = int_arg(lambda v: v >= 1 and v % 2 == 1, 'an odd integer >= 1')
positive_arg = float_arg(lambda v: v > 0, 'a positive number')
non_negative_arg = float_arg(lambda v: v >= 0, 'a number >= 0')
#: The particle filter's sigmas and term weights, in the ranges the filter accepts
#: (checked here, so that no worker fails after the progress bar started).
sigma_arg = float_arg(lambda v: MIN_SIGMA <= v <= MAX_SIGMA,
                      f'a number in [{MIN_SIGMA:g}, {MAX_SIGMA:g}]')
weight_arg = float_arg(lambda v: 0 <= v <= MAX_WEIGHT, f'a number in [0, {MAX_WEIGHT:g}]')
#: Rounds of the filter's hard-EM label metric (``whiten_labels``).
whiten_arg = int_arg(lambda v: 0 <= v <= MAX_WHITEN_ROUNDS,
                     f'an integer in [0, {MAX_WHITEN_ROUNDS}]')
#: numpy's SeedSequence takes non-negative integers only
seed_arg = int_arg(lambda v: v >= 0, 'an integer >= 0')


def not_stdout(what: str, instead: str) -> Callable[[str], str]:
    """An argparse type for an ``--out`` that standard output cannot take (a folder, a bag,
    a picture): ``-``, which means standard output to command-line tools, is refused
    rather than made a file or folder named ``-``; ``what`` is the output, ``instead``
    what to name (``./-`` still names a file ``-``)."""
    def parse(text: str) -> str:
        if text == '-':
            raise argparse.ArgumentTypeError(f"'-' would be standard output, which cannot "
                                             f"take {what}; name {instead}")
        return text
    return parse


#: ``--out`` of a picture of a map (draw_map: PNG, SVG or PDF by the suffix).
picture_arg = not_stdout('a picture', 'a .png, .svg or .pdf file')


def count_upto(limit: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``1..limit``."""
    return int_arg(lambda v: 1 <= v <= limit, f'an integer in 1..{limit}')


#: Most steps or traversals of a simulation: beyond, the filter's arrays or the seeds
#: alone need gigabytes (particles: core.bounds.MAX_PARTICLES, the mapper's range too).
MAX_LENGTH = 1_000_000
particles_arg = count_upto(MAX_PARTICLES)
length_arg = count_upto(MAX_LENGTH)
#: Most SLS restarts or trials of one induction (induce --restarts, fig3 --restarts, fig4
#: --trials): each costs up to seconds, so more is a typo (past 2**63 numpy cannot even
#: seed them).
MAX_RESTARTS = 100_000
#: Most graphs per cell of the grid experiments (fig3, fig4, fig5; the paper's --full runs
#: 59 or 120): each is minutes of SLS, and more would only build the task list for hours.
MAX_GRAPHS = 10_000
#: The traversal node's rate range (scans or visits per second), which the demo checks
#: before it starts the node.
MIN_RATE, MAX_RATE = 0.1, 2000.0


class Distinct(argparse.Action):
    """Store the values of a list option once each, in the order given.

    ``--ns 3 3 5`` gives ``[3, 5]``: a repeated value would run the same work twice and
    be counted twice in the summaries. Use with ``nargs='+'``.
    """

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        setattr(namespace, self.dest, list(dict.fromkeys(values)))


def writable_dir(path: str | os.PathLike[str]) -> Path:
    """Create folder ``path`` if needed and check that a file can be made in it.

    Meant to run before any long work, so that an unwritable output fails at once.
    Permission bits alone do not tell (root, read-only mounts, ``/proc``): a
    temporary file is made and removed.

    Raises
    ------
    OSError
        Its ``strerror`` says why the folder cannot be made or written.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(p))
    p.mkdir(parents=True, exist_ok=True)
    probe_writable(p)
    return p


def probe_writable(folder: str | os.PathLike[str]) -> None:
    """Make and remove a temporary file in an existing ``folder`` (OSError if it cannot).

    Permission bits alone do not tell (root, read-only mounts, ``/proc``).
    """
    with tempfile.TemporaryFile(dir=folder):
        pass


def split_ros_args(argv: list[str]) -> list[str]:
    """``argv`` without its ROS arguments (``--ros-args ...``), checked before rclpy.init.

    rcl's own log lines on the way (a warning before the error) are silenced, so that the
    error is one line; init applies the arguments' log levels afterwards.

    Raises
    ------
    InputError
        For ROS arguments rcl does not know or cannot parse.
    """
    from rclpy import logging as rcl_logging  # noqa: PLC0415  (ROS only where used)
    from rclpy._rclpy_pybind11 import RCLError, UnknownROSArgsError  # noqa: PLC0415
    from rclpy.utilities import remove_ros_args  # noqa: PLC0415

    from topomap_ros.core.errors import InputError  # noqa: PLC0415

    level = rcl_logging.get_logger_level('rcl')
    rcl_logging.set_logger_level('rcl', rcl_logging.LoggingSeverity.FATAL)
    try:
        return remove_ros_args(argv)
    except UnknownROSArgsError as err:
        raise InputError(f'unknown ROS arguments {err}') from None
    except RCLError as err:
        # the part a user can act on: not the lexer's detail after '. Error:'
        text = rcl_text(err).removeprefix('Failed to parse ROS arguments: ')
        raise InputError(f'bad ROS arguments: {text.split(". Error:")[0]}') from None
    finally:
        rcl_logging.set_logger_level('rcl', level)


def rcl_text(err: BaseException) -> str:
    """An rcl error message on one line, without the C source location."""
    return re.sub(r',? at \S+\.c:\d+', '', ' '.join(str(err).split()))


def discard_stdout(stream: Any) -> None:
    """Point a failed stdout (a closed pipe) at /dev/null: the interpreter flushes what is
    left at exit, which would fail again and print a traceback ("Exception ignored ...")."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):     # not a file (a test's capture)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)
