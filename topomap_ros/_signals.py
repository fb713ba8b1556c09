"""Signal handling shared by the console scripts and ``python -m`` tools.

Imports nothing heavy: it is in place before the programs' own imports.
"""

from __future__ import annotations

import contextlib
import importlib
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ['raise_interrupt', 'sigterm_interrupts', 'deferred_signals', 'run_main']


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


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Inside the block SIGINT and SIGTERM wait; the handlers get them at its end.

    For imports, which are short: a KeyboardInterrupt inside one can come out as an
    ImportError (pybind11 reports "initialization failed"), or, raised in code that
    ``exec`` runs from a string (dataclasses), make CPython end the process by SIGINT
    after it chose its exit code. The previous handlers are back at the end and a signal
    that came meanwhile is raised again for them (a KeyboardInterrupt with Python's
    handlers). Off the main thread the block runs as is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def note(signum: int, frame: Any) -> None:
        pending.append(signum)

    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        for sig in dict.fromkeys(pending):
            signal.raise_signal(sig)


def run_main(module: str, tool: str, interrupted: int = 130) -> Any:
    """``module.main()`` for ``python -m module``; a signal during the import exits too.

    The module is imported with the signals deferred and SIGTERM raising
    KeyboardInterrupt, so that an interruption before ``main`` ran ends as one inside it:
    ``TOOL: interrupted`` on stderr and exit code ``interrupted``, no traceback.
    """
    with sigterm_interrupts():
        try:
            with deferred_signals():
                main = importlib.import_module(module).main
            return main()
        except KeyboardInterrupt:     # main catches its own: this one came before it ran
            print(f'{tool}: interrupted', file=sys.stderr)
            return interrupted
