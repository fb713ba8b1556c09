"""Test of the Fig. 9 experiment (colour distance matrices)."""

import argparse
import csv

import numpy as np
import pytest

from topomap_ros.core.errors import InputError
from topomap_ros.experiments import fig9


def _args(tmp_path, *extra):
    parser = argparse.ArgumentParser()
    fig9.add_arguments(parser)
    return parser.parse_args(['--out-dir', str(tmp_path), '--jobs', '1',
                              '--backend', 'sequential', '--no-progress', *extra])


def test_fig9_writes_matrices_and_summary(tmp_path, capsys):
    assert fig9.run(_args(tmp_path)) == 0
    for name in ('fig9.csv', 'fig9_summary.csv', 'fig9.png'):
        assert (tmp_path / name).stat().st_size > 0
    with (tmp_path / 'fig9.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 45 * 45
    assert list(rows[0]) == ['i', 'j', 'place_i', 'place_j', 'rec_i', 'rec_j',
                             'dist_3x256', 'dist_5x5x5']
    D3 = np.array([float(r['dist_5x5x5']) for r in rows]).reshape(45, 45)
    D1 = np.array([float(r['dist_3x256']) for r in rows]).reshape(45, 45)
    for D in (D1, D3):
        assert np.allclose(D, D.T) and np.all(np.diag(D) == 0)
        assert D.min() >= 0 and D.max() <= 1
    places = [int(r['place_i']) for r in rows[::45]]
    assert places == sorted(places) and len(set(places)) == 11
    with (tmp_path / 'fig9_summary.csv').open() as fh:
        summary = {(r['kind'], r['compensation']): r for r in csv.DictReader(fh)}
    acc = {key: float(r['nn_accuracy']) for key, r in summary.items()}
    ratio = {key: float(r['ratio']) for key, r in summary.items()}
    for comp in ('True', 'False'):
        # the 3-D histogram discriminates better than per-channel histograms
        assert acc[('rgb_hist_5x5x5', comp)] > acc[('rgb_channels_3x256', comp)]
        assert ratio[('rgb_hist_5x5x5', comp)] > ratio[('rgb_channels_3x256', comp)]
    # compensation helps, and look-alike places remain
    assert acc[('rgb_hist_5x5x5', 'True')] > acc[('rgb_hist_5x5x5', 'False')]
    assert acc[('rgb_hist_5x5x5', 'True')] < 1.0
    assert 'NN acc' in capsys.readouterr().out


def test_fig9_without_compensation_and_bad_bins(tmp_path):
    assert fig9.run(_args(tmp_path, '--no-compensation', '--bins', '4',
                          '--channel-bins', '32')) == 0
    with (tmp_path / 'fig9.csv').open() as fh:
        header = next(csv.reader(fh))
    assert header[-2:] == ['dist_3x32', 'dist_4x4x4']
    with pytest.raises(InputError):
        fig9.run(_args(tmp_path, '--bins', '0'))


def test_separation_statistics():
    D = np.array([[0, 1, 4], [1, 0, 5], [4, 5, 0]], float)
    s = fig9.separation(D, np.array([0, 0, 1]))
    assert s['mean_within'] == 1.0 and s['mean_between'] == pytest.approx(4.5)
    assert s['nn_accuracy'] == pytest.approx(2 / 3)


def test_fig9_summary_agrees_with_the_matrices_in_the_csv(tmp_path):
    assert fig9.run(_args(tmp_path)) == 0
    with (tmp_path / 'fig9.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    places = np.array([int(r['place_i']) for r in rows[::45]])
    with (tmp_path / 'fig9_summary.csv').open() as fh:
        summary = {(r['kind'], r['compensation']): r for r in csv.DictReader(fh)}
    for col, kind in (('dist_3x256', 'rgb_channels_3x256'), ('dist_5x5x5', 'rgb_hist_5x5x5')):
        D = np.array([float(r[col]) for r in rows]).reshape(45, 45)
        # each column holds its own kind's matrix, of the (default) compensated images
        for key, value in fig9.separation(D, places).items():
            assert float(summary[(kind, 'True')][key]) == pytest.approx(value), (kind, key)
