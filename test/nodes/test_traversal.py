"""traversal node: sensors and fingerprints modes, waiting for subscribers, parameters,
params files, exit_when_done and signals (real DDS, localhost, per-run domain)."""

import contextlib
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Image, LaserScan  # noqa: E402
from std_msgs.msg import Float32MultiArray, Int32  # noqa: E402

from topomap_ros.core import gvg, wean_hall  # noqa: E402
from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402
from topomap_ros.nodes.traversal import Traversal  # noqa: E402
from _ros_spin import (  # noqa: E402
    assert_read_at_startup, node_in_private_context, private_context, problem_causes, reap,
    spin_for, spin_out, spin_until)

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


class Collector:
    """Context + executor + a node recording everything the traversal publishes."""

    def __init__(self, subscribe=True):
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.node = rclpy.create_node('h5_collector', context=self.ctx)
        self.ex.add_node(self.node)
        self.others = []
        self.scans, self.images, self.fps, self.places = [], [], [], []
        if subscribe:
            self.subscribe()

    def subscribe(self):
        q = conv.sensor_qos(reliable=True)
        n = self.node
        n.create_subscription(LaserScan, 'sonar/scan', self.scans.append, q)
        n.create_subscription(Image, 'camera/panorama', self.images.append, q)
        n.create_subscription(Float32MultiArray, 'place_fingerprint', self.fps.append,
                              conv.fingerprint_qos())
        n.create_subscription(Int32, 'traversal/true_place',
                              lambda m: self.places.append(m.data), conv.event_qos())

    def add(self, node):
        self.others.append(node)
        self.ex.add_node(node)
        return node

    def spin_until(self, cond, timeout=15.0):
        return spin_until(self.ex, cond, timeout)

    def spin_for(self, seconds):
        spin_for(self.ex, seconds)

    def close(self):
        self.ex.shutdown()
        for n in self.others:
            n.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def col():
    c = Collector()
    yield c
    c.close()


def _traversal(col, **params):
    params.setdefault('start_delay', 0.2)
    # the collector subscribes reliable and the tests count exact scans: lossless
    params.setdefault('sensor_qos', 'reliable')
    return col.add(Traversal(context=col.ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))


def test_sensor_mode_publishes_scans_images_and_true_places(col):
    length, between, at = 12, 3, 2
    tr = _traversal(col, length=length, rate=400.0, seed=2, scans_between_places=between,
                    scans_at_place=at, image_encoding='bgr8')
    n_scans = length * (between + at) + between
    # the last ones may still be queued when the walk ends: wait for them, then for strays
    assert col.spin_until(lambda: tr.finished and len(col.places) >= length
                          and len(col.images) >= length and len(col.scans) >= n_scans)
    col.spin_for(0.3)
    assert len(col.places) == length
    assert len(col.images) == length
    assert len(col.scans) == n_scans
    G = wean_hall.wean_graph()
    assert all(G.has_edge(a, b) for a, b in zip(col.places, col.places[1:]))
    # scans: corridor scans are not meet points, meet scans are, with a recorded radius
    sonar = wean_hall.sonar_recordings()
    radii = []
    for msg in col.scans:
        r, _ = conv.scan_from_msg(msg)
        radii.append(gvg.detect_meet_point(r, msg.angle_min, msg.angle_increment))
    per_visit = between + at
    for k, place in enumerate(col.places):
        chunk = radii[k * per_visit:(k + 1) * per_visit]
        assert all(x is None for x in chunk[:between])
        assert all(x is not None for x in chunk[between:])
        assert np.min(np.abs(sonar[place] - chunk[between])) < 0.02
    assert all(x is None for x in radii[-between:])
    # images: one of the place's panoramas, stamped like the first meet scan of the visit
    pans = wean_hall.panoramas()
    for k, (place, img) in enumerate(zip(col.places, col.images)):
        assert img.encoding == 'bgr8'
        rgb = conv.image_from_msg(img)
        assert any(np.array_equal(rgb, p) for p in pans[place])
        assert img.header.stamp == col.scans[k * per_visit + between].header.stamp
    assert tr.diag.counts('scans_published') == len(col.scans)


def test_sensor_mode_is_seeded():
    def run(seed):
        c = Collector()
        try:
            tr = _traversal(c, length=8, rate=400.0, seed=seed)
            # 8 visits of 3 + 2 scans, 3 corridor scans at the end
            assert c.spin_until(lambda: tr.finished and len(c.places) >= 8
                                and len(c.scans) >= 43)
            c.spin_for(0.2)
            r = [round(float(np.nanmin(conv.scan_from_msg(m)[0])), 5) for m in c.scans]
            return c.places, r
        finally:
            c.close()
    a, b, other = run(4), run(4), run(5)
    assert a == b
    assert a != other


@pytest.mark.parametrize('kind,label,d', [('sonar', 'sonar_radius', 1),
                                          ('rgb_hist_5x5x5', 'rgb_hist_5x5x5', 125),
                                          ('both', 'sonar_radius+rgb_hist_5x5x5', 126)])
def test_fingerprints_mode(col, kind, label, d):
    length = 30
    tr = _traversal(col, mode='fingerprints', kind=kind, length=length, rate=500.0, seed=3,
                    start=8)
    assert col.spin_until(lambda: tr.finished and len(col.fps) == length
                          and len(col.places) == length)
    col.spin_for(0.2)
    assert col.scans == [] and col.images == []
    assert len(col.places) == length and col.places[0] == 8
    db = wean_hall.database(label)
    for place, msg in zip(col.places, col.fps):
        k, fp = conv.fingerprint_from_msg(msg)
        assert k == label and fp.shape == (d,)
        assert np.min(np.abs(db[place] - fp).max(axis=1)) < 1e-6  # a database row (float32)


def test_waits_for_a_subscriber():
    c = Collector(subscribe=False)
    try:
        tr = _traversal(c, mode='fingerprints', length=5, rate=200.0)
        c.spin_for(0.8)
        assert tr.visits == 0 and not tr.finished
        c.subscribe()
        assert c.spin_until(lambda: len(c.fps) == 5 and len(c.places) == 5)
    finally:
        c.close()


def test_waits_for_the_subscribers_of_wait_for_topics_too():
    c = Collector()                           # the main output has its subscriber
    try:
        tr = _traversal(c, mode='fingerprints', length=5, rate=200.0, start_delay=0.0,
                        wait_for_topics='mapper_ready place_fingerprint')
        c.spin_for(0.8)
        assert tr.visits == 0 and c.fps == []
        c.node.create_subscription(Int32, 'mapper_ready', lambda m: None, 1)
        assert c.spin_until(lambda: len(c.fps) == 5 and len(c.places) == 5)
    finally:
        c.close()


def test_waits_for_every_listed_reader_to_be_matched_at_most_match_wait(monkeypatch):
    # a camera reader the graph lists but the publisher has not matched would miss the
    # first panoramas; one of another type is never matched: the start waits MATCH_WAIT
    monkeypatch.setattr('topomap_ros.nodes.traversal.MATCH_WAIT', 1.5)
    stack = contextlib.ExitStack()
    c = Collector(subscribe=False)
    try:
        q = conv.sensor_qos(reliable=True)
        c.node.create_subscription(LaserScan, 'sonar/scan', c.scans.append, q)
        # another participant: one may not hold a topic under two types
        other = stack.enter_context(private_context())
        stranger = rclpy.create_node('h5_stranger', context=other)
        stack.callback(stranger.destroy_node)
        stranger.create_subscription(Int32, 'camera/panorama', lambda m: None, q)
        # only a reader the graph lists can be waited for: the traversal's participant
        # (the collector's context) must have discovered it before the first tick
        assert c.spin_until(lambda: c.node.count_subscribers('camera/panorama') == 1, 5)
        tr = _traversal(c, length=2, rate=200.0, start_delay=0.0)
        assert c.spin_until(lambda: tr._unmatched() == ['camera/panorama'], 5)
        c.spin_for(0.8)
        assert tr.visits == 0 and c.scans == []
        assert c.spin_until(lambda: tr.finished, 10)
        # the walk took 10 ms at 200 Hz: it started MATCH_WAIT after the scan reader matched
        assert tr._finish_time - tr._subscriber_seen >= 1.5 and tr.visits == 2
    finally:
        c.close()
        stack.close()


def test_a_matched_camera_reader_does_not_delay_the_start(monkeypatch):
    monkeypatch.setattr('topomap_ros.nodes.traversal.MATCH_WAIT', 30.0)
    c = Collector()
    try:
        tr = _traversal(c, length=2, rate=200.0, start_delay=0.0)
        assert c.spin_until(lambda: tr.finished, 10)
        assert tr._unmatched() == [] and len(c.images) == 2
    finally:
        c.close()


def test_parameter_checks():
    with private_context() as ctx:
        for bad, match in ([('mode', 'bag')], 'bag_path'), ([('mode', 'walk')], 'mode'), \
                ([('mode', 'fingerprints'), ('kind', 'sift')], 'kind'), \
                ([('sensor_qos', 'fast')], 'sensor_qos'), \
                ([('wait_for_topics', 'place_fingerprint 2nd')],
                 'wait_for_topics: Invalid topic name: .* must not start with a number'):
            with pytest.raises(InputError, match=match):
                Traversal(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                            for k, v in bad])
        with pytest.raises(InputError, match='does not exist'):
            Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='bag'), Parameter('bag_path', value='/nonexistent')])
        # names whose tokens are fine but whose expansion is not: refused at start-up
        # (they used to end the walk with a traceback when it waited for the topic)
        for topic, why in (('a//b', "repeated '/'"), ('{bogus}/x', 'unknown substitution')):
            with pytest.raises(InputError, match=f'wait_for_topics .*{why}'):
                Traversal(context=ctx,
                          parameter_overrides=[Parameter('wait_for_topics', value=topic)])
        # beyond 0.04 m no detector tolerance separates places from corridors reliably
        with pytest.raises(InvalidParameterValueException, match='range_noise'):
            Traversal(context=ctx, parameter_overrides=[Parameter('range_noise', value=0.05)])
        tr = Traversal(context=ctx)
        assert not tr.set_parameters([Parameter('mode', value='bag')])[0].successful
        res = tr.set_parameters_atomically([Parameter('bag_path', value='x.mcap'),
                                            Parameter('mode', value='bag')])
        assert not res.successful and 'read at start-up' in res.reason
        assert tr.get_parameter('mode').value == 'sensors'
        assert not tr.set_parameters([Parameter('rate', value=0.0)])[0].successful
        assert tr.set_parameters([Parameter('rate', value=5.0)])[0].successful
        assert tr._timer.timer_period_ns == 200_000_000  # the live rate reached the timer
        # a slow reader's allowance is live; 0 would give up on every reader at once
        assert tr.set_parameters([Parameter('ack_timeout', value=60.0)])[0].successful
        assert tr._params['ack_timeout'] == 60.0
        assert not tr.set_parameters([Parameter('ack_timeout', value=0.0)])[0].successful
        tr.destroy_node()


def test_a_rate_change_in_bag_mode_is_rejected_with_the_reason(tmp_path):
    from topomap_ros.bag import synth_bag
    synth_bag(tmp_path / 'walk', length=2)
    with node_in_private_context(Traversal, mode='bag', bag_path=str(tmp_path / 'walk')) as tr:
        # before: accepted, and the replay went on at its playback_rate
        res = tr.set_parameters([Parameter('rate', value=5.0)])[0]
        assert not res.successful and res.reason == (
            'rate is not read in bag mode; playback_rate (read at start-up) paces a replay')
        assert tr.get_parameter('rate').value == 20.0
        # its current value (ros2 param load of the start-up file) and live ones are fine
        assert tr.set_parameters([Parameter('rate', value=20.0)])[0].successful
        assert tr.set_parameters([Parameter('start_delay', value=1.0)])[0].successful


def test_a_corridor_too_wide_for_the_ring_is_refused_with_the_limit_in_sensors_mode_only():
    with private_context() as ctx:
        wide = [Parameter('corridor_half_width', value=2.5), Parameter('range_max', value=3.0)]
        with pytest.raises(InputError, match=re.escape(
                'corridor_half_width must be below 0.72 x range_max = 2.16 m (the walls of '
                'a corridor scan are up to 1.25 x it away, the ring shows 0.9 x range_max), '
                'got 2.5; lower it or raise range_max')):
            Traversal(context=ctx, parameter_overrides=wide)
        # before: refused in every mode, though only sensors mode simulates a corridor
        Traversal(context=ctx, parameter_overrides=[
            Parameter('mode', value='fingerprints'), *wide]).destroy_node()
        # the kind's error names the parameter, and the aliases it also takes
        with pytest.raises(InputError, match=r"^kind: unknown fingerprint kind 'sift'.*"
                                             r"\(or sonar, colour, both\)$"):
            Traversal(context=ctx, parameter_overrides=[
                Parameter('mode', value='fingerprints'), Parameter('kind', value='sift')])


@pytest.mark.parametrize('frame', ['/base_link', '', ' '])
def test_a_frame_id_tf2_refuses_is_refused_at_start_and_at_runtime(frame):
    # tf2 refuses a leading '/' and an empty frame: nothing could place the scans
    why = f"frame_id must be a tf2 frame name (not empty, no leading /), got {frame!r}"
    with private_context() as ctx:
        with pytest.raises(InputError) as err:
            Traversal(context=ctx, parameter_overrides=[Parameter('frame_id', value=frame)])
        assert str(err.value) == why
    with node_in_private_context(Traversal) as tr:
        res = tr.set_parameters([Parameter('frame_id', value=frame)])[0]
        assert not res.successful and res.reason == why    # not 'restart the node'
        assert tr.get_parameter('frame_id').value == 'base_link'


def test_a_frame_id_with_a_leading_slash_exits_2_with_one_line():
    proc = _run(['-p', 'frame_id:=/base_link'], timeout=30)   # else: it waits, walks
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ("traversal: bad parameter: frame_id must be a tf2 frame name (not "
                           "empty, no leading /), got '/base_link'\n")


@pytest.mark.parametrize('name,value', [
    ('mode', 'fingerprints'), ('seed', 7), ('length', 50), ('start', 3),
    ('scans_between_places', 1), ('scans_at_place', 4), ('kind', 'both'),
    ('bag_path', 'x.mcap'), ('playback_rate', 2.0), ('wait_for_subscribers', False),
    ('wait_for_topics', 'place_fingerprint'),
    ('sensor_qos', 'reliable'), ('beams', 36), ('range_noise', 0.01),
    ('corridor_half_width', 1.5), ('range_max', 20.0), ('image_encoding', 'bgr8'),
    ('image_transport', 'compressed'), ('frame_id', 'sonar')])
def test_startup_parameters_are_rejected_at_runtime(name, value):
    with node_in_private_context(Traversal) as tr:
        assert_read_at_startup(tr, name, value)


def test_another_spelling_of_the_kind_is_no_change():
    with node_in_private_context(Traversal, kind='sonar') as tr:
        assert tr.set_parameters([Parameter('kind', value='sonar_radius')])[0].successful
        res = tr.set_parameters([Parameter('kind', value='colour')])[0]
        assert not res.successful and 'read at start-up' in res.reason


def test_rejected_length_and_seed_leave_the_walk_unchanged(col):
    tr = _traversal(col, mode='fingerprints', length=5, rate=200.0, seed=3, start=8)
    for prm in (Parameter('length', value=50), Parameter('seed', value=9)):
        assert not tr.set_parameters([prm])[0].successful
    assert col.spin_until(lambda: tr.finished and len(col.places) == 5)
    col.spin_for(0.2)
    assert len(col.places) == 5 and tr.visits == 5 and col.places[0] == 8


def test_live_rate_changes_the_timer_at_once(col):
    # at 0.5 Hz six visits take 12 s; at the new 200 Hz the rest is done in well under 5 s
    tr = _traversal(col, mode='fingerprints', length=6, rate=0.5, seed=3)
    assert col.spin_until(lambda: tr.visits >= 1, 10)
    assert tr.set_parameters([Parameter('rate', value=200.0)])[0].successful
    assert tr._timer.timer_period_ns == 5_000_000
    # five visits left: 10 s at the old rate, so finishing within 5 s shows the new one
    assert col.spin_until(lambda: tr.finished and len(col.fps) == 6, 5)
    # live exit_when_done / drain_time: the node asks to exit after the new drain time
    assert tr.set_parameters([Parameter('drain_time', value=0.1),
                              Parameter('exit_when_done', value=True)])[0].successful
    assert col.spin_until(lambda: tr.should_exit, 3)


def test_default_sensor_qos_is_best_effort_and_the_config_sets_reliable():
    c = Collector(subscribe=False)
    try:
        scans = []
        c.node.create_subscription(LaserScan, 'sonar/scan', scans.append,
                                   conv.sensor_qos())  # a best-effort reader, as the default
        tr = c.add(Traversal(context=c.ctx, parameter_overrides=[
            Parameter('length', value=3), Parameter('rate', value=50.0),
            Parameter('start_delay', value=0.2)]))
        assert tr.get_parameter('sensor_qos').value == 'sensor_data'
        for topic in ('/sonar/scan', '/camera/panorama'):
            def infos(t=topic):
                return [i for i in c.node.get_publishers_info_by_topic(t)
                        if i.node_name == 'traversal']
            assert c.spin_until(infos, 5)
            assert infos()[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert c.spin_until(lambda: tr.finished and scans, 10)
    finally:
        c.close()
    cfg = yaml.safe_load((REPO / 'config' / 'traversal.yaml').read_text())
    assert cfg['/**']['ros__parameters']['sensor_qos'] == 'reliable'


def test_a_reliable_reader_of_the_best_effort_default_is_counted_and_not_waited_for():
    c = Collector(subscribe=False)
    try:
        # a reliable reader of the best-effort default gets nothing: counted as an
        # incompatible QoS, and the walk does not start for it
        tr = _with_a_reliable_scan_reader(c, length=2, start_delay=0.0, rate=200.0)
        c.spin_for(0.5)
        assert tr.visits == 0 and tr._readers('sonar/scan') == 0
        assert tr.count_subscribers('sonar/scan') == 1
        got = []
        c.node.create_subscription(LaserScan, 'sonar/scan', got.append, conv.sensor_qos())
        assert c.spin_until(lambda: tr.finished and got)
    finally:
        c.close()


def _with_a_reliable_scan_reader(c, **params):
    """A traversal with ``params`` on its best-effort default and a reliable reader of
    sonar/scan in ``c``, which it cannot serve: returned once that is counted."""
    c.node.create_subscription(LaserScan, 'sonar/scan', lambda m: None,
                               conv.sensor_qos(reliable=True))
    tr = c.add(Traversal(context=c.ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))
    assert c.spin_until(lambda: tr.diag.problems('incompatible_qos') >= 1, 5)
    return tr


def _run(args, timeout=60):
    return subprocess.run([str(BIN / 'traversal'), '--ros-args', *args],
                          capture_output=True, text=True, timeout=timeout)


def test_params_file_takes_effect_and_exit_when_done(tmp_path):
    # the shipped config loads; a node-name params file overrides parameters
    extra = tmp_path / 'mine.yaml'
    extra.write_text('traversal:\n  ros__parameters:\n    mode: fingerprints\n'
                     '    length: 7\n    rate: 100.0\n    exit_when_done: true\n'
                     '    drain_time: 0.1\n    wait_for_subscribers: false\n')
    proc = _run(['--params-file', str(REPO / 'config' / 'traversal.yaml'),
                 '--params-file', str(extra)])
    assert proc.returncode == 0, proc.stderr
    assert 'fingerprints mode: 7 visits, seed 1' in proc.stderr
    assert 'traversal finished: 7 visits' in proc.stderr
    assert 'Traceback' not in proc.stderr


def test_bad_parameters_exit_2_without_traceback():
    for args in (['-p', 'rate:=200'], ['-p', 'start:=11']):
        proc = _run(args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert 'Traceback' not in proc.stderr and 'bad parameter' in proc.stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_exit_cleanly(sig):
    proc = subprocess.Popen([str(BIN / 'traversal'), '--ros-args', '-p', 'rate:=50.0',
                             '-p', 'wait_for_subscribers:=false'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60  # slow start-up on a loaded machine
        while not any('sensors mode' in x for x in lines) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert any('sensors mode' in x for x in lines), ''.join(lines)
        time.sleep(0.5)  # publishing by now
        proc.send_signal(sig)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=2)
    err = ''.join(lines)
    assert 'sensors mode' in err
    assert proc.returncode == 0, err
    assert 'Traceback' not in err


def test_start_delay_and_drain_time_are_waited():
    c = Collector()
    try:
        tr = _traversal(c, mode='fingerprints', length=3, rate=200.0, start_delay=1.0,
                        exit_when_done=True, drain_time=1.0)
        assert c.spin_until(lambda: tr.finished, 10)
        # 3 visits at 200 Hz take 15 ms: the rest is the start delay after the subscriber
        assert tr._finish_time - tr._subscriber_seen >= 1.0
        c.spin_for(0.5)
        assert not tr.should_exit                # drain_time not over yet
        assert c.spin_until(lambda: tr.should_exit, 5)
        assert time.monotonic() - tr._finish_time >= 1.0
        assert len(c.fps) == 3
    finally:
        c.close()


def test_start_place_zero_is_a_start_place():
    c = Collector()
    try:
        for seed in (1, 2):
            c.places.clear()
            tr = _traversal(c, mode='fingerprints', length=3, rate=200.0, seed=seed, start=0)
            assert c.spin_until(lambda: tr.finished and len(c.places) == 3)
            assert c.places[0] == 0
            c.others.remove(tr)
            c.ex.remove_node(tr)
            tr.destroy_node()
    finally:
        c.close()


def test_a_reader_that_cannot_be_served_does_not_delay_the_start(monkeypatch):
    # the reliable reader of the best-effort default is listed in the graph but never
    # matched; once it is known to be incompatible the start does not wait MATCH_WAIT
    monkeypatch.setattr('topomap_ros.nodes.traversal.MATCH_WAIT', 30.0)
    c = Collector(subscribe=False)
    try:
        c.node.create_subscription(LaserScan, 'sonar/scan', lambda m: None,
                                   conv.sensor_qos(reliable=True))
        got = []
        c.node.create_subscription(LaserScan, 'sonar/scan', got.append, conv.sensor_qos())
        tr = c.add(Traversal(context=c.ctx, parameter_overrides=[
            Parameter('length', value=2), Parameter('start_delay', value=0.0),
            Parameter('rate', value=200.0)]))
        assert c.spin_until(lambda: tr.finished and got, 10)
        assert tr.diag.problems('incompatible_qos') >= 1
    finally:
        c.close()


@pytest.mark.timeout(150)
def test_a_simulated_walk_waits_for_a_reliable_reader_that_is_behind():
    # A detector on a busy core: its keep-all scan queue fills (Fast DDS holds 5000 samples
    # a reader), and it acknowledges no more until it takes some. Before, the walk went on
    # and the keep-last 200 writer overwrote what was not acknowledged: 503 of the 5503
    # scans never arrived, on a "lossless" reliable stream. The traversal is a
    # process of its own, as the detector is (in one process Fast DDS does not resend).
    length = 1100
    scans = 5 * length + 3
    with private_context() as ctx:
        ex = SingleThreadedExecutor(context=ctx)
        node = rclpy.create_node('h5_busy_detector', context=ctx)
        ex.add_node(node)
        got = []
        node.create_subscription(LaserScan, 'sonar/scan', lambda m: got.append(m),
                                 conv.sensor_qos(reliable=True, reader=True))
        proc = subprocess.Popen(
            [str(BIN / 'traversal'), '--ros-args', '-p', f'length:={length}',
             '-p', 'rate:=2000.0', '-p', 'sensor_qos:=reliable', '-p', 'start_delay:=0.3',
             '-p', 'exit_when_done:=true', '-p', 'drain_time:=0.0',
             '-p', 'ack_timeout:=60.0'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            # not spinning: the scans queue up in the reader, as behind a busy core; the
            # walk takes at least 2.75 s
            time.sleep(10.0)
            spin_out(ex, proc, got, 100, expected=scans)
        finally:
            err = reap(proc)
            ex.shutdown()
            node.destroy_node()
    assert proc.returncode == 0, err
    assert f'traversal finished: {length} visits' in err, err
    assert len(got) == scans, (len(got), err[-2000:])
    stamps = [conv.stamp_to_seconds(m.header.stamp) for m in got]
    assert stamps == sorted(stamps)


def test_the_traversal_sets_a_short_fast_dds_heartbeat_unless_the_user_has_a_profile(
        tmp_path):
    # A walk whose acknowledgement window filled after a heartbeat had acknowledged part
    # of it waited for Fast DDS's next periodic heartbeat (3 s): fingerprint gaps of
    # 1.5-2.7 s in a 5 s walk (bench/bench_walk_gaps.py). The shipped profile shortens it.
    import xml.etree.ElementTree as ET

    from topomap_ros.nodes.traversal import HEARTBEAT_PROFILE, heartbeat_profile

    cfg = REPO / 'config'
    ns = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    root = ET.parse(cfg / HEARTBEAT_PROFILE).getroot()
    writer = root.find('p:data_writer', ns)
    assert writer.get('is_default_profile') == 'true'
    period = writer.find('p:times/p:heartbeatPeriod', ns)
    seconds = int(period.find('p:sec', ns).text) + int(period.find('p:nanosec', ns).text) * 1e-9
    assert 0 < seconds < 3.0
    here = str(tmp_path)
    want = str(cfg / HEARTBEAT_PROFILE)
    assert heartbeat_profile({}, here, str(cfg)) == want
    assert heartbeat_profile({'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}, here, str(cfg)) == want
    # another middleware, a profile of the user's, no config folder: left alone
    assert heartbeat_profile({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}, here, str(cfg)) is None
    assert heartbeat_profile({'FASTRTPS_DEFAULT_PROFILES_FILE': '/x.xml'}, here, str(cfg)) is None
    assert heartbeat_profile({'FASTDDS_DEFAULT_PROFILES_FILE': '/x.xml'}, here, str(cfg)) is None
    assert heartbeat_profile({}, here, None) is None
    assert heartbeat_profile({}, here, here) is None
    (tmp_path / 'DEFAULT_FASTRTPS_PROFILES.xml').write_text('<profiles/>')
    assert heartbeat_profile({}, here, str(cfg)) is None


def test_the_traversal_console_script_exports_the_profile_before_rclpy_starts(monkeypatch):
    from topomap_ros.nodes import traversal

    seen = {}

    def fake_run_node(name, make, args, done=None, usage=None):
        import os
        seen['profile'] = os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE')
        return 0

    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    monkeypatch.delenv('RMW_IMPLEMENTATION', raising=False)
    monkeypatch.chdir(REPO / 'test')
    monkeypatch.setattr(traversal, 'run_node', fake_run_node)
    assert traversal.main([]) == 0
    assert seen['profile'] == str(REPO / 'config' / 'fastdds_heartbeat.xml')
    monkeypatch.setenv('FASTRTPS_DEFAULT_PROFILES_FILE', '/mine.xml')
    assert traversal.main([]) == 0
    assert seen['profile'] == '/mine.xml'


def test_every_cause_the_traversal_counts_is_named_by_its_kind():
    # a cause left out would be called a bad input on /diagnostics, whatever it is
    from topomap_ros.nodes import traversal
    from topomap_ros.nodes._diagnostics import BAD_INPUT
    causes = problem_causes(traversal)
    assert causes == set(traversal.PROBLEM_KINDS) == {
        'incompatible_qos', 'unacknowledged', 'undecodable_message'}
    assert traversal.PROBLEM_KINDS['undecodable_message'] == BAD_INPUT


def test_the_status_message_says_what_each_problem_is():
    # before: "bad input(s)" for a reader of another QoS and one that stopped acknowledging
    from types import SimpleNamespace
    from topomap_ros.nodes.traversal import _AckWindow
    c = Collector(subscribe=False)
    try:
        tr = _with_a_reliable_scan_reader(c, length=2, ack_timeout=0.1)
        mismatches = tr.diag.problems('incompatible_qos')
        tr.diag.publish()
        assert tr.diag.status().message == f'OK ({mismatches} QoS mismatch(es) in total)'
        # a reader that has not acknowledged 3 scans for longer than ack_timeout
        stopped = SimpleNamespace(wait_for_all_acked=lambda timeout: False)
        tr._windows['sonar/scan'] = _AckWindow(stopped, 200, unacked=3,
                                               since=time.monotonic() - 1.0)
        assert tr._caught_up('sonar/scan')            # not waited for any more
        st = tr.diag.status()
        assert st.message == ('1 acknowledgement timeout(s) since the last report; last '
                              'unacknowledged: the readers of sonar/scan have not '
                              'acknowledged the last 3 messages within 0.1 s (one gone or '
                              'stopped? a slow one needs a larger ack_timeout): going on '
                              'without waiting, so readers behind may miss messages')
        # the keys are the causes', as before
        kv = {v.key: v.value for v in st.values}
        assert (kv['problem/unacknowledged'], kv['problem/incompatible_qos']) == (
            '1', str(mismatches))
    finally:
        c.close()


@pytest.mark.parametrize('mode', ['fingerprints', 'bag'])
def test_the_time_the_walk_waits_for_its_readers_is_shown(col, tmp_path, mode):
    # a reader slower than rate holds a reliable walk (or replay) back: before,
    # /diagnostics showed an OK walk going slower than asked, and nothing said why
    from types import SimpleNamespace
    from topomap_ros.bag import synth_bag
    from topomap_ros.nodes.traversal import _AckWindow
    if mode == 'bag':
        synth_bag(tmp_path / 'walk', length=3)
        tr = _traversal(col, mode='bag', bag_path=str(tmp_path / 'walk'), playback_rate=0.0)
    else:
        tr = _traversal(col, mode='fingerprints', length=3, rate=200.0)
    assert _values(tr)['waited_for_readers_s'] == '0.00'
    first_asked = []

    def wait_for_all_acked(timeout):        # acknowledged 0.4 s after it was first asked
        first_asked.append(time.monotonic())
        return time.monotonic() - first_asked[0] >= 0.4
    slow = SimpleNamespace(wait_for_all_acked=wait_for_all_acked)
    tr._windows['place_fingerprint'] = _AckWindow(slow, 1)
    assert col.spin_until(lambda: tr.finished and len(col.fps) == 3)
    assert 0.4 <= float(_values(tr)['waited_for_readers_s']) < 2.0
    assert tr.diag.problems() == {}


def _values(tr):
    return {v.key: v.value for v in tr.diag.status().values}
