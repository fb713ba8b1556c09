#!/usr/bin/env python3
"""Re-run the experiments of results/ and check the new CSVs against the committed ones.

The manifest (``ENTRIES``) has one entry per command of results/README.md's tables: the
``topomap experiment`` arguments, the files the command writes and the names results/
keeps them under (``longer/fig10_length300.csv`` is ``fig10.csv`` of a run with
``--length 300``). The new files go to the same places under ``--out-dir``, so that
directory mirrors results/.

Each command runs as a subprocess of this Python (``python -m topomap_ros.cli``), as a
researcher would type it: a crash or an exit in one entry cannot end the others, and no
cache or random state of one run can leak into the next, so every record is made as
from a fresh shell. The imports cost about a second per entry, against 2 s to 8 min of
work.

The check (``--check``, or ``--check-only`` on an existing directory) compares every
kept CSV row by row (:func:`compare_csv`; the tolerance rule is :func:`tolerance`).
PNGs are not compared: they are drawings of the CSVs, and their bytes change with the
plotting library's version. Exit 0 when every file matches, 1 when one differs, 2 (one
line) on bad arguments, a missing file or a command that failed.

Usage: ``.venv/bin/python tools/reproduce_results.py --only fig9 fig5 --check``
(``--list`` names the entries with their rough times; ``make results`` runs them all).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'results'
PROG = 'reproduce_results.py'


@dataclass(frozen=True)
class Entry:
    """One command of results/README.md and the files it leaves in results/."""

    name: str
    argv: tuple[str, ...]         # after ``topomap experiment``, without --out-dir
    files: dict[str, str]         # written name -> kept name (relative to results/)
    time: str                     # as results/README.md gives it

    @property
    def renamed(self) -> bool:
        """Whether results/ keeps a file under another name (the run needs a scratch dir)."""
        return any(Path(kept).name != written for written, kept in self.files.items())

    @property
    def subdir(self) -> str:
        """The folder of results/ the kept files are in ('' for results/ itself)."""
        (folder,) = {str(Path(kept).parent) for kept in self.files.values()}
        return '' if folder == '.' else folder

    def csvs(self) -> list[str]:
        """The kept CSVs, relative to results/."""
        return [kept for kept in self.files.values() if kept.endswith('.csv')]


def _same(subdir: str, *names: str) -> dict[str, str]:
    return {n: f'{subdir}/{n}' if subdir else n for n in names}


def _longer(exp: str, argv: tuple[str, ...], length: int, time_: str) -> Entry:
    at = argv.index('--traversals') + 2           # README's order: --length L after it
    return Entry(f'{exp}-length{length}',
                 (exp, *argv[:at], '--length', str(length), *argv[at:]),
                 {f'{exp}.csv': f'longer/{exp}_length{length}.csv'}, time_)


_PF = ('--jobs', '2', '--seed', '0')
_FD = ('--variants', 'fused', 'discrete')
ENTRIES: tuple[Entry, ...] = (
    Entry('fig3', ('fig3', '--full', *_PF),
          _same('', 'fig3.csv', 'fig3_summary.csv', 'fig3.png'), '~8 min'),
    Entry('fig4', ('fig4', '--full', *_PF), _same('', 'fig4.csv', 'fig4.png'), '~8 min'),
    Entry('fig5', ('fig5', '--seed', '0'),
          _same('', 'fig5.csv', 'fig5_summary.csv', 'fig5.png'), '~4 s'),
    Entry('fig9', ('fig9',), _same('', 'fig9.csv', 'fig9_summary.csv', 'fig9.png'), '~2 s'),
    Entry('fig7', ('fig7', '--traversals', '200', *_PF), _same('', 'fig7.csv', 'fig7.png'),
          '10–15 s'),
    Entry('fig10', ('fig10', '--traversals', '200', *_PF),
          _same('', 'fig10.csv', 'fig10.png'), '1–2 min'),
    Entry('pf-ablations', ('pf-ablations', *_FD, '--traversals', '200', *_PF),
          _same('', 'pf-ablations.csv', 'pf-ablations.png'), '1–2 min'),
    Entry('n-ablations', ('pf-ablations', '--variants', 'sonar-n1', 'sonar-n3', 'colour-n1',
                          'colour-n3', 'paper-colour-n5', '--traversals', '40', *_PF),
          _same('n-ablations', 'pf-ablations.csv', 'pf-ablations.png'), '1.5–3 min'),
    Entry('chroma', ('pf-ablations', '--variants', 'chroma', 'fused-chroma', '--traversals',
                     '200', *_PF),
          _same('chroma', 'pf-ablations.csv', 'pf-ablations.png'), '2–3 min'),
    Entry('no-whiten-fig10', ('fig10', '--traversals', '200', '--whiten-labels', '0', *_PF),
          _same('no-whiten', 'fig10.csv', 'fig10.png'), 'about 40 s'),
    Entry('no-whiten-fused', ('pf-ablations', '--variants', 'fused', '--whiten-labels', '0',
                              '--traversals', '200', *_PF),
          _same('no-whiten', 'pf-ablations.csv', 'pf-ablations.png'), 'about 30 s'),
    Entry('pf-tradeoff', ('pf-tradeoff', *_PF),
          _same('', 'pf-tradeoff.csv', 'pf-tradeoff_summary.csv', 'pf-tradeoff.png'),
          '20–35 s'),
    _longer('fig10', ('--traversals', '40', *_PF), 300, '~25 s'),
    _longer('fig10', ('--traversals', '40', *_PF), 1000, '~45 s'),
    _longer('pf-ablations', (*_FD, '--traversals', '40', *_PF), 300, '~25 s'),
    _longer('pf-ablations', (*_FD, '--traversals', '40', *_PF), 1000, '~45 s'),
    Entry('pf-ablations-length3000', ('pf-ablations', '--variants', 'fused', '--traversals',
                                      '20', '--length', '3000', *_PF),
          {'pf-ablations.csv': 'longer/pf-ablations_length3000.csv'}, '1.5–2 min'),
)
BY_NAME = {e.name: e for e in ENTRIES}


# -- the comparison -------------------------------------------------------------------

DEFAULT_RTOL = 1e-9


@dataclass(frozen=True)
class Tolerance:
    """How close a new float must be to the committed one: ``math.isclose``'s two bounds."""

    rel: float = DEFAULT_RTOL
    abs: float = 0.0

    def allowed(self, a: float, b: float) -> float:
        """The largest difference allowed between ``a`` and ``b``."""
        return max(self.rel * max(abs(a), abs(b)), self.abs)


# What results/README.md says drifts across machines (the image operations behind the
# colour histograms are not bit-identical across CPUs). fig9.csv: dist_3x256 cells off
# by up to 1e-5 (absolute; 0.0 on the diagonal, so no relative bound), hence 1e-4; the
# summary's means and ratio of those distances likewise. The colour and fused log scores
# (log_score, true_log_score) differ by up to 3e-15 relative, well inside the default,
# so they need no rule. Everything else re-ran exactly and gets the default.
LOOSE: dict[tuple[str, str], Tolerance] = {
    ('fig9.csv', 'dist_3x256'): Tolerance(abs=1e-4),
    **{('fig9_summary.csv', col): Tolerance(abs=1e-4)
       for col in ('mean_within', 'mean_between', 'ratio')},
}


def ignored(column: str) -> bool:
    """Columns not compared: run times (``seconds``, ``sls_seconds``, ...), machine-made."""
    return 'seconds' in column.split('_')


def tolerance(name: str, column: str) -> Tolerance:
    """The tolerance for float cells of ``column`` in results/``name``: the one rule."""
    return LOOSE.get((name, column), Tolerance())


_INT = re.compile(r'[+-]?\d+')


@dataclass
class Difference:
    """One cell beyond tolerance: 1-based data row, column, committed and new text."""

    row: int
    column: str
    committed: str
    new: str
    excess: float                 # difference / allowed difference; inf for exact cells

    def __str__(self) -> str:
        return f'row {self.row}, {self.column}: committed {self.committed!r}, new {self.new!r}'


@dataclass
class Comparison:
    """The result of comparing one new CSV with its committed version."""

    name: str
    rows_committed: int = 0
    rows_new: int = 0
    cells: int = 0
    differing: int = 0
    worst: Difference | None = None
    problems: list[str] = field(default_factory=list)   # missing rows or columns

    @property
    def ok(self) -> bool:
        """True when the files match."""
        return not self.problems and self.differing == 0

    def report(self) -> str:
        """One line (and one per problem): rows, cells compared, cells differing, worst."""
        rows = (f'{self.rows_committed} rows' if self.rows_new == self.rows_committed
                else f'{self.rows_committed} rows committed, {self.rows_new} new')
        line = (f'{"ok  " if self.ok else "DIFF"} {self.name}: {rows}, {self.cells} cells '
                f'compared, {self.differing} differ beyond tolerance')
        if self.worst is not None:
            line += f'; worst: {self.worst}'
        return '\n'.join([line] + [f'     {self.name}: {p}' for p in self.problems])


def _cell_excess(committed: str, new: str, tol: Tolerance) -> float:
    """0 when ``new`` matches ``committed``, else how far beyond tolerance (inf: exact)."""
    if committed == new:
        return 0.0
    if committed in ('True', 'False') or _INT.fullmatch(committed):
        return math.inf                      # booleans, integers: exact
    try:
        a, b = float(committed), float(new)
    except ValueError:
        return math.inf                      # strings: exact
    if math.isnan(a) or math.isnan(b):
        return 0.0 if math.isnan(a) and math.isnan(b) else math.inf
    if math.isinf(a) or math.isinf(b):
        return 0.0 if a == b else math.inf
    diff = abs(a - b)
    allowed = tol.allowed(a, b)
    if diff <= allowed:
        return 0.0
    return diff / allowed if allowed > 0 else math.inf


def compare_csv(committed: Path, new: Path, name: str | None = None) -> Comparison:
    """Compare a new CSV with the committed one, row by row and cell by cell.

    Columns for which :func:`ignored` is true are skipped. Integers, booleans and strings
    must be equal; floats within :func:`tolerance` of ``name`` (the path relative to
    results/, default the file name). Missing or extra rows and columns are problems;
    the common rows and columns are still compared.
    """
    name = name or committed.name
    with committed.open(newline='') as fh:
        old_rows = list(csv.reader(fh))
    with new.open(newline='') as fh:
        new_rows = list(csv.reader(fh))
    old_head, old_rows = (old_rows[0], old_rows[1:]) if old_rows else ([], [])
    new_head, new_rows = (new_rows[0], new_rows[1:]) if new_rows else ([], [])
    res = Comparison(name, len(old_rows), len(new_rows))
    missing = [c for c in old_head if c not in new_head]
    extra = [c for c in new_head if c not in old_head]
    if missing:
        res.problems.append(f'columns missing: {", ".join(missing)}')
    if extra:
        res.problems.append(f'columns not in the committed file: {", ".join(extra)}')
    if len(new_rows) != len(old_rows):
        res.problems.append(f'{len(old_rows)} rows committed, {len(new_rows)} new')
    cols = [(c, old_head.index(c), new_head.index(c), tolerance(name, c))
            for c in old_head if c in new_head and not ignored(c)]
    for r, (old, cur) in enumerate(zip(old_rows, new_rows), start=1):
        if len(old) != len(old_head) or len(cur) != len(new_head):
            res.problems.append(f'row {r} has a wrong number of cells')
            continue
        for col, i, j, tol in cols:
            res.cells += 1
            excess = _cell_excess(old[i], cur[j], tol)
            if excess > 0:
                res.differing += 1
                if res.worst is None or excess > res.worst.excess:
                    res.worst = Difference(r, col, old[i], cur[j], excess)
    return res


# -- running --------------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        fail(message)


def fail(message: str) -> NoReturn:
    """One line on stderr, exit 2."""
    print(f'{PROG}: error: {message}', file=sys.stderr)
    sys.exit(2)


def command(entry: Entry, out: Path, jobs: int | None = None) -> list[str]:
    """The subprocess argv of ``entry`` writing to ``out``, ``--jobs`` replaced if given."""
    argv = list(entry.argv)
    if jobs is not None:
        if '--jobs' in argv:
            argv[argv.index('--jobs') + 1] = str(jobs)
        else:
            argv += ['--jobs', str(jobs)]
    return [sys.executable, '-m', 'topomap_ros.cli', 'experiment', *argv,
            '--out-dir', str(out)]


def reproduce(entry: Entry, out_dir: Path, jobs: int | None) -> None:
    """Run ``entry`` and leave its files under ``out_dir`` as results/ keeps them."""
    run_dir = out_dir / '_runs' / entry.name if entry.renamed else out_dir / entry.subdir
    argv = command(entry, run_dir, jobs)
    print(f'== {entry.name} ({entry.time}): topomap experiment '
          f'{" ".join(argv[4:])}', flush=True)
    start = time.monotonic()
    env = dict(os.environ)   # this checkout's package, whatever is installed
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    code = subprocess.call(argv, cwd=ROOT, env=env)
    if code != 0:
        fail(f'{entry.name}: topomap experiment exited with {code}')
    for written, kept in entry.files.items():
        if not (run_dir / written).is_file():
            fail(f'{entry.name}: {run_dir / written} was not written')
        if entry.renamed:
            (out_dir / kept).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(run_dir / written, out_dir / kept)
    print(f'   {entry.name}: {time.monotonic() - start:.0f} s', flush=True)


def check(entries: list[Entry], out_dir: Path) -> int:
    """Compare the entries' CSVs in ``out_dir`` with results/: 0 all match, 1 some differ."""
    names = [n for e in entries for n in e.csvs()]
    for n in names:
        for path in (RESULTS / n, out_dir / n):
            if not path.is_file():
                fail(f'missing {path}')
    print(f'checking {len(names)} CSVs of {out_dir} against results/ '
          f'(seconds ignored, PNGs not compared)')
    results = [compare_csv(RESULTS / n, out_dir / n, n) for n in names]
    for res in results:
        print(res.report())
    bad = [r.name for r in results if not r.ok]
    print(f'{len(results) - len(bad)} of {len(results)} match'
          + (f'; differ: {", ".join(bad)}' if bad else ''))
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    """Entry point: run (and check) the selected entries."""
    ap = _Parser(prog=PROG, description=__doc__.split('\n\n')[0])
    ap.add_argument('--out-dir', type=Path, default=ROOT / 'out' / 'results',
                    help='where the new files go (default out/results)')
    ap.add_argument('--only', nargs='+', metavar='NAME', help='these entries (see --list)')
    ap.add_argument('--jobs', type=int, help='--jobs for every command (default as recorded)')
    ap.add_argument('--check', action='store_true', help='compare with results/ after running')
    ap.add_argument('--check-only', action='store_true',
                    help='do not run; compare an existing --out-dir with results/')
    ap.add_argument('--list', action='store_true', help='list the entries and their times')
    args = ap.parse_args(argv)
    if args.only:
        unknown = [n for n in args.only if n not in BY_NAME]
        if unknown:
            fail(f'unknown entry {unknown[0]!r} (--list names them)')
    if args.jobs == 0:
        fail('--jobs must be an integer other than 0')
    entries = [BY_NAME[n] for n in dict.fromkeys(args.only)] if args.only else list(ENTRIES)
    if args.list:
        for e in entries:
            print(f'{e.name:24s} {e.time:>12s}  topomap experiment {" ".join(e.argv)}')
        return 0
    out_dir = args.out_dir.resolve()
    if args.check_only:
        if not out_dir.is_dir():
            fail(f'missing {out_dir}')
        return check(entries, out_dir)
    if out_dir == RESULTS.resolve():
        fail('--out-dir must not be results/ (the committed records)')
    for e in entries:
        reproduce(e, out_dir, args.jobs)
    return check(entries, out_dir) if args.check else 0


if __name__ == '__main__':
    sys.exit(main())
