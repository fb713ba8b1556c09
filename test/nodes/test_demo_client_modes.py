"""``demo_client`` against a traversal in fingerprints mode (no place detector).

A module of its own: the other module's nodes (sensors mode, module scope) would share
the domain and mix their maps and ground truth into this one's.
"""

from __future__ import annotations

import subprocess

import pytest

pytest.importorskip('rclpy')

from test_demo_client import LENGTH, _check_report, _client, _start  # noqa: E402

from topomap_ros.demo import _stop  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(90)]


def test_client_against_a_traversal_in_fingerprints_mode(tmp_path):
    # No place detector; the mapper's reports come at the config's period (1 s), so the
    # last one before the walk ended misses the last fingerprints: the client must wait
    # for a later one that counts every fingerprint the traversal published.
    cmds = {'mapper': ['-p', 'reinduce_idle:=0.0'],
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
