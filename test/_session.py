"""Ending a child process started in a session of its own, the processes it started too."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess


def end_session(proc: subprocess.Popen, timeout: float) -> tuple[str, str]:
    """``proc``'s (stdout, stderr) once it ended within ``timeout`` s.

    ``proc`` was started with ``start_new_session=True``. If it has not ended by then, or
    the wait is interrupted, its whole session is killed (a kill of ``proc`` alone left the
    processes it started running) and the exception raised again; a
    ``subprocess.TimeoutExpired`` then holds what the session wrote in ``output`` and
    ``stderr``.
    """
    try:
        return proc.communicate(timeout=timeout)
    except BaseException as err:
        with contextlib.suppress(ProcessLookupError):    # the whole session just ended
            os.killpg(proc.pid, signal.SIGKILL)
        out, errout = proc.communicate()
        if isinstance(err, subprocess.TimeoutExpired):
            err.output, err.stderr = out, errout
        raise
