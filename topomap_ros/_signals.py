"""SIGTERM as a KeyboardInterrupt: shared by the console scripts (imports nothing heavy)."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ['raise_interrupt', 'sigterm_interrupts']


def raise_interrupt(signum: int, frame: Any) -> None:
    """A signal handler: leave through the same clean path as Ctrl-C."""
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Inside the block SIGTERM raises KeyboardInterrupt, as SIGINT does.

    The previous handler is back afterwards (the default one when it was not set from
    Python). Off the main thread, where handlers cannot be set, the block runs as is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
