"""Running the ``topomap`` CLI in-process in tests, and its one-line error contract."""

from __future__ import annotations

from topomap_ros import cli


def run(argv, capsys):
    """Run the CLI in-process: (exit code, stdout, stderr)."""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as exc:           # argparse usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, *needles):
    """Exit 2, one stderr line starting ``topomap: error:`` with every needle, no traceback."""
    assert code == 2, err
    assert 'Traceback' not in err
    lines = err.splitlines()             # also splits at the \r of a progress bar
    assert len(lines) == 1, err
    assert lines[0].startswith('topomap: error: ')
    for needle in needles:
        assert needle in lines[0], lines[0]
