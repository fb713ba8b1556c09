"""``demo`` and ``demo_client``: an unwritable ``--out`` fails before any node or wait.

In-process with the pipeline stubbed out (no ROS traffic), so these are fast; the late
failure (the picture cannot be written after the run) keeps the report.
"""

import json
import time
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest

from topomap_ros import demo
from topomap_ros.core import mapio


def _boom(*args, **kwargs):
    raise AssertionError('the run started before --out was checked')


@pytest.fixture
def blocker(tmp_path):
    path = tmp_path / 'file'
    path.write_text('')          # a file where a folder should be: unwritable even for root
    return path


def _one_line(err, prog):
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'{prog}: error: cannot write ') and 'Traceback' not in err
    return lines[0]


@pytest.mark.parametrize('where', ['file/x.png', 'file/sub/x.png', 'folder'])
def test_demo_checks_out_before_starting_nodes(tmp_path, blocker, capsys, monkeypatch, where):
    (tmp_path / 'folder').mkdir()
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    assert demo.main(['--out', str(tmp_path / where)]) == 2
    out, err = capsys.readouterr()
    line = _one_line(err, demo.PROG)
    assert ('Is a directory' if where == 'folder' else 'Not a directory') in line
    assert out == ''             # not even the start line


def test_demo_refuses_a_picture_suffix_it_cannot_write_before_starting_nodes(
        tmp_path, capsys, monkeypatch):
    # before: the run went ahead and out.jpg got a PNG inside
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    assert demo.main(['--out', str(tmp_path / 'map.jpg')]) == 2
    out, err = capsys.readouterr()
    assert 'a picture is written as .png, .svg, .pdf' in _one_line(err, demo.PROG)
    assert out == ''


def test_demo_refuses_an_unusable_logs_folder_before_starting_nodes(blocker, capsys,
                                                                    monkeypatch, tmp_path):
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    for logs in (blocker, blocker / 'sub'):    # before: a FileExistsError traceback
        assert demo.main(['--logs', str(logs), '--out', str(tmp_path / 'x.png')]) == 2
        out, err = capsys.readouterr()
        assert err.splitlines() == [f'{demo.PROG}: error: cannot use --logs {logs}: '
                                    f'Not a directory']
        assert out == ''


def test_demo_refuses_an_empty_out_or_logs(capsys, monkeypatch, tmp_path):
    # --out "$X" / --logs "$X" with X unset: before, "cannot write : Is a directory",
    # and the child logs went into the current folder
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    monkeypatch.chdir(tmp_path)
    assert demo.main(['--out', '']) == 2
    assert capsys.readouterr().err.splitlines() == [
        f'{demo.PROG}: error: --out is empty; name the PNG file']
    assert demo.main(['--logs', '', '--out', str(tmp_path / 'x.png')]) == 2
    out, err = capsys.readouterr()
    assert err.splitlines() == [
        f'{demo.PROG}: error: --logs is empty; name a folder (. is the current one)']
    assert out == '' and list(tmp_path.iterdir()) == []


def test_demo_sigterm_stops_the_pipeline_like_sigint(tmp_path):
    # before: SIGTERM killed the demo at once and its nodes lived on, orphaned
    import subprocess
    import sys
    marker = tmp_path / 'stopped'
    code = f"""if True:
        import os, pathlib, signal, sys, time
        from topomap_ros import demo
        def pipeline(**kwargs):
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(10)
            finally:
                pathlib.Path({str(marker)!r}).write_text('children stopped')
        demo.run_pipeline = pipeline
        rc = demo.main(['--out', {str(tmp_path / 'x.png')!r}])
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL   # given back
        sys.exit(rc)
    """
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == 'topomap_ros.demo: interrupted'
    assert 'Traceback' not in proc.stderr
    assert marker.read_text() == 'children stopped'


def test_a_demo_bag_never_replaces_one_already_there(tmp_path):
    old = tmp_path / 'walk_bag'
    old.mkdir()
    (old / 'metadata.yaml').write_text('a bag of an earlier run\n')
    (tmp_path / 'walk_bag-2').write_text('')
    assert demo._fresh(old) == tmp_path / 'walk_bag-3'
    assert demo._fresh(tmp_path / 'other') == tmp_path / 'other'
    assert (old / 'metadata.yaml').read_text() == 'a bag of an earlier run\n'


def test_demo_creates_the_picture_folder_up_front(tmp_path, capsys, monkeypatch):
    ran = []

    def stop_here(**kwargs):
        ran.append(kwargs)
        raise KeyboardInterrupt
    monkeypatch.setattr(demo, 'run_pipeline', stop_here)
    png = tmp_path / 'new' / 'pics' / 'map.png'
    assert demo.main(['--out', str(png)]) == 130
    assert ran and png.parent.is_dir() and not png.exists()
    assert not list(png.parent.iterdir())      # the write probe left nothing behind


def test_demo_client_checks_out_before_waiting(blocker, capsys, monkeypatch):
    pytest.importorskip('rclpy')
    monkeypatch.setattr(demo, 'run_client', _boom)
    assert demo.client_main(['--out', str(blocker / 'x.png')]) == 2
    out, err = capsys.readouterr()
    assert 'Not a directory' in _one_line(err, 'demo_client')
    assert out == ''


def test_picture_failing_after_the_run_keeps_the_report(tmp_path, capsys, monkeypatch):
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    res = demo.PipelineResult(ok=True, map_data=mapio.map_to_json(G, n=1, assignment=[0, 1]),
                              true_places=[0, 1], fingerprints=2, seconds=1.0)

    def full_disk(*args, **kwargs):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr('topomap_ros.draw.draw_map', full_disk)
    monkeypatch.setattr(demo, '_describe', lambda r: 'the report')
    assert demo._report(res, str(tmp_path / 'x.png'), 'title', demo.PROG) is None
    out, err = capsys.readouterr()
    assert out == 'the report\n'
    assert 'No space left on device' in _one_line(err, demo.PROG)


@pytest.mark.parametrize('entry, argv, needle', [
    (demo.main, ['--rate', 'nan'], 'argument --rate: expected a rate in [0.1, 2000]'),
    (demo.main, ['--rate', '-1'], 'argument --rate: expected a rate in [0.1, 2000]'),
    # past the traversal's range (and a bag's timestamps at 1e7): refused before start-up
    (demo.main, ['--rate', '1e7', '--mode', 'bag'], 'argument --rate: expected a rate in'),
    (demo.main, ['--timeout', 'inf'], 'argument --timeout: expected a positive number'),
    (demo.main, ['--n', '4'], 'argument --n: expected an odd integer >= 1'),
    (demo.main, ['--particles', '0'], 'argument --particles: expected an integer in 1..'),
    (demo.client_main, ['--timeout', 'inf'], 'argument --timeout: expected a positive'),
    (demo.client_main, ['--length', '0'], 'argument --length: expected an integer in 1..'),
])
def test_demo_numbers_are_checked_before_any_node_starts(capsys, monkeypatch, entry, argv,
                                                         needle):
    # before: --rate nan started the nodes and failed after 7 s; --timeout inf waited for ever
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    with pytest.raises(SystemExit) as exc:
        entry(argv)
    _, err = capsys.readouterr()
    assert exc.value.code == 2 and len(err.splitlines()) == 1 and needle in err, err
    assert ': error: ' in err


def test_a_report_short_of_fingerprints_says_where_the_visits_went():
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    diag = {'scans_received': '14', 'images_received': '3', 'visits_detected': '2',
            'fingerprints_published': '2', 'problem/missing_image': '1'}
    res = demo.PipelineResult(ok=True, map_data=mapio.map_to_json(G, n=1, assignment=[0, 1]),
                              true_places=[0, 1, 0], fingerprints=2, seconds=1.0, visits=3,
                              traversal_diag={'scans_published': '15'}, detector_diag=diag)
    text = demo._describe(res)
    assert 'fingerprints: 2 for 3 visits (NOT one per visit)' in text
    assert ('traversal published 15 scans; detector received 14 scans and 3 images; '
            'detected 2 visits; published 2 fingerprints; problems: missing_image 1') in text
    res.traversal_diag = {'replayed/sonar/scan': '15'}          # a bag's replayed scans
    assert 'traversal published 15 scans; detector received' in demo._describe(res)
    res.visits, res.fingerprints = 2, 2
    assert 'detector received' not in demo._describe(res)


def test_the_client_waits_for_a_detector_still_working_through_its_scans():
    trav = {'scans_published': '150'}
    det = {'fingerprints_published': '26', 'scans_received': '131', 'visits_pending': '0',
           'fingerprints_held': '0'}
    # the mapper has all 26 the detector made so far, but 19 scans are still to come
    assert not demo.detector_done(det, trav, 26, idle=False)
    det['scans_received'] = '150'
    assert demo.detector_done(det, trav, 26, idle=False)
    assert not demo.detector_done(det, trav, 25, idle=False)      # one still in flight
    det['visits_pending'] = '1'                                     # waits for its panorama
    assert not demo.detector_done(det, trav, 26, idle=True)
    # a lossy stream never delivers every scan: no new scan since the last report is done
    det.update(visits_pending='0', scans_received='140')
    assert demo.detector_done(det, trav, 26, idle=True)
    det['fingerprints_held'] = '3'                                  # no subscriber matched
    assert not demo.detector_done(det, trav, 26, idle=True)


def test_the_client_waits_for_every_fingerprint_the_traversal_published_itself():
    # fingerprints mode: a mapper report from before the last 10 arrived looks settled
    trav = {'fingerprints_published': '30', 'finished': 'True'}
    mapper = {'received': '20', 'processed': '20', 'dropped': '0', 'queue': '0'}
    assert not demo.mapper_done(mapper, trav, idle=False)
    mapper.update(received='30', processed='29', queue='1')
    assert not demo.mapper_done(mapper, trav, idle=False)
    mapper.update(processed='30', queue='0')
    assert demo.mapper_done(mapper, trav, idle=False)
    # bad fingerprints are received and dropped, not processed
    mapper.update(dropped='2', processed='28')
    assert demo.mapper_done(mapper, trav, idle=False)
    # a bag replay counts what it replayed; a lossy stream that stopped growing is done
    bag = {'replayed/place_fingerprint': '40', 'replayed/traversal/true_place': '40'}
    mapper = {'received': '37', 'processed': '37', 'dropped': '0', 'queue': '0'}
    assert not demo.mapper_done(mapper, bag, idle=False)
    assert demo.mapper_done(mapper, bag, idle=True)
    # sensors mode: the detector's fingerprints are detector_done's to check
    assert demo.mapper_done(mapper, {'scans_published': '500'}, idle=False)


def test_the_client_counts_the_scans_a_bag_replayed():
    det = {'fingerprints_published': '5', 'scans_received': '20', 'visits_pending': '0',
           'fingerprints_held': '0'}
    bag = {'replayed/sonar/scan': '25'}
    assert demo.traversal_sent(bag, 'scans') == 25
    assert not demo.detector_done(det, bag, 5, idle=False)
    det['scans_received'] = '25'
    assert demo.detector_done(det, bag, 5, idle=False)


# --------------------------------------------------------------- ground truth and accuracy

def test_visited_graph_holds_only_the_corridors_the_walk_used():
    from topomap_ros.core.wean_hall import wean_graph
    full = wean_graph()
    walk = [6, 4, 7, 9]                      # along a cycle of Wean Hall, one corridor short
    assert all(full.has_edge(a, b) for a, b in zip(walk, walk[1:])) and full.has_edge(9, 6)
    G = demo.visited_graph(walk)
    assert set(G.nodes) == {6, 4, 7, 9}
    assert {frozenset(e) for e in G.edges} == {frozenset(e) for e in [(6, 4), (4, 7), (7, 9)]}
    assert all(G.nodes[p] == full.nodes[p] for p in G)       # labels and positions kept
    one = demo.visited_graph([3, 3])         # a walk that stayed: one place, no self-loop
    assert list(one.nodes) == [3] and one.number_of_edges() == 0
    assert one.nodes[3] == full.nodes[3]


def test_partition_accuracy_is_the_best_one_to_one_matching():
    # relabelled but perfect: the vertex names do not matter
    assert demo.partition_accuracy([0, 0, 1, 1], [7, 7, 8, 8]) == 1.0
    # one vertex for two places: it matches one of them only
    assert demo.partition_accuracy([0, 0, 1, 1], [5, 5, 5, 5]) == 0.5
    # place 0 -> vertex 4 (2 steps) leaves place 1 nothing; 0 -> 3, 1 -> 4 also gives 2
    assert demo.partition_accuracy([0, 0, 0, 1], [3, 4, 4, 4]) == 0.5
    # the matching maximises: 0 -> 2 and 1 -> 1 agree on 3 of 5 steps (0 -> 1, 1 -> 2: 2)
    assert demo.partition_accuracy([0, 0, 0, 1, 1], [2, 2, 1, 1, 2]) == 0.6
    for truth, assignment in [([], []), ([0, 1], [0]), ([0], [0, 1])]:
        assert np.isnan(demo.partition_accuracy(truth, assignment))


def test_the_picture_matches_the_map_to_the_truth_as_the_accuracy_does(tmp_path, monkeypatch):
    # before: the picture's two panels were laid out and coloured apart
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    seen = []
    monkeypatch.setattr('topomap_ros.draw.draw_map', lambda G, out, **kw: seen.append(kw))
    monkeypatch.setattr(demo, '_describe', lambda r: 'the report')
    for truth, matching in [([3, 3, 5], {0: 3, 1: 5}), ([3, 5], None)]:   # short: NaN
        res = demo.PipelineResult(
            ok=True, map_data=mapio.map_to_json(G, n=1, assignment=[0, 0, 1]),
            true_places=truth, fingerprints=3, seconds=1.0)
        demo._report(res, str(tmp_path / 'x.png'), 'title', demo.PROG)
        assert seen.pop()['matching'] == matching == res.matching
        assert np.isnan(res.accuracy) == (matching is None)


def test_the_report_names_the_place_each_vertex_is_matched_to():
    # before: vertex numbers only, unrelated to the places' of the truth
    G = nx.path_graph(3)
    nx.set_node_attributes(G, {0: 'A', 1: 'B', 2: 'B'}, 'label')
    res = demo.PipelineResult(
        ok=True, map_data=mapio.map_to_json(G, n=1, assignment=[0, 1, 2, 1, 0]),
        true_places=[7, 4, 4, 4, 7], fingerprints=5, seconds=1.0)
    lines = [line for line in demo._describe(res).splitlines() if 'vertex' in line]
    assert [line.split('place')[1].split()[0] for line in lines] == ['7', '4', '-']
    res.true_places = [7, 4]                         # a truth short of visits: no matching
    assert 'place' not in demo._describe(res).split('edges:')[0]


def test_the_report_lists_each_vertex_its_visits_and_neighbours_and_the_edges():
    # a path 0-1-2 visited 0 1 2 1 0; the truth (7 4 4 4 7) has vertex 2 unmatched.
    # Stored out of order: the report sorts the vertices, the edges and their ends
    G = nx.Graph()
    G.add_nodes_from([(2, {'label': 'B'}), (1, {'label': 'B'}), (0, {'label': 'A'})])
    G.add_edges_from([(2, 1), (1, 0)])
    data = mapio.map_to_json(G, n=1, assignment=[0, 1, 2, 1, 0])
    data.update(weight=0.25, consistency=0.125)
    res = demo.PipelineResult(ok=True, map_data=data, true_places=[7, 4, 4, 4, 7],
                              fingerprints=5, seconds=1.0)
    assert demo._describe(res).splitlines() == [
        're-induced map: 3 vertices, 2 edges (n = 1, kind None, 5 fingerprints, '
        'weight 0.250, consistency 0.125)',
        '  vertex   0:                      A   visits   2   place  7   neighbours [1]',
        '  vertex   1:                      B   visits   2   place  4   neighbours [0, 2]',
        '  vertex   2:                      B   visits   1   place  -   neighbours [1]',
        '  edges: 0-1 1-2',
        'ground truth (visited part of Wean Hall): 2 places, 1 corridor',
        'isomorphic to the ground truth: no',
        'partition accuracy: 0.800',                       # 4 of 5 visits: 2 + 2
        'fingerprints: 5 for 5 visits (one per visit)']


def test_mapper_without_a_report_is_not_done():
    assert not demo.mapper_done({}, {}, idle=True)
    assert not demo.mapper_done({}, {'fingerprints_published': '0'}, idle=False)


def test_truth_is_complete_unless_the_traversal_counted_more_visits():
    res = demo.PipelineResult(ok=True, map_data=None, true_places=[0, 1], fingerprints=2,
                              seconds=1.0)
    assert res.truth_complete                  # no count from the traversal: nothing to miss
    res.visits = 2
    assert res.truth_complete
    res.visits = 3
    assert not res.truth_complete


# --------------------------------------------------------------- exit codes of main()

def _result(ok, **kwargs):
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    return demo.PipelineResult(ok=ok, map_data=mapio.map_to_json(G, n=1, assignment=[0, 1]),
                               true_places=[0, 1], fingerprints=2, seconds=1.0, **kwargs)


def test_demo_without_a_map_exits_1(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(demo, 'run_pipeline', lambda **kw: _result(False, problem='no map'))
    assert demo.main(['--out', str(tmp_path / 'x.png')]) == 1
    err = capsys.readouterr().err
    assert err.startswith('topomap_ros.demo: FAILED after 1.0 s: no map')
    assert not (tmp_path / 'x.png').exists()


def test_demo_with_an_unwritable_picture_after_the_run_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(demo, 'run_pipeline', lambda **kw: _result(True))
    monkeypatch.setattr(demo, '_report', lambda *args: None)
    assert demo.main(['--out', str(tmp_path / 'x.png')]) == 2


@pytest.fixture
def signal_handlers():
    """client_main installs SIGINT / SIGTERM handlers: give pytest's back."""
    import signal
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


def test_demo_client_without_a_map_exits_1(tmp_path, capsys, monkeypatch, signal_handlers):
    pytest.importorskip('rclpy')
    monkeypatch.setattr(demo, 'run_client', lambda **kw: _result(False, problem='no map'))
    assert demo.client_main(['--out', str(tmp_path / 'x.png')]) == 1
    assert 'demo_client: FAILED after 1.0 s: no map' in capsys.readouterr().err
    monkeypatch.setattr(demo, 'run_client', lambda **kw: _result(True))
    monkeypatch.setattr(demo, '_report', lambda *args: None)
    assert demo.client_main(['--out', str(tmp_path / 'x.png')]) == 2


# --------------------------------------------------------------- the client's settle logic

def _status(name, **values):
    return SimpleNamespace(name=name, values=[SimpleNamespace(key=k, value=str(v))
                                              for k, v in values.items()])


class _ScriptedClient:
    """What :func:`demo.run_client` uses of a DemoClient, fed by a script, one step a spin.

    The steps are /diagnostics reports (through the real ``DemoClient._on_diag``), maps
    published on ``topological_map`` (latched: a later subscriber gets the last one) and
    the answer of ``~/reinduce``. A spin with no step left ends the wait.
    """

    def __init__(self, steps, true_places):
        self.steps = list(steps)
        self.true_places = list(true_places)
        self.mapper_diag, self.traversal_diag, self.detector_diag = {}, {}, {}
        self.detector_seen = self.mapper_seen = 0.0
        self.detector_idle = self.mapper_idle = False
        self.node = self
        self.latched = None
        self.map_cb = None
        self.answered = False

    def spin_until(self, cond, until):
        while not cond():
            if not self.steps:
                return bool(cond())
            time.sleep(0.001)                 # monotonic stamps of their own
            step = self.steps.pop(0)
            step(self)
        return True

    # rclpy.node.Node's part
    def create_subscription(self, msg_type, topic, callback, qos):
        assert topic == 'topological_map'
        self.map_cb = callback
        if self.latched is not None:
            callback(SimpleNamespace(data=json.dumps(self.latched)))
        return None

    def create_client(self, srv_type, name):
        assert name == 'mapper/reinduce'
        return SimpleNamespace(service_is_ready=lambda: True, call_async=lambda req: SimpleNamespace(
            done=lambda: self.answered,
            result=lambda: SimpleNamespace(success=True, message='')))


def _diag(**statuses):
    def step(c):
        demo.DemoClient._on_diag(c, SimpleNamespace(status=[
            _status(f'{name}: x', **values) for name, values in statuses.items()]))
    return step


def _mapper(received, processed, dropped=0, queue=0):
    return _diag(mapper={'received': received, 'processed': processed, 'dropped': dropped,
                         'queue': queue})


def _detector(published, scans, pending=0):
    return _diag(place_detector={'fingerprints_published': published, 'scans_received': scans,
                                 'visits_pending': pending, 'fingerprints_held': 0})


def _publish(assignment, update=1, processed=None):
    """A map; ``processed``: the mapper's count since it started (default: the assignment's
    length, a mapper never reset)."""
    def step(c):
        c.latched = {'assignment': list(assignment), 'update': update,
                     'processed': len(assignment) if processed is None else processed}
        if c.map_cb is not None:
            c.map_cb(SimpleNamespace(data=json.dumps(c.latched)))
    return step


def _answer(c):
    c.answered = True


def _run(steps, mode, length, reinduce=False):
    pytest.importorskip('rclpy')
    c = _ScriptedClient(steps, true_places=range(length))
    return demo.run_client(c, timeout=30, reinduce=reinduce, length=length, mode=mode,
                           traversal_done=lambda: c.traversal_diag.get('finished') == 'True')


def test_the_client_ignores_a_mapper_report_from_before_the_walk_ended():
    # a pause in the walk: two reports counting 20 (idle) before the last 10 fingerprints
    res = _run([_diag(traversal={'fingerprints_published': 20}), _mapper(20, 20),
                _mapper(20, 20), _diag(traversal={'fingerprints_published': 30,
                                                  'finished': 'True'}),
                _mapper(30, 30), _publish(range(30))], 'fingerprints', 30)
    assert res.ok, res.problem
    assert res.fingerprints == 30 and len(res.map_data['assignment']) == 30


def test_the_client_ignores_a_detector_report_from_before_the_walk_ended():
    # the detector's last report of the walk looks done (idle, as many as the mapper has)
    res = _run([_diag(traversal={'scans_published': 40}), _detector(5, 40), _detector(5, 40),
                _mapper(5, 5), _diag(traversal={'scans_published': 50, 'finished': 'True'}),
                _mapper(5, 5), _detector(6, 50), _mapper(6, 6), _publish(range(6))],
               'sensors', 6)
    assert res.ok, res.problem
    assert res.fingerprints == 6


def test_the_client_waits_for_the_detector_of_a_bag_of_scans():
    # a bag replay of scans: the detector still has a visit waiting for its panorama
    res = _run([_diag(traversal={'replayed/sonar/scan': 50, 'finished': 'True'}),
                _mapper(5, 5), _detector(5, 50, pending=1), _detector(6, 50),
                _mapper(6, 6), _publish(range(6))], 'bag', 6)
    assert res.ok, res.problem
    assert res.fingerprints == 6


def test_the_client_counts_the_fingerprints_the_mapper_kept():
    # 7 received, 1 dropped (bad): the map has 6 steps, 6 fingerprints for 7 visits
    res = _run([_diag(traversal={'fingerprints_published': 7, 'finished': 'True',
                                 'visits': 7}),
                _mapper(7, 6, dropped=1), _publish(range(6))], 'fingerprints', 7)
    assert res.ok, res.problem
    assert res.fingerprints == 6 and len(res.map_data['assignment']) == 6
    assert res.visits == 7 and not res.one_per_visit


def test_the_client_takes_the_map_of_a_mapper_reset_before_the_walk():
    # 100 mapped, then ~/reset, then a walk of 10: "processed" counts since the mapper
    # started, the assignment since the reset. Before: no map had len(assignment) == 110
    res = _run([_diag(traversal={'fingerprints_published': 10, 'finished': 'True',
                                 'visits': 10}),
                _mapper(110, 110), _publish(range(9), processed=109),
                _publish(range(10), update=2, processed=110)], 'fingerprints', 10)
    assert res.ok, res.problem
    assert res.map_data['update'] == 2 and len(res.map_data['assignment']) == 10
    assert res.fingerprints == 10 and res.one_per_visit


def test_the_client_waits_for_the_map_of_reinduce_after_its_answer():
    # the service answers before the re-induced map arrives
    res = _run([_diag(traversal={'fingerprints_published': 4, 'finished': 'True'}),
                _mapper(4, 4), _publish(range(4), update=1), _answer,
                _publish([0, 0, 1, 1], update=2)], 'fingerprints', 4, reinduce=True)
    assert res.ok, res.problem
    assert res.online_map_data['update'] == 1 and res.map_data['update'] == 2
    assert res.map_data['assignment'] == [0, 0, 1, 1]


def test_the_idle_flags_compare_each_report_with_the_one_before():
    c = _ScriptedClient([], true_places=[])
    for report, idle in [(3, False), (3, True), (4, False), (4, True)]:
        _mapper(report, report)(c)
        _detector(1, report)(c)
        assert (c.mapper_idle, c.detector_idle) == (idle, idle), report


class _Proc:
    def __init__(self, returncode):
        self.returncode = returncode

    def poll(self):
        return self.returncode


@pytest.mark.parametrize('crashed', ['mapper', 'traversal'])
def test_spin_until_gives_up_when_a_child_failed(crashed):
    spins = []
    c = demo.DemoClient.__new__(demo.DemoClient)      # no rclpy: the loop only
    c._ex = SimpleNamespace(spin_once=lambda timeout_sec: spins.append(timeout_sec))
    c.procs = {'traversal': _Proc(0), 'mapper': _Proc(None)}   # a traversal done is fine
    assert not c.spin_until(lambda: False, time.monotonic() + 0.3)
    assert len(spins) > 1 and c.crashed() is None
    spins.clear()
    c.procs[crashed] = _Proc(1)
    assert not c.spin_until(lambda: False, time.monotonic() + 5)
    assert len(spins) == 1
    # what the demo reports instead of "the traversal did not finish in time"
    assert c.crashed() == f'{crashed} exited with 1'


def test_demo_refuses_a_fifo_or_device_out_before_starting_nodes(tmp_path, capsys,
                                                                  monkeypatch):
    # before: both passed the check, the whole run went by, then draw_map's InputError
    # ended the demo with a traceback
    import os
    fifo = tmp_path / 'map.png'
    os.mkfifo(fifo)
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    for out, what in ((fifo, 'is a FIFO'), ('/dev/null', 'is a character device')):
        assert demo.main(['--out', str(out)]) == 2
        stdout, err = capsys.readouterr()
        assert what in _one_line(err, demo.PROG) and stdout == ''
    assert demo.client_main(['--out', str(fifo)]) == 2
    assert 'is a FIFO' in _one_line(capsys.readouterr().err, 'demo_client')


def test_a_picture_path_refused_after_the_run_keeps_the_report(tmp_path, capsys,
                                                               monkeypatch):
    import os
    G = nx.path_graph(2)
    nx.set_node_attributes(G, {0: 'A', 1: 'B'}, 'label')
    res = demo.PipelineResult(ok=True, map_data=mapio.map_to_json(G, n=1, assignment=[0, 1]),
                              true_places=[0, 1], fingerprints=2, seconds=1.0)
    monkeypatch.setattr(demo, '_describe', lambda r: 'the report')
    fifo = tmp_path / 'x.png'
    os.mkfifo(fifo)              # made while the demo ran
    assert demo._report(res, str(fifo), 'title', demo.PROG) is None
    out, err = capsys.readouterr()
    assert out == 'the report\n'
    assert 'is a FIFO' in _one_line(err, demo.PROG)


def test_demo_refuses_a_chromaticity_histogram_for_sonar_fingerprints(capsys, monkeypatch):
    # sonar_radius has no colour part: before, --colour-histogram did not exist at all
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    with pytest.raises(SystemExit) as exc:
        demo.main(['--kind', 'sonar', '--colour-histogram', 'chromaticity'])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f'{demo.PROG}: error: --colour-histogram chromaticity needs '
                          '--kind colour or both'), err


def test_the_demos_error_lines_all_have_the_usage_errors_prefix(capsys, monkeypatch,
                                                               tmp_path):
    # were 'topomap_ros.demo: error: ...' (argparse) and 'demo: ...' (the demo's checks)
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    lines = []
    for argv in (['--length', '0'],                       # argparse
                 ['--mode', 'bag', '--image-transport', 'compressed'],    # parser.error
                 ['--out', ''], ['--logs', ''], ['--environment', '']):  # the demo's own
        try:
            code = demo.main([*argv, '--out', str(tmp_path / 'x.png')] if '--out' not in argv
                             else argv)
        except SystemExit as exc:
            code = exc.code
        err = capsys.readouterr().err
        assert code == 2 and len(err.splitlines()) == 1, (argv, err)
        lines.append(err)
    assert all(line.startswith('topomap_ros.demo: error: ') for line in lines), lines


def stub_pipeline(monkeypatch) -> dict:
    """Replace run_pipeline by a stub that fails at once; returns the arguments it got."""
    seen: dict = {}

    def pipeline(**kwargs):
        seen.update(kwargs)
        return demo.PipelineResult(ok=False, map_data=None, true_places=[], fingerprints=0,
                                   seconds=0.0, problem='stub')
    monkeypatch.setattr(demo, 'run_pipeline', pipeline)
    return seen


@pytest.mark.parametrize('argv, kind', [
    ([], 'sonar_radius+rgb_hist_5x5x5'),
    (['--colour-histogram', 'chromaticity'], 'sonar_radius+rgb_chroma_5x5x5'),
    (['--kind', 'colour', '--colour-histogram', 'chromaticity', '--mode', 'fingerprints'],
     'rgb_chroma_5x5x5'),
    (['--kind', 'sonar', '--colour-histogram', 'rgb'], 'sonar_radius'),
])
def test_demo_passes_the_colour_histogram_and_names_the_kind(capsys, monkeypatch, tmp_path,
                                                             argv, kind):
    seen = stub_pipeline(monkeypatch)
    assert demo.main([*argv, '--out', str(tmp_path / 'x.png')]) == 1
    assert seen['colour_histogram'] == (argv[argv.index('--colour-histogram') + 1]
                                        if '--colour-histogram' in argv else 'rgb')
    assert demo.fingerprint_kind(seen['kind'], seen['colour_histogram']) == kind
    assert f', kind {kind}; ' in capsys.readouterr().out


def test_fingerprint_kind_refuses_what_has_no_such_kind():
    assert demo.fingerprint_kind('sonar_radius+rgb_hist_5x5x5', 'chromaticity') == \
        'sonar_radius+rgb_chroma_5x5x5'
    for kind, hist in [('sonar', 'chromaticity'), ('colour', 'hsv'), ('rgb_chroma_5x5x5', 'rgb')]:
        with pytest.raises(ValueError):
            demo.fingerprint_kind(kind, hist)


@pytest.mark.parametrize('main', [demo.main, demo.client_main])
def test_out_dash_is_refused_not_a_picture_named_dash(capsys, monkeypatch, tmp_path, main):
    # was: a picture written to a file named '-'
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    monkeypatch.setattr(demo, 'run_client', _boom)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(['--out', '-'])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.splitlines()) == 1, err
    assert "error: argument --out: '-' would be standard output" in err
    assert list(tmp_path.iterdir()) == []
