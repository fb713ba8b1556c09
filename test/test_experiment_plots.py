"""The experiments' PNGs say what their CSV rows hold."""

import math

import pytest

from topomap_ros.experiments import _pf_common, _runner


def _row(n_vertices, hausdorff):
    return dict(n_vertices=n_vertices, hausdorff=hausdorff, isomorphic=False,
                visited_all=True, partition_accuracy=0.5, oracle_accuracy=0.9,
                oracle_isomorphic=True, oracle_perfect=False, found_ge_true=True,
                seconds=0.1, places=11)


@pytest.fixture
def saved(monkeypatch):
    """The figures the plot functions save, instead of PNG files."""
    figs = []
    monkeypatch.setattr(_runner, 'save_png', lambda fig, path, dpi=120: figs.append(fig))
    return figs


def test_histograms_say_how_many_hausdorff_distances_are_missing(saved, tmp_path):
    # n = 13: the truth's walks can be listed, an induced map's not (NaN in the CSV)
    rows = [_row(11, math.nan), _row(12, 0.7), _row(10, math.nan)]
    _pf_common.plot_histograms(rows, tmp_path / 'fig.png', 'Fig. 7, sonar', ' [m]')
    (fig,) = saved
    title = fig.axes[1].get_title()
    assert 'not computed for 2 of 3' in title
    assert fig.axes[1].get_xlabel() == 'Hausdorff distance [m]'


def test_histograms_without_missing_distances_have_the_plain_title(saved, tmp_path):
    rows = [_row(11, 0.8), _row(12, 0.7)]
    _pf_common.plot_histograms(rows, tmp_path / 'fig.png', 'Fig. 7, sonar', ' [m]')
    (fig,) = saved
    assert fig.axes[1].get_title() == '(b) consistency of the induced maps'
    assert 'isomorphic 0/2' in fig.texts[0].get_text()      # the suptitle's counts
