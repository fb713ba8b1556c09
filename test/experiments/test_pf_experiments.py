"""Tests of the particle-filter experiments (fig7, fig10, pf-ablations, pf-tradeoff)."""

import argparse
import csv

import networkx as nx
import pytest

from topomap_ros.core import wean_hall as wh
from topomap_ros.core.errors import InputError
from topomap_ros.experiments import EXPERIMENTS, _pf_common, fig7, fig10, pf_ablations, pf_tradeoff


def _args(module, tmp_path, *extra):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser.parse_args(['--out-dir', str(tmp_path), '--jobs', '1',
                              '--backend', 'sequential', '--no-progress', *extra])


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_registered():
    assert EXPERIMENTS['fig7'].endswith('.fig7') and EXPERIMENTS['fig10'].endswith('.fig10')
    assert EXPERIMENTS['pf-ablations'].endswith('.pf_ablations')
    assert EXPERIMENTS['pf-tradeoff'].endswith('.pf_tradeoff')


@pytest.mark.parametrize('module,name', [(fig7, 'fig7'), (fig10, 'fig10')])
def test_figure_experiments_write_rows_and_plot(module, name, tmp_path, capsys):
    assert module.run(_args(module, tmp_path, '--traversals', '3', '--length', '60')) == 0
    rows = _rows(tmp_path / f'{name}.csv')
    assert len(rows) == 3
    assert (tmp_path / f'{name}.png').stat().st_size > 0
    for r in rows:
        assert 0.0 <= float(r['partition_accuracy']) <= 1.0
        assert 0.0 <= float(r['oracle_accuracy']) <= 1.0
        assert int(r['n_vertices']) >= 1 and float(r['hausdorff']) >= 0
        assert r['isomorphic'] in ('True', 'False')
        assert int(r['visited_places']) <= 11 and int(r['visited_edges']) <= 13
    assert len({r['seed'] for r in rows}) == 3
    out = capsys.readouterr().out
    assert f'{name}: isomorphic' in out and 'oracle' in out


def test_a_map_with_too_many_walks_loses_its_hausdorff_distance_not_the_run(tmp_path, capsys):
    # n = 13: the truth has 1.7e6 walks, the filter's maps of this seed more than 2e6
    assert fig7.run(_args(fig7, tmp_path, '--traversals', '2', '--n', '13', '--seed', '0')) == 0
    rows = _rows(tmp_path / 'fig7.csv')          # was an error after the progress bar
    assert len(rows) == 2 and any(r['hausdorff'] == 'nan' for r in rows)
    assert all(int(r['n_vertices']) >= 1 for r in rows)
    assert 'not computed for ' in capsys.readouterr().out
    with pytest.raises(InputError, match=r'times 2 for its split maps'):
        pf_tradeoff.run(_args(pf_tradeoff, tmp_path, '--traversals', '1', '--n', '13'))


def test_figure_experiment_is_reproducible(tmp_path):
    a, b = tmp_path / 'a', tmp_path / 'b'
    assert fig10.run(_args(fig10, a, '--traversals', '2', '--length', '40', '--seed', '5')) == 0
    assert fig10.run(_args(fig10, b, '--traversals', '2', '--length', '40', '--seed', '5')) == 0
    ra, rb = _rows(a / 'fig10.csv'), _rows(b / 'fig10.csv')
    assert len(ra) == len(rb) == 2
    for x, y in zip(ra, rb):     # every column but the run time
        assert {k: v for k, v in x.items() if k != 'seconds'} == \
            {k: v for k, v in y.items() if k != 'seconds'}


def test_ablations_one_row_per_variant_and_traversal(tmp_path, capsys):
    args = _args(pf_ablations, tmp_path, '--traversals', '2', '--length', '50',
                 '--variants', 'fused', 'discrete', 'colour-n1')
    assert pf_ablations.run(args) == 0
    rows = _rows(tmp_path / 'pf-ablations.csv')
    assert sorted(r['variant'] for r in rows) == ['colour-n1'] * 2 + ['discrete'] * 2 + \
        ['fused'] * 2
    assert {r['objective'] for r in rows if r['variant'] == 'colour-n1'} == {'paper'}
    assert (tmp_path / 'pf-ablations.png').stat().st_size > 0
    # the same traversals for every variant
    assert len({r['seed'] for r in rows}) == 2
    assert 'discrete: isomorphic' in capsys.readouterr().out


def test_tradeoff_scores_truth_and_candidates(tmp_path, capsys):
    args = _args(pf_tradeoff, tmp_path, '--traversals', '1', '--length', '60',
                 '--kinds', 'rgb_hist_5x5x5', 'discrete')
    assert pf_tradeoff.run(args) == 0
    rows = _rows(tmp_path / 'pf-tradeoff.csv')
    kinds = {r['kind'] for r in rows}
    assert kinds == {'rgb_hist_5x5x5', 'discrete'}
    assert sum(r['candidate'] == 'truth' for r in rows) == 2
    assert {'merge', 'split-time'} <= {r['candidate'] for r in rows}
    merged = [r for r in rows if r['candidate'] == 'merge']
    truth = {r['kind']: r for r in rows if r['candidate'] == 'truth'}
    for r in merged:
        assert int(r['n_vertices']) == int(truth[r['kind']]['n_vertices']) - 1
    assert (tmp_path / 'pf-tradeoff_summary.csv').stat().st_size > 0
    assert (tmp_path / 'pf-tradeoff.png').stat().st_size > 0
    assert 'local search from the truth' in capsys.readouterr().out


def test_candidates_are_valid_assignments():
    G = wh.wean_graph()
    walk = [0, 1, 2, 3, 2, 1, 0, 1, 5, 3, 6, 9, 10, 9]
    cands = pf_tradeoff.candidates(walk, G)
    assert cands
    for typ, _, a in cands:
        assert len(a) == len(walk)
        assert all(x != y for x, y in zip(a[:-1], a[1:]))  # no self-loops
        k = len(set(a))
        assert k == len(set(walk)) + (1 if typ.startswith('split') else -1)


def test_visited_subgraph():
    G = wh.wean_graph()
    H = _pf_common.visited_subgraph(G, [0, 1, 2, 1, 0])
    assert set(H.nodes) == {0, 1, 2} and H.number_of_edges() == 2
    assert nx.is_isomorphic(H, nx.path_graph(3))
