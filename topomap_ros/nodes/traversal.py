"""The ``traversal`` node: a simulated robot walking the Wean Hall graph, or a building of
one's own (an environment file), or a bag replay.

Modes (parameter ``mode``)
--------------------------
``sensors`` (default)
    A random walk of ``length`` place visits on the Wean Hall ground-truth graph. Between
    two places the robot drives along a corridor and publishes ``scans_between_places``
    corridor scans (two equidistant walls, no meet point) on ``sonar/scan``; fewer than
    the place detector's ``exit_after`` and it reads two visits as one. At a place it
    publishes ``scans_at_place`` scans of a Voronoi meet point — three or more equidistant
    nearest walls at a free-disc radius drawn from the place's sonar recordings (dead ends
    and corners such as the spur places 8 and 10 read like the end of a corridor: left,
    front and right walls) — and, with the first of them and the same stamp, one of the
    place's panoramas on ``camera/panorama`` (with ``image_transport: compressed``, as a
    PNG on ``camera/panorama/compressed``, for a detector that reads the compressed
    transport; lossless, so the histograms are the same). The place detector has to find
    the places in the scans itself. One scan per tick of ``rate`` Hz, at most: with
    ``sensor_qos`` reliable the robot waits while a reader is a QoS depth of scans (or
    panoramas) behind acknowledging, as a bag replay does (below), so a detector on a
    busy computer gets every scan late rather than some never. The seconds it stood still
    so are ``waited_for_readers_s`` on ``/diagnostics`` (a replay's too).
``fingerprints``
    The paper's protocol: no sensors; one database fingerprint of kind ``kind`` per visit
    (sampled with ``RecordedEnvironment.sample``, as ``wean_hall.sample_fingerprints``)
    directly on ``place_fingerprint``, ``rate`` visits per second at most, paced by
    acknowledgements as in sensors mode.
``bag``
    Replays ``bag_path`` (a rosbag2 directory, or one ``.db3`` / ``.mcap`` file): its
    ``place_fingerprint``, ``sonar/scan``, ``camera/panorama``,
    ``camera/panorama/compressed`` (a robot's image_transport stream, for a place
    detector with ``image_transport: compressed``) and ``traversal/true_place``
    messages, in recorded order and at recorded speed times ``playback_rate``
    (0 = as fast as possible). Make bags with ``python -m topomap_ros.bag synth|record``
    (see :mod:`topomap_ros.bag`). A recorded topic is replayed on the relative name it
    ends in (``/robot1/place_fingerprint`` on ``place_fingerprint``); of several (two
    robots' bags merged), the one the node's own topic resolves to (``-r __ns:=/robot1``
    or a remapping) is replayed, and with none of them the bag is refused. So is a bag
    whose fingerprints mix kinds or lengths (the mapper maps one kind).

    A reliable topic is sent no faster than its readers acknowledge: at most its history
    depth of messages waits for acknowledgement (a keep-last writer overwrites its
    oldest sample, acknowledged or not), so at ``playback_rate`` 0 the replay goes as
    fast as its slowest reader takes it, and at any rate no message is lost for a
    reader that queues all it is sent (the mapper). A reader with a keep-last queue still
    drops what it does not take in time, and best-effort topics are not paced. When the
    readers have not acknowledged what waits for them within ``ack_timeout`` (10) s, a
    reader is taken to be gone or stopped: it is warned about, counted
    (``problem/unacknowledged``) and not waited for until all readers have caught up. A
    reader that is only slow (more than ``ack_timeout`` s for a QoS depth of messages, on
    a small computer) needs a larger ``ack_timeout``. The replay finishes once everything
    sent is acknowledged.

In every mode ``traversal/true_place`` (std_msgs/Int32) carries the true place of every
visit, published just before the visit's sensor data or fingerprint.

Environment file (``environment``, sensors and fingerprints modes)
------------------------------------------------------------------
``environment`` names an environment file (:func:`topomap_ros.core.recorded.read_environment`,
README "File formats"); '' is the embedded Wean Hall database. The walk is the same random
walk on the file's graph. ``start`` (checked at start-up, -1 = random) and
``traversal/true_place`` (Int32) name a place by its id when every id of the file is an
integer in 0..2**31-1, as Wean Hall's 0..10 are, so a recorded true-place history reads
against the file (``topomap evaluate``); otherwise (text ids) by its index in the file's
node order, 0..N-1, which the node logs at start-up.

In fingerprints mode the fingerprints are the file's recordings, of the file's kind: ``kind``
'' (the default) is the file's kind, another spelling of it is accepted, any other kind is
refused; a file of plain vectors (``"kind": "vector"``) is refused, ``place_fingerprint``
carries fingerprint kinds only. In sensors mode the scans show the file's sonar radii
(kind ``sonar_radius``, or the sonar column of a fused kind) as meet points, with corridor
scans between places as for Wean Hall; no panoramas are published (histograms cannot be
made into images), so the place detector must run with ``kind: sonar``: a start-up line
says so, a warning for a fused kind, whose colour part is not simulated. A file without
sonar radii is refused in sensors mode, and so is a radius the ring cannot show (at or
below 0.05 m, or at 0.9 x ``range_max`` or beyond). A file the node cannot read, or one
that does not suit the mode, is one error line at start-up (exit 2). Bag mode does not
read it; ``python -m topomap_ros.bag synth --environment FILE`` writes a bag of the walk
fingerprints mode would publish with the same seed.

With ``wait_for_subscribers`` (default) nothing is published until the main output
(``sonar/scan`` in sensors mode, ``place_fingerprint`` in fingerprints mode; in bag mode
``sonar/scan`` if the bag holds scans, else ``place_fingerprint``, else the first of
``camera/panorama``, ``camera/panorama/compressed`` and ``traversal/true_place`` it
holds) and every topic of ``wait_for_topics`` (space-separated; config/traversal.yaml
names ``place_fingerprint``, so that in sensors mode the mapper behind the detector is
up too) have a subscriber (on the node's own topics, one its publisher has matched:
compatible QoS, discovery done), plus ``start_delay`` seconds for the other endpoints to
match, and until every other reader the graph lists on the node's topics (a detector's
``camera/panorama`` reader, a client's ``traversal/true_place`` one) is matched too, for
at most 5 s. After the last visit the node logs ``traversal finished`` and stays alive
(late subscribers still see it in the graph); with ``exit_when_done`` it exits 0 after
``drain_time`` seconds.

``sensor_qos`` is the QoS of ``sonar/scan`` and ``camera/panorama`` (also when replayed,
with ``camera/panorama/compressed``):
``sensor_data`` (the default, best effort, as DESIGN specifies for the sensor topics) or
``reliable``. A best-effort publisher does not serve a reliable subscription, so the place
detector must use ``sensor_data`` too, or both ``reliable``. config/traversal.yaml sets
``reliable``: the simulated stream must stay lossless (best effort dropped a few percent
of the scans at several hundred Hz across processes), and a reliable publisher also serves
best-effort subscribers. A subscriber this node's QoS cannot serve is warned about and
counted on ``/diagnostics`` (``problem/incompatible_qos``). The status message there
counts the problems by what they are (``PROBLEM_KINDS``): QoS mismatches, acknowledgement
timeouts (``unacknowledged``) and bad inputs (a bag's ``undecodable_message`` records).

Parameters
----------
Live: ``rate`` (the timer period changes at once; in bag mode, which does not read it, a
change is rejected with that reason), ``start_delay``
(while still waiting), ``exit_when_done``, ``drain_time`` and ``ack_timeout``. Every
other parameter is read at start-up — the walk and its sampling (``mode``, ``seed``,
``length``, ``start``, ``scans_between_places``, ``scans_at_place``, ``kind``,
``environment``,
``beams``, ``range_noise``, ``corridor_half_width``, ``range_max``, ``image_encoding``,
``image_transport``, ``frame_id``), the bag (``bag_path``, ``playback_rate``), the
publishers (``sensor_qos``) and ``wait_for_subscribers``; a runtime change to another
value is rejected with the reason ``<name> is read at start-up; restart the node to
change it``. Invalid values are rejected with a reason too, before that one (it would
refuse them again after a restart): ``frame_id`` must be a tf2 frame name, not empty and
without a leading ``/``, at start-up as at run time.

A parameter the mode does not read (``bag_path`` or ``kind`` in sensors mode, the sonar's
and the camera's in fingerprints or bag mode), set to another value than its default, is
one warning at start-up naming it and the modes that read it: a ``bag_path`` without
``mode:=bag`` would otherwise walk Wean Hall without a hint.

With ``use_sim_time`` the walk's timer runs on ``/clock``, which this node does not
publish: when none has come 5 s after the start, one warning says so.

Run::

    traversal --ros-args -p seed:=3 -p length:=100 -p rate:=50.0
    traversal --ros-args --params-file config/traversal.yaml
    traversal --ros-args -p mode:=fingerprints -p kind:=rgb_hist_5x5x5
    traversal --ros-args -p mode:=fingerprints -p environment:=my_floor.json
    traversal --ros-args -p mode:=bag -p bag_path:=walk_bag -p playback_rate:=0.0
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from collections import Counter
from collections.abc import Hashable
from typing import Any, Iterator

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RMWError
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.validate_topic_name import validate_topic_name
from sensor_msgs.msg import CompressedImage, Image, LaserScan
from std_msgs.msg import Float32MultiArray, Int32

from topomap_ros._cli_util import MAX_LENGTH, MAX_RATE, MIN_RATE, rcl_text
from topomap_ros.bag import (check_file_kind, fingerprint_walk, place_numbers,
                              start_place)
from topomap_ros.core import gvg, wean_hall
from topomap_ros.core.errors import InputError
from topomap_ros.core.fingerprints import FingerprintSpace
from topomap_ros.core.recorded import RecordedEnvironment, read_environment
from topomap_ros.nodes import conversions as conv
from topomap_ros.nodes._diagnostics import BAD_INPUT, QOS_MISMATCH, DiagnosticsReporter
from topomap_ros.nodes._main import (IMAGE_TRANSPORTS, SENSOR_QOS_CHOICES, frame_id_problem,
                                     parameter_change, run_node, startup_change, usage_text,
                                     user_set_parameters, warn_undeclared_overrides,
                                     warn_without_sim_time)
from topomap_ros.nodes._main import descriptor as _desc

__all__ = ['Traversal', 'main', 'MODES', 'check_environment', 'place_numbers',
           'PROBLEM_KINDS']

MODES = ('sensors', 'fingerprints', 'bag')
#: What the /diagnostics status message calls each cause's problems (the key stays
#: problem/<cause>): a bag's broken records are bad inputs; the others are not.
PROBLEM_KINDS = {
    'undecodable_message': BAD_INPUT,
    'incompatible_qos': QOS_MISMATCH,                    # a subscriber it cannot serve
    'unacknowledged': 'acknowledgement timeout(s)',      # a reader not waited for any more
}
ENCODINGS = conv.WRITE_ENCODINGS
#: The fingerprint kind of ``kind: ''`` on the embedded Wean Hall database.
DEFAULT_KIND = 'sonar_radius'
# A simulated meet point needs its walls inside the ring's range and openings beyond
# them (gvg.meet_point_scan): radii in (_MIN_RADIUS, _RADIUS_OF_RANGE * range_max)
_MIN_RADIUS = 0.05
_RADIUS_OF_RANGE = 0.9
# A corridor scan's half width is corridor_half_width times up to this (_sensor_plan)
_WIDEST = 1.25
_CORRIDOR_OF_RANGE = _RADIUS_OF_RANGE / _WIDEST

# Replayed topics: relative name -> (message class, QoS factory key).
_BAG_TOPICS = {
    'place_fingerprint': Float32MultiArray,
    'sonar/scan': LaserScan,
    'camera/panorama': Image,
    'camera/panorama/compressed': CompressedImage,
    'traversal/true_place': Int32,
}
# The main output of a replay: the first of these the bag holds (README, "Sensors and bags")
_BAG_MAIN = ('sonar/scan', 'place_fingerprint', 'camera/panorama', 'camera/panorama/compressed',
             'traversal/true_place')
_BAG_TICK = 0.005  # s between replay timer ticks
# s of publishing per tick at most, so that timers, services and signals are served
_TICK_BUDGET = 0.02
# s a replay waits for a reader to acknowledge before it goes on without it (gone,
# stopped), by default (ack_timeout); above Fast DDS's 3 s heartbeat period, which paces
# a full reader's recovery
ACK_TIMEOUT = 10.0
# s the start waits, once the wait topics are served, for the other readers the graph
# lists on the node's topics to be matched (a camera reader can match after the scan one)
MATCH_WAIT = 5.0

# Read by the timer on every tick; all other parameters shape the walk, the bag replay
# or the publishers when the node starts, so a runtime change cannot take effect.
_LIVE_PARAMS = frozenset({'rate', 'start_delay', 'exit_when_done', 'drain_time',
                          'ack_timeout'})

# The modes that read a parameter; every mode reads the others (waiting, exiting, pacing).
_MODES_OF = {
    **dict.fromkeys(('seed', 'length', 'start', 'rate', 'environment'),
                    ('sensors', 'fingerprints')),
    **dict.fromkeys(('scans_between_places', 'scans_at_place', 'beams', 'range_noise',
                     'corridor_half_width', 'range_max', 'image_encoding',
                     'image_transport', 'frame_id'), ('sensors',)),
    'kind': ('fingerprints',),
    **dict.fromkeys(('bag_path', 'playback_rate'), ('bag',)),
    'sensor_qos': ('sensors', 'bag'),      # fingerprints mode publishes no sensor topic
}


def _ignored_parameters(mode: str, names: list[str]) -> str | None:
    """The warning naming the parameters of ``names`` that ``mode`` does not read, or None.

    A ``bag_path`` without ``mode:=bag`` would otherwise walk Wean Hall without a hint.
    """
    ignored = [n for n in names if mode not in _MODES_OF.get(n, MODES)]
    if not ignored:
        return None
    named = [f"'{n}' ({' and '.join(_MODES_OF[n])} mode{'s' * (len(_MODES_OF[n]) > 1)})"
             for n in ignored]
    if len(named) == 1:
        return f'parameter {named[0]} is not read in {mode} mode; ignored'
    listed = ', '.join(named[:-1]) + ' and ' + named[-1]
    return f'parameters {listed} are not read in {mode} mode; ignored'


class Traversal(Node):
    """Simulated traversal (Wean Hall or an environment file) publishing sensor data or
    fingerprints, or a bag replay."""

    def __init__(self, **kwargs) -> None:
        super().__init__('traversal', **kwargs)
        self._declare_parameters()
        warn_undeclared_overrides(self)      # a typo also when a value is bad

        self._params = {name: self.get_parameter(name).value for name in (
            'mode', 'seed', 'length', 'start', 'rate', 'scans_between_places',
            'scans_at_place', 'kind', 'environment', 'bag_path', 'playback_rate', 'ack_timeout',
            'wait_for_subscribers', 'wait_for_topics', 'start_delay', 'exit_when_done',
            'drain_time', 'sensor_qos', 'beams', 'range_noise', 'corridor_half_width',
            'range_max', 'image_encoding', 'image_transport', 'frame_id')}
        problem = self._check(self._params)
        if problem:
            raise InputError(problem)
        ignored = _ignored_parameters(self._params['mode'], user_set_parameters(
            self, Traversal._declare_parameters))
        if ignored:
            self.get_logger().warning(ignored)
        self._default_kind = DEFAULT_KIND    # what kind '' means (the file's, with one)
        self._env = None if self._params['mode'] == 'bag' else self._environment(self._params)
        for topic in self._params['wait_for_topics'].split():
            # the full expansion (repeated '/', substitutions) needs the node: checked
            # here rather than when the walk waits for the topic
            try:
                self.resolve_topic_name(topic)
            except (InvalidTopicNameException, ValueError, RuntimeError) as err:
                raise InputError(f'wait_for_topics {topic!r}: {rcl_text(err)}') from None
        self.add_on_set_parameters_callback(self._on_set_parameters)

        prm = self._params
        self.diag = DiagnosticsReporter(self, task='traversal', kinds=PROBLEM_KINDS)
        self.diag.set_value('mode', prm['mode'])
        self.diag.set_value('visits', 0)    # 0, not missing, before the first visit
        # s the walk or replay stood still for its readers (a detector slower than rate)
        self._waited = 0.0
        self._blocked_since: float | None = None
        self.diag.set_value('waited_for_readers_s', '0.00')
        sensor_qos = conv.sensor_qos(reliable=prm['sensor_qos'] == 'reliable')
        self._own_pubs: dict[str, Any] = {}      # topic -> publisher (see _readers)
        self._incompatible: dict[str, int] = {}  # topic -> readers it cannot serve
        self._pub_true = self._publisher(Int32, 'traversal/true_place', conv.truth_qos())
        self._pub_scan = self._pub_image = self._pub_fp = None
        self.finished = False
        self.should_exit = False
        self.visits = 0
        self._subscriber_seen: float | None = None
        self._last_wait_log = 0.0
        self._started = not prm['wait_for_subscribers']
        self._finish_time: float | None = None
        self._bag_pubs: dict[str, object] = {}
        self._windows: dict[str, _AckWindow] = {}   # topic -> its flow control
        self._bag_seconds = 0.0

        mode = prm['mode']
        if mode == 'sensors':
            self._pub_scan = self._publisher(LaserScan, 'sonar/scan', sensor_qos)
            self._main_topic = 'sonar/scan'
            self._pace('sonar/scan', self._pub_scan, sensor_qos)
            self.diag.count('scans_published', 0)
            if self._images is not None:     # an environment file has no panoramas
                self.diag.count('panoramas_published', 0)
                self._image_topic = ('camera/panorama/compressed'
                                     if prm['image_transport'] == 'compressed'
                                     else 'camera/panorama')
                self._pub_image = self._publisher(_BAG_TOPICS[self._image_topic],
                                                  self._image_topic, sensor_qos)
                self._pace(self._image_topic, self._pub_image, sensor_qos)
            self._plan = self._paced(self._sensor_plan())
            period = 1.0 / prm['rate']
        elif mode == 'fingerprints':
            self._kind = self._env.kind
            self._pub_fp = self._publisher(Float32MultiArray, 'place_fingerprint',
                                           conv.fingerprint_qos())
            self._main_topic = 'place_fingerprint'
            self._pace('place_fingerprint', self._pub_fp, conv.fingerprint_qos())
            self.diag.count('fingerprints_published', 0)
            self._plan = self._paced(self._fingerprint_plan())
            period = 1.0 / prm['rate']
        else:
            self._main_topic = self._open_bag(prm['bag_path'], sensor_qos)
            self._plan = self._bag_plan()
            period = _BAG_TICK
        self._wait_topics = [self._main_topic] + [
            t for t in prm['wait_for_topics'].split() if t != self._main_topic]
        self._timer = self.create_timer(period, self._tick)
        warn_without_sim_time(self, 'the walk (or replay) and /diagnostics wait')
        self.get_logger().info(
            f'traversal in {mode} mode'
            + (f': {prm["length"]} visits, seed {prm["seed"]}' if mode != 'bag'
               else f': {self._bag_count} messages from {prm["bag_path"]}')
            + (f', environment {prm["environment"]}' if mode != 'bag' and prm['environment']
               else ''))

    def _declare_parameters(self) -> None:
        """Declare the parameters (also read by --help, on a stand-in for the node)."""
        p = self.declare_parameter
        p('mode', 'sensors', _desc('sensors (a walk: sonar/scan, camera/panorama) | '
                                   'fingerprints (a walk: place_fingerprint) | bag (a '
                                   'replay of bag_path)', choices=MODES))
        p('seed', 1, _desc('random seed of walk and sampling; -1 = fresh entropy',
                           lo=-1, hi=2**31 - 1, integer=True))
        p('length', 100, _desc('number of place visits', lo=1, hi=MAX_LENGTH, integer=True))
        # the range depends on the environment: checked against it at start-up
        p('start', -1, _desc('start place: its id (0..10 in Wean Hall; an environment file '
                             'with ids not all integers: 0..N-1, its index in the node '
                             'order), -1 = random',
                             lo=-1, hi=2**31 - 1, integer=True))
        p('rate', 20.0, _desc('scans per second (sensors) or visits per second '
                              '(fingerprints)', lo=MIN_RATE, hi=MAX_RATE))
        # below the detector's exit_after (2 by default) two visits read as one
        p('scans_between_places', 3, _desc('corridor scans before each visit (at least '
                                           "the place detector's exit_after)",
                                           lo=0, hi=1000, integer=True))
        p('scans_at_place', 2, _desc('meet-point scans per visit', lo=1, hi=1000, integer=True))
        p('kind', '', _desc("fingerprint kind (fingerprints mode): '' = the environment's "
                            '(sonar_radius in Wean Hall, the file\'s own), sonar_radius, '
                            'rgb_hist_5x5x5, sonar_radius+rgb_hist_5x5x5, '
                            'rgb_chroma_5x5x5, sonar_radius+rgb_chroma_5x5x5 or '
                            'sonar | colour | both'))
        p('environment', '', _desc("environment file to walk (sensors and fingerprints "
                                   "modes): '' = the embedded Wean Hall database"))
        p('bag_path', '', _desc('rosbag2 directory or .db3/.mcap file (bag mode)'))
        p('playback_rate', 1.0, _desc('bag speed factor, 0 = as fast as possible',
                                      lo=0.0, hi=1000.0))
        p('ack_timeout', ACK_TIMEOUT, _desc(
            's a reliable reader may take to acknowledge what waits for it (up to the QoS '
            'depth of messages) before the walk or replay goes on without it',
            lo=0.1, hi=3600.0))
        p('wait_for_subscribers', True, _desc('wait for a subscriber of the main output'))
        p('wait_for_topics', '', _desc('further topics (space-separated) that need a '
                                       'subscriber before the start, e.g. '
                                       'place_fingerprint: the mapper behind the detector'))
        p('start_delay', 0.5, _desc('extra seconds after the first subscriber appears',
                                    lo=0.0, hi=60.0))
        p('exit_when_done', False, _desc('exit 0 after the last visit (and drain_time)'))
        p('drain_time', 1.0, _desc('seconds to wait before exiting when done', lo=0.0, hi=60.0))
        p('sensor_qos', 'sensor_data', _desc('QoS of sonar/scan and camera/panorama: '
                                             'sensor_data (best effort) or reliable (also '
                                             'serves best-effort subscribers)',
                                             choices=SENSOR_QOS_CHOICES))
        p('beams', 72, _desc('sonar ring beams over 360 deg', lo=12, hi=3600, integer=True))
        p('range_noise', 0.003, _desc('std. dev. of simulated range noise [m]; the place '
                                      "detector's tolerance must be >= 5x this (its 0.08 m "
                                      'default holds up to 0.016 m)', lo=0.0, hi=0.04))
        p('corridor_half_width', 1.0, _desc('mean distance to the corridor walls [m]',
                                            lo=0.3, hi=5.0))
        p('range_max', 10.0, _desc('sonar range_max [m]', lo=3.0, hi=100.0))
        p('image_encoding', 'rgb8', _desc('encoding of camera/panorama', choices=ENCODINGS))
        p('image_transport', 'raw', _desc('panoramas (sensors mode) on camera/panorama (raw) '
                                          'or as PNG on camera/panorama/compressed '
                                          '(compressed)', choices=IMAGE_TRANSPORTS))
        p('frame_id', 'base_link', _desc('frame of the sonar ring and the camera'))

    # ------------------------------------------------------------------ environment

    def _environment(self, prm: dict) -> RecordedEnvironment:
        """The environment to walk, checked against the parameters (InputError if not).

        Sets the place numbering (``_number``: place -> its Int32), the start place
        (``_start``, None = random) and, in sensors mode, the sonar radii (``_sonar``) and
        panoramas (``_images``, None for a file).
        """
        path, mode = prm['environment'], prm['mode']
        self._sonar: dict[Hashable, np.ndarray] = {}
        self._images = None
        if not path:
            kind = _resolve_kind(prm['kind']) if mode == 'fingerprints' and prm['kind'] \
                else DEFAULT_KIND
            env = wean_hall.environment(kind)
            if mode == 'sensors':
                self._sonar = wean_hall.sonar_recordings()
                self._images = wean_hall.panoramas()
        else:
            try:
                env = read_environment(path)
            except InputError as err:
                raise InputError(f'environment {err}') from None
            self._sonar = check_environment(path, env, mode, prm['kind'],
                                            float(prm['range_max']))
            if mode == 'sensors':
                if env.kind != DEFAULT_KIND:
                    self.get_logger().warning(
                        f'environment {path} records {env.kind}: sensors mode simulates its '
                        f'sonar radii only, no panoramas (histograms cannot be made into '
                        f'images); run the place detector with kind sonar, or use mode '
                        f'fingerprints for {env.kind} fingerprints')
                else:
                    self.get_logger().info(f'environment {path}: sonar scans only, no '
                                           f'panoramas; run the place detector with kind '
                                           f'sonar')
        places = list(env.graph.nodes)
        self._default_kind = env.kind if path else DEFAULT_KIND
        self._number = place_numbers(places)
        by_id = all(self._number[v] == v for v in places)
        start = int(prm['start'])
        self._start = None if start < 0 else start_place(env, start)
        if not by_id:
            shown = ', '.join(f'{i} = {v!r}' for i, v in enumerate(places[:3]))
            self.get_logger().info(
                f'environment {path}: its place ids are not all integers, so start and '
                f'traversal/true_place number the places 0..{len(places) - 1} in the '
                f"file's node order ({shown}{', ...' if len(places) > 3 else ''})")
        return env

    def _canonical_kind(self, kind: Any) -> str:
        """The kind ``kind`` means at a start ('' = the environment's own)."""
        if kind == '':
            return self._default_kind
        return FingerprintSpace(_resolve_kind(kind)).kind

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _check(prm: dict) -> str | None:
        """A message for an invalid parameter combination, else ``None``."""
        if prm['mode'] not in MODES:
            return f'mode must be one of {", ".join(MODES)}, got {prm["mode"]!r}'
        if prm['sensor_qos'] not in SENSOR_QOS_CHOICES:
            return f'sensor_qos must be sensor_data or reliable, got {prm["sensor_qos"]!r}'
        if prm['image_encoding'] not in ENCODINGS:
            return f'image_encoding must be rgb8 or bgr8, got {prm["image_encoding"]!r}'
        if prm['image_transport'] not in IMAGE_TRANSPORTS:
            return (f'image_transport must be raw or compressed, got '
                    f'{prm["image_transport"]!r}')
        frame = frame_id_problem('frame_id', prm['frame_id'])
        if frame:
            return frame
        if prm['mode'] == 'bag' and not prm['bag_path']:
            return 'mode bag needs bag_path'
        if prm['mode'] == 'fingerprints' and prm['kind']:
            try:
                _resolve_kind(prm['kind'])
            except InputError as err:
                return f'kind: {err} (or sonar, colour, both)'
        top = _CORRIDOR_OF_RANGE * prm['range_max']
        if prm['mode'] == 'sensors' and prm['corridor_half_width'] >= top:
            # the widest corridor scan's walls must be inside the ring's range
            return (f'corridor_half_width must be below {_CORRIDOR_OF_RANGE:g} x range_max '
                    f'= {top:g} m (the walls of a corridor scan are up to {_WIDEST:g} x it '
                    f'away, the ring shows {_RADIUS_OF_RANGE:g} x range_max), got '
                    f'{prm["corridor_half_width"]:g}; lower it or raise range_max')
        for topic in prm['wait_for_topics'].split():
            try:
                validate_topic_name(topic)
            except InvalidTopicNameException as err:
                return f'wait_for_topics: {" ".join(str(err).split())}'
        return None

    def _publisher(self, msg_type, topic: str, qos):
        """A publisher whose incompatible subscribers are warned about and counted."""
        def incompatible(status, _topic=topic):
            self._incompatible[_topic] = status.total_count
            self.diag.problem('incompatible_qos',
                              f'a subscriber on {_topic} requests a QoS this publisher does '
                              f'not offer (a reliable reader of a best-effort topic? set '
                              f'sensor_qos:=reliable here or sensor_data there)')
        events = PublisherEventCallbacks(incompatible_qos=incompatible)
        pub = self.create_publisher(msg_type, topic, qos, event_callbacks=events)
        self._own_pubs[topic] = pub
        return pub

    def _readers(self, topic: str) -> int:
        """Subscribers of ``topic``: on the node's own topics, those its publisher has matched.

        The graph also lists a reader whose QoS the publisher does not offer (it would get
        nothing) and one whose discovery has not finished (it would miss the first messages).
        """
        pub = self._own_pubs.get(topic)
        if pub is None:
            return self.count_subscribers(topic)
        return pub.get_subscription_count()

    def _unmatched(self) -> list[str]:
        """Own topics with a reader the graph lists but the publisher has not matched yet.

        Readers the publisher cannot serve (incompatible QoS) are not waited for.
        """
        return [topic for topic, pub in self._own_pubs.items()
                if self.count_subscribers(topic) > pub.get_subscription_count()
                + self._incompatible.get(topic, 0)]

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # an invalid value first: its reason says what to fix ('frame_id /x' would be
        # refused again after a restart)
        result, new = parameter_change(self._params, params, self._check)
        if not result.successful:
            return result
        # another spelling of the kind (sonar_radius for sonar) is no change
        reason = startup_change(self._params, params, _LIVE_PARAMS.__contains__,
                                canonical={'kind': self._canonical_kind})
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        if self._params['mode'] == 'bag' and new['rate'] != self._params['rate']:
            # accepted, it would change nothing: the silent no-op of a start-up bag_path
            return SetParametersResult(successful=False, reason=(
                'rate is not read in bag mode; playback_rate (read at start-up) paces a '
                'replay'))
        old_rate = self._params['rate']
        self._params = new
        if self._params['rate'] != old_rate:
            # reset: the next tick is one new period away, not one old (maybe long) period
            self._timer.timer_period_ns = int(round(1e9 / float(self._params['rate'])))
            self._timer.reset()
        return result

    # ------------------------------------------------------------------ plans
    def _walk(self, rng) -> list:
        from topomap_ros.bag import _random_walk

        return _random_walk(self._env.graph, int(self._params['length']), self._start, rng)

    def _rng(self):
        seed = self._params['seed']
        return np.random.default_rng(None if seed < 0 else int(seed))

    def _sensor_plan(self) -> Iterator[None]:
        prm = self._params
        rng = self._rng()
        walk = self._walk(rng)
        graph = self._env.graph
        sonar, images = self._sonar, self._images
        frame = prm['frame_id']
        common = dict(beams=int(prm['beams']), range_max=float(prm['range_max']),
                      noise=float(prm['range_noise']))
        hw = float(prm['corridor_half_width'])
        for place in walk:
            for _ in range(int(prm['scans_between_places'])):
                s = gvg.corridor_scan(hw * rng.uniform(0.8, _WIDEST), seed=rng, **common)
                self._publish_scan(s, self.get_clock().now().to_msg(), frame)
                yield
            radius = float(rng.choice(sonar[place]))
            degree = graph.degree(place)
            if degree >= 3:
                dirs = gvg.junction_directions(degree, seed=rng)
            else:  # dead end or corner: the corridor ends in a wall ahead
                dirs = gvg.dead_end_directions(rng.uniform(0, 2 * math.pi))
            if images is not None:
                imgs = images[place]
                image = imgs[int(rng.integers(len(imgs)))]
            for k in range(int(prm['scans_at_place'])):
                stamp = self.get_clock().now().to_msg()
                s = gvg.meet_point_scan(radius, dirs, seed=rng, **common)
                if k == 0:
                    self._publish_true_place(place)
                if k == 0 and images is not None:
                    if prm['image_transport'] == 'compressed':   # PNG: the same histogram
                        msg = conv.compressed_image_to_msg(image, codec='png', stamp=stamp,
                                                           frame_id=frame)
                    else:
                        msg = conv.image_to_msg(image, encoding=prm['image_encoding'],
                                                stamp=stamp, frame_id=frame)
                    self._pub_image.publish(msg)
                    self._windows[self._image_topic].unacked += 1
                    self.diag.count('panoramas_published')
                self._publish_scan(s, stamp, frame)
                yield
        # leave the last place so a detector sees the end of the visit
        for _ in range(int(prm['scans_between_places'])):
            s = gvg.corridor_scan(hw, seed=rng, **common)
            self._publish_scan(s, self.get_clock().now().to_msg(), frame)
            yield

    def _fingerprint_plan(self) -> Iterator[None]:
        # the walk and sampling of bag synth: one seed, one walk (live or in a bag)
        walk, fps = fingerprint_walk(self._env, int(self._params['length']), self._start,
                                     self._rng())
        for place, fp in zip(walk, fps):
            self._publish_true_place(place)
            self._pub_fp.publish(conv.fingerprint_to_msg(self._kind, fp))
            self._windows['place_fingerprint'].unacked += 1
            self.diag.count('fingerprints_published')
            yield

    def _open_bag(self, path: str, sensor_qos) -> str:
        from topomap_ros.bag import KNOWN_TOPIC_TYPES, bag_info, read_bag

        chosen = self._bag_topics(path, list(bag_info(path)['topics']))
        messages = []
        undecodable = 0
        kind = None                     # (kind, length) of the first fingerprint
        for m in read_bag(path):
            if not self.context.ok():   # SIGTERM / SIGINT shut it down: stop loading
                raise KeyboardInterrupt
            rel = chosen.get(m.topic)
            if rel is None:
                continue
            expected = KNOWN_TOPIC_TYPES[rel]
            if m.msgtype != expected:   # replayed as is, nobody could read them
                raise InputError(f'bag {path!r}: topic {m.topic} holds {m.msgtype}, '
                                 f'expected {expected}')
            try:                        # a truncated record would fail in every reader
                msg = deserialize_message(m.data, _BAG_TOPICS[rel])
            except RMWError:            # what a bad record raises: skip, count, warn once
                undecodable += 1
                continue
            except TypeError as err:
                # pybind11 turns a KeyboardInterrupt (SIGINT) inside the call into this
                if isinstance(err.__cause__, KeyboardInterrupt) or not self.context.ok():
                    raise KeyboardInterrupt from None
                raise
            if rel == 'place_fingerprint':
                kind = _same_kind(path, m.topic, msg, kind)
            messages.append((m.timestamp, rel, m.data))
        if undecodable:                 # each counted, one warning
            self.diag.problem('undecodable_message',
                              f'bag {path!r}: {undecodable} message(s) cannot be decoded '
                              f'and are not replayed', increment=undecodable)
        if not messages and undecodable:
            raise InputError(f'bag {path!r}: none of its {undecodable} message(s) on '
                             f'{", ".join(sorted(chosen))} can be decoded')
        if not messages and chosen:     # the connections are there, with no messages
            raise InputError(f'bag {path!r} has no messages on {", ".join(sorted(chosen))}')
        if not messages:
            raise InputError(f'bag {path!r} has none of the topics {", ".join(_BAG_TOPICS)}')
        messages.sort(key=lambda x: x[0])
        for rel in sorted({rel for _, rel, _ in messages}):
            if rel == 'traversal/true_place':   # the node's own publisher, as in every mode
                qos = conv.truth_qos()
                self._bag_pubs[rel] = self._pub_true
            else:
                qos = conv.fingerprint_qos() if rel == 'place_fingerprint' else sensor_qos
                self._bag_pubs[rel] = self._publisher(_BAG_TOPICS[rel], rel, qos)
            self._pace(rel, self._bag_pubs[rel], qos)
            self.diag.count(f'replayed/{rel}', 0)   # 0, not missing, before the first
        self._bag_messages = messages
        self._bag_count = len(messages)
        return next(t for t in _BAG_MAIN if t in self._bag_pubs)

    def _bag_topics(self, path: str, recorded: list[str]) -> dict[str, str]:
        """Recorded topic -> the relative name it is replayed on.

        A recorded topic is replayed on the relative name it ends in (``/robot1/sonar/scan``
        on ``sonar/scan``). Of several (two robots' ``place_fingerprint``), the one this
        node's own topic resolves to (namespace, remapping) is chosen; with none of them,
        the bag is refused rather than two streams merged into one.
        """
        from topomap_ros.bag import topic_matches

        chosen = {}
        for rel in _BAG_TOPICS:
            found = sorted(t for t in recorded if topic_matches(t, rel))
            own = self.resolve_topic_name(rel)
            if own in found:
                found = [own]
            if len(found) > 1:
                raise InputError(f'bag {path!r} holds {", ".join(found)}: they would be '
                                 f'merged on {own}; choose one with a namespace '
                                 f'(-r __ns:=...) or a remapping')
            if found:
                chosen[found[0]] = rel
        return chosen

    def _replay_summary(self) -> str:
        """What a finished replay sent: messages per topic, and visits if the bag has
        true places (visits are counted from them)."""
        topics = Counter(rel for _, rel, _ in self._bag_messages)
        visits = (f'{self.visits} visits' if 'traversal/true_place' in topics
                  else 'no visits counted (no traversal/true_place in the bag)')
        return (f'replayed {self._bag_count} messages ('
                + ', '.join(f'{n} {rel}' for rel, n in sorted(topics.items()))
                + f') in {self._bag_seconds:.2f} s, {visits}')

    def _bag_plan(self) -> Iterator[None]:
        rate = float(self._params['playback_rate'])
        t0_bag = self._bag_messages[0][0]
        t0 = time.monotonic()
        i = 0
        n = len(self._bag_messages)
        while i < n:
            stop = time.monotonic() + _TICK_BUDGET
            while i < n and time.monotonic() < stop:
                stamp, rel, data = self._bag_messages[i]
                if rate > 0 and time.monotonic() - t0 < (stamp - t0_bag) * 1e-9 / rate:
                    break
                if not self._may_send(rel):     # the rest waits: order across topics
                    self._blocked()
                    break
                self._unblocked()
                self._bag_pubs[rel].publish(data)
                self._windows[rel].unacked += 1
                self.diag.count(f'replayed/{rel}')
                if rel == 'traversal/true_place':
                    self.visits += 1
                    self.diag.set_value('visits', self.visits)
                i += 1
            self._bag_seconds = time.monotonic() - t0
            yield
        # done once the readers have it all: exiting now would lose what is unacknowledged
        while not self._all_caught_up():
            self._bag_seconds = time.monotonic() - t0
            yield

    def _pace(self, rel: str, pub, qos) -> None:
        """Flow control for an output (walk or replay): reliable ones wait for their readers."""
        reliable = qos.reliability == ReliabilityPolicy.RELIABLE
        self._windows[rel] = _AckWindow(pub, qos.depth if reliable else 0)

    def _paced(self, steps: Iterator[None]) -> Iterator[None]:
        """The simulated walk ``steps`` (one tick each), held back by slow readers.

        A reader behind a busy core acknowledges late, or not at all once its queue is
        full (a keep-all reader's resource limit): walking on, the keep-last writer
        would overwrite what it has not acknowledged, and the reliable stream would lose
        scans. So the robot waits, as a replay does (:meth:`_may_send`), and is finished
        once its readers have everything.
        """
        for _ in steps:
            yield
            while not all([self._may_send(rel) for rel in self._windows]):
                self._blocked()
                yield
            self._unblocked()
        while not self._all_caught_up():
            yield

    def _blocked(self) -> None:
        """The next message waits for its readers' acknowledgements (timed from now)."""
        if self._blocked_since is None:
            self._blocked_since = time.monotonic()

    def _unblocked(self) -> None:
        """The next message can go: the wait since :meth:`_blocked` is shown."""
        if self._blocked_since is not None:
            self._waited += time.monotonic() - self._blocked_since
            self._blocked_since = None
            self.diag.set_value('waited_for_readers_s', f'{self._waited:.2f}')

    def _all_caught_up(self) -> bool:
        """Whether the readers of every output have all it sent.

        Every window is asked (a list, not a generator), so that each starts or runs its
        own acknowledgement timeout.
        """
        return all([self._caught_up(rel) for rel in self._windows])

    def _may_send(self, rel: str) -> bool:
        """Whether the next message of ``rel`` can go out without losing an earlier one.

        A keep-last writer overwrites its oldest sample, acknowledged or not: at most
        ``depth`` messages may wait for acknowledgement.
        """
        w = self._windows[rel]
        return w.depth == 0 or w.unacked < w.depth or self._caught_up(rel)

    def _caught_up(self, rel: str) -> bool:
        """Whether the readers of ``rel`` acknowledged all it sent (or are given up on).

        When the readers have not acknowledged all that was sent within ``ack_timeout``
        s, the one behind is warned about, counted and no longer waited for, until all
        readers have caught up again.
        """
        w = self._windows[rel]
        if w.depth == 0 or w.unacked == 0:
            return True
        if w.pub.wait_for_all_acked(Duration(seconds=0)):
            if w.unpaced:
                self.get_logger().info(f'the readers of {rel} acknowledge again')
            w.unacked, w.since, w.unpaced = 0, None, False
            return True
        if w.unpaced:
            w.unacked = 0                 # ask again a window later
            return True
        now = time.monotonic()
        if w.since is None:
            w.since = now
        timeout = float(self._params['ack_timeout'])
        if now - w.since < timeout:
            return False
        self.diag.problem('unacknowledged', f'the readers of {rel} have not acknowledged '
                          f'the last {w.unacked} messages within {timeout:g} s (one gone or '
                          f'stopped? a slow one needs a larger ack_timeout): going on '
                          f'without waiting, so readers behind may miss messages')
        w.unacked, w.since, w.unpaced = 0, None, True
        return True

    # ------------------------------------------------------------------ publishing
    def _publish_scan(self, s: gvg.SimulatedScan, stamp, frame: str) -> None:
        self._pub_scan.publish(conv.scan_to_msg(
            s.ranges, s.angle_min, s.angle_increment, range_min=s.range_min,
            range_max=s.range_max, stamp=stamp, frame_id=frame,
            scan_time=1.0 / float(self._params['rate'])))
        self._windows['sonar/scan'].unacked += 1
        self.diag.count('scans_published')

    def _publish_true_place(self, place: Hashable) -> None:
        # its id, or its index where the ids are not all integers (README)
        self._pub_true.publish(Int32(data=self._number[place]))
        self.visits += 1
        self.diag.set_value('visits', self.visits)

    # ------------------------------------------------------------------ timer
    def _tick(self) -> None:
        now = time.monotonic()
        if self.finished:
            if (self._params['exit_when_done'] and self._finish_time is not None
                    and now - self._finish_time >= self._params['drain_time']):
                self.should_exit = True
            return
        if not self._started:
            missing = [t for t in self._wait_topics if self._readers(t) == 0]
            if not missing:
                if self._subscriber_seen is None:
                    self._subscriber_seen = now
                waited = now - self._subscriber_seen
                unmatched = self._unmatched() if waited < MATCH_WAIT else []
                if waited >= self._params['start_delay'] and not unmatched:
                    self._started = True
                    self.get_logger().info('subscriber found, starting')
            else:
                self._subscriber_seen = None      # one went away: wait again
                if now - self._last_wait_log >= 10.0:
                    self._last_wait_log = now
                    self.get_logger().info(f'waiting for a subscriber on '
                                           f'{" and ".join(missing)}')
            if not self._started:
                return
        try:
            next(self._plan)
        except StopIteration:
            self.finished = True
            self._finish_time = now
            self.diag.set_value('finished', True)
            self.diag.publish()
            if self._params['mode'] == 'bag':
                self.get_logger().info(f'traversal finished: {self._replay_summary()}')
            else:
                self.get_logger().info(f'traversal finished: {self.visits} visits')


@dataclass
class _AckWindow:
    """Flow control of one replay publisher (see ``Traversal._may_send``)."""

    pub: Any
    depth: int                 # its history depth; 0: best effort, nothing to wait for
    unacked: int = 0           # sent since all were last acknowledged
    since: float | None = None  # when the window filled up, waiting for acknowledgements
    unpaced: bool = False      # gave up waiting for a reader that does not acknowledge


def _same_kind(path: str, topic: str, msg: Float32MultiArray,
               first: tuple[str, int] | None) -> tuple[str, int] | None:
    """``first`` or, if None, the (kind, length) of ``msg``; InputError if they differ.

    The mapper maps one kind and drops the others. A fingerprint it cannot read at all
    (no label, NaN) is left to it: it counts one as it does live.
    """
    try:
        kind, values = conv.fingerprint_from_msg(msg)
    except InputError:
        return first
    this = (kind, int(values.size))
    if first is None:
        return this
    if this != first:
        raise InputError(f'bag {path!r}: {topic} mixes fingerprints {first[0]} ({first[1]} '
                         f'values) and {kind} ({this[1]} values); the mapper maps one kind')
    return first


def check_environment(path: str, env: RecordedEnvironment, mode: str, kind: str = '',
                      range_max: float = 10.0) -> dict[Hashable, np.ndarray]:
    """Check that an environment file suits ``mode``; its sonar radii in sensors mode.

    Parameters
    ----------
    path : str
        The file, as messages name it.
    env : RecordedEnvironment
        Its content (:func:`~topomap_ros.core.recorded.read_environment`).
    mode : {'sensors', 'fingerprints'}
    kind : str
        Fingerprints mode: the kind to publish, '' = the file's.
    range_max : float
        Sensors mode: the sonar's range_max, m.

    Returns
    -------
    dict
        Sensors mode: place -> its sonar radii (1-D); fingerprints mode: empty.

    Raises
    ------
    InputError
        One line: fingerprints mode with a file of plain vectors or a ``kind`` other
        than the file's; sensors mode with a file without sonar radii, or a radius the
        simulated ring cannot show.
    """
    if mode == 'sensors':
        return _file_radii(path, env, range_max)
    check_file_kind(path, env, kind)       # as bag synth --environment checks it
    return {}


def _file_radii(path: str, env: RecordedEnvironment, range_max: float
                ) -> dict[Hashable, np.ndarray]:
    """Place -> the sonar radii (1-D) of an environment file, for sensors mode.

    InputError when the file records no sonar radius, or one the simulated ring cannot
    show as a meet point.
    """
    parts = env.part_recordings(DEFAULT_KIND)
    if parts is None:
        try:                   # fingerprints mode refuses plain vectors: no hint there
            FingerprintSpace.from_kind_label(env.kind)
            hint = '; use mode fingerprints'
        except InputError:
            hint = ' (plain vectors, which no mode of the traversal publishes)'
        raise InputError(f'environment {path} records {env.kind}, no sonar radii: sensors '
                         f'mode simulates the sonar ring from recorded radii (panoramas '
                         f'cannot be made from histograms){hint}')
    radii = {p: rows[:, 0] for p, rows in parts.items()}
    top = _RADIUS_OF_RANGE * range_max
    for p, r in radii.items():
        bad = r[(r <= _MIN_RADIUS) | (r >= top)]
        if bad.size:
            raise InputError(f'environment {path}: place {p!r} has a sonar radius of '
                             f'{float(bad[0]):g} m; the simulated ring shows radii in '
                             f'({_MIN_RADIUS:g}, {top:g}) m ({_RADIUS_OF_RANGE:g} x '
                             f'range_max){"; raise range_max" if bad[0] >= top else ""}')
    return radii


def _resolve_kind(kind: str) -> str:
    from topomap_ros.bag import resolve_kind

    return resolve_kind(kind)


#: Fast DDS reads the writer profile of this file when its variable is set at start-up.
PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
# the name later Fast DDS releases read: a user's profile under it is left alone too
_NEW_PROFILES_VARIABLE = 'FASTDDS_DEFAULT_PROFILES_FILE'
HEARTBEAT_PROFILE = 'fastdds_heartbeat.xml'
_FASTDDS_RMWS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')


def heartbeat_profile(environ: dict[str, str], cwd: str, config: str | None) -> str | None:
    """The profile file the traversal sets for Fast DDS in ``environ``, or None.

    The window of a reliable output (see :meth:`Traversal._may_send`) waits until its
    readers acknowledge, and a Fast DDS reader acknowledges only what a heartbeat asks
    about: when the writer's last samples carried none, that is the periodic one, 3 s
    by default, and the walk stops that long. ``config/fastdds_heartbeat.xml`` sets the
    period to 0.1 s. Not set under another middleware, nor over a profile of the user's
    (the variable set, or ``FASTDDS_DEFAULT_PROFILES_FILE``, or
    ``DEFAULT_FASTRTPS_PROFILES.xml`` in ``cwd``, which Fast DDS also loads), nor when
    ``config`` (the config folder) has no such file.
    """
    if environ.get('RMW_IMPLEMENTATION', '') not in _FASTDDS_RMWS:
        return None
    if (environ.get(PROFILES_VARIABLE) or environ.get(_NEW_PROFILES_VARIABLE)
            or os.path.isfile(os.path.join(cwd, 'DEFAULT_FASTRTPS_PROFILES.xml'))):
        return None
    if config is None or not os.path.isfile(os.path.join(config, HEARTBEAT_PROFILE)):
        return None
    return os.path.join(config, HEARTBEAT_PROFILE)


def _config_dir() -> str | None:
    try:
        from topomap_ros.demo import config_dir  # noqa: PLC0415
        return str(config_dir())
    except Exception:       # noqa: BLE001  (no config folder: Fast DDS's defaults)
        return None


def main(args=None) -> int:
    """Console script ``traversal``."""
    # before rclpy.init, which creates the participant (see heartbeat_profile)
    profile = heartbeat_profile(dict(os.environ), os.getcwd(), _config_dir())
    if profile is not None:
        os.environ[PROFILES_VARIABLE] = profile
    return run_node('traversal', Traversal, args, done=lambda node: node.should_exit,
                    usage=lambda: usage_text(
                        'traversal', 'A simulated robot: walks the Wean Hall graph (or an '
                        'environment file) publishing sonar/scan and camera/panorama, or '
                        'place_fingerprint directly; or replays a bag.',
                        Traversal._declare_parameters))


if __name__ == '__main__':
    import sys
    sys.exit(main())
