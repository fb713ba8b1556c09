"""Conversions between ROS messages and the numpy types of the core, and the QoS profiles.

The nodes only convert and call: everything here turns a message into plain numpy
data (or back) and raises :class:`topomap_ros.core.errors.InputError` with a clear
message on malformed input, so a node can count the cause on ``/diagnostics`` and keep
running.

Messages
--------
``place_fingerprint`` (std_msgs/Float32MultiArray)
    One fingerprint of one place visit. ``layout.dim[0]`` names the kind in ``label``
    (``'sonar_radius'``, ``'rgb_hist_5x5x5'``, ``'sonar_radius+rgb_hist_5x5x5'``,
    ``'rgb_chroma_5x5x5'`` or ``'sonar_radius+rgb_chroma_5x5x5'``), with
    ``size = stride = D`` (the length of ``data``). See :func:`fingerprint_to_msg` and
    :func:`fingerprint_from_msg`.
``camera/panorama`` (sensor_msgs/Image)
    ``rgb8`` or ``bgr8`` (also read: ``rgba8``, ``bgra8``, whose alpha is dropped);
    :func:`image_from_msg` always returns RGB ``uint8`` (H, W, 3).
``camera/panorama/compressed`` (sensor_msgs/CompressedImage)
    The same panorama through image_transport's ``compressed`` transport: 8-bit colour
    JPEG or PNG, ``format`` as its publisher writes it (``rgb8; jpeg compressed bgr8``) or
    just ``jpeg`` / ``png``; :func:`compressed_image_from_msg` returns the same RGB
    ``uint8`` array, :func:`compressed_image_to_msg` writes one, and
    :func:`compressed_image_size` reads the size a PNG or JPEG header declares (to refuse
    one before decoding it).
``sonar/scan`` (sensor_msgs/LaserScan)
    A sonar ring; :func:`scan_from_msg` returns ``(ranges, angles)`` as float64 arrays.

QoS (the ROS interface table of the design)
-------------------------------------------
=========================  =====================================================
:func:`sensor_qos`          ``sonar/scan``, ``camera/panorama``: sensor data (best
                            effort, volatile, depth 5), or reliable depth 200 with
                            ``reliable=True`` (keep all for a reader).
:func:`fingerprint_qos`     ``place_fingerprint``: reliable, volatile, keep last 1000
                            (a burst of a replayed bag is not lost).
:func:`event_qos`           ``current_place``: reliable, volatile, keep last 1000.
:func:`truth_qos`           ``traversal/true_place``: reliable, transient local, keep
                            last 100 000 (a late evaluation client gets every visit).
:func:`map_qos`             ``topological_map`` and its markers: reliable,
                            transient local, depth 1 (REP-2003 latched map).
:func:`diagnostics_qos`     ``/diagnostics``: the default (reliable, volatile, depth 10).
=========================  =====================================================

Publishers and subscribers of one topic must use the same function, or at least
compatible settings (a reliable subscriber never matches a best-effort publisher).
"""

from __future__ import annotations

import array
import contextlib
import math
import os
import zlib
from typing import Sequence

import numpy as np
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import CompressedImage, Image, LaserScan
from std_msgs.msg import Float32MultiArray, MultiArrayDimension

from topomap_ros.core.errors import InputError

__all__ = [
    'SUPPORTED_ENCODINGS',
    'WRITE_ENCODINGS',
    'COMPRESSED_CODECS',
    'ImageEncodingError',
    'fingerprint_to_msg',
    'fingerprint_from_msg',
    'image_to_msg',
    'image_from_msg',
    'compressed_image_to_msg',
    'compressed_image_from_msg',
    'compressed_image_size',
    'scan_to_msg',
    'scan_from_msg',
    'stamp_to_seconds',
    'seconds_to_stamp',
    'sensor_qos',
    'fingerprint_qos',
    'event_qos',
    'truth_qos',
    'map_qos',
    'diagnostics_qos',
]

#: Image encodings :func:`image_from_msg` accepts: bytes per pixel, and whether blue
#: comes first. Many cameras publish a 4-channel image; its alpha carries no colour.
_PIXEL_LAYOUT = {'rgb8': (3, False), 'bgr8': (3, True), 'rgba8': (4, False), 'bgra8': (4, True)}
SUPPORTED_ENCODINGS = tuple(_PIXEL_LAYOUT)
#: Image encodings :func:`image_to_msg` writes.
WRITE_ENCODINGS = ('rgb8', 'bgr8')
#: Codecs of a sensor_msgs/CompressedImage :func:`compressed_image_from_msg` decodes and
#: :func:`compressed_image_to_msg` writes (image_transport's ``compressed`` transport).
COMPRESSED_CODECS = ('jpeg', 'png')
_CODEC_NAMES = COMPRESSED_CODECS + ('jpg',)


class ImageEncodingError(InputError):
    """An image in an encoding or a compressed format the conversions do not read.

    Raised instead of a plain :class:`~topomap_ros.core.errors.InputError` when the
    image may well be intact, only not 8-bit colour (``mono8``, a 16-bit PNG) or of
    another codec: a node tells the two apart (``bad_image_encoding`` vs.
    ``bad_image``).
    """


# --------------------------------------------------------------------------- fingerprints

def fingerprint_to_msg(kind: str, values: Sequence[float] | np.ndarray) -> Float32MultiArray:
    """Pack one fingerprint into a ``place_fingerprint`` message.

    Parameters
    ----------
    kind : str
        The fingerprint kind, e.g. ``'sonar_radius'``; stored in ``layout.dim[0].label``.
    values : array_like, shape (D,)
        The fingerprint, finite numbers.

    Returns
    -------
    std_msgs.msg.Float32MultiArray
        ``layout.dim = [MultiArrayDimension(label=kind, size=D, stride=D)]``.

    Raises
    ------
    InputError
        If ``kind`` is empty or ``values`` is empty, not 1-D or not finite.

    Examples
    --------
    >>> msg = fingerprint_to_msg('sonar_radius', [1.25])
    >>> msg.layout.dim[0].label, msg.layout.dim[0].size, list(msg.data)
    ('sonar_radius', 1, [1.25])
    """
    if not isinstance(kind, str) or not kind:
        raise InputError('fingerprint kind must be a non-empty string')
    arr = np.asarray(values, dtype=np.float32)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1 or arr.size == 0:
        raise InputError(f'fingerprint must be a non-empty 1-D array, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise InputError('fingerprint contains NaN or inf')
    msg = Float32MultiArray()
    d = int(arr.size)
    msg.layout.dim = [MultiArrayDimension(label=kind, size=d, stride=d)]
    msg.layout.data_offset = 0
    msg.data = array.array('f', arr.tobytes())
    return msg


def fingerprint_from_msg(msg: Float32MultiArray) -> tuple[str, np.ndarray]:
    """Unpack a ``place_fingerprint`` message.

    Parameters
    ----------
    msg : std_msgs.msg.Float32MultiArray

    Returns
    -------
    kind : str
        ``layout.dim[0].label``.
    values : numpy.ndarray, shape (D,), float64

    Raises
    ------
    InputError
        If the layout has no dimension, the label is empty, the size does not match the
        data, the data is empty, or it contains NaN/inf.
    """
    dims = list(msg.layout.dim)
    if not dims:
        raise InputError('place_fingerprint has no layout.dim (the kind label is missing)')
    kind = dims[0].label
    if not kind:
        raise InputError('place_fingerprint layout.dim[0].label (the kind) is empty')
    values = np.frombuffer(memoryview(msg.data).cast('B'), dtype=np.float32) \
        if isinstance(msg.data, array.array) else np.asarray(msg.data, dtype=np.float32)
    values = values[int(msg.layout.data_offset):].astype(np.float64)
    if values.size == 0:
        raise InputError(f'place_fingerprint of kind {kind!r} has no data')
    if int(dims[0].size) != values.size:
        raise InputError(f'place_fingerprint of kind {kind!r}: layout.dim[0].size = '
                         f'{dims[0].size} but {values.size} values')
    if not np.all(np.isfinite(values)):
        raise InputError(f'place_fingerprint of kind {kind!r} contains NaN or inf')
    return kind, values


# --------------------------------------------------------------------------- images

def _rgb_image(image_rgb: np.ndarray) -> np.ndarray:
    """``image_rgb`` as an array, checked to be a non-empty (H, W, 3) uint8 image."""
    img = np.asarray(image_rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] == 0 or img.shape[1] == 0:
        raise InputError(f'image must have shape (H, W, 3), got {img.shape}')
    if img.dtype != np.uint8:
        raise InputError(f'image must be uint8, got {img.dtype}')
    return img


def _bytes(data: object) -> np.ndarray:
    """An image message's ``data`` as uint8 (no copy of an ``array.array``)."""
    if isinstance(data, array.array):
        return np.frombuffer(memoryview(data).cast('B'), dtype=np.uint8)
    return np.frombuffer(bytes(data), np.uint8)


def image_to_msg(image_rgb: np.ndarray, *, encoding: str = 'rgb8', stamp=None,
                 frame_id: str = '') -> Image:
    """Pack an RGB ``uint8`` image into a sensor_msgs/Image.

    Parameters
    ----------
    image_rgb : numpy.ndarray, shape (H, W, 3), uint8
        Channels in RGB order.
    encoding : {'rgb8', 'bgr8'}
        Encoding of the message; with ``'bgr8'`` the channels are swapped.
    stamp : builtin_interfaces.msg.Time, optional
    frame_id : str

    Returns
    -------
    sensor_msgs.msg.Image

    Raises
    ------
    InputError
        On a wrong shape/dtype or an unsupported encoding.
    """
    img = _rgb_image(image_rgb)
    if encoding == 'bgr8':
        img = img[:, :, ::-1]
    elif encoding != 'rgb8':
        raise InputError(f'unsupported encoding {encoding!r}; use one of {WRITE_ENCODINGS}')
    img = np.ascontiguousarray(img)
    msg = Image()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = 3 * msg.width
    msg.data = array.array('B', img.tobytes())
    return msg


def image_from_msg(msg: Image, *, expected_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Unpack a sensor_msgs/Image (``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``) into RGB ``uint8``.

    Parameters
    ----------
    msg : sensor_msgs.msg.Image
    expected_shape : (int, int), optional
        Required (height, width); ``None`` accepts any non-empty size.

    Returns
    -------
    numpy.ndarray, shape (H, W, 3), uint8, RGB order (a copy).

    Raises
    ------
    InputError
        On another encoding (e.g. ``mono8``; an :class:`ImageEncodingError`), an empty
        image, a ``step`` shorter than a
        row (``3 * width``, or ``4 * width`` with alpha), a data length different from
        ``step * height``, or a size other than ``expected_shape``.
    """
    enc = msg.encoding
    if enc not in SUPPORTED_ENCODINGS:
        raise ImageEncodingError(f'unsupported image encoding {enc!r}; expected one of '
                         f'{", ".join(SUPPORTED_ENCODINGS)}')
    channels, blue_first = _PIXEL_LAYOUT[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h == 0 or w == 0:
        raise InputError(f'empty image ({h}x{w})')
    if step < channels * w:
        raise InputError(f'image step {step} is shorter than {channels} * width = '
                         f'{channels * w} ({enc})')
    raw = _bytes(msg.data)
    if raw.size != step * h:
        raise InputError(f'image data has {raw.size} bytes, expected step * height = '
                         f'{step} * {h} = {step * h}')
    if expected_shape is not None and (h, w) != tuple(expected_shape):
        raise InputError(f'image size {h}x{w} differs from the expected '
                         f'{expected_shape[0]}x{expected_shape[1]}')
    img = raw.reshape(h, step)[:, :channels * w].reshape(h, w, channels)[:, :, :3]
    if blue_first:
        img = img[:, :, ::-1]
    return np.array(img, order='C')       # a copy: never a view of msg.data


def compressed_image_to_msg(image_rgb: np.ndarray, *, codec: str = 'jpeg',
                            jpeg_quality: int = 95, png_level: int = 3, stamp=None,
                            frame_id: str = '') -> CompressedImage:
    """Compress an RGB ``uint8`` image into a sensor_msgs/CompressedImage.

    As image_transport's ``compressed`` publisher does with an ``rgb8`` image: the
    channels are compressed in OpenCV's order, and ``format`` says so
    (``'rgb8; jpeg compressed bgr8'``, ``'rgb8; png compressed bgr8'``).

    Parameters
    ----------
    image_rgb : numpy.ndarray, shape (H, W, 3), uint8
        Channels in RGB order.
    codec : {'jpeg', 'png'}
        PNG is lossless; JPEG changes the pixels (and so a histogram) a little.
    jpeg_quality : int
        1..100, image_transport's ``jpeg_quality`` (default 95).
    png_level : int
        0..9, image_transport's ``png_level`` (default 3).
    stamp : builtin_interfaces.msg.Time, optional
    frame_id : str

    Returns
    -------
    sensor_msgs.msg.CompressedImage

    Raises
    ------
    InputError
        On a wrong shape/dtype, an unsupported codec or a level out of range.

    Examples
    --------
    >>> msg = compressed_image_to_msg(np.zeros((4, 8, 3), np.uint8), codec='png')
    >>> msg.format
    'rgb8; png compressed bgr8'
    >>> compressed_image_from_msg(msg).shape
    (4, 8, 3)
    """
    import cv2

    img = _rgb_image(image_rgb)
    if codec == 'jpeg':
        if not 1 <= jpeg_quality <= 100:
            raise InputError(f'jpeg_quality must be 1..100, got {jpeg_quality}')
        ext, params = '.jpg', [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    elif codec == 'png':
        if not 0 <= png_level <= 9:
            raise InputError(f'png_level must be 0..9, got {png_level}')
        ext, params = '.png', [cv2.IMWRITE_PNG_COMPRESSION, int(png_level)]
    else:
        raise InputError(f'unsupported codec {codec!r}; use one of {COMPRESSED_CODECS}')
    ok, buf = cv2.imencode(ext, np.ascontiguousarray(img[:, :, ::-1]), params)
    if not ok:                      # not seen with an (H, W, 3) uint8 image
        raise InputError(f'OpenCV could not encode a {img.shape[1]}x{img.shape[0]} {codec}')
    msg = CompressedImage()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.format = f'rgb8; {codec} compressed bgr8'
    msg.data = array.array('B', buf.tobytes())
    return msg


def _compressed_layout(fmt: str) -> tuple[bool, bool]:
    """How to read a compressed image of ``format``: (blue first, codec known).

    image_transport's format is ``ORIG_PIXFMT; CODEC compressed [COMPRESSED_PIXFMT]``. The
    codec must be one read here (jpeg, png), and the decoded channels are in RGB order
    only if COMPRESSED_PIXFMT says so (``rgb8``: the encoder was given RGB, and OpenCV
    hands it back as it was). A format without the pattern (empty, ``jpeg``, ``png``) is
    read as image_transport reads it: OpenCV's BGR order, the codec taken from the data;
    it is "known" if it is empty or names jpeg or png.

    Raises
    ------
    ImageEncodingError
        On another codec in the pattern (``tiff``), or the ``compressedDepth`` transport.
    """
    _, sep, rest = fmt.partition(';')
    words = rest.split()
    if sep and len(words) >= 2 and words[1] == 'compressed':
        if words[0].lower() not in _CODEC_NAMES:
            raise ImageEncodingError(f'compressed image format {fmt!r}: codec {words[0]!r} '
                                     f'is not read (jpeg or png are)')
        packed = words[2] if len(words) >= 3 else ''
        return not packed.lower().startswith('rgb'), True
    if sep and words and words[0] == 'compressedDepth':
        raise ImageEncodingError(f'compressed image format {fmt!r}: a depth image '
                                 f'(compressedDepth transport), not a colour one')
    return True, fmt.strip().lower() in _CODEC_NAMES + ('',)


#: PNG colour type -> channels OpenCV decodes it into (IMREAD_UNCHANGED): grey+alpha
#: becomes BGRA, a palette BGR (BGRA if a later tRNS chunk adds alpha, not read here).
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 4, 6: 4}
_PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
#: JPEG markers without a length (ITU-T T.81 B.1.1.3, Table B.1): TEM, RST0-7, SOI, EOI.
_JPEG_STANDALONE = {0x01, *range(0xD0, 0xDA)}
#: SOFn, the frame headers (T.81 B.2.2): C0-CF but DHT (C4), JPG (C8) and DAC (CC).
_JPEG_SOF = set(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def _png_size(data: memoryview) -> tuple[int, int, int] | None:
    """(width, height, channels) of a PNG's IHDR chunk, which must come first.

    PNG specification (W3C, ISO/IEC 15948), 5.2 signature, 5.3 chunk layout, 11.2.1 IHDR:
    length 13, ``IHDR``, width, height (4 bytes each, big-endian, > 0), bit depth,
    colour type, compression, filter, interlace, then the CRC of type and data.
    """
    if len(data) < 33 or data[:8] != _PNG_SIGNATURE or data[8:16] != b'\0\0\0\rIHDR':
        return None
    if zlib.crc32(data[12:29]) != int.from_bytes(data[29:33], 'big'):
        return None                            # corrupt: OpenCV's to refuse
    width, height = int.from_bytes(data[16:20], 'big'), int.from_bytes(data[20:24], 'big')
    channels = _PNG_CHANNELS.get(data[25])
    if not width or not height or channels is None:
        return None
    return width, height, channels


def _jpeg_size(data: memoryview) -> tuple[int, int, int] | None:
    """(width, height, channels) of a JPEG's first SOFn marker segment.

    ITU-T T.81 (ISO/IEC 10918-1) Annex B: after SOI, each marker is 0xFF and a code,
    which any number of 0xFF fill bytes may precede (B.1.1.2); the standalone markers
    have no length (B.1.1.3), every other segment a 2-byte length counting itself.
    SOFn (B.2.2): length, precision P, lines Y, samples per line X, components Nf (Y = 0:
    the height comes later, in a DNL segment). A scan (SOS) before any SOFn: no frame.
    """
    if data[:2] != b'\xff\xd8':
        return None
    i, n = 2, len(data)
    while i < n:
        if data[i] != 0xFF:
            return None                        # no marker where one must be
        while i < n and data[i] == 0xFF:       # the marker's 0xFF and fill bytes
            i += 1
        if i >= n:
            return None
        code = data[i]
        i += 1
        if code in _JPEG_STANDALONE - {0xD8}:
            if code == 0xD9:                   # EOI before any frame
                return None
            continue
        if code in (0x00, 0xD8, 0xDA) or i + 2 > n:
            return None                        # stuffed byte, second SOI, SOS, truncated
        length = int.from_bytes(data[i:i + 2], 'big')
        if length < 2:
            return None
        if code in _JPEG_SOF:
            if length < 8 or i + 8 > n:
                return None
            height, width = (int.from_bytes(data[i + k:i + k + 2], 'big') for k in (3, 5))
            channels = data[i + 7]
            if not width or not height or not channels:
                return None
            return width, height, min(channels, 3)   # CMYK / YCCK decode to BGR
        i += length
    return None


def compressed_image_size(msg: CompressedImage) -> tuple[int, int, int] | None:
    """The size a compressed panorama's header declares, read without decoding it.

    PNG: its IHDR chunk; JPEG: its first SOFn marker segment. So a node can refuse an
    image of the wrong size, or too large to hold, before OpenCV allocates it: a few
    bytes can declare 60000 x 60000 pixels, and OpenCV only refuses more than about a
    gigapixel. The header may lie or the data be corrupt past it: the decoded image is
    to be checked as well.

    Parameters
    ----------
    msg : sensor_msgs.msg.CompressedImage

    Returns
    -------
    (int, int, int) or None
        ``(width, height, channels)``, channels as OpenCV decodes them (1 grey, 3 colour,
        4 with alpha; a PNG palette counts 3, 16-bit samples take twice the bytes), or
        ``None`` if the data is not a PNG or JPEG header this reads (truncated, corrupt,
        another codec): decode it to find out.
    """
    data = memoryview(_bytes(msg.data))
    return _png_size(data) or _jpeg_size(data)


@contextlib.contextmanager
def _stderr_silenced():
    """File descriptor 2 on /dev/null for the block (as it is, if it cannot be moved).

    libpng, libjpeg and OpenCV's own logger write a line to stderr for every corrupt
    image they are given (``libpng error: IDAT: CRC error``; ``Corrupt JPEG data: ...``
    also for a frame that still decodes): a flaky camera's stream would fill the console,
    where the detector warns once per cause. Python's own writes are buffered apart; a
    line another thread writes meanwhile is lost, the detector's executor has one.
    """
    try:
        saved = os.dup(2)
    except OSError:                 # no stderr to silence
        yield
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
        finally:
            os.close(null)
    except OSError:                 # no /dev/null: decoded as it is
        os.close(saved)
        yield
        return
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def compressed_image_from_msg(msg: CompressedImage) -> np.ndarray:
    """Decode a sensor_msgs/CompressedImage (8-bit colour JPEG or PNG) into RGB ``uint8``.

    The channel order follows the ``format`` convention of image_transport's
    ``compressed`` transport (``rgb8; jpeg compressed bgr8``; without the pattern, e.g.
    ``jpeg``, OpenCV's BGR); an alpha channel (a 4-channel PNG) is dropped.

    Parameters
    ----------
    msg : sensor_msgs.msg.CompressedImage

    Returns
    -------
    numpy.ndarray, shape (H, W, 3), uint8, RGB order.

    Raises
    ------
    ImageEncodingError
        If ``format`` names another codec (``tiff``, ``compressedDepth``; one outside the
        pattern, e.g. ``h264``, only if the data does not decode either), or the image is
        not 8-bit colour (grey, a 16-bit PNG).
    InputError
        If the data is empty or OpenCV cannot decode it (corrupt, truncated, or a header
        claiming more pixels than OpenCV decodes: its ``cv2.error`` does not escape).
    """
    import cv2

    blue_first, known = _compressed_layout(msg.format)
    raw = _bytes(msg.data)
    if raw.size == 0:
        raise InputError(f'empty compressed image (format {msg.format!r}, no data)')
    try:
        with _stderr_silenced():
            img = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED)
    except cv2.error as err:    # e.g. a header claiming more than CV_IO_MAX_IMAGE_PIXELS
        reason = getattr(err, 'err', '') or str(err).strip() or 'cv2.error'
        raise InputError(f'compressed image of {raw.size} bytes (format {msg.format!r}) '
                         f'cannot be decoded: OpenCV refused it ({reason})') from None
    if (img is None or img.size == 0) and not known:
        raise ImageEncodingError(f'compressed image format {msg.format!r} is not read '
                                 f'(and its {raw.size} bytes are no image OpenCV decodes): '
                                 f'expected jpeg or png')
    if img is None or img.size == 0:
        raise InputError(f'compressed image of {raw.size} bytes (format {msg.format!r}) '
                         f'cannot be decoded: corrupt, truncated or no image')
    if img.dtype != np.uint8:
        raise ImageEncodingError(f'compressed image (format {msg.format!r}) decodes to '
                                 f'{img.dtype} samples; only 8-bit images are read')
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        channels = 1 if img.ndim == 2 else img.shape[2]
        raise ImageEncodingError(f'compressed image (format {msg.format!r}) has '
                                 f'{channels} channel(s); only colour images are read')
    img = img[:, :, :3]
    if blue_first:
        img = img[:, :, ::-1]
    return np.ascontiguousarray(img)


# --------------------------------------------------------------------------- scans

def scan_to_msg(ranges: Sequence[float] | np.ndarray, angle_min: float, angle_increment: float,
                *, range_min: float = 0.0, range_max: float = 10.0, stamp=None,
                frame_id: str = 'sonar_ring', scan_time: float = 0.0) -> LaserScan:
    """Pack a range scan into a sensor_msgs/LaserScan.

    Parameters
    ----------
    ranges : array_like, shape (B,)
        Ranges in metres (NaN/inf allowed, per REP-117).
    angle_min, angle_increment : float
        Angle of the first beam and between beams (rad).
    range_min, range_max : float
        Valid range interval of the sensor.
    stamp : builtin_interfaces.msg.Time, optional
    frame_id : str
    scan_time : float
        Time between scans (s).

    Returns
    -------
    sensor_msgs.msg.LaserScan
    """
    r = np.asarray(ranges, dtype=np.float32).reshape(-1)
    msg = LaserScan()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.angle_min = float(angle_min)
    msg.angle_increment = float(angle_increment)
    msg.angle_max = float(angle_min + angle_increment * max(r.size - 1, 0))
    msg.time_increment = 0.0
    msg.scan_time = float(scan_time)
    msg.range_min = float(range_min)
    msg.range_max = float(range_max)
    msg.ranges = array.array('f', r.tobytes())
    return msg


def scan_from_msg(msg: LaserScan, *, mask_out_of_range: bool = True, min_range: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Unpack a sensor_msgs/LaserScan into ranges and beam angles.

    Parameters
    ----------
    msg : sensor_msgs.msg.LaserScan
    mask_out_of_range : bool
        Replace finite ranges outside ``[range_min, range_max]`` by NaN (when
        ``range_max > 0``). ``+inf`` / ``-inf`` (REP-117: no return / too close) are kept.
    min_range : float
        Also replace ranges below this by NaN (0: none), ``-inf`` included: returns of
        the robot's own frame that the driver's ``range_min`` lets through.

    Returns
    -------
    ranges : numpy.ndarray, shape (B,), float64
    angles : numpy.ndarray, shape (B,), float64
        ``angle_min + i * angle_increment``.

    Raises
    ------
    InputError
        If the scan has no ranges, a non-finite angle, or an ``angle_max`` that
        disagrees with ``angle_min + (B - 1) * angle_increment`` by more than one
        increment (so a scan whose increment was not updated after downsampling is
        refused instead of read with the wrong geometry).
    """
    if isinstance(msg.ranges, array.array):
        r = np.frombuffer(memoryview(msg.ranges).cast('B'), dtype=np.float32).astype(np.float64)
    else:
        r = np.asarray(msg.ranges, dtype=np.float64)
    if r.size == 0:
        raise InputError('empty scan (no ranges)')
    if not all(math.isfinite(a) for a in (msg.angle_min, msg.angle_max, msg.angle_increment)):
        raise InputError('scan angle_min, angle_max or angle_increment is not finite')
    end = msg.angle_min + (r.size - 1) * msg.angle_increment
    # one increment of slack: some drivers give angle_min + B * angle_increment
    if not abs(end - msg.angle_max) <= abs(msg.angle_increment) * (1 + 1e-4) + 1e-6:
        raise InputError(f'scan angles disagree: angle_min {msg.angle_min:g} + '
                         f'{r.size - 1} * angle_increment {msg.angle_increment:g} = {end:g}, '
                         f'but angle_max is {msg.angle_max:g}')
    if mask_out_of_range and msg.range_max > 0:
        with np.errstate(invalid='ignore'):
            bad = np.isfinite(r) & ((r < msg.range_min) | (r > msg.range_max))
        r[bad] = np.nan
    if min_range > 0:
        with np.errstate(invalid='ignore'):
            r[r < min_range] = np.nan     # -inf (nearer than range_min) is nearer too
    angles = msg.angle_min + msg.angle_increment * np.arange(r.size, dtype=np.float64)
    return r, angles


# --------------------------------------------------------------------------- time

def stamp_to_seconds(stamp) -> float:
    """Seconds of a builtin_interfaces/Time (``sec + nanosec * 1e-9``)."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def seconds_to_stamp(seconds: float):
    """A builtin_interfaces/Time from seconds."""
    from builtin_interfaces.msg import Time
    sec = math.floor(seconds)
    nsec = int(round((seconds - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=int(sec), nanosec=nsec)


# --------------------------------------------------------------------------- QoS

def sensor_qos(reliable: bool = False, *, reader: bool = False) -> QoSProfile:
    """QoS of ``sonar/scan`` and ``camera/panorama``.

    Parameters
    ----------
    reliable : bool
        ``False`` (default): the ROS sensor-data profile (best effort, volatile, keep last
        5). ``True``: reliable, volatile, keep last 200 — for simulated sensors where no
        sample may be lost. Publisher and subscriber must agree: a reliable subscription
        does not match a best-effort publisher.
    reader : bool
        For a subscription: a reliable one keeps *all* samples, so a reader that falls
        behind a fast stream (the place detector at a thousand scans per second) takes
        every scan late rather than losing the oldest untaken ones unnoticed.
    """
    if not reliable:
        return QoSProfile(
            history=qos_profile_sensor_data.history,
            depth=qos_profile_sensor_data.depth,
            reliability=qos_profile_sensor_data.reliability,
            durability=qos_profile_sensor_data.durability,
        )
    if reader:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def fingerprint_qos() -> QoSProfile:
    """QoS of ``place_fingerprint``: reliable, volatile, keep last 1000."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def event_qos() -> QoSProfile:
    """QoS of ``current_place``: reliable, volatile, keep last 1000."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def truth_qos() -> QoSProfile:
    """QoS of ``traversal/true_place``: reliable, transient local, keep last 100 000.

    The ground truth is a log that evaluation clients read: one that matches late (a
    loaded machine, a client started after the walk) still gets every visit. Volatile
    subscribers match it too; they just get no history.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100_000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def map_qos() -> QoSProfile:
    """QoS of ``topological_map`` and ``topological_map/markers``.

    Reliable, transient local, keep last 1 (REP-2003): a late subscriber gets the
    latest map. Subscribers must also ask for transient local to receive it.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def diagnostics_qos() -> QoSProfile:
    """QoS of ``/diagnostics``: the default profile (reliable, volatile, keep last 10)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
