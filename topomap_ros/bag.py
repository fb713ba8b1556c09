"""Record, synthesise and read rosbag2 bags of place fingerprints (with ``rosbags``).

No ``ros2 bag`` is needed: bags are written and read with the pure-Python ``rosbags``
package, in the rosbag2 formats a ROS 2 Jazzy install reads (``sqlite3`` or ``mcap``
storage, metadata version 9). Messages are stored CDR-serialised, exactly as on the wire,
so the traversal node replays them byte for byte (``traversal --ros-args -p mode:=bag
-p bag_path:=DIR``).

Command line
------------
Synthesise a bag of a random Wean Hall traversal, without any ROS node running (the
paper's protocol: one database fingerprint per visited place)::

    python -m topomap_ros.bag synth --out walk_bag --length 100 --seed 1 \\
        --kind sonar_radius [--storage sqlite3|mcap] [--period 0.25] [--start -1]

It writes ``/place_fingerprint`` (std_msgs/Float32MultiArray, kind in
``layout.dim[0].label``) and ``/traversal/true_place`` (std_msgs/Int32, the ground truth)
for every visit, ``--period`` seconds apart. ``--kind`` is ``sonar_radius``,
``rgb_hist_5x5x5`` or ``sonar_radius+rgb_hist_5x5x5`` (or the aliases ``sonar``,
``colour``, ``both``).

Record live topics (any nodes running, e.g. a traversal and a place detector)::

    python -m topomap_ros.bag record --out live_bag \\
        --topics place_fingerprint traversal/true_place [--duration 30] [--count 100] \\
        [--storage sqlite3|mcap] [--ros-args -r __ns:=/robot1]

It stops after ``--duration`` seconds, after ``--count`` messages on the first topic, or
on Ctrl-C, and always closes the bag properly. Relative topic names are resolved in the
recorder's namespace. Types of the topics of this package are known; other topics are
looked up in the ROS graph.

Show what a bag holds::

    python -m topomap_ros.bag info walk_bag

Replay a bag (recorded speed; ``playback_rate`` multiplies it, 0 = as fast as possible)::

    traversal --ros-args -p mode:=bag -p bag_path:=walk_bag -p playback_rate:=0.0

Exit codes: 0 done, 2 bad input (one line on stderr, no traceback).

Python API
----------
:func:`synth_bag`, :func:`read_bag`, :func:`bag_info`, :func:`record_bag`.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from topomap_ros._cli_util import EXIT_INPUT, one_line_parser
from topomap_ros.core.errors import InputError

__all__ = [
    'BagMessage',
    'STORAGES',
    'KNOWN_TOPIC_TYPES',
    'FINGERPRINT_TOPIC',
    'TRUE_PLACE_TOPIC',
    'resolve_kind',
    'synth_bag',
    'read_bag',
    'bag_info',
    'record_bag',
    'topic_matches',
    'main',
]

#: Storage plugins a bag can be written with.
STORAGES = ('sqlite3', 'mcap')
FINGERPRINT_TOPIC = 'place_fingerprint'
TRUE_PLACE_TOPIC = 'traversal/true_place'

#: Message type of the topics of this package, by relative name.
KNOWN_TOPIC_TYPES = {
    'place_fingerprint': 'std_msgs/msg/Float32MultiArray',
    'traversal/true_place': 'std_msgs/msg/Int32',
    'sonar/scan': 'sensor_msgs/msg/LaserScan',
    'camera/panorama': 'sensor_msgs/msg/Image',
    'current_place': 'std_msgs/msg/Int32',
    'topological_map': 'std_msgs/msg/String',
    'topological_map/markers': 'visualization_msgs/msg/MarkerArray',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}

_KIND_ALIASES = {
    'sonar': 'sonar_radius',
    'colour': 'rgb_hist_5x5x5',
    'color': 'rgb_hist_5x5x5',
    'both': 'sonar_radius+rgb_hist_5x5x5',
}

_EPOCH_NS = 1_700_000_000 * 1_000_000_000  # fixed start time of synthesised bags


@dataclass(frozen=True)
class BagMessage:
    """One stored message: topic as recorded, ROS type name, receive time, CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes


def resolve_kind(kind: str) -> str:
    """The fingerprint kind label for a kind or an alias (``sonar``, ``colour``, ``both``).

    Raises
    ------
    InputError
        If the kind is not a valid fingerprint kind.
    """
    from topomap_ros.core.fingerprints import FingerprintSpace

    label = _KIND_ALIASES.get(kind, kind)
    FingerprintSpace(label)  # raises InputError on unknown kinds
    return label


def topic_matches(recorded: str, relative: str) -> bool:
    """Whether a recorded (absolute, maybe namespaced) topic is the relative ``relative``.

    ``/robot1/place_fingerprint`` and ``/place_fingerprint`` match ``place_fingerprint``;
    ``/my_place_fingerprint`` does not.
    """
    rec = recorded.strip('/')
    rel = relative.strip('/')
    return rec == rel or rec.endswith('/' + rel)


def _storage_plugin(storage: str):
    from rosbags.rosbag2 import StoragePlugin

    if storage not in STORAGES:
        raise InputError(f'unknown storage {storage!r}; use one of {", ".join(STORAGES)}')
    return StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _open_writer(out: str | Path, storage: str):
    from rosbags.rosbag2 import Writer

    out = Path(out)
    if out.exists():
        raise InputError(f'{out} exists already; rosbag2 bags are never overwritten')
    return Writer(out, version=9, storage_plugin=_storage_plugin(storage))


def synth_bag(out: str | Path, *, length: int = 100, kind: str = 'sonar_radius',
              seed=None, start: int | None = None, storage: str = 'sqlite3',
              period: float = 0.25, true_place: bool = True) -> np.ndarray:
    """Write a bag of a random Wean Hall traversal with database fingerprints.

    Parameters
    ----------
    out : path
        Bag directory to create (must not exist).
    length : int
        Number of place visits (>= 1).
    kind : str
        Fingerprint kind or alias (see :func:`resolve_kind`).
    seed : int, numpy.random.Generator or None
        Seeds the walk and the database sampling.
    start : int, optional
        Start place; random when ``None``.
    storage : {'sqlite3', 'mcap'}
    period : float
        Seconds between visits (> 0).
    true_place : bool
        Also write ``/traversal/true_place`` (1 µs before each fingerprint).

    Returns
    -------
    numpy.ndarray, shape (length, 2)
        Rows ``(true place, index)``; the fingerprints are in the bag.

    Raises
    ------
    InputError
        On a bad length, period, kind, start place, storage or an existing ``out``.
    """
    from topomap_ros.core import wean_hall

    if int(length) < 1:
        raise InputError(f'length must be >= 1, got {length}')
    if not period > 0:
        raise InputError(f'period must be > 0, got {period}')
    label = resolve_kind(kind)
    rng = np.random.default_rng(seed)
    G = wean_hall.wean_graph()
    if start is not None and start not in G:
        raise InputError(f'start place {start} is not a Wean Hall place (0..{len(G) - 1})')
    walk = _random_walk(G, int(length), start, rng)
    fps = wean_hall.sample_fingerprints(walk, label, seed=rng)
    ts = _typestore()
    Float32MultiArray = ts.types['std_msgs/msg/Float32MultiArray']
    MultiArrayLayout = ts.types['std_msgs/msg/MultiArrayLayout']
    MultiArrayDimension = ts.types['std_msgs/msg/MultiArrayDimension']
    Int32 = ts.types['std_msgs/msg/Int32']
    d = int(fps.shape[1])
    writer = _open_writer(out, storage)
    with writer:
        fp_conn = writer.add_connection('/' + FINGERPRINT_TOPIC, Float32MultiArray.__msgtype__,
                                        typestore=ts)
        tp_conn = (writer.add_connection('/' + TRUE_PLACE_TOPIC, Int32.__msgtype__,
                                         typestore=ts) if true_place else None)
        for i, (place, fp) in enumerate(zip(walk, fps)):
            t = _EPOCH_NS + int(round(i * period * 1e9))
            if tp_conn is not None:
                writer.write(tp_conn, t, bytes(ts.serialize_cdr(Int32(data=int(place)),
                                                                Int32.__msgtype__)))
            msg = Float32MultiArray(
                layout=MultiArrayLayout(
                    dim=[MultiArrayDimension(label=label, size=d, stride=d)], data_offset=0),
                data=np.asarray(fp, dtype=np.float32))
            writer.write(fp_conn, t + 1000,
                         bytes(ts.serialize_cdr(msg, Float32MultiArray.__msgtype__)))
    return np.column_stack([np.asarray(walk, dtype=np.int64), np.arange(len(walk))])


def _random_walk(G, length: int, start, rng) -> list:
    """A random walk of ``length`` places on G (``environments.random_traversal``)."""
    from topomap_ros.core.environments import random_traversal

    return list(random_traversal(G, length, start=start, seed=rng))


def read_bag(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
    """Iterate over the messages of a rosbag2 bag in time order.

    Parameters
    ----------
    path : path
        A bag directory (with ``metadata.yaml``), or a single ``.db3`` / ``.mcap`` file.
    topics : sequence of str, optional
        Keep only these topics (relative names, matched with :func:`topic_matches`).

    Yields
    ------
    BagMessage

    Raises
    ------
    InputError
        If the bag does not exist or cannot be read.
    """
    reader = _open_reader(path)
    try:
        conns = [c for c in reader.connections
                 if topics is None or any(topic_matches(c.topic, t) for t in topics)]
        if not conns:
            return
        for conn, timestamp, raw in reader.messages(connections=conns):
            yield BagMessage(conn.topic, conn.msgtype, int(timestamp), bytes(raw))
    finally:
        reader.close()


def bag_info(path: str | Path) -> dict:
    """Topics, types, message counts and duration of a bag.

    Returns
    -------
    dict
        ``{'topics': {topic: {'type': str, 'count': int}}, 'duration': float (s),
        'messages': int}``
    """
    reader = _open_reader(path)
    try:
        topics: dict[str, dict] = {}
        for c in reader.connections:
            entry = topics.setdefault(c.topic, {'type': c.msgtype, 'count': 0})
            entry['count'] += int(c.msgcount)
        return {'topics': topics, 'duration': reader.duration * 1e-9,
                'messages': int(reader.message_count)}
    finally:
        reader.close()


def _open_reader(path: str | Path) -> Any:
    """An opened rosbags ``Reader`` of the bag at ``path``; InputError (one line) if none."""
    from rosbags.rosbag2 import Reader, ReaderError

    p = Path(path)
    if not p.exists():
        raise InputError(f'bag {str(p)!r} does not exist')
    try:
        reader = Reader(p)
        reader.open()
    except (ReaderError, OSError) as err:  # OSError: no metadata.yaml, unreadable file
        # a YAML error spans lines (the offending text, a caret)
        raise InputError(f'cannot read bag {str(p)!r}: {" ".join(str(err).split())}') from None
    return reader


# --------------------------------------------------------------------------- recording

def _msg_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    import importlib

    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise InputError(f'not a message type: {msgtype!r}')
    try:
        module = importlib.import_module(f'{parts[0]}.msg')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise InputError(f'message type {msgtype!r} is not available') from None


def _subscription_qos(node, relative: str, name: str):
    """QoS to record ``name`` with: what its publishers offer, else the package default.

    A best-effort subscription matches every publisher but may drop samples; when all
    current publishers are reliable (transient local) the recorder subscribes alike.
    """
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from topomap_ros.nodes import conversions as conv

    rel = relative.strip('/')
    if rel in ('sonar/scan', 'camera/panorama'):
        qos = conv.sensor_qos(reliable=False)
    elif rel in ('topological_map', 'topological_map/markers'):
        qos = conv.map_qos()
    elif rel == FINGERPRINT_TOPIC:
        qos = conv.fingerprint_qos()
    elif rel == TRUE_PLACE_TOPIC:
        qos = conv.truth_qos()
    else:
        qos = conv.event_qos()
    infos = node.get_publishers_info_by_topic(name)
    if infos:
        offered = [i.qos_profile for i in infos]
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos.reliability = ReliabilityPolicy.RELIABLE if reliable else \
            ReliabilityPolicy.BEST_EFFORT
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL if latched else \
            DurabilityPolicy.VOLATILE
        qos.depth = max(qos.depth, 200)
    return qos


def record_bag(out: str | Path, topics: Sequence[str], *, duration: float | None = None,
               count: int | None = None, storage: str = 'sqlite3',
               discovery_timeout: float = 5.0, args: Sequence[str] | None = None,
               drain: float = 0.5) -> dict:
    """Record live topics into a new bag (needs a running ROS graph, not ``ros2 bag``).

    Parameters
    ----------
    out : path
        Bag directory to create (must not exist).
    topics : sequence of str
        Topic names; relative ones resolve in the recorder's namespace.
    duration : float, optional
        Stop after this many seconds.
    count : int, optional
        Stop after this many messages on the first topic (later ones are not written),
        once ``drain`` seconds have let messages still in flight on the other topics
        arrive (topics are not ordered with respect to each other).
    storage : {'sqlite3', 'mcap'}
    discovery_timeout : float
        Seconds to wait for the type of a topic not in :data:`KNOWN_TOPIC_TYPES`.
    args : sequence of str, optional
        ROS arguments (``--ros-args ...``) for the recorder node.
    drain : float
        Seconds to keep recording the other topics after ``count`` was reached.

    Returns
    -------
    dict
        Messages written per resolved topic name.

    Raises
    ------
    InputError
        On no topics, an existing ``out``, or a topic whose type cannot be found.
    """
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    if not topics:
        raise InputError('no topics to record')
    if Path(out).exists():
        raise InputError(f'{out} exists already; rosbag2 bags are never overwritten')
    if duration is not None and not duration > 0:
        raise InputError(f'duration must be > 0, got {duration}')
    ts = _typestore()
    context = Context()
    # ALL: SIGINT and SIGTERM shut the context down, the loop ends and the bag is closed
    rclpy.init(args=list(args) if args else None, context=context,
               signal_handler_options=SignalHandlerOptions.ALL)
    node = rclpy.create_node('topomap_bag_recorder', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    writer = None
    counts: dict[str, int] = {}
    try:
        resolved = []
        for t in topics:
            name = node.resolve_topic_name(t)
            msgtype = _lookup_type(node, executor, t, name, discovery_timeout)
            resolved.append((t, name, msgtype))
        # let publishers be discovered so their QoS can be matched (at most 1 s)
        deadline = time.monotonic() + min(1.0, discovery_timeout)
        while time.monotonic() < deadline and not all(
                node.count_publishers(name) > 0 for _, name, _ in resolved):
            executor.spin_once(timeout_sec=0.05)
        writer = _open_writer(out, storage)
        writer.open()
        first = resolved[0][1]
        for rel, name, msgtype in resolved:
            conn = writer.add_connection(name, msgtype, typestore=ts)
            counts[name] = 0

            def callback(raw, _conn=conn, _name=name):
                if _name == first and count is not None and counts[first] >= int(count):
                    return
                writer.write(_conn, time.time_ns(), raw)
                counts[_name] += 1

            node.create_subscription(_msg_class(msgtype), name, callback,
                                     _subscription_qos(node, rel, name), raw=True)
        node.get_logger().info(f'recording {", ".join(n for _, n, _ in resolved)} to {out}')
        t_end = None if duration is None else time.monotonic() + float(duration)
        draining = False
        while context.ok():
            if t_end is not None and time.monotonic() >= t_end:
                break
            if count is not None and counts[first] >= int(count) and not draining:
                draining = True  # the callback writes no more of the first topic
                drain_end = time.monotonic() + max(0.0, float(drain))
                t_end = drain_end if t_end is None else min(t_end, drain_end)
            try:
                executor.spin_once(timeout_sec=0.05)
            except RCLError:
                if context.ok():
                    raise
                break  # a signal shut the context down after the check above
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if writer is not None and writer.storage is not None:
            writer.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return counts


def _lookup_type(node, executor, relative: str, name: str, timeout: float) -> str:
    known = KNOWN_TOPIC_TYPES.get(relative.strip('/'))
    if known is None:
        for key, value in KNOWN_TOPIC_TYPES.items():
            if topic_matches(name, key):
                known = value
                break
    if known is not None:
        return known
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for topic, types in node.get_topic_names_and_types():
            if topic == name and types:
                return types[0]
        executor.spin_once(timeout_sec=0.1)
    raise InputError(f'type of topic {name!r} unknown and not seen within {timeout} s')


# --------------------------------------------------------------------------- CLI

def _parser() -> argparse.ArgumentParser:
    p = one_line_parser('topomap_ros.bag')(
        prog='python -m topomap_ros.bag',
        description='Synthesise, record and inspect rosbag2 bags of place fingerprints.')
    sub = p.add_subparsers(dest='command', required=True)
    s = sub.add_parser('synth', help='write a bag of a random Wean Hall traversal (no ROS)')
    s.add_argument('--out', required=True, help='bag directory to create')
    s.add_argument('--length', type=int, default=100, help='place visits (default 100)')
    s.add_argument('--seed', type=int, default=None, help='random seed')
    s.add_argument('--kind', default='sonar_radius',
                   help='sonar_radius | rgb_hist_5x5x5 | sonar_radius+rgb_hist_5x5x5 '
                        '(aliases sonar, colour, both)')
    s.add_argument('--start', type=int, default=-1, help='start place (-1 random)')
    s.add_argument('--storage', choices=STORAGES, default='sqlite3')
    s.add_argument('--period', type=float, default=0.25, help='seconds between visits')
    s.add_argument('--no-true-place', action='store_true',
                   help='do not write traversal/true_place')
    r = sub.add_parser('record', help='record live topics into a bag')
    r.add_argument('--out', required=True, help='bag directory to create')
    r.add_argument('--topics', nargs='+', default=[FINGERPRINT_TOPIC, TRUE_PLACE_TOPIC])
    r.add_argument('--duration', type=float, default=None, help='seconds to record')
    r.add_argument('--count', type=int, default=None,
                   help='stop after this many messages on the first topic')
    r.add_argument('--drain', type=float, default=0.5,
                   help='seconds to keep the other topics after --count (0.5)')
    r.add_argument('--storage', choices=STORAGES, default='sqlite3')
    i = sub.add_parser('info', help='topics and message counts of a bag')
    i.add_argument('bag')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if '--ros-args' in argv:
        k = argv.index('--ros-args')
        argv, ros_args = argv[:k], argv[k:]
    args = _parser().parse_args(argv)
    try:
        if args.command == 'synth':
            start = None if args.start < 0 else args.start
            walk = synth_bag(args.out, length=args.length, kind=args.kind, seed=args.seed,
                             start=start, storage=args.storage, period=args.period,
                             true_place=not args.no_true_place)
            print(f'wrote {len(walk)} fingerprints ({resolve_kind(args.kind)}) to {args.out}')
        elif args.command == 'record':
            counts = record_bag(args.out, args.topics, duration=args.duration,
                                count=args.count, storage=args.storage, drain=args.drain,
                                args=['prog'] + ros_args if ros_args else None)
            for topic, n in counts.items():
                print(f'{topic}: {n}')
        else:
            info = bag_info(args.bag)
            for topic, entry in sorted(info['topics'].items()):
                print(f'{topic}  {entry["type"]}  {entry["count"]}')
            print(f'{info["messages"]} messages, {info["duration"]:.3f} s')
    except InputError as err:
        print(f'topomap_ros.bag: error: {err}', file=sys.stderr)
        return EXIT_INPUT
    return 0


if __name__ == '__main__':
    sys.exit(main())
