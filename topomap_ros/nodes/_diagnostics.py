"""Diagnostics shared by the topomap_ros nodes: bad-input counters on ``/diagnostics``.

Every node makes one :class:`DiagnosticsReporter`. A bad message (an empty scan, an image
of the wrong encoding, an image that never came, ...) is reported with
:meth:`DiagnosticsReporter.problem` under a short *cause* key: the first occurrence of each
cause is logged once as a warning through the node's logger, every occurrence is counted,
and the counts are published periodically (and on demand with
:meth:`DiagnosticsReporter.publish`) as a ``diagnostic_msgs/DiagnosticArray`` on the
absolute topic ``/diagnostics`` — one ``DiagnosticStatus`` named ``'<node name>: <task>'``,
``hardware_id`` = the node's fully qualified name, and one ``KeyValue`` per counter.
The level is WARN while new problems arrived since the previous publication, else OK.
The status message counts the problems by what they are: a bad input unless the node
names the cause's kind of problem (``kinds``: a failed re-induction, an internal error),
e.g. ``2 bad input(s), 1 internal error(s) since the last report; last ...``.

Other numbers (messages published, places detected) can be shown next to the problem
counters with :meth:`DiagnosticsReporter.count` (not a problem) and
:meth:`DiagnosticsReporter.set_value`.

Example
-------
::

    self.diag = DiagnosticsReporter(self, task='place detection')
    ...
    except InputError as err:
        self.diag.problem('bad_scan', f'dropped a bad sonar scan: {err}')
        return
    self.diag.count('fingerprints_published')
"""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node

from topomap_ros.nodes.conversions import diagnostics_qos

__all__ = ['DiagnosticsReporter', 'DIAGNOSTICS_TOPIC', 'BAD_INPUT', 'INTERNAL_ERROR',
           'QOS_MISMATCH']

#: The absolute topic every node reports on.
DIAGNOSTICS_TOPIC = '/diagnostics'
#: What a problem is, in the status message, unless ``kinds`` says otherwise.
BAD_INPUT = 'bad input(s)'
#: ... for a bug caught and counted (logged with its traceback), not the input's fault.
INTERNAL_ERROR = 'internal error(s)'
#: ... for a publisher or subscriber whose QoS cannot match this node's (no message passes).
QOS_MISMATCH = 'QoS mismatch(es)'


class DiagnosticsReporter:
    """Per-cause problem counters of one node, published on ``/diagnostics``.

    Parameters
    ----------
    node : rclpy.node.Node
        The owning node (its logger, clock and timers are used).
    task : str
        What the node does, used in the status name ``'<node name>: <task>'``.
    period : float
        Seconds between periodic publications; ``0`` disables the timer (publish by hand).
    kinds : mapping, optional
        Cause -> what such a problem is in the status message (``'internal error(s)'``),
        for the causes that are not bad inputs (:data:`BAD_INPUT`). The ``problem/<cause>``
        keys do not change.
    """

    def __init__(self, node: Node, task: str = 'status', *, period: float = 1.0,
                 kinds: Mapping[str, str] | None = None) -> None:
        self._node = node
        self._task = task
        self._kinds = dict(kinds or {})
        # the order the message names them in: bad inputs first
        self._kind_order = list(dict.fromkeys([BAD_INPUT, *self._kinds.values()]))
        self._problems: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._values: dict[str, str] = {}
        self._last_message: str = ''
        self._problems_at_last_publish: dict[str, int] = {}
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, diagnostics_qos())
        self._timer = node.create_timer(period, self.publish) if period > 0 else None

    # ------------------------------------------------------------------ recording
    def problem(self, cause: str, message: str, increment: int = 1) -> int:
        """Count a problem of ``cause``; warn through the node's logger the first time.

        Parameters
        ----------
        cause : str
            Short key, e.g. ``'empty_scan'``, ``'bad_image_encoding'``, ``'missing_image'``.
        message : str
            Human readable detail (logged on the first occurrence and kept as the status
            message).
        increment : int
            How many occurrences this is (several found at once: one warning).

        Returns
        -------
        int
            The count of this cause after the increment.
        """
        first = cause not in self._problems
        n = self._problems.get(cause, 0) + increment
        self._problems[cause] = n
        self._last_message = f'{cause}: {message}'
        if first:
            self._node.get_logger().warning(
                f'{message} (cause {cause!r}; further occurrences are only counted on '
                f'{DIAGNOSTICS_TOPIC})')
        return n

    def count(self, key: str, increment: int = 1) -> int:
        """Increment a non-problem counter (e.g. messages published); returns its value."""
        n = self._counts.get(key, 0) + increment
        self._counts[key] = n
        return n

    def set_value(self, key: str, value) -> None:
        """Show ``key = str(value)`` in the status (e.g. the current mode)."""
        self._values[key] = str(value)

    # ------------------------------------------------------------------ reading
    def problems(self, cause: str | None = None) -> int | dict[str, int]:
        """The count of one cause, or a copy of all problem counters."""
        if cause is None:
            return dict(self._problems)
        return self._problems.get(cause, 0)

    def counts(self, key: str | None = None) -> int | dict[str, int]:
        """The value of one non-problem counter, or a copy of all of them."""
        if key is None:
            return dict(self._counts)
        return self._counts.get(key, 0)

    @property
    def total_problems(self) -> int:
        """Sum of all problem counters."""
        return sum(self._problems.values())

    def _by_kind(self, problems: Mapping[str, int]) -> str:
        """``2 bad input(s), 1 internal error(s)``: the counts of ``problems`` by kind."""
        sums = dict.fromkeys(self._kind_order, 0)
        for cause, n in problems.items():
            sums[self._kinds.get(cause, BAD_INPUT)] += n
        return ', '.join(f'{n} {what}' for what, n in sums.items() if n > 0)

    # ------------------------------------------------------------------ publishing
    def status(self) -> DiagnosticStatus:
        """The current ``DiagnosticStatus`` (does not publish)."""
        return self._status(dict(self._problems))   # a copy: other threads may count

    def _status(self, problems: dict[str, int]) -> DiagnosticStatus:
        total = sum(problems.values())
        new = {cause: n - self._problems_at_last_publish.get(cause, 0)
               for cause, n in problems.items()}
        st = DiagnosticStatus()
        st.name = f'{self._node.get_name()}: {self._task}'
        st.hardware_id = self._node.get_fully_qualified_name()
        if any(n > 0 for n in new.values()):
            st.level = DiagnosticStatus.WARN
            st.message = (f'{self._by_kind(new)} since the last report; last '
                          f'{self._last_message}')
        else:
            st.level = DiagnosticStatus.OK
            st.message = 'OK' if total == 0 else f'OK ({self._by_kind(problems)} in total)'
        values = [KeyValue(key=f'problem/{k}', value=str(v))
                  for k, v in sorted(problems.items())]
        values += [KeyValue(key=k, value=str(v)) for k, v in sorted(self._counts.items())]
        values += [KeyValue(key=k, value=v) for k, v in sorted(self._values.items())]
        values.append(KeyValue(key='problems_total', value=str(total)))
        st.values = values
        return st

    def publish(self) -> None:
        """Publish the status now as a one-element ``DiagnosticArray``."""
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        problems = dict(self._problems)
        arr.status = [self._status(problems)]
        # what is counted from now on is new in the next report
        self._problems_at_last_publish = problems
        try:
            self._pub.publish(arr)
        except (RCLError, InvalidHandle):
            # The context is shutting down (a timer fired during shutdown); diagnostics
            # must never take a node down.
            pass
