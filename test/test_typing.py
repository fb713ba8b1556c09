"""The core's type hints hold: mypy, with the project's configuration (setup.cfg), finds
no error in ``topomap_ros/core``. Skipped where mypy is not installed (requirements-test.txt
pins it and the stub packages the check needs)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow       # ~15 s from a cold cache


def test_mypy_finds_no_error_in_the_core(tmp_path: Path) -> None:
    pytest.importorskip('mypy')
    # a cache of its own: never one left in the tree, nor one from an older run
    proc = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'setup.cfg'),
         '--cache-dir', str(tmp_path / 'cache')],
        cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # every module of the core was checked (the configuration names what to check)
    checked = re.search(r'no issues found in (\d+) source files', proc.stdout)
    assert checked, proc.stdout
    assert int(checked.group(1)) == len(list((ROOT / 'topomap_ros' / 'core').rglob('*.py')))
