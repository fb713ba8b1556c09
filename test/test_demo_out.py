"""``demo`` and ``demo_client``: an unwritable ``--out`` fails before any node or wait.

In-process with the pipeline stubbed out (no ROS traffic), so these are fast; the late
failure (the picture cannot be written after the run) keeps the report.
"""

import networkx as nx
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
    assert lines[0].startswith(f'{prog}: cannot write ') and 'Traceback' not in err
    return lines[0]


@pytest.mark.parametrize('where', ['file/x.png', 'file/sub/x.png', 'folder'])
def test_demo_checks_out_before_starting_nodes(tmp_path, blocker, capsys, monkeypatch, where):
    (tmp_path / 'folder').mkdir()
    monkeypatch.setattr(demo, 'run_pipeline', _boom)
    assert demo.main(['--out', str(tmp_path / where)]) == 2
    out, err = capsys.readouterr()
    line = _one_line(err, 'demo')
    assert ('Is a directory' if where == 'folder' else 'Not a directory') in line
    assert out == ''             # not even the start line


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
    assert demo._report(res, str(tmp_path / 'x.png'), 'title', 'demo') is None
    out, err = capsys.readouterr()
    assert out == 'the report\n'
    assert 'No space left on device' in _one_line(err, 'demo')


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
