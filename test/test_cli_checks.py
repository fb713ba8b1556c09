"""Bad input to ``topomap`` is found before any work: one stderr line, exit code 2.

Experiments must fail on their arguments before a worker, a progress bar or an output
folder exists; ``isomorphic`` reads the GraphML maps ``induce`` writes; ``grams`` refuses
to list more n-grams than fit in memory.
"""

import argparse
import importlib
import json
import math
import subprocess
import sys

import networkx as nx
import numpy as np
import pytest

from _cli_run import assert_one_line_error, run

from topomap_ros import _cli_util, cli
from topomap_ros.core.bounds import MAX_PARTICLES, MAX_SIGMA, MAX_WEIGHT, MIN_SIGMA
from topomap_ros.core import mapio
from topomap_ros.core.grams import grams_of_graph
from topomap_ros.experiments import _runner


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if an experiment starts its parallel work."""
    def boom(*args, **kwargs):
        raise AssertionError('the experiment started working before checking its input')
    monkeypatch.setattr(_runner, 'run_parallel', boom)


def experiment(capsys, tmp_path, name, *options):
    return run(['experiment', name, '--out-dir', tmp_path / 'out', *options], capsys)


# ------------------------------------------------------------------ experiments

@pytest.mark.parametrize('name, option', [
    ('fig7', '--traversals'), ('fig7', '--length'), ('fig7', '--particles'),
    ('fig10', '--traversals'), ('pf-ablations', '--traversals'),
    ('pf-tradeoff', '--traversals'), ('pf-tradeoff', '--length'),
    ('fig3', '--graphs'), ('fig3', '--restarts'), ('fig3', '--max-trials'),
    ('fig4', '--graphs'), ('fig4', '--trials'), ('fig5', '--graphs'),
])
@pytest.mark.parametrize('value', ['0', '-3'])
def test_experiment_counts_must_be_at_least_one(capsys, tmp_path, no_work, name, option,
                                                 value):
    code, _, err = experiment(capsys, tmp_path, name, option, value)
    assert_one_line_error(code, err, f'argument {option}: expected an integer')
    assert 'an integer >= 1' in err or 'an integer in 1..' in err
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('options, needle', [
    (['--n', '4'], 'argument --n: expected an odd integer >= 1'),
    (['--n', '0'], 'argument --n: expected an odd integer >= 1'),
    (['--length', '3'], '--length 3 is shorter than the gram length n = 5'),
    # 13 million walks of 15 vertices: each traversal failed after the bar had started
    (['--n', '15'], 'n = 15: the Wean Hall graph has 1.3e+07 walks of 15 vertices'),
    (['--psi', '2'], 'argument --psi: expected a number in (0, 1]'),
    # inside the filter's ranges here, not in the workers after the bar started
    (['--sigma-c', '1e-7'], 'argument --sigma-c: expected a number in [1e-06, 1e+06]'),
    (['--sigma-l', '1e308'], 'argument --sigma-l: expected a number in [1e-06, 1e+06]'),
    (['--gram-weight', '1e308'], 'argument --gram-weight: expected a number in [0, 1e+06]'),
    (['--particles', '1000000000'], 'argument --particles: expected an integer in 1..10000'),
    (['--length', '1000000000'], 'argument --length: expected an integer in 1..1000000'),
    (['--sigma-l', 'nan'], 'argument --sigma-l: expected a number in [1e-06, 1e+06]'),
    (['--walk-weight', '-1'], 'argument --walk-weight: expected a number in [0, 1e+06]'),
    (['--temperature', 'inf'], 'argument --temperature: expected a positive number'),
    (['--seed', '-1'], 'argument --seed: expected an integer >= 0'),
])
def test_pf_experiment_arguments_checked_before_the_progress_bar(capsys, tmp_path, no_work,
                                                                 options, needle):
    # progress on (no --no-progress): nothing of a bar may come before the error line
    code, out, err = experiment(capsys, tmp_path, 'fig7', '--traversals', '1', *options)
    assert_one_line_error(code, err, needle)
    assert '\r' not in err and 'it/s' not in err and out == ''
    assert not (tmp_path / 'out').exists()


def test_pf_experiments_check_length_against_their_n(capsys, tmp_path, no_work):
    code, _, err = experiment(capsys, tmp_path, 'pf-tradeoff', '--n', '7', '--length', '6')
    assert_one_line_error(code, err, '--length 6 is shorter than the gram length n = 7')
    code, _, err = experiment(capsys, tmp_path, 'pf-tradeoff', '--n', '17')
    assert_one_line_error(code, err, 'n = 17: the Wean Hall graph has', 'use a smaller n')
    # pf-ablations: the variants' own n, not --n
    code, _, err = experiment(capsys, tmp_path, 'pf-ablations', '--variants', 'sonar-n1',
                              'sonar-n3', '--length', '2')
    assert_one_line_error(code, err, '--length 2 is shorter than the gram length n = 3')


@pytest.mark.parametrize('name, options, needle', [
    ('fig3', ['--sizes', '24'], 'argument --sizes: expected a square number in 4..10000'),
    ('fig4', ['--sizes', '25', '1'], 'argument --sizes: expected a square number in 4..'),
    ('fig5', ['--sizes', '2'], 'argument --sizes: expected a square number in 4..10000'),
    # 1e6 vertices: the worker asked for 931 GiB
    ('fig3', ['--sizes', '1000000'], 'argument --sizes: expected a square number in 4..'),
    ('fig5', ['--ns', '1001'], 'argument --ns: expected an odd integer in 1..99'),
    ('fig9', ['--bins', '1'], '--bins must be in 2..64'),   # before: division by zero
    ('fig4', ['--label-ratios', '2'], 'argument --label-ratios: expected a number in (0, 1]'),
    ('fig5', ['--label-ratios', '0'], 'argument --label-ratios: expected a number in (0, 1]'),
    ('fig3', ['--exact-time-limit', 'nan'], 'argument --exact-time-limit'),
    ('fig9', ['--cmap', 'no-such-map'], "--cmap 'no-such-map' is not a matplotlib colour map"),
])
def test_grid_and_fig9_arguments_checked_before_work(capsys, tmp_path, no_work, name, options,
                                                     needle):
    code, _, err = experiment(capsys, tmp_path, name, *options)
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('name', ['fig3', 'fig4'])
def test_grid_experiments_refuse_grams_they_cannot_list(capsys, tmp_path, no_work, name):
    # a 5 x 5 grid has millions of distinct 11-grams (with every label ratio); before, the
    # worker ran out of memory listing them after the progress bar started
    code, _, err = experiment(capsys, tmp_path, name, '--sizes', '25', '--graphs', '1',
                              '--ns', '3', '11')
    assert_one_line_error(code, err, '--ns 11: a full 25-vertex grid', 'distinct 11-grams',
                          'use a smaller n')
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('name', ['fig7', 'fig3', 'fig9'])
def test_jobs_zero_is_rejected(capsys, tmp_path, no_work, name):
    code, _, err = experiment(capsys, tmp_path, name, '--jobs', '0')
    assert_one_line_error(code, err, 'argument --jobs', 'other than 0')


def test_negative_jobs_are_joblib_core_counts():
    from topomap_ros.experiments import fig7
    parser = cli._Parser()
    fig7.add_arguments(parser)
    assert parser.parse_args(['--jobs', '-2']).jobs == -2
    assert parser.parse_args(['--jobs', '3']).jobs == 3


@pytest.mark.parametrize('backend, module, extra', [
    ('dask', 'dask', 'pip install "dask[distributed]"'),
    ('ray', 'ray', 'pip install "ray"'),
])
def test_missing_backend_extra_is_one_line(capsys, tmp_path, monkeypatch, no_work, backend,
                                           module, extra):
    monkeypatch.setitem(sys.modules, module, None)      # not importable, installed or not
    code, _, err = experiment(capsys, tmp_path, 'fig7', '--traversals', '1',
                              '--backend', backend)
    assert_one_line_error(code, err, f'--backend {backend} needs', extra)
    assert not (tmp_path / 'out').exists()


def test_unwritable_out_dir_is_found_before_work(capsys, tmp_path, no_work):
    blocker = tmp_path / 'file'
    blocker.write_text('')               # a file where a folder should be (even root fails)
    for out_dir in (blocker, blocker / 'sub'):
        code, _, err = run(['experiment', 'fig7', '--traversals', '1', '--out-dir', out_dir],
                           capsys)
        assert_one_line_error(code, err, f'--out-dir {out_dir}: cannot write there',
                              'Not a directory')
    code, _, err = run(['experiment', 'fig9', '--out-dir', blocker / 'sub'], capsys)
    assert_one_line_error(code, err, 'cannot write there')


@pytest.mark.parametrize('name', ['fig7', 'fig9', 'fig3'])
def test_empty_out_dir_is_refused(capsys, tmp_path, monkeypatch, no_work, name):
    # --out-dir "$OUT" with OUT unset: the outputs went into the current folder
    monkeypatch.chdir(tmp_path)
    code, out, err = run(['experiment', name, '--out-dir', ''], capsys)
    assert_one_line_error(code, err, "argument --out-dir: expected a folder name, got ''")
    assert out == '' and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('name, options, flags', [
    ('fig3', ['--sizes', '25'], '--sizes'), ('fig3', ['--graphs', '1'], '--graphs'),
    ('fig5', ['--sizes', '25', '--graphs', '1'], '--graphs and --sizes'),
    ('fig4', ['--graphs', '1'], '--graphs')])
def test_full_with_its_own_counts_overridden_is_refused(capsys, tmp_path, no_work, name,
                                                        options, flags):
    # before, --full silently ran the paper's counts (fig3: 4248 tasks for --sizes 25)
    code, out, err = experiment(capsys, tmp_path, name, '--full', *options)
    assert_one_line_error(code, err, f"--full runs the paper's counts; leave out {flags}")


@pytest.mark.parametrize('name, options, sizes, per_cell', [
    ('fig3', ['--full'], {25, 36, 49, 100}, 59), ('fig3', ['--sizes', '25', '--graphs', '2'],
                                                   {25}, 2),
    ('fig4', ['--full', '--sizes', '25'], {25}, 120), ('fig5', ['--full'], {25, 36, 49, 100}, 59),
    ('fig5', [], {25, 36, 49, 100}, 5)])
def test_the_task_list_has_the_sizes_and_graph_counts_asked_for(monkeypatch, capsys, tmp_path,
                                                                name, options, sizes, per_cell):
    seen = []

    def tasks_only(func, tasks, **kwargs):
        seen.extend(tasks)
        raise KeyboardInterrupt         # no work: the task list is what is checked
    monkeypatch.setattr(_runner, 'run_parallel', tasks_only)
    experiment(capsys, tmp_path, name, *options)
    assert {t[0] for t in seen} == sizes
    # (size, density, ratio, graph index, ...): graph indices 0 .. per_cell - 1 per cell
    assert max(t[3] for t in seen) == per_cell - 1


def test_a_negative_exact_max_size_is_refused(capsys, tmp_path, no_work):
    # before, -5 quietly turned the exact ceiling off, as 0 does
    code, out, err = experiment(capsys, tmp_path, 'fig3', '--exact-max-size', '-5')
    assert_one_line_error(code, err, 'an integer >= 0')


@pytest.mark.parametrize('argv', [
    ['experiment', 'fig7', '--traversals', '0'],
    ['experiment', 'fig7', '--traversals', '1', '--jobs', '0'],
    ['experiment', 'fig7', '--traversals', '1', '--n', '4'],
    ['experiment', 'fig7', '--traversals', '1', '--out-dir', '{blocker}/out'],
    ['experiment', 'pf-tradeoff', '--traversals', '0'],
])
def test_real_entry_point_has_no_traceback(tmp_path, argv):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    proc = subprocess.run([sys.executable, '-m', 'topomap_ros.cli',
                           *(a.format(blocker=blocker) for a in argv)],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count('\n') == 1 and '\r' not in proc.stderr
    assert proc.stderr.startswith('topomap: error: ') and 'Traceback' not in proc.stderr
    assert 'Warning' not in proc.stderr and proc.stdout == ''


# ------------------------------------------------------------------ isomorphic

@pytest.fixture
def path_map(tmp_path):
    G = nx.path_graph(3)
    nx.set_node_attributes(G, dict(zip(G, 'ABC')), 'label')
    p = tmp_path / 'p.json'
    mapio.write_map_json(p, G)
    return p


@pytest.mark.parametrize('atol', ['nan', 'inf', '-inf', '-1', '-0.5'])
def test_isomorphic_atol_must_be_finite_and_non_negative(capsys, path_map, atol):
    code, out, err = run(['isomorphic', path_map, path_map, f'--atol={atol}'], capsys)
    assert_one_line_error(code, err, 'argument --atol', f"'{atol}'")
    assert out == ''


def test_isomorphic_atol_zero_is_accepted(capsys, path_map):
    code, out, _ = run(['isomorphic', path_map, path_map, '--atol', '0'], capsys)
    assert code == 0 and out.strip() == 'isomorphic'


def test_isomorphic_reads_graphml_written_by_induce(tmp_path, capsys):
    G = nx.cycle_graph(4)                # unique labels: Grams(G, 3) identifies it
    nx.set_node_attributes(G, dict(zip(G, 'ABCD')), 'label')
    from topomap_ros.core.grams import grams_of_graph
    grams = tmp_path / 'g.txt'
    grams.write_text(''.join(' '.join(g) + '\n' for g in sorted(grams_of_graph(G, 3))))
    a_json, a_graphml = tmp_path / 'a.json', tmp_path / 'a.graphml'
    for out in (a_json, a_graphml):
        code, _, err = run(['induce', '--grams', grams, '--n', 3, '--seed', 0, '--out', out],
                           capsys)
        assert code == 0, err
    code, out, err = run(['isomorphic', a_json, a_graphml], capsys)
    assert code == 0 and out.strip() == 'isomorphic', err
    code, out, _ = run(['isomorphic', a_graphml, a_graphml], capsys)
    assert code == 0 and out.strip() == 'isomorphic'
    other = tmp_path / 'other.graphml'
    H = nx.path_graph(4)
    nx.set_node_attributes(H, dict(zip(H, 'ABCD')), 'label')
    mapio.write_graphml(other, H)
    code, out, _ = run(['isomorphic', a_json, other], capsys)
    assert code == 1 and out.strip() == 'not isomorphic'


def test_isomorphic_graphml_fingerprint_labels_round_trip_exactly(tmp_path, capsys):
    pytest.importorskip('topomap_ros.core.particle_filter')
    rng = np.random.default_rng(0)
    walk = [0, 1, 2, 1, 0, 1, 2, 1, 0, 1, 2, 1, 0]
    fps = tmp_path / 'f.npy'
    np.save(fps, np.array([[1.0 + v + 0.01 * rng.standard_normal()] for v in walk]))
    a_json, a_graphml = tmp_path / 'a.json', tmp_path / 'a.graphml'
    for out in (a_json, a_graphml):
        code, _, err = run(['induce', '--fingerprints', fps, '--n', 3, '--particles', 4,
                            '--seed', 0, '--out', out], capsys)
        assert code == 0, err
    M = mapio.read_graphml(a_graphml)
    assert all(isinstance(lab, np.ndarray) for _, lab in M.nodes(data='label'))
    # without --atol the float labels must be equal exactly
    code, out, err = run(['isomorphic', a_json, a_graphml], capsys)
    assert code == 0 and out.strip() == 'isomorphic', err


def test_isomorphic_graphml_without_labels(tmp_path, capsys, path_map):
    bare = tmp_path / 'bare.graphml'
    nx.write_graphml(nx.path_graph(3), bare)
    code, _, err = run(['isomorphic', path_map, bare], capsys)
    assert_one_line_error(code, err, 'bare.graphml', 'has no "label"')
    bad = tmp_path / 'bad.graphml'
    bad.write_text('<graphml')
    code, _, err = run(['isomorphic', bad, path_map], capsys)
    assert_one_line_error(code, err, 'bad.graphml', 'not valid GraphML')


@pytest.mark.parametrize('name, text, words', [
    ('deep.graphml', None, 'JSON nested more than 100 levels deep'),
    ('nan.json', '{"nodes": [{"id": NaN, "label": "A"}], "edges": []}',
     'NaN is not a finite number'),
    ('inf.json', '{"nodes": [{"id": 0, "label": "A"}, {"id": 1e400, "label": "B"}],'
                 ' "edges": [{"source": 0, "target": 1e400}]}', '1e400 is not a finite number'),
])
def test_isomorphic_refuses_deep_json_and_non_finite_ids_in_one_line(tmp_path, capsys,
                                                                     path_map, name, text,
                                                                     words):
    # was: a RecursionError traceback and exit 1 ("not isomorphic"); NaN ids were read
    bad = tmp_path / name
    if text is None:
        H = nx.path_graph(2)
        nx.set_node_attributes(H, {0: '[' * 100_000 + ']' * 100_000, 1: 'B'}, 'label')
        H.graph['json_attributes'] = 'node:label'
        nx.write_graphml(H, bad)
    else:
        bad.write_text(text)
    code, out, err = run(['isomorphic', bad, path_map], capsys)
    assert_one_line_error(code, err, name, words)
    assert out == ''


# ------------------------------------------------------------------ grams

@pytest.fixture
def cycle_map(tmp_path):
    G = nx.cycle_graph(6)
    nx.set_node_attributes(G, dict(zip(G, ['A', 'B', 'C', 'A', 'B', 'D'])), 'label')
    p = tmp_path / 'c.json'
    mapio.write_map_json(p, G)
    return p


def test_grams_refuses_to_list_too_many_grams(capsys, cycle_map, monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError('grams_of_graph called despite too many grams')
    monkeypatch.setattr('topomap_ros.core.grams.grams_of_graph', boom)
    # a 6-cycle with 4 labels: up to min(6 * 2 ** 20 walks, 4 ** 21) > 2 million 21-grams
    code, out, err = run(['grams', '--graph', cycle_map, '--n', 21], capsys)
    assert_one_line_error(code, err, f'up to {6 * 2 ** 20:.3g} distinct 21-grams',
                          f'{cli.MAX_LISTED_GRAMS:,}', '--count')
    assert out == ''


@pytest.mark.parametrize('weight', ['abc', [1, 2], 0])
def test_grams_ignores_an_edge_weight_attribute(capsys, tmp_path, monkeypatch, weight):
    # the listing bound counted walks with the edges' "weight": a string or a list gave a
    # traceback, and weight 0 a bound of 0 that let any listing through
    G = nx.cycle_graph(6)
    nx.set_node_attributes(G, dict(zip(G, ['A', 'B', 'C', 'A', 'B', 'D'])), 'label')
    nx.set_edge_attributes(G, weight, 'weight')
    p = tmp_path / 'w.json'
    mapio.write_map_json(p, G)
    code, out, err = run(['grams', '--graph', p, '--n', 3], capsys)
    assert code == 0, err
    assert out.splitlines() == sorted(' '.join(g) for g in grams_of_graph(G, 3))
    monkeypatch.setattr('topomap_ros.core.grams.grams_of_graph', None)   # not reached
    code, out, err = run(['grams', '--graph', p, '--n', 21], capsys)
    assert_one_line_error(code, err, f'up to {6 * 2 ** 20:.3g} distinct 21-grams')


def test_grams_lists_an_aliased_graph_with_many_walks_but_few_grams(capsys, tmp_path):
    # 2 labels on a 5 x 5 grid: 4e8 walks of 13 vertices, but at most 2 ** 13 grams
    G = nx.convert_node_labels_to_integers(nx.grid_2d_graph(5, 5))
    nx.set_node_attributes(G, {v: 'AB'[v % 2] for v in G}, 'label')
    p = tmp_path / 'grid.json'
    mapio.write_map_json(p, G)
    code, out, _ = run(['grams', '--graph', p, '--n', 13], capsys)
    assert code == 0
    from topomap_ros.core.grams import count_grams
    assert len(out.splitlines()) == count_grams(G, 13) > 0


def test_grams_count_stays_available_for_large_n(capsys, cycle_map):
    from topomap_ros.core.grams import count_grams
    code, out, _ = run(['grams', '--graph', cycle_map, '--n', 21, '--count'], capsys)
    G, _ = mapio.read_map_json(cycle_map)
    assert code == 0 and int(out) == count_grams(G, 21)
    code, out, _ = run(['grams', '--graph', cycle_map, '--n', 201, '--count'], capsys)
    assert code == 0 and int(out) > 0


def test_grams_lists_below_the_limit(capsys, cycle_map):
    # 6 * 2 ** 2 walks of 3 vertices: under the limit, listed as before
    code, out, _ = run(['grams', '--graph', cycle_map, '--n', 3], capsys)
    assert code == 0 and 'A B C' in out.splitlines()


def test_walk_count():
    from topomap_ros.core.grams import count_walks
    A = nx.to_numpy_array(nx.cycle_graph(6))
    assert count_walks(A, 1) == 6
    assert count_walks(A, 21) == 6 * 2 ** 20
    assert count_walks(A, 10 ** 6) == math.inf              # overflows, stops early
    E = nx.to_numpy_array(nx.empty_graph(3))
    assert [count_walks(E, n) for n in (1, 2, 10 ** 6)] == [3, 0, 0]


def test_experiment_outputs_are_replaced_only_when_complete(tmp_path, monkeypatch):
    from topomap_ros.core.errors import InputError
    path = _runner.write_csv(tmp_path / 'r.csv', [{'a': 1}])
    real = _runner.csv.DictWriter.writerows

    def full_disk(self, rows):
        real(self, rows[:1])
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(_runner.csv.DictWriter, 'writerows', full_disk)
    with pytest.raises(InputError, match='r.csv: cannot write'):
        _runner.write_csv(path, [{'a': 2}, {'a': 3}])
    assert path.read_text().split() == ['a', '1']
    assert [p.name for p in tmp_path.iterdir()] == ['r.csv']


@pytest.mark.parametrize('option, value, needle', [
    ('--seed', '-1', 'argument --seed: expected an integer >= 0'),          # was a traceback
    ('--sigma-l', '1e308', 'argument --sigma-l: expected a number in [1e-06'),  # overflow
    ('--sigma-l', '1e-308', 'argument --sigma-l: expected a number in [1e-06'),  # 1 / 0
    ('--gram-weight', '1e308', 'argument --gram-weight: expected a number in [0'),
    ('--particles', '1000000000', 'argument --particles: expected an integer in 1..10000'),
])
def test_induce_filter_options_checked_in_the_parser(capsys, tmp_path, option, value, needle):
    fp = tmp_path / 'fp.json'
    fp.write_text('{"fingerprints": [[1.0], [2.0], [1.1], [2.1]]}')
    code, _, err = run(['induce', '--fingerprints', fp, '--n', '1', option, value,
                        '--out', tmp_path / 'm.json'], capsys)
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / 'm.json').exists()


def test_grams_count_prints_counts_of_any_size_and_large_n_lists_no_traceback(
        capsys, cycle_map, tmp_path):
    K4 = nx.complete_graph(4)               # 4 * 3 ** (n - 1) grams: 4771 digits at n = 9999
    nx.set_node_attributes(K4, dict(zip(K4, 'ABCD')), 'label')
    mapio.write_map_json(tmp_path / 'k4.json', K4)
    code, out, _ = run(['grams', '--graph', tmp_path / 'k4.json', '--n', 9999, '--count'],
                       capsys)
    digits = math.floor(9998 * math.log10(3) + math.log10(4)) + 1
    # was a ValueError (more than Python's 4300 digits); 4 * 3 ** 9998 ends in 6
    assert code == 0 and len(out.strip()) == digits > 4300 and out.strip()[-1] == '6'
    code, _, err = run(['grams', '--graph', cycle_map, '--n', 1001], capsys)
    assert_one_line_error(code, err, 'distinct 1001-grams', '--count')   # was an OverflowError


def test_induce_out_folder_must_be_writable_before_work(capsys, tmp_path, monkeypatch):
    fp = tmp_path / 'fp.json'
    fp.write_text('{"fingerprints": [[1.0], [2.0], [1.1], [2.1]]}')

    def refuse(*args, **kwargs):
        raise PermissionError(13, 'Read-only file system')
    monkeypatch.setattr('tempfile.TemporaryFile', refuse)
    monkeypatch.setattr('topomap_ros.core.particle_filter.induce_pf', lambda *a, **k: 1 / 0)
    code, _, err = run(['induce', '--fingerprints', fp, '--n', '1', '--out',
                        tmp_path / 'm.json'], capsys)
    assert_one_line_error(code, err, 'cannot write in', 'Read-only file system')


def test_ignored_options_are_not_warned_before_an_input_error(capsys, tmp_path):
    code, _, err = run(['induce', '--grams', tmp_path / 'none.grams', '--n', '3', '--mode',
                        'online', '--particles', '5', '--out', tmp_path / 'o.json'], capsys)
    assert_one_line_error(code, err, 'no such file')


def test_exact_warns_that_it_ignores_the_seed(capsys, tmp_path):
    grams = tmp_path / 'g.grams'
    grams.write_text('A B A\nB A B\n')
    for seed in ('3', '0'):
        code, _, err = run(['induce', '--grams', grams, '--n', '3', '--method', 'exact',
                            '--seed', seed, '--out', tmp_path / 'm.json'], capsys)
        assert code == 0 and 'topomap: warning: --seed is ignored by --method exact' in err


# ------------------------------------------------------------------ list options, --n, --jobs

def _parsed(name, *argv):
    import importlib
    from topomap_ros.experiments import EXPERIMENTS
    parser = cli._Parser()
    importlib.import_module(EXPERIMENTS[name]).add_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.mark.parametrize('name, option, values, distinct', [
    (name, option, values, distinct)
    for name in ('fig3', 'fig4', 'fig5')
    for option, values, distinct in (
        ('--sizes', ['36', '25', '36'], [36, 25]),
        ('--densities', ['half', 'full', 'half'], ['half', 'full']),
        ('--label-ratios', ['0.5', '1', '0.50', '1.0'], [0.5, 1.0]),
        ('--ns', ['5', '3', '5', '3'], [5, 3]))
] + [
    ('pf-ablations', '--variants', ['fused', 'sonar-n1', 'fused'], ['fused', 'sonar-n1']),
    ('pf-tradeoff', '--kinds', ['discrete', 'discrete'], ['discrete']),
])
def test_list_options_count_a_repeated_value_once_in_the_order_given(name, option, values,
                                                                     distinct):
    # before: only --sizes was de-duplicated; --ns 3 3 ran (and counted) every graph twice
    args = _parsed(name, option, *values)
    assert getattr(args, option[2:].replace('-', '_')) == distinct


def test_fig3_repeated_n_counts_each_graph_once(tmp_path, capsys):
    code, out, err = experiment(capsys, tmp_path, 'fig3', '--graphs', '1', '--sizes', '9',
                                '--ns', '3', '3', '--densities', 'full', 'full',
                                '--label-ratios', '1', '1.0', '--exact-max-size', '0',
                                '--backend', 'sequential', '--no-progress')
    assert code == 0, err
    row = out.splitlines()[2].split()             # under the header and the rule
    assert row[:5] == ['3', 'full', '9', '1.00', '1']           # graphs 1, was 2
    assert (tmp_path / 'out' / 'fig3.csv').read_text().count('\n') == 2   # header + 1 row


def test_pf_ablations_refuses_n_and_does_not_offer_it(capsys, tmp_path, no_work):
    # before: --n 15 was accepted and ignored (each variant has its own n)
    code, _, err = experiment(capsys, tmp_path, 'pf-ablations', '--n', '15')
    assert_one_line_error(code, err, 'argument --n: each variant has its own n',
                          'sonar-n1 1', 'takes none')
    code, out, _ = experiment(capsys, tmp_path, 'pf-ablations', '--help')
    assert code == 0 and '--n ' not in out and '--variants' in out
    code, out, _ = experiment(capsys, tmp_path, 'fig7', '--help')
    assert '--n N' in out


@pytest.fixture
def parallel_calls(monkeypatch):
    """The n_jobs every joblib.Parallel of the runner is made with."""
    import joblib
    seen = []

    class Spy(joblib.Parallel):
        def __init__(self, *args, **kwargs):
            seen.append(kwargs.get('n_jobs'))
            super().__init__(*args, **kwargs)
    monkeypatch.setattr(joblib, 'Parallel', Spy)
    return seen


@pytest.mark.parametrize('backend, n_jobs, tasks, workers', [
    ('threading', 1000, 3, 3),                   # was 1000 (loky: minutes of start-up)
    ('loky', 1000, 2, 2),
    ('threading', -1, 1, 1),
    ('threading', 2, 5, 2),
    ('sequential', 8, 4, 1),
])
def test_workers_are_capped_at_the_number_of_tasks(parallel_calls, backend, n_jobs, tasks,
                                                   workers):
    out = _runner.run_parallel(abs, [-t for t in range(tasks)], n_jobs=n_jobs,
                               backend=backend, progress=False)
    assert out == list(range(tasks))
    assert parallel_calls == [workers]


def test_progress_into_a_log_file_is_a_few_lines_not_an_update_per_task(monkeypatch):
    # stderr redirected to a file: before, every task redrew the bar with a carriage
    # return (1.6 kB for 30 traversals, ten updates a second on long runs)
    import io
    import time
    log = io.StringIO()
    monkeypatch.setattr(sys, 'stderr', log)

    def slow(t):
        time.sleep(0.12)    # past the terminal refresh interval (0.1 s) at every task
        return t
    assert _runner.run_parallel(slow, list(range(12)), backend='sequential',
                                desc='tasks') == list(range(12))
    text = log.getvalue()
    assert text.count('\r') <= 2 and text.endswith('\n'), repr(text)
    assert '12/12' in text.splitlines()[-1]


def test_experiment_jobs_beyond_its_tasks_start_no_more_workers(capsys, tmp_path,
                                                                parallel_calls):
    code, _, err = experiment(capsys, tmp_path, 'fig7', '--traversals', '2', '--length', '12',
                              '--jobs', '1000', '--no-progress')
    assert code == 0, err
    assert parallel_calls == [2]


@pytest.mark.parametrize('parse, text, value', [
    (_cli_util.sigma_arg, '1e-06', MIN_SIGMA), (_cli_util.sigma_arg, '1e6', MAX_SIGMA),
    (_cli_util.weight_arg, '0', 0.0), (_cli_util.weight_arg, '1e6', MAX_WEIGHT),
    (_cli_util.particles_arg, '1', 1), (_cli_util.particles_arg, '10000', MAX_PARTICLES),
    (_cli_util.length_arg, '1000000', _cli_util.MAX_LENGTH),
    (_cli_util.count_arg, '1', 1), (_cli_util.seed_arg, '0', 0),
])
def test_the_ends_of_a_documented_range_are_accepted(parse, text, value):
    assert parse(text) == value


def test_write_csv_header_is_the_union_of_the_row_keys_in_first_seen_order(tmp_path):
    path = _runner.write_csv(tmp_path / 'r.csv', [{'b': 1, 'a': 2}, {'a': 3, 'c': 4}])
    assert path.read_text().splitlines() == ['b,a,c', '1,2,', ',3,4']


def test_every_option_of_every_command_and_experiment_has_a_help_text():
    # an option without help shows in --help as its name alone: --label-ratios LABEL_RATIOS
    parsers = {}
    for action in cli.build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            parsers.update(action.choices)
    for name, module in cli._experiment_names().items():
        parsers[f'experiment {name}'] = parser = argparse.ArgumentParser()
        importlib.import_module(module).add_arguments(parser)
    bare = [f'{name} {action.option_strings[0]}' for name, parser in parsers.items()
            for action in parser._actions if action.option_strings and action.help is None]
    assert bare == []


def test_induce_help_says_up_front_that_a_graphml_out_is_written_as_graphml(capsys):
    code, out, _ = run(['induce', '--help'], capsys)
    assert code == 0
    assert 'GraphML for an --out ending in .graphml' in ' '.join(out.split('options:')[0].split())


@pytest.mark.parametrize('content, words', [
    # a map (pretty-printed map JSON): its lines were read as n-grams of 1 and 5 labels
    ('{\n "nodes": [{"id": 0, "label": "A"}],\n "edges": []\n}\n',
     ['line 2 has 5 labels', 'it looks like a JSON map: topomap grams --graph']),
    # a JSON history: one "n-gram" of all its labels, commas and quotes included
    ('["A", "B", "A"]', ['the n-grams have length 3, but --n is 1',
                         'it looks like a JSON list: a label history is --history']),
])
def test_induce_grams_given_a_json_file_says_which_option_reads_it(tmp_path, capsys, content,
                                                                     words):
    path = tmp_path / 'g.json'
    path.write_text(content)
    code, _, err = run(['induce', '--grams', path, '--n', 1, '--out', tmp_path / 'm.json'],
                       capsys)
    assert_one_line_error(code, err, *words)


# ------------------------------------------------------------------ files of another sort

def _ring_map(path, **extra):
    G = nx.cycle_graph(4)
    nx.set_node_attributes(G, dict(enumerate('ABAC')), 'label')
    if path.suffix == '.graphml':
        G.graph.update(extra)
        return mapio.write_graphml(path, G)
    return mapio.write_map_json(path, G, extra=extra)


@pytest.mark.parametrize('suffix', ['.json', '.graphml'])
@pytest.mark.parametrize('command', ['isomorphic', 'grams', 'draw', 'evaluate', 'truth'])
def test_a_map_of_another_schema_is_refused(tmp_path, capsys, command, suffix):
    # was: read as a map, whatever its "schema" said
    other = _ring_map(tmp_path / f'other{suffix}', schema='someone/else/2')
    good = _ring_map(tmp_path / 'good.json', schema=cli.SCHEMA)
    truth = _ring_map(tmp_path / 'truth.json')          # no schema: a ground truth
    argv = {'isomorphic': ['isomorphic', other, good],
            'grams': ['grams', '--graph', other, '--n', 3, '--out', tmp_path / 'g.txt'],
            'draw': ['draw', other, '--out', tmp_path / 'p.png'],
            'evaluate': ['evaluate', other, '--truth', truth],
            'truth': ['evaluate', good, '--truth', other]}[command]
    code, out, err = run(argv, capsys)
    assert_one_line_error(code, err, f'{other}: "schema" is "someone/else/2", not '
                                     f'"topomap_ros/map/1": a file of another format or '
                                     f'version')
    assert out == '' and not (tmp_path / 'g.txt').exists() \
        and not (tmp_path / 'p.png').exists()
    # this version's schema, or none, is read
    assert run(['isomorphic', good, truth], capsys)[0] == 0


@pytest.mark.parametrize('option', ['--history', '--true-places'])
def test_a_map_json_in_a_text_history_is_refused(tmp_path, capsys, option):
    # was: --history read a map JSON of another name line by line, as 23 labels, and
    # wrote a map of them
    G = nx.cycle_graph(4)
    nx.set_node_attributes(G, dict(enumerate('ABAC')), 'label')
    shown = tmp_path / 'walk.txt'
    shown.write_text(json.dumps(mapio.map_to_json(G), indent=1))
    m = mapio.write_map_json(tmp_path / 'm.json', G, n=3, assignment=[0, 1, 2, 3, 0])
    argv = {'--history': ['induce', '--history', shown, '--n', 1, '--out', tmp_path / 'o.json'],
            '--true-places': ['evaluate', m, '--truth', m, '--true-places', shown]}[option]
    code, out, err = run(argv, capsys)
    assert_one_line_error(code, err, f'{shown}: a JSON object (it looks like a map JSON), '
                                     f'not a label history: {option} takes one label per '
                                     f'line or a JSON list of labels')
    assert out == '' and not (tmp_path / 'o.json').exists()
    # labels that look like JSON objects but are text stay a history
    shown.write_text('{A}\n{B}\n{A}\n')
    code, _, err = run(['induce', '--history', shown, '--n', 1, '--seed', 0,
                        '--out', tmp_path / 'o.json'], capsys)
    assert code == 0, err


@pytest.mark.parametrize('name, option, limit', [      # _cli_util MAX_GRAPHS, MAX_RESTARTS
    ('fig3', '--graphs', 10_000), ('fig4', '--graphs', 10_000), ('fig5', '--graphs', 10_000),
    ('fig3', '--restarts', 100_000), ('fig4', '--trials', 100_000)])
@pytest.mark.parametrize('much', ['+1', 10 ** 20])
def test_huge_counts_of_the_grid_experiments_are_refused(capsys, tmp_path, no_work, name,
                                                         option, limit, much):
    # was: --graphs 1e11 built tasks for hours, --restarts 1e11 a traceback (numpy cannot
    # spawn that many seeds), exit 1
    value = limit + 1 if much == '+1' else much
    code, _, err = experiment(capsys, tmp_path, name, option, value, '--no-progress')
    assert_one_line_error(code, err, f'argument {option}: expected an integer in '
                                     f'1..{limit}, got {str(value)!r}')
    assert not (tmp_path / 'out').exists()


def test_a_gram_length_of_uncountable_walks_says_so(capsys, tmp_path, no_work):
    # was: 'the Wean Hall graph has inf walks of 9999 vertices'
    code, _, err = experiment(capsys, tmp_path, 'fig7', '--n', 9999, '--length', 10000,
                              '--no-progress')
    assert_one_line_error(code, err, 'n = 9999: the Wean Hall graph has over 1e308 walks '
                                     'of 9999 vertices, more than the 2e+06')
    assert not (tmp_path / 'out').exists()


def test_a_fingerprint_file_as_grams_is_not_called_a_map(tmp_path, capsys):
    # was: '(it looks like a JSON map: topomap grams --graph lists its n-grams; ...)'
    fp = tmp_path / 'fp.json'
    fp.write_text(json.dumps({'fingerprints': [[1.0], [2.0], [1.0]]}))
    code, _, err = run(['induce', '--grams', fp, '--n', 1, '--out', tmp_path / 'm.json'],
                       capsys)
    assert_one_line_error(code, err, '(it looks like a fingerprint history: that is '
                                     '--fingerprints; --grams takes a text file')
    assert 'JSON map' not in err and not (tmp_path / 'm.json').exists()
