"""The README demo: simulated robot -> place detector -> mapper, as three processes.

``python -m topomap_ros.demo`` (or ``make demo``) starts the console scripts ``mapper``,
``place_detector`` and ``traversal`` of this environment as separate processes, runs one
random walk of :data:`DEMO_LENGTH` (300) visits through the embedded Wean Hall database
(sonar scans and panoramas, ``traversal`` in ``sensors`` mode), then subscribes to
``topological_map`` the way any client would (reliable + transient local, *after* the map
was published), calls
the mapper's ``~/reinduce`` (the paper's protocol: the n-grams of the whole history, then
the history replayed; ``--online`` skips it and keeps the online filter's map) and
prints the final map: vertices with labels, edges, whether its structure is isomorphic to
the visited part of the ground truth (the places and corridors the walk used), and the
partition accuracy of the place assignment (best one-to-one matching of map vertices to
true places, :func:`scipy.optimize.linear_sum_assignment`). A PNG picture of the map next
to the ground truth is written to ``--out`` (default ``out/demo_map.png``).

Options: ``--seed``, ``--length``, ``--kind sonar|colour|both`` (the place detector's
fingerprint), ``--colour-histogram rgb|chromaticity`` (the colour part: the RGB histogram
``rgb_hist_5x5x5`` or the chromaticity histogram ``rgb_chroma_5x5x5``; not with ``--kind
sonar``), ``--mode sensors|fingerprints|bag`` (``fingerprints``: the traversal samples
database fingerprints of that kind itself, no detector; ``bag``: a bag of them is
synthesised and replayed),
``--rate``, ``--n``, ``--particles``, ``--timeout``, ``--logs DIR`` (child process logs).
``--environment FILE`` walks an environment file of one's own instead of Wean Hall (the
traversal's ``environment``; in bag mode the bag is synthesised from it) and takes the
ground truth from it (:func:`ground_truth`);
the kind follows the file (:func:`environment_kind`), and a file or kind that does not
suit the mode is one error line, exit 2, before any node starts.

All traffic stays on this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless set) in
the current ``ROS_DOMAIN_ID``. Exit code 0 when a map was received, 1 otherwise.

:func:`run_pipeline` is the reusable part (end-to-end tests, ``bench/e2e_seeds.py``); its
client half, :func:`run_client`, is also the console script ``demo_client``
(:func:`client_main`): the same report against nodes started by someone else, e.g.
``launch/demo.launch.py`` on a real ROS install.
"""

from __future__ import annotations

if __name__ == '__main__':
    # python -m topomap_ros.demo: hand over to the module imported with the signals
    # deferred, so that a Ctrl-C during its imports exits as one later does (130)
    import sys
    from topomap_ros._signals import run_main
    sys.exit(run_main('topomap_ros.demo', 'topomap_ros.demo'))

import argparse
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx

from topomap_ros._cli_util import (MAX_RATE, MIN_RATE, float_arg, floor_size, length_arg,
                                   map_size, odd_arg, one_line_parser, particles_arg,
                                   picture_arg, plural, positive_arg, seed_arg,
                                   split_ros_args, writable_dir)
from topomap_ros._signals import raise_interrupt, sigterm_interrupts

__all__ = ['PipelineResult', 'DemoClient', 'run_client', 'run_pipeline', 'config_dir',
           'console_script', 'detector_counts', 'detector_done', 'environment_kind',
           'fingerprint_kind', 'ground_truth', 'mapper_done', 'partition_accuracy',
           'traversal_sent', 'visited_graph', 'main', 'client_main', 'DEMO_LENGTH']

#: Place visits of the demo's walk. Three times the paper's 100-step traversals: on
#: seeds 1-20 (sensors mode, fused fingerprints) 19 re-induced maps were isomorphic to
#: the visited truth at 300 visits and 10 at 100 (README, "The demo").
DEMO_LENGTH = 300

#: The demo's name in its lines (it runs as ``python -m topomap_ros.demo``), as in its
#: usage errors.
PROG = 'topomap_ros.demo'

#: What the report and the picture call the embedded database.
WEAN_HALL = 'Wean Hall'


def config_dir() -> Path:
    """The package's ``config/`` folder: source tree, else ``<prefix>/share``, else ament."""
    here = Path(__file__).resolve().parent.parent / 'config'
    if (here / 'mapper.yaml').is_file():
        return here
    installed = Path(sys.prefix) / 'share' / 'topomap_ros' / 'config'   # pip install .
    if (installed / 'mapper.yaml').is_file():
        return installed
    from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415
    return Path(get_package_share_directory('topomap_ros')) / 'config'


def console_script(name: str) -> str:
    """Path of console script ``name``: this interpreter's environment, PATH, else ament.

    A colcon install puts the scripts in ``<prefix>/lib/topomap_ros`` (where ``ros2 run``
    looks), which is on neither.
    """
    local = Path(sys.executable).parent / name
    if local.is_file():
        return str(local)
    found = shutil.which(name)
    if found is not None:
        return found
    try:
        from ament_index_python.packages import get_package_prefix  # noqa: PLC0415
        installed = Path(get_package_prefix('topomap_ros')) / 'lib' / 'topomap_ros' / name
    except (ImportError, LookupError, OSError):   # no ament, not installed, no prefix path
        installed = None
    if installed is not None and installed.is_file():
        return str(installed)
    raise FileNotFoundError(f'console script {name!r} not found next to {sys.executable}, '
                            f'on PATH nor in an ament prefix (pip install -e . ?)')


def ground_truth(environment: str | os.PathLike | Any | None = None) -> tuple[str, nx.Graph]:
    """The demo's ground truth: the embedded Wean Hall graph or an environment file's.

    Parameters
    ----------
    environment : path, RecordedEnvironment or None
        An environment file (:func:`~topomap_ros.core.recorded.read_environment`), one
        already read, or None for Wean Hall.

    Returns
    -------
    name : str
        ``'Wean Hall'`` or the file name.
    graph : networkx.Graph
        Its places numbered as ``traversal/true_place`` numbers them
        (:func:`~topomap_ros.bag.place_numbers`: the ids when they are all
        integers, else their indices in the file's node order), with their attributes.

    Raises
    ------
    InputError
        A file :func:`~topomap_ros.core.recorded.read_environment` refuses (one line).
    """
    if environment is None:
        from topomap_ros.core.wean_hall import wean_graph  # noqa: PLC0415
        return WEAN_HALL, wean_graph()
    from topomap_ros.core.recorded import RecordedEnvironment, read_environment  # noqa: PLC0415
    from topomap_ros.bag import place_numbers  # noqa: PLC0415
    env = (environment if isinstance(environment, RecordedEnvironment)
           else read_environment(environment))
    return env.name, nx.relabel_nodes(env.graph, place_numbers(env.graph.nodes), copy=True)


def visited_graph(true_places: list[int], truth: nx.Graph | None = None) -> nx.Graph:
    """The part of the ground truth a walk used: its places and traversed corridors.

    ``truth`` is the whole ground truth (:func:`ground_truth`), default Wean Hall's.
    """
    from topomap_ros.core.pf_oracle import visited_subgraph  # noqa: PLC0415
    return visited_subgraph(ground_truth()[1] if truth is None else truth, true_places)


def partition_accuracy(true_places: list[int], assignment: list[int]) -> float:
    """Share of steps whose map vertex is matched to their true place; NaN if there are
    no steps or the two differ in length (a ground truth short of visits).

    The matching is :func:`~topomap_ros.core.pf_oracle.vertex_matching`'s: the one-to-one
    map vertex <-> place pairing with the most agreeing steps.
    """
    from topomap_ros.core import pf_oracle  # noqa: PLC0415
    if len(true_places) != len(assignment) or not true_places:
        return float('nan')
    return pf_oracle.partition_accuracy(true_places, assignment)


@dataclass
class PipelineResult:
    """What one end-to-end run produced."""

    ok: bool
    map_data: dict[str, Any] | None
    true_places: list[int]
    fingerprints: int
    seconds: float
    returncodes: dict[str, int | None] = field(default_factory=dict)
    problem: str = ''
    logs: dict[str, Path] = field(default_factory=dict)
    online_map_data: dict[str, Any] | None = None
    # the last /diagnostics values of the traversal and the place detector (sensors mode)
    traversal_diag: dict[str, str] = field(default_factory=dict)
    detector_diag: dict[str, str] = field(default_factory=dict)
    # the whole ground truth (ground_truth()); None: Wean Hall's
    truth_graph: nx.Graph | None = None
    truth_name: str = WEAN_HALL

    def _iso(self, data: dict[str, Any] | None) -> bool:
        from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: PLC0415
        from topomap_ros.core.mapio import map_from_json  # noqa: PLC0415
        return data is not None and structure_isomorphic(map_from_json(data), self.truth)

    @property
    def online_isomorphic(self) -> bool:
        """The online filter's map (before any ~/reinduce) isomorphic to the truth."""
        return self._iso(self.online_map_data)

    @property
    def online_accuracy(self) -> float:
        if self.online_map_data is None:
            return float('nan')
        return partition_accuracy(self.true_places, list(self.online_map_data['assignment']))

    @property
    def graph(self) -> nx.Graph | None:
        """The map (node-link JSON -> graph), or None."""
        if self.map_data is None:
            return None
        from topomap_ros.core.mapio import map_from_json  # noqa: PLC0415
        return map_from_json(self.map_data)

    @property
    def truth(self) -> nx.Graph:
        """The visited part of the ground truth (:func:`visited_graph`)."""
        return visited_graph(self.true_places, self.truth_graph)

    @property
    def isomorphic(self) -> bool:
        """Structure of the map isomorphic to the visited ground truth."""
        return self._iso(self.map_data)

    visits: int = -1

    @property
    def truth_complete(self) -> bool:
        """Every visit's ground truth arrived (a late-matched subscription misses the first)."""
        return self.visits < 0 or len(self.true_places) == self.visits

    @property
    def one_per_visit(self) -> bool:
        """The mapper received exactly one fingerprint per place visit.

        ``fingerprints`` is the mapper's count of valid fingerprints received since its
        last ``~/reset`` (the online map's assignment); the visits are the traversal's own
        count (``/diagnostics``), else the ground truth's length.
        """
        return self.fingerprints == (self.visits if self.visits >= 0 else len(self.true_places))

    @property
    def accuracy(self) -> float:
        if self.map_data is None:
            return float('nan')
        return partition_accuracy(self.true_places, list(self.map_data['assignment']))

    @property
    def matching(self) -> dict[Any, int] | None:
        """Map vertex -> its true place, the pairing ``accuracy`` scores
        (:func:`~topomap_ros.core.pf_oracle.vertex_matching`); None where that is NaN."""
        if self.map_data is None:
            return None
        assignment = list(self.map_data['assignment'])
        if len(assignment) != len(self.true_places) or not assignment:
            return None
        from topomap_ros.core.pf_oracle import vertex_matching  # noqa: PLC0415
        return vertex_matching(self.true_places, assignment)


# What the traversal's /diagnostics call what it sent, per mode (simulated or a bag).
_SENT_KEYS = {'fingerprints': ('fingerprints_published', 'replayed/place_fingerprint'),
              'scans': ('scans_published', 'replayed/sonar/scan')}


def traversal_sent(traversal: dict[str, str], what: str) -> int:
    """How many fingerprints or scans the traversal published (simulated or replayed).

    Parameters
    ----------
    traversal : dict of str to str
        The traversal's latest ``/diagnostics`` values.
    what : {'fingerprints', 'scans'}

    Raises
    ------
    ValueError
        A count that is not an integer.
    """
    return sum(int(traversal.get(key, 0)) for key in _SENT_KEYS[what])


def mapper_done(mapper: dict[str, str], traversal: dict[str, str], *, idle: bool) -> bool:
    """Whether the mapper has mapped every fingerprint of a finished walk.

    A report written before the last fingerprints arrived also shows an empty queue, so
    the mapper must also have received every fingerprint the traversal published itself
    (fingerprints mode, a bag replay) or, on a lossy stream, none since its previous
    report (``idle``). Fingerprints from the place detector are checked by
    :func:`detector_done`.

    Parameters
    ----------
    mapper, traversal : dict of str to str
        The nodes' latest ``/diagnostics`` values (the mapper's issued after the walk
        ended).
    idle : bool
        The mapper's latest report counts no fingerprint more than the one before it.

    Raises
    ------
    ValueError
        A count that is not an integer.
    """
    received = int(mapper.get('received', -1))
    if received < traversal_sent(traversal, 'fingerprints') and not idle:
        return False
    return (int(mapper.get('processed', -1)) == received - int(mapper.get('dropped', 0))
            and mapper.get('queue') == '0')


def detector_done(detector: dict[str, str], traversal: dict[str, str], got: int, *,
                  idle: bool) -> bool:
    """Whether the place detector has made every fingerprint of a finished walk.

    A busy detector still works through its scans after the traversal has finished, so
    its count can match the mapper's and still grow. Done: it has published ``got``
    fingerprints (the mapper's count), has received every scan the traversal published
    or (a lossy stream) none since its previous report (``idle``), and no visit waits for
    its panorama or for a subscriber.

    Parameters
    ----------
    detector, traversal : dict of str to str
        The nodes' latest ``/diagnostics`` values.
    got : int
        Fingerprints the mapper received.
    idle : bool
        The detector's latest report counts no scan more than the one before it.

    Raises
    ------
    ValueError
        A count that is not an integer.
    """
    if int(detector.get('fingerprints_published', -1)) != got:
        return False
    caught_up = int(detector.get('scans_received', -1)) >= traversal_sent(traversal, 'scans')
    return ((caught_up or idle) and detector.get('visits_pending', '0') == '0'
            and detector.get('fingerprints_held', '0') == '0')


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return ''.join(path.read_text(errors='replace').splitlines(True)[-lines:])
    except OSError:
        return ''


def _stop(procs: dict[str, subprocess.Popen], grace: float = 5.0) -> None:
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    end = time.monotonic() + grace
    for p in procs.values():
        try:
            p.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


_KIND_ALIAS = {'sonar_radius': 'sonar', 'rgb_hist_5x5x5': 'colour',
               'sonar_radius+rgb_hist_5x5x5': 'both'}

#: The fingerprint kind of each (``--kind``, ``--colour-histogram``) pair.
_KIND_LABELS = {('sonar', 'rgb'): 'sonar_radius', ('colour', 'rgb'): 'rgb_hist_5x5x5',
                ('both', 'rgb'): 'sonar_radius+rgb_hist_5x5x5',
                ('colour', 'chromaticity'): 'rgb_chroma_5x5x5',
                ('both', 'chromaticity'): 'sonar_radius+rgb_chroma_5x5x5'}


def fingerprint_kind(kind: str, colour_histogram: str = 'rgb') -> str:
    """The fingerprint kind the demo runs: ``kind`` (an alias or a kind) with its colour
    part the RGB or the chromaticity histogram.

    Raises
    ------
    ValueError
        An unknown kind or histogram, or ``chromaticity`` for a kind without colour.
    """
    if colour_histogram not in ('rgb', 'chromaticity'):
        raise ValueError(f'colour_histogram must be rgb or chromaticity, got '
                         f'{colour_histogram!r}')
    alias = _KIND_ALIAS.get(kind, kind)
    if alias not in ('sonar', 'colour', 'both'):
        raise ValueError(f'kind must be sonar, colour or both, got {kind!r}')
    if (alias, colour_histogram) not in _KIND_LABELS:
        raise ValueError(f'colour_histogram {colour_histogram} needs a kind with colour '
                         f'(colour or both), got {kind!r}')
    return _KIND_LABELS[alias, colour_histogram]


def _kind_alias(kind: str) -> str:
    """``sonar``, ``colour`` or ``both``: which parts a fingerprint kind has."""
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    parts = FingerprintSpace(kind).parts
    sonar = 'sonar_radius' in parts
    return 'both' if sonar and len(parts) > 1 else 'sonar' if sonar else 'colour'


def environment_kind(env: Any, mode: str, kind: str | None = None,
                     colour_histogram: str | None = None, *, path: str | None = None,
                     range_max: float = 10.0) -> str:
    """The fingerprint kind of a demo on an environment file, checked against the file.

    The traversal's own checks (``topomap_ros.nodes.traversal.check_environment``)
    and the demo's: in sensors mode the traversal simulates the file's sonar radii and no
    panoramas, so the place detector makes ``sonar_radius`` fingerprints; in fingerprints
    mode the traversal publishes the file's recordings, of the file's kind, and in bag
    mode the bag holds them (``topomap_ros.bag.synth_bag`` on the file).

    Parameters
    ----------
    env : RecordedEnvironment
        The file's content (:func:`~topomap_ros.core.recorded.read_environment`).
    mode : {'sensors', 'fingerprints', 'bag'}
    kind : {'sonar', 'colour', 'both'} or a fingerprint kind, optional
        What the user asked for; None: sonar in sensors mode, the file's kind in
        fingerprints and bag modes.
    colour_histogram : {'rgb', 'chromaticity'}, optional
        The colour part of ``kind`` (:func:`fingerprint_kind`); None: as ``kind`` has it.
    path : str, optional
        The file as messages name it (default ``env.name``).
    range_max : float
        The traversal's sonar range, m (sensors mode: the radii the ring can show).

    Returns
    -------
    str
        The fingerprint kind, e.g. ``'sonar_radius'``.

    Raises
    ------
    InputError
        One line: sensors mode with a file without sonar radii (or radii the ring cannot
        show) or a kind with colour; fingerprints and bag modes with a file of plain
        vectors or a kind other than the file's.
    """
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    from topomap_ros.nodes.traversal import check_environment  # noqa: PLC0415
    path = env.name if path is None else str(path)
    if mode == 'sensors':
        check_environment(path, env, 'sensors', range_max=range_max)    # the sonar radii
        if kind not in (None, 'sonar', 'sonar_radius') or colour_histogram not in (None, 'rgb'):
            asked = kind if kind is not None else f'with colour histogram {colour_histogram}'
            other = (', or mode fingerprints for its own kind'
                     if _kind_alias(env.kind) != 'sonar' else '')
            raise InputError(f'kind {asked} needs panoramas, and sensors mode on environment '
                             f'{path} simulates the sonar only (the file records {env.kind}):'
                             f' use kind sonar{other}')
        return 'sonar_radius'
    if mode not in ('fingerprints', 'bag'):
        raise ValueError(f'mode must be sensors, fingerprints or bag, got {mode!r}')
    # bag mode: the bag holds the recordings the traversal would publish (bag synth)
    check_environment(path, env, 'fingerprints')          # plain vectors are refused
    if kind is None and colour_histogram is None:
        return env.kind
    asked = kind if kind is not None else f'with colour histogram {colour_histogram}'
    try:
        label = fingerprint_kind(kind or _kind_alias(env.kind), colour_histogram or 'rgb')
    except ValueError as err:
        raise InputError(f'{err} (environment {path} records {env.kind})') from None
    if label != env.kind:
        raise InputError(f'kind {asked} ({label}) needs recordings of that kind; environment '
                         f'{path} records {env.kind} (leave kind out for the file\'s own)')
    return label


def _range_max(cfg: Path) -> float:
    """The traversal's ``range_max`` in ``config/traversal.yaml`` (the node's default 10)."""
    import yaml  # noqa: PLC0415
    try:
        prm = yaml.safe_load((cfg / 'traversal.yaml').read_text())['/**']['ros__parameters']
        return float(prm.get('range_max', 10.0))
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return 10.0


def _yaml_text(value: str) -> str:
    """``value`` as a ``-p name:=value`` override reads it: a string whatever it looks like
    (a file named ``1`` or ``true`` would be an integer or a boolean)."""
    return json.dumps(value)


class DemoClient:
    """The demo's client: one rclpy node that watches the pipeline as a user's would.

    Made *before* any node publishes when it can be (the pipeline makes it first), but a
    late client works too: the ground truth is transient local (every visit, as long as
    the traversal runs) and so is the map.

    Parameters
    ----------
    args : list of str, optional
        Command line for ``rclpy.init`` (its ``--ros-args`` part: remappings, node name);
        default ``sys.argv``.
    procs : dict of str to subprocess.Popen, optional
        Child processes to watch: :meth:`spin_until` gives up as soon as one ended, except
        a traversal that exited 0. The dictionary may still be filled after this call.

    Attributes
    ----------
    node : rclpy.node.Node
        The client node (``topomap_demo_client`` unless remapped).
    true_places : list of int
        ``traversal/true_place`` messages received, in order.
    mapper_diag, traversal_diag, detector_diag : dict of str to str
        The latest ``/diagnostics`` values of each node.
    detector_seen, mapper_seen : float
        ``time.monotonic()`` of the latest place detector / mapper report (0 = none yet).
    detector_idle : bool
        The latest detector report counts no scan more than the one before it.
    mapper_idle : bool
        The latest mapper report counts no fingerprint more than the one before it.
    """

    def __init__(self, args: list[str] | None = None, *,
                 procs: dict[str, subprocess.Popen] | None = None) -> None:
        import rclpy  # noqa: PLC0415
        from diagnostic_msgs.msg import DiagnosticArray  # noqa: PLC0415
        from rclpy.context import Context  # noqa: PLC0415
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.node import Node  # noqa: PLC0415
        from std_msgs.msg import Int32  # noqa: PLC0415

        from topomap_ros.nodes import conversions as conv  # noqa: PLC0415

        self.procs = procs if procs is not None else {}
        # Own context: no rclpy signal handlers, so Ctrl-C is a KeyboardInterrupt here.
        self._ctx = Context()
        rclpy.init(args=args, context=self._ctx)
        self.node = Node('topomap_demo_client', context=self._ctx)
        self._ex = SingleThreadedExecutor(context=self._ctx)
        self._ex.add_node(self.node)
        self.true_places: list[int] = []
        self.mapper_diag: dict[str, str] = {}
        self.traversal_diag: dict[str, str] = {}
        self.detector_diag: dict[str, str] = {}
        self.detector_seen = self.mapper_seen = 0.0
        self.detector_idle = self.mapper_idle = False
        # Transient local like the traversal's publisher: a late match still gets every visit.
        self.truth_sub = self.node.create_subscription(
            Int32, 'traversal/true_place', lambda m: self.true_places.append(int(m.data)),
            conv.truth_qos())
        # The fingerprint count is the mapper's (its /diagnostics): that is what it mapped;
        # the detector's own count tells when every fingerprint it made has arrived.
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      conv.diagnostics_qos())

    def _on_diag(self, arr) -> None:
        for st in arr.status:
            if st.name.startswith('mapper:'):
                before = self.mapper_diag.get('received')
                self.mapper_diag.clear()
                self.mapper_diag.update({kv.key: kv.value for kv in st.values})
                self.mapper_seen = time.monotonic()
                self.mapper_idle = before == self.mapper_diag.get('received')
            elif st.name.startswith('traversal:'):
                self.traversal_diag.update({kv.key: kv.value for kv in st.values})
            elif st.name.startswith('place_detector:'):
                before = self.detector_diag.get('scans_received')
                self.detector_diag.update({kv.key: kv.value for kv in st.values})
                self.detector_seen = time.monotonic()
                self.detector_idle = before == self.detector_diag.get('scans_received')

    def spin_until(self, cond: Callable[[], Any], until: float) -> bool:
        """Spin until ``cond()`` holds or ``time.monotonic()`` passes ``until``."""
        while time.monotonic() < until:
            if cond():
                return True
            self._ex.spin_once(timeout_sec=0.05)
            if self.crashed():
                return bool(cond())
        return bool(cond())

    def crashed(self) -> str | None:
        """``'<node> exited with <code>'`` for a child that ended unexpectedly, else None
        (the traversal may exit 0: it does when its walk is done)."""
        for name, p in self.procs.items():
            if p.poll() is not None and (name != 'traversal' or p.returncode != 0):
                return f'{name} exited with {p.returncode}'
        return None

    def _others(self, infos) -> list:
        return [i for i in infos if i.node_name != self.node.get_name()]

    def mapper_up(self) -> bool:
        """Someone other than this client subscribes to ``/place_fingerprint``."""
        return bool(self._others(self.node.get_subscriptions_info_by_topic(
            '/place_fingerprint')))

    def traversal_up(self) -> bool:
        """The ground-truth publisher (the traversal) is matched."""
        return self.truth_sub.get_publisher_count() > 0

    def close(self) -> None:
        """Destroy the node and shut the client's context down."""
        import rclpy  # noqa: PLC0415
        self._ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self._ctx)


def _int(value: str | None, default: int = -1) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        return default


def run_client(client: DemoClient | None = None, *, timeout: float = 120.0,
               reinduce: bool = True, length: int | None = None, mode: str | None = None,
               traversal_done: Callable[[], bool] | None = None,
               args: list[str] | None = None) -> PipelineResult:
    """The client part of the demo: wait for the end of the traversal, fetch the final map.

    Waits until the traversal has finished and the mapper has processed every fingerprint
    (their ``/diagnostics``: :func:`mapper_done`, and :func:`detector_done` when the
    traversal published scans), then subscribes to ``topological_map`` (reliable +
    transient local: the map arrives because it is latched) and, with ``reinduce``, calls
    the mapper's ``~/reinduce``.

    Parameters
    ----------
    client : DemoClient, optional
        A client made before the nodes started (:func:`run_pipeline`); it stays open.
        Default: make one from ``args``, wait for the traversal and the mapper to appear,
        and close it at the end (the ``demo_client`` console script).
    timeout : float
        Seconds for this part.
    reinduce : bool
        Call ``~/reinduce`` (the paper's protocol) and make its map the result; the online
        map stays in ``PipelineResult.online_map_data``.
    length : int, optional
        Place visits expected in the ground truth (default: the traversal's own count).
    mode : {'sensors', 'fingerprints', 'bag'}, optional
        The traversal's mode (default: from its ``/diagnostics``); ``sensors`` also waits
        for the place detector's count to match the mapper's.
    traversal_done : callable, optional
        Tells when the traversal has finished. Default: its ``/diagnostics`` say
        ``finished``, or its ground-truth publisher went away after it was seen.
    args : list of str, optional
        ``rclpy.init`` command line of a client made here.

    Returns
    -------
    PipelineResult
        Without ``logs`` and ``returncodes`` (no processes of its own).
    """
    from std_msgs.msg import String  # noqa: PLC0415

    from topomap_ros.nodes import conversions as conv  # noqa: PLC0415

    t_start = time.monotonic()
    deadline = t_start + timeout
    own = client is None
    if own:
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        client = DemoClient(args)
    c = client
    true_places = c.true_places
    fingerprints = [0]
    result = PipelineResult(ok=False, map_data=None, true_places=true_places,
                            fingerprints=0, seconds=0.0)
    try:
        if traversal_done is None:
            if not c.spin_until(lambda: c.traversal_up() and (c.mapper_up() or c.mapper_diag),
                                deadline):
                result.problem = ('no traversal and mapper found (running? same '
                                  'ROS_DOMAIN_ID and namespace?)')
                return result

            def traversal_done() -> bool:
                # exit_when_done: the publisher is gone, its messages were delivered
                return c.traversal_diag.get('finished') == 'True' or not c.traversal_up()

        if not c.spin_until(traversal_done, deadline):
            result.problem = c.crashed() or 'the traversal did not finish in time'
            return result
        if mode is None:
            mode = c.traversal_diag.get('mode', '')
        # All visits are out; wait until the mapper has processed every fingerprint it got
        # (its /diagnostics report), and our own count has settled.
        t_end = time.monotonic()
        diag, det_diag = c.mapper_diag, c.detector_diag

        def settled() -> bool:
            try:
                got = int(diag.get('received', -1)) - int(diag.get('dropped', 0))
                fingerprints[0] = got
                # only reports issued after the walk ended count (they come every
                # diagnostics_period: an older one misses the last fingerprints)
                if c.mapper_seen <= t_end or not mapper_done(diag, c.traversal_diag,
                                                              idle=c.mapper_idle):
                    return False
                detector = mode == 'sensors' or traversal_sent(c.traversal_diag, 'scans')
                return not detector or (c.detector_seen > t_end and detector_done(
                    det_diag, c.traversal_diag, got, idle=c.detector_idle))
            except ValueError:
                return False
        if not c.spin_until(settled, deadline):
            result.problem = (f'the mapper did not process all fingerprints: mapper {diag}, '
                              f'detector {det_diag}')
            return result
        # Ground-truth messages still in flight (a count short of the visits is reported
        # by the caller, not waited for).
        want_truth = length if length is not None else _int(c.traversal_diag.get('visits'))
        c.spin_until(lambda: len(true_places) >= want_truth,
                     min(deadline, time.monotonic() + 2))
        result.visits = _int(c.traversal_diag.get('visits'))
        # A client that joins now: transient local delivers the map already published.
        maps: list[dict] = []
        c.node.create_subscription(String, 'topological_map',
                                   lambda m: maps.append(json.loads(m.data)), conv.map_qos())
        # A map of every fingerprint processed: both "processed" count since the mapper
        # started (the assignment only those since its last ~/reset).
        want = int(diag['processed'])
        if not c.spin_until(lambda: maps and _int(maps[-1].get('processed')) >= want,
                            min(deadline + 5, time.monotonic() + 10)):
            result.problem = 'no map with every fingerprint arrived on topological_map'
            result.map_data = maps[-1] if maps else None
            return result
        result.map_data = result.online_map_data = maps[-1]
        # the fingerprints of this traversal: those received before a reset are not mapped
        fingerprints[0] = len(maps[-1].get('assignment', []))
        if reinduce:
            # The paper's protocol: Gamma from the whole history, then the history replayed.
            from std_srvs.srv import Trigger  # noqa: PLC0415
            # relative: the mapper of this client's namespace (/mapper in the root one)
            cli = c.node.create_client(Trigger, 'mapper/reinduce')
            if not c.spin_until(cli.service_is_ready, min(deadline, time.monotonic() + 10)):
                result.problem = 'the mapper has no ~/reinduce service'
                return result
            before = maps[-1]['update']
            fut = cli.call_async(Trigger.Request())
            # a refusal (a history shorter than n) publishes no map: no wait for one
            if not c.spin_until(lambda: fut.done() and (not fut.result().success
                                                        or maps[-1]['update'] > before),
                                deadline) or not fut.result().success:
                result.problem = ('~/reinduce failed: '
                                  f'{fut.result().message if fut.done() else "no answer"}')
                return result
            result.map_data = maps[-1]
        result.ok = True
        return result
    finally:
        result.fingerprints = fingerprints[0]
        result.seconds = time.monotonic() - t_start
        result.traversal_diag = dict(c.traversal_diag)
        result.detector_diag = dict(c.detector_diag)
        if own:
            c.close()


def run_pipeline(*, seed: int = 1, length: int = DEMO_LENGTH, kind: str | None = None,
                 mode: str = 'sensors', rate: float | None = None, n: int = 5,
                 particles: int = 10, mapper_seed: int = 0, timeout: float = 120.0,
                 log_dir: str | os.PathLike | None = None,
                 mapper_args: list[str] | None = None,
                 start_delay: float = 1.5, reinduce: bool = False,
                 image_transport: str = 'raw',
                 colour_histogram: str | None = None,
                 environment: str | os.PathLike | None = None,
                 recorded: Any | None = None) -> PipelineResult:
    """Run traversal (+ place_detector) + mapper as processes and fetch the final map.

    The client part (after the traversal has exited) is :func:`run_client`.

    Parameters
    ----------
    seed : int
        Seed of the traversal (walk and database sampling).
    length : int
        Place visits.
    kind : {'sonar', 'colour', 'both'}, optional
        Fingerprint kind (place detector in sensors mode; traversal/bag otherwise), or
        its RGB kind (``sonar_radius``, ``rgb_hist_5x5x5``, ...). Default ``sonar``; with
        an ``environment``, the kind :func:`environment_kind` gives.
    mode : {'sensors', 'fingerprints', 'bag'}
        ``sensors``: traversal publishes scans and panoramas, the place detector makes
        fingerprints. ``fingerprints``: the traversal publishes database fingerprints.
        ``bag``: a bag is synthesised (``topomap_ros.bag.synth_bag``) and replayed.
    rate : float, optional
        Traversal rate (scans/s in sensors mode, visits/s otherwise). Default 200 / 50.
    n, particles, mapper_seed : int
        Mapper parameters (on top of ``config/mapper.yaml``).
    timeout : float
        Seconds for the whole run.
    log_dir : path, optional
        Where the children's output goes (default: a temporary folder, removed on success).
    mapper_args : list of str, optional
        Extra ``--ros-args`` for the mapper (e.g. ``['-p', 'save_on_shutdown:=true']``).
    start_delay : float
        Seconds the traversal waits after its first subscriber appeared, so that every
        reader (mapper, this client's ground-truth subscription) is matched before the
        first visit; raise it on a loaded machine.
    reinduce : bool
        After the online map, call the mapper's ``~/reinduce`` (replay mode over the whole
        history, the paper's protocol) and make its map the result; the online map stays
        in ``PipelineResult.online_map_data``. The mapper's idle re-induction is off
        here (``reinduce_idle`` 0, unless ``mapper_args`` set it), so the online map is
        the filter's whatever the timing.
    image_transport : {'raw', 'compressed'}
        Sensors mode: the panoramas on ``camera/panorama``, or as PNG on
        ``camera/panorama/compressed`` (traversal and place detector alike).
    colour_histogram : {'rgb', 'chromaticity'}, optional
        The colour part of ``kind`` (:func:`fingerprint_kind`, default rgb): the place
        detector's ``colour_histogram`` in sensors mode; the database fingerprints of the
        traversal or the synthesised bag are of the kind it names (``rgb_chroma_5x5x5``).
    environment : path, optional
        An environment file to walk instead of Wean Hall (the traversal's
        ``environment`` in sensors and fingerprints modes; in bag mode the bag is
        synthesised from it): also the ground truth of the result (:func:`ground_truth`).
    recorded : RecordedEnvironment, optional
        The content of ``environment`` when the caller has read it already
        (:func:`~topomap_ros.core.recorded.read_environment`): the file is not read again.

    Returns
    -------
    PipelineResult

    Raises
    ------
    ValueError
        A bad ``image_transport``, ``mode``, or ``kind`` with ``colour_histogram``.
    InputError
        An ``environment`` that cannot be read or does not suit ``mode`` and ``kind``
        (:func:`environment_kind`).
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    t_start = time.monotonic()
    deadline = t_start + timeout
    own_logs = log_dir is None
    logs = Path(tempfile.mkdtemp(prefix='topomap_demo_')) if own_logs else Path(log_dir)
    logs.mkdir(parents=True, exist_ok=True)
    cfg = config_dir()
    if environment is None:
        kind, colour_histogram = kind or 'sonar', colour_histogram or 'rgb'
        label = fingerprint_kind(kind, colour_histogram)        # checks both
        kind_alias = _KIND_ALIAS.get(kind, kind)
        truth = ground_truth()
    else:
        from topomap_ros.core.recorded import read_environment  # noqa: PLC0415
        env = read_environment(environment) if recorded is None else recorded
        label = environment_kind(env, mode, kind, colour_histogram, path=str(environment),
                                 range_max=_range_max(cfg))
        # sensors mode: sonar only (no panoramas); the detector's histogram is unused
        kind_alias, colour_histogram = 'sonar', 'rgb'
        truth = ground_truth(env)
    if rate is None:
        rate = 200.0 if mode == 'sensors' else 50.0
    if image_transport not in ('raw', 'compressed'):
        raise ValueError(f'image_transport must be raw or compressed, got {image_transport!r}')
    if image_transport != 'raw' and mode != 'sensors':
        raise ValueError('image_transport compressed needs sensors mode (the only one with '
                         'panoramas)')
    transport = ['-p', f'image_transport:={image_transport}']

    procs: dict[str, subprocess.Popen] = {}
    files = {}
    # Before any child: every reader of ours is matched when the first visit goes out.
    client = DemoClient(procs=procs)

    def start(name: str, args: list[str]) -> None:
        files[name] = logs / f'{name}.log'
        fh = open(files[name], 'w')  # noqa: SIM115  (closed after the child ends)
        procs[name] = subprocess.Popen([console_script(name), *args], stdout=fh,
                                       stderr=subprocess.STDOUT, env=os.environ.copy())
        fh.close()

    spin_until = client.spin_until

    def not_up(what: str) -> str:
        # a crash, or the demo's --timeout running out: the nodes have all of it to come
        # up (three processes importing numpy, SciPy, OpenCV and rclpy at once took more
        # than a fixed 30 s on one busy core)
        return client.crashed() or f'{what} did not come up within the timeout ({timeout:g} s)'

    result = PipelineResult(ok=False, map_data=None, true_places=client.true_places,
                            fingerprints=0, seconds=0.0, logs=files)
    try:
        # Order matters: no fingerprint and no ground truth may be published before its
        # readers are matched (the topics are volatile). The traversal waits for a
        # subscriber of its main output (sonar/scan: the detector; place_fingerprint: the
        # mapper) and then ``start_delay`` seconds.
        trav = ['--ros-args', '--params-file', str(cfg / 'traversal.yaml'),
                '-p', 'exit_when_done:=true', '-p', 'wait_for_subscribers:=true',
                '-p', f'start_delay:={float(start_delay)}', '-p', 'drain_time:=0.5']
        if mode != 'bag':     # bag mode: the bag is the walk (the node warns of the rest)
            trav += ['-p', f'seed:={seed}', '-p', f'length:={length}',
                     '-p', f'rate:={float(rate)}']
            if environment is not None:
                trav += ['-p', f'environment:={_yaml_text(str(environment))}']
        if mode == 'sensors':
            trav += ['-p', 'mode:=sensors', *transport]
        elif mode == 'fingerprints':
            trav += ['-p', 'mode:=fingerprints', '-p', f'kind:={label}']
        elif mode == 'bag':
            from topomap_ros.bag import synth_bag  # noqa: PLC0415
            bag = _fresh(logs / 'walk_bag')      # a bag of an earlier run is kept
            synth_bag(bag, length=length, kind=label, seed=seed, period=1.0 / rate,
                      environment=None if environment is None else env)
            trav += ['-p', 'mode:=bag', '-p', f'bag_path:={bag}', '-p', 'playback_rate:=1.0']
        else:
            raise ValueError(f'mode must be sensors, fingerprints or bag, got {mode!r}')
        mapper_cmd = ['--ros-args', '--params-file', str(cfg / 'mapper.yaml'),
                      '-p', f'n:={n}', '-p', f'particles:={particles}',
                      '-p', f'seed:={mapper_seed}', '-p', 'diagnostics_period:=0.2',
                      # the online map stays the online filter's (no idle or periodic
                      # re-induction): which map a client sees must not depend on how
                      # long it waited
                      '-p', 'reinduce_idle:=0.0', '-p', 'reinduce_every:=0',
                      *(mapper_args or [])]

        if mode == 'sensors':
            # detector -> mapper first (checked from the mapper's side), then the walk.
            start('mapper', mapper_cmd)
            start('place_detector', ['--ros-args', '--params-file',
                                     str(cfg / 'place_detector.yaml'),
                                     '-p', f'kind:={kind_alias}',
                                     '-p', f'colour_histogram:={colour_histogram}',
                                     *transport])
            if not spin_until(lambda: client.mapper_up() and client.mapper_diag.get(
                    'fingerprint_publishers', '0') not in ('0', ''), deadline):
                result.problem = not_up('the mapper and the place detector')
                return result
            start('traversal', trav)
            if not spin_until(client.traversal_up, deadline):
                result.problem = not_up('the traversal')
                return result
        else:
            # the traversal waits for the mapper: start it first, match our ground-truth
            # reader, then start the mapper.
            start('traversal', trav)
            if not spin_until(client.traversal_up, deadline):
                result.problem = not_up('the traversal')
                return result
            start('mapper', mapper_cmd)
            if not spin_until(client.mapper_up, deadline):
                result.problem = not_up('the mapper')
                return result

        def traversal_exited() -> bool:
            return procs['traversal'].poll() is not None

        if not spin_until(traversal_exited, deadline):
            result.problem = client.crashed() or 'the traversal did not finish in time'
            return result
        if procs['traversal'].returncode != 0:
            result.problem = f'traversal exited with {procs["traversal"].returncode}'
            return result
        # The traversal has exited (checked above): the client part starts right away.
        result = run_client(client, timeout=deadline - time.monotonic(), reinduce=reinduce,
                            length=length, mode=mode, traversal_done=lambda: True)
        result.logs = files
        if mode == 'bag':
            # The bag holds the ground truth itself: exact, whatever was missed live.
            from topomap_ros.bag import TRUE_PLACE_TOPIC, read_bag  # noqa: PLC0415
            result.true_places[:] = _bag_true_places(bag, TRUE_PLACE_TOPIC, read_bag)
            result.visits = len(result.true_places)
        return result
    finally:
        _stop(procs)
        result.truth_name, result.truth_graph = truth
        result.returncodes = {k: p.returncode for k, p in procs.items()}
        result.seconds = time.monotonic() - t_start
        client.close()
        if not result.ok:
            for name, path in files.items():
                result.problem += f'\n--- {name} ({path}):\n{_tail(path)}'
        elif own_logs:
            shutil.rmtree(logs, ignore_errors=True)


def _bag_true_places(bag: Path, topic: str, read_bag) -> list[int]:
    from rclpy.serialization import deserialize_message  # noqa: PLC0415
    from std_msgs.msg import Int32  # noqa: PLC0415
    return [int(deserialize_message(m.data, Int32).data)
            for m in read_bag(bag, topics=['/' + topic])]


def _num(x) -> str:
    return 'n/a' if x is None else f'{x:.3f}'


def _describe(res: PipelineResult) -> str:
    G = res.graph
    data = res.map_data
    how = 're-induced' if res.online_map_data is not res.map_data else 'online'
    lines = [f'{how} map: {map_size(G.number_of_nodes(), G.number_of_edges())} '
             f'(n = {data.get("n")}, kind {data.get("kind")}, '
             f'{plural(len(data["assignment"]), "fingerprint")}, '
             f'weight {_num(data.get("weight"))}, '
             f'consistency {_num(data.get("consistency"))})']
    from topomap_ros.nodes.markers import label_summary  # noqa: PLC0415
    # the place each vertex is matched to, as the accuracy and the picture have it
    # ("-": none, e.g. the second half of a split place)
    matching = res.matching
    for v in sorted(G.nodes):
        place = '' if matching is None else f'place {matching.get(v, "-"):>2}   '
        lines.append(f'  vertex {v:>3}: {label_summary(G.nodes[v]["label"]):>22}   '
                     f'visits {data["assignment"].count(v):>3}   {place}'
                     f'neighbours {sorted(G[v])}')
    lines.append('  edges: ' + ' '.join(f'{u}-{v}' for u, v in sorted(
        tuple(sorted(e)) for e in G.edges)))
    T = res.truth
    lines.append(f'ground truth (visited part of {res.truth_name}): '
                 f'{floor_size(T.number_of_nodes(), T.number_of_edges())}')
    lines.append(f'isomorphic to the ground truth: {"yes" if res.isomorphic else "no"}')
    lines.append(f'partition accuracy: {res.accuracy:.3f}')
    if res.online_map_data is not None and res.online_map_data is not res.map_data:
        on = res.online_map_data
        lines.append(f'(online map before ~/reinduce: '
                     f'{map_size(len(on["nodes"]), len(on["edges"]))}, isomorphic '
                     f'{"yes" if res.online_isomorphic else "no"}, partition accuracy '
                     f'{res.online_accuracy:.3f})')
    if not res.truth_complete:
        lines.append(f'WARNING: ground truth of only {len(res.true_places)} of '
                     f'{plural(res.visits, "visit")} arrived (raise the traversal start '
                     f'delay); isomorphism and accuracy above are not meaningful')
    lines.append(f'fingerprints: {res.fingerprints} for '
                 f'{plural(res.visits if res.visits >= 0 else len(res.true_places), "visit")} '
                 f'({"one per visit" if res.one_per_visit else "NOT one per visit"})')
    if not res.one_per_visit and res.detector_diag:
        lines.append('  ' + detector_counts(res))
    return '\n'.join(lines)


def detector_counts(res: PipelineResult) -> str:
    """Where visits went missing: the traversal's and the detector's counts and problems."""
    t, d = res.traversal_diag, res.detector_diag
    scans = (traversal_sent(t, 'scans') if any(k in t for k in _SENT_KEYS['scans'])
             else '?')                                  # simulated or replayed
    parts = [f'traversal published {plural(scans, "scan")}',
             f'detector received {plural(d.get("scans_received", "?"), "scan")} and '
             f'{plural(d.get("images_received", "?"), "image")}',
             f'detected {plural(d.get("visits_detected", "?"), "visit")}',
             f'published {plural(d.get("fingerprints_published", "?"), "fingerprint")}']
    problems = [f'{k.removeprefix("problem/")} {v}' for k, v in sorted(d.items())
                if k.startswith('problem/')]
    return '; '.join(parts) + f'; problems: {", ".join(problems) if problems else "none"}'


def _parser() -> argparse.ArgumentParser:
    ap = one_line_parser(PROG)(
        prog='python -m topomap_ros.demo', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    # checked here, before any node starts (a NaN rate failed after 7 s of start-up)
    ap.add_argument('--seed', type=seed_arg, default=1, help='traversal seed (default 1)')
    ap.add_argument('--length', type=length_arg, default=DEMO_LENGTH,
                    help=f'place visits (default {DEMO_LENGTH}; the paper\'s experiments: 100)')
    ap.add_argument('--kind', choices=('sonar', 'colour', 'both'), default=None,
                    help='fingerprint kind (default both: sonar radius + colour histogram; '
                         'with --environment sonar in sensors mode, the file\'s kind in '
                         'fingerprints and bag modes)')
    ap.add_argument('--colour-histogram', choices=('rgb', 'chromaticity'), default=None,
                    help='colour part of the kind: rgb (default, rgb_hist_5x5x5) or '
                         'chromaticity (rgb_chroma_5x5x5, R, G, B / their sum: not moved '
                         'by the exposure); the detector\'s histogram in sensors mode, the '
                         'database kind in fingerprints and bag modes')
    ap.add_argument('--mode', choices=('sensors', 'fingerprints', 'bag'), default='sensors')
    ap.add_argument('--environment', default=None, metavar='FILE',
                    help='an environment file (topomap environment; README "File '
                         'formats") to walk instead of the embedded Wean Hall database, and '
                         'the ground truth of the report; sensors mode: sonar only; '
                         'fingerprints and bag modes: the file\'s kind')
    ap.add_argument('--image-transport', choices=('raw', 'compressed'), default='raw',
                    help='sensors mode: panoramas raw (default) or as PNG on '
                         'camera/panorama/compressed, which the detector decodes')
    # the traversal node's range: past it the node would refuse the rate after start-up
    ap.add_argument('--rate', type=float_arg(lambda r: MIN_RATE <= r <= MAX_RATE,
                                             f'a rate in [{MIN_RATE:g}, {MAX_RATE:g}]'),
                    default=None,
                    help='traversal rate: scans/s (sensors, default 200) or visits/s (50)')
    ap.add_argument('--n', type=odd_arg, default=5, help='gram length (default 5)')
    ap.add_argument('--particles', type=particles_arg, default=10, help='particles (default 10)')
    ap.add_argument('--timeout', type=positive_arg, default=180.0, help='seconds (default 180)')
    ap.add_argument('--online', action='store_true',
                    help='show the online map as is (default: after the traversal, '
                         'call ~/reinduce, the paper\'s replay over the whole history)')
    ap.add_argument('--out', default='out/demo_map.png', type=picture_arg,
                    help='picture of the map (.png, .svg or .pdf)')
    ap.add_argument('--logs', default=None, help='folder for the child processes\' logs')
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the demo; exit code 0 when a map was received."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.image_transport != 'raw' and args.mode != 'sensors':
        parser.error(f'--image-transport {args.image_transport} needs --mode sensors (the '
                     f'only one with panoramas)')
    if args.colour_histogram not in (None, 'rgb') and args.kind == 'sonar':
        parser.error(f'--colour-histogram {args.colour_histogram} needs --kind colour or '
                     f'both (sonar fingerprints have no colour)')
    recorded = None
    if args.environment is None:
        args.kind, args.colour_histogram = args.kind or 'both', args.colour_histogram or 'rgb'
        label = fingerprint_kind(args.kind, args.colour_histogram)
    else:
        checked = _check_environment(args)
        if checked is None:
            return 2
        label, recorded = checked
    if not _check_out(args.out, PROG):
        return 2
    if args.logs is not None and not _check_logs(args.logs):
        return 2
    where = '' if args.environment is None else f', environment {args.environment}'
    print(f'{PROG}: traversal seed {args.seed}, {plural(args.length, "visit")}, mode '
          f'{args.mode}{where}, kind {label}; mapper n={args.n}, '
          f'{plural(args.particles, "particle")} ...',
          flush=True)
    try:
        # SIGTERM too: dying without run_pipeline's finally would orphan the nodes
        with sigterm_interrupts():
            res = run_pipeline(seed=args.seed, length=args.length, kind=args.kind,
                               mode=args.mode, rate=args.rate, n=args.n,
                               particles=args.particles, timeout=args.timeout,
                               log_dir=args.logs, reinduce=not args.online,
                               image_transport=args.image_transport,
                               colour_histogram=args.colour_histogram,
                               environment=args.environment, recorded=recorded)
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted', file=sys.stderr)
        return 130
    if not res.ok:
        print(f'{PROG}: FAILED after {res.seconds:.1f} s: {res.problem}', file=sys.stderr)
        return 1
    png = _report(res, args.out, f'induced map (seed {args.seed}, '
                                 f'{_KIND_ALIAS.get(label, label)})', PROG)
    if png is None:
        return 2
    print(f'picture: {png}')
    print(f'done in {res.seconds:.1f} s')
    return 0


def _error(prog: str, message: str) -> None:
    """One error line on stderr, ``<prog>: error: <message>``, as the usage errors are."""
    print(f'{prog}: error: {message}', file=sys.stderr)


def _check_environment(args: argparse.Namespace) -> tuple[str, Any] | None:
    """The fingerprint kind of the demo on ``args.environment`` and the file's content (read
    once: the run is given it), or None after one error line: a file that cannot be read
    (the reader's own message) or that does not suit ``--mode`` and ``--kind``
    (:func:`environment_kind`)."""
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    from topomap_ros.core.recorded import read_environment  # noqa: PLC0415
    path = args.environment
    if not path.strip():        # --environment "$F" with F unset: not Wean Hall silently
        _error(PROG, '--environment is empty; name the environment file')
        return None
    if args.image_transport != 'raw':
        _error(PROG, f'--image-transport {args.image_transport} needs panoramas; sensors '
                     f'mode on an environment file publishes none')
        return None
    try:
        env = read_environment(path)
    except InputError as err:               # the message names the file
        _error(PROG, f'--environment {err}')
        return None
    try:
        return environment_kind(env, args.mode, args.kind, args.colour_histogram, path=path,
                                range_max=_range_max(config_dir())), env
    except InputError as err:
        _error(PROG, str(err))
        return None


def _check_logs(logs: str) -> bool:
    """Whether ``logs`` is (or can be made) a writable folder (else one error line)."""
    if not logs.strip():    # --logs "$DIR" with DIR unset: the logs went into the cwd
        _error(PROG, '--logs is empty; name a folder (. is the current one)')
        return False
    try:
        writable_dir(logs)
    except OSError as err:
        _error(PROG, f'cannot use --logs {logs}: {err.strerror or err}')
        return False
    return True


def _fresh(path: Path) -> Path:
    """``path``, or ``path-2``, ``path-3``, ... : the first name not taken."""
    out, i = path, 1
    while out.exists() or out.is_symlink():
        i += 1
        out = path.with_name(f'{path.name}-{i}')
    return out


def _check_out(out: str, prog: str) -> bool:
    """Whether the picture ``out`` can be written (else one error line), before any node starts.

    Its folder is created now, as :func:`~topomap_ros.draw.draw_map` would at the end.
    """
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    from topomap_ros.core.mapio import replace_target  # noqa: PLC0415
    from topomap_ros.draw import picture_format  # noqa: PLC0415
    if not out.strip():
        _error(prog, '--out is empty; name the PNG file')
        return False
    p = Path(out)
    try:
        if p.is_dir():
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR))
        writable_dir(p.parent)
        if p.exists() and not os.access(p, os.W_OK):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))
        # a FIFO or a device: draw_map refuses it, and only after the whole run
        replace_target(p, name=out)
        picture_format(p)                   # likewise a .jpg
    except (InputError, OSError) as err:
        _cannot_write(prog, out, err)
        return False
    return True


def _cannot_write(prog: str, out: str, err: Exception) -> None:
    """The one error line for a picture that cannot be written (an InputError names
    the path itself)."""
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    what = err if isinstance(err, InputError) else f'{out}: {err.strerror or err}'
    _error(prog, f'cannot write {what}')


def _report(res: PipelineResult, out: str, title: str, prog: str) -> Path | None:
    """Print the map report and write its PNG; None (after one error line) if unwritable."""
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    from topomap_ros.draw import draw_map  # noqa: PLC0415
    print(_describe(res))
    try:
        return draw_map(res.graph, out, current_place=res.map_data.get('current_place'),
                        ground_truth=res.truth, matching=res.matching, title=title)
    except (InputError, OSError) as err:    # InputError: a FIFO or device meanwhile
        _cannot_write(prog, out, err)
        return None


def _client_parser() -> argparse.ArgumentParser:
    ap = one_line_parser('demo_client')(
        prog='demo_client', description=(
            'The client half of the demo: against running traversal, place_detector and '
            'mapper nodes, wait for the end of the traversal, fetch the map from '
            'topological_map, call ~/reinduce, print the report and write a PNG. '
            'ROS arguments (--ros-args ...) may follow.'))
    ap.add_argument('--seed', type=seed_arg, default=None,
                    help="the traversal's seed, shown in the report and the picture title")
    ap.add_argument('--length', type=length_arg, default=None,
                    help="place visits to expect (default: the traversal's own count)")
    ap.add_argument('--kind', choices=('sonar', 'colour', 'both'), default=None,
                    help="fingerprint kind shown in the picture title (default: the map's)")
    ap.add_argument('--environment', default='', metavar='FILE',
                    help="the traversal's environment file, the report's ground truth "
                         "(default '': the embedded Wean Hall database, as the traversal's "
                         "parameter)")
    ap.add_argument('--timeout', type=positive_arg, default=180.0,
                    help='seconds to wait for the nodes, the traversal and the map '
                         '(default 180)')
    ap.add_argument('--online', action='store_true',
                    help='show the online map as is (default: call ~/reinduce)')
    ap.add_argument('--out', default='out/demo_map.png', type=picture_arg,
                    help='picture of the map (.png, .svg or .pdf)')
    return ap


def client_main(argv: list[str] | None = None) -> int:
    """Console script ``demo_client``: the demo's report from nodes already running.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``); a ``--ros-args``
        part (remappings, as appended by ``launch``) is passed to rclpy.

    Returns
    -------
    int
        0 when the map was received and reported, 1 when none came in time, 2 for bad
        arguments, 130 when interrupted.
    """
    from topomap_ros.core.errors import InputError  # noqa: PLC0415

    full = ['demo_client', *(sys.argv[1:] if argv is None else argv)]
    try:
        own = split_ros_args(full)[1:]
    except InputError as err:
        hint = (' (own options go before --ros-args, or after a closing --)'
                if str(err).startswith('unknown') else '')
        _error('demo_client', f'{err}{hint}')
        return 2
    args = _client_parser().parse_args(own)
    if not _check_out(args.out, 'demo_client'):
        return 2
    try:
        # '' as the traversal's parameter has it (the launch file passes it through)
        truth = ground_truth(args.environment or None)
    except InputError as err:
        _error('demo_client', f'--environment {err}')
        return 2
    shown = ', '.join(x for x in (
        f'seed {args.seed}' if args.seed is not None else '',
        plural(args.length, 'visit') if args.length is not None else '',
        f'kind {args.kind}' if args.kind else '') if x)
    print(f'demo_client: waiting for traversal and mapper{f" ({shown})" if shown else ""}, '
          f'then {"the online map" if args.online else "~/reinduce"} ...', flush=True)
    # Also SIGINT: a shell starting us in the background leaves it ignored, and launch
    # stops its processes with SIGINT (then SIGTERM), as rclpy's nodes expect.
    signal.signal(signal.SIGINT, raise_interrupt)
    signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        res = run_client(timeout=args.timeout, reinduce=not args.online, length=args.length,
                         args=full)
        res.truth_name, res.truth_graph = truth
        if not res.ok:
            print(f'demo_client: FAILED after {res.seconds:.1f} s: {res.problem}',
                  file=sys.stderr)
            return 1
        kind = args.kind or _KIND_ALIAS.get(res.map_data.get('kind'), res.map_data.get('kind'))
        title = 'induced map (' + ', '.join(
            ([f'seed {args.seed}'] if args.seed is not None else []) + [str(kind)]) + ')'
        png = _report(res, args.out, title, 'demo_client')
        if png is None:
            return 2
        print(f'picture: {png.resolve()}')
        print(f'done in {res.seconds:.1f} s', flush=True)
        return 0
    except KeyboardInterrupt:
        print('demo_client: interrupted', file=sys.stderr)
        return 130

