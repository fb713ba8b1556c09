"""traversal node on an environment file (``environment``): fingerprints and sensors
modes walk the file's graph with its recordings; bad files, a contradicting kind and a
start outside the file's places are refused at start-up (real DDS, localhost)."""

import json
import subprocess

import networkx as nx
import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.parameter import Parameter  # noqa: E402

from topomap_ros.core import gvg  # noqa: E402
from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402
from topomap_ros.nodes.traversal import Traversal  # noqa: E402
from _ros_spin import (  # noqa: E402
    assert_read_at_startup, node_in_private_context, private_context)
from test_traversal import BIN, _traversal, col  # noqa: E402,F401  (col: the fixture)

pytestmark = pytest.mark.ros

# 4 places, text ids, a chord: 'hall' and 'door' are junctions (degree 3), the others
# corners; radii far apart between places, so a radius tells its place
IDS = ['hall', 'lab', 'door', 'stairs']
EDGES = [('hall', 'lab'), ('lab', 'door'), ('door', 'stairs'), ('stairs', 'hall'),
         ('hall', 'door')]
RADII = {'hall': [1.1, 1.15, 1.2], 'lab': [1.6, 1.65], 'door': [2.1, 2.2, 2.25],
         'stairs': [2.8]}


def _hist(i):
    h = np.zeros(125)
    h[i] = 1.0
    return h.tolist()


def _env_file(tmp_path, *, ids=IDS, kind='sonar_radius', recordings=None, name='env.json'):
    idx = {p: ids[k] for k, p in enumerate(IDS)}
    if recordings is None:
        recordings = {p: [[r] for r in rs] for p, rs in RADII.items()}
        if kind == 'sonar_radius+rgb_hist_5x5x5':     # each radius with a histogram
            recordings = {p: [[r] + _hist(k + j) for j, r in enumerate(rs)]
                          for k, (p, rs) in enumerate(RADII.items())}
    doc = {'nodes': [{'id': idx[p], 'label': p} for p in IDS],
           'edges': [{'source': idx[a], 'target': idx[b]} for a, b in EDGES],
           'kind': kind,
           'recordings': {str(idx[p]): rows for p, rows in recordings.items()}}
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return str(path)


def _graph(ids=IDS):
    G = nx.Graph()
    G.add_nodes_from(ids)      # the file's node order: index k is ids[k]
    idx = dict(zip(IDS, ids))
    G.add_edges_from((idx[a], idx[b]) for a, b in EDGES)
    return G


def _assert_walk(places, ids=IDS):
    """The walk true_place gave: ids when all are integers, else indices into ``ids``."""
    G = _graph(ids)
    by_id = all(isinstance(v, int) for v in ids)
    assert places and all((p in ids) if by_id else (0 <= p < len(ids)) for p in places)
    walked = list(places) if by_id else [ids[p] for p in places]
    assert all(G.has_edge(a, b) for a, b in zip(walked, walked[1:])), walked
    return walked


@pytest.mark.parametrize('kind', ['', 'sonar', 'sonar_radius'])
def test_fingerprints_mode_publishes_the_files_fingerprints_on_its_walk(col, tmp_path, kind):
    length = 40
    tr = _traversal(col, mode='fingerprints', environment=_env_file(tmp_path), kind=kind,
                    length=length, rate=500.0, seed=3, start=2)
    assert col.spin_until(lambda: tr.finished and len(col.fps) == length
                          and len(col.places) == length)
    col.spin_for(0.2)
    assert col.scans == [] and col.images == []
    walked = _assert_walk(col.places)
    assert walked[0] == 'door'                 # start 2: the third place of the file
    assert len(set(walked)) == 4               # 40 steps on 4 places reach them all
    for place, msg in zip(walked, col.fps):
        k, fp = conv.fingerprint_from_msg(msg)
        assert k == 'sonar_radius' and fp.shape == (1,)
        assert np.min(np.abs(np.array(RADII[place]) - fp[0])) < 1e-6   # one of its rows


def test_fingerprints_mode_publishes_the_files_kind(col, tmp_path):
    kind = 'sonar_radius+rgb_hist_5x5x5'
    path = _env_file(tmp_path, kind=kind)
    tr = _traversal(col, mode='fingerprints', environment=path, length=10, rate=500.0)
    assert col.spin_until(lambda: tr.finished and len(col.fps) == 10)
    walked = _assert_walk(col.places)
    rows = json.loads(open(path).read())['recordings']
    for place, msg in zip(walked, col.fps):
        k, fp = conv.fingerprint_from_msg(msg)
        assert k == kind and fp.shape == (126,)
        assert np.min(np.abs(np.array(rows[place]) - fp).max(axis=1)) < 1e-6


@pytest.mark.parametrize('kind', ['sonar_radius', 'sonar_radius+rgb_hist_5x5x5'])
def test_sensors_mode_shows_the_files_radii_as_meet_points(col, tmp_path, kind):
    # integer ids that are not 0..3: true_place and start are the ids
    ids = [10, 20, 30, 40]
    length, between, at = 12, 3, 2
    tr = _traversal(col, environment=_env_file(tmp_path, ids=ids, kind=kind), length=length,
                    rate=400.0, seed=2, scans_between_places=between, scans_at_place=at,
                    start=30)
    n_scans = length * (between + at) + between
    assert col.spin_until(lambda: tr.finished and len(col.places) >= length
                          and len(col.scans) >= n_scans)
    col.spin_for(0.3)
    assert len(col.places) == length and len(col.scans) == n_scans
    assert col.images == [] and tr.diag.counts('panoramas_published') == 0
    walked = _assert_walk(col.places, ids)
    assert walked[0] == 30
    radii = [gvg.detect_meet_point(*conv.scan_from_msg(m)[:1], m.angle_min,
                                   m.angle_increment) for m in col.scans]
    per_visit = between + at
    for k, place in enumerate(walked):
        chunk = radii[k * per_visit:(k + 1) * per_visit]
        assert all(x is None for x in chunk[:between])
        assert all(x is not None for x in chunk[between:])
        recorded = np.array(RADII[IDS[ids.index(place)]])
        assert np.min(np.abs(recorded - chunk[between])) < 0.02, (place, chunk[between])
    assert all(x is None for x in radii[-between:])


def test_an_embedded_run_still_publishes_panoramas_and_wean_places(col):
    tr = _traversal(col, length=3, rate=400.0, seed=1)
    assert col.spin_until(lambda: tr.finished and len(col.images) == 3
                          and len(col.places) == 3)
    assert all(0 <= p <= 10 for p in col.places)


def test_bad_environments_are_refused_at_start_up(tmp_path):
    bad_json = tmp_path / 'bad.json'
    bad_json.write_text('{"nodes": [')
    colour = _env_file(tmp_path, kind='rgb_hist_5x5x5', name='colour.json', recordings={
        p: [_hist(k)] for k, p in enumerate(IDS)})
    vectors = _env_file(tmp_path, kind='vector', name='vec.json', recordings={
        p: [[k, 0.0, 1.0]] for k, p in enumerate(IDS)})
    far = _env_file(tmp_path, name='far.json', recordings={
        p: [[9.5]] if p == 'lab' else [[1.0]] for p in IDS})
    sonar = _env_file(tmp_path)
    cases = [
        ({'environment': str(tmp_path / 'missing.json')},
         r'^environment .*missing\.json: no such file$'),
        ({'environment': str(bad_json)}, r'^environment .*bad\.json: malformed JSON'),
        ({'environment': colour},
         r'colour\.json records rgb_hist_5x5x5, no sonar radii: sensors mode.*'
         r'; use mode fingerprints$'),
        ({'environment': vectors, 'mode': 'fingerprints'},
         r'vec\.json records plain vectors \(vector_3\)'),
        # before: "use mode fingerprints", which refuses such a file (above)
        ({'environment': vectors},
         r'vec\.json records vector_3, no sonar radii: .*histograms\) \(plain vectors, '
         r'which no mode of the traversal publishes\)$'),
        ({'environment': far},
         r"far\.json: place 'lab' has a sonar radius of 9\.5 m; .* \(0\.05, 9\) m "
         r'.*raise range_max'),
        ({'environment': sonar, 'mode': 'fingerprints', 'kind': 'colour'},
         r"kind colour contradicts environment .*env\.json, which records sonar_radius: "
         r"set kind to sonar_radius or ''"),
        ({'environment': colour, 'mode': 'fingerprints', 'kind': 'sonar'},
         r'contradicts .*records rgb_hist_5x5x5'),
        ({'environment': sonar, 'start': 4},
         r"^start 4 is not a place of env\.json: 0\.\.3, its index in the file's node "
         r'order \(its ids are not all integers\), or -1 = random$'),
        ({'environment': _env_file(tmp_path, ids=[10, 20, 30, 40], name='ids.json'),
          'start': 2}, r'^start 2 is not a place of ids\.json: 10, 20, 30, 40, or -1 = random$'),
        ({'start': 11}, r'^start 11 is not a place of Wean Hall: 0\.\.10, or -1 = random$'),
    ]
    with private_context() as ctx:
        for params, match in cases:
            with pytest.raises(InputError, match=match):
                Traversal(context=ctx, parameter_overrides=[
                    Parameter(k, value=v) for k, v in params.items()])
        # a far radius is fine with a range_max that sees it; a colour file in
        # fingerprints mode is fine
        for params in ({'environment': far, 'range_max': 20.0},
                       {'environment': colour, 'mode': 'fingerprints'}):
            Traversal(context=ctx, parameter_overrides=[
                Parameter(k, value=v) for k, v in params.items()]).destroy_node()
        # bag mode does not read the file: what is wrong is the bag
        with pytest.raises(InputError, match=r"^bag '.*nobag' does not exist$"):
            Traversal(context=ctx, parameter_overrides=[
                Parameter('environment', value=str(bad_json)), Parameter('mode', value='bag'),
                Parameter('bag_path', value=str(tmp_path / 'nobag'))])


def test_a_bad_environment_file_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run([str(BIN / 'traversal'), '--ros-args', '-p',
                           f'environment:={tmp_path / "missing.json"}'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = [x for x in proc.stderr.splitlines() if 'missing.json' in x]
    assert lines == [f'traversal: bad parameter: environment {tmp_path / "missing.json"}: '
                     f'no such file'], proc.stderr


def test_environment_and_kind_at_runtime(tmp_path):
    path = _env_file(tmp_path, kind='sonar_radius+rgb_hist_5x5x5')
    with node_in_private_context(Traversal, mode='fingerprints', environment=path) as tr:
        assert_read_at_startup(tr, 'environment', _env_file(tmp_path, name='other.json'))
        # '' is the file's kind: naming it is no change, another kind is one
        res = tr.set_parameters([Parameter('kind', value='both')])[0]
        assert res.successful, res.reason
        res = tr.set_parameters([Parameter('kind', value='sonar')])[0]
        assert not res.successful and 'read at start-up' in res.reason
