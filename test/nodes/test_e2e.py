"""End to end: the console scripts as processes, the map fetched by a late client.

:func:`topomap_ros.demo.run_pipeline` starts ``mapper`` (+ ``place_detector`` in sensors
mode) and ``traversal`` as subprocesses of this environment, waits until the traversal
has exited and the mapper has processed every fingerprint (its ``/diagnostics``), and only
then subscribes to ``topological_map`` (reliable + transient local): the map arrives only
because it is latched. Three inputs: simulated sensors through the place detector,
database fingerprints straight from the traversal, and a replay of a bag synthesised with
:func:`topomap_ros.bag.synth_bag`. Fixed seeds throughout.
"""

from __future__ import annotations

import re

import networkx as nx
import pytest

pytest.importorskip('rclpy')

from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: E402
from topomap_ros.demo import run_pipeline  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(150)]

SEED = 1
# The next seed, for the database inputs: seed 1 is the one of seeds 1-20 whose database
# fingerprints map wrong (README, "The demo"), and its test below stays a strict xfail.
NEXT_SEED = 2
LENGTH = 300       # the demo's (DEMO_LENGTH)
# Fused sonar + colour: the kind the particle filter maps best. Sonar alone cannot be
# identified at n = 5 even without noise (Table 2's look-alike places).
KIND = 'both'

_runs: dict[tuple[str, int], object] = {}


def _run(mode: str, seed: int = SEED):
    if (mode, seed) not in _runs:
        # start_delay 2.5 s: every reader is matched before the first visit even on a
        # loaded machine (ground truth arrives live, volatile). Fast rates for speed:
        # 400 scans/s (80 visits/s) or 200 fingerprints/s.
        _runs[mode, seed] = run_pipeline(seed=seed, length=LENGTH, kind=KIND, mode=mode,
                                   rate=400.0 if mode == 'sensors' else 200.0,
                                   timeout=90, start_delay=2.5, reinduce=True)
    res = _runs[mode, seed]
    if not res.ok:
        pytest.fail(f'pipeline: {res.problem}')   # not an AssertionError: no xfail hides it
    return res


def _check_pipeline(res) -> nx.Graph:
    # pytest.fail, not an AssertionError: the xfail of the isomorphism test below must
    # not hide a broken pipeline
    try:
        return _pipeline_checks(res)
    except AssertionError as exc:
        pytest.fail(f'pipeline: {exc}')


def _pipeline_checks(res) -> nx.Graph:
    data = res.map_data
    assert data['schema'] == 'topomap_ros/map/1'
    assert data['kind'] == 'sonar_radius+rgb_hist_5x5x5' and data['n'] == 5
    assert res.visits == LENGTH
    assert res.truth_complete, (len(res.true_places), res.visits)
    assert res.one_per_visit, (res.fingerprints, res.visits)
    assert len(data['assignment']) == LENGTH
    G = res.graph
    assert set(data['assignment']) == set(G.nodes)
    for u, v in zip(data['assignment'], data['assignment'][1:]):
        assert G.has_edge(u, v)
    assert data['current_place'] == data['assignment'][-1]
    assert all(rc == 0 for rc in res.returncodes.values()), res.returncodes
    return G


@pytest.mark.parametrize('mode', ['sensors', 'fingerprints', 'bag'])
def test_pipeline_maps_every_visit(mode):
    _check_pipeline(_run(mode))


# raises=AssertionError: only the isomorphism check may fail; a crash or a timeout of
# the pipeline is a failure (its checks run before, in _check_pipeline)
_MINORITY = pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    'the replayed database fingerprints of seed 1 give a wrong map (pf-ablations fused: '
    '109/200 right at 100 steps; bench/e2e_seeds.py --length 300 after ~/reinduce: '
    'sensors mode 39/40, fingerprints mode 19/20 with seed 1 the miss); strict, so an improvement that makes this pass must drop it'))


# Seed 1 (fixed before any of these results): 300 visits, the demo's walk, and the map
# after ~/reinduce, as the demo shows it. It maps right from the detector's stream; the
# fingerprints and bag inputs of seed 1 are database fingerprints, not the detector's,
# and give a wrong map.
@pytest.mark.parametrize('mode', ['sensors', pytest.param('fingerprints', marks=_MINORITY),
                                  pytest.param('bag', marks=_MINORITY)])
def test_map_isomorphic_to_ground_truth(mode):
    _assert_isomorphic(mode, _run(mode))


# The database inputs end to end on the next seed: the traversal's published database
# fingerprints, and a bag of them replayed, give the true map (19 of seeds 1-20 do in
# fingerprints mode, bench/e2e_seeds.py --mode fingerprints; seed 1 is the miss).
@pytest.mark.parametrize('mode', ['fingerprints', 'bag'])
def test_database_inputs_of_the_next_seed_map_isomorphic_to_ground_truth(mode):
    _assert_isomorphic(mode, _run(mode, NEXT_SEED))


def _assert_isomorphic(mode: str, res) -> None:
    G = _check_pipeline(res)
    T = res.truth
    assert structure_isomorphic(G, T), (
        f'{mode}: map {G.number_of_nodes()} vertices / {G.number_of_edges()} edges, '
        f'truth {T.number_of_nodes()} / {T.number_of_edges()}, '
        f'partition accuracy {res.accuracy:.2f}')


@pytest.mark.timeout(120)
def test_a_refused_reinduce_fails_at_once_with_the_mappers_reason():
    # before: a walk shorter than n waited for a re-induced map until the deadline (the
    # demo's 180 s) and only then reported the refusal
    res = run_pipeline(seed=SEED, length=2, kind=KIND, mode='fingerprints', rate=200.0,
                       timeout=80, start_delay=1.0, reinduce=True)
    assert not res.ok
    assert res.problem.startswith('~/reinduce failed: ') and 'shorter than n=5' in res.problem
    assert res.online_map_data is not None and len(res.online_map_data['assignment']) == 2
    assert res.seconds < 40, res.seconds


def test_a_timeout_too_short_for_the_start_up_is_named_as_such():
    # before: "the traversal did not come up", as if a node had failed
    res = run_pipeline(seed=SEED, length=3, kind=KIND, mode='fingerprints', timeout=0.5)
    assert not res.ok
    # (the first line; the child's log follows). Which node the 0.5 s runs out on depends
    # on the machine: a fast one has the traversal up and the mapper not.
    first = res.problem.splitlines()[0]
    assert re.fullmatch(r'the (traversal|mapper) did not come up within the timeout \(0\.5 s\)',
                        first), first


@pytest.mark.timeout(180)
def test_a_node_slower_to_start_than_30_s_gets_the_whole_timeout(tmp_path, monkeypatch):
    # A slow computer: three processes importing numpy, SciPy, OpenCV and rclpy at once.
    # Before, a fixed 30 s ended the start-up ("the traversal did not come up in 30 s")
    # whatever --timeout said; here the traversal takes 32 s more to start.
    import topomap_ros.demo as demo
    real = demo.console_script

    def slow(name: str) -> str:
        if name != 'traversal':
            return real(name)
        script = tmp_path / 'slow_traversal'
        script.write_text(f'#!/bin/sh\nsleep 32\nexec "{real(name)}" "$@"\n')
        script.chmod(0o755)
        return str(script)

    monkeypatch.setattr(demo, 'console_script', slow)
    res = run_pipeline(seed=SEED, length=5, kind='sonar', mode='fingerprints', rate=200.0,
                       timeout=150, start_delay=0.5)
    assert res.ok, res.problem
    assert res.one_per_visit and len(res.map_data['assignment']) == 5
    assert res.seconds > 32


def test_the_demos_bag_replay_gives_the_traversal_only_what_bag_mode_reads(tmp_path):
    # before: seed, length and rate went to the traversal in bag mode too, and its log
    # warned that bag mode does not read them
    res = run_pipeline(seed=SEED, length=8, kind=KIND, mode='bag', rate=200.0, timeout=80,
                       start_delay=1.0, log_dir=tmp_path)
    assert res.ok, res.problem
    log = (tmp_path / 'traversal.log').read_text()
    assert 'replay' in log.lower(), log      # the traversal's log, not an empty file
    assert 'not read in bag mode' not in log, log
