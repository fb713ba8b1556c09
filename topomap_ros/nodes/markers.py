"""``topological_map/markers``: a visualization_msgs/MarkerArray of a topological map.

A topological map has no coordinates, so the vertices are laid out in the plane by
:class:`topomap_ros.core.layout.Layout` (positions of existing vertices do not move when
the map grows). The array holds, in this order:

* one ``DELETEALL`` marker (so vertices that left the map vanish in RViz; its ``text``
  is the caller's ``tag``),
* namespace ``places``: one ``SPHERE`` per vertex, ``id`` = vertex id (integer ids) or
  its index; the current place is larger and orange, the others blue,
* namespace ``edges``: one ``LINE_LIST`` (id 0) with two points per edge (left out
  when the map has no edge),
* namespace ``labels``: one ``TEXT_VIEW_FACING`` per vertex above its sphere:
  ``"<id>: <label summary>"``.

All markers are in ``frame_id`` (default ``map``) with an identity orientation.

Building a visualization_msgs/Marker costs about 0.1 ms (its nested messages), most of
the work for a map of a few dozen vertices; a :class:`MarkerCache` passed to
:func:`map_markers` lets repeated calls reuse the Marker objects whose content has not
changed (cached objects are never modified, so earlier arrays stay as they were).
"""

from __future__ import annotations

import json
from collections.abc import Hashable, Mapping

import networkx as nx
import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

__all__ = ['label_summary', 'map_markers', 'MarkerCache', 'PLACE_NS', 'EDGE_NS',
           'LABEL_NS']

PLACE_NS = 'places'
EDGE_NS = 'edges'
LABEL_NS = 'labels'

_PLACE = ColorRGBA(r=0.20, g=0.45, b=0.85, a=0.9)
_CURRENT = ColorRGBA(r=1.00, g=0.55, b=0.05, a=1.0)
_EDGE = ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0)
_TEXT = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)


def label_summary(label: object) -> str:
    """A short human readable summary of a vertex label.

    Parameters
    ----------
    label : str, number, tuple, or list / array of floats
        A discrete label (a string, a number, or a tuple such as ``('door', 'red')``),
        or a fingerprint (1-D floats).

    Returns
    -------
    str
        The label itself for a string; its text for a number; its compact JSON text for
        a tuple (as ``topomap grams`` prints it); ``'1.23 m'`` for a 1-D sonar radius;
        for a longer fingerprint its length and the index of its largest component (a
        colour histogram's dominant bin), prefixed by the radius when the fingerprint is
        the fused kind (126).

    Examples
    --------
    >>> label_summary('A'), label_summary([1.234]), label_summary(('door', 'red'))
    ('A', '1.23 m', '["door","red"]')
    >>> label_summary(np.eye(1, 125, 7)[0])
    'hist[125] peak 7'
    """
    if isinstance(label, str):
        return label
    if isinstance(label, tuple):
        # a discrete label, not a vector: (0, 1) is no 2-bin histogram
        return json.dumps(label, separators=(',', ':'), ensure_ascii=False, default=str)
    if not isinstance(label, (list, np.ndarray)):
        return str(label)         # a number label is discrete too (map JSON: 1, not [1.0])
    arr = np.asarray(label, dtype=float).reshape(-1)
    if arr.size == 0:
        return '?'
    if arr.size == 1:
        return f'{arr[0]:.2f} m'
    if arr.size == 126:           # sonar_radius + rgb_hist_5x5x5
        return f'{arr[0]:.2f} m, hist peak {int(np.argmax(arr[1:]))}'
    return f'hist[{arr.size}] peak {int(np.argmax(arr))}'


class MarkerCache:
    """Markers (and edge points) of earlier :func:`map_markers` calls, for reuse.

    A marker is reused when everything it is built from is equal (kind, id, position,
    size, colour, text, frame and stamp); entries not used by the latest call are
    dropped. Cached messages are shared between the returned arrays and never modified.
    """

    def __init__(self) -> None:
        self._markers: dict[tuple, Marker] = {}
        self._points: dict[tuple[float, float], Point] = {}

    def clear(self) -> None:
        """Forget every cached message."""
        self._markers.clear()
        self._points.clear()

    def __len__(self) -> int:
        return len(self._markers)


def _marker_ids(G: nx.Graph) -> dict[Hashable, int]:
    nodes = list(G.nodes)
    if all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v < 2**31
           for v in nodes):
        return {v: int(v) for v in nodes}
    return {v: i for i, v in enumerate(nodes)}


def map_markers(G: nx.Graph, positions: Mapping[Hashable, tuple[float, float]], *,
                current_place: Hashable | None = None, frame_id: str = 'map',
                stamp=None, scale: float = 0.3, tag: str = '',
                cache: MarkerCache | None = None) -> MarkerArray:
    """Markers of a laid-out map.

    Parameters
    ----------
    G : networkx.Graph
        The map; node attribute ``label`` (string or fingerprint) is summarised in the text.
    positions : mapping node -> (x, y)
        A position for every vertex (e.g. from :class:`~topomap_ros.core.layout.Layout`).
    current_place : node, optional
        Highlighted vertex.
    frame_id : str
        Frame of every marker.
    stamp : builtin_interfaces.msg.Time, optional
        Header stamp (default: zero time, i.e. "latest" in RViz).
    scale : float
        Sphere diameter; the current place is 1.6 times larger, text height 0.7 times.
    tag : str
        Stored in the ``text`` of the leading DELETEALL marker (the mapper puts the map's
        update number there so clients can pair markers with maps).
    cache : MarkerCache, optional
        Reuse the unchanged markers of earlier calls with the same cache (the result is
        the same as without it).

    Returns
    -------
    visualization_msgs.msg.MarkerArray
    """
    ids = _marker_ids(G)
    markers: list[Marker] = []
    stamp_key = None if stamp is None else (int(stamp.sec), int(stamp.nanosec))
    old = cache._markers if cache is not None else {}
    new: dict[tuple, Marker] = {}

    def cached(key: tuple, build) -> Marker:
        key = key + (frame_id, stamp_key, scale)
        m = old.get(key)
        if m is None:
            m = build()
        new[key] = m
        return m

    def base(ns: str, mid: int, mtype: int) -> Marker:
        m = Marker()
        m.header.frame_id = frame_id
        if stamp is not None:
            m.header.stamp = stamp
        m.ns = ns
        m.id = mid
        m.type = mtype
        m.action = Marker.ADD
        m.pose.orientation.w = 1.0
        m.frame_locked = False
        return m

    clear = Marker()
    clear.header.frame_id = frame_id
    if stamp is not None:
        clear.header.stamp = stamp
    clear.action = Marker.DELETEALL
    clear.text = tag
    markers.append(clear)

    def sphere(mid: int, x: float, y: float, is_current: bool) -> Marker:
        s = base(PLACE_NS, mid, Marker.SPHERE)
        s.pose.position.x, s.pose.position.y = x, y
        d = scale * (1.6 if is_current else 1.0)
        s.scale.x = s.scale.y = s.scale.z = d
        s.color = _CURRENT if is_current else _PLACE
        return s

    def text(mid: int, x: float, y: float, label: str) -> Marker:
        t = base(LABEL_NS, mid, Marker.TEXT_VIEW_FACING)
        t.pose.position.x, t.pose.position.y = x, y
        t.pose.position.z = scale * 1.5
        t.scale.z = scale * 0.7
        t.color = _TEXT
        t.text = label
        return t

    for v, data in G.nodes(data=True):
        x, y = (float(c) for c in positions[v])
        mid = ids[v]
        is_current = current_place is not None and v == current_place
        markers.append(cached((PLACE_NS, mid, x, y, is_current),
                              lambda: sphere(mid, x, y, is_current)))
        summary = label_summary(data['label']) if 'label' in data else ''
        label = f'{v}: {summary}' if summary else str(v)
        markers.append(cached((LABEL_NS, mid, x, y, label), lambda: text(mid, x, y, label)))

    ends = tuple((float(positions[end][0]), float(positions[end][1]))
                 for u, w in G.edges for end in (u, w))
    points = cache._points if cache is not None else {}
    if ends:                   # an empty LINE_LIST makes RViz complain
        def lines() -> Marker:
            e = base(EDGE_NS, 0, Marker.LINE_LIST)
            e.scale.x = scale * 0.15
            e.color = _EDGE
            for xy in ends:
                pt = points.get(xy)
                if pt is None:
                    pt = points[xy] = Point(x=xy[0], y=xy[1], z=0.0)
                e.points.append(pt)
            return e
        markers.append(cached((EDGE_NS, 0, ends), lines))
    if cache is not None:
        cache._markers = new
        cache._points = {xy: points[xy] for xy in set(ends) if xy in points}

    arr = MarkerArray()
    arr.markers = markers
    return arr
