"""The ``mapper`` node: online topological map induction from place fingerprints.

Every ``place_fingerprint`` (std_msgs/Float32MultiArray, kind in ``layout.dim[0].label``)
is one place visit. The node runs the online particle filter of the paper's section 5
(:class:`topomap_ros.core.particle_filter.ParticleFilter`, Γ growing with the history) and
publishes after each update:

``topological_map`` (std_msgs/String, reliable + transient local, depth 1)
    Node-link JSON (``"edges"``) with ``"schema": "topomap_ros/map/1"``, ``"n"``,
    ``"assignment"`` (map vertex of every fingerprint since the last reset, in order),
    ``"current_place"``, ``"weight"``, ``"consistency"`` (Hausdorff distance, Eqs. 11-12,
    of *this* map to the n-grams of the history it was built from; ``null`` while not
    computed yet, or if infinite), ``"kind"``, ``"stamp"`` (node clock, s), ``"update"``
    (number of the map: count of distinct maps published), ``"processed"`` (fingerprints
    mapped since the node started, not reset by ``~/reset``) and ``"received"``. At
    start-up (without ``initial_map``) and after ``~/reset`` an empty map (no nodes,
    ``current_place`` -1) is latched, so a subscriber knows the mapper is up.

    The consistency costs more than the filter update and grows with the history, so it
    is kept off the fingerprint -> map path: a map is published at once with
    ``"consistency": null``; when the worker is idle it has the distance of that map
    computed in a thread of its own (on copies, so mapping goes on meanwhile) and
    publishes the same map again (same ``"update"`` and ``"stamp"``) with the value
    filled in. That takes at most ``CONSISTENCY_DUTY`` of the time (a map
    superseded before its turn keeps ``null``); the latest map, which a late subscriber
    gets, is always completed. ``~/save_map`` computes the current map's distance itself
    if the worker has not yet; ``~/reinduce``, ``~/reset``, an ``initial_map`` and a
    filter that weights the consistency (``sigma_c`` > 0, so it tracks it anyway)
    publish theirs complete.
``topological_map/markers`` (visualization_msgs/MarkerArray, reliable + transient local)
    Spheres, edge lines and text labels on a stable layout (see
    :mod:`topomap_ros.nodes.markers`) of the latest map, at most every 0.1 s on the
    computer's clock (building them is kept off the filter's path), unless
    ``publish_markers`` is false (turning it off publishes the DELETEALL alone, with an
    empty ``text``, so that no stale map stays latched). The leading DELETEALL marker's
    ``text`` is the ``"update"`` number of the map drawn.
``current_place`` (std_msgs/Int32)
    The map vertex the robot is at.
``/diagnostics`` (diagnostic_msgs/DiagnosticArray)
    Particles, vertices, ``consistency`` (the latest computed one; nan once a reset
    latched an empty map) with
    ``consistency_update`` (the ``"update"`` of the map it belongs to) and
    ``consistency_ms`` (its computation time; ``problem/consistency_unavailable``
    counts the maps whose distance cannot be computed, too many walks of n vertices,
    and, with ``sigma_c`` > 0, the fingerprints mapped without the consistency term for
    that reason), ``problem/filter_error`` (a fingerprint the filter failed on, a bug:
    logged with its traceback; the filter is left as it was, the fingerprint stays in
    the history, so the next re-induction maps it), ``reinductions`` (re-inductions
    done, by the service or when idle) and ``reinduce_s`` (the last one's time), update
    time, latency, received /
    processed / dropped counts (``dropped``: received fingerprints that will never be
    mapped -- bad messages, and those a ``~/reset`` discarded), queue length,
    ``place_fingerprint`` publishers (all of them; one whose QoS cannot match, e.g. best
    effort, is also counted as ``problem/incompatible_qos``), and one ``problem/<cause>``
    counter per kind of bad message (``wrong_kind``, ``wrong_length``, ``not_finite``,
    ``empty``, ``no_kind``, ``bad_layout``, ``unknown_kind``, ``bad_value``: a radius
    outside (0, 100] m, a histogram with a negative bin or not summing to 1); each cause
    is logged once as a warning. The status message counts the problems by what they are
    (``PROBLEM_KINDS``): bad inputs (the bad messages), QoS mismatches
    (``incompatible_qos``), failed re-inductions, internal errors (the bugs) and
    consistency values not computed.

An ``initial_map`` whose node ids are not all integers has its vertices numbered 0..k-1
in the file's node order; the node logs which id each is when the session starts.

Services (std_srvs/Trigger): ``~/reset`` (forget the history and start again, from
``initial_map`` if set; fingerprints received but not processed yet are discarded),
``~/save_map`` (the current map, as published -- a map newer than the last published one
is published first -- as JSON to ``map_path`` and GraphML next to it, same stem; both
are written to temporary files next to them first and replace the old files only
when both were written, so a failed save replaces neither), ``~/reinduce``
(the paper's replay mode over the whole history since the reset: Γ = all n-grams of the
history, then the history is replayed; the result replaces the current map, and the online
filter continues from it with that history as its prior one, so its Γ stays the n-grams
of the whole history since the reset).

Consistency-weighted filter (``sigma_c`` > 0)
---------------------------------------------
When a child map has too many walks of n vertices for its Hausdorff distance (a large
``n``), that fingerprint is mapped without the consistency term (counted as
``problem/consistency_unavailable``, warned once) instead of being lost; its map is
published with ``"consistency": null``. Without ``sigma_c`` only that report needs the
walks, so the online and the re-induced (``~/reinduce``) maps of any ``n`` are published
with ``"consistency": null`` and the same count; with ``sigma_c``, ``~/reinduce`` fails.

Re-induction when idle
----------------------
The online filter's map gets no final local search; the replayed one does, and is
right more often (``bench/e2e_seeds.py``). So when no fingerprint has come for
``reinduce_idle`` seconds (the robot stopped, the bag ended) and the history has grown
since the last re-induction, the mapper does what ``~/reinduce`` does on a thread of its
own and publishes the result; the worker keeps mapping fingerprints meanwhile, and those
that arrive during it are replayed onto the new map. Histories longer than
``reinduce_max_history`` are left to the service (the replay costs seconds per thousand
fingerprints). ``reinduce_idle: 0`` turns it off. A robot that never stops gets the same
from ``reinduce_every``: a re-induction whenever the history has grown by that many
fingerprints since the last one (default 50; 0 = only when idle; it starts when the
worker has caught up with the queue, and the fingerprints that arrive during it are
replayed onto its map as above). Without it the published map of such a robot would be
the online filter's, which is seldom right (``bench/bench_reinduce_every.py``: fused Wean
Hall walks, 23 % of the checkpoints in the second half of 300 steps against 91 % with
50). One re-induction runs at a time, in
a process of its own (started on first use, ended with the node), so that the replay
does not hold this interpreter while the worker maps
(``bench/bench_reinduce_isolation.py``). None starts while the history is shorter than
the ``n`` parameter (a new ``n`` applies to the re-induction at once). A failed one is
warned once per cause and counted on ``/diagnostics``: ``problem/reinduce_too_many_walks``
(``sigma_c`` > 0 and an ``n`` whose maps have too many walks for the replay's consistency
term; not tried again until a filter parameter changes or ``~/reset``),
``problem/reinduce_process_died`` (killed, out of memory: tried again once the history has
grown by twice ``reinduce_every``, or by 2 with ``reinduce_idle`` alone; the wait doubles
after each such death in a row, until one succeeds or ``~/reset``),
``problem/reinduce_failed`` and ``problem/reinduce_error`` (a bug, with its traceback); the
online map goes on.

Threading
---------
The subscription callback checks the message and appends it to a queue; a worker
thread runs the filter, in order, over every queued fingerprint and publishes. A lone
fingerprint (nothing queued, the worker idle, none received in the last
``INTAKE_WINDOW`` s) is mapped and published by the callback itself, which saves the
hand-over to the worker (about 1 ms of the fingerprint -> map latency). While
fingerprints keep coming and some are queued, the worker pauses briefly after each one
so that the callback takes the burst off DDS into the queue. While the
worker is behind (a burst, a replayed bag) the map is published after each batch (at most
every ``publish_period`` seconds) instead of after every fingerprint; the filter itself
still sees every fingerprint. Services and parameter changes are handled by the executor
while the worker runs; ``~/reinduce`` waits for the re-induction on a thread of its
own, awaited by its callback in a callback group of its own, so fingerprints, the other
services and the timers go on during a re-induction of many seconds; the consistency
is computed by the worker between fingerprints (never while a backlog is queued). A
plain single-threaded executor (``rclpy.spin``) is used: rclpy's
``MultiThreadedExecutor`` takes messages about ten times slower, measured ~200 msg/s
against ~2500 msg/s, and with a thread of our own it has nothing left to do. The
subscription keeps *all* samples (reliable, keep-all history, ``queue_depth`` = 0) so a
burst of 10 000 fingerprints is not lost while the executor catches up; reliable keep-all
makes DDS apply flow control to the publisher instead of dropping.

Parameters
----------
Filter parameters (``n``, ``particles``, ``sigma_c``, ``gram_weight``, ``seed``) take
effect when the filter is next built: at start-up, at ``~/reset``, or with a re-induction
(``~/reinduce`` or an automatic one);
``kind`` and ``initial_map`` start a session, so they take effect at ``~/reset`` only (a
re-induction replays the session's history, of the session's kind); a new value gets
the checks of start-up at once (the map is read and its labels must be fingerprints of
the kind), so a value that ``~/reset`` could not use is rejected. ``psi`` and
``sigma_l`` also apply at once to the running filter.
``map_path``, ``save_on_shutdown``, ``publish_markers``, ``publish_period``,
``reinduce_idle``, ``reinduce_every``, ``reinduce_max_history`` and ``frame_id`` apply at
once (a new
``frame_id``, or ``publish_markers`` turned on, redraws the latest map's markers).
``whiten_labels`` (the filter's hard-EM label metric, by default the kind's) applies at the next
``~/reinduce``, whose refinement alone uses it.
``queue_depth`` and ``diagnostics_period`` are read at start-up: a change is rejected,
setting the current value is accepted (``ros2 param load`` of the start-up file).
Invalid values are rejected with a reason (e.g. an even ``n``; a ``map_path`` with a file
where one of its folders would be, which no save could make). With ``use_sim_time``
and no /clock message in the first 5 s the node warns once: its ``/diagnostics`` timer
runs on ROS time and waits for one (maps, markers and the automatic re-inductions do not).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import errno
import functools
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from multiprocessing import resource_tracker
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from std_msgs.msg import Float32MultiArray, Int32, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from topomap_ros.core.errors import InputError, TooManyWalks
# KIND_ALIASES: the short names accepted for the ``kind`` parameter (re-exported)
from topomap_ros.core.fingerprints import KIND_ALIASES, FingerprintSpace
from topomap_ros.core.layout import Layout
from topomap_ros.core.mapio import (map_to_json, read_map_json, replace_target, replacing_all,
                                    write_graphml, write_map_json)
from topomap_ros.core.bounds import (MAX_PARTICLES, MAX_SIGMA, MAX_WEIGHT, MAX_WHITEN_ROUNDS,
                                     MIN_SIGMA)
from topomap_ros.core.particle_filter import ParticleFilter, PFResult, default_params, induce_pf
from topomap_ros.nodes import conversions as conv
from topomap_ros.nodes._diagnostics import INTERNAL_ERROR, QOS_MISMATCH, DiagnosticsReporter
from topomap_ros.nodes._main import (BAD_PARAMETER, frame_id_problem, shutdown_rclpy,
                                     start_node, startup_change, usage_text,
                                     warn_undeclared_overrides, warn_without_sim_time)
from topomap_ros.nodes._main import descriptor as _desc
from topomap_ros.nodes.markers import MarkerCache, map_markers

__all__ = ['Mapper', 'main', 'SCHEMA', 'KIND_ALIASES', 'canonical_kind']

#: Value of the ``"schema"`` key of every published map.
SCHEMA = 'topomap_ros/map/1'

#: A fingerprint that arrives INTAKE_WINDOW s or more after the previous one, with none
#: queued, is a lone one, mapped in the callback at once.
INTAKE_WINDOW = 0.005
#: While fingerprints keep arriving (the last one less than INTAKE_ACTIVE s ago) and a
#: backlog exists, the worker sleeps INTAKE_YIELD s between fingerprints so the executor
#: thread gets the interpreter to take the burst off DDS (the filter catches up
#: afterwards). Without the sleep the intake gets one message per thread switch (5 ms),
#: and on a busy machine a burst's messages arrive more than INTAKE_WINDOW apart.
INTAKE_ACTIVE = 0.05
INTAKE_YIELD = 0.001
#: Seconds between marker arrays (the latest map's) at most.
MARKER_PERIOD = 0.1
#: Largest share of the worker's time spent computing consistencies while idle: after a
#: computation of d seconds the next starts d * (1 / CONSISTENCY_DUTY - 1) s later at the
#: earliest, so at most about this share of fingerprints wait for one (by <= d).
CONSISTENCY_DUTY = 0.2
#: Default ``reinduce_every``: a robot that never stops gets the replayed map every 50
#: fingerprints. On fused Wean Hall walks of 300 steps the published map is right at 91 %
#: of the checkpoints of the second half instead of 23 % (bench/bench_reinduce_every.py).
REINDUCE_EVERY = 50

#: What the /diagnostics status message calls the problems that are not bad inputs
#: (messages dropped; a publisher whose QoS cannot match): the key stays problem/<cause>.
PROBLEM_KINDS = {
    **dict.fromkeys(('reinduce_too_many_walks', 'reinduce_process_died', 'reinduce_failed'),
                    'failed re-induction(s)'),
    **dict.fromkeys(('filter_error', 'consistency_error', 'reinduce_error'), INTERNAL_ERROR),
    'consistency_unavailable': 'consistency value(s) not computed',
    'incompatible_qos': QOS_MISMATCH,           # a publisher, not a message
}

#: ``queue_depth`` > 0 below this would break the place_fingerprint contract (depth >= 100).
MIN_QUEUE_DEPTH = 100
_FILTER_PARAMS = ('n', 'particles', 'sigma_c', 'gram_weight', 'seed', 'kind', 'initial_map')
#: ... of which these start a session: ~/reinduce keeps the session's.
_SESSION_PARAMS = ('kind', 'initial_map')
#: What ``kind`` takes, as ``--help`` and ``ros2 param describe`` list it (N: any bins).
KIND_CHOICES = ("''", 'sonar_radius', 'rgb_hist_5x5x5', 'sonar_radius+rgb_hist_5x5x5',
                'sonar', 'colour', 'both', 'rgb_chroma_5x5x5',
                'sonar_radius+rgb_chroma_5x5x5', 'rgb_hist_NxNxN', 'rgb_chroma_NxNxN')
_LIVE_PARAMS = ('psi', 'sigma_l')
#: Read by ~/reinduce alone (the online filter has no refinement).
_REINDUCE_PARAMS = ('whiten_labels',)
#: Read when the node starts only (the subscription depth, the diagnostics timer).
_STARTUP_PARAMS = ('queue_depth', 'diagnostics_period')


@functools.lru_cache(maxsize=64)   # every message names its kind; few are ever seen
def canonical_kind(kind: str) -> str:
    """The full kind name of ``kind`` (aliases ``sonar``, ``colour``, ``both`` resolved).

    Raises
    ------
    InputError
        If the kind is unknown.
    """
    # one spelling per kind (' sonar_radius', rgb_hist_05x05x05), so that kinds compare
    return FingerprintSpace.from_kind_label(KIND_ALIASES.get(kind, kind)).kind


def _user_path(value: str) -> Path:
    """A path parameter's file: a leading ``~`` is the home folder, as in a shell (no
    shell expands it in a params file, and a folder named ``~`` would be made).

    Raises
    ------
    InputError
        For ``~name/...`` when there is no user ``name``.
    """
    try:
        return Path(value).expanduser()
    except RuntimeError:            # pathlib: "Could not determine home directory."
        user = value.split('/', 1)[0]
        raise InputError(f'{value!r}: no home folder for {user} (no such user)') from None


def _not_a_folder(folder: Path) -> Path | None:
    """The first of ``folder`` and its parents that exists and is not a folder (a file, a
    link to nothing), or None: the folder is there, or ``mkdir(parents=True)`` can try
    to make it (it may still fail: no permission)."""
    for at in (folder, *folder.parents):
        try:
            if at.is_dir():
                return None
            if os.path.lexists(at):
                return at
        except OSError:               # unreadable: the save says why
            return None
    return None


def _why(err: OSError) -> str:
    """`` (permission denied)``: an OSError's reason, as a short parenthesis; none for a
    missing file, which the text around it says."""
    if err.errno == errno.ENOENT or not err.strerror:
        return ''
    return f' ({err.strerror[0].lower()}{err.strerror[1:]})'


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


class _NoMap(InputError):
    """Nothing to save: no map yet (no fingerprint, no initial map)."""


class _Superseded(InputError):
    """A re-induction given up because a ``~/reset`` or the shutdown came meanwhile."""


class _ProcessGone(InputError):
    """The re-induction process ended before it had finished (killed, out of memory)."""


class _Item:
    __slots__ = ('t_recv', 'x', 'generation')

    def __init__(self, t_recv: float, x: np.ndarray, generation: int) -> None:
        self.t_recv = t_recv
        self.x = x
        self.generation = generation


class Mapper(Node):
    """Online topological mapping node (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (e.g. ``context``, ``parameter_overrides``,
        ``namespace``).

    Raises
    ------
    InputError
        On an invalid parameter at start-up (e.g. an even ``n``) or an unreadable
        ``initial_map``.
    """

    def __init__(self, node_name: str = 'mapper', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._stop = threading.Event()
        self._worker: threading.Thread | None = None
        try:
            self._setup()
        except BAD_PARAMETER:
            super().destroy_node()
            raise

    def _setup(self) -> None:
        self._declare_parameters()
        warn_undeclared_overrides(self)      # a typo also when a value is bad
        for name in ('n', 'particles', 'psi', 'sigma_l', 'sigma_c', 'gram_weight', 'seed',
                     'kind', 'initial_map', 'map_path', 'frame_id', 'publish_period',
                     'queue_depth'):
            # the session below reads initial_map
            reason = self._check(name, self.get_parameter(name).value)
            if reason:                       # it names the parameter
                raise InputError(reason)

        # State shared with the worker thread; guarded by self._lock.
        self._lock = threading.RLock()
        self._cv = threading.Condition()           # guards self._queue
        # Held while the filter is updated or its consistency computed (worker, or the
        # subscription callback for a lone fingerprint): one of them at a time.
        self._busy = threading.Lock()
        self._queue: collections.deque[_Item] = collections.deque()
        self._generation = 0
        self._kind: str | None = None
        self._space: FingerprintSpace | None = None
        self._pf: ParticleFilter | None = None
        self._initial_graph: nx.Graph | None = None
        # The history since the reset is the filter's own array (ParticleFilter.
        # observations: its prior history and what it mapped), not a copy of it, plus
        # the fingerprints the filter failed on (a bug), with their places in it.
        self._unmapped: list[tuple[int, np.ndarray]] = []
        self._base_assignment: list[int] = []
        self._result: PFResult | None = None
        self._result_processed = 0
        # The current map's consistency, while not computed yet: (filter, particle, result).
        self._cons_job: tuple[ParticleFilter, Any, PFResult] | None = None
        self._cons_last: tuple[int, float] = (0, float('nan'))   # (update, distance)
        self._cons_next = 0.0                      # perf_counter before which none starts
        # The current result's published JSON and its update number (None: not published).
        self._published: dict[str, Any] | None = None
        self._result_update: int | None = None
        self._updates = 0
        self._processed = 0
        self._received = 0
        self._dropped = 0       # received fingerprints that will never be mapped
        self._dropped_lock = threading.Lock()   # counted by the callback and the worker
        self._last_recv = 0.0
        self._last_update_ms = float('nan')
        self._cons_ms = float('nan')
        self._update_ms: collections.deque[float] = collections.deque(maxlen=1000)
        self._latency_ms: collections.deque[float] = collections.deque(maxlen=1000)
        self._layout = Layout(spacing=1.0, seed=0)
        self._marker_cache = MarkerCache()
        self._marker_pending: tuple[nx.Graph, int, int] | None = None  # (map, place, update)
        self._marker_latest: tuple[nx.Graph, int, int] | None = None   # ... of the latest map
        self._marker_clear = False     # publish_markers turned off: clear what is latched
        self._reinduce_lock = threading.Lock()     # one re-induction at a time
        self._pool: Any = None                     # its process, started on first use
        self._pool_lock = threading.Lock()
        self._reinduced_len = 0                    # history length of the last one
        self._reinduce_tried = 0                   # ... of the last idle attempt
        # automatic ones whose process died in a row (out of memory, say): each doubles
        # the growth of the history the next one waits for
        self._reinduce_deaths = 0
        # filter parameters of an automatic re-induction refused for too many walks: not
        # tried again with them (a longer history's map has as many walks or more)
        self._reinduce_refused: tuple | None = None
        self._reinductions, self._reinduce_s = 0, math.nan
        self._auto: threading.Thread | None = None
        self._live = {'psi': self.get_parameter('psi').value,
                      'sigma_l': self.get_parameter('sigma_l').value}

        try:
            self._start_session()
        except InputError as err:
            raise InputError(f'initial_map: {err}') from None   # as ~/reset says it

        depth = int(self.get_parameter('queue_depth').value)
        if depth > 0:
            fp_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
        else:
            fp_qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
        self._map_pub = self.create_publisher(String, 'topological_map', conv.map_qos())
        self._marker_pub = self.create_publisher(MarkerArray, 'topological_map/markers',
                                                 conv.map_qos())
        self._place_pub = self.create_publisher(Int32, 'current_place', conv.event_qos())
        self._diag = DiagnosticsReporter(self, task='topological mapping', period=0,
                                         kinds=PROBLEM_KINDS)
        self._diag.count('received', 0)    # 0, not missing, before the first fingerprint
        period = float(self.get_parameter('diagnostics_period').value)
        self.create_timer(period, self._publish_diagnostics)
        # markers follow the maps, which follow the fingerprints, not ROS time: on the
        # computer's clock they come also with use_sim_time and no /clock yet
        self.create_timer(MARKER_PERIOD, self._publish_markers,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        def incompatible(_status: Any) -> None:
            # e.g. a best-effort publisher: its fingerprints never arrive here
            self._diag.problem('incompatible_qos', 'a place_fingerprint publisher offers a '
                               'QoS this reliable subscription cannot match (best effort?)')
        self._fp_sub = self.create_subscription(
            Float32MultiArray, 'place_fingerprint', self._on_fingerprint, fp_qos,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=incompatible))
        self.create_service(Trigger, '~/reset', self._srv_reset)
        self.create_service(Trigger, '~/save_map', self._srv_save)
        # its own group: while a re-induction runs (seconds), the node's other callbacks
        # (fingerprints, services, timers) go on (see _srv_reinduce)
        self.create_service(Trigger, '~/reinduce', self._srv_reinduce,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        warn_without_sim_time(self, '/diagnostics waits')

        with self._lock:
            if self._pf is not None and self._initial_graph is not None:
                self._refresh_result()
                self._publish()
            else:       # latched at once: a subscriber knows the mapper is up, map empty
                self._publish_empty()
        self._worker = threading.Thread(target=self._work, name='mapper-worker', daemon=True)
        self._worker.start()
        self.get_logger().info(
            f'mapper ready: n={self.get_parameter("n").value} '
            f'particles={self.get_parameter("particles").value} '
            f'kind={self._kind or "(from the first fingerprint)"}')

    # ------------------------------------------------------------------ parameters

    def _declare_parameters(self) -> None:
        """Declare the parameters (also read by --help, on a stand-in for the node)."""
        p = self.declare_parameter
        p('n', 5, _desc('gram length, odd >= 1 (next reset/reinduce)',
                        lo=1, hi=99, integer=True))
        p('particles', 10, _desc('particles N (next reset/reinduce)',
                                 lo=1, hi=MAX_PARTICLES, integer=True))
        p('psi', 0.0, _desc('prior of a new vertex, Eq. 9, in (0, 1]; 0 = the kind\'s '
                            'default (live)', lo=0.0, hi=1.0))
        p('sigma_l', 0.0, _desc('label std. dev. of Eq. 10 in units of the kind\'s typical '
                                'within-place spread, > 0; 0 = the kind\'s default (live)',
                                lo=0.0, hi=MAX_SIGMA))
        p('sigma_c', 0.0, _desc('consistency std. dev. of Eq. 10, > 0; 0 = consistency not '
                                'weighted (the filter\'s default; next reset/reinduce)',
                                lo=0.0, hi=MAX_SIGMA))
        p('gram_weight', -1.0, _desc('weight of the unseen-gram term of ~/reinduce\'s '
                                     'refinement in nats, >= 0; -1 = the kind\'s default '
                                     '(next reset/reinduce)', lo=-1.0, hi=MAX_WEIGHT))
        p('whiten_labels', -1, _desc('rounds of the hard-EM label metric after '
                                     '~/reinduce\'s refinement (results/README.md); 0 = '
                                     'off, -1 = the kind\'s default: 1 for colour and '
                                     'fused kinds, else 0 (next reinduce)',
                                     lo=-1, hi=MAX_WHITEN_ROUNDS, integer=True))
        p('seed', 0, _desc('random seed of the filter, -1 = fresh entropy (next reset)',
                           lo=-1, hi=2**31 - 1, integer=True))
        p('kind', '', _desc("fingerprint kind: '' = from the first message, sonar_radius, "
                            'rgb_hist_5x5x5, sonar_radius+rgb_hist_5x5x5 (or sonar, '
                            'colour, both), rgb_chroma_5x5x5, '
                            'sonar_radius+rgb_chroma_5x5x5; any bins N: rgb_hist_NxNxN, '
                            'rgb_chroma_NxNxN (next reset)', choices=KIND_CHOICES))
        p('map_path', 'topological_map.json',
          _desc('~/save_map target (JSON; GraphML with the same stem)'))
        p('initial_map', '', _desc('map JSON to start from, \'\' = empty map (next reset)'))
        p('save_on_shutdown', False, _desc('save the map to map_path on SIGINT/SIGTERM'))
        p('publish_markers', True, _desc('publish topological_map/markers'))
        p('frame_id', 'map', _desc('frame of the markers'))
        p('publish_period', 0.25, _desc('s, longest time between map publications while '
                                        'catching up with a backlog', lo=0.0, hi=60.0))
        p('reinduce_idle', 2.0, _desc('s without a fingerprint after which the history is '
                                      're-induced as by ~/reinduce, 0 = never',
                                      lo=0.0, hi=86400.0))
        p('reinduce_every', REINDUCE_EVERY,
          _desc('re-induce whenever the history has grown by this many fingerprints, '
                '0 = only when idle', lo=0, hi=100000000, integer=True))
        p('reinduce_max_history', 2000, _desc('longest history re-induced when idle or '
                                              'every reinduce_every fingerprints (longer: '
                                              '~/reinduce only)',
                                              lo=0, hi=100000000, integer=True))
        p('queue_depth', 0, _desc(f'place_fingerprint subscription depth, 0 = keep all, '
                                  f'else >= {MIN_QUEUE_DEPTH} (start-up only)',
                                  lo=0, hi=1000000, integer=True))
        p('diagnostics_period', 1.0, _desc('s between /diagnostics reports (start-up only)',
                                           lo=0.01, hi=3600.0))

    def _check(self, name: str, value: Any) -> str | None:
        """Reason why ``value`` is not acceptable for parameter ``name``, or None.

        For ``initial_map`` only that it is a file: what the file holds is checked with
        the kind by :meth:`_check_session`.
        """
        if name == 'n' and (value < 1 or value % 2 == 0):
            return f'n must be odd and >= 1, got {value}'
        if name == 'psi' and not (0.0 <= value <= 1.0):
            return f'psi must be in (0, 1] (or 0 for the default), got {value}'
        if name in ('sigma_l', 'sigma_c') and not (value == 0.0 or
                                                    MIN_SIGMA <= value < math.inf):
            return f'{name} must be >= {MIN_SIGMA:g} (or 0 for the default), got {value}'
        if name == 'gram_weight' and not ((value >= 0.0 or value == -1.0)
                                          and math.isfinite(value)):
            return f'gram_weight must be >= 0 (or -1 for the default), got {value}'
        if name == 'kind' and value:
            try:
                canonical_kind(value)
            except InputError as err:
                return f'kind: {err}'
        path, is_file, is_dir = Path(), False, False
        if name in ('initial_map', 'map_path') and value:
            # a reason, not an exception: one raised here would end the node (a set
            # parameter request) or print a traceback (start-up)
            try:
                path = _user_path(value)
                is_file, is_dir = path.is_file(), path.is_dir()
            except InputError as err:
                return f'{name}: {err}'
            except OSError as err:            # e.g. a name too long for the file system
                return f'{name} {value!r} cannot be a file{_why(err)}'
        if name == 'initial_map' and value and not is_file:
            return f'initial_map {value!r} is not a file'
        if name == 'map_path' and (not value.strip() or path.suffix.lower() == '.graphml'):
            return (f'map_path must name the JSON file (GraphML goes next to it), '
                    f'got {value!r}')
        if name == 'map_path' and (is_dir or value.endswith('/')):
            # refused now rather than at the first ~/save_map (or the shutdown save); a
            # folder not made yet ('maps/') would be written as a file without a suffix
            return f'map_path {value!r} is a folder; name the JSON file in it'
        if name == 'map_path':
            # a file in the way of its folder: the save (shutdown's too) could never make it
            blocked = _not_a_folder(path.parent)
            if blocked is not None:
                return f'map_path {value!r}: {blocked} is not a folder'
        if name == 'frame_id':
            # tf2 refuses such frames, so RViz could not place the markers
            return frame_id_problem(name, value)
        if name == 'publish_period' and value < 0:
            return f'publish_period must be >= 0, got {value}'
        if name == 'queue_depth' and 0 < value < MIN_QUEUE_DEPTH:
            return f'queue_depth must be 0 (keep all) or >= {MIN_QUEUE_DEPTH}, got {value}'
        return None

    def _check_session(self, params: list[Parameter]) -> str | None:
        """Reason why the session that ``params`` ask for would fail to start, or None.

        A new ``kind`` or ``initial_map`` gets the checks of start-up (the map is read,
        its labels must be fingerprints of the kind), so that ``~/reset`` cannot fail
        on them later.
        """
        new = {prm.name: prm.value for prm in params if prm.name in _SESSION_PARAMS}
        if not new:
            return None
        kind = new.get('kind', self.get_parameter('kind').value)
        path = new.get('initial_map', self.get_parameter('initial_map').value)
        if not path:
            return None                 # a kind alone is checked by _check
        try:
            self._prepare_session(kind, path, quiet=True)
        except (InputError, OSError) as err:
            if 'initial_map' in new:
                return f'initial_map: {err}'
            return f'kind {kind!r} does not fit initial_map {path!r}: {err}'
        return None

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # not read_only: that also refuses the current value, so ``ros2 param load`` of
        # the file the node started with failed (the other nodes accept it too)
        reason = startup_change({name: self.get_parameter(name).value
                                 for name in _STARTUP_PARAMS}, params,
                                lambda name: name not in _STARTUP_PARAMS)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        for prm in params:
            reason = self._check(prm.name, prm.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        reason = self._check_session(params)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        later = []
        for prm in params:
            if prm.name in _LIVE_PARAMS:
                self._live[prm.name] = prm.value
                with self._lock:
                    if self._pf is not None:
                        self._apply_live(self._pf)
            if prm.name in _FILTER_PARAMS:
                later.append(prm.name)
            if prm.name in _REINDUCE_PARAMS:
                self.get_logger().info(f'{prm.name} takes effect at the next re-induction')
        session = [name for name in later if name in _SESSION_PARAMS]
        rebuilt = [name for name in later if name not in _SESSION_PARAMS]
        if rebuilt:
            self.get_logger().info(f'{", ".join(rebuilt)} take(s) effect at the next '
                                   f'~/reset or re-induction')
        if session:
            self.get_logger().info(f'{", ".join(session)} take(s) effect at the next '
                                   f'~/reset')
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        """Once set: a new ``frame_id`` or ``publish_markers`` redraws the latest map;
        ``publish_markers`` off clears the markers (a late RViz would get a stale map)."""
        names = {prm.name for prm in params}
        if not names & {'frame_id', 'publish_markers'}:
            return
        on = self.get_parameter('publish_markers').value
        with self._lock:
            if on and self._marker_latest is not None:
                self._marker_pending = self._marker_latest
            self._marker_clear = not on and 'publish_markers' in names

    def _apply_live(self, pf: ParticleFilter) -> None:
        """Give the running filter the current psi and sigma_l (<= 0: the kind's default)."""
        for name in ('psi', 'sigma_l'):
            value = float(self._live[name])
            if value <= 0 and pf.space is not None:
                value = float(default_params(pf.space)[name])
            if value > 0:
                setattr(pf, name, value)

    def _filter_kwargs(self) -> dict[str, Any]:
        g = lambda name: self.get_parameter(name).value  # noqa: E731
        seed = int(g('seed'))
        sl, sc = float(g('sigma_l')), float(g('sigma_c'))
        gw = float(g('gram_weight'))
        psi = float(g('psi'))
        return dict(n=int(g('n')), particles=int(g('particles')),
                    psi=psi if psi > 0 else None,
                    sigma_l=sl if sl > 0 else None, sigma_c=sc if sc > 0 else None,
                    gram_weight=gw if gw >= 0 else None,
                    seed=None if seed < 0 else seed,
                    # consistency of the published (best) map only, computed by the
                    # worker when idle: tracking it for every particle would triple the
                    # update time
                    track_consistency=False)

    # ------------------------------------------------------------------ filter state

    def _start_session(self) -> None:
        """(Re)build the filter state from the parameters (start-up and ~/reset)."""
        self._install_session(*self._prepare_session())

    def _prepare_session(self, kind: str | None = None, path: str | None = None, *,
                         quiet: bool = False
                         ) -> tuple[str | None, nx.Graph | None, FingerprintSpace | None,
                                    ParticleFilter | None]:
        """The kind, initial map, space and filter the parameters ask for (``kind`` and
        ``path``: these values instead of the parameters'; ``quiet``: no warning).

        Changes nothing, so a reset that fails here (a map of another kind, say) leaves
        the running session as it was.
        """
        kind = self.get_parameter('kind').value if kind is None else kind
        path = self.get_parameter('initial_map').value if path is None else path
        graph = None
        if path:
            graph, meta = read_map_json(_user_path(path))
            for v in graph.nodes:
                # the filter keeps int ids; current_place (Int32, -1: not known) would
                # publish 2**31 as -2**31
                if isinstance(v, int) and not isinstance(v, bool) and \
                        not 0 <= v < 2**31:
                    raise InputError(f'{path}: node id {v} does not fit current_place '
                                     f'(std_msgs/Int32); ids must be 0 .. 2**31 - 1')
            if not quiet:
                self._log_numbering(path, list(graph.nodes))
            if not kind:
                kind = meta.get('kind') or ''
                if not isinstance(kind, str):
                    # a list or object would reach canonical_kind's cache as a
                    # TypeError and end the node (set_parameters, ~/reset)
                    raise InputError(f'{path}: "kind" must be a fingerprint kind name, '
                                     f'got {json.dumps(kind)}')
            if not kind and graph.number_of_nodes():
                dim = np.asarray(next(iter(graph.nodes(data='label')))[1]).size
                kind = {1: 'sonar_radius', 125: 'rgb_hist_5x5x5',
                        126: 'sonar_radius+rgb_hist_5x5x5'}.get(dim, '')
            if not kind:
                raise InputError(f'{path}: cannot tell the fingerprint kind of the map; '
                                 f'set the kind parameter')
            if not quiet and 'n' in meta and meta['n'] != self.get_parameter('n').value:
                self.get_logger().warning(
                    f'{path} was induced with n={meta["n"]}, the mapper runs '
                    f'n={self.get_parameter("n").value}')
        if not kind:
            return None, graph, None, None
        kind = canonical_kind(kind)
        space = FingerprintSpace.from_kind_label(kind)
        try:
            pf = self._new_filter(space, graph)
        except InputError as err:      # the map's labels do not fit: say which file
            if not path or str(path) in str(err):
                raise
            raise InputError(f'{path}: {err}') from None
        return kind, graph, space, pf

    def _log_numbering(self, path: str, ids: list[Any]) -> None:
        """Say how the filter numbers an initial map whose ids are not distinct ints: in
        the file's node order (the names are in no published or saved map)."""
        ints = {v for v in ids if isinstance(v, int) and not isinstance(v, bool)}
        if len(ints) == len(ids):
            return
        shown = ', '.join(f'{i} {"is " if i == 0 else ""}{v!r}'
                          for i, v in enumerate(ids[:20]))
        more = f', ... ({len(ids)} in all)' if len(ids) > 20 else ''
        self.get_logger().info(
            f'{path}: node ids are not integers: vertex {shown}{more} (the file\'s node '
            f'order; current_place and the maps published and saved use these numbers)')

    def _install_session(self, kind: str | None, graph: nx.Graph | None,
                         space: FingerprintSpace | None, pf: ParticleFilter | None) -> None:
        """Make a prepared session the current one (the old history is dropped)."""
        with self._lock:
            self._generation += 1
            self._unmapped = []
            self._base_assignment = []
            self._result = None
            self._cons_job, self._published, self._result_update = None, None, None
            self._marker_pending = self._marker_latest = None
            self._reinduced_len = self._reinduce_tried = self._reinduce_deaths = 0
            self._reinduce_refused = None
            self._layout.reset()
            self._marker_cache.clear()
            self._initial_graph = graph
            self._kind, self._space, self._pf = kind, space, pf

    def _new_filter(self, space: FingerprintSpace, initial: nx.Graph | None,
                    prior: tuple[np.ndarray, list[int]] | None = None) -> ParticleFilter:
        """A filter from the parameters; ``prior``: the (history, assignment) that
        ``initial`` was induced from, whose n-grams start Gamma."""
        hist, assignment = prior if prior is not None else (None, None)
        pf = ParticleFilter(space, initial_map=initial, prior_history=hist,
                            prior_assignment=assignment, **self._filter_kwargs())
        self._apply_live(pf)
        return pf

    def _refresh_result(self, *, consistency: bool = True) -> None:
        """The filter's best map becomes the current result (lock held).

        With ``consistency=False`` the Hausdorff distance of an untracked filter (the
        mapper's; it grows with the history) is left for :meth:`_compute_consistency`.
        """
        if self._pf is None:
            return
        pf = self._pf
        self._new_result()
        no_gram = pf.gamma_size == 0
        if pf.uses_consistency or pf.track_consistency or no_gram:
            # tracked (free) or no gram yet (0): best() costs no Hausdorff computation
            try:
                self._result = pf.best()
            except InputError:            # no observation and no initial map yet
                self._result = None
            if self._result is not None and no_gram:
                # no gram to measure it by: unknown (null), not a perfect 0
                self._result = dataclasses.replace(self._result, consistency=math.nan)
            return
        p = pf._best_particle()
        if consistency:
            self._result = pf._result(p, self._hausdorff(pf, p))
            return
        self._result = pf._result(p, math.nan)
        self._cons_job = (pf, p, self._result)

    def _new_result(self) -> None:
        """A result for everything processed so far follows (lock held): nothing is
        published or being computed for it yet."""
        self._cons_job, self._published, self._result_update = None, None, None
        self._result_processed = self._processed

    def _consistency_unavailable(self, err: TooManyWalks | str) -> None:
        self._diag.problem('consistency_unavailable', f'consistency not computed: {err}')

    def _hausdorff(self, pf: ParticleFilter, p: Any) -> float:
        """The Hausdorff distance of particle ``p``'s map, NaN if it has too many walks."""
        return self._distance(pf.hausdorff_task(p))

    def _distance(self, task: Callable[[], float]) -> float:
        """``task()`` (a :meth:`ParticleFilter.hausdorff_task`), NaN if too many walks."""
        try:
            return task()
        except TooManyWalks as err:
            self._consistency_unavailable(err)
            return math.nan

    def _compute_consistency(self) -> None:
        """Compute the current map's consistency now if still unknown (lock held)."""
        job = self._cons_job
        if job is not None:
            self._set_consistency(job, self._hausdorff(job[0], job[1]))

    def _set_consistency(self, job: tuple[ParticleFilter, Any, PFResult], dh: float
                         ) -> None:
        """``dh`` becomes the consistency of ``job``'s map if that is still the current
        one; a published map is published again with it (lock held)."""
        if job is not self._cons_job or self._result is not job[2]:
            return
        self._result = dataclasses.replace(job[2], consistency=float(dh))
        self._cons_job = None
        if self._published is None:
            return
        self._cons_last = (self._result_update, float(dh))
        # the same map again (same "update" and "stamp"), now with its consistency
        data = self._published
        data['consistency'] = _finite_or_none(dh)
        self._send_json(data)

    def _assignment(self) -> list[int]:
        res = self._result
        # plain ints already (the filter's ids; _base_assignment is made so): a pass
        # over the history converting them cost as much as the filter update at 10,000
        return self._base_assignment + (res.assignment if res is not None else [])

    def map_json(self) -> dict[str, Any] | None:
        """The current map as the JSON dict published on ``topological_map`` (or None)."""
        with self._lock:
            res = self._result
            if res is None:
                return None
            extra = self._map_extra(
                int(res.current_place), _finite_or_none(res.weight),
                None if self._cons_job is not None else _finite_or_none(res.consistency),
                self._result_processed)
            data = map_to_json(res.graph, n=res.n, assignment=[], extra=extra)
            data['assignment'] = self._assignment()   # same key order as map_to_json's
            return data

    def _map_extra(self, current_place: int, weight: float | None,
                   consistency: float | None, processed: int) -> dict[str, Any]:
        """The published map's keys besides the graph and the assignment."""
        try:
            stamp = self.get_clock().now().nanoseconds * 1e-9
        except (RuntimeError, ValueError):        # clock gone during shutdown
            stamp = time.time()
        return {'schema': SCHEMA, 'current_place': current_place, 'weight': weight,
                'consistency': consistency, 'kind': self._kind, 'stamp': stamp,
                'update': self._updates, 'processed': processed,
                'received': self._received}

    # ------------------------------------------------------------------ input

    def _classify(self, msg: Float32MultiArray) -> tuple[str, str] | tuple[None, np.ndarray]:
        dims = list(msg.layout.dim)
        if not dims or not dims[0].label:
            return 'no_kind', 'place_fingerprint without a kind label (layout.dim[0].label)'
        label = dims[0].label
        if len(msg.data) == 0:
            return 'empty', f'empty place_fingerprint of kind {label!r}'
        try:
            kind = canonical_kind(label)
        except InputError as err:
            return 'unknown_kind', f'place_fingerprint of an unknown kind: {err}'
        if self._kind is not None and kind != self._kind:
            return 'wrong_kind', (f'place_fingerprint of kind {kind!r}, the mapper maps '
                                  f'{self._kind!r}')
        try:
            _, x = conv.fingerprint_from_msg(msg)
        except InputError as err:
            text = str(err)
            cause = 'not_finite' if 'NaN' in text or 'inf' in text else 'bad_layout'
            return cause, text
        space = self._space if self._space is not None else \
            FingerprintSpace.from_kind_label(kind)
        if x.size != space.dim:
            return 'wrong_length', (f'place_fingerprint of kind {kind!r} has {x.size} values, '
                                    f'expected {space.dim}')
        try:
            space.validate(x)          # values the kind cannot have: a negative radius, ...
        except InputError as err:
            return 'bad_value', f'place_fingerprint with a value its kind cannot have: {err}'
        if self._kind is None:
            self._fix_kind(kind, space)
        return None, x

    def _fix_kind(self, kind: str, space: FingerprintSpace) -> None:
        with self._lock:
            self._pf = self._new_filter(space, self._initial_graph)
            self._kind, self._space = kind, space
        self.get_logger().info(f'fingerprint kind {kind!r} (from the first message)')

    def _on_fingerprint(self, msg: Float32MultiArray) -> None:
        t_recv = time.perf_counter()
        prev, self._last_recv = self._last_recv, t_recv
        self._received += 1
        self._diag.count('received')
        cause, value = self._classify(msg)
        if cause is not None:
            self._diag.problem(cause, value)
            self._drop()
            return
        item = _Item(t_recv, value, self._generation)
        # A lone fingerprint (none queued, the worker idle, the last one not just before:
        # no burst) is mapped here at once: the hand-over to the worker thread costs ~1 ms.
        # Only this thread appends to the queue, so it stays empty while this runs.
        if t_recv - prev >= INTAKE_WINDOW and not self._queue and \
                self._busy.acquire(blocking=False):
            try:
                inline = not self._queue
                if inline and self._process(item):
                    self._publish_batch([item.t_recv])
            finally:
                self._busy.release()
            if inline:
                with self._cv:
                    self._cv.notify()              # the worker computes the consistency
                return
        with self._cv:
            self._queue.append(item)
            self._cv.notify()

    # ------------------------------------------------------------------ worker

    def _work(self) -> None:
        while not self._stop.is_set():
            with self._cv:
                if not self._queue:
                    self._cv.wait(self._idle_wait())
            if self._stop.is_set():
                break
            with self._busy:
                if not self._queue:
                    if self._cons_job is not None and time.perf_counter() >= self._cons_next:
                        self._catch_up_consistency()
                    self._maybe_reinduce()
                    continue
                self._work_batch()

    def _maybe_reinduce(self) -> None:
        """Worker, caught up: start a re-induction if the history grew and the mapper
        was idle ``reinduce_idle`` s or it grew by ``reinduce_every`` fingerprints."""
        idle = float(self.get_parameter('reinduce_idle').value)
        every = int(self.get_parameter('reinduce_every').value)
        if (idle <= 0 and every <= 0) or (self._auto is not None and self._auto.is_alive()):
            return
        idle_long = idle > 0 and time.perf_counter() - self._last_recv >= idle
        with self._lock:
            size = self._history_len()
            last = max(self._reinduced_len, self._reinduce_tried)   # length last tried
            if not (idle_long or (every > 0 and size - last >= every)):
                return
            if size - last < self._reinduce_wait(every):    # backing off after deaths
                return
            # the n the re-induction will use: a new n applies to it at once
            n = int(self.get_parameter('n').value)
            if self._pf is None or size <= last or size < max(n, 2) \
                    or size > int(self.get_parameter('reinduce_max_history').value) \
                    or self._reinduce_refused == self._reinduce_key():
                return
            self._reinduce_tried = size        # once per length, even if it fails
        self._auto = threading.Thread(target=self._auto_reinduce, name='mapper-reinduce',
                                      daemon=True)
        self._auto.start()

    def _reinduce_wait(self, every: int) -> int:
        """Fingerprints the history must grow by before the next automatic re-induction
        after the last one's process died (lock held): ``reinduce_every`` (1 when idle
        alone) doubled for each death in a row; 0 after none."""
        if not self._reinduce_deaths:
            return 0
        return max(every, 1) * 2 ** min(self._reinduce_deaths, 40)

    def _reinduce_key(self) -> tuple:
        """The parameters a re-induction's outcome depends on, besides the history."""
        kw = self._filter_kwargs()
        kw['whiten_labels'] = int(self.get_parameter('whiten_labels').value)
        return tuple(sorted(kw.items()))

    def _auto_reinduce(self) -> None:
        try:
            with self._reinduce_lock:
                with self._lock:   # a ~/reinduce that ran meanwhile may have done it
                    if self._history_len() <= self._reinduced_len:
                        return
                self._reinduce()
        except _Superseded as err:                 # a reset meanwhile: nothing failed
            if not self._stop.is_set():
                self.get_logger().info(f'automatic re-induction skipped: {err}')
        except TooManyWalks as err:             # _reinduce noted it: not tried again
            self._diag.problem('reinduce_too_many_walks', f'automatic re-induction failed: '
                               f'{err}; not tried again until a filter parameter (n, '
                               f'sigma_c, ...) changes or ~/reset (the online map goes on)')
        except _ProcessGone as err:       # tried again after a growth twice as long
            with self._lock:
                self._reinduce_deaths += 1
                wait = self._reinduce_wait(int(self.get_parameter('reinduce_every').value))
            self._diag.problem('reinduce_process_died', f'automatic re-induction failed: '
                               f'{err}; the next one waits until the history has grown by '
                               f'{wait} fingerprint(s) (twice as many after each such '
                               f'failure in a row)')
        except InputError as err:
            self._diag.problem('reinduce_failed', f'automatic re-induction failed: {err}')
        except Exception:  # noqa: BLE001  must not pass silently, nor end the node
            self._diag.problem('reinduce_error', 'automatic re-induction failed:\n'
                               + traceback.format_exc())

    def _work_batch(self) -> None:
        """Map the queued fingerprints, in order; publish after the batch (busy held)."""
        period = float(self.get_parameter('publish_period').value)
        batch_start = time.perf_counter()
        received_at: list[float] = []
        while not self._stop.is_set():
            with self._cv:
                item = self._queue.popleft() if self._queue else None
            if item is None:
                break
            if not self._process(item):
                continue
            received_at.append(item.t_recv)
            if time.perf_counter() - batch_start >= period:
                break
            if self._queue and time.perf_counter() - self._last_recv < INTAKE_ACTIVE:
                time.sleep(INTAKE_YIELD)
        if received_at:
            self._publish_batch(received_at)

    def _drop(self, count: int = 1) -> None:
        with self._dropped_lock:
            self._dropped += count

    def _process(self, item: _Item) -> bool:
        """One filter update (busy held); False if the fingerprint was not mapped."""
        with self._lock:
            if item.generation != self._generation or self._pf is None:
                self._drop()                      # received before a reset
                return False
            t0 = time.perf_counter()
            outcome = self._update_filter(self._pf, item.x)
            if outcome == 'rejected':
                self._drop()
                return False
            if outcome == 'failed':
                # not mapped, but kept in the history, so the next re-induction maps it
                self._unmapped.append((self._history_len(), item.x))
                return False
            ms = (time.perf_counter() - t0) * 1e3
            self._processed += 1
        self._last_update_ms = ms
        self._update_ms.append(ms)
        return True

    def _history_len(self) -> int:
        """Fingerprints in the history since the reset (lock held)."""
        mapped = len(self._pf.observations) if self._pf is not None else 0
        return mapped + len(self._unmapped)

    def _history_rows(self) -> np.ndarray:
        """The history since the reset, (T, D) (lock held): a read-only view of the
        filter's array, or a new array when the filter failed on some fingerprints."""
        if self._pf is None:
            return np.empty((0, 0))
        rows = self._pf.observations
        if not self._unmapped:
            return rows
        merged = list(rows)
        for at, x in self._unmapped:          # in the order of their places
            merged.insert(at, x)
        return np.array(merged)

    def _update_filter(self, pf: ParticleFilter, x: np.ndarray) -> str:
        """``pf.update(x)`` (lock held): ``'mapped'``, ``'rejected'`` (the filter
        refused ``x``) or ``'failed'`` (a filter bug, logged and counted).

        A failed update leaves the filter as it was (ParticleFilter.update is
        all-or-nothing), so it can go on with the next fingerprint.
        """
        try:
            try:
                pf.update(x)
            except TooManyWalks as err:
                # sigma_c > 0 and a child map with too many walks of n vertices: its
                # consistency term cannot be computed, so this step goes without it
                self._diag.problem('consistency_unavailable',
                                   f'fingerprint mapped without the consistency term: {err}')
                pf.update(x, use_consistency=False)
        except InputError as err:      # cannot happen for a checked message;
            self.get_logger().error(   # never fatal
                f'filter rejected a fingerprint: {err}')
            return 'rejected'
        except Exception:  # noqa: BLE001  a filter bug must not end the worker
            # logged with its traceback and counted, not hidden
            self._diag.problem('filter_error',
                               'particle filter failed on a fingerprint:\n'
                               + traceback.format_exc())
            return 'failed'
        return 'mapped'

    def _publish_batch(self, received_at: list[float]) -> None:
        """Publish the map of the fingerprints received at ``received_at`` (busy held)."""
        with self._lock:
            self._refresh_result(consistency=False)   # computed when idle
            self._publish()
        now = time.perf_counter()
        self._latency_ms.extend((now - t) * 1e3 for t in received_at)

    def _idle_wait(self) -> float:
        """Seconds the idle worker waits for a fingerprint before it looks again."""
        if self._cons_job is None:
            return 0.2
        return min(0.2, max(0.0, self._cons_next - time.perf_counter()))

    def _catch_up_consistency(self) -> None:
        """Worker, idle (busy held): start computing the published map's consistency.

        It runs in a thread of its own on copies of what it reads
        (:meth:`ParticleFilter.hausdorff_task`), so the worker goes on mapping: one
        computation grows with the history (at 10,000 steps about 0.15 s for sonar and
        2 s for fused fingerprints, bench/bench_long_run.py), and
        holding ``_busy`` for it stalled the maps. CONSISTENCY_DUTY bounds the share
        of the time it takes.
        """
        job = self._cons_job
        if job is None:
            return
        with self._lock:
            task = job[0].hausdorff_task(job[1])
        self._cons_next = math.inf                 # no other one until this one is done
        threading.Thread(target=self._run_consistency, args=(job, task),
                         name='mapper-consistency', daemon=True).start()

    def _run_consistency(self, job: tuple[ParticleFilter, Any, PFResult],
                         task: Callable[[], float]) -> None:
        """Consistency thread: compute, then re-publish the map with it if still current."""
        t0 = time.perf_counter()
        try:
            dh = self._distance(task)
        except Exception:  # noqa: BLE001  must not pass silently; the map stays as it is
            self._diag.problem('consistency_error', 'consistency computation failed:\n'
                               + traceback.format_exc())
            dh = math.nan
        t1 = time.perf_counter()
        self._cons_ms = (t1 - t0) * 1e3
        try:
            with self._lock:
                if not self._stop.is_set():       # publishers may be gone at shutdown
                    self._set_consistency(job, dh)
        finally:                                  # whatever happened, the next one may start
            self._cons_next = t1 + (t1 - t0) * (1.0 / CONSISTENCY_DUTY - 1.0)
            with self._cv:
                self._cv.notify()

    def _publish(self) -> None:
        """Publish map and current place, queue the markers (called with the lock held)."""
        data = self.map_json()
        if data is None:
            return
        res = self._result
        self._send_map(data, res.graph, res.current_place)
        if self._cons_job is None:
            self._cons_last = (self._updates, float(res.consistency))

    def _publish_empty(self) -> None:
        """At start-up and after a reset that leave no map: an empty map is latched.

        Called with the lock held. Without it a late subscriber would get nothing (at
        start-up) or still the map from before the reset.
        """
        data = map_to_json(nx.Graph(), n=int(self.get_parameter('n').value), assignment=[],
                           extra=self._map_extra(-1, None, None, self._processed))
        self._send_map(data, nx.Graph(), -1)
        # the latest map has none; the last one computed was of a session gone
        self._cons_last = (self._updates, math.nan)

    def _send_map(self, data: dict[str, Any], graph: nx.Graph, current_place: int) -> None:
        """Publish ``data`` as the next update (and the current place, if any); the
        markers follow on their timer. Called with the lock held."""
        self._updates += 1
        data['update'] = self._updates
        self._published, self._result_update = data, self._updates
        if self._send_json(data) and current_place >= 0:
            try:
                self._place_pub.publish(Int32(data=int(current_place)))
            except (InvalidHandle, RCLError):
                pass                               # the context is shutting down
        self._marker_pending = self._marker_latest = (graph, current_place, self._updates)

    def _send_json(self, data: dict[str, Any]) -> bool:
        """Publish map JSON on topological_map; False if the context is shutting down."""
        try:
            self._map_pub.publish(String(data=json.dumps(data, allow_nan=False)))
        except (InvalidHandle, RCLError):
            return False
        return True

    def _publish_markers(self) -> None:
        """Timer (executor thread): markers of the latest map, at most every MARKER_PERIOD.

        Building ~40 Marker messages costs about as much as a filter update, so it is kept
        off the fingerprint's path and unchanged markers are reused (MarkerCache); a
        burst of map updates gives one marker array per period.
        """
        with self._lock:
            pending, self._marker_pending = self._marker_pending, None
            clear, self._marker_clear = self._marker_clear, False
        # while off, nothing is drawn (once, the empty map's DELETEALL, tag ''); turning
        # them on redraws the latest map
        if not self.get_parameter('publish_markers').value:
            pending = (nx.Graph(), None, '') if clear else None
        if pending is None:
            return
        graph, current_place, update = pending
        pos = self._layout.update(graph)
        try:
            self._marker_pub.publish(map_markers(
                graph, pos, current_place=current_place,
                frame_id=self.get_parameter('frame_id').value, tag=str(update),
                cache=self._marker_cache))
        except (InvalidHandle, RCLError):
            pass

    # ------------------------------------------------------------------ diagnostics

    def _publish_diagnostics(self) -> None:
        d = self._diag
        with self._lock:
            res = self._result
            d.set_value('kind', self._kind or '')
            d.set_value('particles', self._pf.particles if self._pf is not None else
                        self.get_parameter('particles').value)
            d.set_value('n', self._pf.n if self._pf is not None else
                        self.get_parameter('n').value)
            d.set_value('vertices', res.graph.number_of_nodes() if res is not None else 0)
            cons_update, cons = self._cons_last
            d.set_value('consistency', f'{cons:.4f}')
            d.set_value('consistency_update', cons_update)
            d.set_value('history', self._history_len())
            d.set_value('reinductions', self._reinductions)
            d.set_value('reinduce_s', f'{self._reinduce_s:.3f}')
        d.set_value('processed', self._processed)
        d.set_value('dropped', self._dropped)
        d.set_value('queue', len(self._queue))
        d.set_value('fingerprint_publishers', self._fp_sub.get_publisher_count())
        d.set_value('maps_published', self._updates)
        d.set_value('update_ms', f'{self._last_update_ms:.3f}')
        d.set_value('consistency_ms', f'{self._cons_ms:.3f}')
        ups = list(self._update_ms)
        d.set_value('update_ms_median', f'{np.median(ups):.3f}' if ups else 'nan')
        lat = list(self._latency_ms)
        d.set_value('latency_ms_median', f'{np.median(lat):.3f}' if lat else 'nan')
        d.set_value('latency_ms_p95', f'{np.percentile(lat, 95):.3f}' if lat else 'nan')
        d.publish()

    def latencies_ms(self) -> list[float]:
        """Fingerprint received -> its map published, ms, of the last 1000 fingerprints."""
        return list(self._latency_ms)

    # ------------------------------------------------------------------ services

    def _srv_reset(self, request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        try:
            session = self._prepare_session()
        except InputError as err:       # nothing changed: the session goes on
            response.success, response.message = False, f'reset failed: {err}'
            return response
        with self._cv:
            pending = len(self._queue)
            self._queue.clear()
        self._drop(pending)
        self._install_session(*session)
        with self._lock:
            self._refresh_result()
            if self._result is None:
                self._publish_empty()
            else:
                self._publish()
        start = self.get_parameter('initial_map').value \
            if self._initial_graph is not None else ''
        response.success = True
        response.message = (f'reset: kind {self._kind or "(next fingerprint)"}'
                            f'{", from " + start if start else ""}'
                            f'; {pending} queued fingerprint(s) discarded')
        return response

    def save_map(self, path: str | Path | None = None) -> tuple[Path, Path]:
        """Write the current map as JSON and GraphML (same stem, ``.graphml``).

        Returns
        -------
        tuple of Path
            The JSON and the GraphML file written, as absolute paths.

        Raises
        ------
        InputError
            If there is no map yet, or ``map_path``'s folder does not exist and cannot be
            made (a file in its place) or is not writable, or a file cannot be written;
            neither file is replaced then (both are written next to their targets first).
        OSError
            If a file cannot be replaced (the files already replaced are put back).
        """
        raw = str(path or self.get_parameter('map_path').value)
        reason = self._check('map_path', raw)   # the parameter's rule, for any path
        if reason:
            raise InputError(reason)
        path = _user_path(raw)
        with self._lock:
            if self._processed != self._result_processed:
                self._refresh_result()             # everything processed so far
            self._compute_consistency()            # if the worker has not got to it yet
            if self._result is None:
                # _generation counts the sessions: past 1, a ~/reset started this one
                raise _NoMap('no map yet (no fingerprint '
                                 + ('mapped since the reset' if self._generation > 1
                                    else 'mapped' if self._received else 'received') + ')')
            if self._published is None:
                # newer than the last map published (a save within a batch): publish
                # it, so that the file is a published map with its own "update" number
                self._publish()
            data = dict(self._published)
            graph = self._result.graph
        folder = path.parent.absolute()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:       # before: "[Errno 2] No such file or directory: ..."
            raise InputError(f"map_path's folder {folder} does not exist and cannot be "
                             f'made{_why(err)}') from None
        extra = {k: v for k, v in data.items()
                 if k not in ('directed', 'multigraph', 'graph', 'nodes', 'edges', 'n',
                              'assignment')}
        gml = path.with_suffix('.graphml')
        try:
            with replacing_all([path, gml]) as (tmp_json, tmp_gml):
                write_map_json(tmp_json, graph, n=data['n'], assignment=data['assignment'],
                               extra=extra)
                write_graphml(tmp_gml, graph)
        except OSError as err:
            # replacing_all names the folder when no file can be made in it (a link's
            # target's folder, for a map_path that is a link)
            into = {str(replace_target(p).parent) for p in (path, gml)}
            if err.filename is None or str(err.filename) not in into:
                raise
            where = Path(err.filename).absolute()
            if err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
                raise InputError(f"map_path's folder {where} is not writable"
                                 f'{_why(err)}') from None
            raise InputError(f"cannot write in map_path's folder {where}{_why(err)}"
                             ) from None
        # absolute: a relative map_path is the node's working directory's, which the
        # caller of ~/save_map may not know
        return path.absolute(), gml.absolute()

    def _srv_save(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        try:
            js, gml = self.save_map()
        except (InputError, OSError) as err:
            response.success = False
            response.message = f'not saved (no file replaced): {err}'
            return response
        response.success, response.message = True, f'saved {js} and {gml}'
        return response

    def reinduce(self) -> PFResult:
        """Replay mode over the whole history so far; the result becomes the map.

        Returns
        -------
        PFResult
            The replayed map (its assignment covers the history since the last reset).

        Raises
        ------
        InputError
            If the history is shorter than n.
        """
        with self._reinduce_lock:
            return self._reinduce()

    def _reinduce(self) -> PFResult:
        with self._lock:
            hist = self._history_rows()     # a view: the process gets its own copy
            generation = self._generation
            space, initial = self._space, self._initial_graph
            kw = self._filter_kwargs()
            whiten = int(self.get_parameter('whiten_labels').value)
            key = self._reinduce_key()
        if whiten >= 0:               # -1: induce_pf's default for the kind
            kw['whiten_labels'] = whiten
        if len(hist) < kw['n']:
            raise InputError(f'history of {len(hist)} fingerprint(s) is shorter than '
                             f'n={kw["n"]}')
        t0 = time.perf_counter()
        # too_many_walks: with a large n the replayed map comes without its consistency
        # (only the report needs the walks), as the online map does
        try:
            res = self._induce(hist, kw.pop('n'), dict(mode='replay', space=space,
                                                       initial_map=initial,
                                                       too_many_walks='nan', **kw))
        except TooManyWalks:
            # sigma_c > 0 weights every replayed child by its consistency, which a map
            # with too many walks of n vertices does not have; a longer history's map
            # has as many walks or more as a rule, so the automatic ones wait for new
            # parameters
            with self._lock:
                if generation == self._generation:
                    self._reinduce_refused = key
            raise
        seconds = time.perf_counter() - t0
        if math.isnan(res.consistency):
            self._consistency_unavailable(f'the re-induced map has too many walks of '
                                          f'{res.n} vertices')
        with self._lock:
            if generation != self._generation:
                raise _Superseded('the mapper was reset during the re-induction')
            if self._stop.is_set():
                raise _Superseded('the mapper is shutting down')
            self._reinduce_refused = None
            self._reinduce_deaths = 0
            self._reinduced_len = max(self._reinduced_len, len(hist))
            # Continue online from the replayed map, with its history as the new filter's
            # prior one (Gamma stays the whole history's); fingerprints processed
            # meanwhile are fed to the new filter.
            pf = self._new_filter(self._space, res.graph, prior=(hist, res.assignment))
            later = self._history_rows()[len(hist):]
            # hist is in the new filter's prior: what it failed on is mapped now
            self._unmapped = []
            for i, x in enumerate(later):
                if self._update_filter(pf, x) != 'mapped':
                    self._unmapped.append((len(hist) + i, x))
            self._pf = pf
            self._base_assignment = list(map(int, res.assignment))
            if len(later) == 0:
                # Publish the replayed map itself (the new filter has seen nothing yet:
                # its best map is that map, without the assignment of its history).
                self._new_result()
                self._result = dataclasses.replace(res, assignment=[])
            else:
                self._refresh_result()
            self._publish()
            self._reinductions += 1
            self._reinduce_s = seconds
        self.get_logger().info(f're-induced {len(hist)} fingerprints in {seconds:.2f} s: '
                               f'{res.graph.number_of_nodes()} vertices')
        return res

    def _induce(self, hist: np.ndarray, n: int, kwargs: dict[str, Any]) -> PFResult:
        """``induce_pf`` in the mapper's re-induction process.

        A process of its own, not a thread: the replay is mostly Python and would hold
        the interpreter lock for seconds; next to a re-induction thread the online
        update took 2.9-5.1 ms instead of 1.4-2.1 ms alone, next to the process
        1.3-1.4 ms (``bench/bench_reinduce_isolation.py``).
        """
        with self._pool_lock:
            if self._stop.is_set():
                raise _Superseded('the mapper is shutting down')
            if self._pool is None:
                self._pool = _InductionProcess()
            pool = self._pool
        try:
            return pool.run(induce_pf, (hist, n), kwargs, self._stop)
        except _ProcessDied as err:
            if self._stop.is_set():   # ended by the shutdown (which closes it)
                raise _Superseded('the mapper is shutting down') from None
            with self._pool_lock:     # the next re-induction starts a new process
                if self._pool is pool:
                    self._pool = None
            pool.close()
            raise _ProcessGone(str(err)) from None

    def _stop_pool(self) -> None:
        with self._pool_lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.close()            # a re-induction in progress is abandoned

    async def _srv_reinduce(self, request: Trigger.Request, response: Trigger.Response
                            ) -> Trigger.Response:
        """Re-induce on a thread and await it, so the executor is not blocked meanwhile."""
        done = Future()
        executor = self.executor

        def run() -> None:
            try:
                done.set_result((self.reinduce(), None))
            except Exception as err:  # noqa: BLE001  reported to the caller, not lost
                done.set_result((None, err))
                if not isinstance(err, InputError):     # a bug: with its traceback
                    self.get_logger().error('re-induction failed:\n' + traceback.format_exc())
            if executor is not None:
                # a Future set from another thread does not wake the executor by itself
                with contextlib.suppress(InvalidHandle, RuntimeError):
                    executor.wake()

        threading.Thread(target=run, name='mapper-reinduce-service', daemon=True).start()
        res, err = await done
        if err is not None:
            response.success, response.message = False, f'not re-induced: {err}'
            return response
        response.success = True
        response.message = (f'replayed {len(res.assignment)} fingerprints: '
                            f'{res.graph.number_of_nodes()} vertices, '
                            f'{res.graph.number_of_edges()} edges, consistency '
                            f'{res.consistency:.4f}')
        return response

    # ------------------------------------------------------------------ shutdown

    def shutdown(self) -> None:
        """Stop the worker (after the fingerprint in progress); save if asked."""
        self._stop.set()
        with self._cv:
            self._cv.notify_all()
        self._stop_pool()
        if self._worker is not None and self._worker.is_alive():
            self._worker.join(timeout=10.0)
        # after a signal the context is gone and the node's logger would also try
        # /rosout, printing 'Failed to publish log message to rosout' after each line;
        # a child of it (robot1.mapper.shutdown in a namespace) does not
        log = self.get_logger() if self.context.ok() else \
            rclpy.logging.get_logger(f'{self.get_logger().name}.shutdown')
        if self._queue:
            log.warning(f'{len(self._queue)} received fingerprint(s) were not processed '
                        f'before shutdown')
        if self.get_parameter('save_on_shutdown').value:
            try:
                js, gml = self.save_map()
            except _NoMap as err:          # normal: stopped before the first fingerprint
                log.info(f'nothing to save on shutdown: {err}')
            except (InputError, OSError) as err:
                log.error(f'map not saved on shutdown (no file replaced): {err}')
            else:
                log.info(f'map saved to {js} and {gml}')

    def destroy_node(self) -> None:
        """Stop the worker, then destroy the node."""
        if not self._stop.is_set():
            self._stop.set()
            with self._cv:
                self._cv.notify_all()
            if self._worker is not None and self._worker.is_alive():
                self._worker.join(timeout=10.0)
        self._stop_pool()
        # under the lock: the consistency thread checks _stop and publishes under it
        with self._lock:
            super().destroy_node()


class _ProcessDied(Exception):
    """The re-induction process ended while it had a job (killed, out of memory)."""


class _InductionProcess:
    """A spawned process that runs the mapper's re-inductions, one job at a time.

    Not a ``multiprocessing.Pool``: when a pool's worker is killed (the out-of-memory
    killer, say) the pool starts another and the job's result never comes, so
    ``~/reinduce`` would wait forever. Here a dead process is noticed within 0.2 s.
    """

    def __init__(self) -> None:
        ctx = multiprocessing.get_context('spawn')     # not fork: DDS threads run here
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_induction_loop, args=(child,), daemon=True,
                                 name='mapper-reinduce')
        # Ctrl-C reaches the whole process group, this process too while it still starts
        # (imports, before it can ignore SIGINT): it is born with SIGINT blocked, which
        # spawn passes on from this thread. The resource tracker's own start unblocks
        # SIGINT in the starting thread, so it is started first.
        resource_tracker.ensure_running()
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self._proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        child.close()
        self._close_lock = threading.Lock()
        self._closed = False

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def run(self, func: Any, args: tuple, kwargs: dict[str, Any],
            stop: threading.Event) -> Any:
        """``func(*args, **kwargs)`` in the process; its exception is raised here."""
        reply = None
        try:
            self._conn.send((func, args, kwargs))
            while not self._conn.poll(0.2):
                if stop.is_set():
                    raise _Superseded('the mapper is shutting down')
                if not self._proc.is_alive():
                    break
            else:
                reply = self._conn.recv()
        except (EOFError, OSError):
            pass                       # the pipe broke: the process is gone
        if reply is not None:          # outside the try: the job's own OSError is its own
            ok, value = reply
            if ok:
                return value
            raise value
        self._proc.join(timeout=1.0)
        raise _ProcessDied(f'the re-induction process ended (exit code '
                           f'{self._proc.exitcode}) before it had finished')

    def close(self) -> None:
        """End the process (a job in progress is abandoned); once, from any thread."""
        with self._close_lock:
            if self._closed:
                return
            self._closed = True
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join(timeout=5.0)
        # the pipe is left to the garbage collector: a re-induction thread may still be
        # polling it, and closing it under that poll fails (EBADF)


def _induction_loop(conn: Any) -> None:
    """The re-induction process: run each job received, send back (ok, result)."""
    # Ctrl-C reaches the whole process group; the mapper ends this process itself.
    # Ignoring SIGINT drops one that came while it was blocked (the start-up).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    while True:
        try:
            func, args, kwargs = conn.recv()
        except (EOFError, OSError):    # the mapper is gone
            return
        try:
            reply = (True, func(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001  reported to the caller, who decides
            reply = (False, exc)
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001  e.g. an exception that does not pickle
            conn.send((False, RuntimeError(f'{type(exc).__name__}: {exc}')))


def main(args: list[str] | None = None) -> None:
    """Console script ``mapper``: spin the node; SIGINT/SIGTERM exit 0 (map saved if asked)."""
    node = start_node('mapper', Mapper, args, usage=lambda: usage_text(
        'mapper', 'Online topological mapping: maps each place_fingerprint onto a '
        'topological map (the particle filter of the paper) and publishes it on '
        'topological_map; services ~/reset, ~/save_map, ~/reinduce.',
        Mapper._declare_parameters))
    if isinstance(node, int):
        sys.exit(node)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RCLError, InvalidHandle):
        # a signal shut the context down between spin's check and its wait set
        if rclpy.ok():
            raise
    finally:
        # A second signal while saving must not print a traceback either.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        node.shutdown()
        node.destroy_node()
        shutdown_rclpy()


if __name__ == '__main__':
    main()
