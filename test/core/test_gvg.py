"""Meet-point detection, the place-visit state machine and scan simulation (core.gvg)."""

import math

import numpy as np
import pytest

from topomap_ros.core import gvg
from topomap_ros.core.errors import InputError


def _detect(scan, **kw):
    return gvg.detect_meet_point(scan.ranges, scan.angle_min, scan.angle_increment, **kw)


def _dirs(scan, **kw):
    return gvg.nearest_obstacle_directions(scan.ranges, scan.angle_min, scan.angle_increment,
                                           **kw)


def _t_junction(r, beams=72):
    """Hand-built T-junction: side walls at +-90 deg, stem wall ahead, the rest open."""
    inc = 2 * math.pi / beams
    ang = -math.pi + inc * np.arange(beams)
    ranges = np.full(beams, 8.0)
    for phi in (-math.pi / 2, 0.0, math.pi / 2):
        d = (ang - phi + math.pi) % (2 * math.pi) - math.pi
        hit = np.abs(d) <= math.radians(35)
        ranges[hit] = np.minimum(ranges[hit], r / np.cos(d[hit]))
    return gvg.SimulatedScan(ranges, -math.pi, inc, 0.05, 10.0)


def test_t_junction_is_a_meet_point():
    scan = _t_junction(1.4)
    assert _detect(scan) == pytest.approx(1.4)
    r_min, dirs = _dirs(scan)
    assert r_min == pytest.approx(1.4)
    assert sorted(np.round(np.degrees(dirs)).tolist()) == [-90.0, 0.0, 90.0]


@pytest.mark.parametrize('k', [3, 4, 5])
@pytest.mark.parametrize('radius', [1.16, 1.67, 2.16])
def test_simulated_junctions(k, radius):
    for seed in range(40):
        scan = gvg.meet_point_scan(radius, n_directions=k, noise=0.005, seed=seed)
        r_min, dirs = _dirs(scan)
        assert dirs.size == k
        assert abs(r_min - radius) < 0.02
        assert _detect(scan) == pytest.approx(r_min)


def test_x_junction_directions_are_90_degrees_apart():
    scan = gvg.meet_point_scan(1.3, np.radians([0, 90, 180, 270]), noise=0.0)
    _, dirs = _dirs(scan)
    assert sorted(np.round(np.degrees(dirs)).tolist()) == [-180.0, -90.0, 0.0, 90.0]
    assert _detect(scan) == pytest.approx(1.3)


def test_dead_end_spur_is_a_meet_point():
    scan = gvg.meet_point_scan(1.68, gvg.dead_end_directions(0.7), noise=0.003, seed=2)
    assert _detect(scan) == pytest.approx(1.68, abs=0.02)
    assert _dirs(scan)[1].size == 3


@pytest.mark.parametrize('half_width', [0.9, 1.3, 2.2])
def test_corridor_is_not_a_meet_point(half_width):
    for seed in range(40):
        scan = gvg.corridor_scan(half_width, noise=0.005, seed=seed)
        r_min, dirs = _dirs(scan)
        assert dirs.size == 2
        assert abs(r_min - half_width) < 0.02
        assert _detect(scan) is None
        # the two walls are opposite each other
        diff = abs((dirs[0] - dirs[1] + math.pi) % (2 * math.pi) - math.pi)
        assert diff == pytest.approx(math.pi, abs=math.radians(10))
        assert _detect(scan, min_directions=2) == pytest.approx(r_min)


@pytest.mark.parametrize('beams', [16, 24, 36, 72, 360])
def test_beam_counts(beams):
    scan = gvg.meet_point_scan(1.5, n_directions=3, beams=beams, noise=0.0, seed=1)
    assert scan.ranges.size == beams
    assert _detect(scan) == pytest.approx(1.5)
    assert _detect(gvg.corridor_scan(1.5, beams=beams, noise=0.0, seed=1)) is None


def test_unequal_walls_are_not_a_meet_point():
    scan = _t_junction(1.4)
    ranges = scan.ranges.copy()
    ranges[np.abs(scan.angles) < math.radians(36)] += 0.5  # stem wall further away
    assert gvg.detect_meet_point(ranges, scan.angle_min, scan.angle_increment) is None
    assert gvg.detect_meet_point(ranges, scan.angle_min, scan.angle_increment,
                                 tolerance=0.6) == pytest.approx(1.4)


def test_wall_cluster_across_the_wrap_point():
    # The stem wall straddles angle_min = -pi / angle_max: must count once.
    scan = gvg.meet_point_scan(1.2, np.radians([180, -60, 60]), noise=0.0)
    assert _dirs(scan)[1].size == 3


def test_nan_and_inf_beams():
    scan = gvg.meet_point_scan(1.5, n_directions=3, noise=0.0, seed=4)
    r = scan.ranges.copy()
    r[::7] = np.nan
    r[r > 5] = np.inf  # openings without return
    assert gvg.detect_meet_point(r, scan.angle_min, scan.angle_increment) == pytest.approx(1.5)


def test_a_too_close_beam_is_no_meet_point():
    # REP-117 -inf: an obstacle inside range_min, so the free disc is smaller than 1.5
    scan = gvg.meet_point_scan(1.5, n_directions=3, noise=0.0, seed=4)
    r = scan.ranges.copy()
    assert gvg.detect_meet_point(r, scan.angle_min, scan.angle_increment) == pytest.approx(1.5)
    r[10:14] = -np.inf
    assert gvg.detect_meet_point(r, scan.angle_min, scan.angle_increment) is None


def test_an_increment_beyond_a_full_turn_is_refused():
    for inc in (2 * math.pi + 1e-3, -7.0, 1e308):
        with pytest.raises(InputError, match='2 pi'):
            gvg.detect_meet_point([1.0] * 36, -math.pi, inc)
    assert gvg.detect_meet_point([1.0] * 3, 0.0, 2 * math.pi / 3) is None   # allowed


def test_bad_scans():
    with pytest.raises(InputError, match='empty'):
        gvg.detect_meet_point([], 0.0, 0.1)
    with pytest.raises(InputError, match='NaN'):
        gvg.detect_meet_point([np.nan] * 36, -math.pi, math.radians(10))
    with pytest.raises(InputError, match='angle_increment'):
        gvg.detect_meet_point([1.0] * 36, -math.pi, 0.0)
    with pytest.raises(InputError):
        gvg.detect_meet_point([1.0] * 36, -math.pi, 0.1, min_directions=0)
    # no return at all: free space, not a meet point, not an error
    assert gvg.detect_meet_point([np.inf] * 36, -math.pi, math.radians(10)) is None


def test_uniform_ring_is_one_obstacle():
    # a round room: every beam equidistant, one surrounding obstacle, no distinct directions
    assert _dirs(gvg.SimulatedScan(np.full(72, 2.0), -math.pi, math.radians(5), 0, 10))[1].size == 1


def test_simulation_is_seeded():
    a = gvg.meet_point_scan(1.3, seed=7)
    b = gvg.meet_point_scan(1.3, seed=7)
    c = gvg.meet_point_scan(1.3, seed=8)
    assert np.array_equal(a.ranges, b.ranges)
    assert not np.array_equal(a.ranges, c.ranges)
    rng = np.random.default_rng(0)
    assert gvg.corridor_scan(1.0, seed=rng).ranges.size == 72


@pytest.mark.parametrize('call, words', [
    (lambda: gvg.meet_point_scan(float('nan')), r'radius must be finite and > range_min'),
    (lambda: gvg.meet_point_scan(0.04), r'radius must be finite and > range_min=0\.05, got 0\.04'),
    (lambda: gvg.meet_point_scan(0.05), r'radius must be finite and > range_min'),
    (lambda: gvg.meet_point_scan(20.0), r'radius 20\.0 is beyond range_max=10\.0'),
    (lambda: gvg.meet_point_scan(10.0), r'radius 10\.0 is beyond range_max'),
    (lambda: gvg.meet_point_scan(1.0, [0.0, 1.0]), r'needs >= 3 nearest-wall directions, got 2'),
    (lambda: gvg.meet_point_scan(1.0, [0.0, 0.1, 3.0]), r'at least 45 deg apart'),
    (lambda: gvg.meet_point_scan(1.0, beams=8), r'at least 12 beams over 2\*pi, got 8'),
    (lambda: gvg.junction_directions(2), r'n_directions >= 3, got 2'),
    (lambda: gvg.corridor_scan(0.0), r'half_width must be in \(0\.05, 10\.0\), got 0\.0'),
    (lambda: gvg.corridor_scan(10.0), r'half_width must be in \(0\.05, 10\.0\), got 10\.0'),
])
def test_simulation_rejects_bad_arguments(call, words):
    # each for its own reason: a bare InputError passed whichever check refused it
    with pytest.raises(InputError, match=words):
        call()


def test_visit_detector_rising_edge():
    d = gvg.PlaceVisitDetector()
    seq = [None, None, 1.2, 1.21, 1.19, None, None, 1.5, None, 2.0, 2.1]
    out = [d.update(x) for x in seq]
    assert out == [None, None, 1.2, None, None, None, None, 1.5, None, 2.0, None]
    assert d.visits == 3 and d.at_place


def test_visit_detector_first_scan_at_a_place_counts():
    d = gvg.PlaceVisitDetector()
    assert d.update(1.0) == 1.0
    assert d.update(1.0) is None


def test_visit_detector_keeps_the_stamp_of_the_first_meet_scan():
    d = gvg.PlaceVisitDetector(enter_after=2)
    assert d.entered_at is None
    out = [d.update(x, t) for t, x in enumerate([None, 1.2, None, 1.3, 1.31, 1.32, None, 2.0, 2.1])]
    assert out == [None, None, None, None, 1.3, None, None, None, 2.0]
    assert d.entered_at == 7                     # not 8, the scan that completed the visit
    d.update(None, 9)
    assert d.entered_at == 7
    d.reset()
    assert d.entered_at is None


def test_visit_detector_hysteresis():
    d = gvg.PlaceVisitDetector(exit_after=2)
    # one corridor scan is a flicker, not leaving the place
    assert [d.update(x) for x in [1.0, None, 1.0, None, None, 1.3]] == \
        [1.0, None, None, None, None, 1.3]
    d = gvg.PlaceVisitDetector(enter_after=2)
    assert [d.update(x) for x in [1.0, None, 1.1, 1.2, 1.3]] == [None, None, None, 1.1, None]
    d.reset()
    assert d.visits == 0 and not d.at_place
    with pytest.raises(InputError):
        gvg.PlaceVisitDetector(exit_after=0)


def test_visit_detector_on_a_simulated_walk():
    """Corridor scans between places, several meet scans per place: one event per visit."""
    rng = np.random.default_rng(11)
    radii = rng.uniform(1.0, 2.3, 30)
    d = gvg.PlaceVisitDetector(exit_after=2)
    events = []
    for i, r in enumerate(radii):
        for _ in range(3):
            s = gvg.corridor_scan(rng.uniform(0.9, 1.4), seed=rng)
            events.append(d.update(_detect(s)))
        dirs = gvg.dead_end_directions(rng.uniform(0, 6)) if i % 4 == 0 else None
        for _ in range(2):
            s = gvg.meet_point_scan(r, dirs, n_directions=3 + i % 2, seed=rng)
            events.append(d.update(_detect(s)))
    got = [e for e in events if e is not None]
    assert len(got) == len(radii)
    assert np.allclose(got, radii, atol=0.02)


def _scan_args(**kw):
    s = gvg.meet_point_scan(1.5, n_directions=3, noise=0.0, seed=0)
    args = dict(ranges=s.ranges, angle_min=s.angle_min, angle_increment=s.angle_increment)
    args.update(kw)
    return [args.pop(k) for k in ('ranges', 'angle_min', 'angle_increment')], args


@pytest.mark.parametrize('kw, words', [
    ({'angle_min': float('nan')}, 'angle_min must be finite'),        # directions were NaN
    ({'angle_min': 'x'}, 'angle_min must be a number'),
    ({'angle_increment': 'x'}, 'angle_increment must be a number'),   # TypeError
    ({'tolerance': 'x'}, 'tolerance must be a number'),               # TypeError
    ({'min_separation': None}, 'min_separation must be a number'),
    ({'ranges': [[1.0, 2.0], [1.0]]}, 'ranges must be an array of numbers'),
    # None was read as NaN (an ignored beam), text in an object array as a number
    ({'ranges': [None] + [1.0] * 11}, 'ranges is not numeric'),
    ({'ranges': np.array(['1.0'] * 12, dtype=object)}, 'ranges is not numeric'),
])
def test_scan_arguments_must_be_numbers(kw, words):
    pos, kws = _scan_args(**kw)
    with pytest.raises(InputError, match=words):
        gvg.nearest_obstacle_directions(*pos, **kws)
    with pytest.raises(InputError, match=words):
        gvg.detect_meet_point(*pos, **kws)


@pytest.mark.parametrize('call', [
    lambda pos: gvg.detect_meet_point(*pos, min_directions=2.5),   # was truncated to 2
    lambda pos: gvg.detect_meet_point(*pos, min_directions='x'),   # ValueError of int()
    lambda pos: gvg.PlaceVisitDetector(enter_after=1.5),
    lambda pos: gvg.PlaceVisitDetector(exit_after='2'),
    lambda pos: gvg.junction_directions(3.5),
    lambda pos: gvg.meet_point_scan(1.0, beams=72.5),
])
def test_counts_are_integers_not_truncated(call):
    pos, _ = _scan_args()
    with pytest.raises(InputError, match='must be an integer'):
        call(pos)
    assert gvg.detect_meet_point(*pos, min_directions=np.int64(3)) is not None


# --------------------------------------------------------------------- found by mutation testing

def test_a_beam_exactly_tolerance_beyond_the_minimum_is_a_nearest_obstacle():
    # "beams with range <= min_range + tolerance": 1.0 + 0.25 is exactly 1.25 in floats
    inc = 2 * math.pi / 12
    ranges = np.full(12, 5.0)
    ranges[[0, 4, 8]] = [1.0, 1.25, 1.0]
    assert gvg.detect_meet_point(ranges, -math.pi, inc, tolerance=0.25) == 1.0
    assert gvg.detect_meet_point(ranges, -math.pi, inc, tolerance=0.2) is None


def test_clusters_exactly_min_separation_apart_are_two_obstacles():
    # facing edge beams 2 increments apart: less than 2.5 increments merges, 2 does not
    inc = 2 * math.pi / 36
    ranges = np.full(36, 5.0)
    ranges[[10, 12]] = 1.0
    _, dirs = gvg.nearest_obstacle_directions(ranges, -math.pi, inc, min_separation=2 * inc)
    assert np.allclose(dirs, [-math.pi + 10 * inc, -math.pi + 12 * inc])
    _, dirs = gvg.nearest_obstacle_directions(ranges, -math.pi, inc, min_separation=2.5 * inc)
    assert dirs.size == 1


def _corridor_ranges(angles_deg, half_width=1.0):
    """Walls ahead (0 deg) and behind (180 deg) at ``half_width``, beams at the angles."""
    c = np.abs(np.cos(np.radians(angles_deg)))
    with np.errstate(divide='ignore'):
        return np.minimum(np.where(c > 1e-9, half_width / c, np.inf), 30.0)


@pytest.mark.parametrize('angles_deg', [
    np.arange(-176, 176),       # an 8 deg blind gap behind the robot, inside the wall
    np.arange(-170, 230),       # 400 beams at 1 deg: more than a full turn
    np.arange(-180, 180, 0.5),  # a full ring, for comparison
], ids=['blind-gap', 'overfull', 'full'])
def test_a_corridor_is_two_obstacles_whatever_the_scan_covers(angles_deg):
    ranges = _corridor_ranges(angles_deg)
    inc = math.radians(float(angles_deg[1] - angles_deg[0]))
    angle_min = math.radians(float(angles_deg[0]))
    _, dirs = gvg.nearest_obstacle_directions(ranges, angle_min, inc)
    # one wall ahead, one behind (the blind gap leaves its closest beam 4 deg off)
    assert sorted(np.round(np.abs(np.degrees(dirs)) / 10).tolist()) == [0.0, 18.0]
    assert gvg.detect_meet_point(ranges, angle_min, inc) is None


def test_walls_at_the_two_ends_of_a_partial_scan_stay_two_obstacles():
    # a 200 deg scan of a corridor's side walls (-90, +90 deg): its two ends are 160 deg
    # apart across the unscanned back, so the seam joins nothing
    angles = np.arange(-100, 101)
    ranges = _corridor_ranges(angles + 90.0)
    _, dirs = gvg.nearest_obstacle_directions(ranges, math.radians(-100), math.radians(1))
    assert sorted(np.round(np.degrees(dirs)).tolist()) == [-90.0, 90.0]


def _off_centre_corridor(angles_deg, near=0.8, far=1.2):
    """A corridor along +-90 deg: the far wall ahead (0 deg), the near one behind."""
    c = np.cos(np.radians(angles_deg))
    with np.errstate(divide='ignore'):
        return np.where(c > 1e-9, far / c, np.where(c < -1e-9, -near / c, np.inf))


@pytest.mark.parametrize('clockwise', [False, True])
def test_a_270_degree_scan_of_a_corridor_is_no_meet_point(clockwise):
    # 0.8 m from one wall, facing the other (a robot turning in place): the near wall's
    # closest point is in the blind sector, its beams at the two scan ends read 1.13 m,
    # within tolerance of the far wall's 1.2 m. Was a meet point of radius 1.13 m,
    # though the free disc is 0.8 m and a full ring finds no meet point.
    angles = np.linspace(-135.0, 135.0, 811)
    if clockwise:
        angles = angles[::-1]
    inc = math.radians(float(angles[1] - angles[0]))
    ranges = _off_centre_corridor(angles)
    assert gvg.nearest_obstacle_directions(ranges, math.radians(angles[0]), inc)[1].size == 3
    assert gvg.detect_meet_point(ranges, math.radians(angles[0]), inc) is None
    ranges[:3] = ranges[-2:] = np.nan          # invalid outermost beams: the same view
    assert gvg.detect_meet_point(ranges, math.radians(angles[0]), inc) is None
    ring = np.arange(-180.0, 180.0, 0.5)
    assert gvg.detect_meet_point(_off_centre_corridor(ring), -math.pi, math.radians(0.5)) is None


def test_a_270_degree_scan_facing_a_dead_end_is_still_a_meet_point():
    # left, front and right walls all in view, away from the scan ends
    scan = gvg.meet_point_scan(1.0, gvg.dead_end_directions(0.0), noise=0.0)
    keep = np.abs(scan.angles) <= math.radians(135) + 1e-9
    ranges = scan.ranges[keep]
    angle_min = float(scan.angles[keep][0])
    assert gvg.detect_meet_point(ranges, angle_min, scan.angle_increment) == pytest.approx(1.0)
    # the small blind gap of a nearly full ring is bridged as before
    assert gvg.detect_meet_point(scan.ranges[1:], scan.angle_min + scan.angle_increment,
                                 scan.angle_increment) == pytest.approx(1.0)

@pytest.mark.parametrize('centre', [90.0, 180.0], ids=['inside', 'across-the-seam'])
def test_a_wall_split_by_invalid_beams_is_no_meet_point(centre):
    # a full ring in a plain corridor (walls ahead and behind) with 30 deg of NaN beams
    # over the closest point of one wall: a mast masked by min_range, or no valid return.
    # The wall's beams either side read 1.04 m, within tolerance: were two obstacles,
    # a false meet point of radius 1.0, though the ring without the gap finds none
    angles = np.arange(-180.0, 180.0, 0.5)
    ranges = _corridor_ranges(angles - centre)
    inc = math.radians(0.5)
    assert gvg.detect_meet_point(ranges, -math.pi, inc) is None
    ranges[np.abs((angles - centre + 180.0) % 360.0 - 180.0) < 15.0] = np.nan
    assert gvg.nearest_obstacle_directions(ranges, -math.pi, inc)[1].size == 3
    assert gvg.detect_meet_point(ranges, -math.pi, inc) is None


@pytest.mark.parametrize('beams', [16, 18, 36])
@pytest.mark.parametrize('where', ['inside', 'at-the-seam', 'clockwise'])
def test_a_wall_split_by_one_invalid_beam_of_a_sparse_ring_is_one_wall(beams, where):
    # a sparse ring in a plain corridor, the beam on the closest point of one wall
    # invalid (a mast masked by min_range, fixed on the robot: every scan down such a
    # corridor). Its neighbours, 2 beams = min_separation or more apart, read within
    # tolerance: were two obstacles, every corridor scan a false meet point
    step = 360.0 / beams
    angles = -180.0 + step * np.arange(beams)
    centre = 0.0 if where == 'inside' else 180.0
    ranges = _corridor_ranges(angles - centre, half_width=0.8)
    ranges[int(np.argmin(np.abs((angles - centre + 180.0) % 360.0 - 180.0)))] = np.nan
    angle_min, inc = -math.pi, math.radians(step)
    if where == 'clockwise':
        ranges, angle_min, inc = ranges[::-1], math.pi - inc, -inc
    assert gvg.nearest_obstacle_directions(ranges, angle_min, inc)[1].size == 2
    assert gvg.detect_meet_point(ranges, angle_min, inc) is None


def test_one_invalid_beam_down_an_opening_of_a_sparse_ring_keeps_the_junction():
    # an 8-sonar ring at a crossing, one diagonal (down an opening) invalid: the walls
    # either side would meet nearer than they read, so they stay two walls
    angles = np.arange(-180.0, 180.0, 45.0)
    for k in range(8):
        ranges = np.where(np.isclose(angles % 90.0, 0.0), 1.0, 5.0)
        ranges[k] = np.nan
        assert gvg.detect_meet_point(ranges, -math.pi, math.radians(45.0)) == 1.0


def test_invalid_beams_away_from_the_nearest_walls_keep_a_meet_point():
    # a dead end: NaN down the open corridor behind, and single NaN beams in the walls
    scan = gvg.meet_point_scan(1.0, gvg.dead_end_directions(0.0), noise=0.0)
    ranges = scan.ranges.copy()
    ranges[np.abs(scan.angles) > math.radians(150)] = np.nan
    ranges[5::9] = np.nan
    assert gvg.detect_meet_point(ranges, scan.angle_min,
                                 scan.angle_increment) == pytest.approx(1.0)


def test_a_wall_across_the_wrap_point_is_one_obstacle_without_min_separation():
    # contiguous beams on both sides of angle_min = -pi join even when no gap is bridged
    scan = gvg.meet_point_scan(1.2, np.radians([180, -60, 60]), noise=0.0)
    assert _dirs(scan, min_separation=0.0)[1].size == 3


def test_a_wall_across_the_wrap_point_split_by_one_noisy_beam_is_one_obstacle():
    scan = gvg.meet_point_scan(1.2, np.radians([180, -60, 60]), noise=0.0)
    ranges = scan.ranges.copy()
    ranges[-1] = 3.0          # the last beam (just before angle_min + 2 pi) reads far
    _, dirs = gvg.nearest_obstacle_directions(ranges, scan.angle_min, scan.angle_increment)
    assert sorted(np.round(np.degrees(dirs)).tolist()) == [-180.0, -60.0, 60.0]


def test_a_meet_scan_while_at_a_place_restarts_the_exit_count():
    # exit_after=2 needs two *consecutive* corridor scans: None, meet, None is no exit
    d = gvg.PlaceVisitDetector(exit_after=2)
    assert [d.update(x) for x in [1.0, None, 1.0, None, 1.2]] == [1.0, None, None, None, None]
    assert d.visits == 1 and d.at_place


def test_zero_ranges_are_no_readings():
    scan = _t_junction(1.4)
    ranges = scan.ranges.copy()
    ranges[[20, 40, 60]] = 0.0                      # invalid beams some drivers report
    assert gvg.detect_meet_point(ranges, scan.angle_min, scan.angle_increment) == \
        pytest.approx(1.4)


def test_directions_are_wrapped_into_minus_pi_to_pi():
    scan = _t_junction(1.4)          # walls at -90, 0 and 90 deg from angle_min = -pi
    _, dirs = gvg.nearest_obstacle_directions(scan.ranges, 0.0, scan.angle_increment)
    assert np.all((dirs >= -math.pi) & (dirs < math.pi))
    assert sorted(np.round(np.degrees(dirs)).tolist()) == [-180.0, -90.0, 90.0]


def test_dead_end_walls_end_at_the_corners_and_leave_the_corridor_behind_open():
    # side walls +-90 deg: each reaches at most half-way to the front wall (45 deg);
    # towards the open side they stop there as well, however wide wall_half_extent is
    scan = gvg.meet_point_scan(1.0, gvg.dead_end_directions(0.0),
                               wall_half_extent=math.radians(80), noise=0.0)
    behind = np.abs(np.abs(scan.angles) - math.pi) <= math.radians(40)
    assert behind.sum() >= 10
    assert np.all(scan.ranges[behind] == 4.0)        # open_range = max(4 r, r + 2)
    assert _detect(scan) == pytest.approx(1.0)


def test_simulated_ranges_are_clipped_to_the_sensor_limits():
    c = gvg.corridor_scan(1.0, heading=0.0, open_range=50.0, noise=0.0)
    assert c.ranges.max() == c.range_max == 10.0
    m = gvg.meet_point_scan(0.1, n_directions=3, noise=0.2, seed=0)
    assert m.ranges.min() == m.range_min == 0.05


@pytest.mark.parametrize('noise', [0.016, 0.04])
def test_a_tolerance_five_times_the_range_noise_separates_places_from_corridors(noise):
    # The rule the traversal's range_noise and the detector's tolerance document.
    rng = np.random.default_rng(11)
    tolerance = max(gvg.DEFAULT_TOLERANCE, 5 * noise)
    missed = false = 0
    for _ in range(200):
        degree = int(rng.integers(1, 5))
        dirs = (gvg.junction_directions(degree, seed=rng) if degree >= 3
                else gvg.dead_end_directions(rng.uniform(0, 2 * math.pi)))
        meet = gvg.meet_point_scan(rng.uniform(1.1, 2.2), dirs, noise=noise, seed=rng)
        missed += gvg.detect_meet_point(meet.ranges, meet.angle_min, meet.angle_increment,
                                        tolerance=tolerance) is None
        corridor = gvg.corridor_scan(rng.uniform(0.8, 1.25), noise=noise, seed=rng)
        false += gvg.detect_meet_point(corridor.ranges, corridor.angle_min,
                                       corridor.angle_increment,
                                       tolerance=tolerance) is not None
    assert (missed, false) == (0, 0)


def test_the_default_tolerance_is_not_enough_for_much_noisier_scans():
    rng = np.random.default_rng(11)
    scans = [gvg.corridor_scan(1.0, noise=0.05, seed=rng) for _ in range(100)]
    false = sum(gvg.detect_meet_point(s.ranges, s.angle_min, s.angle_increment) is not None
                for s in scans)
    assert false >= 5
