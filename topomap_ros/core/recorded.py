"""Recorded environments: a ground-truth graph and fingerprint recordings per place.

The particle-filter experiments simulate traversals the way the paper does (section
5.2.2): a random walk on the ground-truth graph, and at every visit a random recording
of the place the robot is at. :class:`RecordedEnvironment` is what they need for that;
:func:`topomap_ros.core.wean_hall.environment` is the embedded Wean Hall database as one,
:func:`read_environment` reads a building of one's own from an *environment file*: a map
JSON file (node-link data with ``"edges"``, as :func:`~topomap_ros.core.mapio.read_map_json`
reads) with two more top-level keys::

    {"nodes": [{"id": 0, "label": "A"}, {"id": 1, "label": "B"}, ...],
     "edges": [{"source": 0, "target": 1}, ...],
     "kind": "sonar_radius",
     "recordings": {"0": [[1.21], [1.18], ...], "1": [[2.03], ...], ...}}

``"kind"``
    What a recording is: a fingerprint kind (``'sonar_radius'``, ``'rgb_hist_NxNxN'``,
    ``'rgb_channels_3xN'``, parts joined by ``'+'``) or ``'vector'`` (plain vectors of
    any length D, max-abs distance, typical within-place spread 1; ``'vector_D'``, as
    the experiments report it, also checks D). Every row is checked
    as that kind, with the checks ``topomap induce --fingerprints`` applies
    (:meth:`~topomap_ros.core.fingerprints.FingerprintSpace.validate`).
``"recordings"``
    Place id (the node id as text: ``"3"`` for node 3) -> list of at least one row of
    D numbers. A fused kind's rows hold every part, recorded together. A fused kind
    recorded apart (Wean Hall: sonar radii and panoramas) has a list of such objects,
    one per part in the order of the kind name; a visit draws one row of each.

:func:`write_environment` writes one (``topomap environment`` the Wean Hall database),
with the edges in an order that gives every place its neighbours in graph order: a
traversal draws from them in that order. The file is a map: ``topomap grams --graph``
and ``topomap isomorphic`` read it. Node
ids are integers or strings; the graph must be connected, with at least one edge and
no self-loop (a traversal moves to a neighbour at every step), and every place needs
recordings. The node labels are the discrete labels of the label-noise-free sanity run
(``pf-ablations --variants discrete``) when they are all strings or integers.
"""

from __future__ import annotations

import re
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core._args import make_rng
from topomap_ros.core.errors import InputError

__all__ = ['RecordedEnvironment', 'read_environment', 'write_environment', 'VECTOR_KIND']

#: The ``"kind"`` of plain vectors (a :class:`~topomap_ros.core.particle_filter.VectorSpace`).
VECTOR_KIND = 'vector'


def _space(kind: str, dim: int) -> Any:
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    from topomap_ros.core.particle_filter import VectorSpace  # noqa: PLC0415
    if kind == VECTOR_KIND:
        return VectorSpace(dim)
    m = re.fullmatch(r'vector_([1-9][0-9]{0,8})', kind)
    if m:               # the kind experiments report for plain vectors, rows checked by D
        return VectorSpace(int(m.group(1)))
    return FingerprintSpace(kind)


@dataclass(frozen=True, eq=False)
class RecordedEnvironment:
    """A ground-truth graph with fingerprint recordings per place.

    Parameters
    ----------
    name : str
        Shown in experiment outputs (``'Wean Hall'``, or the file name).
    graph : networkx.Graph
        The ground truth; its nodes are the places.
    space : FingerprintSpace or VectorSpace
        The kind of the recordings (``space.kind``, ``space.dim``).
    parts : tuple of dict
        Recordings drawn independently at a visit, in the order of their columns: each
        maps every place to a float64 array (k >= 1, D_i), the D_i summing to D. One
        part when the recordings hold whole fingerprints (an environment file); the
        Wean Hall database records sonar and panoramas apart, so a fused kind there
        has two.
    labels : dict or None
        Discrete label of every place (the sanity run with discrete labels), or None.

    Raises
    ------
    InputError
        A part that does not cover every place of the graph with at least one row, or
        parts whose widths do not add up to ``space.dim``.
    """

    name: str
    graph: nx.Graph
    space: Any
    # Any keys: Mapping is invariant in them, and a graph's nodes may be of any one type
    parts: tuple[Mapping[Any, np.ndarray], ...]
    labels: Mapping[Any, Hashable] | None = None
    _index: dict[Hashable, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        places = list(self.graph.nodes)
        width = 0
        for part in self.parts:
            if set(part) != set(places) or any(len(part[p]) == 0 for p in places):
                raise InputError(f'{self.name}: the recordings must cover every place')
            width += int(np.shape(part[places[0]])[1])
        if width != self.space.dim:
            raise InputError(f'{self.name}: recordings of {width} values, {self.space.kind} '
                             f'has {self.space.dim}')
        object.__setattr__(self, '_index', {p: i for i, p in enumerate(places)})

    @property
    def kind(self) -> str:
        """The fingerprint kind of the recordings (``space.kind``)."""
        return str(self.space.kind)

    def database(self) -> dict[Hashable, np.ndarray]:
        """Every fingerprint a visit can give: ``{place: array (k, D)}``, in graph order.

        With several parts, every combination of one recording of each part (parts in
        column order), as :func:`topomap_ros.core.wean_hall.database`.

        Returns
        -------
        dict
            Place -> fresh float64 array (k, D).
        """
        out = {}
        for p in self.graph.nodes:
            rows = np.asarray(self.parts[0][p], dtype=np.float64)
            for other in self.parts[1:]:
                o = other[p]
                rows = np.concatenate([np.repeat(rows, len(o), axis=0),
                                       np.tile(o, (len(rows), 1))], axis=1)
            out[p] = rows.copy()
        return out

    def part_recordings(self, part: str) -> dict[Hashable, np.ndarray] | None:
        """The recordings of one part of a fused kind (its columns), or None.

        A simulated sensor needs its own reading of every recording: the sonar radius
        of ``sonar_radius+rgb_hist_5x5x5`` rows, say.

        Parameters
        ----------
        part : str
            A part kind, e.g. ``'sonar_radius'``.

        Returns
        -------
        dict or None
            Place -> fresh float64 array (k, D_part), in graph order: every recorded row's
            columns of ``part`` (of every combination when two recorded parts share
            them); None when the kind has no such part (plain vectors have none).
        """
        slices = self.space.slices() if hasattr(self.space, 'slices') else {}
        sl = slices.get(part)
        if sl is None:
            return None
        places = list(self.graph.nodes)
        col = 0
        for rec in self.parts:
            width = int(np.shape(rec[places[0]])[1])
            if col <= sl.start and sl.stop <= col + width:
                return {p: np.array(np.asarray(rec[p])[:, sl.start - col:sl.stop - col],
                                    dtype=np.float64) for p in places}
            col += width
        return {p: rows[:, sl].copy() for p, rows in self.database().items()}

    def sample(self, walk: Sequence[Hashable], *,
               seed: int | np.random.Generator | None = None) -> np.ndarray:
        """Fingerprint history of a walk: a random recording of each part per visit.

        The paper's simulation of traversals (section 5.2.2).

        Parameters
        ----------
        walk : sequence of place ids
            Places in visiting order, e.g. from
            :func:`~topomap_ros.core.environments.random_traversal` on ``graph``.
        seed : int, numpy.random.Generator or None
            Randomness: one uniform draw per visit and part.

        Returns
        -------
        numpy.ndarray
            float64 array (T, D).

        Raises
        ------
        InputError
            An empty walk or a place that is not a node of the graph.
        """
        walk = list(walk)
        if not walk:
            raise InputError('walk is empty')
        try:
            idx = np.array([self._index[p] for p in walk], dtype=np.int64)
        except (KeyError, TypeError):
            bad = [p for p in walk if not isinstance(p, Hashable) or p not in self._index]
            raise InputError(f'walk visits places not in {self.name}: {bad[:5]!r}') from None
        rng = make_rng(seed)
        places = list(self.graph.nodes)
        out = np.empty((len(walk), self.space.dim), dtype=np.float64)
        col = 0
        for part in self.parts:
            width = int(np.shape(part[places[0]])[1])
            counts = np.array([len(part[p]) for p in places])
            picks = np.floor(rng.random(len(idx)) * counts[idx]).astype(np.int64)
            for i in np.unique(idx):
                mask = idx == i
                out[mask, col:col + width] = np.asarray(part[places[i]])[picks[mask]]
            col += width
        return out


def _id_text(node: Any) -> str:
    return node if isinstance(node, str) else str(node)


def _part_kinds(kind: str) -> tuple[str, ...]:
    """The kinds of the parts of ``kind`` (plain vectors: one)."""
    if kind == VECTOR_KIND or re.fullmatch(r'vector_[0-9]+', kind):
        return (kind,)
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    return tuple(FingerprintSpace(kind).parts)


def _read_part(src: str, part: str, G: nx.Graph, texts: Mapping[str, Any], kind: str,
               recs: Mapping[str, Any]) -> dict[Hashable, np.ndarray]:
    """The recordings of one part (``part``: how messages name it, '' for the only one)."""
    from topomap_ros.core import mapio  # noqa: PLC0415
    unknown = [key for key in recs if key not in texts]
    if unknown:
        raise InputError(f'{src}:{part} recordings of places not in the graph: '
                         f'{", ".join(map(repr, unknown[:5]))}'
                         + (f' and {len(unknown) - 5} more' if len(unknown) > 5 else ''))
    missing = [v for v in G if _id_text(v) not in recs or recs[_id_text(v)] == []]
    if missing:
        raise InputError(f'{src}:{part} places without recordings: '
                         f'{", ".join(map(repr, missing[:5]))}'
                         + (f' and {len(missing) - 5} more' if len(missing) > 5 else ''))
    rows = {}
    for v in G:
        where = f'{src}:{part} place {_id_text(v)!r}'
        r = recs[_id_text(v)]
        if not isinstance(r, list):
            raise InputError(f'{where}: recordings must be a list of rows')
        rows[v] = mapio.rows_array(r, where, 'recording')
    dim = rows[next(iter(G))].shape[1]
    try:
        space = _space(kind, max(dim, 1))
    except InputError as exc:
        raise InputError(f'{src}: "kind": {exc}') from None
    for v, arr in rows.items():
        try:
            rows[v] = space.validate(arr)
        except InputError as exc:
            raise InputError(f'{src}:{part} place {_id_text(v)!r}: recordings are read as '
                             f'{space.kind}: {exc}') from None
        rows[v].setflags(write=False)
    return rows


def read_environment(path: str | Path) -> RecordedEnvironment:
    """Read an environment file (module docstring): ground-truth map and recordings.

    Parameters
    ----------
    path : str or os.PathLike
        The file (map JSON with ``"kind"`` and ``"recordings"``).

    Returns
    -------
    RecordedEnvironment
        Named by the file name; one part (whole fingerprints), or one per part of the
        kind when ``"recordings"`` is a list; the node labels as discrete labels if
        they are all strings or integers (else None). Nodes and every node's
        neighbours are in file order (a traversal draws from them in that order).

    Raises
    ------
    InputError
        With a one-line message naming the file: a ``.graphml`` name; anything
        :func:`~topomap_ros.core.mapio.read_map_json` refuses; a node id that is not an
        integer or string, or two with the same text; a graph with fewer than two
        places, a self-loop or more than one component; a missing or unknown
        ``"kind"``; ``"recordings"`` not an object, nor a list of one object per part
        of the kind; recordings of places not in the
        graph, places without recordings; rows that are not lists of numbers, of the
        wrong length, of different lengths, or values the kind cannot have.
    """
    from topomap_ros.core import mapio  # noqa: PLC0415
    src = str(path)
    if src.lower().endswith('.graphml'):      # which every map reader but this one takes
        raise InputError(f'{src}: an environment file is map JSON with "kind" and '
                         f'"recordings", which GraphML does not hold')
    G, meta = mapio.read_map_json(path)
    for v in G:
        if isinstance(v, bool) or not isinstance(v, (int, str)):
            raise InputError(f'{src}: node id {v!r} is not an integer or a string (the '
                             f'recordings name places by id)')
    texts: dict[str, Any] = {}
    for v in G:
        if _id_text(v) in texts:
            raise InputError(f'{src}: node ids {texts[_id_text(v)]!r} and {v!r} have the '
                             f'same text; the recordings could not tell them apart')
        texts[_id_text(v)] = v
    if G.number_of_nodes() < 2:
        raise InputError(f'{src}: the graph has {G.number_of_nodes()} place(s); a traversal '
                         f'needs at least two connected by an edge')
    loops = list(nx.nodes_with_selfloops(G))
    if loops:
        raise InputError(f'{src}: place {loops[0]!r} has an edge to itself; a traversal '
                         f'moves to another place at every step')
    if not nx.is_connected(G):
        k = nx.number_connected_components(G)
        raise InputError(f'{src}: the graph has {k} components; a traversal could not '
                         f'reach every place (it must be connected)')
    if 'kind' not in meta or 'recordings' not in meta:     # a map, e.g. a ground truth
        lacks = ' and '.join(f'"{k}"' for k in ('kind', 'recordings') if k not in meta)
        raise InputError(f'{src}: no {lacks}: an environment file is a map JSON with a '
                         f'"kind" and the "recordings" of every place (README, "File '
                         f'formats"; topomap environment writes one)')
    kind = meta.get('kind')
    if not isinstance(kind, str):
        raise InputError(f'{src}: expected "kind" (a fingerprint kind such as '
                         f'"sonar_radius", or "{VECTOR_KIND}"), got {kind!r}')
    recs = meta.get('recordings')
    if isinstance(recs, list):                 # one object per part of a fused kind
        try:
            part_kinds = _part_kinds(kind)
        except InputError as exc:
            raise InputError(f'{src}: "kind": {exc}') from None
        if len(recs) != len(part_kinds) or not all(isinstance(r, dict) for r in recs):
            raise InputError(f'{src}: "recordings" is a list, so it must hold one object '
                             f'of place id -> list of rows per part of {kind} '
                             f'({len(part_kinds)}: {", ".join(part_kinds)}), in that order')
        parts = tuple(_read_part(src, f' part {i} ({k})', G, texts, k, r)
                      for i, (k, r) in enumerate(zip(part_kinds, recs)))
        dim = sum(next(iter(part.values())).shape[1] for part in parts)
    elif isinstance(recs, dict):
        parts = (_read_part(src, '', G, texts, kind, recs),)
        dim = next(iter(parts[0].values())).shape[1]
    else:
        raise InputError(f'{src}: expected "recordings", an object of place id -> list of '
                         f'rows')
    try:
        space = _space(kind, max(dim, 1))
    except InputError as exc:
        raise InputError(f'{src}: "kind": {exc}') from None
    labels = {v: G.nodes[v]['label'] for v in G}
    discrete = all(isinstance(x, (str, int)) and not isinstance(x, bool)
                   for x in labels.values())
    return RecordedEnvironment(Path(path).name, G, space, parts, labels if discrete else None)


def write_environment(env: RecordedEnvironment, path: str | Path) -> Path:
    """Write an environment file that :func:`read_environment` reads back as ``env``.

    The graph's nodes go in graph order and its edges in an order that gives every
    place its neighbours in graph order again, so a traversal with a given seed visits
    the same places on the file as on ``env``. The recordings go in order, one object
    per part when ``env`` has several (the embedded Wean Hall database records sonar and
    panoramas apart), so a visit draws the same recordings too. Node labels are the
    discrete labels ``env.labels``; without them the graph's labels if they are not
    strings or integers (which would read back as discrete labels), else the mean
    recording of each place.

    Parameters
    ----------
    env : RecordedEnvironment
        The environment; node ids integers or strings of distinct text.
    path : str or os.PathLike
        The file to write (map JSON); its folder must exist. An existing file is
        replaced, only once the new content is complete.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        An ``env`` that is no RecordedEnvironment, a node id :func:`read_environment`
        would refuse, a graph attribute map JSON
        cannot hold, a missing folder or a file that cannot be written (nothing is
        written then).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from topomap_ros.core import wean_hall
    >>> env = wean_hall.environment('sonar_radius')
    >>> path = pathlib.Path(tempfile.mkdtemp()) / 'wean_sonar.json'
    >>> back = read_environment(write_environment(env, path))
    >>> back.kind, list(back.graph.adj[3]) == list(env.graph.adj[3])
    ('sonar_radius', True)
    """
    from topomap_ros.core import mapio  # noqa: PLC0415
    if not isinstance(env, RecordedEnvironment):
        raise InputError(f'env must be a RecordedEnvironment, got {type(env).__name__}')
    G = env.graph
    texts: dict[str, Any] = {}
    for v in G:
        if isinstance(v, bool) or not isinstance(v, (int, str)):
            raise InputError(f'{env.name}: node id {v!r} is not an integer or a string (an '
                             f'environment file names places by id)')
        if _id_text(v) in texts:
            raise InputError(f'{env.name}: node ids {texts[_id_text(v)]!r} and {v!r} have '
                             f'the same text; the recordings could not tell them apart')
        texts[_id_text(v)] = v
    H: nx.Graph = nx.Graph()
    H.graph.update(G.graph)
    for v, attrs in G.nodes(data=True):
        H.add_node(v, **{**attrs, 'label': _file_label(env, v, attrs.get('label'))})
    # G.copy() or add_edges_from(G.edges) would give the neighbours in another order
    H.add_edges_from(mapio._adjacency_ordered_edges(G))
    parts = [{_id_text(v): np.asarray(part[v], dtype=np.float64) for v in G}
             for part in env.parts]
    recordings = parts[0] if len(parts) == 1 else parts
    return mapio.write_map_json(path, H, extra={'kind': env.kind, 'recordings': recordings})


def _file_label(env: RecordedEnvironment, v: Hashable, label: Any) -> Any:
    """The node label an environment file holds for place ``v`` (see write_environment)."""
    if env.labels is not None:
        return env.labels[v]
    if label is not None and not isinstance(label, (str, int, np.integer)):
        return label
    # the mean of each part: the mean of every combination of them
    return np.concatenate([np.asarray(part[v], dtype=np.float64).mean(axis=0)
                           for part in env.parts])
