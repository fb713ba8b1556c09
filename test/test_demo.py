"""`python -m topomap_ros.demo` as the README runs it (shortened walk for speed)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytest.importorskip('rclpy')

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(150)]


def test_demo_runs_and_writes_picture(tmp_path):
    png = tmp_path / 'pics' / 'demo_map.png'
    proc = subprocess.run(
        [sys.executable, '-m', 'topomap_ros.demo', '--seed', '2', '--length', '40',
         '--out', str(png)],
        capture_output=True, text=True, timeout=140, env=os.environ.copy())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert 'Traceback' not in proc.stderr
    assert out.count('  vertex ') >= 2
    assert '  edges: ' in out
    assert 'isomorphic to the ground truth: ' in out
    assert 'partition accuracy: ' in out
    assert 'fingerprints: 40 for 40 visits (one per visit)' in out
    acc = float(out.split('partition accuracy: ')[1].split()[0])
    assert 0.0 < acc <= 1.0
    assert png.is_file() and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_demo_bad_arguments_exit_2():
    proc = subprocess.run([sys.executable, '-m', 'topomap_ros.demo', '--n', '4'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'odd' in proc.stderr and 'Traceback' not in proc.stderr


def test_demo_unwritable_picture_is_one_line_and_exit_2_before_the_run(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('')       # a file where the picture's folder should be
    proc = subprocess.run(
        [sys.executable, '-m', 'topomap_ros.demo', '--length', '10', '--mode', 'fingerprints',
         '--out', str(blocker / 'map.png')],
        capture_output=True, text=True, timeout=60, env=os.environ.copy())
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stdout == ''                               # no node was started
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('demo: cannot write '), lines
    assert 'Not a directory' in lines[0] and 'Traceback' not in proc.stderr


_STALL = """\
import importlib.abc, os, sys, time

class Stall(importlib.abc.MetaPathFinder):
    # holds the first import of one module until the test has sent its signal
    def find_spec(self, name, path=None, target=None):
        if name == os.environ['STALL_ON']:
            sys.meta_path.remove(self)
            open(os.environ['STALL_MARK'], 'w').close()
            deadline = time.monotonic() + 30
            while not os.path.exists(os.environ['STALL_GO']) and time.monotonic() < deadline:
                time.sleep(0.01)
        return None

sys.meta_path.insert(0, Stall())
"""


@pytest.mark.parametrize('module, sig', [('numpy', 'SIGINT'), ('numpy', 'SIGTERM'),
                                         ('rclpy', 'SIGINT'), ('matplotlib', 'SIGINT'),
                                         ('matplotlib', 'SIGTERM')])
def test_a_signal_during_the_imports_is_an_interruption(tmp_path, module, sig):
    # numpy: the module's own imports; rclpy: the client's, before any node starts;
    # matplotlib: the picture's, after the run (the nodes are stopped by then).
    # before: a KeyboardInterrupt traceback and death by SIGINT, or death by SIGTERM
    import signal
    import time
    hook = tmp_path / 'hook'
    hook.mkdir()
    (hook / 'sitecustomize.py').write_text(_STALL)
    mark, go = tmp_path / 'stalled', tmp_path / 'go'
    env = dict(os.environ, STALL_ON=module, STALL_MARK=str(mark), STALL_GO=str(go),
               PYTHONPATH=os.pathsep.join([str(hook), os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.Popen([sys.executable, '-m', 'topomap_ros.demo', '--length', '5',
                             '--mode', 'fingerprints', '--online',
                             '--out', str(tmp_path / 'x.png')], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 100
        while not mark.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert mark.exists(), proc.communicate()
        proc.send_signal(getattr(signal, sig))
        time.sleep(0.1)               # delivered while the import is still held
        go.touch()
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert err.splitlines()[-1] == 'demo: interrupted' and 'Traceback' not in err, err
    assert not (tmp_path / 'x.png').exists()
