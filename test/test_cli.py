"""Tests of the ``topomap`` command: exit codes, one-line errors, real inductions."""

import json
import os
import stat
import subprocess
import sys
import types
from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from _cli_run import assert_one_line_error, run

from topomap_ros import cli
from topomap_ros.core import mapio


def labelled(edges, labels):
    G = nx.Graph(edges)
    nx.set_node_attributes(G, labels, 'label')
    return G


# A 6-cycle with two aliased pairs: A B C A B D (vertex 0..5).
CYCLE = labelled([(i, (i + 1) % 6) for i in range(6)],
                 dict(enumerate(['A', 'B', 'C', 'A', 'B', 'D'])))


@pytest.fixture
def files(tmp_path):
    """A few input files in tmp_path."""
    grams = tmp_path / 'g.txt'
    grams.write_text('A B A\nB A B\n')
    history = tmp_path / 'h.txt'
    history.write_text('A\nB\nA\n')
    return types.SimpleNamespace(dir=tmp_path, grams=grams, history=history)


# ------------------------------------------------------------------ bad input -> exit 2

def test_missing_input_file(files, capsys):
    code, _, err = run(['induce', '--grams', files.dir / 'nope.txt', '--n', 3,
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, 'nope.txt', 'no such file')


def test_malformed_json_history(files, capsys):
    bad = files.dir / 'h.json'
    bad.write_text('["A", "B"')
    code, _, err = run(['induce', '--history', bad, '--n', 1, '--out', files.dir / 'm.json'],
                       capsys)
    assert_one_line_error(code, err, 'h.json', 'malformed JSON')


def test_malformed_map_json(files, capsys):
    bad = files.dir / 'a.json'
    bad.write_text('{"nodes": [')
    code, _, err = run(['isomorphic', bad, bad], capsys)
    assert_one_line_error(code, err, 'a.json', 'malformed JSON')


@pytest.mark.parametrize('top, words', [
    ({'n': 4}, '"n" must be an odd gram length'),
    ({'assignment': [0, 9]}, 'assignment entry 1 (9) is not a node of the map'),
])
def test_isomorphic_refuses_a_map_the_writer_would_not_write(files, capsys, top, words):
    # mapio's reader is now as strict as its writer; was: exit 0 on such a map
    bad = files.dir / 'a.json'
    bad.write_text(json.dumps({**mapio.map_to_json(CYCLE), **top}))
    good = mapio.write_map_json(files.dir / 'b.json', CYCLE)
    code, _, err = run(['isomorphic', bad, good], capsys)
    assert_one_line_error(code, err, 'a.json', words)


def test_grams_of_mixed_length(files, capsys):
    files.grams.write_text('A B A\nB A B\nA B\n')
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3,
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, 'line 3 has 2 labels')


def test_grams_length_differs_from_n(files, capsys):
    code, _, err = run(['induce', '--grams', files.grams, '--n', 5,
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, 'length 3', '--n is 5')


@pytest.mark.parametrize('n', [0, -1, 2, 4, 10001])
def test_n_even_or_out_of_range(files, capsys, n):
    code, _, err = run(['induce', '--grams', files.grams, '--n', n,
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, f'--n must be odd and in 1..9999, got {n}')


def test_grams_count_refuses_an_n_of_hours_at_once(files, capsys):
    g = files.dir / 'g.json'
    G = nx.path_graph(4)
    nx.set_node_attributes(G, {v: 'AB'[v % 2] for v in G}, 'label')
    mapio.write_map_json(g, G)
    code, _, err = run(['grams', '--graph', g, '--n', 10 ** 6 + 1, '--count'], capsys)
    assert_one_line_error(code, err, '--n must be odd and in 1..9999')   # ran for minutes
    code, out, _ = run(['grams', '--graph', g, '--n', 9999, '--count'], capsys)
    assert code == 0 and out.strip() == '2'     # ABAB... and BABA...


def test_history_shorter_than_n(files, capsys):
    code, _, err = run(['induce', '--history', files.history, '--n', 5,
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, 'h.txt', 'history has 3 labels', 'n = 5')


def test_out_that_is_a_fifo_is_refused_before_induction(files, capsys, monkeypatch):
    # was: the FIFO was replaced by a regular file after the induction
    calls = []
    fake = types.SimpleNamespace(induce_sls=lambda *a, **k: calls.append(a))
    monkeypatch.setitem(sys.modules, 'topomap_ros.core.sls', fake)
    fifo = files.dir / 'fifo'
    os.mkfifo(fifo)
    link = files.dir / 'm.json'
    link.symlink_to('fifo')
    for out in (fifo, link):
        code, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--out', out],
                           capsys)
        assert_one_line_error(code, err, f'--out {out}: is a FIFO')
        assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert calls == [] and link.is_symlink()


def test_out_that_is_a_symbolic_link_writes_its_target(files, capsys):
    # was: the link became a regular file and its target kept the old map
    (files.dir / 'maps').mkdir()
    target = files.dir / 'maps' / 'latest.json'
    target.write_text('old')
    link = files.dir / 'latest.json'
    link.symlink_to('maps/latest.json')
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--seed', 0, '--out', link],
                       capsys)
    assert code == 0, err
    assert link.is_symlink()
    G, meta = mapio.read_map_json(target)
    assert meta['n'] == 3
    assert sorted(lab for _, lab in G.nodes(data='label')) == ['A', 'B']
    dangling = files.dir / 'none.json'       # a link to a missing folder: said before work
    dangling.symlink_to('nowhere/m.json')
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--out', dangling], capsys)
    assert_one_line_error(code, err, f'--out {dangling}: folder', 'nowhere does not exist')


def test_an_out_that_is_an_input_file_is_refused_and_the_input_kept(files, capsys):
    # was: the input was overwritten by the output (grams --graph G --out G lost G)
    mapio.write_map_json(files.dir / 'c.json', CYCLE)
    truth = files.dir / 'truth.svg'              # map JSON under a picture's name
    truth.write_text((files.dir / 'c.json').read_text())
    link = files.dir / 'link.txt'
    link.symlink_to('g.txt')
    cases = [
        (['induce', '--grams', files.grams, '--n', 3, '--out', files.grams], files.grams,
         '--grams'),
        (['induce', '--history', files.history, '--n', 1, '--out', link], files.history,
         None),
        (['induce', '--grams', link, '--n', 3, '--out', files.grams], files.grams, '--grams'),
        (['grams', '--graph', files.dir / 'c.json', '--n', 3, '--out',
          files.dir / '.' / 'c.json'], files.dir / 'c.json', '--graph'),
        (['draw', files.dir / 'c.json', '--truth', truth, '--out', truth], truth, '--truth'),
    ]
    for argv, kept, option in cases:
        before = Path(kept).read_bytes()
        code, _, err = run(argv, capsys)
        if option is None:                       # a link to another file: written through
            assert code == 0, err
            continue
        assert_one_line_error(code, err, f'--out {argv[-1]}: is the {option} file it reads')
        assert Path(kept).read_bytes() == before
    assert mapio.read_map_json(files.grams)[1]['n'] == 1     # the link's target: written


def test_out_in_missing_folder_is_checked_before_induction(files, capsys, monkeypatch):
    calls = []
    fake = types.SimpleNamespace(induce_sls=lambda *a, **k: calls.append(a))
    monkeypatch.setitem(sys.modules, 'topomap_ros.core.sls', fake)
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3,
                        '--out', files.dir / 'no' / 'm.json'], capsys)
    assert_one_line_error(code, err, 'does not exist')
    assert calls == []
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--out', files.dir],
                       capsys)
    assert_one_line_error(code, err, 'is a directory')
    assert calls == []
    # a trailing slash names a folder, even one that does not exist yet
    graph = files.dir / 'm.json'
    mapio.write_map_json(graph, labelled([(0, 1)], {0: 'A', 1: 'B'}))
    for cmd in (['induce', '--grams', files.grams, '--n', 3],
                ['grams', '--graph', graph, '--n', 3]):
        code, _, err = run([*cmd, '--out', f'{files.dir}/new/'], capsys)
        assert_one_line_error(code, err, 'names a folder')
        assert not (files.dir / 'new').exists()
    assert calls == []


def test_grams_with_method_pf(files, capsys):
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--method', 'pf',
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, '--method pf needs a history', 'not --grams')


def test_fingerprints_with_method_sls(files, capsys):
    fp = files.dir / 'f.json'
    fp.write_text(json.dumps({'fingerprints': [[1.0], [2.0], [1.0]]}))
    code, _, err = run(['induce', '--fingerprints', fp, '--n', 1, '--method', 'sls',
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, '--method sls needs discrete labels')


def test_bad_fingerprints_file(files, capsys):
    fp = files.dir / 'f.json'
    fp.write_text(json.dumps({'fingerprints': [[1.0, 2.0], [2.0]]}))
    code, _, err = run(['induce', '--fingerprints', fp, '--n', 1,
                        '--out', files.dir / 'm.json'], capsys)
    assert_one_line_error(code, err, 'fingerprint 1 has 1 values')


@pytest.mark.parametrize('argv, needle', [
    (['induce', '--grams', 'g.txt', '--n', '3', '--method', 'magic', '--out', 'm.json'],
     "invalid choice: 'magic'"),
    (['induce', '--grams', 'g.txt', '--out', 'm.json'], 'required: --n'),
    (['induce', '--n', '3', '--out', 'm.json'], 'one of the arguments'),
    (['induce', '--grams', 'g.txt', '--history', 'h.txt', '--n', '3', '--out', 'm.json'],
     'not allowed with'),
    # 'expected an integer' as the checked options say it (was argparse's 'invalid int value')
    (['induce', '--grams', 'g.txt', '--n', 'three', '--out', 'm.json'],
     "argument --n: expected an integer, got 'three'"),
    (['grams', '--graph', 'g.json', '--n', '3.0'], "argument --n: expected an integer, got '3.0'"),
    (['experiment', 'fig9', '--bins', 'five'], "argument --bins: expected an integer"),
    (['experiment', 'fig7', '--passes', 'x'], "argument --passes: expected an integer"),
    (['induce', '--grams', 'g.txt', '--n', '3', '--restarts', '0', '--out', 'm.json'],
     "argument --restarts: expected an integer in 1..100000, got '0'"),
    (['induce', '--grams', 'g.txt', '--n', '3', '--restarts', '1000000000', '--out', 'm.json'],
     'expected an integer in 1..100000'),         # was a run of days
    (['induce', '--grams', 'g.txt', '--n', '3', '--max-trials', '-2', '--out', 'm.json'],
     "argument --max-trials: expected an integer >= 1, got '-2'"),
    (['frobnicate'], 'invalid choice'),
    ([], 'required: COMMAND'),
])
def test_usage_errors_are_one_line_exit_2(capsys, argv, needle):
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err, needle)


def test_experiment_errors(capsys):
    code, _, err = run(['experiment', 'nope'], capsys)
    assert_one_line_error(code, err, "unknown experiment 'nope'")
    code, _, err = run(['experiment'], capsys)
    assert_one_line_error(code, err, '--list')


def test_options_before_an_experiments_name_get_the_command_as_it_should_be(capsys):
    # was: "unrecognized arguments: --traversals", as if fig7 had no such option
    code, _, err = run(['-v', 'experiment', '--traversals', 5, '--jobs', 1, 'fig7',
                        '--seed', 3], capsys)
    assert_one_line_error(code, err, "an experiment's options go after its name: "
                          'topomap experiment fig7 --traversals 5 --jobs 1 --seed 3')
    code, out, _ = run(['experiment', '--list', 'fig7'], capsys)   # --list still lists
    assert code == 0 and out.startswith('fig3 ')


def test_subprocess_has_no_traceback(tmp_path):
    """The real entry point: exit code 2 and a single stderr line."""
    proc = subprocess.run([sys.executable, '-m', 'topomap_ros.cli', 'induce', '--grams',
                           str(tmp_path / 'missing.txt'), '--n', '3', '--out',
                           str(tmp_path / 'm.json')], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.count('\n') == 1 and 'Traceback' not in proc.stderr
    assert proc.stderr.startswith('topomap: error: ')


# ------------------------------------------------------------------ exit 1 paths (stubbed)

@dataclass
class _SLS:
    graph: object
    success: bool
    sizes: list
    first_success: object
    trials: int


@dataclass
class _Exact:
    status: str
    graph: object
    size: object
    lower_bound: object
    unique: object
    seconds: float


def test_sls_failure_exits_1_and_writes_nothing(files, capsys, monkeypatch):
    fake = types.SimpleNamespace(
        induce_sls=lambda gamma, n, **kw: _SLS(None, False, [None] * kw['restarts'], None, 7))
    monkeypatch.setitem(sys.modules, 'topomap_ros.core.sls', fake)
    out = files.dir / 'm.json'
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--restarts', 4,
                        '--out', out], capsys)
    assert code == 1
    assert 'no 3-consistent map found in 4 restarts' in err and 'try more' in err
    assert not out.exists()
    files.grams.write_text('A B C\n')          # its reverse C B A is missing
    code, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--out', out], capsys)
    assert code == 1 and 'A B C is an n-gram but its reverse is not' in err
    assert err.count('\n') == 1


@pytest.mark.parametrize('result, code, needle, written', [
    (_Exact('infeasible', None, None, 3, None, 0.1), 1, 'no 3-consistent map exists', False),
    (_Exact('unknown', None, None, 2, None, 1.0), 1, 'time limit reached before any', False),
    (_Exact('unknown', CYCLE, 6, 4, None, 1.0), 0, 'not proven smallest', True),
])
def test_exact_status_exit_codes(files, capsys, monkeypatch, result, code, needle, written):
    fake = types.SimpleNamespace(solve_exact=lambda gamma, n, **kw: result)
    monkeypatch.setitem(sys.modules, 'topomap_ros.core.exact', fake)
    out = files.dir / 'm.json'
    got, _, err = run(['induce', '--grams', files.grams, '--n', 3, '--method', 'exact',
                       '--time-limit', 1, '--out', out], capsys)
    assert got == code
    assert needle in err
    assert out.exists() == written
    if written:
        _, meta = mapio.read_map_json(out)
        assert meta['status'] == 'unknown' and meta['optimal'] is False
        assert meta['lower_bound'] == 4


# ------------------------------------------------------------------ track_history

def test_track_history_unique_walk():
    # C=2 -> B=1 (not 4: not adjacent to 2) -> A=0 -> D=5 -> B=4 -> A=3.
    walk, unique = cli.track_history(CYCLE, ['C', 'B', 'A', 'D', 'B', 'A'])
    assert walk == [2, 1, 0, 5, 4, 3] and unique


def test_track_history_ambiguous_and_impossible():
    # A-B alone: vertices (0,1) or (3,4) -> two walks; the smallest id is chosen at the end.
    walk, unique = cli.track_history(CYCLE, ['A', 'B'])
    assert walk == [0, 1] and not unique
    assert cli.track_history(CYCLE, ['C', 'D']) == (None, False)      # not adjacent
    assert cli.track_history(CYCLE, ['Z']) == (None, False)           # unknown label


def test_track_history_with_u_turns():
    walk, unique = cli.track_history(CYCLE, ['D', 'A', 'D', 'B'])
    assert walk == [5, 0, 5, 4] and unique


# ------------------------------------------------------------------ real inductions

def _env():
    """A 25-vertex aliased grid that is identifiable at n = 3 (checked by exact)."""
    from topomap_ros.core.environments import grid_environment
    return grid_environment(25, 'half', 0.75, seed=1)


def _history(G, length=3000, seed=1):
    from topomap_ros.core.environments import history_of, random_traversal
    return history_of(G, random_traversal(G, length, seed=seed))


def test_induce_sls_from_history_and_isomorphic(tmp_path, capsys):
    from topomap_ros.core.grams import grams_of_graph, grams_of_history
    G = _env()
    walk_labels = _history(G)
    assert grams_of_history(walk_labels, 3) == grams_of_graph(G, 3)     # exhaustive
    hist = tmp_path / 'h.txt'
    hist.write_text('\n'.join(walk_labels) + '\n')
    out = tmp_path / 'm.json'
    code, stdout, err = run(['induce', '--history', hist, '--n', 3, '--restarts', 5,
                             '--seed', 7, '--out', out], capsys)
    assert code == 0, err
    M, meta = mapio.read_map_json(out)
    assert meta['n'] == 3 and meta['method'] == 'sls' and meta['seed'] == 7
    assert meta['schema'] == 'topomap_ros/map/1'
    assign = meta['assignment']
    assert len(assign) == len(walk_labels)
    # the assignment is a walk in the map with the history's labels
    assert [M.nodes[v]['label'] for v in assign] == walk_labels
    assert all(M.has_edge(u, v) for u, v in zip(assign, assign[1:]))
    assert meta['current_place'] == assign[-1]
    # the same map from the same seed (reproducible)
    out2 = tmp_path / 'm2.json'
    assert run(['induce', '--history', hist, '--n', 3, '--restarts', 5, '--seed', 7,
                '--out', out2], capsys)[0] == 0
    assert json.loads(out.read_text()) == json.loads(out2.read_text())
    # isomorphic to itself -> 0; to a different graph -> 1
    gt = tmp_path / 'gt.json'
    mapio.write_map_json(gt, G)
    other = tmp_path / 'other.json'
    mapio.write_map_json(other, CYCLE)
    code, stdout, _ = run(['isomorphic', out, out2], capsys)
    assert code == 0 and stdout.strip() == 'isomorphic'
    code, stdout, _ = run(['isomorphic', out, gt], capsys)     # identifiable -> recovered
    assert code == 0 and stdout.strip() == 'isomorphic'
    code, stdout, _ = run(['isomorphic', gt, other], capsys)
    assert code == 1 and stdout.strip() == 'not isomorphic'


def test_induce_sls_from_grams_file(tmp_path, capsys):
    from topomap_ros.core.grams import grams_of_graph
    from topomap_ros.core.isomorphism import is_label_isomorphic
    gfile = tmp_path / 'g.txt'
    # CYCLE is identifiable at n = 5 (not at 3: a smaller-or-other 6-vertex map exists)
    gfile.write_text('\n'.join(' '.join(g) for g in sorted(grams_of_graph(CYCLE, 5))))
    out = tmp_path / 'm.graphml'
    code, _, err = run(['induce', '--grams', gfile, '--n', 5, '--seed', 1, '--out', out],
                       capsys)
    assert code == 0, err
    M = mapio.read_graphml(out)
    assert 'assignment' not in M.graph and M.graph['n'] == 5
    assert is_label_isomorphic(M, CYCLE)


def test_induce_exact_from_history(tmp_path, capsys):
    from topomap_ros.core.isomorphism import is_label_isomorphic
    from topomap_ros.core.environments import random_traversal
    walk = random_traversal(CYCLE, 400, seed=2)
    labels = [CYCLE.nodes[v]['label'] for v in walk]
    hist = tmp_path / 'h.json'
    hist.write_text(json.dumps(labels))
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--history', hist, '--n', 5, '--method', 'exact',
                        '--time-limit', 30, '--out', out], capsys)
    assert code == 0, err
    M, meta = mapio.read_map_json(out)
    assert meta['method'] == 'exact' and meta['status'] == 'optimal' and meta['optimal']
    assert meta['unique'] is True and is_label_isomorphic(M, CYCLE)
    assert [M.nodes[v]['label'] for v in meta['assignment']] == labels


def test_induce_exact_incomplete_history_is_infeasible(tmp_path, capsys):
    """A history whose grams are not closed under reversal has no consistent map."""
    hist = tmp_path / 'h.txt'
    hist.write_text('A\nB\nC\nD\n')                 # A B C but never C B A
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--history', hist, '--n', 3, '--method', 'exact',
                        '--out', out], capsys)
    assert code == 1 and 'no 3-consistent map exists' in err and not out.exists()


def test_induce_pf_from_fingerprints(tmp_path, capsys):
    rng = np.random.default_rng(0)
    means = {0: 1.0, 1: 2.0, 2: 3.0}
    walk = [0, 1, 2, 1, 0, 1, 2, 1, 0, 1, 2, 1, 0]
    fps = np.array([[means[v] + 0.01 * rng.standard_normal()] for v in walk])
    path = tmp_path / 'f.npy'
    np.save(path, fps)
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--particles', 4,
                        '--seed', 0, '--out', out], capsys)
    assert code == 0, err
    M, meta = mapio.read_map_json(out)
    assert meta['method'] == 'pf' and len(meta['assignment']) == len(walk)
    assert set(meta['assignment']) <= set(M.nodes)
    assert meta['current_place'] in M
    assert all(isinstance(M.nodes[v]['label'], np.ndarray) for v in M)


def test_induce_pf_kind_reads_rows_their_length_does_not_name(tmp_path, capsys):
    # chromaticity histograms have rgb_hist_5x5x5's 125 values but a spread six times
    # smaller: read by length they get the wrong scale, with --kind their own
    from topomap_ros.core import wean_hall
    from topomap_ros.core.fingerprints import FingerprintSpace
    from topomap_ros.core.particle_filter import induce_pf
    walk = [0, 1, 2, 4, 7, 9, 6, 3, 5, 1, 2, 8, 2, 4, 6, 9, 10, 9, 7, 4, 2, 1, 0]
    X = wean_hall.sample_fingerprints(walk, 'rgb_chroma_5x5x5', seed=1)
    path = tmp_path / 'chroma.json'
    path.write_text(json.dumps({'fingerprints': X.tolist()}))
    maps = {}
    for kind in (None, 'rgb_chroma_5x5x5'):
        out = tmp_path / f'{kind}.json'
        code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--seed', 0,
                            *(['--kind', kind] if kind else []), '--out', out], capsys)
        assert code == 0, err
        maps[kind] = mapio.read_map_json(out)
        want = induce_pf(X, 3, seed=0, space=FingerprintSpace(kind or 'rgb_hist_5x5x5'))
        assert maps[kind][1]['assignment'] == [int(a) for a in want.assignment]
    assert maps[None][1]['kind'] == 'rgb_hist_5x5x5'
    assert maps['rgb_chroma_5x5x5'][1]['kind'] == 'rgb_chroma_5x5x5'
    assert maps[None][1]['assignment'] != maps['rgb_chroma_5x5x5'][1]['assignment']
    out = tmp_path / 'bad.json'
    for extra, needle in ((['--kind', 'sonar_radius'], 'rows of length D = 125, but --kind '
                           'sonar_radius rows have length 1'),
                          (['--kind', 'sift'], "argument --kind: unknown fingerprint kind"),
                          (['--kind', 'rgb_hist_4x4x4'], 'rgb_hist_4x4x4 rows have length 64')):
        code, _, err = run(['induce', '--fingerprints', path, '--n', 3, *extra,
                            '--out', out], capsys)
        assert_one_line_error(code, err, needle)
        assert not out.exists()
    hist = tmp_path / 'h.txt'
    hist.write_text('a\nb\na\nb\n')
    code, _, err = run(['induce', '--history', hist, '--n', 3, '--kind', 'sonar_radius',
                        '--out', out], capsys)
    assert_one_line_error(code, err, '--kind names the kind of --fingerprints rows')


def test_induce_pf_kind_vector_reads_rows_of_a_known_length_as_plain_vectors(tmp_path, capsys):
    # 1-D readings in millimetres: by their length sonar radii, refused beyond 100 m, and
    # --kind had no name for plain vectors
    from topomap_ros.core.particle_filter import VectorSpace, induce_pf
    X = np.array([[1500.0], [3200.0], [1510.0], [3190.0], [1490.0], [3210.0], [1500.0]])
    path = tmp_path / 'mm.json'
    path.write_text(json.dumps({'fingerprints': X.tolist()}))
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--fingerprints', path, '--n', 1, '--sigma-l', 20,
                        '--out', out], capsys)
    assert_one_line_error(code, err, 'read as sonar_radius', '--kind vector reads them as '
                          'plain vectors')
    want = induce_pf(X, 1, seed=0, space=VectorSpace(1), sigma_l=20.0)
    for kind in ('vector', 'vector_1'):     # vector_1: what the map's "kind" says
        code, _, err = run(['induce', '--fingerprints', path, '--n', 1, '--sigma-l', 20,
                            '--seed', 0, '--kind', kind, '--out', out], capsys)
        assert code == 0, err
        M, meta = mapio.read_map_json(out)
        assert meta['kind'] == 'vector_1' and M.number_of_nodes() == 2
        assert meta['assignment'] == [int(a) for a in want.assignment] == [0, 1, 0, 1, 0, 1, 0]
    for kind, needle in (('vector_2', 'rows of length D = 1, but --kind vector_2 rows have '
                                      'length 2'),
                         ('vectors', "or 'vector' (plain vectors)")):
        code, _, err = run(['induce', '--fingerprints', path, '--n', 1, '--kind', kind,
                            '--out', tmp_path / 'bad.json'], capsys)
        assert_one_line_error(code, err, needle)


def test_induce_pf_parameters_are_used_and_stored(tmp_path, capsys):
    rng = np.random.default_rng(1)
    walk = [0, 1, 2, 1, 0, 1, 2, 1, 0, 1, 2, 1, 0]
    fps = np.array([[1.0 + v + 0.01 * rng.standard_normal()] for v in walk])
    path = tmp_path / 'f.npy'
    np.save(path, fps)
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--seed', 0,
                        '--psi', 0.2, '--sigma-l', 2.0, '--gram-weight', 0.5,
                        '--no-deep-search', '--out', out], capsys)
    assert code == 0, err
    _, meta = mapio.read_map_json(out)
    assert (meta['psi'], meta['sigma_l'], meta['gram_weight']) == (0.2, 2.0, 0.5)
    # a psi the filter rejects, a negative weight: one line, exit 2, no map
    out2 = tmp_path / 'm2.json'
    code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--psi', 2.0,
                        '--out', out2], capsys)
    assert_one_line_error(code, err, 'psi')
    code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--gram-weight', -1,
                        '--out', out2], capsys)
    assert code == 2 and 'gram-weight' in err and not out2.exists()


def test_induce_pf_sigma_c_reaches_the_filter_and_online_mode_without_it_is_warned(
        tmp_path, capsys):
    from topomap_ros.core import wean_hall
    from topomap_ros.core.environments import random_traversal
    from topomap_ros.core.fingerprints import FingerprintSpace
    from topomap_ros.core.particle_filter import induce_pf
    walk = random_traversal(wean_hall.wean_graph(), 30, seed=2)
    X = wean_hall.sample_fingerprints(walk, 'sonar_radius', seed=2)
    path = tmp_path / 'f.npy'
    np.save(path, X)
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--seed', 0,
                        '--mode', 'online', '--sigma-c', 0.3, '--out', out], capsys)
    assert code == 0 and err == '', err
    _, meta = mapio.read_map_json(out)
    want = induce_pf(X, 3, mode='online', seed=0, sigma_c=0.3,
                     space=FingerprintSpace('sonar_radius'))
    assert meta['sigma_c'] == 0.3 and meta['assignment'] == [int(v) for v in want.assignment]
    assert meta['consistency'] == pytest.approx(want.consistency)
    code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--seed', 0,
                        '--mode', 'online', '--out', out], capsys)
    assert code == 0 and 'warning: --mode online gives the map of replay mode' in err
    hist = tmp_path / 'h.txt'
    hist.write_text('\n'.join('AB' * 8))       # the map A - B
    code, _, err = run(['induce', '--history', hist, '--n', 3, '--sigma-c', 0.3,
                        '--out', out], capsys)
    assert code == 0 and 'warning: --sigma-c is ignored by --method sls' in err


def test_induce_pf_whiten_labels_reaches_the_filter_and_is_recorded(tmp_path, capsys):
    # a colour tuning traversal whose map the hard-EM label metric changes (and mends)
    from topomap_ros.core.fingerprints import FingerprintSpace
    from topomap_ros.core.particle_filter import induce_pf
    from topomap_ros.experiments._pf_common import traversal
    seed = 1582765735
    _, X = traversal('rgb_hist_5x5x5', 100, seed)
    path = tmp_path / 'f.npy'
    np.save(path, X)
    metas = []
    for extra in (['--whiten-labels', 0], ['--whiten-labels', 1], []):
        out = tmp_path / f'm{len(metas)}.json'
        code, _, err = run(['induce', '--fingerprints', path, '--n', 5, '--seed', seed,
                            *extra, '--out', out], capsys)
        assert code == 0 and err == '', err
        metas.append(mapio.read_map_json(out)[1])
    want = induce_pf(X, 5, seed=seed, space=FingerprintSpace('rgb_hist_5x5x5'),
                     whiten_labels=1)
    assert metas[1]['assignment'] == [int(v) for v in want.assignment] != \
        metas[0]['assignment']
    assert metas[1]['whiten_labels'] == 1 and 'whiten_labels' not in metas[0]
    # unset: the colour kind's default, one round, recorded as such
    assert metas[2]['assignment'] == metas[1]['assignment']
    assert metas[2]['whiten_labels'] == 1
    code, _, err = run(['induce', '--fingerprints', path, '--n', 5, '--whiten-labels', 11,
                        '--out', tmp_path / 'bad.json'], capsys)
    assert code == 2 and 'whiten-labels' in err and not (tmp_path / 'bad.json').exists()


def test_induce_pf_sigma_c_warns_of_the_refinement_options_it_ignores(tmp_path, capsys):
    from topomap_ros.core import wean_hall
    from topomap_ros.core.environments import random_traversal
    walk = random_traversal(wean_hall.wean_graph(), 30, seed=2)
    path = tmp_path / 'f.npy'
    np.save(path, wean_hall.sample_fingerprints(walk, 'rgb_hist_5x5x5', seed=2))
    maps = []
    for extra in ([], ['--gram-weight', 0, '--no-deep-search', '--whiten-labels', 1]):
        out = tmp_path / f'm{len(maps)}.json'
        code, _, err = run(['induce', '--fingerprints', path, '--n', 3, '--seed', 0,
                            '--sigma-c', 0.3, *extra, '--out', out], capsys)
        assert code == 0
        maps.append(mapio.read_map_json(out)[1])
    assert 'warning: --gram-weight is ignored with --sigma-c' in err
    assert 'warning: --no-deep-search is ignored with --sigma-c' in err
    assert 'warning: --whiten-labels is ignored with --sigma-c' in err
    # the same map either way, and no gram weight recorded as if it had been used
    assert maps[0]['assignment'] == maps[1]['assignment']
    assert 'gram_weight' not in maps[0] and 'gram_weight' not in maps[1]


def test_induce_pf_writes_a_map_whose_walks_are_too_many_to_list(tmp_path, capsys):
    from topomap_ros.core import wean_hall
    from topomap_ros.core.environments import random_traversal
    walk = random_traversal(wean_hall.wean_graph(), 60, seed=1)
    path = tmp_path / 'f.npy'
    np.save(path, wean_hall.sample_fingerprints(walk, 'sonar_radius', seed=1))
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--fingerprints', path, '--n', 41, '--seed', 0,
                        '--out', out], capsys)      # was exit 2 after the whole induction
    assert code == 0 and 'written with "consistency": null' in err
    M, meta = mapio.read_map_json(out)
    assert meta['consistency'] is None and len(meta['assignment']) == 60 and len(M) > 1
    code, _, err = run(['induce', '--fingerprints', path, '--n', 41, '--sigma-c', 0.5,
                        '--out', tmp_path / 'm2.json'], capsys)
    assert_one_line_error(code, err, 'walks of 41 vertices')    # the weights need it


def test_induce_pf_from_label_history(tmp_path, capsys):
    labels = ['A', 'B', 'C', 'B'] * 6 + ['A']
    hist = tmp_path / 'h.txt'
    hist.write_text('\n'.join(labels))
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--history', hist, '--n', 3, '--method', 'pf',
                        '--particles', 4, '--seed', 0, '--out', out], capsys)
    assert code == 0, err
    M, meta = mapio.read_map_json(out)
    assert meta['method'] == 'pf' and len(meta['assignment']) == len(labels)
    assert {M.nodes[v]['label'] for v in M} <= {'A', 'B', 'C'}


def test_grams_command(tmp_path, capsys):
    from topomap_ros.core.grams import count_grams, grams_of_graph
    g = tmp_path / 'g.json'
    mapio.write_map_json(g, CYCLE)
    code, out, _ = run(['grams', '--graph', g, '--n', 3], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines == sorted(' '.join(x) for x in grams_of_graph(CYCLE, 3))
    assert 'A B C' in lines and 'C B C' in lines and 'A B A' in lines and 'C A D' not in lines
    code, out, _ = run(['grams', '--graph', g, '--n', 5, '--count'], capsys)
    assert code == 0 and int(out) == count_grams(CYCLE, 5) == len(grams_of_graph(CYCLE, 5))
    f = tmp_path / 'out.txt'
    assert run(['grams', '--graph', g, '--n', 3, '--out', f], capsys)[0] == 0
    assert f.read_text().splitlines() == lines
    # the written file reads back as the same gram set
    assert mapio.read_grams_file(f) == (grams_of_graph(CYCLE, 3), 3)


def test_grams_command_errors(tmp_path, capsys):
    g = tmp_path / 'g.json'
    mapio.write_map_json(g, CYCLE)
    code, _, err = run(['grams', '--graph', g, '--n', 2], capsys)
    assert_one_line_error(code, err, '--n must be odd')
    fp = tmp_path / 'fp.json'
    F = nx.path_graph(2)
    nx.set_node_attributes(F, {0: np.array([1.0]), 1: np.array([2.0])}, 'label')
    mapio.write_map_json(fp, F)
    code, _, err = run(['grams', '--graph', fp, '--n', 3], capsys)
    assert_one_line_error(code, err, 'fingerprint label')


def test_experiment_list(capsys):
    code, out, _ = run(['experiment', '--list'], capsys)
    assert code == 0
    names = [line.split()[0] for line in out.splitlines()]
    assert {'fig3', 'fig4', 'fig5'} <= set(names)
    assert 'isomorphic' in out            # fig3's description


# ------------------------------------------------------------------ hostile inputs

_DEEP = '[' * 100_000 + ']' * 100_000


@pytest.mark.parametrize('argv', [
    ['isomorphic', '{f}', '{f}'],              # was exit 1, "not isomorphic", after a crash
    ['induce', '--history', '{f}', '--n', '1', '--out', '{dir}/m.json'],
    ['induce', '--fingerprints', '{f}', '--n', '1', '--out', '{dir}/m.json'],
    ['grams', '--graph', '{f}', '--n', '1'],
])
def test_deeply_nested_json_is_one_line_exit_2(tmp_path, capsys, argv):
    deep = tmp_path / 'deep.json'
    deep.write_text(_DEEP)
    code, out, err = run([a.format(f=deep, dir=tmp_path) for a in argv], capsys)
    assert_one_line_error(code, err, 'deep.json: JSON nested more than 100 levels deep')
    assert out == '' and not (tmp_path / 'm.json').exists()


def test_huge_integer_in_a_fingerprint_file_is_one_line_naming_the_file(tmp_path, capsys):
    fp = tmp_path / 'fp.json'
    fp.write_text('{"fingerprints": [[' + '9' * 400 + '], [1]]}')     # was OverflowError
    code, _, err = run(['induce', '--fingerprints', fp, '--n', 1, '--out', tmp_path / 'm.json'],
                       capsys)
    assert_one_line_error(code, err, 'fp.json: fingerprint 0 has an integer',
                          'beyond the range of a float')


@pytest.mark.parametrize('dim, values, words', [
    (1, [[2.0], [-1.0], [2.0]], 'D = 1 are read as sonar_radius'),
    (125, [[1.0] * 125] * 3, 'D = 125 are read as rgb_hist_5x5x5'),
])
def test_fingerprint_kind_errors_name_the_file_and_the_d_rule(tmp_path, capsys, dim, values,
                                                              words):
    # before: "sonar_radius: a free-disc radius must be in ..." without the file or why
    fp = tmp_path / 'fp.npy'
    np.save(fp, np.array(values))
    code, _, err = run(['induce', '--fingerprints', fp, '--n', 1, '--out', tmp_path / 'm.json'],
                       capsys)
    assert_one_line_error(code, err, f'{fp}: rows of length {words}', 'topomap induce --help')


def test_induce_help_documents_the_fingerprint_kinds_and_the_history_rule(capsys):
    from topomap_ros.core.fingerprints import MAX_RADIUS
    code, out, _ = run(['induce', '--help'], capsys)
    assert code == 0
    flat = ' '.join(out.split())
    for words in (f'D = 1 a sonar free-disc radius in metres, in (0, {MAX_RADIUS:g}]',
                  'D = 125 a 3-D RGB histogram', 'D = 126 both fused', 'other D plain vectors',
                  "--sigma-l is in the vectors' own units",
                  'in the units of the gram distance',
                  'a file named *.json is a JSON list of labels',
                  'else one label per line'):
        assert words in flat


def test_a_text_history_of_bracketed_labels_is_read_as_lines(tmp_path, capsys):
    h = tmp_path / 'br.txt'
    h.write_text('[A]\n[B]\n[A]\n')               # was: "malformed JSON"
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--history', h, '--n', 1, '--seed', 0, '--out', out], capsys)
    assert code == 0, err
    M, meta = mapio.read_map_json(out)
    assert sorted(M.nodes[v]['label'] for v in M) == ['[A]', '[B]']
    assert len(meta['assignment']) == 3
    j = tmp_path / 'br.json'
    j.write_text('[A]\n[B]\n[A]\n')
    code, _, err = run(['induce', '--history', j, '--n', 1, '--out', out], capsys)
    assert_one_line_error(code, err, 'br.json: malformed JSON', 'needs another name, e.g. .txt')


# ------------------------------------------------------------------ label text

def test_grams_refuses_labels_that_print_the_same(tmp_path, capsys):
    g = tmp_path / 'g.json'
    g.write_text(json.dumps({'nodes': [{'id': 0, 'label': 1}, {'id': 1, 'label': '1'}],
                             'edges': [{'source': 0, 'target': 1}]}))
    for extra in ([], ['--count']):              # was: "1 1 1" printed twice
        code, out, err = run(['grams', '--graph', g, '--n', 3, *extra], capsys)
        assert_one_line_error(code, err, "labels 1 (node 0) and '1' (node 1) differ",
                              "both are '1' in an n-gram file")
        assert out == ''


@pytest.mark.parametrize('labels', [
    {0: 1, 1: 2, 2: 3},                          # was: "not isomorphic" (induced: '1', ...)
    {0: ('door', 1), 1: 2, 2: 'x'},              # a tuple label: its JSON text, no spaces
])
def test_grams_induce_isomorphic_round_trip_with_non_string_labels(tmp_path, capsys, labels):
    G = labelled([(0, 1), (1, 2)], labels)
    g, grams, m = tmp_path / 'g.json', tmp_path / 'g.txt', tmp_path / 'm.json'
    mapio.write_map_json(g, G)
    assert run(['grams', '--graph', g, '--n', 3, '--out', grams], capsys)[0] == 0
    code, _, err = run(['induce', '--grams', grams, '--n', 3, '--seed', 0, '--out', m], capsys)
    assert code == 0, err
    code, out, _ = run(['isomorphic', g, m], capsys)
    assert (code, out) == (0, 'isomorphic\n')


def test_isomorphic_compares_discrete_labels_by_text_and_fingerprints_by_value(tmp_path,
                                                                             capsys):
    a, b = tmp_path / 'a.json', tmp_path / 'b.json'
    mapio.write_map_json(a, labelled([(0, 1)], {0: 1, 1: 'x'}))
    mapio.write_map_json(b, labelled([(0, 1)], {0: '1', 1: 'x'}))
    assert run(['isomorphic', a, b], capsys)[:2] == (0, 'isomorphic\n')
    mapio.write_map_json(b, labelled([(0, 1)], {0: '2', 1: 'x'}))
    assert run(['isomorphic', a, b], capsys)[:2] == (1, 'not isomorphic\n')
    mapio.write_map_json(a, labelled([(0, 1)], {0: np.array([1.0]), 1: np.array([2.0])}))
    mapio.write_map_json(b, labelled([(0, 1)], {0: np.array([1.05]), 1: np.array([2.0])}))
    assert run(['isomorphic', a, b], capsys)[0] == 1
    assert run(['isomorphic', a, b, '--atol', 0.1], capsys)[0] == 0


def test_isomorphic_warns_that_fingerprint_and_discrete_labels_never_match(tmp_path, capsys):
    # a filter's map against the ground truth: "not isomorphic" whatever the structure
    a, b = tmp_path / 'pf.json', tmp_path / 'truth.json'
    mapio.write_map_json(a, labelled([(0, 1)], {0: np.array([1.0]), 1: np.array([2.0])}))
    mapio.write_map_json(b, labelled([(0, 1)], {0: 'A', 1: 'B'}))
    warning = (f'topomap: warning: {a} has fingerprint labels and {b} discrete ones, which '
               f'are never equal (topomap evaluate compares the structure alone)\n')
    assert run(['isomorphic', a, b], capsys) == (1, 'not isomorphic\n', warning)
    assert run(['isomorphic', b, a], capsys) == (1, 'not isomorphic\n', warning)
    assert run(['isomorphic', a, a], capsys) == (0, 'isomorphic\n', '')
    assert run(['isomorphic', b, b], capsys) == (0, 'isomorphic\n', '')


def test_isomorphic_says_atol_is_not_used_on_discrete_labels(tmp_path, capsys):
    # was: ignored without a word, as if the maps had been compared within it
    a, b = tmp_path / 'a.json', tmp_path / 'b.json'
    mapio.write_map_json(a, labelled([(0, 1)], {0: 1, 1: 'x'}))
    mapio.write_map_json(b, labelled([(0, 1)], {0: 2, 1: 'x'}))
    assert run(['isomorphic', a, b, '--atol', 1.5], capsys) == (
        1, 'not isomorphic\n', 'topomap: warning: --atol 1.5 is not used: both maps have '
        'discrete labels, compared by their text\n')
    assert run(['isomorphic', a, b], capsys)[2] == ''


def test_grams_count_leaves_the_int_digit_limit_as_it_was(tmp_path, capsys):
    # was: set to unlimited for the rest of the process (later JSON readers took
    # 5000-digit integers)
    g = tmp_path / 'g.json'
    mapio.write_map_json(g, CYCLE)
    before = sys.get_int_max_str_digits()
    assert run(['grams', '--graph', g, '--n', 3, '--count'], capsys)[0] == 0
    assert sys.get_int_max_str_digits() == before


# ------------------------------------------------------------------ standard output

class _FailingStdout:
    """A stdout whose writes fail as a full disk or a closed pipe does."""

    def __init__(self, error):
        self.error = error

    def write(self, text):
        raise self.error

    def flush(self):
        pass


@pytest.fixture
def cycle_files(tmp_path):
    g = tmp_path / 'g.json'
    mapio.write_map_json(g, CYCLE)
    grams = tmp_path / 'g.txt'
    grams.write_text('A B A\nB A B\n')
    return types.SimpleNamespace(dir=tmp_path, graph=g, grams=grams)


_STDOUT_COMMANDS = [
    ['grams', '--graph', '{graph}', '--n', '3'],
    ['experiment', '--list'],
    ['induce', '--grams', '{grams}', '--n', '3', '--seed', '0', '--out', '{dir}/m.json'],
    ['--version'],
]


@pytest.mark.parametrize('argv', _STDOUT_COMMANDS)
def test_a_failed_write_to_stdout_is_one_line_exit_2(cycle_files, capsys, monkeypatch, argv):
    # before: an OSError traceback, exit 1 (for induce: "no map" after the map was written)
    monkeypatch.setattr(sys, 'stdout', _FailingStdout(OSError(28, 'No space left on device')))
    code, _, err = run([a.format(**vars(cycle_files)) for a in argv], capsys)
    assert_one_line_error(code, err, 'cannot write to standard output',
                          'No space left on device')


@pytest.mark.parametrize('argv', _STDOUT_COMMANDS)
def test_a_closed_pipe_on_stdout_ends_quietly(cycle_files, capsys, monkeypatch, argv):
    monkeypatch.setattr(sys, 'stdout', _FailingStdout(BrokenPipeError(32, 'Broken pipe')))
    code, _, err = run([a.format(**vars(cycle_files)) for a in argv], capsys)
    assert (code, err) == (0, '')


def test_an_oserror_of_the_command_itself_is_not_taken_for_stdout(cycle_files, capsys,
                                                                   monkeypatch):
    def broken(args):
        raise OSError(5, 'Input/output error')
    monkeypatch.setattr(cli, '_cmd_grams', broken)
    with pytest.raises(OSError, match='Input/output error'):   # a bug stays visible
        cli.main(['grams', '--graph', str(cycle_files.graph), '--n', '3'])


@pytest.mark.skipif(not Path('/dev/full').exists(), reason='needs /dev/full')
@pytest.mark.parametrize('argv', _STDOUT_COMMANDS)
def test_real_full_stdout_is_one_line_exit_2(cycle_files, argv):
    with open('/dev/full', 'w') as full:
        proc = subprocess.run([sys.executable, '-m', 'topomap_ros.cli',
                               *(a.format(**vars(cycle_files)) for a in argv)],
                              stdout=full, stderr=subprocess.PIPE, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ('topomap: error: cannot write to standard output '
                           '(No space left on device)\n')


def test_real_closed_pipe_ends_quietly(cycle_files):
    proc = subprocess.Popen([sys.executable, '-m', 'topomap_ros.cli', 'experiment', '--list'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()                          # the reader is gone before any output
    _, err = proc.communicate(timeout=60)
    assert (proc.returncode, err) == (0, b'')


@pytest.mark.parametrize('jobs', ['1', '2'])
def test_an_experiment_started_with_standard_error_closed_still_writes(tmp_path, jobs):
    # tqdm and the worker processes write to stderr; closed, they ended the run unsaved
    proc = subprocess.run(
        ['sh', '-c', 'exec 2>&-; exec "$0" "$@"', sys.executable, '-m', 'topomap_ros.cli',
         'experiment', 'fig7', '--traversals', '2', '--length', '12', '--jobs', jobs,
         '--seed', '0', '--out-dir', str(tmp_path)],
        stdout=subprocess.PIPE, timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout
    assert (tmp_path / 'fig7.csv').is_file() and (tmp_path / 'fig7.png').is_file()


def test_track_history_two_walks_to_the_same_end_are_not_unique():
    # A-B-C-B square: A B C is 0-1-3 or 0-2-3, both ending at vertex 3
    G = labelled([(0, 1), (0, 2), (1, 3), (2, 3)], {0: 'A', 1: 'B', 2: 'B', 3: 'C'})
    walk, unique = cli.track_history(G, ['A', 'B', 'C'])
    assert walk == [0, 1, 3] and not unique
    walk, unique = cli.track_history(G, ['B', 'A', 'B', 'C'])   # four walks, all end at 3
    assert walk == [1, 0, 1, 3] and not unique


def test_a_history_exactly_n_labels_long_is_induced(tmp_path, capsys):
    history = tmp_path / 'h.txt'
    history.write_text('A\n')
    out = tmp_path / 'm.json'
    code, _, err = run(['induce', '--history', history, '--n', 1, '--seed', 0, '--out', out],
                       capsys)
    assert code == 0, err
    G, meta = mapio.read_map_json(out)
    assert G.number_of_nodes() == 1 and meta['assignment'] == [0]


def test_grams_reads_the_graphml_that_induce_writes(tmp_path, capsys):
    # was: "malformed JSON" although induce writes and isomorphic reads GraphML
    from topomap_ros.core.grams import count_grams
    g = tmp_path / 'g.json'
    mapio.write_map_json(g, CYCLE)
    grams = tmp_path / 'g.txt'
    assert run(['grams', '--graph', g, '--n', 3, '--out', grams], capsys)[0] == 0
    m = tmp_path / 'm.graphml'
    code, _, err = run(['induce', '--grams', grams, '--n', 3, '--seed', 0, '--out', m], capsys)
    assert code == 0, err
    code, out, err = run(['grams', '--graph', m, '--n', 3], capsys)
    assert code == 0, err
    assert out == grams.read_text()                 # the induced map shows the same grams
    code, out, err = run(['grams', '--graph', m, '--n', 5, '--count'], capsys)
    assert (code, int(out)) == (0, count_grams(mapio.read_graphml(m), 5)), err
    m.write_text('<graphml><graph>')                # and refuses a broken file as GraphML
    code, _, err = run(['grams', '--graph', m, '--n', 3], capsys)
    assert_one_line_error(code, err, 'm.graphml', 'not valid GraphML')


def _drawn_map(tmp_path):
    """A map of a 4-cycle walk with one place split (vertex 9), its truth and true places."""
    truth = nx.cycle_graph(4)
    nx.set_node_attributes(truth, {v: 'ABCD'[v] for v in truth}, 'label')
    G = nx.Graph([(0, 1), (1, 2), (2, 9), (9, 0), (2, 3), (3, 0)])
    nx.set_node_attributes(G, {0: 'A', 1: 'B', 2: 'C', 3: 'D', 9: 'D'}, 'label')
    places = [0, 1, 2, 3, 0, 1, 2, 3, 0]
    assignment = [0, 1, 2, 9, 0, 1, 2, 3, 0]
    m, t, p = tmp_path / 'm.json', tmp_path / 't.json', tmp_path / 'places.txt'
    mapio.write_map_json(m, G, n=3, assignment=assignment, extra={'current_place': 0})
    mapio.write_map_json(t, truth)
    p.write_text(''.join(f'{x}\n' for x in places))
    return m, t, p


def test_draw_writes_the_picture_matched_to_the_true_places(tmp_path, capsys, monkeypatch):
    import topomap_ros.draw as draw
    m, t, p = _drawn_map(tmp_path)
    seen = []
    real = draw.draw_map
    monkeypatch.setattr(draw, 'draw_map', lambda *a, **kw: seen.append(kw) or real(*a, **kw))
    code, out, err = run(['draw', m, '--truth', t, '--true-places', p,
                          '--out', tmp_path / 'm.png'], capsys)
    assert code == 0, err
    assert out == f'{tmp_path / "m.png"}: 5 vertices, 6 edges, 4 of its vertices matched ' \
                  f'to places\n'
    assert (tmp_path / 'm.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # vertices 9 and 3 each have one of place 3's two visits: a tie, the earlier wins
    assert seen[0]['matching'] == {0: 0, 1: 1, 2: 2, 9: 3}
    assert seen[0]['current_place'] == 0
    assert set(seen[0]['ground_truth'].edges) == {(0, 1), (1, 2), (2, 3), (0, 3)}
    code, out, err = run(['draw', m, '--out', tmp_path / 'alone.png'], capsys)
    assert code == 0 and seen[1]['matching'] is None and seen[1]['ground_truth'] is None


def test_draw_warns_once_in_one_line_of_characters_the_font_cannot_draw(tmp_path, capsys):
    # U+E000 (private use) is in no font: matplotlib warned per glyph and drawing pass,
    # each a warning and its source line
    G = nx.Graph([(0, 1)])
    nx.set_node_attributes(G, {0: '\ue000', 1: 'B'}, 'label')
    m = tmp_path / 'm.json'
    mapio.write_map_json(m, G)
    code, out, err = run(['draw', m, '--out', tmp_path / 'm.png', '--title', '\ue000'], capsys)
    assert code == 0
    assert out == f'{tmp_path / "m.png"}: 2 vertices, 1 edge\n'
    assert err == ('topomap: warning: the font has no glyph for 1 character of the labels or '
                   'title, drawn as boxes: \ue000 (U+E000)\n')


@pytest.mark.parametrize('case, words', [
    ('no truth', '--true-places needs --truth'),
    ('fewer places', 'places.txt: 8 true places, but'),
    ('unknown place', "step 2 is at 'Z', which is not a node of the ground truth"),
    ('no assignment', 'no "assignment"'),
    ('out is a folder', 'names a folder'),
    ('out is a jpg', 'a picture is written as .png, .svg, .pdf'),
    ('graphml without assignment', 'not in the GraphML one'),
    # before: drawn, as evaluate refused it ("steps 1 and 2 ... not adjacent")
    ('not adjacent', "places.txt: steps 1 and 2 are at '1' and '3', which are not adjacent "
                     'in the ground truth'),
])
def test_draw_refuses_what_it_cannot_match_or_write(tmp_path, capsys, case, words):
    m, t, p = _drawn_map(tmp_path)
    argv = ['draw', m, '--truth', t, '--true-places', p, '--out', tmp_path / 'm.png']
    if case == 'no truth':
        argv = ['draw', m, '--true-places', p, '--out', tmp_path / 'm.png']
    elif case == 'fewer places':
        p.write_text('0\n1\n2\n3\n0\n1\n2\n3\n')
    elif case == 'unknown place':
        p.write_text('0\n1\nZ\n3\n0\n1\n2\n3\n0\n')
    elif case == 'no assignment':
        G, _ = mapio.read_map_json(m)
        mapio.write_map_json(m, G)
    elif case == 'out is a jpg':
        argv[-1] = tmp_path / 'm.jpg'
    elif case == 'graphml without assignment':
        G, _ = mapio.read_map_json(m)
        argv[1] = tmp_path / 'm.graphml'
        mapio.write_graphml(argv[1], G)
    elif case == 'not adjacent':
        p.write_text('0\n1\n3\n3\n0\n1\n2\n3\n0\n')
    else:
        argv[-1] = f'{tmp_path}/'
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err, words)
    assert not (tmp_path / 'm.png').exists() and not (tmp_path / 'm.jpg').exists()


def test_draw_help_names_every_picture_format(capsys):
    # before: "draw  write a PNG picture of a map", though it writes SVG and PDF too
    code, out, _ = run(['--help'], capsys)
    assert code == 0
    line = next(ln for ln in out.splitlines() if ln.split()[:1] == ['draw'])
    assert 'PNG, SVG or PDF' in line, line
    code, out, _ = run(['draw', '--help'], capsys)
    assert code == 0
    flat = ' '.join(out.split())
    assert '--out PICTURE' in flat and 'as a PNG, SVG or PDF picture' in flat


# ------------------------------------------------------------------ -v

def _topomap(*argv, cwd=None):
    return subprocess.run([sys.executable, '-m', 'topomap_ros.cli', *map(str, argv)],
                          capture_output=True, text=True, timeout=120, cwd=cwd)


def test_verbose_induce_logs_its_inputs_and_method(files):
    # was: -v logged nothing for induce
    out = files.dir / 'm.json'
    proc = _topomap('-v', 'induce', '--history', files.history, '--n', 1, '--seed', 4,
                    '--out', out)
    assert proc.returncode == 0, proc.stderr
    info = [line for line in proc.stderr.splitlines() if line.startswith('INFO topomap: ')]
    assert any('3 labels, 2 distinct 1-grams' in line for line in info), proc.stderr
    assert any('--method sls (seed 4)' in line for line in info), proc.stderr
    quiet = _topomap('induce', '--history', files.history, '--n', 1, '--seed', 4, '--out', out)
    assert quiet.returncode == 0 and quiet.stderr == '' and quiet.stdout == proc.stdout


def test_verbose_experiment_prints_its_summary_once(tmp_path):
    # was: the summary line twice, as an INFO log line on stderr and on stdout
    proc = _topomap('-v', 'experiment', 'fig7', '--traversals', 1, '--length', 12, '--jobs',
                    1, '--no-progress', '--out-dir', tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = proc.stdout.splitlines()[0]
    assert summary.startswith('fig7: isomorphic '), proc.stdout
    assert summary.split(':', 1)[1] not in proc.stderr, proc.stderr
    assert 'fig7: 1 task on 1 loky worker' in proc.stderr, proc.stderr



def _info(stderr):
    return [line.removeprefix('INFO topomap: ') for line in stderr.splitlines()
            if line.startswith('INFO topomap: ')]


def test_verbose_grams_isomorphic_draw_evaluate_log_what_they_do(tmp_path):
    # was: -v logged nothing for these four
    truth, m, places = tmp_path / 't.json', tmp_path / 'm.json', tmp_path / 'p.txt'
    G = nx.cycle_graph(4)
    nx.set_node_attributes(G, dict(enumerate('ABAC')), 'label')
    mapio.write_map_json(truth, G)
    mapio.write_map_json(m, G, n=3, assignment=[0, 1, 2, 3, 0], extra={'current_place': 0})
    places.write_text('0\n1\n2\n3\n0\n')
    runs = {
        'grams': ['grams', '--graph', truth, '--n', 3],
        'count': ['grams', '--graph', truth, '--n', 3, '--count'],
        'isomorphic': ['isomorphic', m, truth],
        'draw': ['draw', m, '--truth', truth, '--true-places', places,
                 '--out', tmp_path / 'm.png'],
        'evaluate': ['evaluate', m, '--truth', truth, '--true-places', places],
    }
    expected = {
        'grams': [f'{truth}: 4 vertices, 4 edges, 3 distinct labels',
                  'listed 6 distinct 3-grams (at most 16 by the walks and labels)'],
        'count': [f'{truth}: 4 vertices, 4 edges, 3 distinct labels',
                  'counted the 3-grams without listing them'],
        'isomorphic': [f'{m}: 4 vertices, 4 edges, discrete labels',
                       f'{truth}: 4 vertices, 4 edges, discrete labels', 'compared in '],
        'draw': [f'{m}: 4 vertices, 4 edges, discrete labels, an assignment of 5 steps',
                 f'{truth}: 4 places, 4 corridors (ground truth)',
                 f"{places}: 4 of the map's vertices matched to their true places",
                 'current place: 0', 'drew the PNG (layout seed 0)'],
        'evaluate': [f'{m}: 4 vertices, 4 edges, discrete labels, an assignment of 5 steps',
                     # was '4 vertices, 4 edges, discrete labels', unlike draw's line
                     f'{truth}: 4 places, 4 corridors (ground truth)',
                     f'compared with the visited ground truth ({places}: 5 true places)'],
    }
    for name, argv in runs.items():
        proc = _topomap('-v', *argv)
        assert proc.returncode == 0, proc.stderr
        info = _info(proc.stderr)
        assert len(info) == len(expected[name]), (name, proc.stderr)
        for line, start in zip(info, expected[name]):
            assert line.startswith(start), (name, line)
        # what the command prints is not logged again
        assert not any(line.endswith(out) for line in info
                       for out in proc.stdout.splitlines()), name
        quiet = _topomap(*argv)
        assert quiet.stderr == '' and quiet.stdout == proc.stdout, name



def test_very_verbose_is_the_packages_debug_detail_not_the_libraries(tmp_path, files):
    # was: -vv draw wrote about 300 lines of matplotlib's font matching
    m = tmp_path / 'm.json'
    G = nx.path_graph(3)
    nx.set_node_attributes(G, dict(enumerate('ABA')), 'label')
    mapio.write_map_json(m, G)
    proc = _topomap('-vv', 'draw', m, '--out', tmp_path / 'm.png')
    assert proc.returncode == 0, proc.stderr
    assert 'matplotlib' not in proc.stderr, proc.stderr[:2000]
    assert len(_info(proc.stderr)) == 3, proc.stderr
    # the package's own debug lines still come
    proc = _topomap('-vv', 'induce', '--grams', files.grams, '--n', 3, '--seed', 0,
                    '--out', tmp_path / 'i.json')
    assert proc.returncode == 0, proc.stderr
    assert 'DEBUG topomap_ros.core.sls: ' in proc.stderr, proc.stderr


def test_verbose_help_says_what_v_and_vv_log(capsys):
    # was: 'log progress to stderr (-vv: debug)', as if -vv were every library's debug
    code, out, _ = run(['--help'], capsys)
    assert code == 0
    text = ' '.join(out.split())
    assert ('log to stderr what the command does: the files read and their sizes, what it '
            "computed, the time it took; -vv also this package's debug lines (its "
            'libraries log warnings alone)') in text, out


def test_verbose_environment_logs_what_it_made(tmp_path):
    # was: -v logged nothing for environment
    proc = _topomap('-v', 'environment', '--kind', 'sonar', '--out', tmp_path / 'e.json')
    assert proc.returncode == 0, proc.stderr
    info = _info(proc.stderr)
    assert len(info) == 1 and info[0].startswith(
        'made the sonar_radius recordings of Wean Hall in '), proc.stderr
    quiet = _topomap('environment', '--kind', 'sonar', '--out', tmp_path / 'e.json')
    assert quiet.stderr == '' and quiet.stdout == proc.stdout


def test_verbose_levels_are_restored_after_an_in_process_run(files, capsys):
    import logging
    before = [logging.getLogger(name).level for name in ('topomap', 'topomap_ros')]
    code, _, err = run(['-vv', 'induce', '--grams', files.grams, '--n', 3, '--seed', 0,
                        '--out', files.dir / 'm.json'], capsys)
    assert code == 0, err
    assert [logging.getLogger(name).level for name in ('topomap', 'topomap_ros')] == before


def test_induce_summary_says_1_edge(tmp_path, capsys):
    # was: 'm.json: 2 vertices, 1 edges'
    hist = tmp_path / 'h.txt'
    hist.write_text('A\nB\nA\nB\n')
    code, out, err = run(['induce', '--history', hist, '--n', 1, '--seed', 0, '--out',
                          tmp_path / 'm.json'], capsys)
    assert code == 0, err
    assert out == f'{tmp_path / "m.json"}: 2 vertices, 1 edge (sls, n=1)\n'


@pytest.mark.parametrize('count, text', [(0, '0 vertices'), (1, '1 vertex'), ('1', '1 vertex'),
                                         (2, '2 vertices'), ('?', '? vertices')])
def test_plural(count, text):
    from topomap_ros._cli_util import plural
    assert plural(count, 'vertex', 'vertices') == text
    assert plural(count, 'edge') == text.replace('vertices', 'edges').replace('vertex', 'edge')


# ------------------------------------------------------------------ --out -

def test_induce_out_dash_writes_the_map_to_stdout_and_the_summary_to_stderr(
        files, capsys, monkeypatch):
    # was: a file named '-' in the current folder
    monkeypatch.chdir(files.dir)
    argv = ['induce', '--history', files.history, '--n', 1, '--seed', 3]
    code, out, err = run([*argv, '--out', '-'], capsys)
    assert code == 0, err
    assert not (files.dir / '-').exists()
    assert err == 'standard output: 2 vertices, 1 edge (sls, n=1)\n'
    code, summary, _ = run([*argv, '--out', files.dir / 'm.json'], capsys)
    assert code == 0 and summary == f'{files.dir / "m.json"}: 2 vertices, 1 edge (sls, n=1)\n'
    assert out == (files.dir / 'm.json').read_text(encoding='utf-8')    # the same file
    assert json.loads(out)['schema'] == 'topomap_ros/map/1'


def test_grams_and_environment_out_dash_write_to_stdout(files, capsys, monkeypatch):
    monkeypatch.chdir(files.dir)
    mapio.write_map_json(files.dir / 'c.json', CYCLE)
    code, out, err = run(['grams', '--graph', files.dir / 'c.json', '--n', 1, '--out', '-'],
                         capsys)
    assert (code, out, err) == (0, 'A\nB\nC\nD\n', '')
    code, out, err = run(['environment', '--kind', 'sonar_radius', '--out', '-'], capsys)
    assert code == 0, err
    assert err == ('standard output: Wean Hall, 11 places, 13 corridors, '
                   '105 sonar_radius recordings\n')
    (files.dir / 'env.json').write_text(out, encoding='utf-8')
    from topomap_ros.core.recorded import read_environment
    assert read_environment(files.dir / 'env.json').kind == 'sonar_radius'
    assert not (files.dir / '-').exists()


@pytest.mark.parametrize('argv, needle', [
    (['draw', '{map}', '--out', '-'], 'argument --out: '),
    (['experiment', 'fig7', '--out-dir', '-'], 'argument --out-dir: '),
])
def test_out_dash_where_stdout_cannot_take_the_output_is_one_line(files, capsys, monkeypatch,
                                                                 argv, needle):
    # was: a picture file or a folder named '-'
    monkeypatch.chdir(files.dir)
    mapio.write_map_json(files.dir / 'c.json', CYCLE)
    argv = [str(files.dir / 'c.json') if a == '{map}' else a for a in argv]
    code, out, err = run(argv, capsys)
    assert_one_line_error(code, err, needle, "'-' would be standard output")
    assert out == '' and not (files.dir / '-').exists()
