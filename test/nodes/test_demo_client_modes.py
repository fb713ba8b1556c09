"""``demo_client`` against a traversal in fingerprints mode (no place detector), also one
that starts after the mapper was ``~/reset``.

A module of its own: the other module's nodes (sensors mode, module scope) would share
the domain and mix their maps and ground truth into this one's.
"""

from __future__ import annotations

import json
import subprocess
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from std_msgs.msg import Float32MultiArray, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from test_demo_client import LENGTH, _check_report, _client, _start  # noqa: E402

from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.demo import _stop  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(90)]


def test_client_against_a_traversal_in_fingerprints_mode(tmp_path):
    # No place detector; the mapper's reports come at the config's period (1 s), so the
    # last one before the walk ended misses the last fingerprints: the client must wait
    # for a later one that counts every fingerprint the traversal published.
    cmds = {'mapper': ['-p', 'reinduce_idle:=0.0', '-p', 'reinduce_every:=0'],
            'traversal': ['-p', 'mode:=fingerprints', '-p', 'kind:=both', '-p', 'seed:=2',
                          '-p', f'length:={LENGTH}', '-p', 'rate:=40.0']}
    procs: dict[str, subprocess.Popen] = {}
    try:
        _start(cmds, tmp_path, procs)
        proc = _client('--online', '--length', str(LENGTH), '--out', str(tmp_path / 'f.png'),
                       '--timeout', '45')
    finally:
        _stop(procs)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _check_report(proc.stdout, reinduced=False)


def test_client_against_a_mapper_reset_before_the_walk(tmp_path):
    # The mapper maps 12 fingerprints, is ~/reset, then a traversal walks. Its maps say
    # "processed" since the start (12 + LENGTH), the assignment since the reset (LENGTH):
    # before, the client waited for len(assignment) == processed and failed ("no map with
    # every fingerprint arrived on topological_map").
    procs: dict[str, subprocess.Popen] = {}
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('reset_test', context=ctx)
    maps: list[dict] = []
    node.create_subscription(String, 'topological_map',
                             lambda m: maps.append(json.loads(m.data)), conv.map_qos())
    pub = node.create_publisher(Float32MultiArray, 'place_fingerprint', conv.fingerprint_qos())
    reset = node.create_client(Trigger, 'mapper/reset')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def spin_until(cond, timeout=20.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not cond():
            ex.spin_once(timeout_sec=0.05)
        return cond()

    try:
        _start({'mapper': ['-p', 'reinduce_idle:=0.0', '-p', 'reinduce_every:=0',
                           '-p', 'diagnostics_period:=0.2']},
               tmp_path, procs)
        assert spin_until(lambda: pub.get_subscription_count() > 0 and reset.service_is_ready())
        walk = [0, 1, 2, 8, 2, 1] * 2
        for x in wean_hall.sample_fingerprints(walk, 'sonar_radius+rgb_hist_5x5x5', seed=4):
            pub.publish(conv.fingerprint_to_msg('sonar_radius+rgb_hist_5x5x5', x))
        assert spin_until(lambda: maps and len(maps[-1]['assignment']) == len(walk)), \
            maps[-1] if maps else 'no map'
        fut = reset.call_async(Trigger.Request())
        assert spin_until(fut.done) and fut.result().success
        _start({'traversal': ['-p', 'mode:=fingerprints', '-p', 'kind:=both', '-p', 'seed:=2',
                              '-p', f'length:={LENGTH}', '-p', 'rate:=40.0']}, tmp_path, procs)
        proc = _client('--online', '--length', str(LENGTH), '--out', str(tmp_path / 'r.png'),
                       '--timeout', '45')
    finally:
        _stop(procs)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _check_report(proc.stdout, reinduced=False)
    assert f'fingerprints: {LENGTH} for {LENGTH} visits (one per visit)' in proc.stdout
