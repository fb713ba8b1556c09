"""Tests of the embedded Wean Hall database (topomap_ros.core.wean_hall)."""

import json
import sys
from pathlib import Path

import cv2
import networkx as nx
import numpy as np
import pytest

from topomap_ros.core import wean_hall as wh
from topomap_ros.core.errors import InputError
from topomap_ros.core.fingerprints import FingerprintSpace

ROOT = Path(__file__).resolve().parents[2]


def test_table2_reproduced_exactly_from_shipped_data():
    rec = wh.sonar_recordings()
    assert sorted(rec) == list(range(11))
    assert sum(len(v) for v in rec.values()) == 105
    for place, (count, mean, var) in wh.TABLE2.items():
        x = rec[place]
        assert x.dtype == np.float64 and x.shape == (count,)
        assert abs(x.mean() - mean) < 1e-12
        assert abs(x.var(ddof=1) - var) < 1e-12      # sample variance, documented


def test_sonar_file_is_the_generator_output():
    sys.path.insert(0, str(ROOT / 'tools'))
    try:
        import generate_wean_data as gen
    finally:
        sys.path.pop(0)
    doc = json.loads((ROOT / 'topomap_ros/core/data/sonar.json').read_text())
    assert doc['recordings'] == {str(k): v for k, v in gen.generate_sonar(doc['seed']).items()}


def test_sonar_recordings_are_copies():
    a = wh.sonar_recordings()
    a[0][:] = -1.0
    assert np.all(wh.sonar_recordings()[0] > 0)


def test_sonar_lookalikes_overlap_but_spread_is_small():
    rec = wh.sonar_recordings()
    # places 2 and 3 overlap (Table 2), place 2 and place 0 do not
    assert rec[2].min() < rec[3].max() and rec[3].min() < rec[2].max()
    assert rec[0].max() < rec[2].min()
    assert all(np.all(v > 0.5) and np.all(v < 3.0) for v in rec.values())


def test_wean_graph_reconstruction():
    G = wh.wean_graph()
    assert sorted(G.nodes) == list(range(11))
    assert G.number_of_edges() == 13 == len(wh.EDGES)
    assert nx.is_connected(G)
    assert all(G.nodes[p]['label'] == str(p) for p in G)
    assert all(len(G.nodes[p]['pos']) == 2 for p in G)
    assert dict(G.degree) == {0: 1, 1: 3, 2: 4, 3: 3, 4: 3, 5: 2, 6: 3, 7: 2, 8: 1,
                              9: 3, 10: 1}


def test_sample_fingerprints_sonar_draws_from_database():
    walk = [0, 1, 2, 4, 7, 9, 10, 9, 6, 3, 5, 1, 0] * 10
    f = wh.sample_fingerprints(walk, 'sonar_radius', seed=3)
    assert f.shape == (len(walk), 1) and f.dtype == np.float64
    rec = wh.sonar_recordings()
    for p, v in zip(walk, f[:, 0]):
        assert v in rec[p]
    again = wh.sample_fingerprints(walk, 'sonar_radius', seed=3)
    assert np.array_equal(f, again)
    other = wh.sample_fingerprints(walk, 'sonar_radius', seed=4)
    assert not np.array_equal(f, other)
    # numpy int arrays work, a Generator works
    g = wh.sample_fingerprints(np.array(walk), 'sonar_radius',
                               seed=np.random.default_rng(3))
    assert g.shape == f.shape


def test_sample_fingerprints_uses_all_recordings():
    f = wh.sample_fingerprints([5] * 400, 'sonar_radius', seed=0)
    assert len(np.unique(f)) == 7


@pytest.mark.parametrize('walk, words', [
    ([], 'walk is empty'),
    ([0, 11], r'walk visits unknown places \[11\]; Wean Hall places are 0\.\.10'),
    ([-1], r'walk visits unknown places \[-1\]'),
    (['a'], 'walk must be a 1-D sequence of integer place ids'),
    ([[0, 1]], 'walk must be a 1-D sequence of integer place ids'),
    ([0.5], 'walk must be a 1-D sequence of integer place ids'),
])
def test_sample_fingerprints_bad_walk(walk, words):
    with pytest.raises(InputError, match=words):
        wh.sample_fingerprints(walk, 'sonar_radius', seed=0)


def test_sample_fingerprints_bad_kind():
    with pytest.raises(InputError, match="unknown fingerprint kind 'laser'"):
        wh.sample_fingerprints([0, 1], 'laser', seed=0)


def test_database_sonar():
    db = wh.database('sonar_radius')
    assert {p: v.shape for p, v in db.items()} == {p: (c, 1) for p, (c, _, _) in
                                                    wh.TABLE2.items()}
    space = FingerprintSpace('sonar_radius')
    space.validate(np.concatenate(list(db.values())))


# --------------------------------------------------------------------- colour

def _place_means(db, space):
    """Mean distance between the recordings of places i and j (i == j: off-diagonal)."""
    M = np.zeros((11, 11))
    for i in range(11):
        for j in range(11):
            d = space.pairwise(db[i], db[j])
            M[i, j] = d[~np.eye(len(d), dtype=bool)].mean() if i == j else d.mean()
    return M


def _nn_accuracy(db, space):
    X = np.concatenate([db[p] for p in range(11)])
    lab = np.concatenate([[p] * len(db[p]) for p in range(11)])
    D = space.pairwise(X) + np.diag(np.full(len(X), np.inf))
    return float(np.mean(lab[D.argmin(1)] == lab))


def test_panoramas_shipped():
    P = wh.panoramas()
    assert sorted(P) == list(range(11))
    assert sum(len(v) for v in P.values()) == 45
    assert all(4 <= len(v) <= 5 for v in P.values())
    for imgs in P.values():
        for img in imgs:
            assert img.dtype == np.uint8 and img.shape == (64, 512, 3)
    # saturated lights and dark shadows are present (exposure compensation matters)
    allpix = np.concatenate([img.reshape(-1, 3) for v in P.values() for img in v])
    assert np.mean(allpix.min(1) == 255) > 0.005 and np.mean(allpix.max(1) < 40) > 0.02
    P[0][0][:] = 0
    assert wh.panoramas()[0][0].any()      # copies


@pytest.mark.skipif(not cv2.__version__.startswith('5.'),
                    reason='the panoramas were generated with the pinned OpenCV 5; other '
                           'versions resize and blur a few pixels differently')
def test_panoramas_are_the_generator_output():
    sys.path.insert(0, str(ROOT / 'tools'))
    try:
        import generate_wean_data as gen
    finally:
        sys.path.pop(0)
    fresh = gen.generate_panoramas()
    stored = wh.panoramas()
    assert stored.keys() == fresh.keys()
    assert {p: len(v) for p, v in stored.items()} == {p: len(v) for p, v in fresh.items()}
    assert all(np.array_equal(a, b) for p in stored for a, b in zip(stored[p], fresh[p]))


def test_colour_fingerprints_shapes():
    db = wh.colour_fingerprints()
    assert {p: v.shape[1] for p, v in db.items()} == {p: 125 for p in range(11)}
    assert np.allclose(np.concatenate(list(db.values())).sum(1), 1.0)
    assert wh.colour_fingerprints(bins=3)[0].shape == (4, 27)
    ch = wh.channel_fingerprints()
    assert ch[2].shape == (5, 768)
    assert wh.database('rgb_hist_5x5x5')[2].shape == (5, 125)
    assert wh.database('rgb_channels_3x256')[2].shape == (5, 768)
    for f in (wh.colour_fingerprints, wh.channel_fingerprints):
        with pytest.raises(InputError, match='bins must be an integer'):   # was 2 bins
            f(2.7)


def test_lookalike_places():
    c3 = FingerprintSpace('rgb_hist_5x5x5')
    M = _place_means(wh.colour_fingerprints(), c3)
    for a, b in [(0, 8), (5, 7), (3, 9), (1, 4)]:
        for p, twin in [(a, b), (b, a)]:
            others = [q for q in range(11) if q not in (a, b)]
            assert M[p, twin] < M[p, others].min()          # colour confuses them
    # 2 and 6: alike in per-channel histograms only
    assert M[2, 6] > 2 * max(M[2, 2], M[6, 6])
    c1 = FingerprintSpace('rgb_channels_3x256')
    M1 = _place_means(wh.channel_fingerprints(), c1)
    assert np.argsort(M1[2])[1] == 6 and np.argsort(M1[6])[1] == 2
    # within-place spread smaller than the distance to most other places
    for p in range(11):
        assert np.mean(M[p, np.arange(11) != p] > M[p, p]) >= 0.8


def test_compensation_and_3d_bins_help():
    c3 = FingerprintSpace('rgb_hist_5x5x5')
    c1 = FingerprintSpace('rgb_channels_3x256')
    acc3 = _nn_accuracy(wh.colour_fingerprints(5, True), c3)
    acc3_raw = _nn_accuracy(wh.colour_fingerprints(5, False), c3)
    acc1 = _nn_accuracy(wh.channel_fingerprints(256, True), c1)
    assert acc3 > acc1 and acc3 > acc3_raw
    assert acc3 < 1.0                      # look-alikes remain


def test_sample_fingerprints_colour_and_fused():
    walk = [0, 1, 2, 3, 6, 9, 10, 9, 7, 4, 2, 8] * 5
    c = wh.sample_fingerprints(walk, 'rgb_hist_5x5x5', seed=0)
    assert c.shape == (len(walk), 125)
    db = wh.colour_fingerprints()
    for p, row in zip(walk, c):
        assert np.any(np.all(db[p] == row, axis=1))
    f = wh.sample_fingerprints(walk, 'sonar_radius+rgb_hist_5x5x5', seed=0)
    assert f.shape == (len(walk), 126)
    sonar = wh.sonar_recordings()
    for p, row in zip(walk, f):
        assert row[0] in sonar[p] and np.any(np.all(db[p] == row[1:], axis=1))
    FingerprintSpace('sonar_radius+rgb_hist_5x5x5').validate(f)
    fused = wh.database('sonar_radius+rgb_hist_5x5x5')
    assert fused[0].shape == (13 * 4, 126) and fused[2].shape == (11 * 5, 126)
    assert len(np.unique(fused[0], axis=0)) == 52


# --------------------------------------------------------------------- found by mutation testing

def test_database_colour_kinds_are_the_compensated_histograms():
    # "Colour kinds use the exposure-compensated panoramas" (also for the channel kind)
    for kind, ref in (('rgb_hist_5x5x5', wh.colour_fingerprints(5, True)),
                      ('rgb_channels_3x256', wh.channel_fingerprints(256, True))):
        db = wh.database(kind)
        assert all(np.array_equal(db[p], ref[p]) for p in wh.PLACES), kind
    raw = wh.channel_fingerprints(256, False)
    assert not all(np.array_equal(wh.database('rgb_channels_3x256')[p], raw[p])
                   for p in wh.PLACES)


def test_histogram_fingerprints_are_fresh_copies():
    for get in (wh.colour_fingerprints, wh.channel_fingerprints):
        first = get()
        keep = first[0].copy()
        first[0][:] = -1.0
        assert np.array_equal(get()[0], keep)


def test_chroma_kinds_are_the_chromaticity_histograms_of_the_panoramas():
    from topomap_ros.core.fingerprints import chromaticity_histogram
    pans = wh.panoramas()
    ref = wh.chroma_fingerprints(5)
    for p in wh.PLACES:
        assert np.array_equal(ref[p], np.stack([chromaticity_histogram(i) for i in pans[p]]))
    env = wh.environment('rgb_chroma_5x5x5')
    assert env.kind == 'rgb_chroma_5x5x5'
    db = env.database()
    assert all(np.array_equal(db[p], ref[p]) for p in wh.PLACES)
    assert not np.allclose(db[0], wh.colour_fingerprints()[0])
    assert wh.chroma_fingerprints(3)[0].shape == (4, 27)
    walk = [0, 1, 2, 3, 6, 9, 10, 9, 7, 4, 2, 8] * 3
    f = wh.sample_fingerprints(walk, 'sonar_radius+rgb_chroma_5x5x5', seed=0)
    assert f.shape == (len(walk), 126)
    FingerprintSpace('sonar_radius+rgb_chroma_5x5x5').validate(f)
    sonar = wh.sonar_recordings()
    for p, row in zip(walk, f):
        assert row[0] in sonar[p] and np.any(np.all(ref[p] == row[1:], axis=1))
    keep = ref[0].copy()
    ref[0][:] = -1.0
    assert np.array_equal(wh.chroma_fingerprints(5)[0], keep)
