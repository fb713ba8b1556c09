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
    import matplotlib.pyplot as plt
    figs = []
    monkeypatch.setattr(_runner, 'save_png', lambda fig, path, dpi=120: figs.append(fig))
    yield figs
    for fig in figs:                  # as the real save_png does
        plt.close(fig)


def test_a_saved_figure_is_written_and_closed(tmp_path):
    import matplotlib.pyplot as plt
    fig, _ = plt.subplots()
    path = _runner.save_png(fig, tmp_path / 'fig.png')
    assert path.read_bytes().startswith(b'\x89PNG')
    assert fig.number not in plt.get_fignums()    # pyplot no longer holds it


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


def test_histograms_of_distances_equal_but_for_round_off(saved, tmp_path):
    # one recording per place: every map's distance is 1, computed as 1 - 1e-16 or so
    rows = [_row(6, 0.9999999999999999), _row(6, 0.9999999999999998), _row(6, 1.0)]
    _pf_common.plot_histograms(rows, tmp_path / 'fig.png', 'fig7 protocol', '')
    (fig,) = saved
    counts = [p.get_height() for p in fig.axes[1].patches]
    assert sum(counts) == 3


def test_tradeoff_histogram_of_merges_equal_but_for_round_off(saved, tmp_path):
    from topomap_ros.experiments import pf_tradeoff
    # every merge 0.5 worse than the truth, but for round-off
    truth = dict(kind='discrete', seed=1, candidate='truth', hausdorff=0.5)
    merges = [dict(truth, candidate='merge', hausdorff=h)
              for h in (1.0, 0.9999999999999999, 1.0000000000000002)]
    summary = [dict(kind='discrete', candidate='merge', maps=3, beats_hausdorff=1.0,
                    beats_paper=0.0, beats_default=0.0)]
    pf_tradeoff.plot(summary, [truth, *merges], tmp_path / 'fig.png')
    assert len(saved) == 1


def test_tradeoff_png_names_its_environment(saved, tmp_path):
    from topomap_ros.experiments import pf_tradeoff
    rows = [dict(kind='discrete', seed=1, candidate='truth', hausdorff=0.5),
            dict(kind='discrete', seed=1, candidate='merge', hausdorff=0.7)]
    summary = [dict(kind='discrete', candidate='merge', maps=1, beats_hausdorff=0.0,
                    beats_paper=0.0, beats_default=0.0)]
    pf_tradeoff.plot(summary, rows, tmp_path / 'fig.png', 'my_floor.json')
    (fig,) = saved
    assert 'my_floor.json' in fig._suptitle.get_text()
