"""Tests of tools/reproduce_results.py: the CSV comparison, the manifest, one real re-run."""

import csv
import importlib.util
import re
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'results'

_spec = importlib.util.spec_from_file_location('reproduce_results',
                                               ROOT / 'tools' / 'reproduce_results.py')
rr = importlib.util.module_from_spec(_spec)
sys.modules['reproduce_results'] = rr      # dataclasses look their module up
_spec.loader.exec_module(rr)

HEAD = ['kind', 'seed', 'n_vertices', 'isomorphic', 'hausdorff', 'log_score', 'seconds']
ROWS = [['rgb_hist_5x5x5', '3757552657', '13', 'False', '0.4183349609375',
         '-230.6316380005432', '0.53'],
        ['rgb_hist_5x5x5', '673228719', '11', 'True', '0.5023464626736112',
         '-241.52384609079866', '0.25']]


def _write(path, head, rows):
    with path.open('w', newline='') as fh:
        csv.writer(fh).writerows([head, *rows])
    return path


def _compare(tmp_path, head=HEAD, rows=ROWS, name='fig10.csv', old_head=HEAD, old_rows=ROWS):
    (tmp_path / 'old').mkdir(exist_ok=True)
    (tmp_path / 'new').mkdir(exist_ok=True)
    old = _write(tmp_path / 'old' / name, old_head, old_rows)
    new = _write(tmp_path / 'new' / name, head, rows)
    return rr.compare_csv(old, new, name)


def _changed(row, col, value, rows=ROWS):
    out = [list(r) for r in rows]
    out[row][HEAD.index(col)] = value
    return out


def test_identical_files_match(tmp_path):
    res = _compare(tmp_path)
    assert res.ok and res.differing == 0 and res.worst is None
    assert res.rows_committed == res.rows_new == 2
    assert res.cells == 2 * 6                        # seconds not compared
    assert ' 0 differ' in res.report() and res.report().startswith('ok')


def test_seconds_are_ignored(tmp_path):
    res = _compare(tmp_path, rows=_changed(0, 'seconds', '99.0'))
    assert res.ok
    for col in ('seconds', 'sls_seconds', 'exact_seconds', 'sls_seconds_mean'):
        assert rr.ignored(col)
    assert not rr.ignored('log_score') and not rr.ignored('secondsish')


@pytest.mark.parametrize('col, value', [
    ('n_vertices', '12'),                 # a count
    ('isomorphic', 'True'),               # a boolean
    ('kind', 'sonar_radius'),             # a string
    ('seed', '3757552658'),               # 3e-10 relative, but an integer
    ('log_score', '-230.6316'),           # 2e-7 relative
    ('hausdorff', 'nan'),
])
def test_a_changed_cell_differs(tmp_path, col, value):
    res = _compare(tmp_path, rows=_changed(0, col, value))
    assert not res.ok
    assert res.differing == 1
    assert res.worst.column == col and res.worst.new == value
    assert res.report().startswith('DIFF')
    assert f'{col}: committed' in res.report()


def test_floats_within_the_default_tolerance_match(tmp_path):
    a = float(ROWS[0][HEAD.index('log_score')])
    assert _compare(tmp_path, rows=_changed(0, 'log_score', repr(a * (1 + 3e-15)))).ok
    assert _compare(tmp_path, rows=_changed(0, 'log_score', repr(a * (1 + 5e-10)))).ok
    assert not _compare(tmp_path, rows=_changed(0, 'log_score', repr(a * (1 + 2e-9)))).ok


def test_worst_cell_is_reported(tmp_path):
    rows = _changed(0, 'hausdorff', '0.4183351')                      # a little off
    rows = _changed(1, 'hausdorff', '0.6', rows)                      # far off
    res = _compare(tmp_path, rows=rows)
    assert res.differing == 2
    assert (res.worst.row, res.worst.column) == (2, 'hausdorff')
    assert "row 2, hausdorff: committed '0.5023464626736112', new '0.6'" in res.report()


def test_a_missing_row_differs(tmp_path):
    res = _compare(tmp_path, rows=ROWS[:1])
    assert not res.ok and res.differing == 0
    assert '2 rows committed, 1 new' in res.report()
    assert not _compare(tmp_path, rows=ROWS + ROWS[:1]).ok


def test_a_missing_or_extra_column_differs(tmp_path):
    drop = HEAD.index('isomorphic')
    res = _compare(tmp_path, head=[c for c in HEAD if c != 'isomorphic'],
                   rows=[[v for i, v in enumerate(r) if i != drop] for r in ROWS])
    assert not res.ok and 'columns missing: isomorphic' in res.report()
    assert res.cells == 2 * 5
    res = _compare(tmp_path, head=HEAD + ['extra'], rows=[r + ['1'] for r in ROWS])
    assert not res.ok and 'extra' in res.report()


def test_a_row_with_a_wrong_number_of_cells_differs_and_the_others_are_compared(tmp_path):
    rows = [ROWS[0][:-1], ROWS[1]]       # only the (ignored) seconds cell is missing
    res = _compare(tmp_path, rows=rows)
    assert not res.ok and res.differing == 0 and res.cells == 6
    assert 'fig10.csv: row 1 has a wrong number of cells' in res.report()


@pytest.mark.parametrize('committed, new, ok', [
    ('nan', 'NaN', True),                 # the same value written another way
    ('nan', '0.0', False),
    ('inf', 'Infinity', True),
    ('inf', '1e308', False),              # no tolerance makes a number infinite
    ('-inf', 'inf', False),
])
def test_nan_and_infinity_match_only_themselves(tmp_path, committed, new, ok):
    res = _compare(tmp_path, rows=_changed(0, 'hausdorff', new),
                   old_rows=_changed(0, 'hausdorff', committed))
    assert res.ok is ok, res.report()


def test_columns_may_move(tmp_path):
    order = list(reversed(range(len(HEAD))))
    res = _compare(tmp_path, head=[HEAD[i] for i in order],
                   rows=[[r[i] for i in order] for r in ROWS])
    assert res.ok and res.cells == 12


FIG9_HEAD = ['i', 'j', 'dist_3x256', 'dist_5x5x5']
FIG9_ROWS = [['0', '0', '0.0', '0.0'], ['0', '1', '0.3221435546875', '0.180511474609375']]


@pytest.mark.parametrize('col, delta, ok', [
    ('dist_3x256', 1e-5, True),           # results/README.md: off by up to 1e-5 elsewhere
    ('dist_3x256', -9e-5, True),
    ('dist_3x256', 1e-3, False),          # far beyond that
    ('dist_5x5x5', 1e-5, False),          # re-ran exactly: the default
])
def test_colour_drift_of_fig9(tmp_path, col, delta, ok):
    for row in (0, 1):                    # 0.0 on the diagonal, too: an absolute bound
        rows = [list(r) for r in FIG9_ROWS]
        i = FIG9_HEAD.index(col)
        rows[row][i] = repr(float(rows[row][i]) + delta)
        res = _compare(tmp_path, FIG9_HEAD, rows, 'fig9.csv', FIG9_HEAD, FIG9_ROWS)
        assert res.ok is ok, res.report()
    # the rule is the file's: the same column elsewhere gets the default
    res = _compare(tmp_path, FIG9_HEAD, rows, 'other.csv', FIG9_HEAD, FIG9_ROWS)
    assert not res.ok


def test_tolerance_rule():
    assert rr.tolerance('fig10.csv', 'log_score') == rr.Tolerance(rel=1e-9)
    assert rr.tolerance('fig9.csv', 'dist_3x256').abs == 1e-4
    assert rr.tolerance('fig9_summary.csv', 'ratio').abs == 1e-4
    assert rr.tolerance('fig9_summary.csv', 'nn_accuracy') == rr.Tolerance()


# -- the manifest against results/README.md ------------------------------------------

def _expand(span):
    """`longer/fig10_length{300,1000}.csv` -> both names."""
    m = re.search(r'\{([^}]*)\}', span)
    if not m:
        return [span]
    return [span[:m.start()] + part + span[m.end():] for part in m.group(1).split(',')]


def readme_commands():
    """{command: (kept CSVs, time text)} from the command cells of results/README.md."""
    out = {}
    for line in (RESULTS / 'README.md').read_text().splitlines():
        cells = line.split('|')
        if len(cells) < 4 or '`topomap experiment' not in cells[2]:
            continue
        files = [f for span in re.findall(r'`([^`]*)`', cells[1]) for f in _expand(span)
                 if f.endswith('.csv')]
        cmd = re.search(r'`(topomap experiment [^`]*)`', cells[2]).group(1)
        if '--length L' in cmd:                         # one row for several lengths
            for length in {re.search(r'length(\d+)', f).group(1) for f in files}:
                out[cmd.replace('--length L', f'--length {length}')] = (
                    {f for f in files if f'length{length}.' in f}, cells[2])
        else:
            out[cmd] = (set(files), cells[2])
    return out


def manifest_commands():
    out = {}
    for e in rr.ENTRIES:
        where = 'DIR' if e.renamed else '/'.join(filter(None, ['results', e.subdir]))
        out[f'topomap experiment {" ".join(e.argv)} --out-dir {where}'] = (set(e.csvs()),
                                                                           e.time)
    return out


def test_manifest_matches_the_readme_commands():
    readme, manifest = readme_commands(), manifest_commands()
    assert len(readme) >= 14
    assert set(manifest) == set(readme)
    for cmd, (files, time_) in manifest.items():
        assert files == readme[cmd][0], cmd
        assert time_ in readme[cmd][1], (cmd, time_)  # the time results/README.md gives


def test_every_committed_csv_is_in_the_manifest():
    committed = {str(p.relative_to(RESULTS)) for p in RESULTS.rglob('*.csv')}
    kept = [n for e in rr.ENTRIES for n in e.csvs()]
    assert len(kept) == len(set(kept))
    assert set(kept) == committed
    assert len(rr.BY_NAME) == len(rr.ENTRIES)


def test_jobs_is_passed_on(tmp_path):
    argv = rr.command(rr.BY_NAME['fig7'], tmp_path, 1)
    assert argv[argv.index('--jobs') + 1] == '1' and argv.count('--jobs') == 1
    assert argv[-2:] == ['--out-dir', str(tmp_path)]
    assert rr.command(rr.BY_NAME['fig9'], tmp_path, 3)[-4:-2] == ['--jobs', '3']
    assert '--jobs' not in rr.command(rr.BY_NAME['fig9'], tmp_path)


# -- the command line ----------------------------------------------------------------

def _one_line_error(capsys, *argv):
    with pytest.raises(SystemExit) as exc:
        rr.main(list(argv))
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert len(err.splitlines()) == 1 and err.startswith('reproduce_results.py: error: ')
    return err


def test_bad_arguments_and_missing_files_exit_2(tmp_path, capsys):
    assert 'nope' in _one_line_error(capsys, '--only', 'nope', '--list')
    _one_line_error(capsys, '--jobs', 'x')
    _one_line_error(capsys, '--bogus')
    assert 'missing' in _one_line_error(capsys, '--check-only', '--out-dir',
                                        str(tmp_path / 'none'))
    err = _one_line_error(capsys, '--check-only', '--only', 'fig9', '--out-dir', str(tmp_path))
    assert 'fig9.csv' in err


def test_list_names_every_entry(capsys):
    assert rr.main(['--list']) == 0
    out = capsys.readouterr().out
    assert [line.split()[0] for line in out.splitlines()] == [e.name for e in rr.ENTRIES]
    assert '~8 min' in out


def test_fig9_reproduces_the_committed_record(tmp_path, capsys):
    """The real thing: fig9 re-run by the script matches results/ (2 s of work)."""
    out = tmp_path / 'out'
    assert rr.main(['--only', 'fig9', '--check', '--out-dir', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'ok   fig9.csv: 2025 rows, 16200 cells compared, 0 differ' in text
    assert '2 of 2 match' in text
    # and a changed cell of it is found
    rows = list(csv.reader((out / 'fig9.csv').open()))
    col = rows[0].index('dist_5x5x5')
    rows[7][col] = repr(float(rows[7][col]) + 0.01)
    _write(out / 'fig9.csv', rows[0], rows[1:])
    assert rr.main(['--check-only', '--only', 'fig9', '--out-dir', str(out)]) == 1
    text = capsys.readouterr().out
    assert 'DIFF fig9.csv: 2025 rows, 16200 cells compared, 1 differ' in text
    assert 'worst: row 7, dist_5x5x5' in text
    shutil.rmtree(out)
