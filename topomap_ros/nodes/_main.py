"""The console-script ``main`` of the sensor-side nodes, in the Jazzy form of STYLE.md.

A bad start-up parameter is one error line and exit code 2; SIGINT / SIGTERM (rclpy's
own handlers shut the context down) end the spin with exit code 0 and no traceback, also
when the signal lands while a callback is publishing. A parameter override the node does
not declare (a typo in a params file or a ``-p``) is one warning at start-up. ``-h`` or
``--help`` before ``--ros-args`` prints the node's usage and parameters and exits 0, before
``rclpy.init`` (no DDS participant).
"""

from __future__ import annotations

import difflib
import os
import re
import sys
import textwrap
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rcl_interfaces.srv import ListParameters
from rclpy._rclpy_pybind11 import InvalidHandle, RCLError
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from topomap_ros._cli_util import discard_stdout
from topomap_ros.core.errors import InputError

__all__ = ['BAD_PARAMETER', 'SENSOR_QOS_CHOICES', 'IMAGE_TRANSPORTS', 'descriptor',
           'parameter_change',
           'startup_change', 'undeclared_overrides', 'warn_undeclared_overrides',
           'run_node', 'start_node', 'shutdown_rclpy', 'declared_parameters', 'usage_text',
           'help_requested', 'bad_parameter_text', 'frame_id_problem', 'user_set_parameters',
           'SIM_TIME_WAIT', 'warn_without_sim_time']

BAD_PARAMETER = (InputError, InvalidParameterTypeException, InvalidParameterValueException)
SENSOR_QOS_CHOICES = ('sensor_data', 'reliable')
#: Values of ``image_transport`` (the detector's and the traversal's), as image_transport
#: names its transports: ``camera/panorama`` or ``camera/panorama/compressed``.
IMAGE_TRANSPORTS = ('raw', 'compressed')


def descriptor(text: str, *, lo=None, hi=None, integer: bool = False,
               choices: tuple[str, ...] | None = None) -> ParameterDescriptor:
    """A parameter descriptor with a description, optional choices and a range (step 0)."""
    d = ParameterDescriptor(description=text)
    if choices:
        d.additional_constraints = 'one of: ' + ', '.join(choices)
    if lo is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
    return d


def frame_id_problem(name: str, value: str) -> str | None:
    """Why ``value`` cannot be the tf2 frame of parameter ``name``, or None.

    tf2 refuses an empty frame id and one with a leading ``/`` (ROS 2 frame ids are
    relative), so a robot's tools could not look up the frame of the messages.
    """
    if not value.strip() or value.startswith('/'):
        return f'{name} must be a tf2 frame name (not empty, no leading /), got {value!r}'
    return None


def parameter_change(current: dict, params: Sequence, check: Callable[[dict], str | None]
                     ) -> tuple[SetParametersResult, dict]:
    """Validate a parameter change as a whole: (result, parameters to keep).

    ``check`` returns a reason for rejecting the new values, or None; on rejection the
    current parameters are kept unchanged.
    """
    new = dict(current)
    for param in params:
        new[param.name] = param.value
    problem = check(new)
    if problem:
        return SetParametersResult(successful=False, reason=problem), current
    return SetParametersResult(successful=True), new


def startup_change(current: dict, params: Sequence, live: Callable[[str], bool],
                   canonical: Mapping[str, Callable[[Any], Any]] | None = None) -> str | None:
    """The rejection reason if ``params`` change a parameter that is not ``live``, else None.

    Setting one to its current value is accepted, so ``ros2 param load`` of the file the
    node was started with succeeds; ``canonical`` maps a parameter name to the function
    that spells its values alike (a kind alias is its kind), compared instead.
    """
    canonical = canonical or {}
    for prm in params:
        if live(prm.name):
            continue
        spell = canonical.get(prm.name, _as_is)
        try:
            same = spell(prm.value) == spell(current[prm.name])
        except (InputError, TypeError):   # not a valid spelling: a change (then checked)
            same = False
        if not same:
            return f'{prm.name} is read at start-up; restart the node to change it'
    return None


def _as_is(value: Any) -> Any:
    return value


def undeclared_overrides(node: Node) -> str | None:
    """The warning naming the parameter overrides ``node`` has not declared, or None.

    rclpy keeps every override that reaches the node (``-p``, the ``/**`` and node-name
    sections of a ``--params-file``, the ``parameter_overrides`` argument; rcl has
    already left out the sections and ``-p node:name`` of other nodes) and uses only
    those the node declares: any other is a typo that would go unnoticed. rclpy's own
    parameters (``use_sim_time``) are declared by then. Each name comes with the closest
    declared name, if one is close.
    """
    overrides = getattr(node, '_parameter_overrides', {})   # rclpy's own, no public API
    unknown = sorted(name for name in overrides if not node.has_parameter(name))
    if not unknown:
        return None
    declared = sorted(node.list_parameters([], ListParameters.Request.DEPTH_RECURSIVE).names)
    hints = []
    for name in unknown:
        close = _near_typo(name, declared)
        hints.append(f" (did you mean '{close}'?)" if close else '')
    what = node.get_name()
    if len(unknown) == 1:
        return f"parameter '{unknown[0]}' is not a {what} parameter{hints[0]}; ignored"
    names = [f"'{name}'{hint}" for name, hint in zip(unknown, hints)]
    listed = ', '.join(names[:-1]) + ' and ' + names[-1]
    return f'parameters {listed} are not {what} parameters; ignored'


def _near_typo(name: str, declared: Sequence[str]) -> str | None:
    """The declared name ``name`` is a near typo of (the closest), or None.

    One edit in a name of L letters leaves a difflib ratio of about (L - 1) / L, so a
    short name gets that cutoff (``kidn`` -> ``kind``) and a longer one 0.8: difflib's
    default 0.6 took other nodes' names for typos (``gram_weight`` -> ``image_height``,
    ``bag_path`` -> ``map_path``).
    """
    best, ratio = None, 0.0
    for d in declared:
        r = difflib.SequenceMatcher(None, name, d).ratio()
        if r >= max(min(0.8, 1 - 1 / len(d)), 2 / 3) and r > ratio:
            best, ratio = d, r
    return best


def warn_undeclared_overrides(node: Node) -> None:
    """Log :func:`undeclared_overrides` at WARN, once; call it when all are declared."""
    text = undeclared_overrides(node)
    if text:
        node.get_logger().warning(text)


def user_set_parameters(node: Node, declare: Callable[[Any], None]) -> list[str]:
    """The parameters the user has set to other values than their defaults, in order.

    Set means given as an override (``-p``, a ``--params-file``, a launch file's
    ``parameters``, the ``parameter_overrides`` argument: :func:`undeclared_overrides`);
    one set to its default changes nothing, as a params file that lists every parameter
    (config/traversal.yaml) does. ``declare`` is the node's declaring code
    (:func:`declared_parameters`), which gives the defaults.
    """
    overrides = getattr(node, '_parameter_overrides', {})   # rclpy's own, no public API
    return [name for name, default, _ in declared_parameters(declare)
            if name in overrides and node.get_parameter(name).value != default]


#: s without a /clock message after which a node with ``use_sim_time`` warns
SIM_TIME_WAIT = 5.0


def warn_without_sim_time(node: Node, what: str) -> None:
    """Warn once if ``use_sim_time`` is set and no /clock message has come within
    :data:`SIM_TIME_WAIT` s (on the computer's clock).

    The node's timers run on ROS time, which stands at 0 until a /clock message comes:
    with no simulator or ``ros2 bag play --clock`` they never fire, and the node would sit
    silent. ``what`` says what waits (``the walk waits``).
    """
    if not node.get_parameter('use_sim_time').value:
        return

    def check() -> None:
        timer.cancel()
        if node.get_clock().now().nanoseconds == 0:
            node.get_logger().warning(
                f'use_sim_time is true and no /clock message has come in {SIM_TIME_WAIT:g} '
                f's: {what} until one does (a simulator\'s, or ros2 bag play --clock); set '
                f'use_sim_time false to run on the computer\'s clock')

    timer = node.create_timer(SIM_TIME_WAIT, check,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))


class _Declarations:
    """Stands in for a node in its declaring code: records each declaration."""

    def __init__(self) -> None:
        self.parameters: list[tuple[str, Any, ParameterDescriptor]] = []

    def declare_parameter(self, name: str, value: Any = None,
                          descriptor: ParameterDescriptor | None = None,
                          ignore_override: bool = False) -> None:
        self.parameters.append((name, value, descriptor or ParameterDescriptor()))


def declared_parameters(declare: Callable[[Any], None]
                        ) -> list[tuple[str, Any, ParameterDescriptor]]:
    """(name, default, descriptor) of what ``declare(node)`` declares, without a node.

    ``declare`` is the node's own declaring code (it may call only
    ``node.declare_parameter``), so the usage text cannot drift from the node.
    """
    recorder = _Declarations()
    declare(recorder)
    return recorder.parameters


_TYPE_NAMES = ((bool, 'bool'), (int, 'integer'), (float, 'double'), (str, 'string'))


def _type_name(value: Any) -> str:
    return next((text for kind, text in _TYPE_NAMES if isinstance(value, kind)), 'value')


def _spelling(value: Any) -> str:
    """``value`` as a ``-p`` or a params file spells it."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    return repr(value)


def usage_text(name: str, summary: str, declare: Callable[[Any], None]) -> str:
    """The ``--help`` text of node ``name``: ``summary``, how to set parameters, and each
    parameter that ``declare`` declares with its type, default, range and description."""
    wrap = textwrap.TextWrapper(width=88, initial_indent='      ',
                                subsequent_indent='      ')
    lines = [f'usage: {name} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] '
             f'[-r __ns:=/NS]]', '']
    lines += textwrap.wrap(summary, 88)
    lines += ['', *textwrap.wrap(
        f'Set parameters with --ros-args -p name:=value (one -p each; a double needs a '
        f"'.', 2.0; an empty string is \"name:=''\") or --ros-args --params-file FILE "
        f"(YAML: a '{name}:' or '/**:' section with 'ros__parameters:').", 88),
        '', 'parameters:']
    for pname, default, desc in declared_parameters(declare):
        facts = [_type_name(default), f'default {_spelling(default)}']
        for rng in list(desc.integer_range) + list(desc.floating_point_range):
            facts.append(f'{rng.from_value!r}..{rng.to_value!r}')
        lines.append(f'  {pname} ({", ".join(facts)})')
        text = desc.description
        if desc.additional_constraints and not _names_choices(text,
                                                              desc.additional_constraints):
            text += f'; {desc.additional_constraints}'
        lines += wrap.wrap(text)
    return '\n'.join(lines)


def _names_choices(text: str, constraints: str) -> bool:
    """Whether ``text`` names every choice of ``constraints`` (``one of: a, b``, as
    :func:`descriptor` writes them) as a word of its own: then the help lists them once."""
    if not constraints.startswith('one of: '):
        return False
    return all(re.search(rf'(?<![\w+]){re.escape(c)}(?![\w+])', text)
               for c in constraints[len('one of: '):].split(', '))


def help_requested(argv: Sequence[str]) -> bool:
    """Whether ``-h`` or ``--help`` comes before the ROS arguments (``argv[0]`` is the
    program)."""
    user = list(argv[1:])
    if '--ros-args' in user:
        user = user[:user.index('--ros-args')]
    return '-h' in user or '--help' in user


_WRONG_TYPE = re.compile(r"Trying to set parameter '(?P<name>.*)' to '(?P<value>.*)' of type "
                         r"'(?P<given>\w+)', expecting type '(?:\w+\.)?(?P<expected>\w+)'",
                         re.S)
_OUT_OF_RANGE = re.compile(r'Invalid parameter value \((?P<value>.*)\) for parameter\. Reason: '
                           r'Parameter (?P<name>\S+) out of range\.? Min: (?P<lo>\S+), '
                           r'Max: (?P<hi>\S+), value: ', re.S)


def _a(type_name: str) -> str:
    """rclpy's ``INTEGER_ARRAY`` as ``an integer array``."""
    words = type_name.lower().replace('_', ' ')
    return ('an ' if words[0] in 'aeiou' else 'a ') + words


def bad_parameter_text(err: Exception) -> str:
    """The reason of a bad start-up parameter, in one line that names the parameter.

    rclpy's own texts for a value of the wrong type and one outside the declared range
    (``Trying to set parameter 'x' to '2' of type 'INTEGER', expecting type 'DOUBLE': x``)
    say which type or range is wanted and, for an integer given to a double, the
    spelling that works (``2.0``: rcl reads ``2`` as an integer); others as they are.
    """
    text = str(err)                 # rclpy's text, then ': name'
    wrong = _WRONG_TYPE.match(text)
    if wrong:
        name, value = wrong['name'], wrong['value']
        given, expected = wrong['given'], wrong['expected']
        if given == 'BOOL':
            value = value.lower()           # rclpy prints Python's True
        hint = ''
        if (given, expected) == ('INTEGER', 'DOUBLE'):
            hint = f' (write {value}.0)'
        elif expected == 'STRING':
            hint = f" (quote it: '{value}')"
        wanted = 'true or false' if expected == 'BOOL' else _a(expected)
        return f'{name} must be {wanted}, got {_a(given)}: {value}{hint}'
    out = _OUT_OF_RANGE.match(text)
    if out:
        return f"{out['name']} must be in {out['lo']}..{out['hi']}, got {out['value']}"
    return ' '.join(text.split())


def start_node(name: str, make: Callable[[], Node], args: Sequence[str] | None = None, *,
               usage: Callable[[], str] | None = None) -> Node | int:
    """Initialise rclpy and build the node with ``make``: the node, or an exit code.

    0 after printing ``usage()`` when :func:`help_requested`, before ``rclpy.init``.

    2 (one error line, no traceback) for arguments rcl cannot parse (a missing or
    malformed ``--params-file``, ``-p name`` without ``:=``) and for a bad parameter;
    0 after a signal while the node was being built (SIGINT also raises
    KeyboardInterrupt there; either shuts the context down, so the next rcl call fails).
    """
    argv = sys.argv if args is None else args
    if usage is not None and help_requested(argv):
        try:
            print(usage(), flush=True)
        except BrokenPipeError:     # `mapper --help | head`: the reader has what it wanted
            discard_stdout(sys.stdout)
        return 0
    problem = _params_file_problem(argv)
    if problem:                   # found here, rcl would add a log line and a traceback
        print(f'{name}: cannot start: {problem}', file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args)
    except RCLError as err:       # rcl has logged its own line; ours says what to fix
        text = ' '.join(str(err).split()).split(', at /')[0]
        print(f'{name}: cannot start: {text}', file=sys.stderr)
        return 2
    try:
        return make()
    except BAD_PARAMETER as err:
        # one error line, no traceback
        print(f'{name}: bad parameter: {bad_parameter_text(err)}', file=sys.stderr)
        shutdown_rclpy()
        return 2
    except KeyboardInterrupt:        # SIGINT during start-up
        shutdown_rclpy()
        return 0
    except (RCLError, InvalidHandle):
        if rclpy.ok():
            raise
        return 0                     # SIGINT / SIGTERM during start-up


def shutdown_rclpy(context: Context | None = None) -> None:
    """``rclpy.try_shutdown(context=context)``, also while rclpy's signal thread does it.

    After a signal both may try; the one that comes second gets an RCLError. ``None``
    is the default context.
    """
    try:
        rclpy.try_shutdown(context=context)
    except RCLError:
        if rclpy.ok(context=context):
            raise


def _params_file_problem(argv: Sequence[str]) -> str | None:
    """Why a ``--params-file`` of the ROS arguments cannot be read, or a ``-p name:=``
    has no value, or None."""
    argv = list(argv)
    for i, arg in enumerate(argv[:-1]):
        if arg == '--params-file':
            path = argv[i + 1]
            if not os.path.isfile(path):
                return f'--params-file {path}: no such file'
            if not os.access(path, os.R_OK):
                return f'--params-file {path}: not readable'
        if arg in ('-p', '--param') and argv[i + 1].endswith(':='):
            # a shell's '' leaves nothing: rcl says only "error not set"
            name = argv[i + 1][:-2]
            return (f'{arg} {argv[i + 1]} has no value; an empty string is '
                    f'{arg} "{name}:=\'\'"')
    return None


def run_node(name: str, make: Callable[[], Node], args: Sequence[str] | None = None, *,
             done: Callable[[Node], bool] | None = None,
             usage: Callable[[], str] | None = None) -> int:
    """Initialise rclpy, build the node with ``make`` and spin it until shutdown.

    ``done``, if given, is polled between spins and ends the node when it returns True
    (the traversal's ``exit_when_done``); ``usage`` is :func:`start_node`'s. Returns the
    process exit code.
    """
    node = start_node(name, make, args, usage=usage)
    if isinstance(node, int):
        return node
    try:
        if done is None:
            rclpy.spin(node)
        else:
            while rclpy.ok() and not done(node):
                rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RCLError, InvalidHandle):
        # SIGINT/SIGTERM shut the context down while a callback was publishing
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        shutdown_rclpy()
    return 0
