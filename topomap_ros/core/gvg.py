"""Voronoi locus points (GVG meet points) from range scans, and scan simulation.

The robot of the paper (section 5.2.1) explores with the Generalised Voronoi Graph
strategy (Choset and Nagatani, 2001): it moves along points that are equidistant from
the two nearest obstacles (a corridor) and treats the *meet points* — points equidistant
from three or more obstacles, at T-junctions, crossings and dead ends — as places. There
it takes a sonar reading and a panorama; the sonar fingerprint is the radius of the largest
obstacle-free disc around the locus point, i.e. the minimum range.

This module holds the numpy-only part of that:

* :func:`nearest_obstacle_directions` and :func:`detect_meet_point` find the meet point in
  one range scan: the beams whose range is within ``tolerance`` of the minimum range form
  angular clusters, one per nearest obstacle; three or more well separated clusters make a
  meet point and the free-disc radius is the minimum range.
* :class:`PlaceVisitDetector` turns the per-scan decisions into exactly one event per place
  visit (enter on a meet point, leave after ``exit_after`` non-meet scans).
* :func:`meet_point_scan` and :func:`corridor_scan` simulate a sonar ring at a junction or
  dead end (three or more equidistant nearest walls at the free-disc radius, openings read
  far) and in a corridor (two equidistant walls), with seeded range noise; the traversal
  node publishes them.

Scans use the ROS LaserScan conventions: ``ranges[i]`` is measured at angle
``angle_min + i * angle_increment``; NaN marks an invalid reading, ``+inf`` no return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from topomap_ros.core._args import float_array, make_rng, nonnegative_real, real, whole
from topomap_ros.core.errors import InputError

__all__ = [
    'DEFAULT_TOLERANCE',
    'DEFAULT_MIN_SEPARATION',
    'SimulatedScan',
    'nearest_obstacle_directions',
    'detect_meet_point',
    'PlaceVisitDetector',
    'meet_point_scan',
    'corridor_scan',
    'dead_end_directions',
    'junction_directions',
]

#: Default tolerance (m) within which obstacles count as equidistant.
DEFAULT_TOLERANCE = 0.08
#: Default minimum angle (rad) between two distinct obstacle directions.
DEFAULT_MIN_SEPARATION = math.radians(20.0)


@dataclass(frozen=True)
class SimulatedScan:
    """A simulated range scan in LaserScan conventions.

    Attributes
    ----------
    ranges : numpy.ndarray, shape (B,), float64
    angle_min, angle_increment : float
        Radians; beam ``i`` points at ``angle_min + i * angle_increment``.
    range_min, range_max : float
        Valid range interval (m).
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float

    @property
    def angles(self) -> np.ndarray:
        """Beam angles (rad)."""
        return self.angle_min + self.angle_increment * np.arange(self.ranges.size)


# --------------------------------------------------------------------------- detection

def _check_scan(ranges: Any, angle_increment: float) -> np.ndarray:
    r = float_array('ranges', ranges, finite=False).reshape(-1)   # NaN and inf are readings
    if r.size == 0:
        raise InputError('empty scan: no ranges')
    inc = real('angle_increment', angle_increment, finite=True)
    if inc == 0.0 or abs(inc) > 2 * math.pi:
        raise InputError(f'angle_increment must be non-zero and at most 2 pi in magnitude, '
                         f'got {angle_increment}')
    if np.all(np.isnan(r)):
        raise InputError(f'scan has no valid reading: all {r.size} ranges are NaN')
    return r


def _runs(mask: np.ndarray, circular: bool) -> list[tuple[int, int]]:
    """Index runs ``(start, end)`` (inclusive) of True in ``mask``; wraps when circular."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    if idx.size == mask.size:
        return [(0, mask.size - 1)]
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate(([idx[0]], idx[breaks + 1]))
    ends = np.concatenate((idx[breaks], [idx[-1]]))
    runs = list(zip(starts.tolist(), ends.tolist()))
    if circular and len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == mask.size - 1:
        first = runs.pop(0)
        last = runs.pop()
        runs.append((last[0], first[1] + mask.size))  # end index may exceed size: wraps
    return runs


def nearest_obstacle_directions(ranges: Sequence[float] | np.ndarray, angle_min: float,
                                angle_increment: float, *,
                                tolerance: float = DEFAULT_TOLERANCE,
                                min_separation: float = DEFAULT_MIN_SEPARATION
                                ) -> tuple[float, np.ndarray]:
    """Directions of the obstacles that are (nearly) nearest to the sensor.

    Parameters
    ----------
    ranges : array_like, shape (B,)
        Ranges (m); NaN beams are ignored, ``+inf`` is a beam without return; ``-inf``
        (too close to measure) is ignored here too (:func:`detect_meet_point` refuses
        such scans).
    angle_min, angle_increment : float
        Angle of beam 0 and between beams (rad); ``|angle_increment| <= 2 pi``.
    tolerance : float
        Beams with ``range <= min_range + tolerance`` belong to a nearest obstacle.
    min_separation : float
        Two clusters of such beams whose facing edge beams are less than this angle (rad)
        apart are one obstacle (noise can split a wall's cluster). This holds across
        the scan's seam whatever the scan covers: a wall behind a small blind gap is one
        obstacle, and a scan of more than a full turn sees each obstacle once. So are
        two clusters either side of one invalid beam (or one missing at the seam) when
        a straight wall through both would come no nearer than ``min_range -
        tolerance``: a sparse ring's wall split by a NaN beam is one wall.

    Returns
    -------
    min_range : float
        Minimum finite range (``inf`` if no beam returned).
    directions : numpy.ndarray, shape (k,)
        Angle of the closest beam of each nearest obstacle, in ``[-pi, pi)``; empty if
        no beam returned.

    Raises
    ------
    InputError
        If the scan is empty, not numeric or has only NaN readings, ``angle_min`` is
        not a finite number, ``angle_increment`` is 0, above 2 pi in magnitude or not a
        finite number, or
        ``tolerance`` / ``min_separation`` is not a number >= 0.
    """
    r_min, dirs, _ = _nearest(ranges, angle_min, angle_increment, tolerance, min_separation)
    return r_min, dirs


def _nearest(ranges: Any, angle_min: Any, angle_increment: float, tolerance: Any,
             min_separation: Any) -> tuple[float, np.ndarray, bool]:
    """:func:`nearest_obstacle_directions`, and whether a nearest obstacle runs out of view.

    The flag is True when a cluster of near beams borders a blind sector of at least
    ``min_separation``: the unscanned sector of a partial scan, or a run of NaN beams.
    That obstacle may come nearer out of view, so neither its distance nor the free
    disc is known, and a wall seen on both sides of the sector would count twice.
    """
    tolerance = nonnegative_real('tolerance', tolerance, finite=False)
    min_separation = nonnegative_real('min_separation', min_separation, finite=False)
    angle_min = real('angle_min', angle_min, finite=True)   # NaN would make every direction NaN
    r = _check_scan(ranges, angle_increment)
    finite = np.isfinite(r) & (r > 0)
    if not finite.any():
        return math.inf, np.empty(0), False
    r_min = float(r[finite].min())
    near = finite & (r <= r_min + tolerance)
    b = r.size
    circular = b * abs(angle_increment) >= 2 * math.pi - 1.5 * abs(angle_increment)
    runs = _runs(near, circular)
    # Merge runs separated by gaps narrower than min_separation (noise splitting a wall).
    # A single invalid beam splitting a wall's cluster is bridged too: in a sparse ring
    # (10 deg or more a beam) its gap reaches min_separation, and the two halves would
    # count as two obstacles, a corridor as a meet point.
    step = abs(angle_increment)
    floor = r_min - tolerance
    min_gap_beams = min_separation / step
    merged: list[list[int]] = []
    for start, end in runs:
        if merged and ((start - merged[-1][1]) < min_gap_beams or _bridged(
                r, merged[-1][1], start, (start - merged[-1][1]) * step, step, floor)):
            merged[-1][1] = end
        else:
            merged.append([start, end])
    if len(merged) > 1:
        # The angle from the last cluster's end round to the first one's start, whatever
        # the coverage: a small blind gap behind a wall must not split it into two
        # obstacles, and a scan of more than a full turn overlaps itself (gap < 0).
        seam = 2 * math.pi - (merged[-1][1] - merged[0][0]) * step
        if seam < min_separation or _bridged(r, merged[-1][1], merged[0][0] + b, seam,
                                             step, floor):
            first = merged.pop(0)
            merged[-1][1] = first[1] + b
    if circular and len(merged) == 1 and merged[0][1] - merged[0][0] + 1 >= b:
        merged = [[0, b - 1]]
    found: list[tuple[float, float]] = []      # (range, direction) per cluster
    for start, end in merged:
        span = np.arange(start, end + 1) % b
        vals = np.where(near[span], r[span], np.inf)
        best = int(span[int(np.argmin(vals))])
        a = angle_min + best * angle_increment
        found.append((float(r[best]), (a + math.pi) % (2 * math.pi) - math.pi))
    # A scan of more than a full turn sees an obstacle twice, away from the seam too:
    # directions closer than min_separation are one obstacle (its closest beam is kept).
    kept: list[int] = []
    for i in sorted(range(len(found)), key=lambda j: found[j][0]):
        # (1e-9: two beams exactly min_separation apart stay two, as for the runs)
        if all(_angle_apart(found[i][1], found[k][1]) >= min_separation - 1e-9
               for k in kept):
            kept.append(i)
    dirs = [found[i][1] for i in sorted(kept)]
    # A wide blind sector beside a near cluster (a partial scan's unscanned sector, not
    # bridged by the seam above, or a run of NaN beams, such as a mast masked by
    # min_range leaves): the obstacle goes on out of view, maybe nearer there, and a
    # wall seen on both sides of it would count twice.
    valid = np.flatnonzero(~np.isnan(r))
    cut = any(gap > 2.5 * step and gap >= min_separation
              for start, end in merged for gap in _blind_beside(valid, start % b, end % b, step))
    return r_min, np.asarray(dirs, dtype=np.float64), cut


def _bridged(r: np.ndarray, i: int, j: int, gap: float, step: float, floor: float) -> bool:
    """Whether near beams ``i`` < ``j`` (mod B) either side of one invalid beam see one wall.

    True when the gap between them (``gap`` rad) is at most that of one missing beam,
    holds no valid beam (NaN beams, or the unscanned sector at the seam), and the
    straight wall through both returns comes no nearer than ``floor`` (the minimum
    range less the tolerance): the missing beam would read as its neighbours, within
    tolerance. Two walls meeting at an opening the missing beam looks down (a sparse
    ring at a junction) make a nearer wall than that, so they stay two.
    """
    if not 1.5 * step < gap <= 2.5 * step or gap >= math.pi:
        return False
    b = r.size
    if not np.isnan(r[np.arange(i + 1, j) % b]).all():
        return False
    r1, r2 = float(r[i % b]), float(r[j % b])
    chord = math.sqrt(max(r1 * r1 + r2 * r2 - 2 * r1 * r2 * math.cos(gap), 0.0))
    if chord == 0.0:
        return True
    if abs(r1 * r1 - r2 * r2) >= chord * chord:
        nearest = min(r1, r2)        # the wall's foot lies beyond one of the returns
    else:
        nearest = r1 * r2 * math.sin(gap) / chord
    return nearest >= floor


def _blind_beside(valid: np.ndarray, start: int, end: int, step: float
                  ) -> tuple[float, float]:
    """Angles (rad) from a cluster's edge beams to the next valid beam beyond each edge.

    ``valid`` holds the indices of the valid (not NaN) beams in order, ``start`` and
    ``end`` the cluster's edge beams; the search wraps round the scan's seam, whose
    angle is that of the unscanned sector (``2 pi - (B - 1) step`` for ``B`` beams).
    ``step`` when the neighbouring beam is valid.
    """
    k = int(np.searchsorted(valid, start)) - 1
    before = int(valid[k])                         # k = -1: wraps to the last valid beam
    k = int(np.searchsorted(valid, end, side='right'))
    after = int(valid[k]) if k < valid.size else int(valid[0])
    gap_before = ((start - before) * step if before < start
                  else 2 * math.pi - (before - start) * step)
    gap_after = ((after - end) * step if after > end
                 else 2 * math.pi - (end - after) * step)
    return gap_before, gap_after


def _angle_apart(a: float, b: float) -> float:
    """Angle (rad, in [0, pi]) between two directions."""
    d = abs(a - b) % (2 * math.pi)
    return min(d, 2 * math.pi - d)


def detect_meet_point(ranges: Sequence[float] | np.ndarray, angle_min: float,
                      angle_increment: float, *, tolerance: float = DEFAULT_TOLERANCE,
                      min_directions: int = 3,
                      min_separation: float = DEFAULT_MIN_SEPARATION) -> float | None:
    """Free-disc radius if the scan was taken at a Voronoi meet point, else ``None``.

    A meet point has at least ``min_directions`` distinct obstacle directions whose
    ranges are within ``tolerance`` of the minimum range; its fingerprint is the radius of
    the largest obstacle-free disc around it, the minimum range.

    Parameters
    ----------
    ranges : array_like, shape (B,)
        Ranges (m); NaN beams are ignored, ``+inf`` is a beam without return, ``-inf``
        an obstacle too close to measure.
    angle_min, angle_increment : float
        Angle of beam 0 and between beams (rad).
    tolerance : float
        Equidistance tolerance (m).
    min_directions : int
        Distinct nearest obstacles needed (3 for a GVG meet point; a corridor has 2).
    min_separation : float
        Minimum angle (rad) between distinct obstacle directions.

    Returns
    -------
    float or None
        The minimum range at a meet point, ``None`` otherwise (a corridor, open space,
        no return at all, or a ``-inf`` beam: REP-117's "closer than ``range_min``",
        so the free disc is smaller than the sensor can measure). A scan whose
        nearest-obstacle beams border a blind sector of at least ``min_separation``
        (the unscanned sector of a partial scan, e.g. a 270-degree lidar, or a run of
        NaN beams, e.g. a mast masked by ``min_range``) is ``None`` too: that obstacle
        goes on out of view and may be nearer there, so the free disc is unknown
        (counting it would find meet points in plain corridors, a wall seen on both
        sides of the sector counting twice).

    Raises
    ------
    InputError
        As :func:`nearest_obstacle_directions`, or if ``min_directions`` is not an
        integer >= 1 (numpy integers count; 2.5 is refused, not truncated).

    Examples
    --------
    >>> s = meet_point_scan(1.5, n_directions=3, noise=0.0, seed=0)
    >>> round(detect_meet_point(s.ranges, s.angle_min, s.angle_increment), 3)
    1.5
    >>> c = corridor_scan(1.2, noise=0.0, seed=0)
    >>> detect_meet_point(c.ranges, c.angle_min, c.angle_increment) is None
    True
    """
    min_directions = whole('min_directions', min_directions)
    r_min, dirs, cut = _nearest(ranges, angle_min, angle_increment, tolerance, min_separation)
    if np.isneginf(np.asarray(ranges, dtype=np.float64)).any():
        return None          # something inside range_min: the free disc is smaller still
    if cut:
        return None          # a nearest obstacle runs into the blind sector: see above
    if dirs.size >= min_directions:
        return r_min
    return None


class PlaceVisitDetector:
    """One event per place visit from a stream of per-scan meet-point decisions.

    The detector starts in the corridor state. It enters a place after ``enter_after``
    consecutive meet-point scans and reports the visit once, with the free-disc radius of
    the first of them; it leaves the place after ``exit_after`` consecutive non-meet scans
    (hysteresis), and only then can the next visit be reported.

    Parameters
    ----------
    enter_after : int
        Consecutive meet-point scans that make a visit (>= 1).
    exit_after : int
        Consecutive non-meet scans that end a visit (>= 1).

    Attributes
    ----------
    at_place : bool
        Whether the detector is inside a place visit.
    visits : int
        Visits reported since the last :meth:`reset`.
    entered_at : object
        The ``stamp`` given with the first meet scan of the last reported visit (the
        scan whose radius it reports); ``None`` before the first visit.

    Raises
    ------
    InputError
        If ``enter_after`` or ``exit_after`` is not an integer >= 1.

    Examples
    --------
    >>> d = PlaceVisitDetector(exit_after=2)
    >>> [d.update(x) for x in [None, 1.2, 1.21, None, 1.3, None, None, 2.0]]
    [None, 1.2, None, None, None, None, None, 2.0]
    >>> d.visits
    2
    """

    def __init__(self, enter_after: int = 1, exit_after: int = 1) -> None:
        self.enter_after = whole('enter_after', enter_after)
        self.exit_after = whole('exit_after', exit_after)
        self.reset()

    def reset(self) -> None:
        """Back to the corridor state; the visit count restarts at 0."""
        self.at_place = False
        self.visits = 0
        self._meet_run = 0
        self._first_radius: float | None = None
        self._first_stamp: Any = None
        self.entered_at: Any = None
        self._corridor_run = 0

    @property
    def entering_at(self) -> Any:
        """The ``stamp`` of the first meet scan of a visit not yet reported, else ``None``.

        With ``enter_after > 1`` a visit is reported some scans after the scan it is
        stamped with; this is that stamp while the detector counts meet scans.
        """
        return self._first_stamp if self._meet_run > 0 else None

    def update(self, radius: float | None, stamp: Any = None) -> float | None:
        """Feed one scan's decision (a radius at a meet point, ``None`` elsewhere).

        Parameters
        ----------
        radius : float or None
            E.g. the result of :func:`detect_meet_point` for the scan.
        stamp : object, optional
            The scan's time (any value); a reported visit keeps that of its first meet
            scan as :attr:`entered_at`.

        Returns
        -------
        float or None
            The radius of a newly entered place visit, otherwise ``None``.
        """
        if radius is not None:
            self._corridor_run = 0
            if self.at_place:
                return None
            if self._meet_run == 0:
                self._first_radius = float(radius)
                self._first_stamp = stamp
            self._meet_run += 1
            if self._meet_run >= self.enter_after:
                self.at_place = True
                self._meet_run = 0
                self.visits += 1
                self.entered_at = self._first_stamp
                return self._first_radius
            return None
        self._meet_run = 0
        if self.at_place:
            self._corridor_run += 1
            if self._corridor_run >= self.exit_after:
                self.at_place = False
                self._corridor_run = 0
        return None


# --------------------------------------------------------------------------- simulation

def junction_directions(n_directions: int, *,
                        seed: int | np.random.Generator | None = None) -> np.ndarray:
    """Evenly spaced directions of the nearest walls of a junction, randomly rotated.

    Parameters
    ----------
    n_directions : int
        Number of nearest obstacles (>= 3).
    seed : int, numpy.random.Generator or None
        Randomness of the rotation.

    Returns
    -------
    numpy.ndarray, shape (n_directions,)
        Directions (rad), from a uniform random angle in ``[0, 2 pi)`` upwards in
        steps of ``2 pi / n_directions`` (not wrapped).

    Raises
    ------
    InputError
        If ``n_directions`` is not an integer >= 3.
    """
    k = whole('n_directions', n_directions, lo=None)
    if k < 3:
        raise InputError(f'a meet point needs n_directions >= 3, got {n_directions}')
    rng = make_rng(seed)
    return rng.uniform(0, 2 * math.pi) + 2 * math.pi * np.arange(k) / k


def dead_end_directions(heading: float = 0.0) -> np.ndarray:
    """Nearest-wall directions at the end of a dead-end spur: left, front, right.

    At the GVG end point of a corridor of half-width ``w`` closed by an end wall, the
    point at distance ``w`` from the end wall is equidistant from the two side walls and
    the end wall; behind lies the open corridor.

    Parameters
    ----------
    heading : float
        Direction (rad) of the end wall, i.e. along the spur towards its end.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``heading - pi/2, heading, heading + pi/2`` (rad, not wrapped).
    """
    return heading + np.array([-math.pi / 2, 0.0, math.pi / 2])


def _beam_grid(beams: int) -> tuple[float, float, np.ndarray]:
    beams = whole('beams', beams, lo=None)
    if beams < 12:
        raise InputError(f'use at least 12 beams over 2*pi, got {beams}')
    inc = 2 * math.pi / beams
    angle_min = -math.pi
    return angle_min, inc, angle_min + inc * np.arange(beams)


def _wrap(a: Any) -> np.ndarray:
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _finish(ranges: np.ndarray, noise: float, rng: np.random.Generator, range_min: float,
            range_max: float, angle_min: float, inc: float) -> SimulatedScan:
    if noise > 0:
        ranges = ranges + rng.normal(0.0, noise, ranges.size)
    ranges = np.clip(ranges, range_min, range_max)
    return SimulatedScan(ranges=ranges, angle_min=angle_min, angle_increment=inc,
                         range_min=range_min, range_max=range_max)


def meet_point_scan(radius: float, directions: Sequence[float] | np.ndarray | None = None, *,
                    n_directions: int = 3, beams: int = 72,
                    wall_half_extent: float = math.radians(40.0),
                    open_range: float | None = None, range_min: float = 0.05,
                    range_max: float = 10.0, noise: float = 0.003,
                    seed: int | np.random.Generator | None = None) -> SimulatedScan:
    """Simulate a sonar ring at a GVG meet point with free-disc radius ``radius``.

    Each nearest obstacle is a flat wall perpendicular to its direction at distance
    ``radius``, spanning at most ``wall_half_extent`` either side (less if a neighbouring
    direction is closer, so walls meet at corners like in a dead end); beams between walls
    look down a corridor opening and read ``open_range``.

    Parameters
    ----------
    radius : float
        Free-disc radius (m), > ``range_min``.
    directions : array_like of float, optional
        Directions (rad) of the nearest walls; default :func:`junction_directions`
        with ``n_directions`` evenly spaced and randomly rotated. They are snapped to the
        beam grid so the minimum range is ``radius`` (up to noise).
    n_directions : int
        Number of nearest walls when ``directions`` is not given (>= 3).
    beams : int
        Beams over 2*pi (>= 12; 36-72 is a dense sonar ring).
    wall_half_extent : float
        Largest angular half-width of a wall (rad).
    open_range : float, optional
        Range read through openings; default ``min(0.95 * range_max, max(4 * radius,
        radius + 2))``.
    range_min, range_max : float
        Sensor limits; ranges are clipped to them.
    noise : float
        Standard deviation (m) of additive Gaussian range noise.
    seed : int, numpy.random.Generator or None
        Randomness of the default directions and of the noise.

    Returns
    -------
    SimulatedScan

    Raises
    ------
    InputError
        On a non-finite radius or one not above ``range_min``, a radius at or beyond
        ``range_max``, fewer than 3 directions, directions (after snapping) less than
        45 degrees apart, or fewer than 12 beams.
    """
    if not (math.isfinite(radius) and radius > range_min):
        raise InputError(f'radius must be finite and > range_min={range_min}, got {radius}')
    if radius >= range_max:
        raise InputError(f'radius {radius} is beyond range_max={range_max}')
    rng = make_rng(seed)
    angle_min, inc, ang = _beam_grid(beams)
    if directions is None:
        directions = junction_directions(n_directions, seed=rng)
    dirs = np.asarray(directions, dtype=np.float64).reshape(-1)
    if dirs.size < 3:
        raise InputError(f'a meet point needs >= 3 nearest-wall directions, got {dirs.size}')
    # Snap to the beam grid.
    dirs = angle_min + inc * np.round((_wrap(dirs) - angle_min) / inc)
    if open_range is None:
        open_range = min(0.95 * range_max, max(4.0 * radius, radius + 2.0))
    order = np.sort(_wrap(dirs))
    gaps = np.diff(np.concatenate((order, [order[0] + 2 * math.pi])))
    if np.any(gaps < math.radians(45.0)):
        raise InputError('nearest-wall directions must be at least 45 deg apart')
    ranges = np.full(ang.size, float(open_range))
    for i, phi in enumerate(order):
        half = min(wall_half_extent, gaps[i - 1] / 2, gaps[i] / 2)
        d = _wrap(ang - phi)
        hit = np.abs(d) <= half + 1e-9
        ranges[hit] = np.minimum(ranges[hit], radius / np.cos(d[hit]))
    return _finish(ranges, noise, rng, range_min, range_max, angle_min, inc)


def corridor_scan(half_width: float, *, heading: float | None = None, beams: int = 72,
                  open_range: float | None = None, range_min: float = 0.05,
                  range_max: float = 10.0, noise: float = 0.003,
                  seed: int | np.random.Generator | None = None) -> SimulatedScan:
    """Simulate a sonar ring on a GVG edge: a corridor with two equidistant walls.

    Parameters
    ----------
    half_width : float
        Distance (m) to each wall.
    heading : float, optional
        Corridor axis direction (rad); random when ``None``.
    beams : int
        Beams over 2*pi (>= 12).
    open_range : float, optional
        Range read along the corridor axis; default ``0.95 * range_max``.
    range_min, range_max : float
        Sensor limits; ranges are clipped to them.
    noise : float
        Standard deviation (m) of the range noise.
    seed : int, numpy.random.Generator or None
        Randomness of the default heading and of the noise.

    Returns
    -------
    SimulatedScan
        Only two nearest-obstacle directions: never a meet point.

    Raises
    ------
    InputError
        If ``half_width`` is not finite or not strictly between ``range_min`` and
        ``range_max``, or on fewer than 12 beams.
    """
    if not (math.isfinite(half_width) and range_min < half_width < range_max):
        raise InputError(f'half_width must be in ({range_min}, {range_max}), got {half_width}')
    rng = make_rng(seed)
    angle_min, inc, ang = _beam_grid(beams)
    if heading is None:
        heading = rng.uniform(0, 2 * math.pi)
    if open_range is None:
        open_range = 0.95 * range_max
    s = np.abs(np.sin(ang - heading))
    with np.errstate(divide='ignore'):
        ranges = np.where(s > 1e-9, half_width / np.maximum(s, 1e-12), np.inf)
    ranges = np.minimum(ranges, open_range)
    return _finish(ranges, noise, rng, range_min, range_max, angle_min, inc)
