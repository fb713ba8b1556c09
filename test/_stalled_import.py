"""Run a program held in one of its imports and signal it there (the start-up of the
``python -m`` tools: a signal during the imports must be an interruption like a later one).

A ``sitecustomize`` hook on ``PYTHONPATH`` holds the first import of ``module`` until the
signal has been sent, so the timing does not depend on the machine's speed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

_STALL = """\
import importlib.abc, os, sys, time

class Stall(importlib.abc.MetaPathFinder):
    # holds the first import of one module until the test has sent its signal
    def find_spec(self, name, path=None, target=None):
        if name == os.environ['STALL_ON']:
            sys.meta_path.remove(self)
            open(os.environ['STALL_MARK'], 'w').close()
            deadline = time.monotonic() + 30
            while not os.path.exists(os.environ['STALL_GO']) and time.monotonic() < deadline:
                time.sleep(0.01)
        return None

sys.meta_path.insert(0, Stall())
"""


def signalled_during_import(tmp_path: Path, argv: list[str], module: str, sig: str, *,
                            cwd: Path | None = None, start_wait: float = 60.0
                            ) -> tuple[int, str, str]:
    """(return code, stdout, stderr) of ``argv`` signalled ``sig`` while importing ``module``."""
    hook = tmp_path / 'hook'
    hook.mkdir()
    (hook / 'sitecustomize.py').write_text(_STALL)
    mark, go = tmp_path / 'stalled', tmp_path / 'go'
    env = dict(os.environ, STALL_ON=module, STALL_MARK=str(mark), STALL_GO=str(go),
               PYTHONPATH=os.pathsep.join([str(hook), os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + start_wait
        while not mark.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert mark.exists(), proc.communicate()
        proc.send_signal(getattr(signal, sig))
        time.sleep(0.1)               # delivered while the import is still held
        go.touch()
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out, err
