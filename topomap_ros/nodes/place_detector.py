"""The ``place_detector`` node: one place fingerprint per place visit from sonar and camera.

It subscribes to ``sonar/scan`` (sensor_msgs/LaserScan, a sonar ring) and, unless
``kind`` is ``sonar``, to ``camera/panorama`` (sensor_msgs/Image, ``rgb8`` or ``bgr8``;
``rgba8`` and ``bgra8`` are read too, without their alpha). With ``image_transport:
compressed`` (image_transport's parameter and transport name) it subscribes to
``camera/panorama/compressed`` instead (sensor_msgs/CompressedImage, 8-bit colour JPEG or
PNG as image_transport's ``compressed`` publisher writes them, ``format`` e.g.
``rgb8; jpeg compressed bgr8``, or just ``jpeg`` / ``png``), decoded with OpenCV into the
same RGB image, so a robot or a bag that carries only the compressed stream needs no
republisher. The topic is the resolved base topic plus ``/compressed``, so remapping
``camera/panorama`` moves it too. JPEG changes the pixels a little: a Wean Hall
panorama's histogram moves by up to 0.19 (L1, of 1) at quality 95, below the spread of
one place's panoramas; PNG is lossless.
Each scan is tested for a Voronoi meet point (:func:`topomap_ros.core.gvg.detect_meet_point`:
three or more distinct nearest obstacles within ``tolerance`` of the minimum range);
:class:`topomap_ros.core.gvg.PlaceVisitDetector` turns these decisions into one event per
place visit (enter after ``enter_after`` meet scans, leave after ``exit_after`` non-meet
scans). For every visit it publishes ONE fingerprint on ``place_fingerprint``
(std_msgs/Float32MultiArray, reliable, keep last 1000), the kind in ``layout.dim[0].label``:

``kind: sonar`` -> ``sonar_radius`` (D = 1)
    The free-disc radius, the minimum range.
``kind: colour`` -> ``rgb_hist_5x5x5`` (D = 125)
    3-D RGB histogram of the panorama nearest in time, after exposure compensation.
``kind: both`` -> ``sonar_radius+rgb_hist_5x5x5`` (D = 126)
    Radius, then histogram.

``bins`` other than 5 name the histogram ``rgb_hist_{bins}x{bins}x{bins}``. ``kind`` may
also be the label published (``rgb_hist_6x6x6`` with ``bins: 6``); a label that ``bins``
or ``colour_histogram`` contradict is refused. With
``colour_histogram: chromaticity`` the histogram is that of the chromaticities
``(R, G, B) / (R + G + B)`` of the panorama as it is
(:func:`topomap_ros.core.fingerprints.chromaticity_histogram`, not moved by the camera's
exposure; ``exposure_compensation`` is not used), kind ``rgb_chroma_5x5x5`` or
``sonar_radius+rgb_chroma_5x5x5``: its own kind, because its distances are six times
smaller than those of the RGB histogram.

While no subscriber has matched ``place_fingerprint`` (the mapper is still starting, or
has gone away), fingerprints are held, up to ``hold_unmatched`` of them, and sent in
order as soon as one matches: a volatile topic would drop them, and a map needs every
visit. Discovery between two nodes can take seconds on a busy machine, longer than any
start-up delay of the sensor source. A full hold drops its oldest fingerprint (counted as
``hold_overflow``); ``hold_unmatched: 0`` publishes at once, as plain ROS does. The number
held is ``fingerprints_held`` on ``/diagnostics``.

Images are kept in a buffer ordered by stamp. A visit is paired with the image whose
stamp is nearest to the first meet scan's stamp, within ``image_max_dt`` seconds and
nearer to this visit than to the previous one. An image stamped within 1 ms of the scan
(as the traversal node stamps them) is taken at once; otherwise the nearest one is taken
as soon as a later-stamped image exists, or when the visit's ``image_timeout`` runs out. A
visit without any eligible image by then is dropped (counted as ``missing_image``);
fingerprints are always published in visit order. While no panorama has come, and the
camera publishes only on the other transport's topic, the warning says which
``image_transport`` reads it. The visits still waiting for their
image are ``visits_pending`` on ``/diagnostics``.

An image leaves the buffer once no visit can pair with it: when it is stamped more than
``image_max_dt`` before the oldest pending visit (with none pending, before the first meet
scan of a visit still being entered, or the latest processed scan; scan stamps are taken
to increase). Images that run ahead of a
backlogged scan stream therefore wait for their visits however far ahead they are: a
detector behind a fast simulated stream takes one scan and one image in turn, while the
traversal sends five scans per panorama. Two caps bound the memory: ``image_buffer``
panoramas (500 of 512x64 rgb8 are about 49 MB) and ``image_buffer_mb`` megabytes (256:
eleven 1920x3840 panoramas; a camera that goes on while the scans have stopped would
otherwise fill the count cap with gigabytes). A full buffer drops its oldest image, which
a visit could still have needed (counted as ``image_buffer_full``; the warning says how
far the latest scan lags behind). The number kept is ``images_buffered`` on
``/diagnostics``. A compressed panorama that decodes to more than ``image_buffer_mb`` by
itself is dropped as ``image_too_large``.

Bad input never stops the node: empty scans, all-NaN scans, images of another encoding
(e.g. ``mono8``), of the wrong size (see below) or with inconsistent data are dropped;
each cause is warned once through the logger and counted on ``/diagnostics``
(diagnostic_msgs/DiagnosticArray, key ``problem/<cause>``). A compressed panorama that is
empty or does not decode (corrupt, truncated) is a ``bad_image``; one that is intact
but not read (grey, a 16-bit PNG, a ``format`` naming another codec such as ``tiff`` or
the ``compressedDepth`` transport) a ``bad_image_encoding``. The size a PNG or JPEG header
declares (:func:`~topomap_ros.nodes.conversions.compressed_image_size`) is checked
against ``image_width`` / ``image_height`` and ``image_buffer_mb`` before OpenCV decodes
it, so a few bytes declaring 60000 x 60000 pixels allocate nothing; the decoded image is
checked again (other data OpenCV decodes, e.g. a BMP, has no header read here).
The status message counts the problems by what they are (``PROBLEM_KINDS``): bad inputs
(the messages above), QoS mismatches, sensor messages lost, panoramas dropped from a full
buffer, visits dropped without a panorama and fingerprints dropped from a full hold.

``image_width`` and ``image_height`` constrain the panorama size, each dimension on its
own: a positive value is the required width (height) in pixels, 0 accepts any width
(height). Both 0 (the default) accept any size; ``image_width: 512`` alone accepts any
image 512 pixels wide. Every combination is valid, so the two can be set one at a time
(``ros2 param set``, ``ros2 param load``) and each intermediate state is a well-defined
constraint; an image that breaks it is dropped as ``bad_image_size``.

``sensor_qos`` selects the QoS of the two sensor subscriptions: ``sensor_data`` (the
default, the ROS best-effort sensor profile real drivers publish with) or ``reliable``. A
reliable subscription does not match a best-effort publisher, while a reliable publisher
also serves a best-effort subscription; a mismatch is warned about and counted as
``incompatible_qos``, and samples the middleware reports lost as ``sensor_message_lost``.
A best-effort subscription's losses (what its keep-last queue overwrote before the node
took it: a stream faster than the detector) the middleware does not report; they are
counted from the gaps in the publisher's sequence numbers, while the topic has a single
publisher, as ``sensor_message_lost`` too.
config/place_detector.yaml sets ``reliable`` for the simulated traversal, whose stream
must stay lossless (best effort dropped a few percent of its scans at several hundred Hz
across processes).

Parameters
----------
``min_range`` (0 = off) drops returns nearer than it, ``-inf`` ones (REP 117: nearer
than ``range_min``) included, as the scan's own ``range_min`` does with finite ones:
parts of the robot that the scanner sees (posts, a mast) would otherwise make every scan
a meet point at their range.

Live (a change applies from the next message on): ``tolerance``, ``min_range``,
``min_directions``,
``min_separation_deg``, ``image_timeout`` (for visits detected after the change),
``image_max_dt``, ``image_width`` / ``image_height`` and ``exposure_compensation``.
Read at start-up: ``kind``, ``bins``,
``colour_histogram`` (the three fix the fingerprint label and length),
``sensor_qos`` and ``image_transport`` (shape the subscriptions), ``enter_after`` /
``exit_after``, ``image_buffer``, ``image_buffer_mb`` and ``hold_unmatched``; a runtime
change to another value is rejected with the reason ``<name> is read at start-up;
restart the node to change it``. Invalid values are rejected with what is wrong with them
instead (a restart would refuse them too).
With ``use_sim_time`` and no ``/clock`` message 5 s after the start, one warning says
that ``image_timeout``, the sending of held fingerprints and ``/diagnostics`` wait for one.

Run::

    place_detector --ros-args -p kind:=both
    place_detector --ros-args -p kind:=colour -p image_transport:=compressed
    place_detector --ros-args --params-file config/place_detector.yaml
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import CompressedImage, Image, LaserScan
from std_msgs.msg import Float32MultiArray

from topomap_ros.core import gvg
from topomap_ros.core.errors import InputError
from topomap_ros.core.fingerprints import (COLOUR_KIND, FUSED_KIND, SONAR_KIND,
                                           FingerprintSpace, chroma_kind,
                                           chromaticity_histogram, histogram_kind,
                                           is_3d_histogram_kind, rgb_histogram_3d)
from topomap_ros.nodes import conversions as conv
from topomap_ros.nodes._diagnostics import BAD_INPUT, QOS_MISMATCH, DiagnosticsReporter
from topomap_ros.nodes._main import (IMAGE_TRANSPORTS, SENSOR_QOS_CHOICES, parameter_change,
                                     run_node, startup_change, usage_text,
                                     warn_undeclared_overrides, warn_without_sim_time)
from topomap_ros.nodes._main import descriptor as _desc

__all__ = ['PlaceDetector', 'main', 'KINDS', 'COLOUR_HISTOGRAMS', 'PROBLEM_KINDS']

#: Parameter value -> fingerprint kind label.
KINDS = {'sonar': SONAR_KIND, 'colour': COLOUR_KIND, 'both': FUSED_KIND}
#: Values of ``colour_histogram``: the RGB histogram or the chromaticity histogram.
COLOUR_HISTOGRAMS = ('rgb', 'chromaticity')
#: What the /diagnostics status message calls each cause's problems (the key stays
#: problem/<cause>): only the messages dropped for what they hold are bad inputs.
PROBLEM_KINDS = {
    **dict.fromkeys(('empty_scan', 'nan_scan', 'bad_scan', 'bad_image', 'bad_image_encoding',
                     'bad_image_size', 'image_too_large'), BAD_INPUT),
    'incompatible_qos': QOS_MISMATCH,                        # a publisher, not a message
    'sensor_message_lost': 'sensor message(s) lost',         # sent, never taken
    'image_buffer_full': 'panorama(s) dropped (buffer full)',   # good ones, for memory
    'missing_image': 'visit(s) dropped (no panorama)',
    'hold_overflow': 'fingerprint(s) dropped (hold full)',   # no subscriber yet
}

# Parameters that shape the subscriptions, the visit detector, the image buffer or the
# fingerprint label and length: a runtime change cannot be applied consistently.
_STARTUP_PARAMS = frozenset({'kind', 'bins', 'colour_histogram', 'sensor_qos', 'image_transport',
                             'enter_after', 'exit_after', 'image_buffer', 'image_buffer_mb',
                             'hold_unmatched'})

_EXACT_DT = 1e-3  # s: an image stamped this close to a visit is its panorama
_STAMP_EPS = 1e-6  # s: bisect bounds widened past the rounding of epoch-second floats
_HOLD_CHECK = 0.05  # s between checks for a first subscriber while fingerprints are held


class _Visit:
    __slots__ = ('stamp', 'radius', 'deadline', 'previous')

    def __init__(self, stamp: float, radius: float, deadline: float,
                 previous: float | None) -> None:
        self.stamp = stamp
        self.radius = radius
        self.deadline = deadline
        self.previous = previous


class PlaceDetector(Node):
    """Meet-point detection on a sonar ring; one fingerprint per place visit."""

    def __init__(self, **kwargs) -> None:
        super().__init__('place_detector', **kwargs)
        self._declare_parameters()
        warn_undeclared_overrides(self)      # a typo also when a value is bad

        names = ('kind', 'tolerance', 'min_range', 'min_directions', 'min_separation_deg',
                 'enter_after', 'exit_after', 'image_timeout', 'image_max_dt',
                 'image_buffer', 'image_buffer_mb', 'image_width', 'image_height', 'bins',
                 'exposure_compensation', 'colour_histogram', 'sensor_qos', 'image_transport',
                 'hold_unmatched')
        self._params = {n: self.get_parameter(n).value for n in names}
        problem = self._check(self._params)
        if problem:
            raise InputError(problem)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        prm = self._params
        self.kind = _kind_param(prm['kind'])
        self._chroma = prm['colour_histogram'] == 'chromaticity'
        self._label = _label(prm)
        self.diag = DiagnosticsReporter(self, task='place detection', kinds=PROBLEM_KINDS)
        self.diag.set_value('kind', self._label)
        # 0, not missing, before the first message: a monitor sees that no scan came
        for key in ('scans_received', 'scans_too_close', 'visits_detected',
                    'fingerprints_published') + \
                (('images_received',) if self.kind != 'sonar' else ()):
            self.diag.count(key, 0)
        self.detector = gvg.PlaceVisitDetector(enter_after=int(prm['enter_after']),
                                               exit_after=int(prm['exit_after']))
        # panoramas by stamp (two lists, for bisect); bounded by time and image_buffer
        self._image_stamps: list[float] = []
        self._images: list[np.ndarray] = []
        self._image_bytes = 0                     # of the images kept
        self._newest_image: float | None = None   # the stamp of the newest image received
        self._scan_stamp: float | None = None     # the latest processed scan's
        self._pending: deque[_Visit] = deque()
        self._last_visit_stamp: float | None = None
        self._held: deque[np.ndarray] = deque()
        self.published = 0
        self.diag.set_value('fingerprints_held', 0)
        self.diag.set_value('visits_pending', 0)   # detected, waiting for their panorama
        self.diag.set_value('images_buffered', 0)  # panoramas a visit can still pair with
        qos = conv.sensor_qos(reliable=prm['sensor_qos'] == 'reliable', reader=True)
        self._pub = self.create_publisher(Float32MultiArray, 'place_fingerprint',
                                          conv.fingerprint_qos())
        self._subscribe(LaserScan, 'sonar/scan', self._on_scan, qos)
        self._image_topic = ''                    # the panoramas' topic, as subscribed
        if self.kind != 'sonar':
            if prm['image_transport'] == 'compressed':
                # as image_transport names a transport's topic: after the resolved
                # (namespaced, remapped) base topic
                sub = self._subscribe(CompressedImage,
                                      self.resolve_topic_name('camera/panorama') + '/compressed',
                                      self._on_compressed_image, qos)
            else:
                sub = self._subscribe(Image, 'camera/panorama', self._on_image, qos)
            # the name subscribed: a remapping of the transport's topic itself
            # (camera/panorama/compressed:=...) applies to it too
            self._image_topic = sub.topic_name
            self.create_timer(0.05, self._expire_pending)
        if prm['hold_unmatched'] > 0:
            self.create_timer(_HOLD_CHECK, self._send_held)
        # scans still come in and visits are found; what waits is timed
        warn_without_sim_time(self, '/diagnostics, image_timeout and the sending of held '
                                    'fingerprints wait')
        self.get_logger().info(f'place detector publishing {self._label} fingerprints'
                               + ('' if self.kind == 'sonar' else
                                  f' (panoramas from {self._image_topic})'))

    def _declare_parameters(self) -> None:
        """Declare the parameters (also read by --help, on a stand-in for the node)."""
        p = self.declare_parameter
        p('kind', 'sonar', _desc('fingerprint: sonar | colour | both (or a kind label)',
                                 choices=tuple(KINDS)))
        p('tolerance', gvg.DEFAULT_TOLERANCE,
          _desc('equidistance tolerance of the nearest obstacles [m]', lo=0.0, hi=2.0))
        p('min_range', 0.0, _desc('returns nearer than this are ignored, as those below '
                                  'the scan\'s range_min are (the robot\'s own frame) [m]',
                                  lo=0.0, hi=100.0))
        p('min_directions', 3, _desc('distinct nearest obstacles of a meet point',
                                     lo=1, hi=32, integer=True))
        p('min_separation_deg', math.degrees(gvg.DEFAULT_MIN_SEPARATION),
          _desc('min. angle between distinct obstacle directions [deg]', lo=0.0, hi=180.0))
        p('enter_after', 1, _desc('meet-point scans that start a visit', lo=1, hi=100,
                                  integer=True))
        p('exit_after', 2, _desc('non-meet scans that end a visit', lo=1, hi=100, integer=True))
        p('image_timeout', 1.0, _desc('seconds a visit waits for its panorama', lo=0.0, hi=60.0))
        p('image_max_dt', 0.1, _desc('max. |image stamp - scan stamp| to pair them [s]',
                                     lo=0.0, hi=60.0))
        p('image_buffer', 500, _desc('most panoramas kept for pairing, a memory cap (those '
                                     'no visit can pair with leave at once)', lo=1,
                                     hi=10000, integer=True))
        p('image_buffer_mb', 256, _desc('most megabytes of panoramas kept for pairing, a '
                                        'memory cap beside image_buffer (a compressed '
                                        'panorama larger by itself is not decoded)',
                                        lo=1, hi=1000000, integer=True))
        p('image_width', 0, _desc('required image width [px], 0 = any width (checked '
                                  'independently of image_height)', lo=0, hi=100000,
                                  integer=True))
        p('image_height', 0, _desc('required image height [px], 0 = any height (checked '
                                   'independently of image_width)', lo=0, hi=100000,
                                   integer=True))
        p('bins', 5, _desc('histogram bins per channel (5 -> rgb_hist_5x5x5)', lo=2, hi=16,
                           integer=True))
        p('exposure_compensation', True, _desc('enhance images before the histogram'))
        p('colour_histogram', 'rgb', _desc('histogram of: rgb (the R, G, B values, '
                                           'rgb_hist_NxNxN) | chromaticity (R, G, B / '
                                           'their sum, rgb_chroma_NxNxN: not moved by '
                                           'exposure; exposure_compensation is not used)',
                                           choices=COLOUR_HISTOGRAMS))
        p('sensor_qos', 'sensor_data', _desc('QoS of the sensor subscriptions: sensor_data '
                                             '(best effort, as real drivers publish) or '
                                             'reliable (needs a reliable publisher)',
                                             choices=SENSOR_QOS_CHOICES))
        p('image_transport', 'raw', _desc('transport of the panorama: raw (camera/panorama, '
                                          'sensor_msgs/Image) or compressed '
                                          '(camera/panorama/compressed, JPEG or PNG)',
                                          choices=IMAGE_TRANSPORTS))
        p('hold_unmatched', 1000, _desc('fingerprints held while place_fingerprint has no '
                                        'subscriber, sent when one matches; 0 = none',
                                        lo=0, hi=100000, integer=True))

    @property
    def label(self) -> str:
        """The kind label of the fingerprints published (fixed at start-up)."""
        return self._label

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _check(prm: dict) -> str | None:
        try:
            _kind_param(prm['kind'])
        except InputError as err:
            return str(err)
        if prm['kind'] not in KINDS and prm['kind'] != 'color' and \
                prm['colour_histogram'] in COLOUR_HISTOGRAMS and _label(prm) != prm['kind']:
            # else it would publish another label, which a mapper of that kind drops
            return (f'kind {prm["kind"]!r} is not the label of bins {prm["bins"]} and '
                    f'colour_histogram {prm["colour_histogram"]} ({_label(prm)}); set '
                    f'those to fit, or kind to sonar, colour or both')
        if prm['colour_histogram'] not in COLOUR_HISTOGRAMS:
            return (f'colour_histogram must be rgb or chromaticity, got '
                    f'{prm["colour_histogram"]!r}')
        if prm['sensor_qos'] not in SENSOR_QOS_CHOICES:
            return f'sensor_qos must be sensor_data or reliable, got {prm["sensor_qos"]!r}'
        if prm['image_transport'] not in IMAGE_TRANSPORTS:
            return (f'image_transport must be raw or compressed, got '
                    f'{prm["image_transport"]!r}')
        # each dimension on its own (0 = any), so one-at-a-time changes are all valid
        for name, dim in (('image_width', 'width'), ('image_height', 'height')):
            if prm[name] < 0:
                return f'{name} must be >= 0 (0 = any {dim}), got {prm[name]}'
        return None

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # an invalid value first: its reason says what to fix (a restart would refuse it)
        result, new = parameter_change(self._params, params, self._check)
        if not result.successful:
            return result
        # another spelling of the running kind (sonar_radius for sonar) is no change
        reason = startup_change(self._params, params, lambda name: name not in _STARTUP_PARAMS,
                                canonical={'kind': _kind_param})
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        # the callbacks read self._params on every message: accepted values are live
        self._params = new
        return result

    def _subscribe(self, msg_type, topic: str, callback, qos):
        """Subscribe; incompatible publishers and lost samples are counted as problems.

        A reliable subscription's losses are the middleware's to report (a writer that
        overwrote what was not acknowledged). A best-effort one loses silently what its
        keep-last queue overwrites before the node takes it (a stream faster than the
        detector), so its losses are counted from the gaps in the publisher's sequence
        numbers, while the topic has a single publisher (the numbers are per publisher).
        """
        hint = ('sensor_data' if self._params['sensor_qos'] == 'reliable' else 'reliable')

        def incompatible(_status, _topic=topic):
            self.diag.problem('incompatible_qos',
                              f'a publisher on {_topic} offers an incompatible QoS; try '
                              f'sensor_qos:={hint} (best-effort drivers need sensor_data)')

        def lost(status, _topic=topic):
            # one event can report many: the count is of messages, as its warning says
            self.diag.problem('sensor_message_lost', f'{status.total_count_change} message(s) '
                              f'lost on {_topic}', increment=status.total_count_change)

        if qos.reliability != ReliabilityPolicy.RELIABLE:
            events = SubscriptionEventCallbacks(incompatible_qos=incompatible)
            gaps = _SequenceGaps(self, topic, callback)
            sub = self.create_subscription(msg_type, topic, gaps.take, qos,
                                           event_callbacks=events)
            gaps.topic_name = sub.topic_name
            return sub
        try:
            events = SubscriptionEventCallbacks(incompatible_qos=incompatible, message_lost=lost)
            return self.create_subscription(msg_type, topic, callback, qos,
                                            event_callbacks=events)
        except UnsupportedEventTypeError:  # the RMW cannot report lost messages
            events = SubscriptionEventCallbacks(incompatible_qos=incompatible)
            return self.create_subscription(msg_type, topic, callback, qos,
                                            event_callbacks=events)

    # ------------------------------------------------------------------ callbacks
    def _stamp(self, header) -> float:
        if header.stamp.sec == 0 and header.stamp.nanosec == 0:
            return self.get_clock().now().nanoseconds * 1e-9
        return conv.stamp_to_seconds(header.stamp)

    def _on_scan(self, msg: LaserScan) -> None:
        prm = self._params
        self.diag.count('scans_received')
        if len(msg.ranges) == 0:
            self.diag.problem('empty_scan', 'dropped a sonar scan without ranges')
            return
        try:
            # min_range: self-hits above the driver's range_min
            ranges, _ = conv.scan_from_msg(msg, min_range=float(prm['min_range']))
            if np.all(np.isnan(ranges)):
                self.diag.problem('nan_scan', 'dropped a sonar scan without a valid reading '
                                  '(all ranges NaN, below min_range or outside '
                                  '[range_min, range_max])')
                return
            if np.isneginf(ranges).any():
                # REP-117 "nearer than range_min" (often the robot's own frame): never a
                # meet point, so shown, as a robot that sees itself gets no visits at all
                self.diag.count('scans_too_close')
            radius = gvg.detect_meet_point(
                ranges, msg.angle_min, msg.angle_increment, tolerance=float(prm['tolerance']),
                min_directions=int(prm['min_directions']),
                min_separation=math.radians(float(prm['min_separation_deg'])))
        except InputError as err:
            self.diag.problem('bad_scan', f'dropped a sonar scan: {err}')
            return
        stamp = self._stamp(msg.header)
        event = self.detector.update(radius, stamp)
        self._scan_stamp = stamp
        if event is None:
            if self.kind != 'sonar':
                self._evict_images()
            return
        self.diag.count('visits_detected')
        if self.kind == 'sonar':
            self._publish(np.array([event]))
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        stamp = self.detector.entered_at      # the first meet scan's, as its radius
        self._pending.append(_Visit(stamp, event, now + float(prm['image_timeout']),
                                    self._last_visit_stamp))
        self._last_visit_stamp = stamp
        self._resolve_pending()

    def _on_image(self, msg: Image) -> None:
        if msg.encoding not in conv.SUPPORTED_ENCODINGS:
            self.diag.problem('bad_image_encoding', f'dropped a panorama of encoding '
                              f'{msg.encoding!r}; expected one of '
                              f'{", ".join(conv.SUPPORTED_ENCODINGS)}')
            return
        if not self._size_ok(msg.width, msg.height):
            return
        try:
            img = conv.image_from_msg(msg)
        except InputError as err:
            self.diag.problem('bad_image', f'dropped a panorama: {err}')
            return
        self._take_image(msg.header, img)

    def _on_compressed_image(self, msg: CompressedImage) -> None:
        # refused before OpenCV allocates it: a few bytes can declare a gigapixel
        declared = conv.compressed_image_size(msg)
        if declared is not None and not (self._size_ok(*declared[:2])
                                         and self._memory_ok(*declared)):
            return
        try:
            img = conv.compressed_image_from_msg(msg)
        except conv.ImageEncodingError as err:     # intact, but not 8-bit colour JPEG/PNG
            self.diag.problem('bad_image_encoding', f'dropped a compressed panorama: {err}')
            return
        except InputError as err:                  # empty, corrupt, truncated
            self.diag.problem('bad_image', f'dropped a compressed panorama: {err}')
            return
        # again: the header may not be PNG or JPEG, or lie
        if self._size_ok(img.shape[1], img.shape[0]) and self._memory_ok(img.shape[1],
                                                                          img.shape[0], 3):
            self._take_image(msg.header, img)

    def _memory_ok(self, w: int, h: int, channels: int) -> bool:
        """Whether a decoded panorama fits in image_buffer_mb by itself (else counted)."""
        mb = int(self._params['image_buffer_mb'])
        if w * h * channels > mb * 1_000_000:
            self.diag.problem('image_too_large', f'dropped a {w}x{h} compressed panorama: '
                              f'{w * h * channels / 1e6:.0f} MB decoded ({channels} '
                              f'channel(s)), more than image_buffer_mb = {mb}')
            return False
        return True

    def _size_ok(self, w: int, h: int) -> bool:
        """Whether a panorama of ``w`` x ``h`` meets image_width / image_height (else counted)."""
        width, height = self._params['image_width'], self._params['image_height']
        if (width and w != width) or (height and h != height):
            self.diag.problem('bad_image_size', f'dropped a {w}x{h} panorama; expected '
                              f'{_size_text(width, height)}')
            return False
        return True

    def _take_image(self, header, img: np.ndarray) -> None:
        """Buffer a decoded RGB panorama and pair the visits waiting for it."""
        self.diag.count('images_received')
        stamp = self._stamp(header)
        if self._newest_image is None or stamp > self._newest_image:
            self._newest_image = stamp
        self._add_image(stamp, img)
        self._resolve_pending()

    # ------------------------------------------------------------------ image buffer
    def _pairable_from(self) -> float | None:
        """The oldest image stamp a pending or future visit can still pair with.

        Visits start at a processed scan, so none is older than the oldest pending visit,
        or, with none pending, than the first meet scan of a visit being entered
        (``enter_after > 1``) or the latest scan: an image more than ``image_max_dt``
        before that is never eligible. ``None`` before the first scan.
        """
        ref = self._pending[0].stamp if self._pending else self._scan_stamp
        if ref is None:
            return None
        for other in (self._scan_stamp, self.detector.entering_at):
            if other is not None:
                ref = min(ref, other)
        return ref - float(self._params['image_max_dt']) - _STAMP_EPS

    def _evict_images(self) -> None:
        """Drop the images no pending or future visit can pair with."""
        cutoff = self._pairable_from()
        if cutoff is None:
            return
        n = bisect.bisect_left(self._image_stamps, cutoff)
        if n:
            self._image_bytes -= sum(img.nbytes for img in self._images[:n])
            del self._image_stamps[:n], self._images[:n]
            self.diag.set_value('images_buffered', len(self._images))

    def _add_image(self, stamp: float, img: np.ndarray) -> None:
        """Keep an image in stamp order; a full buffer drops its oldest (memory cap)."""
        i = bisect.bisect_right(self._image_stamps, stamp)
        self._image_stamps.insert(i, stamp)
        self._images.insert(i, img)
        self._image_bytes += img.nbytes
        self._evict_images()
        most, most_bytes = int(self._params['image_buffer']), \
            int(self._params['image_buffer_mb']) * 1_000_000
        while len(self._images) > 1 and (len(self._images) > most
                                         or self._image_bytes > most_bytes):
            # all left can still be paired: the scans lag behind the camera, or stopped
            lag = ('no scan yet' if self._scan_stamp is None else
                   f'the latest scan is stamped {stamp - self._scan_stamp:.3g} s before '
                   f'the newest panorama')
            self.diag.problem('image_buffer_full',
                              f'{len(self._images) - 1} panorama(s) wait for their scans '
                              f'({lag}; image_buffer, image_buffer_mb): dropped the oldest')
            self._image_bytes -= self._images[0].nbytes
            del self._image_stamps[0], self._images[0]
        self.diag.set_value('images_buffered', len(self._images))

    # ------------------------------------------------------------------ pairing
    def _match(self, visit: _Visit, final: bool) -> np.ndarray | None:
        """The panorama of a visit, or ``None`` to keep waiting (or to drop when final).

        Eligible images are within ``image_max_dt`` of the visit's stamp and nearer to it
        than to the previous visit's stamp. One stamped within 1 ms is taken at once; else
        the nearest is taken once an image stamped after the visit exists (the camera has
        moved on) or when the visit's ``image_timeout`` runs out (``final``).
        """
        max_dt = float(self._params['image_max_dt'])
        stamps = self._image_stamps
        lo = bisect.bisect_left(stamps, visit.stamp - max_dt - _STAMP_EPS)
        hi = bisect.bisect_right(stamps, visit.stamp + max_dt + _STAMP_EPS)
        best, best_dt = None, max_dt
        for i in range(lo, hi):
            dt = abs(stamps[i] - visit.stamp)
            if visit.previous is not None and abs(stamps[i] - visit.previous) <= dt:
                continue  # belongs to the previous visit
            if dt <= best_dt:
                best, best_dt = self._images[i], dt
        if best is None:
            return None
        later = bool(stamps) and stamps[-1] > visit.stamp
        if best_dt <= _EXACT_DT or later or final:
            return best
        return None

    def _resolve_pending(self, final: bool = False) -> None:
        while self._pending:
            visit = self._pending[0]
            img = self._match(visit, final)
            if img is None:
                break  # wait for the image (or the deadline), in visit order
            self._pending.popleft()
            final = False
            bins = int(self._params['bins'])
            hist = (chromaticity_histogram(img, bins) if self._chroma else
                    rgb_histogram_3d(img, bins,
                                     compensate=bool(self._params['exposure_compensation'])))
            if self.kind == 'both':
                self._publish(np.concatenate(([visit.radius], hist)))
            else:
                self._publish(hist)
        self._evict_images()
        self.diag.set_value('visits_pending', len(self._pending))

    def _expire_pending(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        while self._pending and self._pending[0].deadline <= now:
            before = len(self._pending)
            self._resolve_pending(final=True)  # the nearest eligible image, if any
            if len(self._pending) < before:
                continue
            visit = self._pending.popleft()
            self.diag.problem('missing_image',
                              f'no panorama stamped within image_max_dt '
                              f'{self._params["image_max_dt"]} s of the place visit at '
                              f't={visit.stamp:.3f} in image_timeout '
                              f'{self._params["image_timeout"]} s ({self._image_lag()}); '
                              f'visit dropped')
        self._resolve_pending()

    def _image_lag(self) -> str:
        """How the newest panorama's stamp relates to the latest scan's, for a warning."""
        if self._newest_image is None:
            return f'no panorama received yet on {self._image_topic}{self._transport_hint()}'
        lag = self._scan_stamp - self._newest_image
        return (f'the newest panorama is stamped {abs(lag):.3g} s '
                f'{"before" if lag >= 0 else "after"} the latest scan')

    def _transport_hint(self) -> str:
        """What to set when the camera publishes on the other transport's topic only."""
        compressed = self._params['image_transport'] == 'compressed'
        other = (self.resolve_topic_name('camera/panorama') if compressed
                 else self._image_topic + '/compressed')
        if self.count_publishers(self._image_topic) or not self.count_publishers(other):
            return ''
        return (f', which has no publisher; {other} has one: set image_transport:='
                f'{"raw" if compressed else "compressed"} to read it')

    # ------------------------------------------------------------------ output
    def _publish(self, values: np.ndarray) -> None:
        """Publish a fingerprint, or hold it while no subscriber has matched."""
        hold = int(self._params['hold_unmatched'])
        if hold > 0 and (self._held or self._pub.get_subscription_count() == 0):
            if len(self._held) >= hold:
                self._held.popleft()
                self.diag.problem('hold_overflow', f'no subscriber on place_fingerprint and '
                                  f'{hold} fingerprints held: dropped the oldest')
            self._held.append(values)
            self._send_held()
            return
        self._send(values)

    def _send_held(self) -> None:
        """Send the held fingerprints, oldest first, once a subscriber has matched."""
        if self._held and self._pub.get_subscription_count() > 0:
            while self._held:
                self._send(self._held.popleft())
        self.diag.set_value('fingerprints_held', len(self._held))

    def _send(self, values: np.ndarray) -> None:
        self._pub.publish(conv.fingerprint_to_msg(self._label, values))
        self.published += 1
        self.diag.count('fingerprints_published')


class _SequenceGaps:
    """A best-effort subscription's callback that counts the messages it never got.

    Each publisher numbers its messages 1, 2, ...; a jump from k to k + 1 + m is m
    messages lost (dropped by the network, or overwritten in the subscription's queue
    before the node took them). Only while the graph lists one publisher on the topic:
    two publishers' numbers interleave, and the first jump after the others have gone
    may be from another's number. A number that goes back (a restarted publisher)
    starts again; so does the first message, as those before it were sent before the
    subscription matched.
    """

    def __init__(self, node: PlaceDetector, topic: str, callback) -> None:
        self._node = node
        self._callback = callback
        self.topic_name = topic         # the resolved name, once subscribed
        self._last: int | None = None   # the previous message's sequence number
        self._shared = False            # seen with other publishers since the last gap

    def take(self, msg, info) -> None:
        seq = info.get('publication_sequence_number')
        if not isinstance(seq, int) or seq <= 0 or seq >= 2**63:   # not supported
            self._last = None
        else:
            last, self._last = self._last, seq
            missed = seq - last - 1 if last is not None else 0
            if (last is not None and (missed > 0 or seq <= last)
                    and self._node.count_publishers(self.topic_name) != 1):
                self._shared = True
            elif missed > 0 and self._shared:      # maybe from another's number
                self._shared = False
            elif missed > 0:
                self._node.diag.problem(
                    'sensor_message_lost',
                    f'{missed} message(s) lost on {self.topic_name} (best effort: the '
                    f'detector took them too late, or the network dropped them; a '
                    f'reliable publisher and sensor_qos:=reliable lose none)',
                    increment=missed)
        self._callback(msg)


def _size_text(width: int, height: int) -> str:
    """The required image size for a message: ``512x64``, ``width 512 (any height)``."""
    if width and height:
        return f'{width}x{height}'
    if width:
        return f'width {width} (any height)'
    return f'height {height} (any width)'


def _kind_param(value: str) -> str:
    """``sonar``, ``colour`` or ``both`` for a ``kind`` value: one of these (``color``
    too) or a label the fingerprint core knows, spelt as it spells it, of any bins and
    histogram (whether it fits them: :func:`_label`)."""
    if value in KINDS:
        return value
    if value == 'color':
        return 'colour'
    try:
        space = FingerprintSpace.from_kind_label(value)
    except InputError:
        space = None
    # a label in the one spelling the core gives it (the spelling the detector publishes)
    parts = space.parts if space is not None and space.kind == value else ()
    cubes = [is_3d_histogram_kind(p) for p in parts]
    if parts == (SONAR_KIND,):
        return 'sonar'
    if cubes == [True]:
        return 'colour'
    if cubes == [False, True] and parts[0] == SONAR_KIND:
        return 'both'
    raise InputError(f'kind must be sonar, colour or both (or {", ".join(KINDS.values())},'
                     f' other bins or rgb_chroma_NxNxN), got {value!r}')


def _label(prm: dict) -> str:
    """The label the detector publishes with ``prm`` (``kind``, ``bins``,
    ``colour_histogram``; ``kind`` valid)."""
    hist = (chroma_kind if prm['colour_histogram'] == 'chromaticity' else
            histogram_kind)(int(prm['bins']))
    return {'sonar': SONAR_KIND, 'colour': hist,
            'both': SONAR_KIND + '+' + hist}[_kind_param(prm['kind'])]


def main(args=None) -> int:
    """Console script ``place_detector``."""
    return run_node('place_detector', PlaceDetector, args, usage=lambda: usage_text(
        'place_detector', 'Place detection: finds place visits (Voronoi meet points) in '
        'sonar/scan and publishes one place_fingerprint per visit (the free-disc radius, '
        'the colour histogram of camera/panorama, or both).',
        PlaceDetector._declare_parameters))


if __name__ == '__main__':
    import sys
    sys.exit(main())
