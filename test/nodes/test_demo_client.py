"""``demo_client`` against nodes started on their own, the way ``launch/demo.launch.py`` runs.

The three console scripts start as processes with their ``config/*.yaml`` (sensors mode:
traversal -> place_detector -> mapper; the traversal stays alive after the walk, as in
the launch file), then ``demo_client`` runs as a subprocess with ``--ros-args`` appended
as launch appends them: it must print the demo's report and write the PNG. A second,
late client (the walk long over) still gets the whole ground truth and the latched map.
Bad arguments: exit code 2 and one line on stderr. Fixed seed; the domain is conftest's.
"""

from __future__ import annotations

import os
import subprocess

import pytest

pytest.importorskip('rclpy')

from topomap_ros.demo import _stop, config_dir, console_script  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(90)]

LENGTH = 30
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def _client(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([console_script('demo_client'), *args], capture_output=True, text=True,
                          timeout=timeout, env=os.environ.copy())


def _start(cmds: dict[str, list[str]], logs, procs: dict[str, subprocess.Popen]) -> None:
    """Start each console script with its config file and ``cmds``' extra arguments."""
    cfg = config_dir()
    for name, extra in cmds.items():
        with open(logs / f'{name}.log', 'w') as fh:
            procs[name] = subprocess.Popen(
                [console_script(name), '--ros-args', '--params-file',
                 str(cfg / f'{name}.yaml'), *extra],
                stdout=fh, stderr=subprocess.STDOUT, env=os.environ.copy())


@pytest.fixture(scope='module')
def nodes(tmp_path_factory):
    """mapper, place_detector, traversal started in the launch file's order, not awaited."""
    logs = tmp_path_factory.mktemp('node_logs')
    cmds = {
        # as in the launch file: no automatic re-induction, so the client's ~/reinduce decides
        'mapper': ['-p', 'reinduce_idle:=0.0', '-p', 'reinduce_every:=0',
                   '-p', 'diagnostics_period:=0.2'],
        'place_detector': ['-p', 'kind:=both'],
        # the config's wait_for_topics holds the walk until the mapper subscribes
        'traversal': ['-p', 'mode:=sensors', '-p', 'seed:=1', '-p', f'length:={LENGTH}',
                      '-p', 'rate:=400.0', '-p', 'start_delay:=1.0'],
    }
    procs: dict[str, subprocess.Popen] = {}
    try:
        _start(cmds, logs, procs)
        yield procs
    finally:
        _stop(procs)


@pytest.fixture(scope='module')
def first_run(nodes, tmp_path_factory):
    png = tmp_path_factory.mktemp('client') / 'pics' / 'map.png'
    proc = _client('--seed', '1', '--length', str(LENGTH), '--kind', 'both',
                   '--out', str(png), '--timeout', '45',
                   '--ros-args', '-r', '__node:=demo_client')
    return proc, png


def _check_report(out: str, reinduced: bool) -> None:
    assert ('re-induced map: ' if reinduced else 'online map: ') in out
    assert out.count('  vertex ') >= 2
    assert '  edges: ' in out
    assert 'isomorphic to the ground truth: yes' in out or \
        'isomorphic to the ground truth: no' in out
    acc = float(out.split('partition accuracy: ')[1].split()[0])
    assert 0.0 < acc <= 1.0
    assert f'fingerprints: {LENGTH} for {LENGTH} visits (one per visit)' in out
    assert 'WARNING' not in out


def test_client_prints_report_and_writes_picture(first_run, nodes):
    proc, png = first_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr
    _check_report(proc.stdout, reinduced=True)
    assert '(online map before ~/reinduce: ' in proc.stdout
    assert f'picture: {png.resolve()}' in proc.stdout
    assert png.is_file() and png.read_bytes()[:8] == PNG_MAGIC
    assert all(p.poll() is None for p in nodes.values()), 'a node ended early'


def test_late_client_gets_truth_and_latched_map(first_run, tmp_path):
    assert first_run[0].returncode == 0
    png = tmp_path / 'late.png'
    proc = _client('--online', '--out', str(png), '--timeout', '30')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _check_report(proc.stdout, reinduced=False)
    assert png.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize('args', [['--length', '0'], ['--kind', 'sonars'], ['--bogus'],
                                  ['--ros-args', '-p', 'no_value']],
                         ids=['length', 'kind', 'unknown', 'ros-args'])
def test_bad_arguments_exit_2_one_line(args):
    proc = _client(*args, timeout=30)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('demo_client: '), proc.stderr
