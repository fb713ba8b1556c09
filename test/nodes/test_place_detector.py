"""place_detector node: one fingerprint per place visit, bad input counted, signals, config.

Real DDS (localhost, per-run domain from test/conftest.py); each in-process test has its
own rclpy Context with the nodes on one executor.
"""

import math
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

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image, LaserScan  # noqa: E402
from std_msgs.msg import Float32MultiArray, Int32  # noqa: E402

from topomap_ros.core import gvg, wean_hall  # noqa: E402
from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.core.fingerprints import (  # noqa: E402
    FingerprintSpace, chromaticity_histogram, rgb_histogram_3d,
)
from topomap_ros.nodes import conversions as conv  # noqa: E402
from topomap_ros.nodes.place_detector import PlaceDetector  # noqa: E402
from topomap_ros.nodes.traversal import Traversal  # noqa: E402
from _ros_spin import (  # noqa: E402
    assert_read_at_startup, node_in_private_context, private_context, problem_causes,
    spin_for, spin_until)

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


class Harness:
    """A context, an executor and a test node that publishes sensors and collects output."""

    def __init__(self, *nodes_factories, fingerprints=True):
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.node = rclpy.create_node('h5_test', context=self.ctx)
        self.ex.add_node(self.node)
        self.nodes = []
        self.fingerprints = []
        self.true_places = []
        self.diagnostics = []
        qos = conv.sensor_qos(reliable=True)
        self.scan_pub = self.node.create_publisher(LaserScan, 'sonar/scan', qos)
        self.image_pub = self.node.create_publisher(Image, 'camera/panorama', qos)
        if fingerprints:
            self.subscribe_fingerprints()
        self.node.create_subscription(Int32, 'traversal/true_place',
                                      lambda m: self.true_places.append(m.data),
                                      conv.event_qos())
        self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                      self.diagnostics.append, conv.diagnostics_qos())

    def subscribe_fingerprints(self):
        self.node.create_subscription(
            Float32MultiArray, 'place_fingerprint',
            lambda m: self.fingerprints.append(conv.fingerprint_from_msg(m)),
            conv.fingerprint_qos())

    def add(self, node):
        self.nodes.append(node)
        self.ex.add_node(node)
        return node

    def spin_until(self, cond, timeout=10.0):
        return spin_until(self.ex, cond, timeout)

    def spin_for(self, seconds):
        spin_for(self.ex, seconds)

    def wait_matched(self, detector, images=True):
        assert self.spin_until(
            lambda: self.scan_pub.get_subscription_count() > 0
            and (not images or self.image_pub.get_subscription_count() > 0)
            and self.node.count_publishers('place_fingerprint') > 0, 10)
        self.spin_for(0.2)

    def scan(self, s, stamp=None):
        stamp = stamp or self.node.get_clock().now().to_msg()
        self.scan_pub.publish(conv.scan_to_msg(s.ranges, s.angle_min, s.angle_increment,
                                               range_min=s.range_min, range_max=s.range_max,
                                               stamp=stamp))
        self.spin_for(0.01)
        return stamp

    def close(self):
        self.ex.shutdown()
        for n in self.nodes:
            n.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


def _detector(h, **params):
    # the harness publishes reliable and the tests count exact fingerprints: lossless
    params.setdefault('sensor_qos', 'reliable')
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return h.add(PlaceDetector(context=h.ctx, parameter_overrides=overrides))


def _visit(h, radius, seed, stamp=None, n_corridor=3, n_meet=2, dirs=None):
    rng = np.random.default_rng(seed)
    for _ in range(n_corridor):
        h.scan(gvg.corridor_scan(1.0, seed=rng))
    first = None
    for _ in range(n_meet):
        st = h.scan(gvg.meet_point_scan(radius, dirs, seed=rng), stamp if first is None else None)
        first = first or st
    return first


def test_sonar_one_fingerprint_per_visit(harness):
    det = _detector(harness, kind='sonar')
    harness.wait_matched(det, images=False)
    radii = [1.17, 2.16, 1.68, 1.36, 1.16]
    for i, r in enumerate(radii):
        dirs = gvg.dead_end_directions(0.3 * i) if i % 2 else None
        _visit(harness, r, i, dirs=dirs, n_meet=3)
    assert harness.spin_until(lambda: len(harness.fingerprints) >= len(radii))
    harness.spin_for(0.2)
    assert len(harness.fingerprints) == len(radii)
    assert all(k == 'sonar_radius' for k, _ in harness.fingerprints)
    got = np.array([v[0] for _, v in harness.fingerprints])
    assert np.allclose(got, radii, atol=0.02)
    assert det.published == len(radii) and det.detector.visits == len(radii)


def _value(det, key):
    return {v.key: v.value for v in det.diag.status().values}[key]


def _held(det):
    return _value(det, 'fingerprints_held')


@pytest.mark.parametrize('hold', [1000, 2, 0])
def test_fingerprints_wait_for_the_first_subscriber(hold):
    # visits before the mapper has matched: held (the oldest dropped when full), then
    # sent in order; hold_unmatched 0 publishes them to nobody
    h = Harness(fingerprints=False)
    try:
        det = _detector(h, kind='sonar', hold_unmatched=hold)
        assert h.spin_until(lambda: h.scan_pub.get_subscription_count() > 0, 10)
        radii = [1.17, 2.16, 1.68, 1.36]
        for i, r in enumerate(radii):
            _visit(h, r, i)
        assert h.spin_until(lambda: det.diag.counts('visits_detected') == len(radii))
        kept = radii[-hold:] if hold else []
        overflow = len(radii) - len(kept) if hold else 0
        assert _held(det) == str(len(kept))
        assert det.published == (0 if hold else len(radii))
        assert det.diag.problems('hold_overflow') == overflow
        h.subscribe_fingerprints()
        assert h.spin_until(lambda: det._pub.get_subscription_count() > 0, 10)
        # sent on the next hold check: wait for them, then for any beyond
        assert h.spin_until(lambda: len(h.fingerprints) >= len(kept), 10)
        h.spin_for(0.3)
        assert len(h.fingerprints) == len(kept)    # allclose alone would broadcast
        assert np.allclose([v[0] for _, v in h.fingerprints], kept, atol=0.02)
        assert _held(det) == '0' and det.published == len(radii) - overflow
        _visit(h, 1.5, 9)  # matched now: published at once
        assert h.spin_until(lambda: len(h.fingerprints) == len(kept) + 1)
        assert h.fingerprints[-1][1][0] == pytest.approx(1.5, abs=0.02)
    finally:
        h.close()


def test_bad_scans_are_counted_and_the_node_keeps_working(harness):
    det = _detector(harness, kind='sonar')
    harness.wait_matched(det, images=False)
    harness.scan_pub.publish(LaserScan())  # empty
    nan = conv.scan_to_msg([math.nan] * 36, -math.pi, math.radians(10))
    harness.scan_pub.publish(nan)
    harness.scan_pub.publish(nan)
    assert harness.spin_until(lambda: det.diag.problems('nan_scan') == 2)
    assert det.diag.problems('empty_scan') == 1
    _visit(harness, 1.5, 0)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert harness.fingerprints[0][1][0] == pytest.approx(1.5, abs=0.02)
    # the counters reach /diagnostics
    det.diag.publish()

    def reported():
        for arr in harness.diagnostics:
            for st in arr.status:
                kv = {v.key: v.value for v in st.values}
                if st.name.startswith('place_detector') and kv.get('problem/nan_scan') == '2' \
                        and kv.get('problem/empty_scan') == '1':
                    return True
        return False
    assert harness.spin_until(reported, 5)


def _panorama_msg(img: np.ndarray, encoding: str, stamp) -> Image:
    """``img`` (RGB) as a camera of ``encoding`` sends it; the 4-channel ones with alpha."""
    if encoding in ('rgb8', 'bgr8'):
        return conv.image_to_msg(img, encoding=encoding, stamp=stamp)
    colour = img[:, :, ::-1] if encoding == 'bgra8' else img
    pixels = np.concatenate([colour, np.full(img.shape[:2] + (1,), 128, np.uint8)], axis=2)
    msg = Image(height=img.shape[0], width=img.shape[1], encoding=encoding,
                step=4 * img.shape[1], data=pixels.tobytes())
    msg.header.stamp = stamp
    return msg


@pytest.mark.parametrize('encoding', ['rgb8', 'bgr8', 'rgba8', 'bgra8'])
def test_colour_fingerprint_from_the_panorama(harness, encoding):
    det = _detector(harness, kind='colour')
    harness.wait_matched(det)
    img = wean_hall.panoramas()[4][1]
    stamp = harness.node.get_clock().now().to_msg()
    harness.image_pub.publish(_panorama_msg(img, encoding, stamp))
    _visit(harness, 1.3, 1, stamp=stamp)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    kind, hist = harness.fingerprints[0]
    assert kind == 'rgb_hist_5x5x5' and hist.shape == (125,)
    assert np.allclose(hist, rgb_histogram_3d(img), atol=1e-6)
    assert np.allclose(hist, wean_hall.colour_fingerprints()[4][1], atol=1e-6)


def _compressed_publisher(h, det):
    """A reliable camera/panorama/compressed publisher the detector has matched."""
    pub = h.node.create_publisher(CompressedImage, 'camera/panorama/compressed',
                                  conv.sensor_qos(reliable=True))
    assert h.spin_until(lambda: pub.get_subscription_count() > 0, 10)
    return pub


@pytest.mark.parametrize('codec', ['png', 'jpeg'])
def test_colour_fingerprint_from_a_compressed_panorama(harness, codec):
    det = _detector(harness, kind='colour', image_transport='compressed')
    harness.wait_matched(det, images=False)
    pub = _compressed_publisher(harness, det)
    assert harness.image_pub.get_subscription_count() == 0   # raw: not subscribed
    img = wean_hall.panoramas()[4][1]
    stamp = harness.node.get_clock().now().to_msg()
    msg = conv.compressed_image_to_msg(img, codec=codec, stamp=stamp)
    assert msg.format == f'rgb8; {codec} compressed bgr8'
    pub.publish(msg)
    _visit(harness, 1.3, 1, stamp=stamp)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    kind, hist = harness.fingerprints[0]
    assert kind == 'rgb_hist_5x5x5' and hist.shape == (125,)
    decoded = conv.compressed_image_from_msg(msg)
    assert np.allclose(hist, rgb_histogram_3d(decoded), atol=1e-6)
    if codec == 'png':                                     # lossless: the raw histogram
        assert np.allclose(hist, rgb_histogram_3d(img), atol=1e-6)
    else:   # JPEG at quality 95: measured L1 0.053 from the raw histogram for this one
        assert 0 < np.abs(hist - rgb_histogram_3d(img)).sum() <= 0.08
    assert det.diag.counts('images_received') == 1 and det.diag.problems() == {}


def _png_claiming(width: int, height: int) -> bytes:
    """An 8x8 PNG whose header (CRC fixed) claims ``width`` x ``height`` pixels."""
    import struct
    import zlib

    import cv2
    png = bytearray(cv2.imencode('.png', np.zeros((8, 8, 3), np.uint8))[1].tobytes())
    png[16:24] = struct.pack('>II', width, height)
    png[29:33] = struct.pack('>I', zlib.crc32(bytes(png[12:29])))
    return bytes(png)


def test_bad_compressed_panoramas_are_counted_and_the_node_keeps_working(harness):
    import cv2
    det = _detector(harness, kind='colour', image_transport='compressed', image_timeout=0.3,
                    image_width=512)
    harness.wait_matched(det, images=False)
    pub = _compressed_publisher(harness, det)
    img = wean_hall.panoramas()[0][0]
    now = harness.node.get_clock().now().to_msg()
    png = conv.compressed_image_to_msg(img, codec='png', stamp=now)

    claim = _png_claiming(40000, 30000)

    def encoded(pixels, ext, fmt):
        ok, buf = cv2.imencode(ext, pixels)
        return CompressedImage(header=png.header, format=fmt, data=buf.tobytes())
    bad_image = [CompressedImage(header=png.header, format='jpeg'),        # empty
                 CompressedImage(header=png.header, format='png', data=b'no image'),
                 CompressedImage(header=png.header, format=png.format,     # truncated
                                 data=bytes(png.data)[:64]),
                 CompressedImage(header=png.header, format='png',          # IHDR's CRC
                                 data=claim[:29] + bytes(4) + claim[33:])]
    bad_encoding = [
        encoded(np.zeros((64, 512, 3), np.uint16), '.png', 'rgb16; png compressed bgr16'),
        encoded(np.zeros((64, 512), np.uint8), '.jpg', 'mono8; jpeg compressed mono8'),
        CompressedImage(header=png.header, format='rgb8; tiff compressed bgr8',
                        data=bytes(png.data))]
    # the second refused by its header's size, before decoding
    bad_size = [conv.compressed_image_to_msg(img[:, :256], stamp=now),
                CompressedImage(header=png.header, format='png', data=claim)]
    for msg in bad_image + bad_encoding + bad_size:
        pub.publish(msg)
    assert harness.spin_until(lambda: det.diag.problems('bad_image') == 4
                              and det.diag.problems('bad_image_encoding') == 3
                              and det.diag.problems('bad_image_size') == 2)
    # this visit had only bad images: dropped after image_timeout
    _visit(harness, 1.2, 2, stamp=now)
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 1, 5)
    assert harness.fingerprints == [] and det.diag.counts('images_received') == 0
    # the node keeps working: the next good one is paired
    stamp = harness.node.get_clock().now().to_msg()
    pub.publish(conv.compressed_image_to_msg(img, codec='png', stamp=stamp))
    _visit(harness, 1.2, 3, stamp=stamp)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert np.allclose(harness.fingerprints[0][1], rgb_histogram_3d(img), atol=1e-6)
    assert det.diag.problems('bad_image') == 4 and det.diag.problems('bad_image_encoding') == 3


def _jpeg_claiming(width: int, height: int) -> bytes:
    """An 8x8 baseline JPEG whose frame header (SOF0) claims ``width`` x ``height``."""
    import cv2
    data = bytearray(cv2.imencode('.jpg', np.zeros((8, 8, 3), np.uint8))[1].tobytes())
    i = data.index(b'\xff\xc0') + 5                          # SOF0: length, P, then Y, X
    data[i:i + 4] = height.to_bytes(2, 'big') + width.to_bytes(2, 'big')
    return bytes(data)


def test_a_compressed_panorama_declared_too_large_is_refused_before_decoding(
        harness, monkeypatch):
    # a few hundred bytes declaring 60000 x 60000 (10.8 GB decoded): OpenCV allocated the
    # image (up to its gigapixel limit) before the size checks or the memory cap saw it
    import cv2
    img = wean_hall.panoramas()[0][0]           # loaded (decoded) before the count starts
    decoded = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, 'imdecode', lambda buf, flags: decoded.append(len(buf))
                        or real(buf, flags))
    det = _detector(harness, kind='colour', image_transport='compressed', image_buffer_mb=1)
    harness.wait_matched(det, images=False)
    pub = _compressed_publisher(harness, det)
    now = harness.node.get_clock().now().to_msg()
    huge = [CompressedImage(format='png', data=_png_claiming(60000, 60000)),
            CompressedImage(format='rgb8; jpeg compressed bgr8',
                            data=_jpeg_claiming(60000, 60000)),
            CompressedImage(format='png', data=_png_claiming(1000, 400))]  # 1.2 MB > 1 MB
    for msg in huge:
        msg.header.stamp = now
        pub.publish(msg)
    assert harness.spin_until(lambda: det.diag.problems('image_too_large') == 3)
    assert decoded == []                                    # none reached OpenCV
    # image_width / image_height come first, still before decoding
    assert det.set_parameters([Parameter('image_width', value=512)])[0].successful
    pub.publish(CompressedImage(header=huge[0].header, format='jpeg',
                                data=_jpeg_claiming(60000, 64)))
    assert harness.spin_until(lambda: det.diag.problems('bad_image_size') == 1)
    assert decoded == [] and det.diag.problems('image_too_large') == 3
    # no PNG or JPEG header (a BMP): decoded, then checked as well
    bmp = cv2.imencode('.bmp', np.zeros((700, 512, 3), np.uint8))[1]   # 1.08 MB decoded
    pub.publish(CompressedImage(header=huge[0].header, format='', data=bmp.tobytes()))
    assert harness.spin_until(lambda: det.diag.problems('image_too_large') == 4)
    assert len(decoded) == 1
    # a panorama that fits is taken
    pub.publish(conv.compressed_image_to_msg(img, codec='png', stamp=now))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 1)
    assert len(decoded) == 2 and det.diag.problems('bad_image') == 0


def _compressed_subscriptions(*remaps: str) -> tuple[dict, str]:
    """The topics a compressed colour detector subscribes with ``remaps``, and its lag text."""
    args = ['--ros-args'] + [a for r in remaps for a in ('-r', r)]
    with private_context() as ctx:
        det = PlaceDetector(context=ctx, cli_args=args,
                            parameter_overrides=[Parameter('kind', value='colour'),
                                                 Parameter('image_transport',
                                                           value='compressed')])
        try:
            return {s.topic_name: s.msg_type for s in det.subscriptions}, det._image_lag()
        finally:
            det.destroy_node()


def test_the_compressed_topic_follows_the_remapped_base_topic():
    # as image_transport: remapping camera/panorama moves camera/panorama/compressed too
    topics, _ = _compressed_subscriptions('__ns:=/robot1', 'camera/panorama:=cam/pano')
    assert topics.get('/robot1/cam/pano/compressed') is CompressedImage
    assert not any(t.endswith('pano') for t in topics)


def test_the_panorama_topic_named_in_warnings_is_the_one_subscribed():
    # a remapping of the compressed topic itself applies to the subscription; the start-up
    # log and the missing_image warnings named the unremapped /camera/panorama/compressed
    topics, lag = _compressed_subscriptions('camera/panorama/compressed:=/cam/compressed')
    assert topics.get('/cam/compressed') is CompressedImage
    assert lag == 'no panorama received yet on /cam/compressed'


def test_the_panorama_is_paired_with_the_first_meet_scan_when_enter_after_is_2(harness):
    # the visit's radius is the first meet scan's, so is the stamp the image must match;
    # before, the second scan's stamp (0.4 s later) missed the panorama: dropped
    det = _detector(harness, kind='colour', enter_after=2, image_timeout=0.5)
    harness.wait_matched(det)
    img = wean_hall.panoramas()[7][0]
    t0 = harness.node.get_clock().now().nanoseconds * 1e-9
    first = conv.seconds_to_stamp(t0)
    harness.image_pub.publish(conv.image_to_msg(img, stamp=first))
    rng = np.random.default_rng(3)
    for _ in range(3):
        harness.scan(gvg.corridor_scan(1.0, seed=rng))
    harness.scan(gvg.meet_point_scan(1.5, seed=rng), first)
    harness.scan(gvg.meet_point_scan(1.5, seed=rng), conv.seconds_to_stamp(t0 + 0.4))
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1, 5)
    harness.spin_for(0.7)                              # past the visit's image_timeout
    assert det.diag.problems('missing_image') == 0
    assert len(harness.fingerprints) == 1
    assert np.allclose(harness.fingerprints[0][1], rgb_histogram_3d(img), atol=1e-6)


def test_the_panorama_stays_while_a_visit_is_being_entered(harness):
    # enter_after 3, meet scans 0.2 s apart: the visit (stamped at its first meet scan)
    # is reported 0.4 s after its panorama; the scans between must not evict it
    det = _detector(harness, kind='colour', enter_after=3, image_timeout=0.5)
    harness.wait_matched(det)
    img = wean_hall.panoramas()[7][0]
    t0 = _now_s(harness)
    harness.image_pub.publish(conv.image_to_msg(img, stamp=_stamp_at(t0)))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 1)
    rng = np.random.default_rng(3)
    for j in (3, 2, 1):
        harness.scan(gvg.corridor_scan(1.0, seed=rng), _stamp_at(t0 - 0.2 * j))
    for j in range(3):
        harness.scan(gvg.meet_point_scan(1.5, seed=rng), _stamp_at(t0 + 0.2 * j))
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1, 5)
    assert det.diag.problems('missing_image') == 0
    assert np.allclose(harness.fingerprints[0][1], rgb_histogram_3d(img), atol=1e-6)


def test_image_arriving_after_the_scan_is_waited_for(harness):
    det = _detector(harness, kind='both', image_timeout=2.0)
    harness.wait_matched(det)
    img = wean_hall.panoramas()[2][0]
    assert _value(det, 'visits_pending') == '0'
    stamp = _visit(harness, 2.16, 5)
    harness.spin_for(0.3)
    assert harness.fingerprints == [] and _value(det, 'visits_pending') == '1'
    harness.image_pub.publish(conv.image_to_msg(img, stamp=stamp))
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert _value(det, 'visits_pending') == '0'
    kind, fp = harness.fingerprints[0]
    assert kind == 'sonar_radius+rgb_hist_5x5x5' and fp.shape == (126,)
    assert fp[0] == pytest.approx(2.16, abs=0.02)
    assert np.allclose(fp[1:], rgb_histogram_3d(img), atol=1e-6)


def test_bad_images_and_missing_image(harness):
    det = _detector(harness, kind='colour', image_timeout=0.3, image_width=512,
                    image_height=64)
    harness.wait_matched(det)
    img = wean_hall.panoramas()[0][0]
    # mono8 and wrong-size images: counted, dropped
    now = harness.node.get_clock().now().to_msg()
    mono = Image(height=64, width=512, encoding='mono8', step=512, data=bytes(64 * 512))
    mono.header.stamp = now
    harness.image_pub.publish(mono)
    harness.image_pub.publish(conv.image_to_msg(img[:32], stamp=now))
    assert harness.spin_until(lambda: det.diag.problems('bad_image_size') == 1
                              and det.diag.problems('bad_image_encoding') == 1)
    # this visit has only bad images -> after image_timeout it is dropped and counted
    _visit(harness, 1.2, 2, stamp=now)
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 1, 5)
    assert harness.fingerprints == [] and _value(det, 'visits_pending') == '0'
    # the next good visit is published
    stamp = harness.node.get_clock().now().to_msg()
    harness.image_pub.publish(conv.image_to_msg(img, encoding='bgr8', stamp=stamp))
    _visit(harness, 1.2, 3, stamp=stamp)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert np.allclose(harness.fingerprints[0][1], rgb_histogram_3d(img), atol=1e-6)
    assert det.diag.counts('visits_detected') == 2


def test_invalid_parameters_are_rejected():
    with private_context() as ctx:
        with pytest.raises(InputError, match='kind'):
            PlaceDetector(context=ctx, parameter_overrides=[Parameter('kind', value='sift')])
        with pytest.raises(InvalidParameterValueException, match='image_width'):
            PlaceDetector(context=ctx,
                          parameter_overrides=[Parameter('image_width', value=-1)])
        with pytest.raises(InputError, match='colour_histogram must be rgb or chromaticity'):
            PlaceDetector(context=ctx, parameter_overrides=[Parameter('colour_histogram',
                                                                      value='grey')])
        with pytest.raises(InputError, match='image_transport must be raw or compressed'):
            PlaceDetector(context=ctx, parameter_overrides=[Parameter('image_transport',
                                                                      value='theora')])
        det = PlaceDetector(context=ctx)
        res = det.set_parameters([Parameter('sensor_qos', value='fast')])
        assert not res[0].successful and 'sensor_qos' in res[0].reason
        assert det.set_parameters([Parameter('tolerance', value=0.1)])[0].successful
        assert not det.set_parameters([Parameter('tolerance', value=5.0)])[0].successful
        det.destroy_node()


def _sized(height, width):
    return conv.image_to_msg(np.zeros((height, width, 3), np.uint8))


def _record_problems(det):
    """Record (cause, message) of every problem the detector reports."""
    got = []
    report = det.diag.problem

    def problem(cause, message):
        got.append((cause, message))
        return report(cause, message)
    det.diag.problem = problem
    return got


def _set_one_at_a_time(harness, det, mode, **values):
    """Set parameters one at a time, as ``ros2 param set`` / ``ros2 param load`` do:
    separate ``set_parameters`` calls, one non-atomic list, or the SetParameters service."""
    params = [Parameter(k, value=v) for k, v in values.items()]
    if mode == 'calls':
        results = [det.set_parameters([prm])[0] for prm in params]
    elif mode == 'list':
        results = det.set_parameters(params)
    else:
        client = harness.node.create_client(SetParameters, '/place_detector/set_parameters')
        assert harness.spin_until(lambda: client.service_is_ready(), 10)
        future = client.call_async(SetParameters.Request(
            parameters=[prm.to_parameter_msg() for prm in params]))
        assert harness.spin_until(future.done, 10)
        results = future.result().results
        harness.node.destroy_client(client)
    assert [(r.successful, r.reason) for r in results] == [(True, '')] * len(params)
    for k, v in values.items():
        assert det.get_parameter(k).value == v and det._params[k] == v


@pytest.mark.parametrize('mode', ['calls', 'list', 'service'])
def test_image_size_set_one_at_a_time_applies(harness, mode):
    """From the default 0/0 (any size) to 64x32 and back, one parameter at a time."""
    det = _detector(harness, kind='colour')
    harness.wait_matched(det)
    _set_one_at_a_time(harness, det, mode, image_width=64, image_height=32)
    for h, w in ((32, 48), (16, 64), (32, 64)):  # wrong width, wrong height, right
        harness.image_pub.publish(_sized(h, w))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 1
                              and det.diag.problems('bad_image_size') == 2)
    _set_one_at_a_time(harness, det, mode, image_width=0, image_height=0)
    harness.image_pub.publish(_sized(16, 48))  # any size again
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 2)
    assert det.diag.problems('bad_image_size') == 2


def test_width_only_constraint_checks_only_the_width(harness):
    """Each dimension is checked on its own, 0 = any; every intermediate state holds."""
    det = _detector(harness, kind='colour', image_width=64)  # valid at start-up too
    harness.wait_matched(det)
    problems = _record_problems(det)
    for h, w in ((16, 64), (48, 64), (16, 32)):
        harness.image_pub.publish(_sized(h, w))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 2
                              and det.diag.problems('bad_image_size') == 1)
    assert problems == [('bad_image_size',
                         'dropped a 32x16 panorama; expected width 64 (any height)')]
    # to height only, one at a time: 64x16 in between, then any width, height 16
    assert det.set_parameters([Parameter('image_height', value=16)])[0].successful
    harness.image_pub.publish(_sized(16, 32))
    assert harness.spin_until(lambda: det.diag.problems('bad_image_size') == 2)
    assert problems[-1] == ('bad_image_size', 'dropped a 32x16 panorama; expected 64x16')
    assert det.set_parameters([Parameter('image_width', value=0)])[0].successful
    for h, w in ((16, 32), (48, 64)):
        harness.image_pub.publish(_sized(h, w))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 3
                              and det.diag.problems('bad_image_size') == 3)
    assert problems[-1] == ('bad_image_size',
                            'dropped a 64x48 panorama; expected height 16 (any width)')


@pytest.mark.parametrize('name', ['image_width', 'image_height'])
def test_negative_image_size_is_rejected_with_a_reason(name):
    with node_in_private_context(PlaceDetector, **{name: 64}) as det:
        for results in (det.set_parameters([Parameter(name, value=-1)]),
                        [det.set_parameters_atomically([Parameter(name, value=-1)])]):
            assert not results[0].successful and name in results[0].reason
            assert det.get_parameter(name).value == 64 and det._params[name] == 64
        # the node's own check gives the reason too (start-up and runtime validation)
        reason = PlaceDetector._check({**det._params, name: -1})
        assert reason and name in reason and '0 = any' in reason
        assert PlaceDetector._check({**det._params, name: 0}) is None


@pytest.mark.parametrize('name,value', [('kind', 'both'), ('bins', 4),
                                        ('colour_histogram', 'chromaticity'),
                                        ('sensor_qos', 'reliable'),
                                        ('image_transport', 'compressed'), ('enter_after', 2),
                                        ('exit_after', 3), ('image_buffer', 10),
                                        ('hold_unmatched', 5)])
def test_startup_parameters_are_rejected_at_runtime(name, value):
    with node_in_private_context(PlaceDetector) as det:
        tolerance = det.get_parameter('tolerance').value
        assert_read_at_startup(det, name, value)
        # atomically with a live parameter: all rejected, the live one too
        res = det.set_parameters_atomically([Parameter('tolerance', value=0.1),
                                             Parameter(name, value=value)])
        assert not res.successful and name in res.reason
        assert det.get_parameter('tolerance').value == tolerance


def test_another_spelling_of_the_running_kind_is_no_change():
    with node_in_private_context(PlaceDetector, kind='sonar') as det:
        assert det.set_parameters([Parameter('kind', value='sonar_radius')])[0].successful
        assert det.kind == 'sonar'
        res = det.set_parameters([Parameter('kind', value='rgb_hist_5x5x5')])[0]
        assert not res.successful and 'read at start-up' in res.reason


def test_an_invalid_startup_value_at_runtime_is_rejected_with_what_is_wrong():
    # before: 'restart the node to change it', and the restart refused the value
    with node_in_private_context(PlaceDetector) as det:
        for name, value, why in (('kind', 'colr', 'kind must be sonar, colour or both'),
                                 ('colour_histogram', 'hsv', 'colour_histogram must be rgb'),
                                 ('sensor_qos', 'fast', 'sensor_qos must be sensor_data')):
            res = det.set_parameters([Parameter(name, value=value)])[0]
            assert not res.successful and res.reason.startswith(why), res.reason
            assert det.get_parameter(name).value == det._params[name] != value


def test_a_kind_label_is_the_label_published_or_refused():
    """A ``kind`` given as a label is the label the node publishes: one that ``bins`` or
    ``colour_histogram`` contradict is refused with the reason (it published another
    label, which a mapper of that kind drops), the chromaticity labels are accepted."""
    with private_context() as ctx:
        for kind, extra in (('rgb_hist_5x5x5', {'bins': 6}),
                            ('rgb_hist_5x5x5', {'colour_histogram': 'chromaticity'}),
                            ('sonar_radius+rgb_chroma_5x5x5', {})):
            params = [Parameter(k, value=v) for k, v in {'kind': kind, **extra}.items()]
            with pytest.raises(InputError, match=re.escape(f"kind {kind!r} is not the label")):
                PlaceDetector(context=ctx, parameter_overrides=params)
        for kind, extra, label in (
                ('rgb_chroma_5x5x5', {'colour_histogram': 'chromaticity'}, 'rgb_chroma_5x5x5'),
                ('sonar_radius+rgb_hist_6x6x6', {'bins': 6}, 'sonar_radius+rgb_hist_6x6x6')):
            params = [Parameter(k, value=v) for k, v in {'kind': kind, **extra}.items()]
            det = PlaceDetector(context=ctx, parameter_overrides=params)
            assert det.label == label
            det.destroy_node()
    with node_in_private_context(PlaceDetector, kind='colour', bins=6) as det:
        res = det.set_parameters([Parameter('kind', value='rgb_hist_5x5x5')])[0]
        assert not res.successful and 'is not the label' in res.reason
        assert det.set_parameters([Parameter('kind', value='rgb_hist_6x6x6')])[0].successful
        assert det.label == 'rgb_hist_6x6x6'


def test_a_label_no_bins_fit_is_no_kind():
    """A label the fingerprint core does not know (0 or more than 64 bins) or spells
    otherwise (zero-padded bins) is refused as no kind at all, not as a label that other
    ``bins`` would fit: no ``bins`` makes the detector publish it."""
    with private_context() as ctx:
        for kind, extra in (('rgb_hist_0x0x0', {}), ('rgb_hist_05x05x05', {}),
                            ('sonar_radius+rgb_chroma_65x65x65',
                             {'colour_histogram': 'chromaticity'})):
            params = [Parameter(k, value=v) for k, v in {'kind': kind, **extra}.items()]
            with pytest.raises(InputError, match=re.escape(
                    f'kind must be sonar, colour or both (or sonar_radius, rgb_hist_5x5x5, '
                    f'sonar_radius+rgb_hist_5x5x5, other bins or rgb_chroma_NxNxN), '
                    f'got {kind!r}')):
                PlaceDetector(context=ctx, parameter_overrides=params)


def test_bins_stay_fixed_while_live_parameters_apply(harness):
    """A runtime ``bins`` change is refused (the label would lie about the length); the
    live ``exposure_compensation`` applies to the next visit."""
    det = _detector(harness, kind='colour')
    harness.wait_matched(det)
    img = wean_hall.panoramas()[3][0]
    assert not np.allclose(rgb_histogram_3d(img), rgb_histogram_3d(img, compensate=False))

    def visit(seed):
        stamp = harness.node.get_clock().now().to_msg()
        harness.image_pub.publish(conv.image_to_msg(img, stamp=stamp))
        _visit(harness, 1.4, seed, stamp=stamp)

    res = det.set_parameters([Parameter('bins', value=4)])[0]
    assert not res.successful and 'bins is read at start-up' in res.reason
    visit(0)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    kind, hist = harness.fingerprints[0]
    assert kind == 'rgb_hist_5x5x5' and hist.shape == (125,)
    assert np.allclose(hist, rgb_histogram_3d(img), atol=1e-6)

    assert det.set_parameters([Parameter('exposure_compensation', value=False)])[0].successful
    visit(1)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 2)
    kind, hist = harness.fingerprints[1]
    assert kind == 'rgb_hist_5x5x5' and hist.shape == (125,)
    assert np.allclose(hist, rgb_histogram_3d(img, compensate=False), atol=1e-6)


@pytest.mark.parametrize('kind, label', [('colour', 'rgb_chroma_5x5x5'),
                                         ('both', 'sonar_radius+rgb_chroma_5x5x5')])
def test_chromaticity_histograms_are_published_as_their_own_kind(harness, kind, label):
    """``colour_histogram: chromaticity`` publishes the chromaticity histogram under its
    own label, whatever ``exposure_compensation`` says."""
    det = _detector(harness, kind=kind, colour_histogram='chromaticity',
                    exposure_compensation=True)
    assert det.label == label
    harness.wait_matched(det)
    img = wean_hall.panoramas()[3][0]
    stamp = harness.node.get_clock().now().to_msg()
    harness.image_pub.publish(conv.image_to_msg(img, stamp=stamp))
    _visit(harness, 1.4, 0, stamp=stamp)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    got, x = harness.fingerprints[0]
    assert got == label and x.shape == (FingerprintSpace(label).dim,)
    hist = x[-125:]
    assert np.allclose(hist, chromaticity_histogram(img), atol=1e-6)
    assert not np.allclose(hist, rgb_histogram_3d(img), atol=1e-2)


def test_chromaticity_label_follows_the_bins(harness):
    det = _detector(harness, kind='colour', colour_histogram='chromaticity', bins=4)
    assert det.label == 'rgb_chroma_4x4x4'
    det = _detector(harness, kind='both', bins=3)
    assert det.label == 'sonar_radius+rgb_hist_3x3x3'


def test_live_min_directions_applies_to_the_next_scan(harness):
    det = _detector(harness, kind='sonar')
    harness.wait_matched(det, images=False)
    dead_end = gvg.dead_end_directions(0.5)  # three walls: a meet point of 3 directions
    _visit(harness, 1.3, 0, dirs=dead_end)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert det.set_parameters([Parameter('min_directions', value=4)])[0].successful
    _visit(harness, 1.3, 1, dirs=dead_end)
    harness.spin_for(0.3)
    assert len(harness.fingerprints) == 1  # three directions are no meet point any more
    assert det.detector.visits == 1


def test_min_range_ignores_the_robots_own_frame(harness):
    # four posts of the robot at 0.15 m, seen in every scan: each scan was a meet point
    # of radius 0.15, so the walk was one endless visit
    import dataclasses
    det = _detector(harness, kind='sonar', min_range=0.2)
    harness.wait_matched(det, images=False)
    rng = np.random.default_rng(4)

    def with_posts(s):
        r = s.ranges.copy()
        posts = np.arange(4) * (r.size // 4) + r.size // 8
        r[posts] = 0.15
        r[posts + 1] = -np.inf          # a driver's "nearer than range_min"
        return dataclasses.replace(s, ranges=r)
    radii = [1.25, 1.6]
    for r in radii:
        for _ in range(3):
            harness.scan(with_posts(gvg.corridor_scan(1.0, seed=rng)))
        for _ in range(2):
            harness.scan(with_posts(gvg.meet_point_scan(r, seed=rng)))
    for _ in range(3):
        harness.scan(with_posts(gvg.corridor_scan(1.0, seed=rng)))
    assert harness.spin_until(lambda: len(harness.fingerprints) >= 2)
    harness.spin_for(0.2)
    assert np.allclose([v[0] for _, v in harness.fingerprints], radii, atol=0.02)


def test_scans_with_a_too_close_beam_are_counted_as_they_give_no_visit(harness):
    # a driver that reports its own frame as -inf (nearer than range_min) gets no visit
    # at all; the count on /diagnostics says why, and min_range is the cure
    import dataclasses
    det = _detector(harness, kind='sonar')
    harness.wait_matched(det, images=False)
    rng = np.random.default_rng(5)

    def too_close(s):
        r = s.ranges.copy()
        r[r.size // 8] = -np.inf
        return dataclasses.replace(s, ranges=r)
    scans = [gvg.corridor_scan(1.0, seed=rng)] * 3 + [gvg.meet_point_scan(1.3, seed=rng)] * 2
    for s in scans + [gvg.corridor_scan(1.0, seed=rng)] * 3:
        harness.scan(too_close(s))
    assert harness.spin_until(lambda: det.diag.counts('scans_received') == 8)
    assert _value(det, 'scans_too_close') == '8' and det.detector.visits == 0
    det.set_parameters([Parameter('min_range', value=0.05)])
    for s in scans + [gvg.corridor_scan(1.0, seed=rng)] * 3:
        harness.scan(too_close(s))
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert _value(det, 'scans_too_close') == '8'


def test_default_sensor_qos_is_sensor_data_and_the_config_sets_reliable(harness):
    det = harness.add(PlaceDetector(context=harness.ctx,
                                    parameter_overrides=[Parameter('kind', value='both')]))
    assert det.get_parameter('sensor_qos').value == 'sensor_data'
    for topic in ('/sonar/scan', '/camera/panorama'):
        assert harness.spin_until(lambda t=topic: any(
            i.node_name == 'place_detector'
            for i in harness.node.get_subscriptions_info_by_topic(t)), 5)
        infos = [i for i in harness.node.get_subscriptions_info_by_topic(topic)
                 if i.node_name == 'place_detector']
        assert infos[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    cfg = yaml.safe_load((REPO / 'config' / 'place_detector.yaml').read_text())
    assert cfg['/**']['ros__parameters']['sensor_qos'] == 'reliable'


@pytest.mark.parametrize('kind,transport', [('sonar', 'raw'), ('both', 'raw'),
                                            ('both', 'compressed')])
def test_traversal_in_sensor_mode_gives_one_fingerprint_per_visit(harness, kind, transport):
    """The detector finds every place (spurs 0, 8, 10 included) in the traversal's scans;
    the compressed panoramas (PNG) give the same histograms as the raw ones."""
    length = 60
    tr = harness.add(Traversal(context=harness.ctx, parameter_overrides=[
        Parameter('length', value=length), Parameter('rate', value=300.0),
        Parameter('seed', value=5), Parameter('start_delay', value=0.3),
        Parameter('image_transport', value=transport),
        Parameter('sensor_qos', value='reliable')]))  # exact counts: lossless, as the config
    det = _detector(harness, kind=kind, image_transport=transport)
    assert harness.spin_until(lambda: tr.finished and len(harness.fingerprints) >= length
                              and len(harness.true_places) >= length, 30)
    harness.spin_for(0.3)
    assert len(harness.true_places) == length
    assert len(harness.fingerprints) == length
    assert {0, 8, 10} & set(harness.true_places)  # spurs visited and detected
    sonar = wean_hall.sonar_recordings()
    colour = wean_hall.colour_fingerprints()
    for place, (label, fp) in zip(harness.true_places, harness.fingerprints):
        assert np.min(np.abs(sonar[place] - fp[0])) < 0.02
        if kind == 'both':
            assert label == 'sonar_radius+rgb_hist_5x5x5'
            assert np.min(np.abs(colour[place] - fp[1:]).max(axis=1)) < 1e-6
    if kind == 'both':
        assert det.diag.counts('images_received') == length and det.diag.problems() == {}
        assert tr.diag.counts('panoramas_published') == length


class StderrWatcher:
    """Collects a subprocess's stderr (ROS logs) in a thread; wait for a text in it."""

    def __init__(self, proc):
        self.proc = proc
        self.text = ''
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stderr:
            with self._lock:
                self.text += line

    def wait_for(self, text, timeout=60.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if text in self.text:
                    return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f'{text!r} not seen; stderr: {self.text!r}')

    def finish(self, timeout=30.0):
        self.proc.wait(timeout=timeout)
        self._thread.join(timeout=2)
        return self.text


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_exit_cleanly_with_the_config_file(sig):
    proc = subprocess.Popen(
        [str(BIN / 'place_detector'), '--ros-args', '--params-file',
         str(REPO / 'config' / 'place_detector.yaml'), '-p', 'kind:=both'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    watch = StderrWatcher(proc)
    try:
        watch.wait_for('publishing sonar_radius+rgb_hist_5x5x5')
        time.sleep(0.3)
        proc.send_signal(sig)
        err = watch.finish()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert 'Traceback' not in err


def test_bad_parameter_exits_2_without_traceback():
    proc = subprocess.run([str(BIN / 'place_detector'), '--ros-args', '-p', 'tolerance:=1'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr and 'tolerance' in proc.stderr


def test_best_effort_publisher_is_reported_as_incompatible(harness):
    det = _detector(harness, kind='sonar', sensor_qos='reliable')
    pub = harness.node.create_publisher(LaserScan, 'sonar/scan', conv.sensor_qos())
    assert harness.spin_until(lambda: det.diag.problems('incompatible_qos') >= 1)
    harness.node.destroy_publisher(pub)


def test_default_qos_detects_from_a_best_effort_publisher(harness):
    """A real driver publishes best effort; the default sensor_data subscription matches."""
    det = harness.add(PlaceDetector(context=harness.ctx))  # kind sonar, sensor_qos default
    pub = harness.node.create_publisher(LaserScan, 'sonar/scan', conv.sensor_qos())
    assert harness.spin_until(lambda: pub.get_subscription_count() >= 1)
    harness.spin_for(0.2)
    s = gvg.meet_point_scan(1.8, seed=0)
    for msg in (gvg.corridor_scan(1.0, seed=1), s, s):
        pub.publish(conv.scan_to_msg(msg.ranges, msg.angle_min, msg.angle_increment))
        harness.spin_for(0.02)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert det.diag.problems('incompatible_qos') == 0


def test_namespaced_nodes(harness):
    """Relative topic names: traversal and detector in /robot1 talk to each other."""
    ns = '/robot1'
    got = []
    harness.node.create_subscription(Float32MultiArray, ns + '/place_fingerprint',
                                     got.append, conv.fingerprint_qos())
    reliable = Parameter('sensor_qos', value='reliable')  # exact count: lossless
    tr = harness.add(Traversal(context=harness.ctx, namespace=ns, parameter_overrides=[
        Parameter('length', value=5), Parameter('rate', value=200.0),
        Parameter('start_delay', value=0.3), reliable]))
    harness.add(PlaceDetector(context=harness.ctx, namespace=ns,
                              parameter_overrides=[reliable]))
    assert harness.spin_until(lambda: tr.finished and len(got) == 5, 15)
    assert harness.fingerprints == []  # nothing on the root namespace


def test_out_of_range_and_inconsistent_messages(harness):
    det = _detector(harness, kind='colour')
    harness.wait_matched(det)
    # every reading beyond range_max: no valid reading
    harness.scan_pub.publish(conv.scan_to_msg([20.0] * 36, -math.pi, math.radians(10),
                                              range_max=10.0))
    # zero angle increment
    harness.scan_pub.publish(conv.scan_to_msg([1.0] * 36, -math.pi, 0.0))
    # image whose data is shorter than step * height
    bad = conv.image_to_msg(np.zeros((4, 4, 3), np.uint8))
    bad.height = 8
    harness.image_pub.publish(bad)
    assert harness.spin_until(lambda: det.diag.problems('nan_scan') == 1
                              and det.diag.problems('bad_scan') == 1
                              and det.diag.problems('bad_image') == 1)


def _stamp_at(t):
    return conv.seconds_to_stamp(t)


def _now_s(harness):
    return harness.node.get_clock().now().nanoseconds * 1e-9


def test_visit_takes_the_nearest_image_as_soon_as_a_later_one_exists(harness):
    # neither image is within 1 ms of the visit; the later one closes the choice, long
    # before image_timeout, and the nearer of the two is the visit's panorama
    det = _detector(harness, kind='colour', image_timeout=30.0)
    harness.wait_matched(det)
    pans = wean_hall.panoramas()
    far, near = pans[1][0], pans[6][0]
    assert not np.allclose(rgb_histogram_3d(far), rgb_histogram_3d(near))
    t = _now_s(harness)
    harness.image_pub.publish(conv.image_to_msg(far, stamp=_stamp_at(t - 0.08)))
    harness.image_pub.publish(conv.image_to_msg(near, stamp=_stamp_at(t + 0.02)))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 2)
    _visit(harness, 1.4, 0, stamp=_stamp_at(t))
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1, 5)
    assert np.allclose(harness.fingerprints[0][1], rgb_histogram_3d(near), atol=1e-6)


def test_images_of_the_previous_visit_or_too_far_in_time_are_not_paired(harness):
    det = _detector(harness, kind='colour', image_timeout=0.3)
    harness.wait_matched(det)
    img = wean_hall.panoramas()[5][0]
    t = _now_s(harness)
    harness.image_pub.publish(conv.image_to_msg(img, stamp=_stamp_at(t)))
    _visit(harness, 1.4, 0, stamp=_stamp_at(t))          # its own image: published
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    # 60 ms later, within image_max_dt of that image, but it is the previous visit's
    _visit(harness, 1.4, 1, stamp=_stamp_at(t + 0.06))
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 1, 5)
    # an image 0.3 s before the visit: beyond image_max_dt (0.1 s)
    harness.image_pub.publish(conv.image_to_msg(img, stamp=_stamp_at(t + 0.7)))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 2)
    _visit(harness, 1.4, 2, stamp=_stamp_at(t + 1.0))
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 2, 5)
    harness.spin_for(0.2)
    assert len(harness.fingerprints) == 1 and det.diag.counts('visits_detected') == 3
    assert _value(det, 'visits_pending') == '0'


def test_missing_image_says_why_no_panorama_paired(harness):
    # a camera whose clock is 0.5 s behind the scanner's: every panorama is received and
    # every visit dropped. The warning named image_timeout as the window ("no panorama
    # within 0.3 s") and nothing of the offset; the window is image_max_dt
    det = _detector(harness, kind='colour', image_timeout=0.3)
    got = _record_problems(det)
    harness.wait_matched(det)
    _visit(harness, 1.4, 0)                            # no camera yet
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 1, 5)
    img = wean_hall.panoramas()[5][0]
    t = _now_s(harness)                       # the visit at t + 0.3, its panorama's
    for k in range(5):                        # stamps 0.5 s earlier, up to t - 0.12
        harness.image_pub.publish(conv.image_to_msg(img, stamp=_stamp_at(t - 0.2 + 0.02 * k)))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == 5)
    rng = np.random.default_rng(1)
    for dt in (0.0, 0.1, 0.2):
        harness.scan(gvg.corridor_scan(1.0, seed=rng), _stamp_at(t + dt))
    for dt in (0.3, 0.35):
        harness.scan(gvg.meet_point_scan(1.4, seed=rng), _stamp_at(t + dt))
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 2, 5)
    first, second = [m for cause, m in got if cause == 'missing_image']
    assert 'image_max_dt 0.1 s' in first and 'no panorama received yet' in first
    assert 'image_max_dt 0.1 s' in second and 'image_timeout 0.3 s' in second
    # the camera's offset, for the user to see: 0.47 s before the latest scan
    assert 'the newest panorama is stamped 0.47 s before the latest scan' in second
    assert harness.fingerprints == []


@pytest.mark.parametrize('transport, other, hint', [
    ('raw', '/camera/panorama/compressed', 'compressed'),
    ('compressed', '/camera/panorama', 'raw')])
def test_missing_image_names_a_camera_on_the_other_transport(harness, transport, other, hint):
    # a camera on the other transport's topic: before, only 'no panorama received yet'
    harness.node.destroy_publisher(harness.image_pub)
    harness.node.create_publisher(Image if hint == 'raw' else CompressedImage, other,
                                  conv.sensor_qos(reliable=True))
    det = _detector(harness, kind='colour', image_timeout=0.2, image_transport=transport)
    got = _record_problems(det)
    assert harness.spin_until(lambda: det.count_publishers(other) == 1
                              and det.count_publishers(det._image_topic) == 0)
    harness.wait_matched(det, images=False)
    _visit(harness, 1.4, 0)
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 1, 5)
    [message] = [m for cause, m in got if cause == 'missing_image']
    assert (f'(no panorama received yet on {det._image_topic}, which has no publisher; '
            f'{other} has one: set image_transport:={hint} to read it)') in message


def test_a_scan_with_some_invalid_beams_is_still_used(harness):
    det = _detector(harness, kind='sonar')
    harness.wait_matched(det, images=False)
    corridor = gvg.corridor_scan(1.0, seed=0)
    meet = gvg.meet_point_scan(1.6, seed=1)
    ranges = np.array(meet.ranges, dtype=float)
    ranges[[1, 20]] = math.nan                 # two beams without a valid reading
    for s in (corridor, corridor):
        harness.scan_pub.publish(conv.scan_to_msg(s.ranges, s.angle_min, s.angle_increment))
    for _ in range(2):
        harness.scan_pub.publish(conv.scan_to_msg(ranges, meet.angle_min,
                                                  meet.angle_increment))
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1)
    assert harness.fingerprints[0][1][0] == pytest.approx(1.6, abs=0.02)
    assert det.diag.problems() == {}


def _walk_with_images_ahead(harness, det, n_visits, spacing=0.5, shape=(8, 32)):
    """Publish every visit's panorama first, then the walk's scans (a backlogged detector).

    Visit ``k`` is stamped ``t0 + k * spacing``, its panorama exactly so; neighbours are
    further apart than ``image_max_dt``, so a visit can pair only with its own image.
    Returns the radii and the images, in visit order.
    """
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10 * n_visits,
                      reliability=ReliabilityPolicy.RELIABLE)
    scan_pub = harness.node.create_publisher(LaserScan, 'sonar/scan', deep)
    image_pub = harness.node.create_publisher(Image, 'camera/panorama', deep)
    assert harness.spin_until(lambda: scan_pub.get_subscription_count() > 0
                              and image_pub.get_subscription_count() > 0, 10)
    harness.spin_for(0.2)
    rng = np.random.default_rng(11)
    t0 = _now_s(harness)
    images = [rng.integers(0, 256, size=(*shape, 3), dtype=np.uint8) for _ in range(n_visits)]
    radii = [1.2 + 0.05 * (k % 10) for k in range(n_visits)]
    for k, img in enumerate(images):
        image_pub.publish(conv.image_to_msg(img, stamp=_stamp_at(t0 + k * spacing)))
    assert harness.spin_until(lambda: det.diag.counts('images_received') == n_visits, 20)

    def scan(s, t):
        scan_pub.publish(conv.scan_to_msg(s.ranges, s.angle_min, s.angle_increment,
                                          range_min=s.range_min, range_max=s.range_max,
                                          stamp=_stamp_at(t)))
    for k, r in enumerate(radii):
        t = t0 + k * spacing
        for j in (3, 2, 1):
            scan(gvg.corridor_scan(1.0, seed=rng), t - 0.1 * j)
        scan(gvg.meet_point_scan(r, seed=rng), t)
        scan(gvg.meet_point_scan(r, seed=rng), t + 0.1)
    return radii, images


def test_images_far_ahead_of_the_scans_are_kept_until_their_visit(harness):
    # 130 panoramas arrive before any scan (more than the old count-bounded buffer of
    # 100 held): each is still pairable, so each visit gets its own
    det = _detector(harness, kind='both', image_timeout=1.0)
    harness.wait_matched(det)
    radii, images = _walk_with_images_ahead(harness, det, 130)
    assert harness.spin_until(lambda: det.diag.counts('visits_detected') == len(radii)
                              and _value(det, 'visits_pending') == '0', 30)
    harness.spin_for(1.2)                                # past any visit's image_timeout
    assert det.diag.problems() == {}
    assert len(harness.fingerprints) == len(radii)
    got = np.array([fp for _, fp in harness.fingerprints])
    assert np.allclose(got[:, 0], radii, atol=0.02)
    want = np.array([rgb_histogram_3d(img) for img in images])
    assert np.allclose(got[:, 1:], want, atol=1e-6)      # each its own panorama, in order
    # the ones no later visit can pair with have left: only the last visit's remains
    assert _value(det, 'images_buffered') == '1'


def test_a_full_image_buffer_drops_the_oldest_and_counts_it(harness):
    # the memory cap: 8 panoramas ahead of the scans, room for 5; the 3 oldest go
    # (counted), so their visits miss them; the rest are paired
    det = _detector(harness, kind='colour', image_buffer=5, image_timeout=0.3)
    harness.wait_matched(det)
    _, images = _walk_with_images_ahead(harness, det, 8)
    assert det.diag.problems('image_buffer_full') == 3
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 3
                              and len(harness.fingerprints) == 5, 10)
    harness.spin_for(0.5)
    assert len(harness.fingerprints) == 5
    want = np.array([rgb_histogram_3d(img) for img in images[3:]])
    assert np.allclose(np.array([fp for _, fp in harness.fingerprints]), want, atol=1e-6)


def test_the_image_buffer_is_capped_in_megabytes_too(harness):
    # large panoramas (or a camera going on while the scans stopped): the count cap of
    # 500 alone would keep gigabytes. 300 kB each, 1 MB: room for 3 of the 5 ahead
    det = _detector(harness, kind='colour', image_buffer_mb=1, image_timeout=0.3)
    harness.wait_matched(det)
    _, images = _walk_with_images_ahead(harness, det, 5, shape=(200, 500))
    assert det.diag.problems('image_buffer_full') == 2
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 2
                              and len(harness.fingerprints) == 3, 10)
    want = np.array([rgb_histogram_3d(img) for img in images[2:]])
    assert np.allclose(np.array([fp for _, fp in harness.fingerprints]), want, atol=1e-6)


def test_lost_sensor_messages_are_counted_one_by_one():
    # A reliable writer that overwrote what a busy detector had not acknowledged: 61 scans
    # lost were reported in 5 events, and counted as 5 (the warning said 61).
    from types import SimpleNamespace
    from rclpy.event_handler import QoSSubscriptionEventType
    lost_type = QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST
    # (reliable: a best-effort subscription counts the gaps in the sequence numbers)
    with node_in_private_context(PlaceDetector, kind='colour', sensor_qos='reliable') as det:
        handlers = {sub.topic: [h for h in sub.event_handlers if h.event_type == lost_type]
                    for sub in det.subscriptions}
        if not handlers['sonar/scan']:
            pytest.skip('the middleware reports no lost messages')
        for topic, change in (('sonar/scan', 40), ('sonar/scan', 21), ('camera/panorama', 3)):
            handlers[topic][0].callback(SimpleNamespace(total_count=change,
                                                        total_count_change=change))
        assert det.diag.problems('sensor_message_lost') == 64


def test_every_cause_the_detector_counts_is_named_by_its_kind():
    # a cause left out would be called a bad input on /diagnostics, whatever it is
    from topomap_ros.nodes import place_detector
    from topomap_ros.nodes._diagnostics import BAD_INPUT
    causes = problem_causes(place_detector)
    assert len(causes) == 12 and causes == set(place_detector.PROBLEM_KINDS)
    assert {c for c, k in place_detector.PROBLEM_KINDS.items() if k != BAD_INPUT} == {
        'incompatible_qos', 'sensor_message_lost', 'image_buffer_full', 'missing_image',
        'hold_overflow'}


def test_the_status_message_says_what_each_problem_is():
    # before: "bad input(s)" for a full hold, a QoS mismatch and lost messages alike
    from types import SimpleNamespace
    from rclpy.event_handler import QoSSubscriptionEventType
    h = Harness(fingerprints=False)                   # no mapper: the hold fills
    try:
        det = _detector(h, kind='sonar', hold_unmatched=1)
        assert h.spin_until(lambda: h.scan_pub.get_subscription_count() > 0, 10)
        best_effort = h.node.create_publisher(LaserScan, 'sonar/scan', conv.sensor_qos())
        assert h.spin_until(lambda: det.diag.problems('incompatible_qos') >= 1)
        h.node.destroy_publisher(best_effort)
        h.scan_pub.publish(LaserScan())               # empty
        for i, r in enumerate([1.17, 2.16, 1.68]):
            _visit(h, r, i)
        assert h.spin_until(lambda: det.diag.problems('hold_overflow') == 2)
        assert det.diag.problems('empty_scan') == 1
        mismatches = det.diag.problems('incompatible_qos')
        det.diag.publish()
        st = det.diag.status()
        assert st.message == (f'OK (1 bad input(s), {mismatches} QoS mismatch(es), 2 '
                              f'fingerprint(s) dropped (hold full) in total)'), st.message
        lost = [ev for sub in det.subscriptions for ev in sub.event_handlers
                if ev.event_type == QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST]
        if lost:                                      # the middleware reports lost ones
            lost[0].callback(SimpleNamespace(total_count=7, total_count_change=7))
            assert det.diag.status().message == (
                '7 sensor message(s) lost since the last report; last sensor_message_lost: '
                '7 message(s) lost on sonar/scan')
        # the keys are the causes', as before
        kv = {v.key: v.value for v in det.diag.status().values}
        assert (kv['problem/empty_scan'], kv['problem/hold_overflow']) == ('1', '2')
    finally:
        h.close()


def test_panoramas_dropped_and_visits_without_one_are_not_called_bad_inputs(harness):
    # a full image buffer drops good panoramas, and their visits go: nothing was bad
    det = _detector(harness, kind='colour', image_buffer=5, image_timeout=0.3)
    harness.wait_matched(det)
    _walk_with_images_ahead(harness, det, 8)
    assert harness.spin_until(lambda: det.diag.problems('missing_image') == 3
                              and len(harness.fingerprints) == 5, 10)
    det.diag.publish()
    assert det.diag.status().message == ('OK (3 panorama(s) dropped (buffer full), 3 '
                                         'visit(s) dropped (no panorama) in total)')


def _best_effort_scans(harness, pub, n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        s = gvg.corridor_scan(1.0, seed=rng)
        pub.publish(conv.scan_to_msg(s.ranges, s.angle_min, s.angle_increment,
                                     range_min=s.range_min, range_max=s.range_max))


def test_scans_a_best_effort_queue_overwrote_are_counted_as_lost(harness):
    # A best-effort stream faster than the detector: its keep-last 5 queue overwrites what
    # the node has not taken, and the middleware reports nothing. Before, 1007 of 3003
    # scans of a traversal at 2000 scans/s went so, and /diagnostics showed no loss
    # (only visits dropped without a panorama, 279 of 600).
    harness.node.destroy_publisher(harness.scan_pub)     # the one publisher: pub
    det = _detector(harness, kind='sonar', sensor_qos='sensor_data')
    pub = harness.node.create_publisher(LaserScan, 'sonar/scan', conv.sensor_qos())
    assert harness.spin_until(lambda: pub.get_subscription_count() > 0
                              and det.count_publishers('sonar/scan') == 1, 10)
    harness.spin_for(0.2)
    _best_effort_scans(harness, pub, 1)
    assert harness.spin_until(lambda: det.diag.counts('scans_received') == 1, 5)
    _best_effort_scans(harness, pub, 20, seed=1)   # not taken while they come
    time.sleep(0.3)
    harness.spin_for(0.5)
    got = det.diag.counts('scans_received')
    assert got <= 6                                # the queue's 5: the others were lost
    assert det.diag.problems('sensor_message_lost') == 21 - got
    det.diag.publish()
    assert det.diag.status().message == f'OK ({21 - got} sensor message(s) lost in total)'
    # and the node goes on
    s = gvg.meet_point_scan(1.5, seed=2)
    for msg in (s, s, gvg.corridor_scan(1.0, seed=3), gvg.corridor_scan(1.0, seed=4)):
        pub.publish(conv.scan_to_msg(msg.ranges, msg.angle_min, msg.angle_increment))
        harness.spin_for(0.05)
    assert harness.spin_until(lambda: len(harness.fingerprints) == 1, 5)
    assert det.diag.problems('sensor_message_lost') == 21 - got


def test_two_best_effort_publishers_numbers_are_no_gaps(harness):
    # each publisher numbers its own messages: interleaved, they are not losses
    harness.node.destroy_publisher(harness.scan_pub)
    det = _detector(harness, kind='sonar', sensor_qos='sensor_data')
    first = harness.node.create_publisher(LaserScan, 'sonar/scan', conv.sensor_qos())
    second = harness.node.create_publisher(LaserScan, 'sonar/scan', conv.sensor_qos())
    assert harness.spin_until(lambda: first.get_subscription_count() > 0
                              and second.get_subscription_count() > 0, 10)
    harness.spin_for(0.2)
    for pub, n in ((first, 10), (second, 1), (first, 1), (second, 1)):
        for _ in range(n):
            _best_effort_scans(harness, pub, 1)
            harness.spin_for(0.05)
    assert harness.spin_until(lambda: det.diag.counts('scans_received') == 13, 5)
    assert det.diag.problems('sensor_message_lost') == 0
    # the first one's next, once it is alone, comes after the second's number 2
    harness.node.destroy_publisher(second)
    assert harness.spin_until(lambda: det.count_publishers('sonar/scan') == 1, 5)
    _best_effort_scans(harness, first, 1)
    assert harness.spin_until(lambda: det.diag.counts('scans_received') == 14, 5)
    assert det.diag.problems('sensor_message_lost') == 0
    # from then on its gaps are losses again
    _best_effort_scans(harness, first, 1)
    assert harness.spin_until(lambda: det.diag.counts('scans_received') == 15, 5)
    _best_effort_scans(harness, first, 20)          # not taken while they come: 15 lost
    time.sleep(0.3)
    harness.spin_for(0.5)
    got = det.diag.counts('scans_received') - 15
    assert got <= 6 and det.diag.problems('sensor_message_lost') == 20 - got
