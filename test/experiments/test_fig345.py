"""Tiny runs of the fig3 / fig4 / fig5 experiments through ``topomap experiment``."""

import csv

import networkx as nx
import pytest

from topomap_ros import cli
from topomap_ros.experiments import fig3, fig4, fig5

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'
TIMING = {'sls_seconds', 'exact_seconds', 'seconds'}


def experiment(capsys, name, out_dir, *options):
    code = cli.main(['experiment', name, '--out-dir', str(out_dir), '--no-progress',
                     *map(str, options)])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


def read_csv(path):
    with open(path, newline='') as fh:
        return list(csv.DictReader(fh))


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 5000     # a real figure, not an empty file


def without_timing(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def test_graph_seed_is_per_cell_and_stable():
    a = fig3.graph_seed(0, 25, 'full', 0.5, 0)
    assert a == fig3.graph_seed(0, 25, 'full', 0.5, 0)
    others = {fig3.graph_seed(0, 25, 'full', 0.5, 1), fig3.graph_seed(0, 25, 'half', 0.5, 0),
              fig3.graph_seed(0, 36, 'full', 0.5, 0), fig3.graph_seed(0, 25, 'full', 0.75, 0),
              fig3.graph_seed(1, 25, 'full', 0.5, 0)}
    assert a not in others and len(others) == 5


@pytest.fixture(scope='module')
def fig3_sequential(tmp_path_factory):
    """One sequential fig3 run shared by the backend comparison."""
    out = tmp_path_factory.mktemp('fig3_seq')
    code = cli.main(['experiment', 'fig3', '--out-dir', str(out), '--no-progress',
                     '--backend', 'sequential', '--graphs', '2', '--sizes', '25',
                     '--densities', 'full', 'minimal', '--label-ratios', '1.0', '0.5',
                     '--ns', '3', '5', '--restarts', '5', '--exact-time-limit', '20'])
    assert code == 0
    return out


def test_fig3_content(fig3_sequential):
    rows = read_csv(fig3_sequential / 'fig3.csv')
    assert len(rows) == 2 * 2 * 2 * 2                      # graphs x densities x ratios x n
    for col in ('size', 'density', 'label_ratio', 'n', 'seed', 'gt_vertices', 'sls_vertices',
                'sls_isomorphic', 'sls_larger', 'exact_status', 'exact_size', 'identifiable',
                'sls_seconds', 'exact_seconds'):
        assert col in rows[0]
    assert {(r['density'], float(r['label_ratio']), int(r['n'])) for r in rows} == {
        (d, q, n) for d in ('full', 'minimal') for q in (1.0, 0.5) for n in (3, 5)}
    for r in rows:
        assert int(r['gt_vertices']) == 25
        if float(r['label_ratio']) == 1.0:
            # unaliased: every map is isomorphic, and the ceiling is 100 %
            assert r['sls_isomorphic'] == '1' and r['sls_vertices'] == '25'
            assert r['exact_status'] == 'optimal' and r['identifiable'] == '1'
        if r['exact_status'] == 'optimal':
            # the exact map is the smallest consistent one: never larger than GT or SLS
            assert int(r['exact_size']) <= 25
            assert int(r['exact_size']) <= int(r['sls_vertices'])
            assert r['gt_minimal'] == str(int(int(r['exact_size']) == 25))
            assert r['sls_at_minimum'] == str(int(r['exact_size'] == r['sls_vertices']))
        if r['identifiable'] == '1':
            assert r['gt_minimal'] == '1'
        if r['sls_isomorphic'] == '1':
            assert r['sls_larger'] == '0'
    summary = read_csv(fig3_sequential / 'fig3_summary.csv')
    unaliased = [s for s in summary if float(s['label_ratio']) == 1.0]
    assert len(unaliased) == 4
    assert all(float(s['sls_isomorphic_pct']) == 100.0 for s in unaliased)
    assert all(float(s['ceiling_pct']) == 100.0 for s in unaliased)
    assert_png(fig3_sequential / 'fig3.png')


@pytest.mark.parametrize('backend', ['loky', 'threading'])
def test_fig3_backends_give_the_same_rows(tmp_path, capsys, fig3_sequential, backend):
    out = experiment(capsys, 'fig3', tmp_path, '--backend', backend, '--jobs', 2,
                     '--graphs', 2, '--sizes', 25, '--densities', 'full', 'minimal',
                     '--label-ratios', 1.0, 0.5, '--ns', 3, 5, '--restarts', 5,
                     '--exact-time-limit', 20)
    assert 'SLS iso%' in out                               # the summary table
    assert without_timing(read_csv(tmp_path / 'fig3.csv')) == without_timing(
        read_csv(fig3_sequential / 'fig3.csv'))
    assert_png(tmp_path / 'fig3.png')


def test_fig3_without_exact(tmp_path, capsys):
    experiment(capsys, 'fig3', tmp_path, '--backend', 'sequential', '--graphs', 1,
               '--sizes', 25, '--densities', 'half', '--label-ratios', 0.75, '--ns', 3,
               '--restarts', 3, '--exact-max-size', 0)
    rows = read_csv(tmp_path / 'fig3.csv')
    assert len(rows) == 1 and rows[0]['exact_status'] == '' and rows[0]['identifiable'] == ''
    summary = read_csv(tmp_path / 'fig3_summary.csv')
    assert summary[0]['ceiling_pct'] == ''


def test_fig4_content(tmp_path, capsys):
    out = experiment(capsys, 'fig4', tmp_path, '--backend', 'sequential', '--graphs', 2,
                     '--sizes', 25, '--densities', 'full', 'half', '--label-ratios', 1.0, 0.5,
                     '--ns', 3, 5, '--trials', 10)
    assert 'trial 1%' in out
    rows = read_csv(tmp_path / 'fig4.csv')
    assert len(rows) == 2 * 2 * 2 * 2
    for r in rows:
        assert 1 <= int(r['trials_run']) <= 10
        if r['first_isomorphic']:
            assert int(r['first_isomorphic']) == int(r['trials_run'])
            assert int(r['consistent_trials']) >= 1
        else:
            assert int(r['trials_run']) == 10
        if float(r['label_ratio']) == 1.0:
            assert r['first_isomorphic'] == '1'            # unaliased: the first trial
    assert_png(tmp_path / 'fig4.png')


def test_fig5_content(tmp_path, capsys):
    from topomap_ros.core.environments import grid_environment
    from topomap_ros.core.grams import grams_of_graph
    out = experiment(capsys, 'fig5', tmp_path, '--backend', 'loky', '--jobs', 2,
                     '--graphs', 1, '--sizes', 25, '--ns', 3, 5, 7)
    assert 'n=7' in out
    rows = read_csv(tmp_path / 'fig5.csv')
    assert len(rows) == 3 * 3 * 3                          # densities x ratios x n
    by_graph = {}
    for r in rows:
        by_graph.setdefault((r['density'], r['label_ratio']), {})[int(r['n'])] = int(r['grams'])
    for counts in by_graph.values():
        assert counts[3] < counts[5] < counts[7]           # grows with n
    # spot check against a full enumeration of the re-created graph
    r = next(r for r in rows if r['density'] == 'half' and r['n'] == '5')
    G = grid_environment(25, 'half', float(r['label_ratio']), seed=int(r['seed']))
    assert int(r['grams']) == len(grams_of_graph(G, 5))
    summary = read_csv(tmp_path / 'fig5_summary.csv')
    assert len(summary) == 27
    assert_png(tmp_path / 'fig5.png')


@pytest.mark.parametrize('module', [fig3, fig4, fig5], ids=['fig3', 'fig4', 'fig5'])
def test_a_gram_length_given_in_python_is_checked_before_the_run(module, tmp_path):
    # the parser's --ns check is skipped by arguments made in Python; checked first, before
    # the other arguments (here --full with --graphs) and any graph is made
    import argparse
    from topomap_ros.core.errors import InputError
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    args = parser.parse_args(['--out-dir', str(tmp_path), '--no-progress', '--full',
                              '--graphs', '1'])
    args.ns = [3, 4]
    with pytest.raises(InputError, match='n must be odd, got 4'):
        module.run(args)
    assert not list(tmp_path.iterdir())


def test_experiment_bad_arguments(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(['experiment', 'fig3', '--out-dir', str(tmp_path), '--ns', '4'])
    _, err = capsys.readouterr()
    assert exc.value.code == 2 and err.startswith('topomap: error: ') and err.count('\n') == 1
    assert 'expected an odd integer in 1..99' in err
    with pytest.raises(SystemExit) as exc:
        cli.main(['experiment', 'fig4', '--backend', 'nope'])
    assert exc.value.code == 2


def test_gram_listing_check_counts_the_cells_only_when_the_full_grid_is_too_big():
    from topomap_ros.core.errors import InputError
    from topomap_ros.core.environments import grid_environment
    from topomap_ros.core.grams import MAX_WALKS, count_grams
    seed = fig3.graph_seed(0, 25, 'minimal', 1.0, 0)
    # a spanning tree of the 5 x 5 grid has far fewer 11-grams than the full grid
    assert count_grams(grid_environment(25, 'minimal', 1.0, seed=seed), 11) <= MAX_WALKS
    fig3.check_gram_listing([(25, 'minimal', 1.0, seed)], [3, 11])
    fig3.check_gram_listing([(25, 'full', 1.0, seed)], [3, 9])     # bound passes
    with pytest.raises(InputError, match='--ns 11: a full 25-vertex grid'):
        fig3.check_gram_listing([(25, 'minimal', 1.0, seed), (25, 'full', 1.0, seed)],
                                [11])


def _fig3_row(iso, larger, failed, identifiable, gt_minimal, at_minimum, connected,
              size=25, density='half', ratio=0.75, n=3):
    return {'n': n, 'density': density, 'size': size, 'label_ratio': ratio,
            'sls_isomorphic': iso, 'sls_larger': larger, 'sls_failed': failed,
            'identifiable': identifiable, 'gt_minimal': gt_minimal,
            'sls_at_minimum': at_minimum, 'sls_connected': connected, 'sls_seconds': 1.0}


def test_fig3_summary_rates_of_hand_made_rows():
    rows = [_fig3_row(1, 0, 0, 1, 1, 1, 1),
            _fig3_row(0, 1, 0, 0, 0, 0, 0),             # a smaller map exists, SLS disconnected
            _fig3_row(0, 0, 1, 'unknown', '', '', ''),  # SLS failed, exact timed out
            _fig3_row(1, 0, 0, 1, 1, 1, 1)]
    [s] = fig3.summarise(rows)
    assert (s['n'], s['density'], s['size'], s['label_ratio'], s['graphs']) == (
        3, 'half', 25, 0.75, 4)
    assert s['sls_isomorphic_pct'] == 50.0
    assert s['sls_larger_pct'] == 25.0 and s['sls_failed_pct'] == 25.0
    assert s['exact_graphs'] == 4
    assert s['ceiling_pct'] == 50.0 and s['unknown_pct'] == 25.0
    # shares of the graphs whose exact solve finished (3), not of all 4
    assert s['gt_minimal_pct'] == pytest.approx(200 / 3)
    assert s['sls_at_minimum_pct'] == pytest.approx(200 / 3)
    assert s['sls_disconnected_pct'] == 25.0           # only the one map known disconnected


def test_fig3_summary_of_the_csv_rows_it_was_made_from(fig3_sequential):
    rows = read_csv(fig3_sequential / 'fig3.csv')
    summary = read_csv(fig3_sequential / 'fig3_summary.csv')
    assert len(summary) == len({(r['n'], r['density'], r['size'], r['label_ratio'])
                                for r in rows})
    for s in summary:
        cell = [r for r in rows if (r['n'], r['density'], r['size'], r['label_ratio']) ==
                (s['n'], s['density'], s['size'], s['label_ratio'])]
        assert int(s['graphs']) == len(cell)
        assert float(s['sls_isomorphic_pct']) == pytest.approx(
            100 * sum(r['sls_isomorphic'] == '1' for r in cell) / len(cell))
        assert float(s['sls_disconnected_pct']) == pytest.approx(
            100 * sum(r['sls_connected'] == '0' for r in cell) / len(cell))


def test_fig3_exact_ceiling_runs_up_to_and_including_exact_max_size(tmp_path, capsys):
    experiment(capsys, 'fig3', tmp_path, '--backend', 'sequential', '--graphs', 1,
               '--sizes', 4, 9, '--densities', 'full', '--label-ratios', 1.0, '--ns', 3,
               '--restarts', 2, '--exact-max-size', 4)
    status = {int(r['size']): r['exact_status'] for r in read_csv(tmp_path / 'fig3.csv')}
    assert status == {4: 'optimal', 9: ''}


def test_fig5_summary_is_the_mean_and_spread_of_each_series():
    rows = [{'size': 25, 'density': 'full', 'label_ratio': 0.5, 'n': 3, 'grams': g}
            for g in (1, 2, 6)]
    rows.append({'size': 25, 'density': 'full', 'label_ratio': 0.5, 'n': 5, 'grams': 7})
    s3, s5 = fig5.summarise(rows)
    assert (s3['n'], s3['graphs'], s5['n'], s5['graphs']) == (3, 3, 5, 1)
    assert s3['mean_grams'] == 3.0                         # the mean, not the median 2
    assert s3['std_grams'] == pytest.approx((14 / 3) ** 0.5)
    assert (s5['mean_grams'], s5['std_grams']) == (7.0, 0.0)


def test_fig3_sls_seed_differs_between_the_gram_lengths_of_a_graph(monkeypatch):
    from topomap_ros.core import sls
    seeds = []
    real = sls.induce_sls

    def spy(gamma, n, **kw):
        seeds.append(kw['seed'])
        return real(gamma, n, **kw)
    monkeypatch.setattr(sls, 'induce_sls', spy)
    graph = fig3.graph_seed(0, 9, 'full', 1.0, 0)
    for n in (3, 5, 3):
        fig3._task(9, 'full', 1.0, 0, graph, n, 1, None, 1.0, False)
    # reproducible, but the SLS of n = 5 does not replay the random choices of n = 3
    assert seeds[0] == seeds[2] and seeds[0] != seeds[1]


def test_fig4_first_isomorphic_trial_counts_the_trials_that_found_no_map(monkeypatch):
    from topomap_ros.core import sls
    from topomap_ros.core.environments import grid_environment
    G = grid_environment(4, 'full', 1.0, seed=0)
    wrong = nx.Graph()
    wrong.add_node(0, label='nowhere')
    answers = iter([None, wrong, None, G.copy(), G.copy()])
    monkeypatch.setattr(sls, 'sls_trial', lambda gamma, n, **kw: next(answers))
    res = fig4.first_isomorphic_trial(G, 3, trials=10, seed=0)
    # trials 1 and 3 found no map, trial 2 a wrong one, trial 4 the environment
    assert res['first_isomorphic'] == 4 and res['trials_run'] == 4
    assert res['consistent_trials'] == 2
