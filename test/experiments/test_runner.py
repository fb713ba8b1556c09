"""The experiments' shared runner: the progress bar in a log file."""

from __future__ import annotations

import io

import pytest

from topomap_ros.experiments import _runner


def _square(x: int) -> int:
    return x * x


def test_progress_in_a_log_file_is_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    """stderr not a terminal: every update is its own line, the last the final count."""
    log = io.StringIO()                 # isatty() is False, as for `2> log`
    monkeypatch.setattr('sys.stderr', log)
    out = _runner.run_parallel(_square, range(5), n_jobs=1, backend='sequential',
                               desc='squares')
    assert out == [0, 1, 4, 9, 16]
    text = log.getvalue()
    assert '\r' not in text and text.endswith('\n'), repr(text)
    lines = text.splitlines()
    # the first line at the start (0/5), the final count at the end; nothing in between
    # within LOG_INTERVAL seconds
    assert len(lines) == 2 and '0/5' in lines[0] and '5/5' in lines[-1], lines
    assert all(line.startswith('squares: ') for line in lines), lines


def test_no_progress_writes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    log = io.StringIO()
    monkeypatch.setattr('sys.stderr', log)
    _runner.run_parallel(_square, range(3), n_jobs=1, backend='sequential', progress=False)
    assert log.getvalue() == ''
