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
        --kind sonar_radius [--storage sqlite3|mcap] [--period 0.25] [--start -1] \\
        [--environment FILE]

It writes ``/place_fingerprint`` (std_msgs/Float32MultiArray, kind in
``layout.dim[0].label``) and ``/traversal/true_place`` (std_msgs/Int32, the ground truth,
1 µs before its fingerprint) for every visit, ``--period`` seconds apart. ``--kind`` is
``sonar_radius``, ``rgb_hist_5x5x5`` or ``sonar_radius+rgb_hist_5x5x5`` (or the aliases
``sonar``, ``colour``, ``both``), or a chromaticity kind (``rgb_chroma_5x5x5``, fused
``sonar_radius+rgb_chroma_5x5x5``). ``--length`` is 1..1000000 (as the traversal node's);
``--seed`` an integer >= 0 (omitted: fresh entropy, as the other tools); ``--period``
more than 1 µs (at least 1 ns with ``--no-true-place``: the bag's timestamps are
nanoseconds) and short enough for the last visit to fit in them (year 2262).

With ``--environment FILE`` the walk is on an environment file
(:func:`topomap_ros.core.recorded.read_environment`) and the fingerprints are its
recordings, of its kind: ``--kind`` may name that kind (any spelling), or be left out;
another kind, a file of plain vectors and a file the reader refuses are one error line.
``--start`` and ``/traversal/true_place`` number the places as the traversal node does
(:func:`place_numbers`: the ids when they are all integers, else the index in the file's
node order). The walk and the sampling are the traversal's fingerprints mode
(:func:`fingerprint_walk`): a seed gives the same visits in the bag as live.

Record live topics (any nodes running, e.g. a traversal and a place detector)::

    python -m topomap_ros.bag record --out live_bag \\
        --topics place_fingerprint traversal/true_place [--duration 30] [--count 100] \\
        [--storage sqlite3|mcap] [--ros-args -r __ns:=/robot1]

It stops after ``--duration`` seconds, after ``--count`` messages on the first topic, or
on Ctrl-C or SIGTERM, and always closes the bag properly. Recording starts once every
topic is subscribed, with the log line ``recording TOPICS to OUT``; interrupted before
(while it imports, looks up the topics' types or waits for their publishers), it writes
no bag and exits 130. Relative topic names are resolved in the recorder's namespace.
Types of the topics of this package are known; other topics are looked up in the ROS
graph.

Show what a bag holds::

    python -m topomap_ros.bag info walk_bag

Replay a bag (recorded speed; ``playback_rate`` multiplies it, 0 = as fast as possible)::

    traversal --ros-args -p mode:=bag -p bag_path:=walk_bag -p playback_rate:=0.0

Exit codes: 0 done (also a recording stopped by a signal), 2 bad input (one line on
stderr, no traceback), 130 interrupted before anything was written (the line
``topomap_ros.bag: interrupted`` on stderr, no traceback, from the first of the module's
imports on).

A bag is written in a hidden sibling folder (``.NAME.XXXXXXXX.partial``) and renamed to
``--out`` only once it is complete: bad input, an unwritable target, a full disk or an
interruption never leave a half-written bag at ``--out`` (nor the sibling).

Python API
----------
:func:`synth_bag`, :func:`read_bag`, :func:`bag_info`, :func:`record_bag`; shared with the
traversal node: :func:`place_numbers`, :func:`start_place`, :func:`check_file_kind`,
:func:`fingerprint_walk`.
"""

from __future__ import annotations

if __name__ == '__main__':
    # python -m topomap_ros.bag: this copy only hands over to the module imported with
    # the signals deferred, so that a Ctrl-C during its imports exits as one later does
    import sys
    from topomap_ros._signals import run_main
    sys.exit(run_main('topomap_ros.bag', 'topomap_ros.bag'))

import argparse
import contextlib
import os
import shutil
import sqlite3
import struct
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Hashable
from typing import Any, Iterator, Sequence

import numpy as np

from topomap_ros._cli_util import (MAX_LENGTH, EXIT_INPUT, count_arg, int_arg, length_arg,
                                   non_negative_arg, not_stdout, one_line_parser, plural,
                                   positive_arg, rcl_text, seed_arg, split_ros_args)
from topomap_ros._signals import deferred_signals, sigterm_interrupts
from topomap_ros.core._args import make_rng, nonnegative_real, positive_real, whole
from topomap_ros.core.errors import InputError

__all__ = [
    'BagMessage',
    'STORAGES',
    'KNOWN_TOPIC_TYPES',
    'FINGERPRINT_TOPIC',
    'TRUE_PLACE_TOPIC',
    'resolve_kind',
    'synth_bag',
    'place_numbers',
    'start_place',
    'check_file_kind',
    'fingerprint_walk',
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
    'camera/panorama/compressed': 'sensor_msgs/msg/CompressedImage',
    'current_place': 'std_msgs/msg/Int32',
    'topological_map': 'std_msgs/msg/String',
    'topological_map/markers': 'visualization_msgs/msg/MarkerArray',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}

#: The sensor topics: best effort (sensor data QoS) unless every publisher is reliable.
SENSOR_TOPICS = ('sonar/scan', 'camera/panorama', 'camera/panorama/compressed')

_EPOCH_NS = 1_700_000_000 * 1_000_000_000  # fixed start time of synthesised bags
#: true_place is written this many ns before its fingerprint
_TRUE_PLACE_LEAD_NS = 1000
#: largest timestamp of a bag: sqlite3 stores them as signed 64-bit integers
_MAX_TIMESTAMP_NS = 2**63 - 1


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
    from topomap_ros.core.fingerprints import KIND_ALIASES, FingerprintSpace

    if not isinstance(kind, str):
        raise InputError(f'kind must be a string, got {kind!r}')
    label = KIND_ALIASES.get(kind, kind)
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


def _refuse_existing(out: Path) -> None:
    if out.exists() or out.is_symlink():
        raise InputError(f'{out} exists already; rosbag2 bags are never overwritten')
    if out.name in ('', '.', '..'):
        raise InputError(f'{str(out)!r} is not a name for a new bag folder')


def _oserror_text(err: BaseException) -> str:
    text = getattr(err, 'strerror', None) or str(err) or type(err).__name__
    return ' '.join(text.split())


@contextlib.contextmanager
def _staged_bag(out: str | Path) -> Iterator[Path]:
    """The path to write the new bag ``out`` at; moved to ``out`` when the block succeeds.

    The bag is written in a hidden sibling folder ``.NAME.XXXXXXXX.partial`` (same file
    system: the final rename is atomic) and keeps its own name inside it, so the storage
    file is ``NAME.db3`` / ``NAME.mcap`` as ``rosbags`` names it. Whatever the block
    raises (bad input, a full disk, KeyboardInterrupt), the sibling and any parent
    folders made for it are removed: a half-written bag is never left behind. If the
    block leaves nothing at the path (nothing to record), nothing is made.

    Raises
    ------
    InputError
        If ``out`` exists, or on an OSError or sqlite3 error (unwritable folder, full
        disk) while the bag is written; one line. If ``out`` appeared while the bag was
        written, the complete bag is kept in the sibling and the message says where.
    """
    out = Path(out)
    _refuse_existing(out)
    parent = out.parent
    made = []                                 # missing parent folders, deepest first
    p = parent
    while not p.exists() and not p.is_symlink() and p != p.parent:
        made.append(p)
        p = p.parent
    if p.exists() and not p.is_dir():
        raise InputError(f'cannot write bag {str(out)!r}: {p} is not a folder')
    stage = None

    def remove_all() -> None:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        for folder in made:                   # only the ones made here, if still empty
            with contextlib.suppress(OSError):
                folder.rmdir()

    try:
        parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f'.{out.name}.', suffix='.partial', dir=parent))
        target = stage / out.name
        yield target
    except (OSError, sqlite3.Error) as err:
        remove_all()
        raise InputError(f'cannot write bag {str(out)!r}: {_oserror_text(err)}') from None
    except BaseException:
        remove_all()
        raise
    if not target.exists():                   # nothing was written
        remove_all()
        return
    try:
        if out.exists() or out.is_symlink():  # made by someone else meanwhile
            raise FileExistsError(f'{out} appeared meanwhile')
        os.rename(target, out)                # atomic, same folder
    except OSError as err:                    # the bag is complete: keep it
        raise InputError(f'cannot move the bag to {str(out)!r} ({_oserror_text(err)}); '
                         f'it is in {target}') from None
    with contextlib.suppress(OSError):
        stage.rmdir()


def _period_ns(period: Any, length: int) -> int:
    """``period`` s in ns; InputError unless > 0 and the last of ``length`` visits fits."""
    period = positive_real('period', period)            # finite, > 0 (NaN refused)
    limit_ns = (_MAX_TIMESTAMP_NS - _EPOCH_NS - _TRUE_PLACE_LEAD_NS) // max(1, length - 1)
    ns = period * 1e9
    if ns > limit_ns:                                   # before round(): 1e300 * 1e9 is inf
        visits = f'{length} visit{"s" if length > 1 else ""}'
        raise InputError(f'period must be at most {limit_ns * 1e-9:.6g} s for {visits} '
                         f'(the bag\'s timestamps are 64-bit nanoseconds, up to the year '
                         f'2262), got {period!r}')
    return round(ns)


def synth_bag(out: str | Path, *, length: int = 100, kind: str | None = None,
              seed=None, start: int | None = None, storage: str = 'sqlite3',
              period: float = 0.25, true_place: bool = True,
              environment: str | Path | Any | None = None) -> np.ndarray:
    """Write a bag of a random traversal (Wean Hall or an environment file) with recorded
    fingerprints.

    The walk and the fingerprints are the traversal node's in fingerprints mode
    (:func:`fingerprint_walk`): a seed gives the same visits in the bag as on the live
    topics.

    Parameters
    ----------
    out : path
        Bag directory to create (must not exist).
    length : int
        Number of place visits (>= 1).
    kind : str, optional
        Fingerprint kind or alias (see :func:`resolve_kind`). None: ``sonar_radius`` in
        Wean Hall, the file's kind with an ``environment`` (another kind is refused).
    seed : int >= 0, numpy.random.Generator or None
        Seeds the walk and the sampling; None draws fresh entropy.
    start : int, optional
        Start place, numbered as ``/traversal/true_place`` numbers it
        (:func:`place_numbers`); random when ``None``.
    storage : {'sqlite3', 'mcap'}
    period : float
        Seconds between visits: more than 1 µs (at least 1 ns without ``true_place``),
        so that every message has a timestamp of its own in time order, and at most
        what lets the last visit fit in the bag's 64-bit nanosecond timestamps.
    true_place : bool
        Also write ``/traversal/true_place`` (1 µs before each fingerprint).
    environment : path or RecordedEnvironment, optional
        An environment file (:func:`~topomap_ros.core.recorded.read_environment`), or
        one already read, to walk instead of the embedded Wean Hall database.

    Returns
    -------
    numpy.ndarray, shape (length, 2)
        Rows ``(true place, index)``, the place numbered as in the bag; the fingerprints
        are in the bag.

    Raises
    ------
    InputError
        On a bad length, seed, period, kind, start place, storage, environment file (the
        reader's message), an existing ``out`` or one that cannot be written (one line;
        nothing is left at ``out``).
    """
    from rosbags.rosbag2 import Writer

    length = whole('length', length)
    if length > MAX_LENGTH:
        raise InputError(f'length must be at most {MAX_LENGTH}, got {length}')
    period_ns = _period_ns(period, length)
    if true_place and period_ns <= _TRUE_PLACE_LEAD_NS:
        raise InputError(f'period must be more than 1e-06 s: true_place is written 1 µs '
                         f'before each fingerprint, in nanoseconds, got {period!r}')
    if period_ns < 1:
        raise InputError(f'period must be at least 1e-09 s: the bag\'s timestamps are '
                         f'nanoseconds, got {period!r}')
    env = _synth_environment(environment, kind)
    label = env.kind
    plugin = _storage_plugin(storage)
    rng = make_rng(seed)
    numbers = place_numbers(env.graph.nodes)
    if start is not None:
        start = start_place(env, whole('start', start, lo=0))
    ts = _typestore()
    with _staged_bag(out) as path:            # an unwritable out fails before the work
        walk, fps = fingerprint_walk(env, length, start, rng)
        walk = [numbers[p] for p in walk]
        d = int(fps.shape[1])
        _write_synth(Writer(path, version=9, storage_plugin=plugin), ts, walk, fps, label, d,
                     period_ns, true_place)
    return np.column_stack([np.asarray(walk, dtype=np.int64), np.arange(len(walk))])


def _synth_environment(environment, kind: str | None, option: str = 'kind'):
    """The environment a bag is synthesised from, of the kind it is written in; ``option``
    names the kind in the messages (the command line's ``--kind``)."""
    from topomap_ros.core import wean_hall
    from topomap_ros.core.recorded import RecordedEnvironment, read_environment

    if environment is None:
        return wean_hall.environment(resolve_kind('sonar_radius' if kind is None else kind))
    if isinstance(environment, RecordedEnvironment):
        env, path = environment, environment.name
    else:
        path = str(environment)
        try:
            env = read_environment(environment)
        except InputError as err:             # it names the file
            raise InputError(f'environment {err}') from None
    check_file_kind(path, env, '' if kind is None else kind, unset='leave it out',
                    option=option)
    return env


# ------------------------------------------------------- the traversal's walk, shared

def place_numbers(places: Sequence[Hashable]) -> dict[Hashable, int]:
    """Place -> its number on ``traversal/true_place`` and in ``start``.

    Its id when every id is an integer one Int32 (and start's -1) can carry, as Wean
    Hall's 0..10 are; else its index in ``places`` (the file's node order). The
    traversal node and :func:`synth_bag` number places so.
    """
    places = list(places)
    by_id = all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**31
                for v in places)
    return {v: (v if by_id else i) for i, v in enumerate(places)}


def start_place(env: Any, start: int) -> Hashable:
    """The place of ``env`` numbered ``start`` (:func:`place_numbers`).

    Raises
    ------
    InputError
        When no place has that number; the message lists the numbers.
    """
    numbers = place_numbers(env.graph.nodes)
    by_number = {k: v for v, k in numbers.items()}
    if start in by_number:
        return by_number[start]
    if all(k == v for v, k in numbers.items()):
        shown = _numbers_text(sorted(by_number))
        raise InputError(f'start {start} is not a place of {env.name}: {shown}, '
                         f'or -1 = random')
    raise InputError(f'start {start} is not a place of {env.name}: '
                     f"0..{len(numbers) - 1}, its index in the file's node order "
                     f'(its ids are not all integers), or -1 = random')


def _numbers_text(numbers: list[int]) -> str:
    """``0..10`` for a run of integers, else the first few of them."""
    if numbers == list(range(numbers[0], numbers[-1] + 1)):
        return f'{numbers[0]}..{numbers[-1]}'
    return ', '.join(map(str, numbers[:5])) + (', ...' if len(numbers) > 5 else '')


def check_file_kind(path: str, env: Any, kind: str = '', *, unset: str = "''",
                    option: str = 'kind') -> str:
    """The fingerprint kind of ``place_fingerprint`` on an environment file: the file's.

    ``kind`` '' is the file's; another spelling of it is accepted. ``unset`` says how
    to leave the kind out, and ``option`` what the kind is called (the node's parameter
    ``kind``, the command line's ``--kind``), in the message.

    Raises
    ------
    InputError
        One line: a file of plain vectors, or a ``kind`` other than the file's.
    """
    from topomap_ros.core.fingerprints import FingerprintSpace

    try:
        FingerprintSpace.from_kind_label(env.kind)
    except InputError:
        raise InputError(f'environment {path} records plain vectors ({env.kind}); '
                         f'place_fingerprint carries fingerprint kinds only '
                         f'(sonar_radius, rgb_hist_NxNxN, rgb_channels_3xN, '
                         f'rgb_chroma_NxNxN, joined by +)') from None
    if kind and FingerprintSpace(resolve_kind(kind)).kind != env.kind:
        raise InputError(f'{option} {kind} contradicts environment {path}, which records '
                         f"{env.kind}: set {option} to {env.kind} or {unset} "
                         f"(the file's kind)")
    return env.kind


def fingerprint_walk(env: Any, length: int, start: Hashable | None,
                     rng: np.random.Generator) -> tuple[list, np.ndarray]:
    """The visits of a fingerprints-mode traversal: a random walk on ``env.graph`` and a
    random recording per visit (``RecordedEnvironment.sample``), both drawn from ``rng``.

    The traversal node and :func:`synth_bag` walk with it: one seed, one walk.

    Returns
    -------
    walk : list
        Place ids in visiting order.
    fingerprints : numpy.ndarray
        float64 array (length, D).
    """
    walk = _random_walk(env.graph, length, start, rng)
    return walk, env.sample(walk, seed=rng)


def _write_synth(writer, ts, walk, fps, label: str, d: int, period_ns: int,
                 true_place: bool) -> None:
    Float32MultiArray = ts.types['std_msgs/msg/Float32MultiArray']
    MultiArrayLayout = ts.types['std_msgs/msg/MultiArrayLayout']
    MultiArrayDimension = ts.types['std_msgs/msg/MultiArrayDimension']
    Int32 = ts.types['std_msgs/msg/Int32']
    with writer:
        fp_conn = writer.add_connection('/' + FINGERPRINT_TOPIC, Float32MultiArray.__msgtype__,
                                        typestore=ts)
        tp_conn = (writer.add_connection('/' + TRUE_PLACE_TOPIC, Int32.__msgtype__,
                                         typestore=ts) if true_place else None)
        for i, (place, fp) in enumerate(zip(walk, fps)):
            # integer arithmetic: strictly increasing, exact, within int64 (_period_ns)
            t = _EPOCH_NS + i * period_ns
            if tp_conn is not None:
                writer.write(tp_conn, t, bytes(ts.serialize_cdr(Int32(data=int(place)),
                                                                Int32.__msgtype__)))
            msg = Float32MultiArray(
                layout=MultiArrayLayout(
                    dim=[MultiArrayDimension(label=label, size=d, stride=d)], data_offset=0),
                data=np.asarray(fp, dtype=np.float32))
            writer.write(fp_conn, t + _TRUE_PLACE_LEAD_NS,
                         bytes(ts.serialize_cdr(msg, Float32MultiArray.__msgtype__)))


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
    from rosbags.rosbag2 import ReaderError

    reader = _open_reader(path)
    try:
        conns = [c for c in reader.connections
                 if topics is None or any(topic_matches(c.topic, t) for t in topics)]
        if not conns:
            return
        messages = reader.messages(connections=conns)
        while True:
            try:
                conn, timestamp, raw = next(messages)
            except StopIteration:
                return
            except (ReaderError, OverflowError, ValueError, struct.error,
                    sqlite3.Error) as err:
                # a damaged storage file: rosbags fails in the middle of the messages
                # (a record length beyond the file or too short for its fields)
                raise InputError(f'cannot read bag {str(path)!r}: '
                                 f'{_oserror_text(err)}') from None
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

    def counted(what: str, value: Any) -> int:
        # rosbags takes the counts and the duration from metadata.yaml as they are
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise InputError(f'cannot read bag {str(path)!r}: metadata.yaml gives {what} '
                             f'{value!r}, not an integer >= 0')
        return value

    try:
        topics: dict[str, dict] = {}
        for c in reader.connections:
            entry = topics.setdefault(c.topic, {'type': c.msgtype, 'count': 0})
            entry['count'] += counted(f'message count of {c.topic}', c.msgcount)
        return {'topics': topics, 'duration': counted('duration', reader.duration) * 1e-9,
                'messages': counted('message count', reader.message_count)}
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
    # OSError: no metadata.yaml, unreadable file; UnicodeDecodeError (a ValueError): a
    # metadata.yaml that is no UTF-8 text
    except (ReaderError, OSError, ValueError) as err:
        # a YAML error spans lines (the offending text, a caret)
        raise InputError(f'cannot read bag {str(p)!r}: {" ".join(str(err).split())}') from None
    except TypeError as err:  # a duration that is no number: rosbags adds 1 to it unchecked
        raise InputError(f'cannot read bag {str(p)!r}: metadata.yaml holds a value of the '
                         f'wrong type ({" ".join(str(err).split())})') from None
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
    # the package's name for it, also namespaced (as record types it: /robot1/sonar/scan)
    rel = next((key for key in KNOWN_TOPIC_TYPES if topic_matches(rel, key)), rel)
    if rel in SENSOR_TOPICS:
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

    The bag is written in a hidden sibling folder and renamed to ``out`` when closed;
    on an error (or an interruption before recording started) nothing is left behind.

    Parameters
    ----------
    out : path
        Bag directory to create (must not exist).
    topics : sequence of str
        Topic names; relative ones resolve in the recorder's namespace. A name given
        twice (``place_fingerprint /place_fingerprint``) is recorded once.
    duration : float, optional
        Stop after this many seconds (> 0, finite).
    count : int, optional
        Stop after this many messages on the first topic (>= 1; later ones are not
        written), once ``drain`` seconds have let messages still in flight on the other
        topics arrive (topics are not ordered with respect to each other). Messages of
        the other topics sent after the last recorded one of the first topic (by their
        publishers' send time) are not written: they were not in flight.
    storage : {'sqlite3', 'mcap'}
    discovery_timeout : float
        Seconds (>= 0) to wait for the type of a topic not in :data:`KNOWN_TOPIC_TYPES`.
    args : sequence of str, optional
        ROS arguments (``--ros-args ...``) for the recorder node.
    drain : float
        Seconds (>= 0, finite) to keep recording the other topics after ``count`` was
        reached.

    Returns
    -------
    dict
        Messages written per resolved topic name.

    Raises
    ------
    InputError
        On no topics, a bad topic name, a bad number, bad ROS
        arguments, an existing ``out`` or one that cannot be written, or a topic whose
        type cannot be found (one line each).
    KeyboardInterrupt
        If interrupted (Ctrl-C, SIGTERM) before recording started, i.e. before every
        topic was subscribed (the ``recording ...`` log line); no bag is written.
    """
    topics = [topics] if isinstance(topics, str) else list(topics)
    if not topics:
        raise InputError('no topics to record')
    for t in topics:
        if not isinstance(t, str):
            raise InputError(f'topic names must be strings, got {t!r}')
    if duration is not None:
        duration = positive_real('duration', duration)
    if count is not None:
        count = whole('count', count)
    drain = nonnegative_real('drain', drain)
    discovery_timeout = nonnegative_real('discovery_timeout', discovery_timeout)
    plugin = _storage_plugin(storage)
    if args:
        split_ros_args(list(args))
    with _staged_bag(out) as path:            # an unwritable out fails before ROS starts
        return _record(path, out, topics, duration, count, plugin, discovery_timeout,
                       args, drain)


class _Interrupted(Exception):
    """A signal stopped the recorder while it was still looking up topics."""


@contextlib.contextmanager
def _quiet_signals(flag: list):
    """SIGINT and SIGTERM only set ``flag[0]`` (and, through rclpy, shut the context down).

    Installed before ``rclpy.init``, whose handlers then chain to these instead of
    Python's default SIGINT handler: no KeyboardInterrupt can strike in the middle of a
    write or of closing the bag. Left alone off the main thread, or when rclpy's
    handlers are installed already (they would be replaced).
    """
    import signal
    import threading

    from rclpy.signals import (SignalHandlerOptions, get_current_signal_handlers_options,
                               uninstall_signal_handlers)

    if threading.current_thread() is not threading.main_thread() or \
            get_current_signal_handlers_options() != SignalHandlerOptions.NO:
        yield
        return

    def note(signum, frame):
        flag[0] = True

    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        if get_current_signal_handlers_options() != SignalHandlerOptions.NO:
            uninstall_signal_handlers()       # installed by our init: gives ours back
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _new_executor(context):
    """A SingleThreadedExecutor on ``context`` that fails quietly if the context is down.

    A signal can shut the context down while the executor is being built; its
    ``__init__`` then raises before setting ``_sigint_gc``, and rclpy's ``__del__``
    reported the missing attribute as an ignored exception, with a traceback, after the
    recorder had said "interrupted". With a class default of None there is nothing to
    destroy.
    """
    from rclpy.executors import SingleThreadedExecutor

    class _Executor(SingleThreadedExecutor):
        _sigint_gc = None

    return _Executor(context=context)


def _record(path: Path, out, topics: list, duration, count, plugin, discovery_timeout,
            args, drain) -> dict:
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError, UnknownROSArgsError
    from rclpy.context import Context
    from rclpy.exceptions import NotInitializedException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from rosbags.rosbag2 import Writer

    from topomap_ros.nodes._main import shutdown_rclpy

    ts = _typestore()
    context = Context()
    signalled = [False]

    def running() -> bool:
        return context.ok() and not signalled[0]

    def refused(what: str, err: BaseException) -> Exception:
        # after a signal rcl fails on the shut-down context: an interruption, not input
        return _Interrupted() if not running() else InputError(f'{what}: {rcl_text(err)}')

    with _quiet_signals(signalled):
        try:
            # ALL: SIGINT and SIGTERM shut the context down, the loop ends, the bag is closed
            rclpy.init(args=list(args) if args else None, context=context,
                       signal_handler_options=SignalHandlerOptions.ALL)
        except (RCLError, UnknownROSArgsError) as err:
            shutdown_rclpy(context)
            raise InputError(f'bad ROS arguments: {rcl_text(err)}') from None
        node = executor = writer = None
        counts: dict[str, int] = {}
        failed = True
        started = False       # every topic subscribed: from here on the bag is kept
        try:
            try:
                node = rclpy.create_node('topomap_bag_recorder', context=context)
            except (RCLError, NotInitializedException) as err:
                raise refused('cannot start the recorder', err) from None
            executor = _new_executor(context)
            executor.add_node(node)
            resolved = []
            for t in topics:
                try:
                    name = node.resolve_topic_name(t)
                except RCLError as err:
                    raise refused(f'bad topic name {t!r}', err) from None
                if any(name == n for _, n, _, _ in resolved):
                    continue                  # given twice (as the CLI's Distinct lists)
                msgtype = _lookup_type(node, executor, t, name, discovery_timeout, running)
                if msgtype not in ts.types:
                    raise InputError(f'cannot record {name}: type {msgtype} is not known to '
                                     f'the rosbags typestore (ROS 2 Jazzy)')
                resolved.append((t, name, msgtype, _msg_class(msgtype)))
            # let publishers be discovered so their QoS can be matched (at most 1 s)
            deadline = time.monotonic() + min(1.0, discovery_timeout)
            while running() and time.monotonic() < deadline and not all(
                    node.count_publishers(name) > 0 for _, name, _, _ in resolved):
                executor.spin_once(timeout_sec=0.05)
            if not running():
                raise _Interrupted
            writer = Writer(path, version=9, storage_plugin=plugin)
            writer.open()
            first = resolved[0][1]
            cutoff = [None]   # send time of the count-th message of the first topic
            for rel, name, msgtype, cls in resolved:
                conn = writer.add_connection(name, msgtype, typestore=ts)
                counts[name] = 0

                def callback(raw, info, *, _conn=conn, _name=name):
                    # (with the message info: rclpy passes it to a two-argument callback)
                    sent = info.get('source_timestamp') if isinstance(info, dict) else None
                    if count is not None:
                        if _name == first and counts[first] >= count:
                            return
                        if (_name != first and cutoff[0] is not None and sent is not None
                                and sent > cutoff[0]):
                            return    # sent after the last recorded one: not in flight
                    writer.write(_conn, time.time_ns(), raw)
                    counts[_name] += 1
                    if _name == first and count is not None and counts[first] == count:
                        cutoff[0] = sent

                node.create_subscription(cls, name, callback,
                                         _subscription_qos(node, rel, name), raw=True)
            if not running():
                raise _Interrupted    # with some topics only: not the bag asked for
            started = True
            node.get_logger().info(f'recording {", ".join(n for _, n, _, _ in resolved)} '
                                   f'to {out}')
            t_end = None if duration is None else time.monotonic() + duration
            draining = False
            while running():
                if t_end is not None and time.monotonic() >= t_end:
                    break
                if count is not None and counts[first] >= count and not draining:
                    draining = True  # the callback writes no more of the first topic
                    drain_end = time.monotonic() + drain
                    t_end = drain_end if t_end is None else min(t_end, drain_end)
                executor.spin_once(timeout_sec=0.05)
            failed = False
        except (KeyboardInterrupt, ExternalShutdownException, _Interrupted):
            failed = False
        except RCLError:
            if context.ok():
                raise
            failed = False  # a signal shut the context down in the middle of a wait
        finally:
            try:
                if writer is not None and writer.storage is not None:
                    if failed or not started:
                        writer.abort()    # the staged bag is removed anyway
                    else:
                        writer.close()
            finally:
                if executor is not None:
                    executor.shutdown()
                if node is not None:
                    node.destroy_node()
                shutdown_rclpy(context)
    if not started:
        raise KeyboardInterrupt       # interrupted before recording started: no bag
    return counts


def _lookup_type(node, executor, relative: str, name: str, timeout: float,
                 running=lambda: True) -> str:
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
        if not running():
            raise _Interrupted
        for topic, types in node.get_topic_names_and_types():
            if topic == name and types:
                return types[0]
        executor.spin_once(timeout_sec=0.1)
    raise InputError(f'type of topic {name!r} unknown and not seen within {timeout} s')


# --------------------------------------------------------------------------- CLI

_bag_dir_arg = not_stdout('a bag', "a bag directory (./- for one named '-')")


def _parser() -> argparse.ArgumentParser:
    p = one_line_parser('topomap_ros.bag')(
        prog='python -m topomap_ros.bag',
        description='Synthesise, record and inspect rosbag2 bags of place fingerprints.')
    sub = p.add_subparsers(dest='command', required=True)
    s = sub.add_parser('synth', help='write a bag of a random Wean Hall traversal, or one of '
                                     'an environment file (no ROS)')
    s.add_argument('--out', required=True, type=_bag_dir_arg,
                   help='bag directory to create')
    s.add_argument('--environment', default=None, metavar='FILE',
                   help='an environment file (topomap environment; README "File formats") '
                        'to walk instead of the embedded Wean Hall database')
    s.add_argument('--length', type=length_arg, default=100,
                   help=f'place visits, 1..{MAX_LENGTH} (default 100)')
    s.add_argument('--seed', type=seed_arg, default=None,
                   help='random seed, >= 0 (default: fresh entropy)')
    s.add_argument('--kind', default=None,
                   help='sonar_radius (default) | rgb_hist_5x5x5 | sonar_radius+rgb_hist_5x5x5 '
                        '(aliases sonar, colour, both), or a chromaticity kind: '
                        'rgb_chroma_5x5x5 | sonar_radius+rgb_chroma_5x5x5; with '
                        '--environment the file\'s kind (the default)')
    s.add_argument('--start', type=int_arg(lambda v: v >= -1, 'an integer >= -1'),
                   default=-1, help='start place (-1 random); of an environment file its id, '
                                    'or its index in the node order if the ids are not all '
                                    'integers')
    s.add_argument('--storage', choices=STORAGES, default='sqlite3',
                   help='rosbag2 storage (default sqlite3)')
    s.add_argument('--period', type=positive_arg, default=0.25,
                   help='seconds between visits, > 1e-6 (default 0.25)')
    s.add_argument('--no-true-place', action='store_true',
                   help='do not write traversal/true_place')
    r = sub.add_parser('record', help='record live topics into a bag')
    r.add_argument('--out', required=True, type=_bag_dir_arg,
                   help='bag directory to create')
    r.add_argument('--topics', nargs='+', default=[FINGERPRINT_TOPIC, TRUE_PLACE_TOPIC],
                   help=f'topics to record (default {FINGERPRINT_TOPIC} {TRUE_PLACE_TOPIC}; '
                        f'relative ones in the namespace of a trailing --ros-args -r '
                        f'__ns:=...)')
    r.add_argument('--duration', type=positive_arg, default=None, help='seconds to record')
    r.add_argument('--count', type=count_arg, default=None,
                   help='stop after this many messages on the first topic (>= 1)')
    r.add_argument('--drain', type=non_negative_arg, default=0.5,
                   help='seconds to keep the other topics after --count (0.5)')
    r.add_argument('--storage', choices=STORAGES, default='sqlite3',
                   help='rosbag2 storage (default sqlite3)')
    i = sub.add_parser('info', help='topics and message counts of a bag')
    i.add_argument('bag')
    return p


#: What each command imports on its way (the slow imports), by main() up front.
_COMMAND_MODULES = {
    'synth': ('rosbags.rosbag2', 'rosbags.typesys', 'topomap_ros.core.fingerprints',
              'topomap_ros.core.wean_hall', 'topomap_ros.core.environments',
              'topomap_ros.core.recorded', 'topomap_ros.core.mapio'),
    'record': ('rosbags.rosbag2', 'rosbags.typesys', 'rclpy', 'rclpy.executors',
               'rclpy.signals', 'rclpy.qos', 'topomap_ros.nodes._main',
               'topomap_ros.nodes.conversions'),
    'info': ('rosbags.rosbag2',),
}


def _import_for(command: str) -> None:
    """Import what ``command`` needs with the signals deferred (see ``deferred_signals``).

    A Ctrl-C in the middle of an import can come out as an ImportError traceback; held
    back to the end of the imports it is a plain interruption.
    """
    import importlib

    with deferred_signals():
        for module in _COMMAND_MODULES[command]:
            importlib.import_module(module)
        if command != 'info':
            _typestore()                  # loads the Jazzy message definitions


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit code."""
    try:
        # SIGTERM removes a staged bag as Ctrl-C does (while recording, rclpy's handlers
        # and _quiet_signals take both over: the bag is closed and kept)
        with sigterm_interrupts():
            argv = list(sys.argv[1:] if argv is None else argv)
            ros_args: list[str] = []
            if '--ros-args' in argv:
                k = argv.index('--ros-args')
                argv, ros_args = argv[:k], argv[k:]
            args = _parser().parse_args(argv)
            _import_for(args.command)
            return _run(args, ros_args)
    except InputError as err:
        print(f'topomap_ros.bag: error: {err}', file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:       # synth, or record before recording started: no bag
        print('topomap_ros.bag: interrupted', file=sys.stderr)
        return 130


def _run(args: argparse.Namespace, ros_args: list[str]) -> int:
    if args.command == 'synth':
        start = None if args.start < 0 else args.start
        # read once, checked
        env = _synth_environment(args.environment, args.kind, option='--kind')
        walk = synth_bag(args.out, length=args.length, kind=args.kind, seed=args.seed,
                         start=start, storage=args.storage, period=args.period,
                         true_place=not args.no_true_place, environment=env)
        print(f'wrote {plural(len(walk), "fingerprint")} ({env.kind}) to {args.out}')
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
        print(f'{plural(info["messages"], "message")}, {info["duration"]:.3f} s')
    return 0

