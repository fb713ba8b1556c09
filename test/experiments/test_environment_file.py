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


def _vectors(**change):
    """The ring with plain 2-D vectors, far apart per place."""
    return _ring(kind='vector', recordings={str(i): [[float(i), 0.0], [i + 0.01, 0.0]]
                                            for i in range(RING)}, **change)


def test_ablations_run_the_n_variants_on_the_kind_of_the_file(capsys, tmp_path, monkeypatch):
    # before: a kind no variant had ran only discrete (with a warning)
    from topomap_ros.experiments import pf_ablations
    bars = []
    monkeypatch.setattr(pf_ablations, 'plot', lambda summaries, path, name: bars.append(
        (list(summaries), name)))
    code, out, err = _cli(capsys, tmp_path, 'pf-ablations', _write(tmp_path, _vectors()),
                          '--traversals', '2', '--length', '20')
    assert code == 0, err
    assert 'warning' not in err
    rows = _rows(tmp_path / 'out' / 'pf-ablations.csv')
    ran = {(r['variant'], r['kind'], r['n'], r['objective']) for r in rows}
    assert ran == {('n1', 'vector_2', '1', 'paper'), ('n3', 'vector_2', '3', 'paper'),
                   ('paper-n5', 'vector_2', '5', 'paper'),
                   ('discrete', 'discrete', '5', 'default')}
    assert len(rows) == 8 and len({r['seed'] for r in rows}) == 2
    # the plot and the summary lines say the kind the neutral names ran
    assert bars == [(['discrete', 'n1 (vector_2)', 'n3 (vector_2)', 'paper-n5 (vector_2)'],
                     'env.json')]
    for name in ('n1', 'n3', 'paper-n5'):
        assert f'{name} (env.json, vector_2): isomorphic' in out
    assert 'discrete (env.json): isomorphic' in out


def test_the_n_variants_on_a_file_are_the_wean_hall_named_ones_of_its_kind(capsys, tmp_path):
    env = _write(tmp_path, _ring())          # sonar: sonar-n1 is n1 there
    runs = {}
    for names in (['n1', 'n3'], ['sonar-n1', 'sonar-n3']):
        code, _, err = _cli(capsys, tmp_path, 'pf-ablations', env, '--variants', *names,
                            '--traversals', '2', '--length', '20')
        assert code == 0, err
        rows = _rows(tmp_path / 'out' / 'pf-ablations.csv')
        assert [r['variant'] for r in rows] == [names[0]] * 2 + [names[1]] * 2
        runs[names[0]] = [{k: v for k, v in r.items() if k not in ('variant', 'seconds')}
                          for r in rows]
    assert runs['n1'] == runs['sonar-n1']
    assert {r['kind'] for r in runs['n1']} == {'sonar_radius'}


@pytest.mark.parametrize('doc, options, needles', [
    # a Wean Hall name of another kind: the neutral name that runs it on the file
    (_vectors(), ['--variants', 'sonar-n1'],
     ['has vector_2 recordings; variant sonar-n1 needs sonar_radius (n1 runs it on '
      'vector_2)']),
    (_vectors(), ['--variants', 'paper-colour-n5'],
     ['variant paper-colour-n5 needs rgb_hist_5x5x5 (paper-n5 runs it on vector_2)']),
    # two names of one run would run (and count) it twice
    (_ring(), ['--variants', 'sonar-n3', 'discrete', 'n3'],
     ['variants sonar-n3 and n3 are the same run on env.json (sonar_radius); name one']),
    (_vectors(nodes=[{'id': i, 'label': [0.0]} for i in range(RING)]),
     ['--variants', 'n1', 'discrete'], ['variant discrete needs discrete labels']),
])
def test_a_variant_the_file_cannot_run_is_refused(capsys, tmp_path, no_work, doc, options,
                                                   needles):
    code, _, err = _cli(capsys, tmp_path, 'pf-ablations', _write(tmp_path, doc), *options)
    assert_one_line_error(code, err, *needles)
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('variant, instead', [('n1', 'sonar-n1 or colour-n1'),
                                              ('n3', 'sonar-n3 or colour-n3'),
                                              ('paper-n5', 'paper-colour-n5')])
def test_the_n_variants_on_wean_hall_name_its_kinds(capsys, tmp_path, no_work, variant,
                                                    instead):
    code, _, err = run(['experiment', 'pf-ablations', '--variants', 'fused', variant,
                        '--out-dir', tmp_path / 'out', '--no-progress'], capsys)
    assert_one_line_error(code, err, f'variant {variant} runs the kind of an --environment '
                                     f'file; Wean Hall has several: use {instead}')
    assert not (tmp_path / 'out').exists()


def test_ablations_help_names_every_variant(capsys, tmp_path):
    code, out, _ = run(['experiment', 'pf-ablations', '--help'], capsys)
    text = ' '.join(out.split())          # argparse wraps the help (also at hyphens)
    text = text.replace('fused- chroma', 'fused-chroma')
    assert code == 0
    assert ('sonar-n1, sonar-n3, colour-n1, colour-n3, paper-colour-n5, fused, chroma, '
            'fused-chroma, discrete, n1, n3, paper-n5') in text
    assert 'Default: every Wean Hall variant but chroma and fused-chroma' in text
    # was: 'and fused and discrete if the file can run them', without the chroma ones
    assert ('with --environment n1, n3, paper-n5, fused, chroma or fused-chroma on a file '
            'of their kind, and discrete if its node labels are strings or integers') in text
    assert "n1, n3, paper-n5: the paper's objective at n = 1, 3, 5 on the --environment " \
        "file's own kind" in text


def test_ablations_and_tradeoff_run_what_the_environment_has(capsys, tmp_path):
    env = _write(tmp_path, _ring())
    code, out, err = _cli(capsys, tmp_path, 'pf-ablations', env, '--traversals', '1',
                          '--length', '20')
    assert code == 0, err
    rows = _rows(tmp_path / 'out' / 'pf-ablations.csv')
    # its kind (sonar) at n = 1, 3, 5 and its node labels as the discrete labels
    assert sorted({(r['variant'], r['kind']) for r in rows}) == [
        ('discrete', 'discrete'), ('n1', 'sonar_radius'), ('n3', 'sonar_radius'),
        ('paper-n5', 'sonar_radius')]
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
    assert 'local search' in out.splitlines()[-2]
    assert 'grams' not in out.splitlines()[-2]       # no labels: no gram share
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
    ({k: v for k, v in _ring().items() if k != 'kind'},
     'no "kind": an environment file is a map JSON with a "kind" and the "recordings"'),
    ({k: v for k, v in _ring().items() if k != 'recordings'}, 'no "recordings": an '),
    ({k: v for k, v in _ring().items() if k not in ('kind', 'recordings')},   # a plain map
     'no "kind" and "recordings": an environment file is'),
    (_ring(kind=None), 'expected "kind"'),
    (_ring(recordings=[]), '"recordings" is a list'),
    (_ring(recordings=None), 'expected "recordings"'),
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


def test_a_graphml_environment_file_is_refused_by_its_name(capsys, tmp_path, no_work):
    # was: "malformed JSON at line 1 column 1", though every map reader takes GraphML
    from topomap_ros.core import mapio
    env = tmp_path / 'env.graphml'
    mapio.write_graphml(env, mapio.read_map_json(_write(tmp_path, _ring()))[0])
    code, _, err = _cli(capsys, tmp_path, 'fig7', env)
    assert_one_line_error(code, err, 'env.graphml: an environment file is map JSON with '
                          '"kind" and "recordings", which GraphML does not hold')


def test_missing_environment_file(capsys, tmp_path, no_work):
    code, _, err = _cli(capsys, tmp_path, 'fig10', tmp_path / 'none.json')
    assert_one_line_error(code, err, 'none.json')


@pytest.mark.parametrize('name, options, needle', [
    ('pf-ablations', ['--variants', 'fused'],
     'has sonar_radius recordings; variant fused needs sonar_radius+rgb_hist_5x5x5'),
    ('pf-tradeoff', ['--kinds', 'rgb_hist_5x5x5'],
     'has sonar_radius recordings, not rgb_hist_5x5x5: use --kinds sonar_radius'),
])
def test_a_kind_the_file_does_not_record_is_refused(capsys, tmp_path, no_work, name, options,
                                                    needle):
    code, _, err = _cli(capsys, tmp_path, name, _write(tmp_path, _ring()), *options)
    assert_one_line_error(code, err, needle)


def test_a_wrong_kinds_says_what_to_pass(capsys, tmp_path, no_work):
    # before: "has vector_2 recordings; --kinds needs vector", as if --kinds needed the
    # value just given
    code, _, err = _cli(capsys, tmp_path, 'pf-tradeoff', _write(tmp_path, _vectors()),
                        '--kinds', 'vector')
    assert code == 2
    assert err == ('topomap: error: --environment env.json has vector_2 recordings, not '
                   'vector: use --kinds vector_2\n')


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


def test_part_recordings_are_a_parts_columns(tmp_path):
    """The sonar radii of a fused file's rows, of Wean Hall's sonar part; None without."""
    hist = [0.0] * 125
    hist[7] = 1.0
    fused = _ring(kind='sonar_radius+rgb_hist_5x5x5',
                  recordings={str(i): [[1.0 + i] + hist, [1.5 + i] + hist]
                              for i in range(RING)})
    env = read_environment(_write(tmp_path, fused, 'fused.json'))
    sonar = env.part_recordings('sonar_radius')
    assert list(sonar) == list(range(RING))
    np.testing.assert_array_equal(sonar[2], [[3.0], [3.5]])
    colour = env.part_recordings('rgb_hist_5x5x5')
    assert colour[0].shape == (2, 125) and colour[0][0, 7] == 1.0
    assert read_environment(_write(tmp_path, _ring())).part_recordings('rgb_hist_5x5x5') \
        is None
    wean = wean_hall.environment('sonar_radius+rgb_hist_5x5x5').part_recordings(
        'sonar_radius')
    sonar = wean_hall.sonar_recordings()
    assert all(np.array_equal(wean[p][:, 0], sonar[p]) for p in wean_hall.PLACES)
    vectors = _ring(kind='vector', recordings={str(i): [[i, 0.0]] for i in range(RING)})
    assert read_environment(_write(tmp_path, vectors, 'v.json')).part_recordings(
        'sonar_radius') is None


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


# ------------------------------------------------------------------ topomap environment

def _strip(rows):
    return [{k: v for k, v in r.items() if k not in ('environment', 'seconds')} for r in rows]


@pytest.mark.parametrize('kind, name, options', [
    ('sonar_radius', 'fig7', ()),
    ('rgb_hist_5x5x5', 'fig10', ()),
    ('sonar_radius+rgb_hist_5x5x5', 'pf-ablations', ('--variants', 'fused', 'discrete')),
])
def test_an_exported_wean_hall_runs_as_the_embedded_one(capsys, tmp_path, kind, name,
                                                        options):
    """The same rows, traversal for traversal: same walks (neighbour order), same draws."""
    path = tmp_path / 'wean.json'
    code, out, err = run(['environment', '--kind', kind, '--out', path], capsys)
    assert code == 0, err
    assert out.startswith(f'{path}: Wean Hall, 11 places, 13 corridors, ')
    common = ['experiment', name, '--traversals', '3', '--length', '30', '--seed', '0',
              '--jobs', '1', '--backend', 'sequential', '--no-progress', *options]
    code, _, err = run([*common, '--out-dir', tmp_path / 'wean'], capsys)
    assert code == 0, err
    code, _, err = run([*common, '--out-dir', tmp_path / 'file', '--environment', path],
                       capsys)
    assert code == 0, err
    embedded = _rows(tmp_path / 'wean' / f'{name}.csv')
    from_file = _rows(tmp_path / 'file' / f'{name}.csv')
    assert len(embedded) == 3 * max(1, len(options) - 1)
    assert {r['environment'] for r in from_file} == {'wean.json'}
    assert _strip(from_file) == _strip(embedded)


def test_environment_replaces_an_existing_file(capsys, tmp_path):
    path = tmp_path / 'wean.json'
    path.write_text('old')
    code, out, err = run(['environment', '--kind', 'rgb_hist_2x2x2', '--out', path], capsys)
    assert code == 0, err
    assert out == f'{path}: Wean Hall, 11 places, 13 corridors, 45 rgb_hist_2x2x2 recordings\n'
    env = read_environment(path)
    assert env.kind == 'rgb_hist_2x2x2' and env.labels == wean_hall.LOOKALIKE_LABELS


@pytest.mark.parametrize('alias, kind', [
    ('sonar', 'sonar_radius'), ('colour', 'rgb_hist_5x5x5'), ('color', 'rgb_hist_5x5x5'),
    ('both', 'sonar_radius+rgb_hist_5x5x5')])
def test_environment_takes_the_kind_aliases_of_bag_synth_and_the_demo(capsys, tmp_path, alias,
                                                                      kind):
    # was: --kind sonar refused, while bag synth, the traversal and the demo take it
    path = tmp_path / 'wean.json'
    code, out, err = run(['environment', '--kind', alias, '--out', path], capsys)
    assert code == 0, err
    assert out.startswith(f'{path}: Wean Hall, 11 places, 13 corridors, ')
    assert read_environment(path).kind == kind


@pytest.mark.parametrize('argv, needles', [
    (['--kind', 'sonr'], ["--kind: unknown fingerprint kind 'sonr'", 'sonar, colour, both']),
    (['--kind', 'vector'], ["--kind: unknown fingerprint kind 'vector'"]),
    (['--kind', 'sonar_radius', '--out', '{tmp}/no/wean.json'], ['folder', 'does not exist']),
    (['--kind', 'sonar_radius', '--out', '{tmp}/'], ['names a folder']),
    (['--out', '{tmp}/wean.json'], ['--kind']),
])
def test_environment_errors_are_one_line(capsys, tmp_path, argv, needles):
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    if '--out' not in argv:
        argv += ['--out', str(tmp_path / 'wean.json')]
    code, out, err = run(['environment', *argv], capsys)
    assert_one_line_error(code, err, *needles)
    assert out == '' and not (tmp_path / 'wean.json').exists()
