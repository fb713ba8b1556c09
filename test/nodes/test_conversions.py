"""Message <-> numpy conversions and QoS profiles of topomap_ros.nodes.conversions."""

import array
import math
import os

import numpy as np
import pytest

pytest.importorskip('rclpy')

from rclpy.qos import DurabilityPolicy, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image, LaserScan  # noqa: E402
from std_msgs.msg import Float32MultiArray, MultiArrayDimension  # noqa: E402

from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402


@pytest.mark.parametrize('kind,d', [('sonar_radius', 1), ('rgb_hist_5x5x5', 125),
                                    ('sonar_radius+rgb_hist_5x5x5', 126)])
def test_fingerprint_roundtrip(kind, d):
    rng = np.random.default_rng(3)
    x = rng.random(d)
    msg = conv.fingerprint_to_msg(kind, x)
    assert isinstance(msg.data, array.array)
    dim = msg.layout.dim[0]
    assert (dim.label, dim.size, dim.stride) == (kind, d, d)
    k, y = conv.fingerprint_from_msg(msg)
    assert k == kind
    assert y.dtype == np.float64 and y.shape == (d,)
    assert np.allclose(y, x, atol=1e-6)


def test_fingerprint_scalar_and_list_data():
    msg = conv.fingerprint_to_msg('sonar_radius', 1.25)
    assert list(msg.data) == [1.25]
    m2 = Float32MultiArray()
    m2.layout.dim = [MultiArrayDimension(label='sonar_radius', size=2, stride=2)]
    m2.data = [1.0, 2.5]
    assert conv.fingerprint_from_msg(m2)[1].tolist() == [1.0, 2.5]


@pytest.mark.parametrize('values', [[], [1.0, float('nan')], [float('inf')], [[1.0, 2.0]]])
def test_fingerprint_to_msg_rejects_bad_values(values):
    with pytest.raises(InputError):
        conv.fingerprint_to_msg('sonar_radius', values)


def test_fingerprint_to_msg_rejects_empty_kind():
    with pytest.raises(InputError, match='kind'):
        conv.fingerprint_to_msg('', [1.0])


def test_fingerprint_from_msg_skips_the_data_offset():
    # layout.data_offset elements of padding precede the fingerprint
    m = Float32MultiArray()
    m.layout.dim = [MultiArrayDimension(label='sonar_radius', size=1, stride=1)]
    m.layout.data_offset = 2
    m.data = [7.0, 9.0, 1.5]
    assert conv.fingerprint_from_msg(m) == ('sonar_radius', pytest.approx(np.array([1.5])))
    m.data = [7.0, 9.0]
    with pytest.raises(InputError, match='no data'):
        conv.fingerprint_from_msg(m)


def test_fingerprint_from_msg_errors():
    m = Float32MultiArray()
    m.data = [1.0]
    with pytest.raises(InputError, match='layout.dim'):
        conv.fingerprint_from_msg(m)
    m.layout.dim = [MultiArrayDimension(label='', size=1, stride=1)]
    with pytest.raises(InputError, match='empty'):
        conv.fingerprint_from_msg(m)
    m.layout.dim = [MultiArrayDimension(label='sonar_radius', size=2, stride=2)]
    with pytest.raises(InputError, match='size'):
        conv.fingerprint_from_msg(m)
    m.layout.dim = [MultiArrayDimension(label='sonar_radius', size=1, stride=1)]
    m.data = [float('nan')]
    with pytest.raises(InputError, match='NaN'):
        conv.fingerprint_from_msg(m)
    m.data = []
    with pytest.raises(InputError, match='no data'):
        conv.fingerprint_from_msg(m)


@pytest.mark.parametrize('encoding', ['rgb8', 'bgr8'])
def test_image_roundtrip(encoding):
    img = np.random.default_rng(0).integers(0, 256, (7, 11, 3), dtype=np.uint8)
    msg = conv.image_to_msg(img, encoding=encoding, frame_id='cam')
    assert (msg.height, msg.width, msg.step, msg.encoding) == (7, 11, 33, encoding)
    if encoding == 'bgr8':
        raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(7, 11, 3)
        assert np.array_equal(raw, img[:, :, ::-1])
    out = conv.image_from_msg(msg)
    assert out.dtype == np.uint8 and np.array_equal(out, img)


def _four_channel_msg(img: np.ndarray, encoding: str, step: int) -> Image:
    """A camera's rgba8 / bgra8 message of ``img`` (RGB), alpha 255, rows padded to step."""
    h, w, _ = img.shape
    colour = img[:, :, ::-1] if encoding == 'bgra8' else img
    pixels = np.concatenate([colour, np.full((h, w, 1), 255, np.uint8)], axis=2)
    rows = np.zeros((h, step), np.uint8)
    rows[:, :4 * w] = pixels.reshape(h, 4 * w)
    return Image(height=h, width=w, encoding=encoding, step=step, data=rows.tobytes())


@pytest.mark.parametrize('encoding', ['rgba8', 'bgra8'])
@pytest.mark.parametrize('padding', [0, 8])
def test_image_from_msg_drops_the_alpha_of_a_four_channel_camera(encoding, padding):
    img = np.random.default_rng(1).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    out = conv.image_from_msg(_four_channel_msg(img, encoding, 4 * 7 + padding))
    assert out.shape == (5, 7, 3) and np.array_equal(out, img)
    assert out.flags.c_contiguous
    msg = _four_channel_msg(img, encoding, 4 * 7)
    msg.step = 3 * 7
    msg.data = bytes(3 * 7 * 5)
    with pytest.raises(InputError, match='shorter than 4 \\* width'):
        conv.image_from_msg(msg)


def test_image_to_msg_writes_only_three_channel_encodings():
    with pytest.raises(InputError, match='rgba8'):
        conv.image_to_msg(np.zeros((4, 5, 3), np.uint8), encoding='rgba8')


def test_image_from_msg_with_row_padding():
    img = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = Image(height=2, width=3, encoding='rgb8', step=12)
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = img.reshape(2, 9)
    msg.data = padded.tobytes()
    assert np.array_equal(conv.image_from_msg(msg), img)


@pytest.mark.parametrize('encoding', ['rgb8', 'bgr8'])
def test_image_from_msg_returns_a_copy(encoding):
    msg = conv.image_to_msg(np.full((2, 3, 3), 7, np.uint8), encoding=encoding)
    out = conv.image_from_msg(msg)
    out[0, 0] = 200                               # before: rgb8 wrote through to msg.data
    assert bytes(msg.data) == bytes([7] * 18)
    assert out.flags.writeable and out.flags.c_contiguous


def test_image_from_msg_errors():
    img = np.zeros((4, 5, 3), np.uint8)
    msg = conv.image_to_msg(img)
    msg.encoding = 'mono8'
    with pytest.raises(conv.ImageEncodingError, match='mono8'):
        conv.image_from_msg(msg)
    msg = conv.image_to_msg(img)
    with pytest.raises(InputError, match='expected'):
        conv.image_from_msg(msg, expected_shape=(8, 5))
    msg.height = 5  # data now too short
    with pytest.raises(InputError, match='bytes'):
        conv.image_from_msg(msg)
    msg = conv.image_to_msg(img)
    msg.step = 3
    with pytest.raises(InputError, match='step'):
        conv.image_from_msg(msg)
    with pytest.raises(InputError, match='empty'):
        conv.image_from_msg(Image(encoding='rgb8'))


def test_image_step_shorter_than_a_row_is_refused_with_consistent_data():
    # data length = step * height, but a row needs 3 * width bytes: an InputError, not
    # a numpy reshape error escaping to the node
    msg = Image(height=2, width=3, encoding='rgb8', step=6)
    msg.data = bytes(12)
    with pytest.raises(InputError, match='shorter than 3 \\* width'):
        conv.image_from_msg(msg)


def test_image_to_msg_errors():
    with pytest.raises(InputError):
        conv.image_to_msg(np.zeros((4, 5), np.uint8))
    with pytest.raises(InputError):
        conv.image_to_msg(np.zeros((4, 5, 3), np.float32))
    with pytest.raises(InputError, match='encoding'):
        conv.image_to_msg(np.zeros((4, 5, 3), np.uint8), encoding='mono8')


# ----------------------------------------------------------------- compressed images

def _cv2_msg(pixels: np.ndarray, ext: str, fmt: str) -> CompressedImage:
    """A CompressedImage of ``pixels`` as OpenCV stores them (BGR order), format ``fmt``."""
    import cv2
    ok, buf = cv2.imencode(ext, pixels)
    assert ok
    return CompressedImage(format=fmt, data=buf.tobytes())


@pytest.mark.parametrize('codec', ['png', 'jpeg'])
def test_compressed_image_to_msg_writes_the_image_transport_format(codec):
    img = np.zeros((6, 9, 3), np.uint8)
    img[..., 0] = 250                                   # pure red: the order shows
    msg = conv.compressed_image_to_msg(img, codec=codec, frame_id='cam')
    assert isinstance(msg, CompressedImage) and isinstance(msg.data, array.array)
    assert msg.format == f'rgb8; {codec} compressed bgr8' and msg.header.frame_id == 'cam'
    import cv2
    raw = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_UNCHANGED)
    assert raw.shape == (6, 9, 3) and raw[..., 2].min() > 240 and raw[..., :2].max() < 10


def test_compressed_png_roundtrip_is_exact():
    img = np.random.default_rng(5).integers(0, 256, (7, 11, 3), dtype=np.uint8)
    out = conv.compressed_image_from_msg(conv.compressed_image_to_msg(img, codec='png'))
    assert out.dtype == np.uint8 and out.flags.c_contiguous and np.array_equal(out, img)


def test_compressed_jpeg_histograms_stay_near_the_raw_ones():
    # every Wean Hall panorama through JPEG at image_transport's default quality 95:
    # measured L1 distance of the histograms at most 0.193 (mean 0.076), below the
    # variation between the raw panoramas of one place (mean 0.27); 0.25 leaves room
    # for another libjpeg
    from topomap_ros.core import wean_hall
    from topomap_ros.core.fingerprints import rgb_histogram_3d

    worst = 0.0
    for imgs in wean_hall.panoramas().values():
        for img in imgs:
            out = conv.compressed_image_from_msg(conv.compressed_image_to_msg(img))
            assert out.shape == img.shape and out.dtype == np.uint8
            assert np.abs(out.astype(int) - img).mean() < 3       # RGB order kept
            worst = max(worst, np.abs(rgb_histogram_3d(out) - rgb_histogram_3d(img)).sum())
    assert 0 < worst <= 0.25


@pytest.mark.parametrize('fmt,swap', [
    ('rgb8; png compressed bgr8', True),      # image_transport, an rgb8 camera
    ('bgr8; png compressed bgr8', True),
    ('rgba8; png compressed bgr8', True),
    ('bgr8; png compressed rgb8', False),     # the encoder was given RGB
    ('png', True), ('jpeg', True), ('', True),  # no pattern: OpenCV's BGR, as image_transport
])
def test_compressed_image_from_msg_reads_the_channel_order_of_the_format(fmt, swap):
    img = np.random.default_rng(2).integers(0, 256, (5, 8, 3), dtype=np.uint8)
    stored = img[:, :, ::-1] if swap else img
    out = conv.compressed_image_from_msg(_cv2_msg(np.ascontiguousarray(stored), '.png', fmt))
    assert np.array_equal(out, img)


def test_compressed_image_from_msg_drops_the_alpha_of_a_four_channel_png():
    img = np.random.default_rng(3).integers(0, 256, (5, 8, 3), dtype=np.uint8)
    bgra = np.concatenate([img[:, :, ::-1], np.full((5, 8, 1), 9, np.uint8)], axis=2)
    out = conv.compressed_image_from_msg(_cv2_msg(bgra, '.png', 'png'))
    assert out.shape == (5, 8, 3) and out.flags.c_contiguous and np.array_equal(out, img)


def test_compressed_image_from_msg_errors():
    img = np.zeros((4, 5, 3), np.uint8)
    good = conv.compressed_image_to_msg(img, codec='png')
    with pytest.raises(InputError, match='empty') as err:
        conv.compressed_image_from_msg(CompressedImage(format='jpeg'))
    assert not isinstance(err.value, conv.ImageEncodingError)
    for data in (b'not an image', bytes(good.data)[:20]):   # garbage, truncated
        with pytest.raises(InputError, match='cannot be decoded') as err:
            conv.compressed_image_from_msg(CompressedImage(format='png', data=data))
        assert not isinstance(err.value, conv.ImageEncodingError)
    # intact images the pipeline does not read: bad_image_encoding in the node
    bad = [_cv2_msg(np.zeros((4, 5, 3), np.uint16), '.png', 'rgb16; png compressed bgr16'),
           _cv2_msg(np.zeros((4, 5), np.uint8), '.png', 'mono8; png compressed '),
           _cv2_msg(np.zeros((4, 5), np.uint8), '.jpg', 'jpeg'),
           CompressedImage(format='rgb8; tiff compressed bgr8', data=bytes(good.data)),
           CompressedImage(format='16UC1; compressedDepth png', data=bytes(good.data)),
           CompressedImage(format='h264', data=b'\x00\x00\x00\x01')]
    for msg, what in zip(bad, ['uint16', 'channel', 'channel', 'tiff', 'compressedDepth',
                               'h264']):
        with pytest.raises(conv.ImageEncodingError, match=what):
            conv.compressed_image_from_msg(msg)
    # a format outside the pattern whose data decodes is read (image_transport's fallback)
    assert conv.compressed_image_from_msg(
        CompressedImage(format='image/png', data=bytes(good.data))).shape == (4, 5, 3)


def _png_claiming(width: int, height: int) -> bytes:
    """An 8x8 PNG whose header (CRC fixed) claims ``width`` x ``height`` pixels."""
    import struct
    import zlib

    import cv2
    png = bytearray(cv2.imencode('.png', np.zeros((8, 8, 3), np.uint8))[1].tobytes())
    png[16:24] = struct.pack('>II', width, height)
    png[29:33] = struct.pack('>I', zlib.crc32(bytes(png[12:29])))
    return bytes(png)


def test_compressed_image_from_msg_turns_opencvs_refusal_into_an_input_error():
    # a header claiming more than OpenCV's pixel limit (2**30): cv2.imdecode raises
    # cv2.error, which escaped and stopped the node; now a bad_image like any undecodable
    with pytest.raises(InputError, match='cannot be decoded') as err:
        conv.compressed_image_from_msg(CompressedImage(format='png',
                                                       data=_png_claiming(40000, 30000)))
    assert not isinstance(err.value, conv.ImageEncodingError)


def _segment(code: int, payload: bytes) -> bytes:
    """A JPEG marker segment: 0xFF, ``code``, the length (counting itself), ``payload``."""
    return bytes([0xFF, code]) + (len(payload) + 2).to_bytes(2, 'big') + payload


def _with_app_segments(jpeg: bytes) -> bytes:
    """``jpeg`` with EXIF, ICC and comment segments, fill bytes and a TEM before its frame.

    The payloads hold the bytes of SOI, SOF0 and EOI markers: a reader that scans for
    them instead of skipping segments by their length finds a wrong or no size.
    """
    exif = b'Exif\0\0MM\0*' + b'\xff\xc0\x00\x11\x08\x00\x02\x00\x03\x03' + b'\xff\xd9' * 8
    icc = b'ICC_PROFILE\0\x01\x01' + b'\xff\xd8\xff' + bytes(300)
    extra = (_segment(0xE1, exif) + b'\xff\xff\xff' + _segment(0xE2, icc)   # fill bytes
             + b'\xff\x01' + _segment(0xFE, b'made \xff\xc2 here'))          # TEM, COM
    return jpeg[:2] + extra + jpeg[2:]


def test_decoding_a_corrupt_compressed_image_writes_nothing_to_stderr(capfd):
    # before: a line from libpng / libjpeg per image, a flaky camera's console full
    img = np.random.default_rng(4).integers(0, 256, (16, 32, 3), dtype=np.uint8)
    png = bytes(conv.compressed_image_to_msg(img, codec='png').data)
    bad_png = png[:60] + bytes(20) + png[80:]              # IDAT CRC error: not decoded
    jpeg = conv.compressed_image_to_msg(img, codec='jpeg')
    extra = bytes(jpeg.data[:-2]) + b'\x00' * 50 + b'\xff\xd9'  # decoded, with a warning
    capfd.readouterr()
    with pytest.raises(InputError, match='cannot be decoded'):
        conv.compressed_image_from_msg(CompressedImage(format='png', data=bad_png))
    out = conv.compressed_image_from_msg(CompressedImage(format=jpeg.format, data=extra))
    assert out.shape == img.shape
    os.write(2, b'stderr is back\n')
    assert capfd.readouterr().err == 'stderr is back\n'


@pytest.mark.parametrize('shape', [(1, 1, 3), (64, 512, 3), (37, 91, 3), (480, 640, 3),
                                   (1920, 3840, 3), (5, 7, 4), (9, 4, 1)])
def test_compressed_image_size_reads_a_png_header(shape):
    import cv2
    ok, buf = cv2.imencode('.png', np.zeros(shape, np.uint8))
    msg = CompressedImage(format='png', data=buf.tobytes())
    assert conv.compressed_image_size(msg) == (shape[1], shape[0], shape[2])
    decoded = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)         # the channels OpenCV gives
    assert decoded.shape[:2] == shape[:2] and (decoded.shape + (1,))[2] == shape[2]


@pytest.mark.parametrize('progressive', [False, True])
@pytest.mark.parametrize('app', [False, True])
@pytest.mark.parametrize('shape', [(1, 1, 3), (64, 512, 3), (37, 91, 3), (1920, 3840, 3),
                                   (9, 4, 1)])
def test_compressed_image_size_reads_a_jpeg_frame_header(shape, app, progressive):
    import cv2
    ok, buf = cv2.imencode('.jpg', np.zeros(shape, np.uint8),
                           [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)])
    data = buf.tobytes()
    sof = b'\xff\xc2' if progressive else b'\xff\xc0'      # SOF2 or SOF0 (baseline)
    assert sof in data
    if app:
        data = _with_app_segments(data)
        # still a JPEG OpenCV reads, of the same size
        assert cv2.imdecode(np.frombuffer(data, np.uint8),
                            cv2.IMREAD_UNCHANGED).shape[:2] == shape[:2]
    msg = CompressedImage(format='jpeg', data=data)
    assert conv.compressed_image_size(msg) == (shape[1], shape[0], shape[2])


def _claiming(codec: str, width: int, height: int) -> bytes:
    """A tiny PNG or JPEG whose header declares ``width`` x ``height`` (PNG: CRC fixed)."""
    if codec == 'png':
        return _png_claiming(width, height)
    import cv2
    data = bytearray(cv2.imencode('.jpg', np.zeros((8, 8, 3), np.uint8))[1].tobytes())
    i = data.index(b'\xff\xc0') + 5                          # SOF0: length, P, then Y, X
    data[i:i + 4] = height.to_bytes(2, 'big') + width.to_bytes(2, 'big')
    return bytes(data)


@pytest.mark.parametrize('codec', ['png', 'jpeg'])
def test_compressed_image_size_reads_a_huge_declared_size(codec):
    msg = CompressedImage(format=codec, data=_claiming(codec, 60000, 60000))
    assert len(msg.data) < 1000
    assert conv.compressed_image_size(msg) == (60000, 60000, 3)


@pytest.mark.parametrize('codec', ['png', 'jpeg'])
def test_compressed_image_size_of_a_truncated_header_is_none(codec):
    data = _claiming(codec, 60000, 60000)
    end = 33 if codec == 'png' else data.index(b'\xff\xc0') + 10   # the header's last byte
    for n in range(end):
        assert conv.compressed_image_size(CompressedImage(format=codec, data=data[:n])) \
            is None, n
    assert conv.compressed_image_size(CompressedImage(data=data[:end])) == (60000, 60000, 3)


def _crc_fixed(png: bytes) -> bytes:
    """``png`` with the CRC of its IHDR chunk recomputed."""
    import zlib
    return png[:29] + zlib.crc32(png[12:29]).to_bytes(4, 'big') + png[33:]


def test_compressed_image_size_of_other_data_is_none():
    import cv2
    png = _png_claiming(60000, 60000)
    jpeg = _claiming('jpeg', 60000, 60000)
    sof = jpeg.index(b'\xff\xc0')
    bmp = cv2.imencode('.bmp', np.zeros((4, 5, 3), np.uint8))[1].tobytes()
    for data in (b'', b'no image', bmp,
                 png[:29] + bytes(4) + png[33:],                 # IHDR's CRC broken
                 _png_claiming(0, 8),                            # width 0: invalid
                 _crc_fixed(png[:25] + b'\x05' + png[26:]),     # no such colour type
                 jpeg[:sof + 5] + b'\0\0' + jpeg[sof + 7:],      # height 0: defined by DNL
                 jpeg[:2] + b'\xff\xda' + jpeg[2:],              # a scan before any frame
                 jpeg[:2] + b'\xff\xd9' + jpeg[2:],              # EOI before any frame
                 jpeg[:2] + b'junk' + jpeg[2:],                  # no marker after SOI
                 jpeg[:2] + b'\xff\xe0\x00\x01' + jpeg[2:]):     # a length below 2
        assert conv.compressed_image_size(CompressedImage(data=data)) is None, data[:40]


def test_a_truncated_header_is_still_decoded(monkeypatch):
    # no size from the header: OpenCV decides, and a truncated image stays a bad_image
    import cv2
    calls = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, 'imdecode', lambda *a: calls.append(1) or real(*a))
    for codec in ('png', 'jpeg'):
        msg = CompressedImage(format=codec, data=_claiming(codec, 640, 480)[:20])
        assert conv.compressed_image_size(msg) is None
        with pytest.raises(InputError, match='cannot be decoded'):
            conv.compressed_image_from_msg(msg)
    assert len(calls) == 2


def test_compressed_image_to_msg_errors():
    with pytest.raises(InputError, match='shape'):
        conv.compressed_image_to_msg(np.zeros((4, 5), np.uint8))
    with pytest.raises(InputError, match='uint8'):
        conv.compressed_image_to_msg(np.zeros((4, 5, 3), np.float32))
    with pytest.raises(InputError, match='codec'):
        conv.compressed_image_to_msg(np.zeros((4, 5, 3), np.uint8), codec='tiff')
    with pytest.raises(InputError, match='jpeg_quality'):
        conv.compressed_image_to_msg(np.zeros((4, 5, 3), np.uint8), jpeg_quality=0)
    with pytest.raises(InputError, match='png_level'):
        conv.compressed_image_to_msg(np.zeros((4, 5, 3), np.uint8), codec='png',
                                     png_level=10)


def test_scan_roundtrip_and_masking():
    r = [1.0, 2.0, float('nan'), float('inf'), 20.0, 0.01]
    msg = conv.scan_to_msg(r, -math.pi, 0.5, range_min=0.05, range_max=10.0)
    assert isinstance(msg.ranges, array.array)
    assert msg.angle_max == pytest.approx(-math.pi + 2.5)
    ranges, angles = conv.scan_from_msg(msg)
    assert ranges[:2].tolist() == [1.0, 2.0]
    assert math.isnan(ranges[2]) and ranges[3] == math.inf
    assert math.isnan(ranges[4]) and math.isnan(ranges[5])  # out of [range_min, range_max]
    assert np.allclose(angles, -math.pi + 0.5 * np.arange(6))
    raw, _ = conv.scan_from_msg(msg, mask_out_of_range=False)
    assert raw[4] == 20.0


def test_scan_masking_keeps_the_limits_and_needs_a_positive_range_max():
    msg = conv.scan_to_msg([0.5, 10.0, 0.25, 10.5], 0.0, 0.1, range_min=0.5, range_max=10.0)
    ranges, _ = conv.scan_from_msg(msg)
    assert ranges[:2].tolist() == [0.5, 10.0]         # [range_min, range_max] is closed
    assert np.isnan(ranges[2:]).all()
    msg = conv.scan_to_msg([0.5, 20.0], 0.0, 0.1, range_min=1.0, range_max=0.0)
    ranges, _ = conv.scan_from_msg(msg)               # range_max 0: no valid interval given
    assert ranges.tolist() == [0.5, 20.0]


def test_scan_min_range_drops_nearer_returns_and_minus_inf():
    # the robot's own frame above the driver's range_min; -inf is nearer still
    msg = conv.scan_to_msg([0.15, -math.inf, 0.2, 1.0, math.inf], 0.0, 0.1,
                           range_min=0.05, range_max=10.0)
    ranges, _ = conv.scan_from_msg(msg, min_range=0.2)
    assert np.isnan(ranges[:2]).all()
    assert ranges[2:].tolist() == pytest.approx([0.2, 1.0, math.inf])   # float32 0.2 kept
    ranges, _ = conv.scan_from_msg(msg)               # 0: only range_min and range_max
    assert ranges[0] == pytest.approx(0.15) and ranges[1] == -math.inf


def test_scan_from_msg_errors():
    with pytest.raises(InputError, match='empty'):
        conv.scan_from_msg(LaserScan())
    msg = conv.scan_to_msg([1.0], float('nan'), 0.1)
    with pytest.raises(InputError, match='angle'):
        conv.scan_from_msg(msg)


def test_scan_angles_must_agree():
    msg = conv.scan_to_msg([1.0] * 72, -math.pi, math.radians(5))
    conv.scan_from_msg(msg)
    msg.angle_max = msg.angle_min + 72 * msg.angle_increment    # a driver's off-by-one
    conv.scan_from_msg(msg)
    msg.angle_max = math.pi
    msg.angle_increment = math.radians(1)         # downsampled, increment not updated
    with pytest.raises(InputError, match='angles disagree'):
        conv.scan_from_msg(msg)
    msg.angle_increment = math.radians(5)
    msg.angle_max = float('inf')
    with pytest.raises(InputError, match='not finite'):
        conv.scan_from_msg(msg)
    msg = conv.scan_to_msg([1.0] * 72, math.pi, -math.radians(5))   # clockwise ring
    assert conv.scan_from_msg(msg)[1][-1] == pytest.approx(math.pi - 71 * math.radians(5))


def test_stamp_conversion():
    st = conv.seconds_to_stamp(12.75)
    assert (st.sec, st.nanosec) == (12, 750_000_000)
    assert conv.stamp_to_seconds(st) == pytest.approx(12.75)
    st = conv.seconds_to_stamp(1.9999999999)        # rounds up to a whole second
    assert (st.sec, st.nanosec) == (2, 0)


def test_qos_profiles():
    assert conv.sensor_qos().reliability == ReliabilityPolicy.BEST_EFFORT
    assert conv.sensor_qos(reliable=True).reliability == ReliabilityPolicy.RELIABLE
    fp = conv.fingerprint_qos()
    assert fp.reliability == ReliabilityPolicy.RELIABLE and fp.depth >= 100
    m = conv.map_qos()
    assert (m.reliability, m.durability, m.depth) == (ReliabilityPolicy.RELIABLE,
                                                     DurabilityPolicy.TRANSIENT_LOCAL, 1)
    assert conv.event_qos().reliability == ReliabilityPolicy.RELIABLE
    t = conv.truth_qos()        # a late evaluation client still gets every visit
    assert (t.reliability, t.durability) == (ReliabilityPolicy.RELIABLE,
                                             DurabilityPolicy.TRANSIENT_LOCAL)
    assert t.depth >= 10_000
