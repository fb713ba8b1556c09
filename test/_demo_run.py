"""Running ``python -m topomap_ros.demo`` in tests: its node processes end with it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from _session import end_session

#: Seconds a demo run may take (13 s alone; a loaded machine running two tests side by
#: side can take several times that), inside the tests' own pytest-timeout of 300 s.
DEMO_TIMEOUT = 240


def run_demo(*args: object, timeout: float = DEMO_TIMEOUT) -> subprocess.CompletedProcess:
    """Run the demo with ``args``; on a timeout kill it *and its nodes*, then fail.

    The demo starts the three nodes as its children: ``subprocess.run``'s timeout kills
    the demo alone, and the orphaned nodes (still on the run's DDS domain) then answered
    the next test's client with their map.
    """
    argv = [sys.executable, '-m', 'topomap_ros.demo', *map(str, args)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy(), start_new_session=True)
    try:
        out, err = end_session(proc, timeout)
    except subprocess.TimeoutExpired as late:
        pytest.fail(f'the demo took more than {timeout} s: {" ".join(argv[1:])}\n'
                    f'{late.output}{late.stderr}')
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)
