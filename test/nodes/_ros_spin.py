"""Executor spinning helpers shared by the in-process node tests."""

import time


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
