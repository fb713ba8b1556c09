"""The demo (and ``demo_client``) on an environment file of one's own instead of Wean Hall.

The argument checks run in-process with the pipeline stubbed out (nothing may start); one
short run per mode starts the real nodes on a five-place file.
"""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest
from _demo_run import run_demo

from topomap_ros import demo
from topomap_ros.core import mapio
from topomap_ros.core.fingerprints import FingerprintSpace
from topomap_ros.core.recorded import RecordedEnvironment, write_environment
from test_demo_out import signal_handlers, stub_pipeline  # noqa: F401  (a fixture)

pytest.importorskip('rclpy')        # the kind checks are the traversal node's own

# Five places, ids 20..24 (Wean Hall has 0..10), six corridors: a ring with a chord.
IDS = [20, 21, 22, 23, 24]
EDGES = [(20, 21), (21, 22), (22, 23), (23, 24), (24, 20), (21, 23)]


def _env(kind: str = 'sonar_radius', ids=IDS) -> RecordedEnvironment:
    G = nx.Graph()
    G.add_nodes_from(ids)
    G.add_edges_from((ids[IDS.index(a)], ids[IDS.index(b)]) for a, b in EDGES)
    rng = np.random.default_rng(0)
    space = FingerprintSpace(kind)
    # a sonar radius of its own per place (the ring shows 0.05..9 m), then colour if any
    rows = {p: np.hstack([0.8 + 0.5 * i + rng.normal(0, 0.01, (6, 1)),
                          np.full((6, space.dim - 1), 1.0 / max(space.dim - 1, 1))])
            [:, :space.dim] for i, p in enumerate(ids)}
    return RecordedEnvironment('floor', G, space, (rows,), {p: f'P{p}' for p in ids})


@pytest.fixture
def floor(tmp_path):
    return str(write_environment(_env(), tmp_path / 'floor.json'))


def _boom(*args, **kwargs):
    raise AssertionError('a run started before --environment was checked')


def _refused(capsys, argv) -> str:
    assert demo.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == '' and 'Traceback' not in err     # not even the start line
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize('what, content, needle', [
    ('missing', None, 'no such file'),
    ('not JSON', 'not json {', 'malformed JSON'),
    ('no kind', json.dumps({'nodes': [{'id': 0, 'label': 'A'}, {'id': 1, 'label': 'B'}],
                            'edges': [{'source': 0, 'target': 1}],
                            'recordings': {'0': [[1.0]], '1': [[2.0]]}}), 'no "kind"'),
])
def test_a_bad_environment_file_is_one_line_and_starts_nothing(tmp_path, capsys, monkeypatch,
                                                              what, content, needle):
    # before: --environment did not exist (exit 2 for an unknown argument, file unread)
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    path = tmp_path / 'env.json'
    if content is not None:
        path.write_text(content)
    line = _refused(capsys, ['--environment', str(path), '--out', str(tmp_path / 'x.png')])
    assert line.startswith(f'{demo.PROG}: error: --environment {path}: ') and needle in line, line


@pytest.mark.parametrize('argv, needle', [
    # sensors mode on a file: sonar scans only, no panoramas for a colour fingerprint
    (['--kind', 'both'], 'kind both needs panoramas, and sensors mode on environment'),
    (['--kind', 'colour'], 'kind colour needs panoramas'),
    (['--image-transport', 'compressed'], 'needs panoramas; sensors mode on an environment'),
    # fingerprints mode publishes the file's recordings: of its kind only
    (['--kind', 'both', '--mode', 'fingerprints'],
     'kind both (sonar_radius+rgb_hist_5x5x5) needs recordings of that kind; environment'),
    (['--colour-histogram', 'chromaticity', '--mode', 'fingerprints'],
     'colour_histogram chromaticity needs a kind with colour'),
    # bag mode synthesises the bag from the file's recordings: of its kind too
    (['--kind', 'colour', '--mode', 'bag'],
     'kind colour (rgb_hist_5x5x5) needs recordings of that kind; environment'),
])
def test_a_kind_or_mode_the_file_cannot_give_is_one_line_and_starts_nothing(
        floor, tmp_path, capsys, monkeypatch, argv, needle):
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    line = _refused(capsys, ['--environment', floor, *argv, '--out', str(tmp_path / 'x.png')])
    assert line.startswith('topomap_ros.demo: error: ') and needle in line, line
    assert 'records sonar_radius' in line or 'image-transport' in line


def test_an_empty_environment_is_refused_not_wean_hall(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    line = _refused(capsys, ['--environment', '', '--out', str(tmp_path / 'x.png')])
    assert line == f'{demo.PROG}: error: --environment is empty; name the environment file'


@pytest.mark.parametrize('argv, kind', [
    ([], 'sonar_radius'),                                   # sensors: sonar
    (['--mode', 'fingerprints'], 'sonar_radius+rgb_hist_5x5x5'),     # the file's own kind
    (['--mode', 'fingerprints', '--kind', 'both'], 'sonar_radius+rgb_hist_5x5x5'),
    # before: bag mode was refused on a file (its bag came from Wean Hall)
    (['--mode', 'bag'], 'sonar_radius+rgb_hist_5x5x5'),
    (['--mode', 'bag', '--kind', 'both'], 'sonar_radius+rgb_hist_5x5x5'),
])
def test_the_demo_passes_the_file_and_the_kind_it_gives(tmp_path, capsys, monkeypatch, argv,
                                                        kind):
    path = str(write_environment(_env('sonar_radius+rgb_hist_5x5x5'), tmp_path / 'f.json'))
    seen = stub_pipeline(monkeypatch)
    assert demo.main(['--environment', path, *argv, '--out', str(tmp_path / 'x.png')]) == 1
    assert seen['environment'] == path
    out = capsys.readouterr().out
    assert f', environment {path}, kind {kind}; ' in out
    # the file as main read it (before: run_pipeline read it again), and what run_pipeline
    # makes of it with the same arguments
    env = seen['recorded']
    assert isinstance(env, RecordedEnvironment) and sorted(env.graph) == IDS
    assert demo.environment_kind(env, seen['mode'], seen['kind'],
                                 seen['colour_histogram']) == kind


def test_a_run_given_the_file_read_does_not_read_it_again(tmp_path, monkeypatch):
    # the file is gone: only the content given is there to check (then image_transport
    # is refused, before any process starts)
    monkeypatch.delenv('ROS_AUTOMATIC_DISCOVERY_RANGE', raising=False)   # run_pipeline sets it
    with pytest.raises(ValueError, match='image_transport'):
        demo.run_pipeline(environment=str(tmp_path / 'gone.json'), recorded=_env(),
                          image_transport='bad', log_dir=tmp_path / 'logs')


def test_sonar_fingerprints_of_a_fused_file_are_refused_in_fingerprints_mode(tmp_path):
    # the traversal publishes the file's recordings whole: no sonar column alone
    from topomap_ros.core.errors import InputError
    env = _env('sonar_radius+rgb_hist_5x5x5')
    with pytest.raises(InputError, match=r'kind sonar \(sonar_radius\) needs recordings'):
        demo.environment_kind(env, 'fingerprints', 'sonar')
    with pytest.raises(InputError, match=r'kind sonar \(sonar_radius\) needs recordings'):
        demo.environment_kind(env, 'bag', 'sonar')          # the bag holds them whole too
    assert demo.environment_kind(env, 'sensors') == 'sonar_radius'


def test_ground_truth_numbers_places_as_the_traversal_does(tmp_path):
    name, G = demo.ground_truth(write_environment(_env(), tmp_path / 'floor.json'))
    assert name == 'floor.json' and list(G) == IDS and G.number_of_edges() == 6
    # text ids: true_place carries their index in the file's node order
    texts = ['hall', 'lab', 'door', 'stairs', 'kitchen']
    name, G = demo.ground_truth(write_environment(_env(ids=texts), tmp_path / 't.json'))
    assert list(G) == [0, 1, 2, 3, 4] and G.has_edge(1, 3)          # lab - stairs
    assert G.nodes[4]['label'] == 'Pkitchen'
    wean_name, wean = demo.ground_truth()
    assert wean_name == 'Wean Hall' and wean.number_of_nodes() == 11


def _result(truth_graph=None, name='Wean Hall'):
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    return demo.PipelineResult(ok=True, map_data=mapio.map_to_json(G, n=1, assignment=[0, 1]),
                               true_places=[20, 21], fingerprints=2, seconds=1.0,
                               truth_graph=truth_graph, truth_name=name)


def test_the_report_checks_the_map_against_the_files_graph():
    # before: the truth was always Wean Hall's (whose places 20, 21 do not exist)
    _, G = demo.ground_truth(_env())
    text = demo._describe(_result(G, 'floor.json'))
    assert 'ground truth (visited part of floor.json): 2 places, 1 corridor\n' in text
    assert 'isomorphic to the ground truth: yes' in text
    assert 'partition accuracy: 1.000' in text


def test_demo_client_reports_against_the_file(floor, tmp_path, capsys, monkeypatch,
                                              signal_handlers):
    monkeypatch.setattr(demo, 'run_client', lambda **kw: _result())
    reported = []
    monkeypatch.setattr(demo, '_report', lambda res, *a: reported.append(res))
    assert demo.client_main(['--environment=' + floor, '--out', str(tmp_path / 'x.png')]) == 2
    (res,) = reported
    assert res.truth_name == 'floor.json' and sorted(res.truth.nodes) == [20, 21]
    # '' (the launch file's default) is the traversal's own default: Wean Hall
    reported.clear()
    assert demo.client_main(['--environment=', '--out', str(tmp_path / 'x.png')]) == 2
    assert reported[0].truth_name == 'Wean Hall'
    # an unreadable file: one line before any wait
    monkeypatch.setattr(demo, 'run_client', _boom)
    assert demo.client_main(['--environment', str(tmp_path / 'no.json'),
                             '--out', str(tmp_path / 'x.png')]) == 2
    out, err = capsys.readouterr()
    assert err.splitlines()[-1] == (f'demo_client: error: --environment '
                                    f'{tmp_path / "no.json"}: no such file')


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(280)
@pytest.mark.parametrize('mode, length', [('sensors', 30), ('fingerprints', 20), ('bag', 20)])
def test_demo_runs_on_an_environment_file(floor, tmp_path, mode, length):
    png = tmp_path / 'm.png'
    proc = run_demo('--environment', floor, '--mode', mode, '--length', str(length), '--logs',
                    str(tmp_path / 'logs'), '--out', str(png))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert 'kind sonar_radius; ' in out
    # the file's five places and six corridors (Wean Hall has eleven places)
    assert 'ground truth (visited part of floor.json): 5 places, 6 corridors' in out
    assert 'isomorphic to the ground truth: ' in out
    assert f'fingerprints: {length} for {length} visits (one per visit)' in out
    # the vertices are matched to the file's places 20..24
    places = {int(line.split(' place ')[1].split()[0]) for line in out.splitlines()
              if line.startswith('  vertex ') and ' place ' in line
              and line.split(' place ')[1].split()[0] != '-'}
    assert places and places <= set(IDS), out
    log = (tmp_path / 'logs' / 'traversal.log').read_text()
    if mode == 'bag':       # the bag was synthesised from the file: its places, replayed
        assert f'{2 * length} messages from ' in log
        assert 'environment' not in log                     # the traversal walks no file
    else:
        assert 'environment' in log
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
