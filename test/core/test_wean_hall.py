"""Tests of the embedded Wean Hall database (topomap_ros.core.wean_hall)."""

import json
import subprocess
import sys
from pathlib import Path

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


@pytest.mark.parametrize('walk', [[], [0, 11], [-1], ['a'], [[0, 1]], [0.5]])
def test_sample_fingerprints_bad_walk(walk):
    with pytest.raises(InputError):
        wh.sample_fingerprints(walk, 'sonar_radius', seed=0)


def test_sample_fingerprints_bad_kind():
    with pytest.raises(InputError):
        wh.sample_fingerprints([0, 1], 'laser', seed=0)


def test_database_sonar():
    db = wh.database('sonar_radius')
    assert {p: v.shape for p, v in db.items()} == {p: (c, 1) for p, (c, _, _) in
                                                    wh.TABLE2.items()}
    space = FingerprintSpace('sonar_radius')
    space.validate(np.concatenate(list(db.values())))
