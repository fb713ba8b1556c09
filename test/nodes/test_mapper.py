"""In-process tests of the mapper node: real DDS, one fresh rclpy context per test."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import threading
import time
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float32MultiArray, Int32, MultiArrayDimension, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.environments import random_traversal  # noqa: E402
from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: E402
from topomap_ros.core.particle_filter import (  # noqa: E402
    ParticleFilter, default_params, hausdorff_of_adjacency, induce_pf)
from topomap_ros.core.mapio import read_graphml, read_map_json, write_map_json  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402
from _nx_compat import node_link_graph  # noqa: E402
from _ros_spin import node_in_private_context  # noqa: E402
from topomap_ros.demo import config_dir  # noqa: E402
from topomap_ros.nodes.mapper import (  # noqa: E402
    REINDUCE_EVERY, SCHEMA, Mapper, canonical_kind)

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]


def _fingerprints(length: int, kind: str = 'sonar_radius', seed: int = 3) -> np.ndarray:
    walk = random_traversal(wean_hall.wean_graph(), length, seed=seed)
    return wean_hall.sample_fingerprints(walk, kind, seed=seed)


class Harness:
    """A mapper and a client node on one executor of a private context."""

    def __init__(self, **params) -> None:
        self.closed = False
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        # no idle or periodic re-induction unless a test asks: it would replace the online map
        overrides = [Parameter('diagnostics_period', value=0.1), Parameter('n', value=3),
                     Parameter('particles', value=5), Parameter('reinduce_idle', value=0.0),
                     Parameter('reinduce_every', value=0)]
        overrides = [p for p in overrides if p.name not in params]
        # a None value keeps the node's declared default
        overrides += [Parameter(k, value=v) for k, v in params.items() if v is not None]
        self.mapper = Mapper(context=self.ctx, parameter_overrides=overrides)
        self.client = Node('test_client', context=self.ctx)
        self.maps: list[dict] = []
        self.markers: list[MarkerArray] = []
        self.places: list[int] = []
        self.diags: list[dict[str, str]] = []
        self.messages: list[str] = []           # the statuses' messages, in order
        c = self.client
        c.create_subscription(String, 'topological_map',
                              lambda m: self.maps.append(json.loads(m.data)), conv.map_qos())
        c.create_subscription(MarkerArray, 'topological_map/markers', self.markers.append,
                              conv.map_qos())
        c.create_subscription(Int32, 'current_place', lambda m: self.places.append(m.data),
                              conv.event_qos())
        c.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                              conv.diagnostics_qos())
        self.pub = c.create_publisher(Float32MultiArray, 'place_fingerprint',
                                      conv.fingerprint_qos())
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.mapper)
        self.executor.add_node(c)
        assert self.spin_until(lambda: self.pub.get_subscription_count() > 0, 5.0)

    def _on_diag(self, arr: DiagnosticArray) -> None:
        for st in arr.status:
            if st.name.startswith('mapper'):
                self.diags.append({kv.key: kv.value for kv in st.values})
                self.messages.append(st.message)

    def spin_until(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return bool(cond())

    def publish(self, kind: str, values) -> None:
        self.pub.publish(conv.fingerprint_to_msg(kind, values))

    def publish_raw(self, label: str | None, data, size: int | None = None) -> None:
        msg = Float32MultiArray()
        if label is not None:
            n = len(data) if size is None else size
            msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
        msg.data = [float(v) for v in data]
        self.pub.publish(msg)

    def wait_assignment(self, length: int, timeout: float = 20.0) -> dict:
        ok = self.spin_until(lambda: self.maps and len(self.maps[-1]['assignment']) == length,
                             timeout)
        assert ok, (f'no map with {length} assignments; last had '
                    f'{len(self.maps[-1]["assignment"]) if self.maps else None}')
        return self.maps[-1]

    def call(self, service: str, timeout: float = 30.0) -> Trigger.Response:
        cli = self.client.create_client(Trigger, f'/mapper/{service}')
        assert self.spin_until(cli.service_is_ready, 5.0)
        fut = cli.call_async(Trigger.Request())
        assert self.spin_until(fut.done, timeout)
        self.client.destroy_client(cli)
        return fut.result()

    def diag_after(self, pred, timeout: float = 5.0) -> dict[str, str]:
        assert self.spin_until(lambda: self.diags and pred(self.diags[-1]), timeout), \
            self.diags[-1] if self.diags else 'no diagnostics'
        return self.diags[-1]

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.executor.shutdown()
        self.mapper.destroy_node()
        self.client.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def harness(request):
    made: list[Harness] = []

    def make(**params) -> Harness:
        h = Harness(**params)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def test_maps_every_fingerprint_and_publishes_map_markers_place(harness):
    h = harness()
    X = _fingerprints(30)
    for x in X:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(30)
    assert data['schema'] == SCHEMA
    assert data['n'] == 3 and data['kind'] == 'sonar_radius'
    assert data['processed'] == 30 and data['received'] == 30
    assert data['update'] >= 1
    assert abs(data['stamp'] - time.time()) < 60          # seconds of ROS time: no sim time
    G = node_link_graph(data)
    assert set(data['assignment']) == set(G.nodes)
    assert data['current_place'] == data['assignment'][-1]
    for u, v in zip(data['assignment'], data['assignment'][1:]):
        assert G.has_edge(u, v)                       # consecutive visits are adjacent
    # a vertex's label is the mean of the fingerprints (as sent: float32) mapped to it
    sent = X.astype(np.float32).astype(float)
    where = np.array(data['assignment'])
    for v, lab in G.nodes(data='label'):
        assert isinstance(lab, list)
        assert lab == pytest.approx(sent[where == v].mean(axis=0).tolist(), abs=1e-9)
    # the best particle's (all 30 are mapped, so the filter is the one published)
    assert data['weight'] == pytest.approx(h.mapper._pf.best().weight, abs=1e-12)
    assert 0.0 < data['weight'] <= 1.0
    assert data['consistency'] is None or data['consistency'] >= 0
    assert h.spin_until(lambda: h.places and h.places[-1] == data['current_place'], 5.0)

    # Markers: DELETEALL first, one sphere and one text per vertex, one line pair per edge.
    tag = str(data['update'])           # the markers of exactly this map
    assert h.spin_until(lambda: h.markers and h.markers[-1].markers[0].text == tag, 5.0)
    ms = h.markers[-1].markers
    assert ms[0].action == Marker.DELETEALL
    spheres = {m.id: m for m in ms if m.type == Marker.SPHERE}
    texts = {m.id: m for m in ms if m.type == Marker.TEXT_VIEW_FACING}
    lines = [m for m in ms if m.type == Marker.LINE_LIST]
    assert set(spheres) == set(texts) == set(G.nodes)
    assert len(lines) == 1 and len(lines[0].points) == 2 * G.number_of_edges()
    cur = spheres[data['current_place']]
    others = [m for i, m in spheres.items() if i != data['current_place']]
    assert all(cur.scale.x > m.scale.x for m in others)
    assert all((cur.color.r, cur.color.g) != (m.color.r, m.color.g) for m in others)
    assert texts[data['current_place']].text.startswith(f'{data["current_place"]}: ')
    assert texts[data['current_place']].text.endswith(' m')


def test_markers_follow_the_maps_with_use_sim_time_and_no_clock(harness):
    # before: the marker timer ran on ROS time, which stands at 0 without /clock, so
    # the maps were published and their markers never
    h = harness(use_sim_time=True)
    for x in _fingerprints(6):
        h.publish('sonar_radius', x)
    tag = str(h.wait_assignment(6)['update'])
    assert h.mapper.get_clock().now().nanoseconds == 0
    assert h.spin_until(lambda: h.markers and h.markers[-1].markers[0].text == tag, 5.0)
    assert h.diags == []                       # /diagnostics waits for /clock (warned)


def test_marker_positions_stay_put_across_updates(harness):
    h = harness()
    X = _fingerprints(25, seed=5)
    seen: dict[int, tuple[float, float]] = {}
    moved = []
    for i, x in enumerate(X):
        h.publish('sonar_radius', x)
        data = h.wait_assignment(i + 1)
        tag = str(data['update'])
        assert h.spin_until(lambda: h.markers and h.markers[-1].markers[0].text == tag, 5.0)
    for arr in h.markers:
        for m in arr.markers:
            if m.type != Marker.SPHERE:
                continue
            p = (m.pose.position.x, m.pose.position.y)
            if m.id in seen and seen[m.id] != p:
                moved.append((m.id, seen[m.id], p))
            seen.setdefault(m.id, p)
    assert len(h.markers) >= 25
    assert len(seen) >= 3
    assert not moved


def test_consistency_off_the_path_then_published_with_the_same_map(harness):
    h = harness()
    every: list[dict] = []                  # depth 100: both messages of an update
    h.client.create_subscription(String, 'topological_map',
                                 lambda m: every.append(json.loads(m.data)),
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    X = _fingerprints(20, seed=4)
    for i, x in enumerate(X):
        h.publish('sonar_radius', x)
        h.wait_assignment(i + 1)
        h.spin_until(lambda: False, 0.05)            # idle time for the worker
    assert h.spin_until(lambda: every and len(every[-1]['assignment']) == len(X) and
                        every[-1]['consistency'] is not None, 5.0)
    by_update: dict[int, list[dict]] = {}
    for m in every:
        by_update.setdefault(m['update'], []).append(m)
    pairs = 0
    for update, ms in by_update.items():
        assert len(ms) <= 2, update
        if len(ms) == 2:            # published before it was computed, then completed
            pairs += 1
            assert ms[0]['consistency'] is None
            assert ms[1]['consistency'] is not None and ms[1]['consistency'] >= 0
            assert {k: v for k, v in ms[1].items() if k != 'consistency'} == \
                {k: v for k, v in ms[0].items() if k != 'consistency'}
    assert pairs >= 5, [(u, [m['consistency'] for m in ms]) for u, ms in by_update.items()]
    last = every[-1]
    assert len(last['assignment']) == len(X)
    # the value is the filter's own Hausdorff distance of that map
    assert last['consistency'] == pytest.approx(h.mapper._pf.best().consistency, abs=1e-12)
    d = h.diag_after(lambda d: d.get('consistency_update') == str(last['update']))
    assert float(d['consistency']) == pytest.approx(last['consistency'], abs=1e-4)
    assert math.isfinite(float(d['consistency_ms']))


def test_mapping_goes_on_while_a_consistency_is_computed(harness, monkeypatch):
    # On a long history one consistency takes seconds; it used to hold the worker's
    # lock, so no fingerprint was mapped or published until it was done.
    armed, started, release = threading.Event(), threading.Event(), threading.Event()
    real = ParticleFilter.hausdorff_task

    def slow(self, p):
        task = real(self, p)

        def run():
            # any thread but the executor's: the old worker computed it itself
            if armed.is_set() and threading.current_thread() is not threading.main_thread():
                started.set()
                release.wait(10.0)
            return task()
        return run

    monkeypatch.setattr(ParticleFilter, 'hausdorff_task', slow)
    h = harness()
    X = _fingerprints(15, seed=5)
    try:
        for i, x in enumerate(X[:6]):
            h.publish('sonar_radius', x)
            h.wait_assignment(i + 1)
        armed.set()
        h.publish('sonar_radius', X[6])
        h.wait_assignment(7)
        assert h.spin_until(started.is_set, 5.0)   # a computation is under way
        for i, x in enumerate(X[7:], start=8):
            h.publish('sonar_radius', x)
            h.wait_assignment(i, timeout=5.0)      # mapped and published meanwhile
        assert not release.is_set() and h.maps[-1]['consistency'] is None
    finally:
        release.set()
    # the computation in the way is superseded; the latest map still gets its own
    assert h.spin_until(lambda: h.maps[-1]['consistency'] is not None, 10.0)
    assert len(h.maps[-1]['assignment']) == len(X)
    assert h.maps[-1]['consistency'] == pytest.approx(h.mapper._pf.best().consistency,
                                                      abs=1e-12)


def test_save_map_computes_a_pending_consistency(harness, tmp_path):
    target = tmp_path / 'map.json'
    h = harness(map_path=str(target))
    h.mapper._cons_next = time.perf_counter() + 1e6     # the worker never gets to it
    X = _fingerprints(15, seed=6)
    for x in X:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(len(X))
    h.spin_until(lambda: False, 0.3)
    assert h.maps[-1]['consistency'] is None
    assert h.call('save_map').success
    _, meta = read_map_json(target)
    assert meta['consistency'] is not None and meta['consistency'] >= 0
    assert meta['consistency'] == pytest.approx(h.mapper._pf.best().consistency, abs=1e-12)
    # and the published map is completed too
    assert h.spin_until(lambda: h.maps[-1]['consistency'] is not None, 5.0)
    assert h.maps[-1]['update'] == data['update']
    assert h.maps[-1]['consistency'] == meta['consistency']


def test_bad_messages_are_counted_dropped_and_good_ones_still_mapped(harness):
    h = harness()
    X = _fingerprints(12)
    h.publish('sonar_radius', X[0])                  # fixes the kind
    h.publish('rgb_hist_5x5x5', np.full(125, 1 / 125))   # wrong kind
    h.publish_raw('sonar_radius', [1.0, 2.0])       # wrong length
    h.publish_raw('sonar_radius', [float('nan')])   # NaN
    h.publish_raw('sonar_radius', [])               # empty
    h.publish_raw(None, [1.2])                      # no kind label
    h.publish_raw('sonar_radius', [1.2], size=3)    # layout size != data length
    h.publish_raw('no_such_kind', [1.2])            # unknown kind
    # thousands of digits: int() refused them with a ValueError that ended the node
    h.publish_raw('rgb_hist_' + 'x'.join(['9' * 5000] * 3), [1.2])
    h.publish_raw(' sonar_radius', X[1])            # another spelling of the kind: mapped
    for x in X[2:]:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(len(X))
    assert data['received'] == len(X) + 8
    d = h.diag_after(lambda d: d.get('processed') == str(len(X)) and d.get('dropped') == '8')
    for cause, count in (('wrong_kind', 1), ('wrong_length', 1), ('not_finite', 1),
                         ('empty', 1), ('no_kind', 1), ('bad_layout', 1), ('unknown_kind', 2)):
        assert d[f'problem/{cause}'] == str(count), (cause, d)
    assert d['received'] == str(len(X) + 8)
    assert d['queue'] == '0' and d['kind'] == 'sonar_radius'
    assert int(d['vertices']) == len(set(data['assignment']))
    assert float(d['update_ms_median']) > 0 and float(d['latency_ms_p95']) > 0


def test_values_a_kind_cannot_have_are_dropped_as_bad_value(harness):
    # before: mapped, giving vertices at -3 m or 3e38 m and histograms summing to 100
    h = harness()
    X = _fingerprints(6)
    h.publish('sonar_radius', X[0])
    for bad in ([-3.0], [0.0], [3e38]):
        h.publish_raw('sonar_radius', bad)
    for x in X[1:]:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(len(X))
    assert all(float(v['label'][0]) > 0.5 for v in data['nodes'])
    d = h.diag_after(lambda d: d.get('dropped') == '3' and d.get('processed') == str(len(X)))
    assert d['problem/bad_value'] == '3'
    c = harness(kind='rgb_hist_5x5x5')
    for bins in (np.full(125, 100 / 125), np.r_[-1.0, np.full(124, 2 / 124)]):
        c.publish_raw('rgb_hist_5x5x5', bins)
    c.publish('rgb_hist_5x5x5', np.full(125, 1 / 125))
    c.wait_assignment(1)
    assert c.diag_after(lambda d: d.get('dropped') == '2')['problem/bad_value'] == '2'


def test_a_best_effort_fingerprint_publisher_is_counted_as_incompatible(harness):
    h = harness()
    h.client.create_publisher(Float32MultiArray, 'place_fingerprint',
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    h.diag_after(lambda d: d.get('problem/incompatible_qos') == '1')
    # a publisher's QoS, not a bad message (before: '1 bad input(s)', as the other nodes)
    assert h.mapper._diag.status().message == 'OK (1 QoS mismatch(es) in total)'
    h.publish('sonar_radius', [1.2])              # the reliable publisher still maps
    h.wait_assignment(1)


def test_kind_parameter_fixes_the_kind(harness):
    h = harness(kind='colour')
    X = _fingerprints(5, kind='rgb_hist_5x5x5')
    h.publish('sonar_radius', [1.3])
    for x in X:
        h.publish('rgb_hist_5x5x5', x)
    data = h.wait_assignment(5)
    assert data['kind'] == 'rgb_hist_5x5x5'
    d = h.diag_after(lambda d: d.get('problem/wrong_kind') == '1')
    assert d['dropped'] == '1'
    tag = str(data['update'])
    assert h.spin_until(lambda: h.markers and h.markers[-1].markers[0].text == tag, 5.0)
    text = [m.text for m in h.markers[-1].markers if m.type == Marker.TEXT_VIEW_FACING]
    assert text and all('hist[125]' in t for t in text)


def test_a_started_mapper_latches_an_empty_map_before_any_fingerprint(harness):
    h = harness()
    assert h.spin_until(lambda: h.maps, 5.0)
    first = h.maps[0]
    assert first['nodes'] == [] and first['current_place'] == -1 and first['update'] == 1
    assert first['processed'] == 0
    for x in _fingerprints(4):
        h.publish('sonar_radius', x)
    assert h.wait_assignment(4)['update'] > 1


def test_late_subscriber_gets_the_map(harness):
    h = harness()
    for x in _fingerprints(8):
        h.publish('sonar_radius', x)
    first = h.wait_assignment(8)
    # the map's re-publication with its consistency must not race the late subscriber
    h.diag_after(lambda d: d.get('consistency_update') == str(first['update']))
    late = Node('late_client', context=h.ctx)
    got: list[dict] = []
    marks: list[MarkerArray] = []
    late.create_subscription(String, 'topological_map', lambda m: got.append(json.loads(m.data)),
                             conv.map_qos())
    late.create_subscription(MarkerArray, 'topological_map/markers', marks.append,
                             conv.map_qos())
    h.executor.add_node(late)
    try:
        assert h.spin_until(lambda: got and marks, 5.0)
        assert len(got) == 1 and got[0]['update'] == h.maps[-1]['update']
        assert got[0]['assignment'] == first['assignment']
    finally:
        h.executor.remove_node(late)
        late.destroy_node()


def replayed(hist):
    """What ~/reinduce computes with the harness's parameters: the replay over the
    history as received (float32 messages)."""
    return induce_pf(np.asarray(hist, np.float32).astype(float), 3, mode='replay',
                     particles=5, seed=0, space=FingerprintSpace('sonar_radius'))


def _reinduces_at(h, X, start: int, k: int, done: int) -> None:
    """Publish ``X[start:k]`` one at a time: no re-induction after the ``done`` ones
    before the k-th fingerprint, then one whose map is the replay of ``X[:k]``."""
    for t in range(start, k - 1):
        h.publish('sonar_radius', X[t])
        h.wait_assignment(t + 1)
    assert not h.spin_until(
        lambda: h.diags and h.diags[-1].get('reinductions', '0') != str(done), 1.0)
    h.publish('sonar_radius', X[k - 1])
    h.diag_after(lambda d: d.get('reinductions') == str(done + 1), 30.0)  # process first
    want = replayed(X[:k]).assignment
    assert h.spin_until(lambda: h.maps[-1]['assignment'] == want, 5.0)


def test_reinduce_every_k_fingerprints_without_an_idle_pause(harness):
    # a robot that never stops: reinduce_idle 0 (as the harness sets), reinduce_every 20
    h = harness(reinduce_every=20)
    X = _fingerprints(45, seed=12)
    _reinduces_at(h, X, 0, 20, 0)
    _reinduces_at(h, X, 20, 40, 1)


def test_by_default_a_mapper_never_idle_reinduces_every_50_fingerprints(harness):
    # the declared default and the shipped config agree
    cfg = yaml.safe_load((config_dir() / 'mapper.yaml').read_text())
    assert cfg['/**']['ros__parameters']['reinduce_every'] == REINDUCE_EVERY == 50
    h = harness(reinduce_every=None)
    assert h.mapper.get_parameter('reinduce_every').value == 50
    _reinduces_at(h, _fingerprints(50, seed=13), 0, 50, 0)


def test_idle_reinduction_publishes_the_replayed_map(harness):
    h = harness(reinduce_idle=0.3)
    X = _fingerprints(30, seed=11)
    for x in X:
        h.publish('sonar_radius', x)
    online = h.wait_assignment(30)
    assert h.spin_until(lambda: h.maps[-1]['update'] > online['update'], 15.0)
    first = h.maps[-1]
    assert first['assignment'] == replayed(X).assignment
    assert first['processed'] == 30
    d = h.diag_after(lambda d: d.get('reinductions') == '1')
    assert float(d['reinduce_s']) > 0
    # nothing new: no second re-induction
    assert not h.spin_until(lambda: h.maps[-1]['update'] > first['update'], 1.5)
    # one more fingerprint: the online filter goes on from the replayed map, then the
    # history of 31 is re-induced once idle
    h.publish('sonar_radius', X[0])
    h.wait_assignment(31)
    want = replayed(np.vstack([X, X[:1]])).assignment
    assert h.spin_until(lambda: h.maps[-1]['assignment'] == want, 15.0)
    # longer than reinduce_max_history: left to the service
    h.mapper.set_parameters([Parameter('reinduce_max_history', value=31)])
    last = h.maps[-1]['update']
    h.publish('sonar_radius', X[1])
    h.wait_assignment(32)
    assert not h.spin_until(lambda: h.maps[-1]['update'] > last + 1, 1.5)
    assert h.call('reinduce').success


def test_save_reinduce_reset_services(harness, tmp_path):
    target = tmp_path / 'sub' / 'map.json'
    h = harness(map_path=str(target))
    resp = h.call('save_map')
    assert not resp.success and 'no map' in resp.message
    resp = h.call('reinduce')
    assert not resp.success and 'shorter than n' in resp.message

    X = _fingerprints(25, seed=7)
    for x in X:
        h.publish('sonar_radius', x)
    online = h.wait_assignment(25)

    resp = h.call('save_map')
    assert resp.success, resp.message
    G, meta = read_map_json(target)
    assert meta['schema'] == SCHEMA and meta['n'] == 3 and len(meta['assignment']) == 25
    assert meta['kind'] == 'sonar_radius'
    assert G.number_of_nodes() == len(online['nodes'])
    assert isinstance(G.nodes[next(iter(G.nodes))]['label'], np.ndarray)
    gml = read_graphml(target.with_suffix('.graphml'))
    assert nx.is_isomorphic(gml, G)

    before = h.maps[-1]['update']
    resp = h.call('reinduce')
    assert resp.success, resp.message
    assert 'replayed 25 fingerprints' in resp.message
    assert h.spin_until(lambda: h.maps[-1]['update'] > before, 5.0)
    re = h.maps[-1]
    assert len(re['assignment']) == 25 and re['n'] == 3
    RG = node_link_graph(re)
    assert set(re['assignment']) == set(RG.nodes)
    assert re['current_place'] == re['assignment'][-1]
    # the online filter continues from the re-induced map
    h.publish('sonar_radius', X[0])
    after = h.wait_assignment(26)
    assert after['assignment'][:25] == re['assignment']

    resp = h.call('reset')
    assert resp.success, resp.message
    # an empty map replaces the latched one: a late subscriber gets no pre-reset map
    assert h.spin_until(lambda: h.maps[-1]['nodes'] == [], 5.0)
    late = []
    h.client.create_subscription(String, 'topological_map',
                                 lambda m: late.append(json.loads(m.data)), conv.map_qos())
    assert h.spin_until(lambda: late, 5.0)
    assert late == [h.maps[-1]] and late[0]['assignment'] == [] and late[0]['edges'] == []
    assert late[0]['current_place'] == -1 and late[0]['kind'] is None   # the next one's
    assert late[0]['update'] > after['update'] and late[0]['schema'] == SCHEMA
    assert h.spin_until(lambda: [m.action for m in h.markers[-1].markers] == [Marker.DELETEALL],
                        5.0)
    for x in X[:4]:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(4)
    assert data['processed'] == 30        # counted over the node's life
    d = h.diag_after(lambda d: d.get('history') == '4')
    assert d['processed'] == '30'


def test_parameters_validated_and_applied(harness):
    h = harness()
    m = h.mapper

    def set_(name, value):
        return m.set_parameters([Parameter(name, value=value)])[0]

    r = set_('n', 4)
    assert not r.successful and 'odd' in r.reason
    r = set_('psi', -0.1)
    assert not r.successful and 'psi' in r.reason
    r = set_('sigma_l', -1.0)
    assert not r.successful
    r = set_('particles', 0)
    assert not r.successful
    r = set_('kind', 'sonarish')
    assert not r.successful and 'sonarish' in r.reason
    r = set_('initial_map', '/no/such/map.json')
    assert not r.successful and 'not a file' in r.reason
    r = set_('queue_depth', 5)
    assert not r.successful                       # read-only
    r = set_('gram_weight', -0.5)
    assert not r.successful and 'gram_weight' in r.reason
    assert m.get_parameter('n').value == 3
    assert m._filter_kwargs()['gram_weight'] is None   # -1: the kind's default

    h.publish('sonar_radius', [1.2])
    h.wait_assignment(1)
    assert set_('psi', 0.3).successful
    assert m._pf.psi == pytest.approx(0.3)        # live
    assert set_('sigma_l', 0.07).successful
    assert m._pf.sigma_l == pytest.approx(0.07)
    assert set_('n', 5).successful and set_('particles', 7).successful
    assert set_('gram_weight', 2.5).successful
    assert m._filter_kwargs()['gram_weight'] == 2.5
    assert m._pf.n == 3                           # takes effect at the reset
    assert h.call('reset').success
    for x in _fingerprints(6):
        h.publish('sonar_radius', x)
    data = h.wait_assignment(6)
    assert data['n'] == 5 and m._pf.n == 5 and m._pf.particles == 7
    assert m._pf.psi == pytest.approx(0.3)
    assert set_('psi', 0.0).successful            # back to the kind's default
    assert m._pf.psi == pytest.approx(default_params(m._pf.space)['psi'])


def test_save_map_without_a_map_says_why(harness, tmp_path):
    # before: "no fingerprint received" also after a bad one, and after a reset that
    # followed 10 mapped ones
    h = harness(map_path=str(tmp_path / 'map.json'))
    assert h.call('save_map').message == ('not saved (no file replaced): no map yet (no '
                                          'fingerprint received)')
    h.publish_raw('sonar_radius', [])                       # empty: dropped
    h.diag_after(lambda d: d['dropped'] == '1')
    assert h.call('save_map').message.endswith('no map yet (no fingerprint mapped)')
    for x in _fingerprints(10):
        h.publish('sonar_radius', x)
    h.wait_assignment(10)
    assert h.call('reset').success
    resp = h.call('save_map')
    assert not resp.success
    assert resp.message.endswith('no map yet (no fingerprint mapped since the reset)')
    assert not (tmp_path / 'map.json').exists()


@pytest.mark.skipif(not Path('/proc/self').is_dir(), reason='needs /proc')
def test_save_map_into_a_folder_it_cannot_make_or_write_names_the_folder(harness, tmp_path,
                                                                         monkeypatch):
    import topomap_ros.core.mapio as mapio
    h = harness(map_path='/proc/nope/map.json')      # no folder can be made in /proc
    for x in _fingerprints(5):
        h.publish('sonar_radius', x)
    h.wait_assignment(5)
    # before: "[Errno 2] No such file or directory: '/proc/nope'"
    assert h.call('save_map').message == (
        "not saved (no file replaced): map_path's folder /proc/nope does not exist and "
        'cannot be made')
    # a folder that exists but takes no file (root writes anywhere: a refusing mkstemp)
    folder = tmp_path / 'maps'
    folder.mkdir()
    assert h.mapper.set_parameters([Parameter('map_path', value=str(folder / 'm.json'))]
                                   )[0].successful

    def refused(*args, **kwargs):
        raise PermissionError(13, 'Permission denied')
    monkeypatch.setattr(mapio.tempfile, 'mkstemp', refused)
    assert h.call('save_map').message == (
        f"not saved (no file replaced): map_path's folder {folder} is not writable "
        f'(permission denied)')
    monkeypatch.undo()
    assert h.call('save_map').success and list(folder.iterdir())


def _shutdown_log(capfd, h) -> list[str]:
    capfd.readouterr()
    h.mapper.shutdown()
    return [ln for ln in capfd.readouterr().err.splitlines() if 'shutdown' in ln]


def test_save_on_shutdown_with_nothing_to_save_is_info(harness, tmp_path, capfd):
    # before: "[ERROR] map not saved on shutdown" for a mapper stopped before any
    # fingerprint, which is normal
    h = harness(map_path=str(tmp_path / 'map.json'), save_on_shutdown=True)
    lines = _shutdown_log(capfd, h)
    assert len(lines) == 1 and '[INFO]' in lines[0], lines
    assert lines[0].endswith('nothing to save on shutdown: no map yet (no fingerprint '
                             'received)')
    # with an initial map there is a map to save: that one
    start = tmp_path / 'start.json'
    G = nx.path_graph(3)
    nx.set_node_attributes(G, {v: np.array([1.0 + v]) for v in G}, 'label')
    write_map_json(start, G, n=3, assignment=[], extra={'kind': 'sonar_radius'})
    h2 = harness(map_path=str(tmp_path / 'map.json'), save_on_shutdown=True,
                 initial_map=str(start))
    capfd.readouterr()
    h2.mapper.shutdown()
    assert 'map saved to' in capfd.readouterr().err
    # a save that fails stays an error (a file in the folder's place, made after the
    # path was accepted)
    h3 = harness(map_path=str(tmp_path / 'file' / 'map.json'), save_on_shutdown=True,
                 initial_map=str(start))
    (tmp_path / 'file').write_text('')
    lines = _shutdown_log(capfd, h3)
    assert len(lines) == 1 and '[ERROR]' in lines[0], lines
    assert 'map not saved on shutdown (no file replaced)' in lines[0]


def test_failed_reset_leaves_the_session_as_it_was(harness, tmp_path):
    h = harness(kind='sonar_radius')
    for x in _fingerprints(5):
        h.publish('sonar_radius', x)
    h.wait_assignment(5)
    sonar = nx.Graph([(0, 1)])
    nx.set_node_attributes(sonar, {0: np.array([1.0]), 1: np.array([2.0])}, 'label')
    write_map_json(tmp_path / 'start.json', sonar, extra={'kind': 'sonar_radius'})
    m = h.mapper
    assert m.set_parameters([Parameter('initial_map',
                                       value=str(tmp_path / 'start.json'))])[0].successful
    # the file is replaced after it was accepted: a readable map, of another kind
    colour = nx.Graph([(0, 1)])
    nx.set_node_attributes(colour, {v: np.full(125, 1 / 125) for v in colour}, 'label')
    write_map_json(tmp_path / 'start.json', colour, extra={'kind': 'rgb_hist_5x5x5'})
    resp = h.call('reset')
    assert not resp.success and 'reset failed' in resp.message
    assert m._kind == 'sonar_radius' and m._history_len() == 5
    h.publish('sonar_radius', _fingerprints(6)[5])  # still mapped, into the same session
    assert len(h.wait_assignment(6)['assignment']) == 6


def test_parameters_the_filter_or_the_saving_cannot_use_are_rejected(harness, tmp_path):
    h = harness()
    m = h.mapper
    for name, value, words in (('sigma_l', 1e-300, 'sigma_l must be >= 1e-06'),
                               ('sigma_c', 1e-9, 'sigma_c must be >= 1e-06'),
                               ('map_path', '', 'map_path must name the JSON file'),
                               ('map_path', str(tmp_path / 'm.graphml'), 'JSON file'),
                               ('map_path', str(tmp_path), 'is a folder'),
                               # before: saved as the files 'new' and 'new.graphml'
                               ('map_path', f'{tmp_path}/new/', 'is a folder'),
                               ('frame_id', '', 'frame_id must be a tf2 frame name'),
                               ('frame_id', '/map', 'no leading /')):
        r = m.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and words in r.reason, (name, r.reason)
    (tmp_path / 'bad.json').write_text('{"nodes": [{"id": 0}], "edges": []}')
    r = m.set_parameters([Parameter('initial_map', value=str(tmp_path / 'bad.json'))])[0]
    assert not r.successful and 'label' in r.reason
    with pytest.raises(InputError, match='must name the JSON file'):
        m.save_map(tmp_path / 'm.graphml')
    with pytest.raises(InputError, match='is a folder'):
        m.save_map(tmp_path)
    with pytest.raises(InputError, match='is a folder'):
        m.save_map(f'{tmp_path}/new/')
    assert not (tmp_path / 'new').exists()
    (tmp_path / 'file').write_text('x')
    with pytest.raises(InputError, match='is not a folder'):
        m.save_map(tmp_path / 'file' / 'm.json')


def test_a_map_path_whose_folder_cannot_be_made_is_refused_when_set(harness, tmp_path):
    # before: accepted, and each save (the shutdown's too) failed with "is not a folder"
    h = harness()
    m = h.mapper
    (tmp_path / 'notes').write_text('')
    (tmp_path / 'gone').symlink_to(tmp_path / 'nowhere')
    for value, blocked in ((tmp_path / 'notes' / 'm.json', tmp_path / 'notes'),
                           (tmp_path / 'notes' / 'a' / 'b' / 'm.json', tmp_path / 'notes'),
                           (tmp_path / 'gone' / 'm.json', tmp_path / 'gone')):
        r = m.set_parameters([Parameter('map_path', value=str(value))])[0]
        assert not r.successful
        assert r.reason == f"map_path '{value}': {blocked} is not a folder"
    assert m.get_parameter('map_path').value == 'topological_map.json'
    # a folder not made yet is made by the save: accepted, as a link to a folder is
    (tmp_path / 'to_dir').symlink_to(tmp_path)
    for value in (tmp_path / 'new' / 'deeper' / 'm.json', tmp_path / 'to_dir' / 'm.json'):
        assert m.set_parameters([Parameter('map_path', value=str(value))])[0].successful
    for x in _fingerprints(5):
        h.publish('sonar_radius', x)
    h.wait_assignment(5)
    assert h.call('save_map').success and (tmp_path / 'm.json').is_file()
    assert m.set_parameters([Parameter('map_path', value=str(
        tmp_path / 'new' / 'deeper' / 'm.json'))])[0].successful
    assert h.call('save_map').success and (tmp_path / 'new' / 'deeper' / 'm.json').is_file()
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(InputError, match=r"^map_path '.*': .*notes is not a folder$"):
            Mapper(context=ctx, node_name='mapper_s', parameter_overrides=[
                Parameter('map_path', value=str(tmp_path / 'notes' / 'm.json'))])
    finally:
        rclpy.shutdown(context=ctx)


def test_bad_startup_parameters_raise():
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        with pytest.raises(InputError, match='odd'):
            Mapper(context=ctx, parameter_overrides=[Parameter('n', value=4)])
        with pytest.raises(InputError, match='not a file'):
            Mapper(context=ctx, node_name='mapper2',
                   parameter_overrides=[Parameter('initial_map', value='/no/such.json')])
        with pytest.raises(InputError, match='sigma_l must be >= 1e-06'):
            Mapper(context=ctx, node_name='mapper3',
                   parameter_overrides=[Parameter('sigma_l', value=1e-300)])
        with pytest.raises(InputError, match='frame_id must be a tf2 frame name'):
            Mapper(context=ctx, node_name='mapper4',
                   parameter_overrides=[Parameter('frame_id', value=' ')])
    finally:
        rclpy.shutdown(context=ctx)


def test_startup_reads_the_initial_map_once_and_names_the_parameter(tmp_path, monkeypatch):
    import topomap_ros.nodes.mapper as mapper_mod
    good = tmp_path / 'start.json'
    G = nx.path_graph(3)
    nx.set_node_attributes(G, {v: np.array([1.0 + v]) for v in G}, 'label')
    write_map_json(good, G, extra={'kind': 'sonar_radius'})
    (tmp_path / 'bad.json').write_text('{"nodes": [{"id": 0}], "edges": []}')
    reads = []
    real = mapper_mod.read_map_json
    monkeypatch.setattr(mapper_mod, 'read_map_json',
                        lambda path: reads.append(path) or real(path))
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        m = Mapper(context=ctx, parameter_overrides=[Parameter('initial_map', value=str(good))])
        try:
            assert len(reads) == 1 and m._initial_graph.number_of_nodes() == 3
        finally:
            m.destroy_node()
        with pytest.raises(InputError, match='^initial_map: .*label'):
            Mapper(context=ctx, node_name='mapper2', parameter_overrides=[
                Parameter('initial_map', value=str(tmp_path / 'bad.json'))])
    finally:
        rclpy.shutdown(context=ctx)


def test_initial_map_is_published_at_once_and_extended(harness, tmp_path):
    target = tmp_path / 'start.json'
    h = harness(map_path=str(target))
    X = _fingerprints(20, seed=11)
    for x in X:
        h.publish('sonar_radius', x)
    h.wait_assignment(20)
    assert h.call('save_map').success
    G0, _ = read_map_json(target)
    h.close()

    h2 = harness(initial_map=str(target))
    assert h2.spin_until(lambda: h2.maps, 5.0)
    first = h2.maps[0]
    assert first['kind'] == 'sonar_radius' and first['assignment'] == []
    # no fingerprint yet: where the robot is and how consistent the map is are unknown
    assert first['current_place'] == -1 and first['consistency'] is None
    assert nx.is_isomorphic(node_link_graph(first), G0)
    for x in X[:5]:
        h2.publish('sonar_radius', x)
    data = h2.wait_assignment(5)
    assert h2.spin_until(lambda: h2.maps[-1]['consistency'] is not None, 5.0)  # n = 3 grams
    assert set(G0.nodes) <= {n['id'] for n in data['nodes']}
    assert math.isfinite(data['weight'])
    # reset goes back to the initial map
    assert h2.call('reset').success
    assert h2.spin_until(lambda: h2.maps[-1]['assignment'] == [], 5.0)
    assert len(h2.maps[-1]['nodes']) == G0.number_of_nodes()
    assert Path(target).with_suffix('.graphml').is_file()


def test_namespace_moves_topics_and_services():
    ctx = Context()
    rclpy.init(context=ctx)
    m = Mapper(context=ctx, namespace='robot1',
               parameter_overrides=[Parameter('n', value=1), Parameter('particles', value=2)])
    c = Node('ns_client', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(m)
    ex.add_node(c)
    try:
        maps: list[dict] = []
        c.create_subscription(String, '/robot1/topological_map',
                              lambda msg: maps.append(json.loads(msg.data)), conv.map_qos())
        pub = c.create_publisher(Float32MultiArray, '/robot1/place_fingerprint',
                                 conv.fingerprint_qos())
        cli = c.create_client(Trigger, '/robot1/mapper/save_map')
        end = time.monotonic() + 5
        while time.monotonic() < end and not (pub.get_subscription_count() and
                                              cli.service_is_ready()):
            ex.spin_once(timeout_sec=0.02)
        assert pub.get_subscription_count() == 1 and cli.service_is_ready()
        pub.publish(conv.fingerprint_to_msg('sonar_radius', [1.2]))
        end = time.monotonic() + 5
        while time.monotonic() < end and not (maps and maps[-1]['assignment']):
            ex.spin_once(timeout_sec=0.02)     # after the empty map latched at start-up
        assert maps and maps[-1]['assignment'] == [0]
        names = dict(c.get_topic_names_and_types())
        assert '/robot1/topological_map/markers' in names and '/robot1/current_place' in names
    finally:
        ex.shutdown()
        m.destroy_node()
        c.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_filter_failure_is_counted_and_the_worker_keeps_mapping(harness):
    h = harness()
    X = _fingerprints(8)
    for x in X[:3]:
        h.publish('sonar_radius', x)
    h.wait_assignment(3)
    pf = h.mapper._pf
    real_update, calls = pf.update, []

    def failing_once(x):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError('injected filter bug')
        return real_update(x)

    pf.update = failing_once
    for x in X[3:]:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(len(X) - 1)      # every fingerprint but the failed one
    assert len(calls) == len(X) - 3
    # a report sent before the last update may arrive after the map: wait for the last
    d = h.diag_after(lambda d: d.get('problem/filter_error') == '1'
                     and d.get('processed') == str(len(X) - 1))
    assert d['history'] == str(len(X))      # the failed one stays for ~/reinduce
    assert len(data['assignment']) == len(X) - 1
    # before: "1 bad input(s) since the last report", for a bug of the filter's
    assert any(m.startswith('1 internal error(s) since the last report; last '
                            'filter_error: particle filter failed') for m in h.messages)
    assert h.spin_until(lambda: h.messages[-1] == 'OK (1 internal error(s) in total)', 5.0)
    with h.mapper._lock:                    # at its place in the history
        np.testing.assert_array_equal(h.mapper._history_rows(),
                                      np.asarray(X, np.float32).astype(float))
    resp = h.call('reinduce')
    assert resp.success and resp.message.startswith(f'replayed {len(X)} fingerprints')
    assert h.mapper._unmapped == [] and h.mapper._pf.t == 0    # all in its prior now
    d = h.diag_after(lambda d: d.get('reinductions') == '1')
    assert d['history'] == str(len(X))


def test_a_map_with_too_many_walks_is_published_and_saved_without_consistency(harness,
                                                                           tmp_path):
    # n = 61: every map of three or more places has over 2**30 walks of n vertices,
    # far more than the consistency check lists; the map itself must not be lost
    target = tmp_path / 'map.json'
    h = harness(n=61, map_path=str(target))
    X = _fingerprints(70, seed=5)
    for x in X:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(len(X))
    h.diag_after(lambda d: int(d.get('problem/consistency_unavailable', '0')) >= 1
                 and d.get('processed') == str(len(X)))
    assert data['consistency'] is None and len(data['nodes']) >= 3
    assert h.call('save_map').success
    graph, meta = read_map_json(target)
    assert meta['consistency'] is None
    assert graph.number_of_nodes() == len(data['nodes'])
    # ~/reinduce too: before, it failed with "too many walks" at such an n
    resp = h.call('reinduce')
    assert resp.success, resp.message
    assert h.spin_until(lambda: h.maps[-1]['update'] > data['update'], 10.0)
    assert h.maps[-1]['consistency'] is None and len(h.maps[-1]['nodes']) >= 3


def test_the_node_keeps_mapping_and_answering_while_reinduce_runs(harness, monkeypatch,
                                                                  tmp_path):
    h = harness(map_path=str(tmp_path / 'map.json'))
    X = _fingerprints(30, seed=7)
    for x in X[:20]:
        h.publish('sonar_radius', x)
    h.wait_assignment(20)
    started, release = threading.Event(), threading.Event()
    real = h.mapper._induce

    def held_induce(*args, **kwargs):             # a re-induction that takes a while
        started.set()
        assert release.wait(10), 'the test never released the re-induction'
        return real(*args, **kwargs)

    monkeypatch.setattr(h.mapper, '_induce', held_induce)
    cli = h.client.create_client(Trigger, '/mapper/reinduce')
    assert h.spin_until(cli.service_is_ready, 5.0)
    pending = cli.call_async(Trigger.Request())
    assert h.spin_until(started.is_set, 5.0)
    for x in X[20:]:
        h.publish('sonar_radius', x)
    h.wait_assignment(30, timeout=5.0)            # fingerprints still mapped
    assert h.call('save_map', timeout=5.0).success
    assert not pending.done()
    release.set()
    assert h.spin_until(pending.done, 30.0)
    assert pending.result().success, pending.result().message
    assert 'replayed 20 fingerprints' in pending.result().message
    data = h.wait_assignment(30)                  # the replayed 20 plus the 10 since
    assert data['processed'] == 30


def test_reinduce_runs_in_a_process_of_its_own_with_the_filter_parameters(harness):
    h = harness(seed=11)
    X = _fingerprints(25, seed=8)
    for x in X:
        h.publish('sonar_radius', x)
    h.wait_assignment(25)
    res = h.mapper.reinduce()
    pool = h.mapper._pool
    assert pool is not None
    assert pool.run(os.getpid, (), {}, threading.Event()) == pool.pid != os.getpid()
    kw = h.mapper._filter_kwargs()
    here = induce_pf(X.astype(np.float32).astype(float), kw.pop('n'), mode='replay',
                     space=FingerprintSpace('sonar_radius'), **kw)
    assert list(res.assignment) == list(here.assignment)
    h.close()
    assert h.mapper._pool is None             # the process ended with the node


def test_reinduce_takes_whiten_labels_and_the_online_filter_does_not(harness):
    # a colour traversal whose replayed map the hard-EM label metric changes
    from topomap_ros.experiments._pf_common import traversal
    h = harness(seed=1582765735, n=5)
    _, X = traversal('rgb_hist_5x5x5', 100, 1582765735)
    for x in X:
        h.publish('rgb_hist_5x5x5', x)
    h.wait_assignment(100, timeout=30.0)
    m = h.mapper
    assert m.get_parameter('whiten_labels').value == -1   # the kind's default: 1 for colour
    by_default = m.reinduce()
    r = m.set_parameters([Parameter('whiten_labels', value=0)])[0]
    assert r.successful
    assert 'whiten_labels' not in m._filter_kwargs()     # the online filter has no such
    plain = m.reinduce()
    kw = m._filter_kwargs()
    want = induce_pf(X.astype(np.float32).astype(float), kw.pop('n'), mode='replay',
                     space=FingerprintSpace('rgb_hist_5x5x5'), whiten_labels=1, **kw)
    assert list(by_default.assignment) == list(want.assignment) != list(plain.assignment)
    assert m.set_parameters([Parameter('whiten_labels', value=1)])[0].successful
    assert list(m.reinduce().assignment) == list(want.assignment)
    for bad in (11, -2):
        r = m.set_parameters([Parameter('whiten_labels', value=bad)])[0]
        assert not r.successful and m.get_parameter('whiten_labels').value == 1


def test_reinduce_reports_a_killed_process_and_starts_a_new_one(harness):
    # the out-of-memory killer, say: before, ~/reinduce then never answered
    h = harness(seed=3)
    for x in _fingerprints(1200, seed=4):
        h.publish('sonar_radius', x)
    h.wait_assignment(1200, timeout=60.0)
    h.mapper.reinduce()                       # starts the process
    first = h.mapper._pool
    outcome: list = []
    job = threading.Thread(target=lambda: outcome.append(_attempt(h.mapper.reinduce)))
    job.start()
    # a kill at any time before the reply ends the job (a send to the dead process
    # fails, or its poll sees it gone); the replay of 1200 takes seconds, so kill soon
    time.sleep(0.1)
    os.kill(first.pid, signal.SIGKILL)
    job.join(timeout=10.0)
    assert not job.is_alive(), 'reinduce did not return after its process was killed'
    assert isinstance(outcome[0], InputError) and 'process ended' in str(outcome[0])
    assert h.mapper._pool is None
    h.mapper.reinduce()                       # a new process
    assert h.mapper._pool is not None and h.mapper._pool.pid != first.pid


def _attempt(func):
    try:
        return func()
    except InputError as err:
        return err


def test_the_induction_process_raises_the_jobs_own_os_error():
    # an OSError of the job itself is the job's error, not a dead process
    from topomap_ros.nodes.mapper import _InductionProcess
    proc = _InductionProcess()
    try:
        with pytest.raises(FileNotFoundError):
            proc.run(os.stat, ('/no/such/file',), {}, threading.Event())
        assert proc.run(os.getpid, (), {}, threading.Event()) == proc.pid
    finally:
        proc.close()


def test_parameter_bounds_are_inclusive(harness):
    # psi in (0, 1], gram_weight >= 0, publish_period >= 0, queue_depth >= 100
    h = harness(queue_depth=100)
    m = h.mapper
    for name, value in (('psi', 1.0), ('gram_weight', 0.0), ('publish_period', 0.0)):
        r = m.set_parameters([Parameter(name, value=value)])[0]
        assert r.successful, (name, r.reason)
    assert m._filter_kwargs()['gram_weight'] == 0.0 and m._filter_kwargs()['psi'] == 1.0
    assert not m.set_parameters([Parameter('psi', value=1.5)])[0].successful
    h.publish('sonar_radius', [1.2])
    h.wait_assignment(1)
    assert m._pf.psi == 1.0


def test_markers_follow_frame_id_and_publish_markers(harness):
    h = harness(frame_id='odom')
    h.publish('sonar_radius', [1.2])
    data = h.wait_assignment(1)
    tag = str(data['update'])
    assert h.spin_until(lambda: h.markers and h.markers[-1].markers[0].text == tag, 5.0)
    assert all(m.header.frame_id == 'odom' for m in h.markers[-1].markers)
    assert h.mapper.set_parameters([Parameter('publish_markers', value=False)])[0].successful
    # off: the markers are cleared once (before, a late RViz got the stale map latched) ...
    assert h.spin_until(lambda: len(h.markers[-1].markers) == 1, 5.0)
    clear = h.markers[-1].markers[0]
    assert clear.action == Marker.DELETEALL and clear.text == ''
    assert clear.header.frame_id == 'odom'
    late: list[MarkerArray] = []
    h.client.create_subscription(MarkerArray, 'topological_map/markers', late.append,
                                 conv.map_qos())
    assert h.spin_until(lambda: late, 5.0)
    assert [(mk.action, mk.text) for mk in late[-1].markers] == [(Marker.DELETEALL, '')]
    # ... and nothing is drawn after that
    count = len(h.markers)
    h.publish('sonar_radius', [2.1])
    h.wait_assignment(2)
    h.spin_until(lambda: False, 0.5)            # several marker periods
    assert len(h.markers) == count


def test_reset_counts_the_queued_fingerprints_it_discards_as_dropped(harness):
    h = harness()
    m = h.mapper
    m._busy.acquire()                 # the worker (and the callback) cannot map meanwhile
    try:
        for x in _fingerprints(3):
            h.publish('sonar_radius', x)
        assert h.spin_until(lambda: len(m._queue) == 3, 5.0)
        resp = h.call('reset')
    finally:
        m._busy.release()
    assert resp.success and '3 queued fingerprint(s) discarded' in resp.message
    d = h.diag_after(lambda d: d.get('received') == '3' and d.get('dropped') == '3')
    assert d['processed'] == '0' and d['queue'] == '0'


def test_bad_messages_are_counted_by_cause_and_not_as_processed(harness):
    h = harness()
    h.publish('sonar_radius', [1.2])
    for bad in ([float('nan')], [float('inf')], [float('-inf')]):
        h.publish_raw('sonar_radius', bad)          # three not finite
    h.publish_raw('sonar_radius', [1.2], size=2)    # one bad layout
    h.publish('sonar_radius', [2.1])
    data = h.wait_assignment(2)
    assert (data['processed'], data['received']) == (2, 6)
    d = h.diag_after(lambda d: d.get('dropped') == '4')
    assert (d['problem/not_finite'], d['problem/bad_layout']) == ('3', '1')
    assert d['processed'] == '2'


# ------------------------------------------------------------- review fixes (fix-mapper)

def _distance_to_history(data: dict, X: np.ndarray, n: int) -> float:
    """Hausdorff distance (Eqs. 11-12) of a published map to the n-grams of the whole
    history X as the mapper received it (float32 messages), from scratch."""
    space = FingerprintSpace('sonar_radius')
    H = np.asarray(X, np.float32).astype(float)
    G = node_link_graph(data)
    nodes = list(G.nodes)
    labels = np.array([np.asarray(G.nodes[v]['label'], float) for v in nodes])
    grams = np.swapaxes(np.lib.stride_tricks.sliding_window_view(H, n, axis=0), 1, 2)
    dg = np.asarray(space.distance(labels[:, None, None, :], grams[None]), dtype=float)
    adj = nx.to_numpy_array(G, nodelist=nodes, dtype=bool)
    return hausdorff_of_adjacency(dg, adj, n)


def _complete(h: Harness, length: int, timeout: float = 15.0) -> dict:
    """The latest map once it covers ``length`` fingerprints and has its consistency."""
    assert h.spin_until(lambda: len(h.maps[-1]['assignment']) == length
                        and h.maps[-1]['consistency'] is not None, timeout), \
        (len(h.maps[-1]['assignment']), h.maps[-1]['consistency'])
    return h.maps[-1]


@pytest.mark.parametrize('sigma_c', [0.0, 1.0])
def test_after_a_reinduction_the_consistency_is_measured_on_the_whole_history(harness,
                                                                              sigma_c):
    # Before: the filter continued from the replayed map knew only the n-grams since
    # the re-induction: null for the next n - 1 maps (forever, if no more came), then
    # a distance to those few grams only.
    h = harness(sigma_c=sigma_c)
    X = _fingerprints(40, seed=5)
    for x in X[:30]:
        h.publish('sonar_radius', x)
    h.wait_assignment(30)
    assert h.call('reinduce').success
    replayed = _complete(h, 30)
    assert replayed['consistency'] == pytest.approx(_distance_to_history(replayed, X[:30], 3))
    h.publish('sonar_radius', X[30])            # one: fewer than n since the re-induction
    one = _complete(h, 31)
    assert one['consistency'] == pytest.approx(_distance_to_history(one, X[:31], 3))
    for x in X[31:]:
        h.publish('sonar_radius', x)
    last = _complete(h, 40)
    assert last['consistency'] == pytest.approx(_distance_to_history(last, X, 3))


def test_a_consistency_weighted_filter_with_too_many_walks_loses_no_fingerprint(harness):
    # n = 61, sigma_c > 0: from the first gram on, every child map has too many walks for
    # its consistency term. Before, that fingerprint was dropped but the filter had
    # half taken it, and every later one was dropped too (60 of 90 mapped).
    h = harness(n=61, sigma_c=1.0)
    m = h.mapper
    X = _fingerprints(90, seed=5)
    for x in X:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(90, timeout=60.0)
    assert data['processed'] == 90 and data['consistency'] is None
    d = h.diag_after(lambda d: d.get('processed') == '90')
    assert d['dropped'] == '0' and d['history'] == '90'
    assert int(d['problem/consistency_unavailable']) >= 30     # one per such fingerprint
    assert m._pf.t == m._history_len() == 90


def test_a_filter_failure_inside_the_update_leaves_the_filter_in_step(harness, monkeypatch):
    # a bug after the filter has started on the fingerprint (here: in the resampling)
    import topomap_ros.core.particle_filter.filter as pf_filter
    h = harness()
    X = _fingerprints(8)
    for x in X[:3]:
        h.publish('sonar_radius', x)
    h.wait_assignment(3)
    real, calls = pf_filter.optimal_resample, []

    def failing_once(*args, **kwargs):
        out = real(*args, **kwargs)
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError('injected filter bug')
        return out

    monkeypatch.setattr(pf_filter, 'optimal_resample', failing_once)
    for x in X[3:]:
        h.publish('sonar_radius', x)
    data = h.wait_assignment(len(X) - 1)
    d = h.diag_after(lambda d: d.get('problem/filter_error') == '1'
                     and d.get('processed') == str(len(X) - 1))
    assert d['history'] == str(len(X))          # kept for the next re-induction
    pf = h.mapper._pf
    # the filter holds exactly the fingerprints its map was built from
    assert pf.t == len(pf.best().assignment) == len(data['assignment']) == len(X) - 1
    np.testing.assert_array_equal(
        pf.history, np.asarray(np.delete(X, 3, axis=0), np.float32).astype(float))


def test_save_map_replaces_both_files_or_neither(harness, tmp_path, monkeypatch):
    import topomap_ros.nodes.mapper as mapper_mod
    target = tmp_path / 'm.json'
    gml = tmp_path / 'm.graphml'
    h = harness(map_path=str(target))
    for x in _fingerprints(5):
        h.publish('sonar_radius', x)
    h.wait_assignment(5)

    def files():
        return sorted(p.name for p in tmp_path.iterdir())

    # the GraphML target is a folder: found before anything is written
    target.write_text('{"old": true}\n')
    gml.mkdir()
    resp = h.call('save_map')
    assert target.read_text() == '{"old": true}\n' and files() == ['m.graphml', 'm.json']
    assert not resp.success and 'is a directory' in resp.message
    assert 'no file replaced' in resp.message
    gml.rmdir()

    # the GraphML cannot be written: the JSON stays as it was
    gml.write_text('old graphml\n')

    def no_graphml(path, graph):
        raise mapper_mod.InputError(f'{path}: cannot write (disk full)')

    monkeypatch.setattr(mapper_mod, 'write_graphml', no_graphml)
    resp = h.call('save_map')
    assert not resp.success and 'disk full' in resp.message
    assert target.read_text() == '{"old": true}\n' and gml.read_text() == 'old graphml\n'
    assert files() == ['m.graphml', 'm.json']            # no temporary file left
    monkeypatch.undo()

    # the second replacement fails: the first file is put back
    real_replace = os.replace

    def failing_replace(src, dst):
        if str(dst) == str(gml):
            raise PermissionError(13, 'Permission denied')
        return real_replace(src, dst)

    monkeypatch.setattr(os, 'replace', failing_replace)
    with pytest.raises(OSError):
        h.mapper.save_map()
    monkeypatch.undo()
    assert target.read_text() == '{"old": true}\n' and gml.read_text() == 'old graphml\n'
    assert files() == ['m.graphml', 'm.json']

    # and when nothing fails both are replaced, with no file left over
    resp = h.call('save_map')
    assert resp.success, resp.message
    G, meta = read_map_json(target)
    assert len(meta['assignment']) == 5
    assert nx.is_isomorphic(read_graphml(gml), G)
    assert files() == ['m.graphml', 'm.json']


def test_save_map_files_get_a_new_file_s_mode_and_links_are_written_through(harness, tmp_path):
    # staged in mkstemp files (0600): the saved map must still be readable by others
    store = tmp_path / 'store'
    store.mkdir()
    (store / 'real.json').write_text('{"old": true}\n')
    os.chmod(store / 'real.json', 0o640)
    link = tmp_path / 'm.json'
    link.symlink_to(store / 'real.json')
    h = harness(map_path=str(link))
    for x in _fingerprints(4):
        h.publish('sonar_radius', x)
    h.wait_assignment(4)
    resp = h.call('save_map')
    assert resp.success, resp.message
    assert link.is_symlink()                       # the link's target got the map
    assert len(read_map_json(store / 'real.json')[1]['assignment']) == 4
    assert (store / 'real.json').stat().st_mode & 0o777 == 0o640   # kept
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / 'm.graphml').stat().st_mode & 0o777 == 0o666 & ~umask   # new


def _map_file(path: Path, labels, *, raw: bool = False, count=1, first_id: int = 0) -> str:
    if raw:                              # what write_map_json would refuse to write
        path.write_text(json.dumps({
            'directed': False, 'multigraph': False, 'graph': {}, 'edges': [],
            'nodes': [{'id': first_id + i, 'label': lab, 'count': count}
                      for i, lab in enumerate(labels)]}))
    else:
        G = nx.path_graph(len(labels))
        nx.set_node_attributes(G, dict(enumerate(labels)), 'label')
        write_map_json(path, G, n=3)
    return str(path)


def test_an_initial_map_the_mapper_cannot_start_from_is_rejected_at_once(harness,
                                                                        tmp_path):
    # Before, a runtime change only parsed the file; ~/reset then failed on every call.
    bad = {
        'discrete labels': (_map_file(tmp_path / 'disc.json', ['A', 'B']), 'discrete label'),
        'a 200 m radius': (_map_file(tmp_path / 'big.json', [[200.0]]), '100'),
        'ragged labels': (_map_file(tmp_path / 'ragged.json', [[1.0, 2.0], [1.0]],
                                    raw=True), 'kind'),
        # before: current_place published the vertex 2**31 as -2**31
        'an id beyond Int32': (_map_file(tmp_path / 'ids.json', [[1.0]], raw=True,
                                         first_id=2**31), 'Int32'),
        'a negative id': (_map_file(tmp_path / 'neg.json', [[1.0]], raw=True,
                                    first_id=-1), 'Int32'),
        # before: an OverflowError out of the parameter callback ended the node
        'a count beyond int64': (_map_file(tmp_path / 'count.json', [[1.0]], raw=True,
                                           count=1e300), 'count'),
    }
    h = harness()
    m = h.mapper
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        for i, (what, (path, words)) in enumerate(bad.items()):
            r = m.set_parameters([Parameter('initial_map', value=path)])[0]
            assert not r.successful and words in r.reason, (what, r.reason)
            assert r.reason.startswith('initial_map: ')
            assert path in r.reason, r.reason     # before: not for the label problems
            assert m.get_parameter('initial_map').value == ''        # unchanged
            # start-up refuses the same file for the same reason
            with pytest.raises(InputError) as info:
                Mapper(context=ctx, node_name=f'mapper_bad{i}', parameter_overrides=[
                    Parameter('initial_map', value=path)])
            assert str(info.value) == r.reason
    finally:
        rclpy.shutdown(context=ctx)
    # a kind that does not fit the map set is rejected as well, and the other way round
    sonar = _map_file(tmp_path / 'sonar.json', [[1.0], [2.0]])
    assert m.set_parameters([Parameter('initial_map', value=sonar)])[0].successful
    r = m.set_parameters([Parameter('kind', value='colour')])[0]
    assert not r.successful and 'does not fit initial_map' in r.reason
    assert m.get_parameter('kind').value == ''
    r = m.set_parameters_atomically([Parameter('kind', value='colour'),
                                     Parameter('initial_map', value=sonar)])
    assert not r.successful
    assert h.call('reset').success                 # the accepted map starts a session


@pytest.mark.parametrize('kind', [['sonar_radius'], {'name': 'sonar_radius'}])
def test_a_map_whose_kind_is_not_a_name_is_refused_and_the_node_goes_on(harness, tmp_path,
                                                                          kind):
    # Before, canonical_kind's cache raised TypeError (unhashable): a runtime
    # set_parameters or ~/reset ended the node, start-up printed a traceback.
    def with_kind(path: Path) -> str:
        path.write_text(json.dumps({
            'directed': False, 'multigraph': False, 'graph': {}, 'kind': kind,
            'nodes': [{'id': 0, 'label': [1.0]}, {'id': 1, 'label': [2.0]}],
            'edges': [{'source': 0, 'target': 1}]}))
        return str(path)

    bad = with_kind(tmp_path / 'bad.json')
    h = harness()
    m = h.mapper
    r = m.set_parameters([Parameter('initial_map', value=bad)])[0]
    assert not r.successful and '"kind" must be a fingerprint kind name' in r.reason
    assert m.get_parameter('initial_map').value == ''
    with pytest.raises(InputError, match='^initial_map: .*"kind" must be'):
        Mapper(context=h.ctx, node_name='mapper_bad_kind',
               parameter_overrides=[Parameter('initial_map', value=bad)])
    # a good file set, then replaced by the bad one before ~/reset: the reset fails
    # with the reason and the session goes on
    path = _map_file(tmp_path / 'later.json', [[1.0], [2.0]])
    assert m.set_parameters([Parameter('initial_map', value=path)])[0].successful
    with_kind(Path(path))
    res = h.call('reset')
    assert not res.success and '"kind" must be a fingerprint kind name' in res.message
    h.publish('sonar_radius', [1.5])
    assert h.spin_until(lambda: h.maps and h.maps[-1]['processed'] == 1, 10.0)


def test_start_up_parameters_accept_their_current_value(harness):
    # Before, read_only refused even the current value, so `ros2 param load` of the
    # file the mapper started with reported queue_depth and diagnostics_period failed.
    h = harness(queue_depth=100)
    m = h.mapper
    same = m.set_parameters([Parameter('queue_depth', value=100),
                             Parameter('diagnostics_period', value=0.1)])
    assert [r.successful for r in same] == [True, True]
    for name, value in (('queue_depth', 200), ('diagnostics_period', 0.5)):
        r = m.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful and f'{name} is read at start-up' in r.reason
    assert m.get_parameter('queue_depth').value == 100
    assert m.get_parameter('diagnostics_period').value == 0.1


def test_frame_id_and_publish_markers_redraw_the_latest_map_at_once(harness):
    h = harness()
    h.publish('sonar_radius', [1.2])
    data = h.wait_assignment(1)
    tag = str(data['update'])
    assert h.spin_until(lambda: h.markers and h.markers[-1].markers[0].text == tag, 5.0)
    assert h.markers[-1].markers[0].header.frame_id == 'map'
    # no new map: the markers of the same map come again, in the new frame
    assert h.mapper.set_parameters([Parameter('frame_id', value='odom')])[0].successful
    assert h.spin_until(lambda: h.markers[-1].markers[0].header.frame_id == 'odom', 5.0)
    assert h.markers[-1].markers[0].text == tag
    assert all(mk.header.frame_id == 'odom' for mk in h.markers[-1].markers)
    # off: cleared, and a new map draws nothing; on again: the latest map is drawn at once
    assert h.mapper.set_parameters([Parameter('publish_markers', value=False)])[0].successful
    h.publish('sonar_radius', [2.1])
    newer = h.wait_assignment(2)
    h.spin_until(lambda: False, 0.5)
    assert [mk.text for mk in h.markers[-1].markers] == ['']
    assert h.mapper.set_parameters([Parameter('publish_markers', value=True)])[0].successful
    assert h.spin_until(lambda: h.markers[-1].markers[0].text == str(newer['update']), 5.0)


def test_a_save_within_a_batch_publishes_and_labels_the_newer_map(harness, tmp_path):
    # Before, the saved map held the fingerprints mapped since the last publication
    # but carried that publication's "update" number.
    from topomap_ros.nodes.mapper import _Item
    target = tmp_path / 'm.json'
    h = harness(map_path=str(target))
    m = h.mapper
    X = _fingerprints(6)
    for x in X[:5]:
        h.publish('sonar_radius', x)
    before = h.wait_assignment(5)
    with m._busy:                         # as the worker within a batch: mapped, not yet
        item = _Item(time.perf_counter(), np.asarray(X[5], float), m._generation)
        assert m._process(item)           # published
        m.save_map()
    _, meta = read_map_json(target)
    assert len(meta['assignment']) == 6 and meta['update'] > before['update']
    # the saved map is the one published with that number
    assert h.spin_until(lambda: any(d['update'] == meta['update'] for d in h.maps), 5.0)
    sent = next(d for d in h.maps if d['update'] == meta['update'])
    assert sent['assignment'] == meta['assignment'] and sent['stamp'] == meta['stamp']


@pytest.mark.parametrize('kind', ['rgb_chroma_5x5x5', 'sonar_radius+rgb_chroma_5x5x5'])
def test_chromaticity_kinds_are_mapped_in_their_own_units(harness, tmp_path, kind):
    # before: 'unknown fingerprint kind'; the chromaticity histograms came labelled
    # rgb_hist_5x5x5 and were weighed with that kind's six times wider spread
    target = tmp_path / 'chroma.json'
    h = harness(kind=kind, map_path=str(target))
    X = _fingerprints(6, kind=kind)
    h.publish('rgb_hist_5x5x5' if '+' not in kind else 'sonar_radius+rgb_hist_5x5x5', X[0])
    for x in X:
        h.publish(kind, x)
    data = h.wait_assignment(len(X))
    assert data['kind'] == kind and h.mapper._pf.space == FingerprintSpace(kind)
    assert h.diag_after(lambda d: d.get('problem/wrong_kind') == '1')['kind'] == kind
    assert h.call('save_map').success
    # the saved map names its kind: a mapper started from it (kind '') takes it
    m = Mapper(context=h.ctx, parameter_overrides=[Parameter('initial_map',
                                                             value=str(target))])
    try:
        assert m._kind == kind and m._pf.space == FingerprintSpace(kind)
    finally:
        m.destroy_node()


def test_a_chromaticity_kind_is_taken_from_the_first_message(harness):
    h = harness()
    X = _fingerprints(4, kind='rgb_chroma_5x5x5')
    for x in X:
        h.publish('rgb_chroma_05x05x05', x)       # another spelling: the same kind
    data = h.wait_assignment(4)
    assert data['kind'] == 'rgb_chroma_5x5x5'
    assert canonical_kind('rgb_chroma_5x5x5') == 'rgb_chroma_5x5x5'


def test_an_initial_map_with_text_ids_says_how_its_vertices_are_numbered(tmp_path, capfd):
    """The filter numbers the vertices of a map whose ids are not integers 0..k-1 in the
    file's node order; the node says so at start-up, naming each id, as the names do not
    come back in the published or the saved map."""
    path = tmp_path / 'named.json'
    path.write_text(json.dumps({
        'nodes': [{'id': 'kitchen', 'label': [1.0]}, {'id': 'hall', 'label': [2.0]}],
        'edges': [{'source': 'kitchen', 'target': 'hall'}], 'kind': 'sonar_radius'}))
    with node_in_private_context(Mapper, initial_map=str(path), n=1) as m:
        assert sorted(m.map_json()['nodes'][i]['id'] for i in range(2)) == [0, 1]
    err = capfd.readouterr().err
    assert "node ids are not integers: vertex 0 is 'kitchen', 1 'hall'" in err


def test_save_map_names_the_files_it_wrote_in_full(harness, tmp_path, monkeypatch):
    """A relative map_path (the default) is the node's working directory's: the answer
    names the files as absolute paths, so the user can find them."""
    monkeypatch.chdir(tmp_path)
    h = harness(map_path='maps/m.json')
    for x in _fingerprints(5, seed=3):
        h.publish('sonar_radius', x)
    h.wait_assignment(5)
    resp = h.call('save_map')
    assert resp.success
    assert resp.message == f'saved {tmp_path}/maps/m.json and {tmp_path}/maps/m.graphml'


def test_after_a_reset_the_diagnostics_consistency_is_not_the_old_sessions(harness):
    """The empty map a ~/reset latches has no consistency: /diagnostics says nan for
    it, as after a reset to an initial map, not the last map's of the session gone."""
    h = harness()
    for x in _fingerprints(8, seed=5):
        h.publish('sonar_radius', x)
    h.wait_assignment(8)
    h.diag_after(lambda d: d.get('consistency') not in (None, 'nan'))
    assert h.call('reset').success
    assert h.spin_until(lambda: h.maps[-1]['nodes'] == [], 5.0)
    empty = h.maps[-1]['update']
    d = h.diag_after(lambda d: d.get('vertices') == '0')
    assert d['consistency'] == 'nan' and d['consistency_update'] == str(empty)


def test_a_leading_tilde_in_map_path_and_initial_map_is_the_home_folder(
        harness, tmp_path, monkeypatch):
    """``~/maps/m.json`` in a params file (no shell expands it) is the home folder's,
    not a folder named ``~`` in the node's working directory."""
    home, cwd = tmp_path / 'home', tmp_path / 'cwd'
    cwd.mkdir()
    monkeypatch.setenv('HOME', str(home))
    monkeypatch.chdir(cwd)
    h = harness(map_path='~/maps/m.json')
    for x in _fingerprints(5, seed=3):
        h.publish('sonar_radius', x)
    h.wait_assignment(5)
    assert h.call('save_map').success
    assert (home / 'maps' / 'm.json').is_file() and not (cwd / '~').exists()
    h.close()
    h2 = harness(initial_map='~/maps/m.json')
    assert h2.spin_until(lambda: h2.maps and h2.maps[-1]['nodes'], 5.0)


def _spy(obj, name: str) -> list:
    """Record the calls of ``obj.name`` (its first argument's length, if any)."""
    calls: list = []
    real = getattr(obj, name)

    def spy(*args):
        calls.append(len(args[0]) if args else None)
        return real(*args)
    setattr(obj, name, spy)
    return calls


def test_an_automatic_reinduction_that_must_fail_warns_once_and_waits_for_new_parameters(
        harness, capfd):
    # sigma_c > 0 and n = 21: the replay weights each child map by its consistency,
    # and a child of this n has too many walks for it, at any history length. Before,
    # the mapper tried again every reinduce_every fingerprints, an info line each time.
    h = harness(n=21, sigma_c=1.0, reinduce_every=10)
    m = h.mapper
    induced = _spy(m, '_induce')
    X = _fingerprints(70, seed=5)
    for x in X[:60]:
        h.publish('sonar_radius', x)
    h.wait_assignment(60, timeout=60.0)
    d = h.diag_after(lambda d: d.get('problem/reinduce_too_many_walks') == '1', 30.0)
    assert d['reinductions'] == '0'
    assert not h.spin_until(lambda: len(induced) > 1, 2.0), induced   # one try only
    err = capfd.readouterr().err
    assert err.count('automatic re-induction') == 1 and '[WARN]' in err, err
    assert 'walks of 21 vertices' in err
    # the service still tries, and says why it failed
    resp = h.call('reinduce')
    assert not resp.success and resp.message.startswith('not re-induced: the map has')
    assert 'walks of 21 vertices' in resp.message
    # a new n may succeed: tried again when due, and it does
    assert m.set_parameters([Parameter('n', value=3)])[0].successful
    for x in X[60:]:
        h.publish('sonar_radius', x)
    h.diag_after(lambda d: d.get('reinductions') == '1', 30.0)
    assert h.spin_until(lambda: h.maps[-1]['n'] == 3, 5.0)
    d = h.diag_after(lambda d: d.get('processed') == '70')
    assert d['problem/reinduce_too_many_walks'] == '1'


def test_an_automatic_reinduction_waits_until_the_history_is_as_long_as_a_new_n(harness,
                                                                               capfd):
    # n raised at run time applies to the re-induction at once; before, the idle one was
    # tried on every shorter history ("history of 5 fingerprint(s) is shorter than n=9")
    h = harness(reinduce_idle=0.3)
    m = h.mapper
    tried = _spy(m, '_reinduce')
    X = _fingerprints(9, seed=2)
    for x in X[:4]:
        h.publish('sonar_radius', x)
    h.wait_assignment(4)
    h.diag_after(lambda d: d.get('reinductions') == '1', 15.0)
    assert m.set_parameters([Parameter('n', value=9)])[0].successful
    capfd.readouterr()
    for t in range(4, 8):
        h.publish('sonar_radius', X[t])
        h.wait_assignment(t + 1)
        assert not h.spin_until(lambda: len(tried) > 1, 0.8), 'tried on a short history'
    assert 'shorter than n' not in capfd.readouterr().err
    h.publish('sonar_radius', X[8])
    h.diag_after(lambda d: d.get('reinductions') == '2', 30.0)
    assert h.maps[-1]['n'] == 9 and len(tried) == 2


def test_a_reinduction_process_that_dies_is_warned_once_counted_and_tried_again(
        harness, capfd, monkeypatch):
    # the out-of-memory killer at every try: before, an info line each time, no count
    import topomap_ros.nodes.mapper as mapper_mod

    class Dying:
        pid = None

        def run(self, *args):
            raise mapper_mod._ProcessDied('the re-induction process ended (exit code -9) '
                                          'before it had finished')

        def close(self) -> None:
            pass
    monkeypatch.setattr(mapper_mod, '_InductionProcess', Dying)
    h = harness(reinduce_every=5)
    for t, x in enumerate(_fingerprints(15, seed=6)):
        h.publish('sonar_radius', x)
        h.wait_assignment(t + 1)
        if t + 1 in (5, 15):         # each try done before the next is due (backing off)
            h.diag_after(lambda d: d.get('problem/reinduce_process_died') ==
                         str((t + 6) // 10), 10.0)
    err = capfd.readouterr().err
    assert err.count('re-induction process ended') == 1 and '[WARN]' in err, err
    assert ('the next one waits until the history has grown by 10 fingerprint(s) (twice '
            'as many after each such failure in a row)') in err, err
    assert h.diags[-1]['reinductions'] == '0'
    assert any(m.startswith('1 failed re-induction(s) since the last report; last '
                            'reinduce_process_died: ') for m in h.messages), h.messages


@pytest.mark.parametrize('every, due', [(5, [5, 15, 35, 40, 45]), (0, [3, 5, 9, 10, 11])])
def test_a_reinduction_process_that_keeps_dying_is_tried_less_often(harness, monkeypatch,
                                                                    every, due):
    # before: retried every reinduce_every fingerprints (5, 10, 15, ...), each one a
    # doomed process start and replay on a robot short of memory; now the wait doubles
    # after each death in a row (5, then 10, then 20) and a success resets it
    import topomap_ros.nodes.mapper as mapper_mod
    tried: list[int] = []

    class DyingTwice:
        """The re-induction process, in this one; killed at its first two jobs."""
        pid = None

        def run(self, func, args, kwargs, stop):
            tried.append(len(args[0]))
            if len(tried) <= 2:
                raise mapper_mod._ProcessDied('the re-induction process ended (exit code '
                                              '-9) before it had finished')
            return func(*args, **kwargs)

        def close(self) -> None:
            pass
    monkeypatch.setattr(mapper_mod, '_InductionProcess', DyingTwice)
    # with reinduce_idle alone: every growth when idle, then 2, 4 fingerprints
    h = harness(reinduce_every=every, reinduce_idle=0.0 if every else 0.2)
    X = _fingerprints(due[-1], seed=6)
    for t, x in enumerate(X):
        h.publish('sonar_radius', x)
        h.wait_assignment(t + 1)
        want = sum(d <= t + 1 for d in due)
        if t + 1 in due:                   # each due try done before the next fingerprint
            assert h.spin_until(lambda: len(tried) == want and not (
                h.mapper._auto and h.mapper._auto.is_alive()), 10.0), (t + 1, tried)
        elif every == 0:                   # idle long enough for a try that is not due
            h.spin_until(lambda: len(tried) > want, 0.6)
    assert tried == due
    d = h.diag_after(lambda d: d.get('reinductions') == '3', 10.0)
    assert d['problem/reinduce_process_died'] == '2'


def _rows_held_outside_the_filter(m: Mapper, dim: int) -> int:
    """Fingerprint arrays the node holds in its own attributes (lists of them too)."""
    count = 0
    for name, value in vars(m).items():
        if name == '_pf':
            continue
        items = value if isinstance(value, (list, tuple)) else [value]
        count += sum(isinstance(v, np.ndarray) and v.shape == (dim,) for v in items)
    return count


def test_the_history_is_kept_once_in_the_filters_own_array(harness):
    # before, the node kept every fingerprint in a list next to the filter's array of
    # them: the history twice (fused, 1 kB a fingerprint; a week-long run, gigabytes)
    h = harness(kind='both')
    m = h.mapper
    X = _fingerprints(40, kind='sonar_radius+rgb_hist_5x5x5', seed=7)
    want = np.asarray(X, np.float32).astype(float)
    for x in X[:30]:
        h.publish('sonar_radius+rgb_hist_5x5x5', x)
    h.wait_assignment(30)
    assert _rows_held_outside_the_filter(m, 126) == 0
    with m._lock:
        rows = m._history_rows()
        assert np.shares_memory(rows, m._pf._hist) and not rows.flags.writeable
    np.testing.assert_array_equal(rows, want[:30])
    # after a re-induction the new filter holds it (as its prior history), once
    old = m._pf
    assert h.call('reinduce').success
    for x in X[30:]:
        h.publish('sonar_radius+rgb_hist_5x5x5', x)
    h.wait_assignment(40)
    with m._lock:
        rows = m._history_rows()
        assert m._pf is not old and np.shares_memory(rows, m._pf._hist)
    np.testing.assert_array_equal(rows, want)
    assert _rows_held_outside_the_filter(m, 126) == 0
    assert h.diag_after(lambda d: d.get('processed') == '40')['history'] == '40'


@pytest.mark.parametrize('name', ['map_path', 'initial_map'])
def test_a_path_the_file_system_cannot_take_is_refused_and_the_node_goes_on(harness,
                                                                          tmp_path, name):
    # before, the check's OSError (a name too long) or RuntimeError (~user of no user)
    # ended the node at a set-parameters request, and was a traceback at start-up
    h = harness()
    m = h.mapper
    long = str(tmp_path / ('a' * 300 + '.json'))
    for value, why in [(long, '(file name too long)'),
                       ('~no_such_user_anywhere/m.json', 'no home folder for '
                        '~no_such_user_anywhere (no such user)')]:
        res = m.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and res.reason.startswith(name) and why in res.reason, \
            res.reason
        with pytest.raises(InputError, match=name):
            Mapper(context=h.ctx, node_name='mapper_at_start_up',
                   parameter_overrides=[Parameter(name, value=value)])
        if name == 'map_path':
            with pytest.raises(InputError, match=re.escape(why)):
                m.save_map(value)
    assert m.get_parameter(name).value == ('topological_map.json' if name == 'map_path'
                                           else '')
    h.publish('sonar_radius', _fingerprints(1)[0])    # still mapping
    h.wait_assignment(1)
