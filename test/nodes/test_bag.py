"""rosbag2 bags: synth (no ROS), read, replay through the traversal node, live record."""

import re
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from std_msgs.msg import Float32MultiArray, Int32  # noqa: E402

from topomap_ros import bag  # noqa: E402
from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402
from topomap_ros.nodes.traversal import Traversal  # noqa: E402
from _stalled_import import signalled_during_import  # noqa: E402
from _ros_spin import private_context, reap, spin_out, spin_until  # noqa: E402

BIN = Path(sys.executable).parent


def _contents(path):
    """(true places, fingerprints) of a bag, in order."""
    places, fps = [], []
    for m in bag.read_bag(path):
        if bag.topic_matches(m.topic, 'traversal/true_place'):
            places.append(deserialize_message(m.data, Int32).data)
        elif bag.topic_matches(m.topic, 'place_fingerprint'):
            fps.append(conv.fingerprint_from_msg(deserialize_message(m.data, Float32MultiArray)))
    return places, fps


@pytest.mark.parametrize('storage', bag.STORAGES)
@pytest.mark.parametrize('kind', ['sonar', 'sonar_radius+rgb_hist_5x5x5', 'rgb_chroma_5x5x5'])
def test_synth_writes_a_readable_bag(tmp_path, storage, kind):
    out = tmp_path / 'walk'
    walk = bag.synth_bag(out, length=25, kind=kind, seed=4, storage=storage, period=0.1)
    assert (out / 'metadata.yaml').exists()
    places, fps = _contents(out)
    assert places == walk[:, 0].tolist()
    label = bag.resolve_kind(kind)
    assert len(fps) == 25 and all(k == label for k, _ in fps)
    db = wean_hall.database(label)
    for p, (_, fp) in zip(places, fps):
        assert np.min(np.abs(db[p] - fp).max(axis=1)) < 1e-6
    info = bag.bag_info(out)
    assert info['messages'] == 50
    assert {t: e['count'] for t, e in info['topics'].items()} == {
        '/place_fingerprint': 25, '/traversal/true_place': 25}
    assert info['duration'] == pytest.approx(2.4, abs=1e-3)
    # the single storage file can be read too
    f = next(out.glob('*.mcap' if storage == 'mcap' else '*.db3'))
    assert _contents(f)[0] == places
    # seeded: same bag contents for the same seed
    bag.synth_bag(tmp_path / 'again', length=25, kind=kind, seed=4, storage=storage)
    p2, f2 = _contents(tmp_path / 'again')
    assert p2 == places and all(np.array_equal(a[1], b[1]) for a, b in zip(fps, f2))


def test_synth_bad_input(tmp_path):
    with pytest.raises(InputError, match='kind'):
        bag.synth_bag(tmp_path / 'a', kind='sift')
    with pytest.raises(InputError, match='length'):
        bag.synth_bag(tmp_path / 'a', length=0)
    with pytest.raises(InputError, match='start'):
        bag.synth_bag(tmp_path / 'a', start=42)
    with pytest.raises(InputError, match='storage'):
        bag.synth_bag(tmp_path / 'a', storage='bag1')
    bag.synth_bag(tmp_path / 'b', length=2)
    with pytest.raises(InputError, match='exists'):
        bag.synth_bag(tmp_path / 'b', length=2)
    with pytest.raises(InputError, match='does not exist'):
        list(bag.read_bag(tmp_path / 'missing'))
    (tmp_path / 'junk').mkdir()
    with pytest.raises(InputError, match='cannot read'):
        list(bag.read_bag(tmp_path / 'junk'))
    (tmp_path / 'junk' / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  version: [\n  storage_identifier: x\n')
    for read in (lambda p: list(bag.read_bag(p)), bag.bag_info):
        with pytest.raises(InputError, match="^cannot read bag .*YAML") as err:
            read(tmp_path / 'junk')
        assert '\n' not in str(err.value)        # the YAML error spans lines


def test_cli_synth_and_info(tmp_path, capsys):
    out = tmp_path / 'cli_bag'
    assert bag.main(['synth', '--out', str(out), '--length', '10', '--seed', '1',
                     '--kind', 'colour', '--storage', 'mcap', '--start', '3']) == 0
    assert 'wrote 10 fingerprints (rgb_hist_5x5x5)' in capsys.readouterr().out
    assert _contents(out)[0][0] == 3
    assert bag.main(['info', str(out)]) == 0
    assert '/place_fingerprint  std_msgs/msg/Float32MultiArray  10' in capsys.readouterr().out
    assert bag.main(['synth', '--out', str(out)]) == 2
    assert 'exists' in capsys.readouterr().err
    assert bag.main(['info', str(tmp_path / 'nope')]) == 2



def test_cli_synth_and_info_say_one_fingerprint_and_message(tmp_path, capsys):
    # before: "wrote 1 fingerprints" and "1 messages"
    out = tmp_path / 'one'
    assert bag.main(['synth', '--out', str(out), '--length', '1', '--seed', '1',
                     '--no-true-place']) == 0
    assert capsys.readouterr().out == f'wrote 1 fingerprint (sonar_radius) to {out}\n'
    assert bag.main(['info', str(out)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == '1 message, 0.000 s'


def test_topic_matches():
    assert bag.topic_matches('/place_fingerprint', 'place_fingerprint')
    assert bag.topic_matches('/robot1/place_fingerprint', 'place_fingerprint')
    assert not bag.topic_matches('/my_place_fingerprint', 'place_fingerprint')
    assert bag.topic_matches('/r/traversal/true_place', 'traversal/true_place')


def _replay(path, expect, diagnostics=None, namespace=None, truth=True, arrivals=None,
            **params):
    """Replay ``path``; ``diagnostics``, a list, gets the traversal's /diagnostics values.

    The traversal and the subscriber are in ``namespace``, if given. ``truth``: the bag
    has a true place per fingerprint (waited for too). ``arrivals``, a list, gets the
    monotonic time each fingerprint arrived.
    """
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ns = {} if namespace is None else {'namespace': namespace}
    node = rclpy.create_node('h5_bag_test', context=ctx, **ns)
    fps, places = [], []
    if diagnostics is not None:
        from diagnostic_msgs.msg import DiagnosticArray
        node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda a: diagnostics.extend(
                {kv.key: kv.value for kv in st.values} for st in a.status
                if st.name.startswith('traversal')), conv.diagnostics_qos())

    def on_fingerprint(m):
        fps.append(conv.fingerprint_from_msg(m))
        if arrivals is not None:
            arrivals.append(time.monotonic())

    node.create_subscription(Float32MultiArray, 'place_fingerprint', on_fingerprint,
                             conv.fingerprint_qos())
    node.create_subscription(Int32, 'traversal/true_place', lambda m: places.append(m.data),
                             conv.event_qos())
    tr = Traversal(context=ctx, parameter_overrides=[
        Parameter('mode', value='bag'), Parameter('bag_path', value=str(path)),
        Parameter('start_delay', value=0.3)] + [Parameter(k, value=v) for k, v in params.items()],
        **ns)
    ex.add_node(node)
    ex.add_node(tr)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 20 and not tr.finished:
            ex.spin_once(timeout_sec=0.01)
        t_done = time.monotonic()
        end = time.monotonic() + 10
        while time.monotonic() < end and (len(fps) < expect or truth and len(places) < expect):
            ex.spin_once(timeout_sec=0.01)
        for _ in range(20):  # anything beyond the expected count would show up now
            ex.spin_once(timeout_sec=0.01)
        return places, fps, tr, t_done - t0
    finally:
        ex.shutdown()
        tr.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.ros
@pytest.mark.parametrize('storage', bag.STORAGES)
def test_replay_publishes_all_fingerprints_in_order(tmp_path, storage):
    out = tmp_path / 'walk'
    bag.synth_bag(out, length=300, kind='both', seed=9, storage=storage, period=0.01)
    want_places, want_fps = _contents(out)
    places, fps, tr, _ = _replay(out, 300, playback_rate=0.0)
    assert tr.finished
    assert places == want_places
    assert len(fps) == 300
    assert all(a[0] == b[0] and np.array_equal(a[1], b[1]) for a, b in zip(fps, want_fps))


@pytest.mark.ros
def test_replay_publishes_visits_on_diagnostics(tmp_path):
    # before: bag mode only counted visits internally; demo_client read -1
    out = tmp_path / 'walk'
    bag.synth_bag(out, length=7, kind='sonar', seed=3, period=0.01)
    diags = []
    places, _, tr, _ = _replay(out, 7, diagnostics=diags, playback_rate=0.0)
    assert len(places) == 7
    final = [d for d in diags if d.get('finished') == 'True']
    assert final and final[-1]['visits'] == '7'


@pytest.mark.ros
@pytest.mark.parametrize('truth', [True, False])
def test_the_finished_replay_says_what_it_sent(tmp_path, capfd, truth):
    # before: "replayed 10 messages, 0 visits" for a bag without true places, whose
    # visits are counted from them
    out = tmp_path / 'walk'
    bag.synth_bag(out, length=5, kind='sonar', seed=3, period=0.01, true_place=truth)
    capfd.readouterr()
    _, fps, tr, _ = _replay(out, 5, truth=truth, playback_rate=0.0)
    assert tr.finished and len(fps) == 5
    line = next(ln for ln in capfd.readouterr().err.splitlines()
                if 'traversal finished' in ln)
    head = ('traversal finished: replayed 10 messages (5 place_fingerprint, 5 '
            'traversal/true_place) in ' if truth else
            'traversal finished: replayed 5 messages (5 place_fingerprint) in ')
    tail = (' s, 5 visits' if truth else
            ' s, no visits counted (no traversal/true_place in the bag)')
    rest = line.split('[traversal]: ', 1)[1]
    assert rest.startswith(head) and rest.endswith(tail), line


@pytest.mark.ros
@pytest.mark.parametrize('rate', [0.5, 1.0, 2.0])
def test_replay_at_recorded_speed(tmp_path, rate):
    out = tmp_path / 'slow'
    bag.synth_bag(out, length=6, kind='sonar', seed=1, storage='mcap', period=0.2)
    arrivals = []
    places, fps, _, elapsed = _replay(out / 'slow.mcap', 6, arrivals=arrivals,
                                      playback_rate=rate)
    assert len(fps) == 6 and len(places) == 6
    assert elapsed >= 1.0 / rate  # 1.0 s of bag, plus start_delay
    gaps = np.diff(arrivals)      # 0.2 s of bag between fingerprints
    assert np.allclose(gaps, 0.2 / rate, atol=0.05), gaps


class _SlowReader:
    """A reliable keep-all place_fingerprint reader (the mapper's QoS), 0.5 ms a message."""

    def __init__(self, node):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        self.values = []
        node.create_subscription(
            Float32MultiArray, 'place_fingerprint', self._take,
            QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE))

    def _take(self, msg):
        self.values.append(float(msg.data[0]))
        time.sleep(0.0005)


@pytest.fixture(scope='module')
def bag_8000(tmp_path_factory):
    """8000 sonar fingerprints 10 ms apart, no true places: value i + 1 at visit i."""
    from rosbags.rosbag2 import Writer
    out = tmp_path_factory.mktemp('b8000') / 'b8000'
    ts = bag._typestore()
    F = ts.types['std_msgs/msg/Float32MultiArray']
    L = ts.types['std_msgs/msg/MultiArrayLayout']
    D = ts.types['std_msgs/msg/MultiArrayDimension']
    with Writer(out, version=9) as writer:
        conn = writer.add_connection('/place_fingerprint', F.__msgtype__, typestore=ts)
        for i in range(8000):
            msg = F(layout=L(dim=[D(label='sonar_radius', size=1, stride=1)], data_offset=0),
                    data=np.array([i + 1.0], dtype=np.float32))
            writer.write(conn, (i + 1) * 10_000_000, bytes(ts.serialize_cdr(msg, F.__msgtype__)))
    return out


@pytest.mark.ros
@pytest.mark.timeout(150)
@pytest.mark.parametrize('rate', [0.0, 1000.0])
def test_a_fast_replay_loses_nothing_at_a_slow_reliable_reader(bag_8000, rate):
    # before: 50 messages a tick at rate 0, everything due at once at 1000x, and no regard
    # for acknowledgements: once the reader's queue was full (5000 here) the writer's keep
    # last 1000 overwrote what it had not acknowledged; about 5000 of 8000 arrived.
    # The traversal is a process of its own, as the mapper is (in one process Fast DDS
    # delivers without acknowledgements and does not resend what a full reader refused).
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('h5_slow_reader', context=ctx)
    ex.add_node(node)
    reader = _SlowReader(node)
    proc = subprocess.Popen([sys.executable, '-m', 'topomap_ros.nodes.traversal', '--ros-args',
                             '-p', 'mode:=bag', '-p', f'bag_path:={bag_8000}',
                             '-p', f'playback_rate:={rate}', '-p', 'start_delay:=0.3',
                             '-p', 'exit_when_done:=true', '-p', 'drain_time:=0.0'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        spin_out(ex, proc, reader.values, 120)    # and whatever is still queued, then strays
    finally:
        err = reap(proc)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert proc.returncode == 0, err
    assert 'replayed 8000 messages' in err and 'not acknowledged' not in err, err
    assert reader.values == [i + 1.0 for i in range(8000)]


_STOPPED_READER = """
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float32MultiArray
rclpy.init()
node = rclpy.create_node('h5_stopped_reader')
node.create_subscription(Float32MultiArray, 'place_fingerprint', lambda m: None, QoSProfile(
    history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE))
rclpy.spin(node)
"""


@pytest.mark.ros
def test_a_reader_that_never_acknowledges_is_counted_and_not_waited_for(bag_8000,
                                                                        monkeypatch):
    # a stopped (or dead, not yet timed out) reader: the replay must not hang on it
    import signal
    stopped = subprocess.Popen([sys.executable, '-c', _STOPPED_READER])
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('h5_live_reader', context=ctx)
    live = []
    node.create_subscription(Float32MultiArray, 'place_fingerprint',
                             lambda m: live.append(float(m.data[0])), conv.fingerprint_qos())
    # the stopped reader's process is up before the replay's start_delay begins to run: on
    # a loaded machine it took longer than the delay, and the replay started without it
    probe = node.create_publisher(Float32MultiArray, 'place_fingerprint', conv.fingerprint_qos())
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and probe.get_subscription_count() < 2:
        time.sleep(0.05)                  # discovery runs on the middleware's threads
    assert probe.get_subscription_count() == 2
    node.destroy_publisher(probe)
    tr = Traversal(context=ctx, parameter_overrides=[
        Parameter('mode', value='bag'), Parameter('bag_path', value=str(bag_8000)),
        Parameter('start_delay', value=1.0), Parameter('playback_rate', value=0.0),
        Parameter('ack_timeout', value=1.0)])
    ex.add_node(node)
    ex.add_node(tr)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and tr._readers('place_fingerprint') < 2:
            ex.spin_once(timeout_sec=0.01)
        assert tr._readers('place_fingerprint') == 2   # both matched, nothing sent yet
        assert not tr._started
        stopped.send_signal(signal.SIGSTOP)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 90 and not (tr.finished and 8000.0 in live):
            ex.spin_once(timeout_sec=0.01)
        took = time.monotonic() - t0
    finally:
        stopped.kill()
        stopped.wait()
        ex.shutdown()
        tr.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    # 3-6 s here; 21 s on a machine loaded with four busy processes; a wait for the stopped
    # reader never ends
    assert tr.finished and took < 60, took
    assert tr.diag.problems('unacknowledged') == 1
    # ack_timeout was taken (before: a fixed 10 s, and "acknowledged nothing")
    assert 'not acknowledged the last 1000 messages within 1 s' in tr.diag._last_message, \
        tr.diag._last_message
    assert live[-1] == 8000.0             # the replay went on to the end


def _record_a_fingerprint_traversal(length, record_args):
    """``bag record RECORD_ARGS`` while a fingerprints-mode traversal of ``length`` runs.

    Returns the record's CompletedProcess, the traversal's Popen and its stderr.
    """
    tr = subprocess.Popen([str(BIN / 'traversal'), '--ros-args', '-p', 'mode:=fingerprints',
                           '-p', f'length:={length}', '-p', 'rate:=50.0', '-p', 'kind:=sonar',
                           '-p', 'seed:=7', '-p', 'start_delay:=0.5'],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        rec = subprocess.run([sys.executable, '-m', 'topomap_ros.bag', 'record', *record_args],
                             capture_output=True, text=True, timeout=60)
    finally:
        tr.terminate()
        _, tr_err = tr.communicate(timeout=10)
    return rec, tr, tr_err


# 15 of 15 visits into mcap; 10 of 40: the drain waits for messages in flight, and those
# sent after the 10th fingerprint (the walk goes on at 50 visits/s) are not written, so
# truth and fingerprints still pair up
@pytest.mark.ros
@pytest.mark.parametrize('length, count, extra', [(15, 15, ['--storage', 'mcap']),
                                                  (40, 10, ['--drain', '1.0'])])
def test_record_live_topics_keeps_truth_and_fingerprints_in_step(tmp_path, length, count,
                                                                 extra):
    out = tmp_path / 'rec'
    rec, tr, tr_err = _record_a_fingerprint_traversal(
        length, ['--out', str(out), '--topics', 'place_fingerprint', 'traversal/true_place',
                 '--count', str(count), '--duration', '30', *extra])
    assert rec.returncode == 0, rec.stderr
    assert f'/place_fingerprint: {count}' in rec.stdout
    assert tr.returncode == 0 and 'Traceback' not in tr_err   # done, or stopped: exit 0
    places, fps = _contents(out)
    assert len(fps) == count and len(places) == count
    sonar = wean_hall.sonar_recordings()
    assert all(np.min(np.abs(sonar[p] - fp[0])) < 1e-6 for p, (_, fp) in zip(places, fps))


@pytest.mark.ros
def test_record_sensors_then_replay_through_the_detector(tmp_path):
    """Record a sensor-mode traversal's scans and panoramas, replay them into a detector."""
    from topomap_ros.nodes.place_detector import PlaceDetector

    out = tmp_path / 'sensors'
    length, per_visit = 6, 5
    tr = subprocess.Popen([str(BIN / 'traversal'), '--ros-args', '-p', f'length:={length}',
                           '-p', 'rate:=100.0', '-p', 'seed:=11', '-p', 'start_delay:=0.8',
                           # exact counts below: the lossless profile, not the best-effort default
                           '-p', 'sensor_qos:=reliable'],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        rec = subprocess.run([sys.executable, '-m', 'topomap_ros.bag', 'record', '--out',
                              str(out), '--topics', 'sonar/scan', 'camera/panorama',
                              'traversal/true_place', '--count',
                              str(length * per_visit + 3), '--duration', '30'],
                             capture_output=True, text=True, timeout=60)
    finally:
        tr.terminate()
        tr.communicate(timeout=10)
    assert rec.returncode == 0, rec.stderr
    info = bag.bag_info(out)['topics']
    assert info['/sonar/scan']['count'] == length * per_visit + 3
    assert info['/camera/panorama']['count'] == length
    assert info['/traversal/true_place']['count'] == length

    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('h5_replay_test', context=ctx)
    fps, places = [], []
    node.create_subscription(Float32MultiArray, 'place_fingerprint',
                             lambda m: fps.append(conv.fingerprint_from_msg(m)),
                             conv.fingerprint_qos())
    node.create_subscription(Int32, 'traversal/true_place', lambda m: places.append(m.data),
                             conv.event_qos())
    # reliable both ways, as recorded: best effort (depth 5) drops scans on a busy machine
    det = PlaceDetector(context=ctx, parameter_overrides=[
        Parameter('kind', value='both'), Parameter('sensor_qos', value='reliable')])
    rp = Traversal(context=ctx, parameter_overrides=[
        Parameter('mode', value='bag'), Parameter('bag_path', value=str(out)),
        Parameter('playback_rate', value=4.0), Parameter('start_delay', value=0.3),
        Parameter('sensor_qos', value='reliable')])
    for n in (node, det, rp):
        ex.add_node(n)
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (rp.finished and len(fps) >= length):
            ex.spin_once(timeout_sec=0.01)
    finally:
        ex.shutdown()
        for n in (rp, det, node):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert len(places) == length and len(fps) == length
    sonar, colour = wean_hall.sonar_recordings(), wean_hall.colour_fingerprints()
    for p, (_, fp) in zip(places, fps):
        assert np.min(np.abs(sonar[p] - fp[0])) < 0.02
        assert np.min(np.abs(colour[p] - fp[1:]).max(axis=1)) < 1e-6


@pytest.mark.ros
def test_record_sigterm_closes_the_bag(tmp_path):
    import signal
    import threading

    out = tmp_path / 'term'
    rec = subprocess.Popen([sys.executable, '-m', 'topomap_ros.bag', 'record', '--out',
                            str(out), '--topics', 'place_fingerprint'],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(rec.stderr), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60  # slow start-up on a loaded machine
        while not any('recording' in x for x in lines) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert any('recording' in x for x in lines), ''.join(lines)
        rec.send_signal(signal.SIGTERM)
        rec.wait(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
    reader.join(timeout=2)
    assert rec.returncode == 0, ''.join(lines)
    assert 'Traceback' not in ''.join(lines)
    assert bag.bag_info(out)['messages'] == 0  # closed properly: metadata.yaml written


@pytest.mark.parametrize('argv', [['synth', '--out', 'x', '--length', 'nope'], [],
                                  ['no-such-command']])
def test_usage_errors_are_one_line_and_exit_2(argv, tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'topomap_ros.bag', *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('topomap_ros.bag: error: '), lines


def _bad_bag(out, records):
    """A bag of (topic, msgtype, raw CDR bytes) records, 10 ms apart."""
    from rosbags.rosbag2 import Writer
    writer = Writer(out, version=9, storage_plugin=bag._storage_plugin('sqlite3'))
    ts = bag._typestore()
    conns = {}
    with writer:
        for i, (topic, msgtype, raw) in enumerate(records):
            if (topic, msgtype) not in conns:
                conns[topic, msgtype] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conns[topic, msgtype], (i + 1) * 10_000_000, raw)


@pytest.mark.ros
def test_replay_refuses_a_topic_of_another_type_and_skips_undecodable_records(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    wrong = tmp_path / 'wrong'        # before: "replayed 3 messages" nobody could read
    _bad_bag(wrong, [('/place_fingerprint', 'std_msgs/msg/String',
                      bytes(serialize_message(String(data='x'))))] * 3)
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(InputError, match='holds std_msgs/msg/String, expected '
                                             'std_msgs/msg/Float32MultiArray'):
            Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='bag'), Parameter('bag_path', value=str(wrong))])
    finally:
        rclpy.try_shutdown(context=ctx)
    good = bytes(serialize_message(conv.fingerprint_to_msg('sonar_radius', [1.25])))
    mixed = tmp_path / 'mixed'        # before: raw decoding errors in every subscriber
    _bad_bag(mixed, [('/place_fingerprint', 'std_msgs/msg/Float32MultiArray', raw)
                     for raw in (good, good[:9], good, good[:-6], good)])
    _, fps, tr, _ = _replay(mixed, 3, playback_rate=0.0)
    assert len(fps) == 3 and all(np.array_equal(x, [1.25]) for _, x in fps)
    assert tr.diag.problems('undecodable_message') == 2
    broken = tmp_path / 'broken'      # before: "has none of the topics"
    _bad_bag(broken, [('/place_fingerprint', 'std_msgs/msg/Float32MultiArray', good[:6])] * 3)
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(InputError, match=r'none of its 3 message\(s\) on '
                                             r'/place_fingerprint can be decoded'):
            Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='bag'), Parameter('bag_path', value=str(broken))])
    finally:
        rclpy.try_shutdown(context=ctx)
    empty = tmp_path / 'empty'        # before: "has none of the topics" (it has one)
    from rosbags.rosbag2 import Writer
    with Writer(empty, version=9, storage_plugin=bag._storage_plugin('sqlite3')) as writer:
        writer.add_connection('/place_fingerprint', 'std_msgs/msg/Float32MultiArray',
                              typestore=bag._typestore())
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(InputError, match='has no messages on /place_fingerprint'):
            Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='bag'), Parameter('bag_path', value=str(empty))])
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.ros
def test_a_sensor_bag_waits_for_a_scan_reader(tmp_path):
    # before: it waited for a reader of camera/panorama (the first topic by name)
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import LaserScan
    scan = bytes(serialize_message(conv.scan_to_msg([1.0] * 72, 0.0, 2 * np.pi / 72)))
    image = bytes(serialize_message(conv.image_to_msg(np.zeros((4, 8, 3), np.uint8))))
    out = tmp_path / 'sensors'
    _bad_bag(out, [('/sonar/scan', 'sensor_msgs/msg/LaserScan', scan),
                   ('/camera/panorama', 'sensor_msgs/msg/Image', image),
                   ('/sonar/scan', 'sensor_msgs/msg/LaserScan', scan)])
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('h5_scan_reader', context=ctx)
    scans = []
    node.create_subscription(LaserScan, 'sonar/scan', scans.append,
                             conv.sensor_qos(reliable=True))
    tr = Traversal(context=ctx, parameter_overrides=[
        Parameter('mode', value='bag'), Parameter('bag_path', value=str(out)),
        Parameter('start_delay', value=0.2), Parameter('playback_rate', value=0.0),
        Parameter('sensor_qos', value='reliable')])
    ex.add_node(node)
    ex.add_node(tr)
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not (tr.finished and len(scans) == 2):
            ex.spin_once(timeout_sec=0.01)
    finally:
        ex.shutdown()
        tr.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert tr.finished and len(scans) == 2


def _traversal_refuses(path, *ros_args):
    """The one stderr line of a bag-mode traversal that must exit 2 at start-up."""
    # if it does start, it replays at once and exits
    proc = subprocess.run([sys.executable, '-m', 'topomap_ros.nodes.traversal', '--ros-args',
                           '-p', 'mode:=bag', '-p', f'bag_path:={path}',
                           '-p', 'wait_for_subscribers:=false', '-p', 'exit_when_done:=true',
                           '-p', 'drain_time:=0.0', *ros_args],
                          capture_output=True, text=True, timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    return lines[0]


def _fingerprint_record(kind, values, topic='/place_fingerprint'):
    from rclpy.serialization import serialize_message
    return (topic, 'std_msgs/msg/Float32MultiArray',
            bytes(serialize_message(conv.fingerprint_to_msg(kind, values))))


@pytest.mark.ros
def test_replay_refuses_fingerprints_of_mixed_kinds(tmp_path):
    # before: replayed without complaint; the mapper dropped the other kind
    mixed = tmp_path / 'mixed'
    _bad_bag(mixed, [_fingerprint_record('sonar_radius', [1.0 + i]) if i % 2 == 0 else
                     _fingerprint_record('rgb_hist_5x5x5', [0.008] * 125) for i in range(6)])
    line = _traversal_refuses(mixed)
    assert 'mixes fingerprints sonar_radius (1 values) and rgb_hist_5x5x5 (125 values)' in line
    lengths = tmp_path / 'lengths'    # one kind, two lengths: the mapper drops one too
    _bad_bag(lengths, [_fingerprint_record('sonar_radius', [1.0]),
                       _fingerprint_record('sonar_radius', [1.0, 2.0])])
    assert 'sonar_radius (1 values) and sonar_radius (2 values)' in _traversal_refuses(lengths)


@pytest.mark.ros
def test_replay_of_two_robots_needs_a_namespace_to_choose_one(tmp_path):
    # before: both robots' fingerprints were replayed interleaved on one topic
    two = tmp_path / 'two'
    _bad_bag(two, [_fingerprint_record('sonar_radius', [float(i + r)],
                                       topic=f'/robot{r // 100 + 1}/place_fingerprint')
                   for i in range(4) for r in (0, 100)])
    line = _traversal_refuses(two)
    assert '/robot1/place_fingerprint, /robot2/place_fingerprint' in line
    assert 'merged on /place_fingerprint' in line
    _, fps, tr, _ = _replay(two, 4, namespace='/robot2', truth=False, playback_rate=0.0)
    assert tr.finished and [float(x[0]) for _, x in fps] == [100.0, 101.0, 102.0, 103.0]
    one = tmp_path / 'one'            # one robot's bag replays in any namespace, as before
    _bad_bag(one, [_fingerprint_record('sonar_radius', [float(i)],
                                       topic='/robot1/place_fingerprint') for i in range(3)])
    _, fps, _, _ = _replay(one, 3, truth=False, playback_rate=0.0)
    assert [float(x[0]) for _, x in fps] == [0.0, 1.0, 2.0]


@pytest.mark.ros
def test_sigint_inside_the_decoder_is_an_interrupt_not_a_bad_record(tmp_path, monkeypatch):
    # a real SIGINT while deserialize_message builds a message: pybind11 hands the
    # KeyboardInterrupt back as a TypeError; before, it was counted as an undecodable
    # record and the rest of the bag loaded
    import os
    import signal
    from std_msgs.msg import MultiArrayLayout
    out = tmp_path / 'walk'
    bag.synth_bag(out, length=50, kind='both', seed=1, period=0.01)
    built = [0]
    init = MultiArrayLayout.__init__

    def interrupted_init(self, *args, **kwargs):
        built[0] += 1
        if built[0] == 5:
            os.kill(os.getpid(), signal.SIGINT)
        init(self, *args, **kwargs)

    monkeypatch.setattr(MultiArrayLayout, '__init__', interrupted_init)
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(KeyboardInterrupt):
            Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='bag'), Parameter('bag_path', value=str(out))])
        assert built[0] == 5              # it stopped loading there
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture(scope='module')
def long_bag(tmp_path_factory):
    """A bag that takes the traversal seconds to load (300 000 messages)."""
    out = tmp_path_factory.mktemp('long') / 'long'
    bag.synth_bag(out, length=150_000, kind='sonar', seed=1, storage='mcap', period=0.001)
    return out


# The traversal with read_bag counting what it yields: the count is written at exit and a
# mark file once the first 1000 messages are out (the load is under way, far from its end).
_COUNTED_TRAVERSAL = """
import atexit, sys
import topomap_ros.bag as bag
count_file, mark = sys.argv[1:3]
sys.argv = ['traversal'] + sys.argv[3:]
real, yielded = bag.read_bag, [0]
atexit.register(lambda: open(count_file, 'w').write(str(yielded[0])))

def counted(*args, **kwargs):
    for m in real(*args, **kwargs):
        yielded[0] += 1
        if yielded[0] == 1000:
            open(mark, 'w').close()
        yield m

bag.read_bag = counted
from topomap_ros.nodes.traversal import main
sys.exit(main())
"""


@pytest.mark.ros
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_a_signal_while_the_bag_loads_ends_it_at_once(long_bag, sig, tmp_path):
    # before: SIGINT inside the decoder was counted as an undecodable record and the
    # rest of the bag loaded; SIGTERM loaded it all before exiting
    import signal
    count, mark = tmp_path / 'count', tmp_path / 'loading'
    proc = subprocess.Popen([sys.executable, '-c', _COUNTED_TRAVERSAL, str(count), str(mark),
                             '--ros-args', '-p', 'mode:=bag', '-p', f'bag_path:={long_bag}'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None and not mark.exists():
            time.sleep(0.01)
        assert mark.exists(), proc.communicate()
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'cannot be decoded' not in err, err
    assert 'bag mode' not in err, err
    # it stopped loading at once: counted in messages, not seconds (a loaded machine
    # is slower to exit, and to load the rest too). The signal came 1000 messages in;
    # the rest is seconds of loading.
    total = bag.bag_info(long_bag)['messages']
    assert int(count.read_text()) < total // 2, (count.read_text(), total)


# --------------------------------------------------------------------------- bad input

def _cli(argv, capsys):
    """(exit code, stderr lines) of ``bag.main(argv)``, in-process (argparse exits)."""
    try:
        rc = bag.main(argv)
    except SystemExit as stop:
        rc = stop.code
    except KeyboardInterrupt:             # would end the whole pytest session
        pytest.fail('KeyboardInterrupt escaped bag.main()')
    return rc, capsys.readouterr().err.strip().splitlines()


def _left_behind(folder):
    """Everything under ``folder``, hidden staging folders included."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob('*'))


@pytest.mark.parametrize('argv, word', [
    # before: ValueError tracebacks (numpy's seed, NaN timestamps, SQLite overflow)
    (['synth', '--seed', '-1'], 'seed'),
    (['synth', '--period', 'inf'], 'period'),
    (['synth', '--period', '1e10'], 'period'),
    (['synth', '--length', str(10**20)], 'length'),
    # before: accepted (a random start; a bag in scrambled order)
    (['synth', '--start', '-2'], 'start'),
    (['synth', '--period', '1e-7'], 'period'),
    # before: accepted, recorded nothing (count), or never stopped (drain)
    (['record', '--count', '-3', '--duration', '0.2'], 'count'),
    (['record', '--duration', 'inf'], 'duration'),
    (['record', '--count', '1', '--drain', 'nan', '--duration', '0.2'], 'drain'),
    (['record', '--count', '1', '--drain', '-1', '--duration', '0.2'], 'drain'),
])
@pytest.mark.timeout(60)                  # backstop: before, --duration inf never ended
def test_cli_bad_numbers_are_one_line_exit_2_and_leave_nothing(tmp_path, capsys, argv, word):
    rc, err = _cli([argv[0], '--out', str(tmp_path / 'b'), *argv[1:]], capsys)
    assert rc == 2
    assert len(err) == 1 and err[0].startswith('topomap_ros.bag: error: ') and word in err[0]
    assert _left_behind(tmp_path) == []


@pytest.mark.parametrize('command', [['synth'], ['record', '--duration', '0.2']])
def test_cli_out_dash_is_refused_not_a_bag_named_dash(tmp_path, capsys, monkeypatch, command):
    # was: a bag directory named '-' (standard output cannot hold a bag)
    monkeypatch.chdir(tmp_path)
    rc, err = _cli([command[0], '--out', '-', *command[1:]], capsys)
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith("topomap_ros.bag: error: argument --out: '-' would be standard "
                             "output"), err
    assert _left_behind(tmp_path) == []


def test_synth_api_refuses_bad_numbers_before_writing(tmp_path):
    out = tmp_path / 'b'
    for kwargs, word in [({'seed': -1}, 'seed'), ({'seed': 1.5}, 'seed'),
                         ({'period': float('inf')}, 'period'),
                         ({'period': float('nan')}, 'period'), ({'period': 1e10}, 'period'),
                         ({'period': 'x'}, 'period'), ({'period': 1e-6}, 'period'),
                         ({'length': 2.7}, 'length'), ({'length': True}, 'length'),
                         ({'length': 10**7}, 'length'), ({'start': 3.0}, 'start'),
                         ({'start': -1}, 'start'), ({'kind': 3}, 'kind')]:
        with pytest.raises(InputError, match=word):
            bag.synth_bag(out, length=kwargs.pop('length', 3), **kwargs)
    assert _left_behind(tmp_path) == []
    # the largest period that fits: the last fingerprint at the largest int64 timestamp
    longest = (2**63 - 1 - bag._EPOCH_NS - 1000) * 1e-9
    bag.synth_bag(out, length=2, seed=1, period=longest * (1 - 1e-12))
    assert len(list(bag.read_bag(out))) == 4
    assert bag.synth_bag(tmp_path / 'fresh', length=3).shape == (3, 2)  # seed None: entropy


@pytest.mark.parametrize('storage', bag.STORAGES)
def test_synth_short_periods_keep_the_order_on_read_back(tmp_path, storage):
    # before: at 1e-7 s every true_place came before any fingerprint; now refused, and
    # the shortest periods accepted read back as written
    with pytest.raises(InputError, match=r'period must be more than 1e-06'):
        bag.synth_bag(tmp_path / 'a', length=5, period=1e-7, storage=storage)
    with pytest.raises(InputError, match=r'period must be more than 1e-06'):
        bag.synth_bag(tmp_path / 'a', length=5, period=1e-6, storage=storage)  # a tie
    walk = bag.synth_bag(tmp_path / 'b', length=40, seed=3, period=1.001e-6, storage=storage)
    msgs = list(bag.read_bag(tmp_path / 'b'))
    assert [bag.topic_matches(m.topic, 'traversal/true_place') for m in msgs] == \
        [True, False] * 40
    stamps = [m.timestamp for m in msgs]
    assert all(a < b for a, b in zip(stamps, stamps[1:]))
    assert _contents(tmp_path / 'b')[0] == walk[:, 0].tolist()
    # without true_place only the nanosecond grid limits the period
    bag.synth_bag(tmp_path / 'c', length=40, seed=3, period=1e-7, storage=storage,
                  true_place=False)
    stamps = [m.timestamp for m in bag.read_bag(tmp_path / 'c')]
    assert len(stamps) == 40 and all(b - a == 100 for a, b in zip(stamps, stamps[1:]))
    with pytest.raises(InputError, match='at least 1e-09'):
        bag.synth_bag(tmp_path / 'd', length=5, period=1e-10, true_place=False)


@pytest.mark.parametrize('error', [OSError(28, 'No space left on device'),
                                   sqlite3.OperationalError('database or disk is full')])
def test_a_failed_synth_leaves_no_half_written_bag(tmp_path, capsys, monkeypatch, error):
    from rosbags.rosbag2 import Writer
    real_write = Writer.write
    written = []

    def write(self, *args):
        if len(written) == 7:
            raise error
        written.append(1)
        real_write(self, *args)

    monkeypatch.setattr(Writer, 'write', write)
    out = tmp_path / 'full'
    rc, err = _cli(['synth', '--out', str(out), '--length', '10'], capsys)
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith(f"topomap_ros.bag: error: cannot write bag '{out}': ")
    assert ('No space left' in err[0]) or ('disk is full' in err[0])
    assert _left_behind(tmp_path) == []   # before: full/full.db3 and no metadata.yaml
    monkeypatch.setattr(Writer, 'write', real_write)
    assert bag.main(['synth', '--out', str(out), '--length', '10']) == 0  # not "exists"
    assert bag.bag_info(out)['messages'] == 20


def test_an_interrupted_synth_leaves_nothing(tmp_path, capsys, monkeypatch):
    from rosbags.rosbag2 import Writer

    def write(self, *args):
        raise KeyboardInterrupt

    monkeypatch.setattr(Writer, 'write', write)
    rc, err = _cli(['synth', '--out', str(tmp_path / 'x' / 'b'), '--length', '5'], capsys)
    assert rc == 130 and err == ['topomap_ros.bag: interrupted']
    assert _left_behind(tmp_path) == []   # the parent folder made for it too


@pytest.mark.parametrize('command', ['synth', 'record'])
def test_unwritable_out_is_one_line_exit_2(tmp_path, capsys, command):
    (tmp_path / 'file').write_text('x')
    targets = [tmp_path / 'file' / 'b', tmp_path / 'file' / 'deeper' / 'b']
    if Path('/proc/self').is_dir():
        targets.append(Path('/proc/b'))       # cannot be made, even by root
    for out in targets:
        extra = ['--length', '3'] if command == 'synth' else ['--duration', '0.2']
        rc, err = _cli([command, '--out', str(out), *extra], capsys)
        assert rc == 2 and len(err) == 1, err
        assert err[0].startswith(f"topomap_ros.bag: error: cannot write bag '{out}': ")
    assert _left_behind(tmp_path) == ['file']


def test_info_refuses_metadata_with_bad_numbers(tmp_path):
    import shutil
    bag.synth_bag(tmp_path / 'good', length=3, seed=1)
    text = (tmp_path / 'good' / 'metadata.yaml').read_text()
    cases = {'count': text.replace('message_count: 6', 'message_count: abc'),
             'negative': text.replace('message_count: 3', 'message_count: -5', 1),
             'duration': text.replace('nanoseconds: 500001000', 'nanoseconds: abc', 1),
             'infinite': text.replace('nanoseconds: 500001000', 'nanoseconds: 1e400', 1)}
    for name, meta in cases.items():
        shutil.copytree(tmp_path / 'good', tmp_path / name)
        (tmp_path / name / 'metadata.yaml').write_text(meta)
    (tmp_path / 'binary').mkdir()
    (tmp_path / 'binary' / 'metadata.yaml').write_bytes(text.encode() + b'\xff\xfe')
    for name in [*cases, 'binary']:       # before: ValueError, TypeError tracebacks
        where = re.escape(str(tmp_path / name))
        with pytest.raises(InputError, match=f"^cannot read bag '{where}': ") as e:
            bag.bag_info(tmp_path / name)
        assert '\n' not in str(e.value)


@pytest.mark.parametrize('length', [2**62, 5])
def test_read_bag_of_a_damaged_mcap_is_an_input_error(tmp_path, length):
    import struct
    out = tmp_path / 'm'
    bag.synth_bag(out, length=50, seed=1, storage='mcap')
    f = out / 'm.mcap'
    data = bytearray(f.read_bytes())

    def skip_to(opcode, off):             # MCAP records: opcode u8, length u64, content
        while data[off] != opcode:
            off += 9 + struct.unpack_from('<Q', data, off + 1)[0]
        return off

    chunk = skip_to(0x06, 8) + 9          # after the magic: the first chunk's content
    compression = struct.unpack_from('<I', data, chunk + 28)[0]
    assert compression == 0               # uncompressed: its records follow as they are
    message = skip_to(0x05, chunk + 32 + 8)
    # beyond the file (before: ReaderError) or too short for its fields (struct.error)
    struct.pack_into('<Q', data, message + 1, length)
    f.write_bytes(bytes(data))
    with pytest.raises(InputError, match=f"^cannot read bag '{re.escape(str(out))}': "):
        list(bag.read_bag(out))


def _run_cli(argv, cwd, timeout=60):
    return subprocess.run([sys.executable, '-m', 'topomap_ros.bag', *argv], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.ros
@pytest.mark.parametrize('argv, words', [
    # before: RCLError / UnknownROSArgsError tracebacks
    (['--topics', 'bad topic!'], 'bad topic name'),
    (['--topics', ''], 'bad topic name'),
    (['--ros-args', '--bogus'], 'unknown ROS arguments'),
    (['--ros-args', '-r', '__ns:=bad!'], 'bad ROS arguments'),   # rcl warns first
    (['--ros-args', '--enclave', 'x'], 'bad ROS arguments'),     # fails in rclpy.init
])
def test_record_bad_topics_and_ros_args_are_one_line(tmp_path, argv, words):
    proc = _run_cli(['record', '--out', 'r', '--duration', '1', *argv], tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('topomap_ros.bag: error: '), lines
    assert words in lines[0]
    assert _left_behind(tmp_path) == []


@pytest.mark.ros
def test_record_a_topic_given_twice_once(tmp_path):
    proc = _run_cli(['record', '--out', 'r', '--duration', '0.3', '--topics',
                     'place_fingerprint', '/place_fingerprint', 'place_fingerprint'], tmp_path)
    assert proc.returncode == 0, proc.stderr      # before: a WriterError traceback
    assert proc.stdout.splitlines() == ['/place_fingerprint: 0']
    assert list(bag.bag_info(tmp_path / 'r')['topics']) == ['/place_fingerprint']


@pytest.mark.ros
def test_the_recorder_executor_on_a_context_a_signal_shut_down_fails_quietly(monkeypatch):
    # the flaky half of the test below: a signal shut the context down while the
    # executor was built, and its __del__ printed an AttributeError traceback
    import gc

    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    ex = bag._new_executor(ctx)
    ex.shutdown()
    ctx.shutdown()
    ignored = []
    monkeypatch.setattr(sys, 'unraisablehook', ignored.append)
    with pytest.raises(RCLError):
        bag._new_executor(ctx)
    gc.collect()
    assert ignored == []


@pytest.mark.ros
@pytest.mark.parametrize('sig', ['SIGTERM', 'SIGINT'])
def test_record_interrupted_before_recording_writes_nothing(tmp_path, sig):
    import signal
    # a topic nobody publishes: the recorder waits (5 s) for its type
    rec = subprocess.Popen([sys.executable, '-m', 'topomap_ros.bag', 'record', '--out', 'r',
                            '--topics', 'nobody_publishes_this'], cwd=tmp_path,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while not list(tmp_path.glob('.r.*.partial')) and rec.poll() is None and \
                time.monotonic() < deadline:
            time.sleep(0.02)
        assert rec.poll() is None, rec.communicate()  # before: no staging folder, rc 2
        time.sleep(0.3)
        rec.send_signal(getattr(signal, sig))
        _, err = rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
    # before, also -SIGINT: a KeyboardInterrupt in code that exec() ran from a string
    # (dataclasses, while importing) set CPython's "unhandled KeyboardInterrupt" flag, and
    # it ended the process by SIGINT after main() returned 130; now the recorder's imports
    # are done, with the signals deferred, before the staging folder is made
    assert rec.returncode == 130, err
    assert err.strip().splitlines()[-1] == 'topomap_ros.bag: interrupted', err
    assert 'Traceback' not in err
    assert _left_behind(tmp_path) == []


@pytest.mark.ros
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('at', ['first connection', 'second topic'])
def test_record_interrupted_while_subscribing_writes_nothing(tmp_path, capsys, monkeypatch,
                                                             sig, at):
    # a real signal after the storage file was made, before every topic was subscribed;
    # before: the bag was kept with the topics subscribed so far (here one of two), no
    # "recording" line and exit 0
    import os
    import signal

    from rosbags.rosbag2 import Writer
    owner, name, nth = {'first connection': (Writer, 'add_connection', 1),
                        'second topic': (bag, '_subscription_qos', 2)}[at]
    calls = [0]
    real = getattr(owner, name)

    def signalled(*args, **kwargs):
        calls[0] += 1
        if calls[0] == nth:
            os.kill(os.getpid(), getattr(signal, sig))
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, signalled)
    rc, err = _cli(['record', '--out', str(tmp_path / 'r'), '--topics', 'place_fingerprint',
                    'traversal/true_place'], capsys)
    assert calls[0] >= nth
    assert rc == 130 and err == ['topomap_ros.bag: interrupted'], err
    assert _left_behind(tmp_path) == []


def test_deferred_signals_hold_sigint_and_sigterm_to_the_end_of_the_block():
    import os
    import signal

    from topomap_ros._signals import deferred_signals, sigterm_interrupts
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    got = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
            got.append('still inside')    # not interrupted here
    assert got == ['still inside']
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    with pytest.raises(KeyboardInterrupt):
        with sigterm_interrupts(), deferred_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            got.append('still inside')
    assert got == ['still inside'] * 2
    with deferred_signals():              # nothing came: nothing raised
        pass
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


@pytest.mark.parametrize('argv, module, sig', [
    (['synth', '--out', 'b', '--length', '3', '--seed', '1'], 'numpy', 'SIGINT'),
    (['synth', '--out', 'b', '--length', '3', '--seed', '1'], 'numpy', 'SIGTERM'),
    (['record', '--out', 'b', '--topics', 'place_fingerprint'], 'rclpy', 'SIGINT'),
])
def test_a_signal_during_the_imports_is_an_interruption(tmp_path, argv, module, sig):
    # python -m topomap_ros.bag signalled while it imports (numpy: the module's own
    # imports; rclpy: the recorder's); before: a KeyboardInterrupt traceback and death
    # by SIGINT, or death by SIGTERM
    work = tmp_path / 'work'
    work.mkdir()
    code, out, err = signalled_during_import(
        tmp_path, [sys.executable, '-m', 'topomap_ros.bag', *argv], module, sig, cwd=work)
    assert code == 130, err
    assert err.splitlines() == ['topomap_ros.bag: interrupted'], err
    assert out == '' and _left_behind(work) == []


# --------------------------------------------------------------------------- staging

def test_a_complete_bag_leaves_no_staging_folder(tmp_path):
    bag.synth_bag(tmp_path / 'walk', length=3, seed=1)
    assert _left_behind(tmp_path) == ['walk', 'walk/metadata.yaml', 'walk/walk.db3']


def test_a_staged_bag_with_nothing_written_leaves_nothing(tmp_path):
    with bag._staged_bag(tmp_path / 'x' / 'b') as path:
        assert path.name == 'b' and not path.exists()
    assert _left_behind(tmp_path) == []


def test_a_dangling_symlink_at_out_is_not_replaced(tmp_path):
    out = tmp_path / 'b'
    out.symlink_to(tmp_path / 'nowhere')
    with pytest.raises(InputError, match='exists already'):
        bag.synth_bag(out, length=3, seed=1)
    assert out.is_symlink() and _left_behind(tmp_path) == ['b']


def test_an_out_made_meanwhile_is_kept_and_the_bag_too(tmp_path):
    out = tmp_path / 'b'
    with pytest.raises(InputError, match='cannot move the bag to') as err:
        with bag._staged_bag(out) as path:
            path.mkdir()
            (path / 'data').write_text('bag')
            out.mkdir()                   # someone else's, empty: no rename over it
    assert list(out.iterdir()) == []
    staged = Path(str(err.value).split('it is in ')[1])
    assert (staged / 'data').read_text() == 'bag' and staged.parent.parent == tmp_path


# --------------------------------------------------------------------------- bounds, order

def test_synth_length_bound_is_inclusive(tmp_path):
    # the length is checked first: a bad storage after it shows the length was accepted
    with pytest.raises(InputError, match='storage'):
        bag.synth_bag(tmp_path / 'b', length=bag.MAX_LENGTH, storage='bag1')
    with pytest.raises(InputError, match='length must be at most'):
        bag.synth_bag(tmp_path / 'b', length=bag.MAX_LENGTH + 1, storage='bag1')
    assert _left_behind(tmp_path) == []


def test_synth_periods_are_rounded_to_whole_nanoseconds(tmp_path):
    # 1.005e-6 * 1e9 is 1004.999...: the period is 1005 ns, not truncated to 1004
    bag.synth_bag(tmp_path / 'a', length=4, seed=1, period=1.005e-6)
    stamps = [m.timestamp for m in bag.read_bag(tmp_path / 'a')]
    assert [b - a for a, b in zip(stamps, stamps[1:])] == [1000, 5] * 3 + [1000]
    # the shortest period without true_place: 1 ns
    bag.synth_bag(tmp_path / 'b', length=4, seed=1, period=1e-9, true_place=False)
    stamps = [m.timestamp for m in bag.read_bag(tmp_path / 'b')]
    assert [b - a for a, b in zip(stamps, stamps[1:])] == [1, 1, 1]


def test_read_bag_keeps_every_topic_asked_for_in_time_order(tmp_path):
    bag.synth_bag(tmp_path / 'w', length=5, seed=2)
    every = list(bag.read_bag(tmp_path / 'w'))
    both = list(bag.read_bag(tmp_path / 'w', topics=['place_fingerprint',
                                                     'traversal/true_place']))
    assert both == every and len(every) == 10
    truth = list(bag.read_bag(tmp_path / 'w', topics=['traversal/true_place']))
    assert truth == every[0::2]
    assert list(bag.read_bag(tmp_path / 'w', topics=['current_place'])) == []


def test_info_adds_the_counts_of_one_topic_recorded_with_two_types(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    s = bytes(serialize_message(String(data='x')))
    i = bytes(serialize_message(Int32(data=1)))
    _bad_bag(tmp_path / 'b', [('/x', 'std_msgs/msg/String', s)] * 2 +
             [('/x', 'std_msgs/msg/Int32', i)] * 3)
    info = bag.bag_info(tmp_path / 'b')
    assert info['messages'] == 5 and info['topics']['/x']['count'] == 5


def test_cli_synth_start_0_is_place_0(tmp_path, capsys):
    for seed in ('1', '2', '3'):                 # a random start would differ for some
        out = tmp_path / f'b{seed}'
        assert bag.main(['synth', '--out', str(out), '--length', '3', '--seed', seed,
                         '--start', '0']) == 0
        assert _contents(out)[0][0] == 0


@pytest.mark.ros
def test_record_count_writes_exactly_count_of_the_first_topic(tmp_path):
    out = tmp_path / 'rec'
    rec, _, _ = _record_a_fingerprint_traversal(
        40, ['--out', str(out), '--topics', 'place_fingerprint', '--count', '8',
             '--drain', '0.5', '--duration', '30'])
    assert rec.returncode == 0, rec.stderr
    assert rec.stdout.splitlines() == ['/place_fingerprint: 8']   # more came during drain
    assert bag.bag_info(out)['topics']['/place_fingerprint']['count'] == 8


def test_record_knows_the_compressed_panorama_type():
    # before: looked up in the ROS graph (and refused when no publisher was up yet)
    for name in ('/camera/panorama/compressed', '/robot1/camera/panorama/compressed'):
        assert bag._lookup_type(None, None, name.lstrip('/'), name, 0.0) == \
            'sensor_msgs/msg/CompressedImage'


@pytest.mark.ros
def test_a_bag_of_compressed_panoramas_replays_into_a_compressed_detector(tmp_path):
    # a robot's bag with image_transport's compressed stream only: before, the replay
    # skipped camera/panorama/compressed (a bag of nothing else: "has none of the topics")
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import CompressedImage
    from topomap_ros.core import gvg
    from topomap_ros.core.fingerprints import rgb_histogram_3d
    from topomap_ros.nodes.place_detector import PlaceDetector

    rng = np.random.default_rng(4)
    img = wean_hall.panoramas()[3][0]
    records = []

    def scan(s, t):
        msg = conv.scan_to_msg(s.ranges, s.angle_min, s.angle_increment,
                               range_min=s.range_min, range_max=s.range_max,
                               stamp=conv.seconds_to_stamp(t))
        records.append(('/sonar/scan', 'sensor_msgs/msg/LaserScan',
                        bytes(serialize_message(msg))))
    for k in range(3):
        scan(gvg.corridor_scan(1.0, seed=rng), 100.0 + 0.1 * k)
    pano = conv.compressed_image_to_msg(img, codec='png', stamp=conv.seconds_to_stamp(100.3))
    records.append(('/camera/panorama/compressed', 'sensor_msgs/msg/CompressedImage',
                    bytes(serialize_message(pano))))
    for k in range(3, 5):
        scan(gvg.meet_point_scan(1.4, seed=rng), 100.0 + 0.1 * k)
    for k in range(5, 8):
        scan(gvg.corridor_scan(1.0, seed=rng), 100.0 + 0.1 * k)
    out = tmp_path / 'robot'
    _bad_bag(out, records)
    only = tmp_path / 'images'
    _bad_bag(only, [records[3]] * 2)

    with private_context() as ctx:
        ex = SingleThreadedExecutor(context=ctx)
        node = rclpy.create_node('h12_reader', context=ctx)
        fingerprints, images = [], []
        node.create_subscription(Float32MultiArray, 'place_fingerprint',
                                 lambda m: fingerprints.append(conv.fingerprint_from_msg(m)),
                                 conv.fingerprint_qos())
        reliable = Parameter('sensor_qos', value='reliable')
        det = PlaceDetector(context=ctx, parameter_overrides=[
            Parameter('kind', value='colour'), Parameter('image_transport', value='compressed'),
            reliable])
        nodes = [node, det]
        try:
            for n in nodes:
                ex.add_node(n)
            tr = Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='bag'), Parameter('bag_path', value=str(out)),
                Parameter('playback_rate', value=0.0), Parameter('start_delay', value=0.2),
                Parameter('wait_for_topics', value='camera/panorama/compressed'), reliable])
            nodes.append(tr)
            ex.add_node(tr)
            spin_until(ex, lambda: tr.finished and fingerprints, 15)
            assert tr.finished and tr.diag.counts('replayed/camera/panorama/compressed') == 1
            assert len(fingerprints) == 1 and det.diag.problems() == {}
            kind, hist = fingerprints[0]
            assert kind == 'rgb_hist_5x5x5' and np.allclose(hist, rgb_histogram_3d(img), atol=1e-6)

            # a bag of compressed panoramas alone: they are its main output
            node.create_subscription(CompressedImage, 'camera/panorama/compressed',
                                     images.append, conv.sensor_qos(reliable=True))
            tr2 = Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='bag'), Parameter('bag_path', value=str(only)),
                Parameter('playback_rate', value=0.0), Parameter('start_delay', value=0.2),
                reliable])
            nodes.append(tr2)
            ex.add_node(tr2)
            spin_until(ex, lambda: tr2.finished and len(images) == 2, 15)
            assert tr2.finished and len(images) == 2
            assert images[0].format == pano.format and bytes(images[0].data) == bytes(pano.data)
        finally:
            ex.shutdown()
            for n in nodes:
                n.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('typed', ['camera/panorama/compressed', '/robot1/sonar/scan',
                                   'robot1/camera/panorama'])
def test_record_subscribes_a_sensor_topic_best_effort_before_its_publisher_is_up(typed):
    # a recorder started before the camera: it knew the compressed panorama's type but
    # subscribed reliably, so a best-effort (sensor data) camera was never matched and the
    # bag held no panorama; a namespaced sensor topic fared the same
    from rclpy.qos import ReliabilityPolicy

    with private_context() as ctx:
        node = rclpy.create_node('h13_recorder', context=ctx)
        try:
            name = '/' + typed.strip('/')
            qos = bag._subscription_qos(node, typed, name)
            assert qos.reliability == ReliabilityPolicy.BEST_EFFORT
            # the other topics keep theirs
            assert bag._subscription_qos(node, '/robot1/place_fingerprint',
                                         '/robot1/place_fingerprint').reliability == \
                ReliabilityPolicy.RELIABLE
        finally:
            node.destroy_node()


def test_every_option_of_the_bag_commands_has_a_help_text():
    # as for topomap: before, --topics (and its default) and --storage showed as names alone
    import argparse  # noqa: PLC0415

    parsers = {}
    for action in bag._parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            parsers.update(action.choices)
    bare = [f'{name} {action.option_strings[0]}' for name, parser in parsers.items()
            for action in parser._actions if action.option_strings and action.help is None]
    assert bare == []
    assert 'default place_fingerprint traversal/true_place' in \
        ' '.join(parsers['record'].format_help().split())
