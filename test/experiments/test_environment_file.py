"""The particle-filter experiments on an environment file (``--environment``).

A small ring of places with a few sonar recordings each runs end to end through the
CLI; bad files are one line and exit 2 before any work; the embedded Wean Hall
database, read through the same code, samples as it always did.
"""

import csv
import json

import numpy as np
import pytest

from _cli_run import assert_one_line_error, run

from topomap_ros.core import wean_hall
from topomap_ros.core.errors import InputError
from topomap_ros.core.recorded import read_environment
from topomap_ros.experiments import _runner

RING = 6


def _ring(**change):
    """A ring of 6 places, labels A/B/C, 3 sonar radii per place (far apart per place)."""
    doc = {'nodes': [{'id': i, 'label': 'ABC'[i % 3]} for i in range(RING)],
           'edges': [{'source': i, 'target': (i + 1) % RING} for i in range(RING)],
           'kind': 'sonar_radius',
           'recordings': {str(i): [[1.0 + 0.5 * i + d] for d in (-0.01, 0.0, 0.01)]
                          for i in range(RING)}}
    doc.update(change)
    return doc


def _write(tmp_path, doc, name='env.json'):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _cli(capsys, tmp_path, name, env, *options):
    return run(['experiment', name, '--environment', env, '--out-dir', tmp_path / 'out',
                '--jobs', '1', '--backend', 'sequential', '--no-progress', *options], capsys)


@pytest.fixture
def no_work(monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError('the experiment started working before checking its input')
    monkeypatch.setattr(_runner, 'run_parallel', boom)


# ------------------------------------------------------------------ end to end

def test_fig7_runs_on_an_environment_file(capsys, tmp_path):
    env = _write(tmp_path, _ring())
    code, out, err = _cli(capsys, tmp_path, 'fig7', env, '--traversals', '2', '--length', '30')
    assert code == 0, err
    rows = _rows(tmp_path / 'out' / 'fig7.csv')
    assert len(rows) == 2
    for r in rows:
        assert r['environment'] == 'env.json' and r['places'] == str(RING)
        assert r['kind'] == 'sonar_radius'
        assert 0 <= int(r['start']) < RING and int(r['visited_places']) <= RING
        # places 0.5 m apart, recordings within 1 cm: the oracle decodes every step
        assert r['oracle_perfect'] == 'True'
    assert 'fig7 (env.json, sonar_radius): isomorphic' in out
    assert f'{RING} vertices' in out and '11 vertices' not in out


def test_the_fig7_histogram_of_a_sonar_file_is_in_metres(capsys, tmp_path, monkeypatch):
    from topomap_ros.experiments import _pf_common
    units = []
    monkeypatch.setattr(_pf_common, 'plot_histograms',
                        lambda rows, path, title, unit='': units.append((title, unit)))
    code, _, err = _cli(capsys, tmp_path, 'fig7', _write(tmp_path, _ring()),
                        '--traversals', '1', '--length', '20')
    assert code == 0, err
    assert units == [('fig7 protocol, sonar_radius (env.json)', ' [m]')]


def test_ablations_on_a_kind_no_variant_has_say_only_discrete_runs(capsys, tmp_path):
    doc = _ring(kind='vector', recordings={str(i): [[float(i), 0.0]] for i in range(RING)})
    code, out, err = _cli(capsys, tmp_path, 'pf-ablations', _write(tmp_path, doc),
                          '--traversals', '1', '--length', '20')
    assert code == 0, err
    assert {r['variant'] for r in _rows(tmp_path / 'out' / 'pf-ablations.csv')} == \
        {'discrete'}
    assert 'no variant is of vector_2, the kind of env.json; only the discrete labels run' \
        in err


def test_ablations_and_tradeoff_run_what_the_environment_has(capsys, tmp_path):
    env = _write(tmp_path, _ring())
    code, out, err = _cli(capsys, tmp_path, 'pf-ablations', env, '--traversals', '1',
                          '--length', '20')
    assert code == 0, err
    rows = _rows(tmp_path / 'out' / 'pf-ablations.csv')
    # its kind (sonar) and its node labels as the discrete labels; no colour variant
    assert sorted({r['variant'] for r in rows}) == ['discrete', 'sonar-n1', 'sonar-n3']
    assert {r['environment'] for r in rows} == {'env.json'}
    assert 'discrete (env.json): isomorphic' in out
    code, out, err = _cli(capsys, tmp_path, 'pf-tradeoff', env, '--traversals', '1',
                          '--length', '20')
    assert code == 0, err
    rows = _rows(tmp_path / 'out' / 'pf-tradeoff.csv')
    assert {r['kind'] for r in rows} == {'sonar_radius', 'discrete'}
    assert {r['environment'] for r in rows} == {'env.json'}
    assert 'node-label 5-grams' in out


def test_string_place_ids_and_plain_vectors(capsys, tmp_path):
    ids = ['hall', 'lab', 'office', 'stairs']
    doc = {'nodes': [{'id': v, 'label': [0.0]} for v in ids],        # no discrete labels
           'edges': [{'source': a, 'target': b} for a, b in zip(ids, ids[1:])],
           'kind': 'vector',
           'recordings': {v: [[10.0 * i, -3.0 * i], [10.0 * i + 0.2, -3.0 * i]]
                          for i, v in enumerate(ids)}}
    env = _write(tmp_path, doc)
    code, out, err = _cli(capsys, tmp_path, 'pf-tradeoff', env, '--traversals', '1',
                          '--length', '15')
    assert code == 0, err
    assert {r['kind'] for r in _rows(tmp_path / 'out' / 'pf-tradeoff.csv')} == {'vector_2'}
    assert 'grams' not in out.splitlines()[-1]       # no labels: no gram share
    code, _, err = _cli(capsys, tmp_path, 'pf-tradeoff', env, '--kinds', 'discrete')
    assert_one_line_error(code, err, 'env.json', 'discrete labels')


# ------------------------------------------------------------------ bad files

def _without(i):
    doc = _ring()
    del doc['recordings'][str(i)]
    return doc


@pytest.mark.parametrize('doc, needle', [
    (_ring(recordings={**_ring()['recordings'], '9': [[1.0]]}),
     "recordings of places not in the graph: '9'"),
    (_without(4), 'places without recordings: 4'),
    (_ring(recordings={**_ring()['recordings'], '2': [[1.0, 2.0]]}),
     "place '2': recordings are read as sonar_radius"),
    (_ring(recordings={**_ring()['recordings'], '2': [[1.0], [1.0, 2.0]]}),
     "place '2': recording 1 has 2 values, recording 0 has 1"),
    (_ring(recordings={**_ring()['recordings'], '2': [[-1.0]]}),
     'a free-disc radius must be in (0, 100] m'),
    (_ring(recordings={**_ring()['recordings'], '2': [['x']]}), "contains a non-number 'x'"),
    (_ring(kind='rgb_hist_5x5x5'), 'recordings are read as rgb_hist_5x5x5'),
    (_ring(kind='sonar'), '"kind": unknown fingerprint kind'),
    ({k: v for k, v in _ring().items() if k != 'kind'}, 'expected "kind"'),
    ({k: v for k, v in _ring().items() if k != 'recordings'}, 'expected "recordings"'),
    (_ring(edges=[{'source': 0, 'target': 1}, {'source': 2, 'target': 3},
                  {'source': 3, 'target': 4}, {'source': 4, 'target': 5}]),
     'the graph has 2 components'),
    (_ring(edges=_ring()['edges'] + [{'source': 3, 'target': 3}]),
     'place 3 has an edge to itself'),
    (_ring(nodes=[{'id': 0, 'label': 'A'}], edges=[], recordings={'0': [[1.0]]}),
     'the graph has 1 place(s)'),
    (_ring(nodes=_ring()['nodes'] + [{'id': '1', 'label': 'A'}]), 'have the same text'),
    ({'kind': 'sonar_radius', 'recordings': {}}, 'not node-link data'),
])
def test_a_bad_environment_file_is_one_line_and_exit_2(capsys, tmp_path, no_work, doc, needle):
    env = _write(tmp_path, doc)
    for name in ('fig7', 'pf-ablations'):
        code, _, err = _cli(capsys, tmp_path, name, env)
        assert_one_line_error(code, err, str(env) if 'node-link' in needle else 'env.json',
                              needle)
    assert not (tmp_path / 'out').exists()


def test_missing_environment_file(capsys, tmp_path, no_work):
    code, _, err = _cli(capsys, tmp_path, 'fig10', tmp_path / 'none.json')
    assert_one_line_error(code, err, 'none.json')


@pytest.mark.parametrize('name, options, needle', [
    ('pf-ablations', ['--variants', 'fused'],
     'has sonar_radius recordings; variant fused needs sonar_radius+rgb_hist_5x5x5'),
    ('pf-tradeoff', ['--kinds', 'rgb_hist_5x5x5'],
     'has sonar_radius recordings; --kinds needs rgb_hist_5x5x5'),
])
def test_a_kind_the_file_does_not_record_is_refused(capsys, tmp_path, no_work, name, options,
                                                    needle):
    code, _, err = _cli(capsys, tmp_path, name, _write(tmp_path, _ring()), *options)
    assert_one_line_error(code, err, needle)


def test_gram_length_is_checked_against_the_file_graph(capsys, tmp_path, no_work):
    code, _, err = _cli(capsys, tmp_path, 'fig7', _write(tmp_path, _ring()), '--n', '41')
    assert_one_line_error(code, err, 'the env.json graph has', 'walks of 41 vertices')


# ------------------------------------------------------------------ one code path

def test_wean_hall_samples_as_before():
    """The Wean Hall environment draws the recordings the old per-part sampler drew."""
    kind = 'sonar_radius+rgb_hist_5x5x5'
    walk = [0, 1, 2, 8, 2, 3, 6, 9, 10, 9, 7, 4]
    got = wean_hall.sample_fingerprints(walk, kind, seed=3)
    # the sampler before the environments: per part, one uniform draw per visit
    rng = np.random.default_rng(3)
    places = np.array(walk)
    parts = (wean_hall.database('sonar_radius'), wean_hall.database('rgb_hist_5x5x5'))
    want = []
    for db in parts:
        counts = np.array([len(db[p]) for p in wean_hall.PLACES])
        picks = np.floor(rng.random(len(places)) * counts[places]).astype(np.int64)
        want.append(np.stack([db[p][i] for p, i in zip(walk, picks)]))
    np.testing.assert_array_equal(got, np.concatenate(want, axis=1))
    env = wean_hall.environment(kind)
    assert env.name == 'Wean Hall' and env.kind == kind and len(env.parts) == 2
    assert env.labels[0] == env.labels[8] != env.labels[10]


def test_read_environment_returns_the_file_as_given(tmp_path):
    env = read_environment(_write(tmp_path, _ring(), 'ring.json'))
    assert env.name == 'ring.json' and env.kind == 'sonar_radius' and env.space.dim == 1
    assert sorted(env.graph.nodes) == list(range(RING)) and env.graph.number_of_edges() == RING
    db = env.database()
    assert list(db) == list(range(RING)) and db[2].shape == (3, 1)
    assert db[2][1, 0] == pytest.approx(2.0)
    assert env.labels == {i: 'ABC'[i % 3] for i in range(RING)}
    X = env.sample([0, 1, 2, 1], seed=0)
    assert X.shape == (4, 1) and X[1, 0] in db[1][:, 0] and X[3, 0] in db[1][:, 0]
    with pytest.raises(InputError, match='walk visits places not in ring.json'):
        env.sample([0, 7])


def test_tradeoff_kinds_can_name_the_file_kind(capsys, tmp_path):
    """--kinds accepts the file's own kind, also one Wean Hall has not (rgb_hist_2x2x2)."""
    hist = [[0.5, 0.5, 0, 0, 0, 0, 0, 0], [0, 0, 0.5, 0.5, 0, 0, 0, 0],
            [0, 0, 0, 0, 1.0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0.25, 0.75]]
    doc = _ring(nodes=[{'id': i, 'label': 'AB'[i % 2]} for i in range(4)],
                edges=[{'source': i, 'target': (i + 1) % 4} for i in range(4)],
                kind='rgb_hist_2x2x2', recordings={str(i): [h] for i, h in enumerate(hist)})
    code, _, err = _cli(capsys, tmp_path, 'pf-tradeoff', _write(tmp_path, doc),
                        '--kinds', 'rgb_hist_2x2x2', '--traversals', '1', '--length', '12')
    assert code == 0, err
    assert {r['kind'] for r in _rows(tmp_path / 'out' / 'pf-tradeoff.csv')} == {'rgb_hist_2x2x2'}


def test_tradeoff_kinds_on_wean_hall_are_its_kinds(capsys, tmp_path, no_work):
    code, _, err = run(['experiment', 'pf-tradeoff', '--kinds', 'vector_2', '--out-dir',
                        tmp_path / 'out', '--no-progress'], capsys)
    assert_one_line_error(code, err, "unknown kind 'vector_2'", 'sonar_radius')
