"""Tests of the particle-filter experiments (fig7, fig10, pf-ablations, pf-tradeoff)."""

import argparse
import csv

import networkx as nx
import pytest

from topomap_ros.core import wean_hall as wh
from topomap_ros.core.errors import InputError
from topomap_ros.core.pf_oracle import visited_subgraph
from topomap_ros.experiments import (EXPERIMENTS, _pf_common, _runner, fig7, fig10, pf_ablations,
                                     pf_tradeoff)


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
    # before: only fig3, fig4, fig5 and fig9 said where they wrote
    assert out.splitlines()[-1] == f'wrote {tmp_path / f"{name}.csv"}, {tmp_path / f"{name}.png"}'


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
    out = capsys.readouterr().out
    assert 'discrete: isomorphic' in out
    assert out.splitlines()[-1] == (f'wrote {tmp_path / "pf-ablations.csv"}, '
                                    f'{tmp_path / "pf-ablations.png"}')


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
    out = capsys.readouterr().out
    assert 'local search from the truth' in out
    assert out.splitlines()[-1] == 'wrote ' + ', '.join(
        str(tmp_path / f) for f in ('pf-tradeoff.csv', 'pf-tradeoff_summary.csv',
                                    'pf-tradeoff.png'))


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
    H = visited_subgraph(G, [0, 1, 2, 1, 0])
    assert set(H.nodes) == {0, 1, 2} and H.number_of_edges() == 2
    assert nx.is_isomorphic(H, nx.path_graph(3))


def test_seeds_are_distinct_stable_and_do_not_overlap_between_master_seeds():
    a = _pf_common.seeds(0, 5)
    assert len(set(a)) == 5 and a == _pf_common.seeds(0, 5)
    assert _pf_common.seeds(0, 3) == a[:3]          # more traversals extend the same run
    # --seed 1 is another run: none of its traversals is one of --seed 0's
    assert not set(a) & set(_pf_common.seeds(1, 5))


def _row(iso, visited_all, n_vertices, accuracy, oracle_accuracy, oracle_iso, oracle_perfect,
         hausdorff, found=True):
    return dict(isomorphic=iso, visited_all=visited_all, n_vertices=n_vertices,
                partition_accuracy=accuracy, oracle_accuracy=oracle_accuracy,
                oracle_isomorphic=oracle_iso, oracle_perfect=oracle_perfect,
                hausdorff=hausdorff, found_ge_true=found, seconds=1.0, places=11)


def test_summary_counts_and_means_of_hand_made_rows():
    rows = [_row(True, True, 11, 1.0, 1.0, True, True, 0.0),
            _row(True, False, 9, 0.9, 0.5, True, False, float('nan')),
            _row(False, True, 12, 0.2, 0.6, False, False, 0.4, found=False)]
    s = _pf_common.summarise(rows)
    assert s['traversals'] == 3 and s['isomorphic'] == 2
    assert s['iso_rate'] == pytest.approx(2 / 3)
    assert s['visited_all'] == 2
    assert s['iso_among_visited_all'] == 1          # only the first is both
    assert s['as_many_vertices_as_places'] == 1     # exactly 11, not 12
    assert s['mean_vertices'] == pytest.approx(32 / 3)
    assert s['partition_accuracy'] == pytest.approx(0.7)   # the mean, not the median 0.9
    assert s['oracle_accuracy'] == pytest.approx(0.7)
    assert s['oracle_isomorphic'] == 2 and s['oracle_perfect'] == 1
    assert s['mean_hausdorff'] == pytest.approx(0.2)       # of the two computed
    assert s['hausdorff_unavailable'] == 1
    assert s['found_ge_true'] == 2


def _fake_filter(monkeypatch, length, relabel):
    """Replace the particle filter by one that returns ``relabel`` of the true walk."""
    from types import SimpleNamespace

    from topomap_ros.core import particle_filter
    seen = []

    def induce_pf(X, n, *, seed, **kwargs):
        seen.append(seed)
        walk, _ = _pf_common.traversal('discrete', length, seed)
        a = [relabel(p) for p in walk]
        return SimpleNamespace(graph=_pf_common.map_of_assignment(a), assignment=a,
                               consistency=0.0, log_score=float('inf'))
    monkeypatch.setattr(particle_filter, 'induce_pf', induce_pf)
    return seen


def test_traversal_row_of_a_perfect_filter_is_judged_against_the_visited_part(monkeypatch):
    G = wh.wean_graph()
    length = 60
    params = dict(particles=2, mode='replay', too_many_walks='nan')
    seen = _fake_filter(monkeypatch, length, lambda p: 100 + (p * 7) % 11)  # renamed places
    cases = {}
    for s in range(100):
        H = visited_subgraph(G, _pf_common.traversal('discrete', length, s)[0])
        cases.setdefault((H.number_of_nodes() == 11, H.number_of_edges() == 13), (s, H))
        if len(cases) == 3:
            break
    # some place unvisited; every place but not every corridor; everything
    assert set(cases) == {(False, False), (True, False), (True, True)}
    for (places_all, corridors_all), (s, H) in cases.items():
        row = _pf_common.run_traversal('discrete', s, length, 5, params)
        assert seen[-1] == s == row['seed']             # the filter runs with the row's seed
        assert row['visited_places'] == H.number_of_nodes()
        assert row['visited_edges'] == H.number_of_edges()
        assert row['visited_all'] is (places_all and corridors_all)
        # the true map under other vertex names: isomorphic to what was visited,
        # every step right under the best vertex-place matching
        assert row['isomorphic'] is True
        assert row['n_vertices'] == H.number_of_nodes()
        assert row['partition_accuracy'] == 1.0
        assert row['found_ge_true'] is True


def test_partition_accuracy_of_a_filter_that_merges_everything(monkeypatch):
    length = 40
    _fake_filter(monkeypatch, length, lambda p: 0)       # one vertex for every place
    walk, _ = _pf_common.traversal('discrete', length, 3)
    row = _pf_common.run_traversal('discrete', 3, length, 5,
                                   dict(particles=2, mode='replay', too_many_walks='nan'))
    # one vertex matches one place: the most visited one is right, the rest wrong
    most = max(walk.count(p) for p in set(walk))
    assert row['partition_accuracy'] == pytest.approx(most / length)
    assert row['n_vertices'] == 1 and row['isomorphic'] is False


def test_split_time_moves_the_later_visits_to_a_new_vertex():
    G = wh.wean_graph()
    walk = [0, 1, 2, 1, 0, 1, 2]
    splits = {what: a for typ, what, a in pf_tradeoff.candidates(walk, G) if typ == 'split-time'}
    new = max(walk) + 1
    # place 1 is visited at steps 1, 3, 5: the later half of its visits (3, 5) moves
    assert splits['1'] == [0, 1, 2, new, 0, new, 2]
    assert splits['0'] == [0, 1, 2, 1, new, 1, 2]


def test_gram_length_may_equal_the_traversal_length():
    _pf_common.check_gram_length(5, 5)                  # one n-gram: enough
    with pytest.raises(InputError, match='shorter than the gram length'):
        _pf_common.check_gram_length(4, 5)


def test_tradeoff_beats_columns_agree_with_the_scores_ties_included():
    seed = _pf_common.seeds(0, 1)[0]
    res = pf_tradeoff.score_traversal('discrete', seed, 60, 5, None, None, 0.2)
    truth, *cands = res['rows']
    assert truth['candidate'] == 'truth' and cands
    # discrete labels: many wrong maps are exactly as far (Hausdorff) as the truth
    assert any(r['hausdorff'] == truth['hausdorff'] for r in cands)
    for r in cands:
        assert r['beats_hausdorff'] == (r['hausdorff'] <= truth['hausdorff'])
        assert r['beats_default'] == (r['score_default'] >= truth['score_default'])
        assert r['beats_paper'] == (r['score_paper'] >= truth['score_paper'])


def test_a_failing_picture_keeps_the_rows_of_the_finished_work(tmp_path, monkeypatch):
    def full_disk(*args, **kwargs):
        raise InputError('fig7.png: cannot write (No space left on device)')
    monkeypatch.setattr(_pf_common, 'plot_histograms', full_disk)
    with pytest.raises(InputError, match='fig7.png'):
        fig7.run(_args(fig7, tmp_path, '--traversals', '2', '--length', '12'))
    assert len(_rows(tmp_path / 'fig7.csv')) == 2


def test_tradeoff_scores_add_up_from_their_terms():
    # colour: the default objective carries the unseen-gram term, the paper's does not
    seed = _pf_common.seeds(0, 1)[0]
    rows = pf_tradeoff.score_traversal('rgb_hist_5x5x5', seed, 60, 5, None, None, 0.2)['rows']
    assert any(r['grams'] < 0 for r in rows)
    for r in rows:
        assert r['score_default'] == pytest.approx(r['label'] + r['prior'] + r['walk']
                                                   + r['grams'], rel=1e-9)
        assert r['score_paper'] == pytest.approx(
            r['label'] + r['prior'] - (r['hausdorff'] / 0.2) ** 2, rel=1e-9)


@pytest.mark.parametrize('module, blocked', [(fig7, 'fig7.png'),
                                             (pf_tradeoff, 'pf-tradeoff_summary.csv')])
def test_an_output_that_cannot_be_replaced_fails_before_any_work(module, blocked, tmp_path,
                                                                 monkeypatch):
    (tmp_path / blocked).mkdir()
    ran = []
    monkeypatch.setattr(_runner, 'run_parallel', lambda *a, **k: ran.append(1) or [])
    with pytest.raises(InputError, match=f'{blocked}: is a directory'):
        module.run(_args(module, tmp_path, '--traversals', '1', '--length', '12'))
    assert not ran and sorted(p.name for p in tmp_path.iterdir()) == [blocked]


#: What each Wean Hall variant ran before the kind-neutral ones came: kind, n, and the
#: paper's objective (walk weight 0, the Hausdorff term in the weights) or the default.
WEAN_VARIANTS = {'sonar-n1': ('sonar_radius', 1, True), 'sonar-n3': ('sonar_radius', 3, True),
                 'colour-n1': ('rgb_hist_5x5x5', 1, True),
                 'colour-n3': ('rgb_hist_5x5x5', 3, True),
                 'paper-colour-n5': ('rgb_hist_5x5x5', 5, True),
                 'fused': ('sonar_radius+rgb_hist_5x5x5', 5, False),
                 'discrete': ('discrete', 5, False)}


def test_a_wean_hall_variant_runs_what_it_always_ran(tmp_path):
    args = _args(pf_ablations, tmp_path, '--traversals', '2', '--length', '20', '--seed', '3')
    assert pf_ablations.run(args) == 0                   # the default: every Wean Hall one
    rows = _rows(tmp_path / 'pf-ablations.csv')
    assert [r['variant'] for r in rows[::2]] == list(WEAN_VARIANTS)
    for r in rows:
        kind, n, paper = WEAN_VARIANTS[r['variant']]
        params = _pf_common.pf_params(args)
        if paper:
            params.update(walk_weight=0.0, sigma_c=0.2)
        want = _pf_common.run_traversal(kind, int(r['seed']), 20, n, params, r['variant'])
        want['objective'] = 'paper' if paper else 'default'
        assert {k: v for k, v in r.items() if k != 'seconds'} == \
            {k: str(v) for k, v in want.items() if k != 'seconds'}


@pytest.mark.parametrize('record', ['pf-ablations.csv', 'n-ablations/pf-ablations.csv',
                                    'chroma/pf-ablations.csv'])
def test_the_committed_ablation_records_name_variants_that_still_mean_them(record):
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / 'results' / record
    rows = _rows(path)
    assert rows
    for r in rows:
        assert pf_ablations.VARIANTS[r['variant']] == (r['kind'], int(r['n']), r['objective'])


def test_the_chroma_variants_run_the_chromaticity_kinds_with_the_default_objective(tmp_path):
    args = _args(pf_ablations, tmp_path, '--traversals', '2', '--length', '20', '--seed', '3',
                 '--variants', 'chroma', 'fused-chroma')
    assert pf_ablations.run(args) == 0
    rows = _rows(tmp_path / 'pf-ablations.csv')
    kinds = {'chroma': 'rgb_chroma_5x5x5', 'fused-chroma': 'sonar_radius+rgb_chroma_5x5x5'}
    assert [r['variant'] for r in rows] == ['chroma'] * 2 + ['fused-chroma'] * 2
    for r in rows:
        assert (r['kind'], r['n'], r['objective']) == (kinds[r['variant']], '5', 'default')
        want = _pf_common.run_traversal(r['kind'], int(r['seed']), 20, 5,
                                        _pf_common.pf_params(args), r['variant'])
        assert r['log_score'] == str(want['log_score'])
    # opt-in on Wean Hall; on a file of their kind they are its default
    assert not set(pf_ablations.OPT_IN) & set(
        pf_ablations._variants(argparse.Namespace(variants=None), None))


@pytest.mark.parametrize('kind, labels, want', [
    ('rgb_chroma_5x5x5', None, ['chroma', 'n1', 'n3', 'paper-n5']),
    # a fused file runs fused too; the colour names are n1, n3, paper-n5 there, once each
    ('sonar_radius+rgb_hist_5x5x5', None, ['fused', 'n1', 'n3', 'paper-n5']),
    ('rgb_hist_5x5x5', {0: 'A'}, ['discrete', 'n1', 'n3', 'paper-n5']),
])
def test_the_default_variants_of_a_file_are_its_kinds_ablations(kind, labels, want):
    from types import SimpleNamespace
    source = SimpleNamespace(name='f.json', kind=kind, labels=labels)
    got = pf_ablations._variants(argparse.Namespace(variants=None), source)
    assert list(got) == want
    assert got == {v: 'discrete' if v == 'discrete' else kind for v in want}


def test_whiten_labels_flag_reaches_the_filter(tmp_path, monkeypatch):
    # --whiten-labels R is passed on as whiten_labels=R; without it the key is absent
    # (the kind's default), and 0 is passed on as off
    assert 'whiten_labels' not in _pf_common.pf_params(_args(fig10, tmp_path))
    assert _pf_common.pf_params(_args(fig10, tmp_path, '--whiten-labels', '0')) \
        ['whiten_labels'] == 0
    args = _args(fig10, tmp_path, '--whiten-labels', '2')
    assert _pf_common.pf_params(args)['whiten_labels'] == 2
    seen = []
    import topomap_ros.core.particle_filter as pf_pkg
    real = pf_pkg.induce_pf

    def spy(*a, **kw):
        seen.append(kw.get('whiten_labels'))
        return real(*a, **kw)
    monkeypatch.setattr(pf_pkg, 'induce_pf', spy)
    _pf_common.run_traversal('rgb_hist_5x5x5', 3, 20, 5, _pf_common.pf_params(args))
    assert seen == [2]
    for bad in ('-1', '11', 'x'):
        with pytest.raises(SystemExit):
            _args(fig10, tmp_path, '--whiten-labels', bad)
