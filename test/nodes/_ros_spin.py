"""Executor spinning and private-context helpers shared by the in-process node tests."""

import contextlib
import re
import time
from pathlib import Path


def spin_until(executor, cond, timeout: float) -> bool:
    """Spin until ``cond()`` is true or ``timeout`` s passed; returns ``cond()``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        executor.spin_once(timeout_sec=0.01)
    return cond()


def spin_for(executor, seconds: float) -> None:
    """Spin for ``seconds`` s."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)


def spin_out(executor, proc, received, timeout: float, *, expected: int | None = None) -> None:
    """Spin while the child ``proc`` runs (up to ``timeout`` s), then until what is still
    queued here is in: ``received`` (a list) grew by nothing for 1 s, or holds ``expected``.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        executor.spin_once(timeout_sec=0.01)
    quiet = time.monotonic()
    while time.monotonic() - quiet < 1.0 and (expected is None or len(received) < expected):
        n = len(received)
        executor.spin_once(timeout_sec=0.01)
        if len(received) != n:
            quiet = time.monotonic()


def reap(proc) -> str:
    """Kill the child ``proc`` if it still runs, then collect it (its one ``communicate``);
    what it left on stderr."""
    if proc.poll() is None:
        proc.kill()
    return proc.communicate()[1]


def assert_read_at_startup(node, name: str, value) -> None:
    """A runtime change of ``name`` to ``value`` is rejected with the start-up reason and
    changes nothing; setting the current value again is accepted (``ros2 param load``)."""
    from rclpy.parameter import Parameter  # noqa: PLC0415
    before = node.get_parameter(name).value
    res = node.set_parameters([Parameter(name, value=value)])[0]
    assert not res.successful
    assert res.reason == f'{name} is read at start-up; restart the node to change it'
    assert node.get_parameter(name).value == before and node._params[name] == before
    assert node.set_parameters([Parameter(name, value=before)])[0].successful


@contextlib.contextmanager
def private_context():
    """A fresh rclpy Context for one test, shut down afterwards."""
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@contextlib.contextmanager
def node_in_private_context(node_class, **params):
    """``node_class`` with ``params`` as parameter overrides, in a :func:`private_context`."""
    from rclpy.parameter import Parameter  # noqa: PLC0415
    with private_context() as ctx:
        node = node_class(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                            for k, v in params.items()])
        try:
            yield node
        finally:
            node.destroy_node()


def problem_causes(module) -> set[str]:
    """The causes ``module``'s source counts (``diag.problem('<cause>', ...)``)."""
    return set(re.findall(r"diag\.problem\(\s*'(\w+)'", Path(module.__file__).read_text()))
