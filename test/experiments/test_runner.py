"""The experiments' shared runner: the progress bar in a log file."""

from __future__ import annotations

import io
import time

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


def _counts(text: str) -> list[int]:
    return [int(line.split('|')[2].split('/')[0]) for line in text.splitlines()]


def _slow(x: int) -> int:
    time.sleep(0.15)
    return x


def test_progress_in_a_log_file_has_no_stale_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each line a count of its own: before, tqdm's monitor thread redrew the count of the
    last line between two (a log of 140 tasks had '60/140 [00:30' and '60/140 [00:50',
    when 100 were done), and the final count came twice when the last task wrote it."""
    log = io.StringIO()
    monkeypatch.setattr('sys.stderr', log)
    monkeypatch.setattr(_runner, 'LOG_INTERVAL', 0.4)
    # the monitor's 10 s scaled down as LOG_INTERVAL is
    monkeypatch.setattr(_runner._LogLines, 'monitor_interval', 0.05)
    monkeypatch.setattr(_runner._LogLines, 'monitor', None)     # not one of another bar
    init = _runner._LogLines.__init__
    monkeypatch.setattr(_runner._LogLines, '__init__',
                        lambda self, *a, **k: init(self, *a, **{**k, 'maxinterval': 0.1}))
    _runner.run_parallel(_slow, range(12), n_jobs=1, backend='sequential', desc='slow')
    counts = _counts(log.getvalue())
    assert counts[0] == 0 and counts[-1] == 12 and len(counts) >= 3, log.getvalue()
    assert counts == sorted(set(counts)), log.getvalue()


def test_progress_in_a_log_file_writes_the_final_count_once(
        monkeypatch: pytest.MonkeyPatch) -> None:
    log = io.StringIO()
    monkeypatch.setattr('sys.stderr', log)
    monkeypatch.setattr(_runner, 'LOG_INTERVAL', 0.0)     # a line for every task
    _runner.run_parallel(_square, range(4), n_jobs=1, backend='sequential', desc='sq')
    assert _counts(log.getvalue()) == [0, 1, 2, 3, 4], log.getvalue()


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_on_a_terminal_is_cleared_when_done(monkeypatch: pytest.MonkeyPatch) -> None:
    # as before the log-file lines: the finished bar leaves no line on a terminal
    term = _Terminal()
    monkeypatch.setattr('sys.stderr', term)
    assert _runner.run_parallel(_square, range(3), n_jobs=1, backend='sequential',
                                desc='sq') == [0, 1, 4]
    text = term.getvalue()
    assert 'sq:' in text and '\n' not in text and text.endswith('\r'), repr(text)


def test_no_progress_writes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    log = io.StringIO()
    monkeypatch.setattr('sys.stderr', log)
    _runner.run_parallel(_square, range(3), n_jobs=1, backend='sequential', progress=False)
    assert log.getvalue() == ''
