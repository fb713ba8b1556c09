"""The nodes' console scripts: a signal while the node is still being imported exits 0
(``demo_client``, which reports a map, 130 as at any later time)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from topomap_ros.demo import console_script

pytestmark = pytest.mark.timeout(60)

# A node module that signals its own process halfway through its import.
_SLOW_NODE = '''
import os, signal, time
os.kill(os.getpid(), signal.{sig})
time.sleep(0.5)
open(os.path.join(os.path.dirname(__file__), 'imported'), 'w').close()

def main():
    return 3
'''

_PLAIN_NODE = '''
import signal

def main():
    # the start-up handler is gone: rclpy.init installs the node's own
    return 4 if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL else 5
'''

_RUN = ('import sys; from topomap_ros.nodes.entry import run_entry; '
        'sys.exit(run_entry(sys.argv[1], interrupted=int(sys.argv[2])))')


def _run_entry(tmp_path: Path, module: str, interrupted: int = 0
               ) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    return subprocess.run([sys.executable, '-c', _RUN, module, str(interrupted)], env=env,
                          text=True, capture_output=True, timeout=30)


@pytest.mark.parametrize('interrupted', [0, 130])
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_a_signal_during_the_import_exits_0_without_traceback(tmp_path, sig, interrupted):
    (tmp_path / 'slow_node.py').write_text(_SLOW_NODE.format(sig=sig))
    proc = _run_entry(tmp_path, 'slow_node', interrupted)
    assert proc.returncode == interrupted, (proc.returncode, proc.stderr)
    assert 'Traceback' not in proc.stderr and proc.stdout == ''
    # the signal waited for the import's end (before: it cut the import in half, which
    # inside rclpy's extension comes out as an ImportError), and main did not run
    assert (tmp_path / 'imported').exists()


def test_without_a_signal_main_runs_with_the_default_sigterm_handler(tmp_path):
    (tmp_path / 'plain_node.py').write_text(_PLAIN_NODE)
    assert _run_entry(tmp_path, 'plain_node').returncode == 4


def _caught(pid: int) -> int:
    """The process's mask of caught signals (0 once it is gone)."""
    try:
        text = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return 0
    return int(next(line.split()[1] for line in text.splitlines()
                    if line.startswith('SigCgt:')), 16)


@pytest.mark.ros
@pytest.mark.skipif(not Path('/proc/self/status').exists(), reason='needs /proc')
@pytest.mark.parametrize('node', ['mapper', 'place_detector', 'traversal'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_the_console_scripts_exit_0_on_a_signal_as_soon_as_they_catch_it(node, sig):
    proc = subprocess.Popen([console_script(node)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 20
        # SIGTERM is caught from the entry point on (before: only from rclpy.init on)
        while not _caught(proc.pid) & (1 << (signal.SIGTERM - 1)):
            assert proc.poll() is None and time.monotonic() < deadline, proc.poll()
            time.sleep(0.002)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=30)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 0, (proc.returncode, out)
    assert 'Traceback' not in out, out


def test_demo_client_exits_130_on_a_signal_during_its_import(monkeypatch):
    from topomap_ros.nodes import entry

    def cut_short(module, function='main', interrupted=0):
        return interrupted            # as run_entry does after a signal in the import
    monkeypatch.setattr(entry, 'run_entry', cut_short)
    assert entry.demo_client() == 130
    assert entry.mapper() == 0


def test_sigterm_interrupts_raises_only_inside_the_block_and_gives_the_handler_back():
    from topomap_ros._signals import sigterm_interrupts
    mine = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: mine.append(signum))
    try:
        with pytest.raises(KeyboardInterrupt):
            with sigterm_interrupts():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(5)                    # the handler runs before this ends
        assert not mine
        os.kill(os.getpid(), signal.SIGTERM)     # the handler from before is back
        time.sleep(0.1)
        assert mine == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_sigterm_interrupts_off_the_main_thread_leaves_the_handlers_alone():
    import threading

    from topomap_ros._signals import sigterm_interrupts
    before = signal.getsignal(signal.SIGTERM)
    seen = []

    def run():
        with sigterm_interrupts():
            seen.append(signal.getsignal(signal.SIGTERM))
    t = threading.Thread(target=run)
    t.start()
    t.join(10)
    assert seen == [before] and signal.getsignal(signal.SIGTERM) is before


# A node whose construction a signal interrupts. SIGINT raises KeyboardInterrupt there
# (Python's handler, which rclpy's calls too); SIGTERM only has the context shut down
# (in rclpy's own thread, so the probe waits for it) and the next rcl call fails.
_BUILD_INTERRUPTED = '''
import os, signal, sys, time
import rclpy
from rclpy.node import Node
from std_msgs.msg import String
from topomap_ros.nodes._main import run_node

def make():
    node = Node('startup_probe')
    print('building', flush=True)
    os.kill(os.getpid(), signal.{sig})
    deadline = time.monotonic() + 10
    while rclpy.ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    print('context down' if not rclpy.ok() else 'context up', flush=True)
    node.create_publisher(String, 'startup_probe', 10)
    return node

sys.exit(run_node('startup_probe', make, args=[]))
'''


@pytest.mark.ros
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_a_signal_while_the_node_is_built_exits_0_without_traceback(sig):
    proc = subprocess.run([sys.executable, '-c', _BUILD_INTERRUPTED.format(sig=sig)],
                          text=True, capture_output=True, timeout=30)
    stages = {'SIGINT': 'building\n', 'SIGTERM': 'building\ncontext down\n'}[sig]
    assert proc.stdout == stages, (proc.stdout, proc.stderr)
    assert proc.returncode == 0, (proc.returncode, proc.stderr)
    assert 'Traceback' not in proc.stderr, proc.stderr


def test_shutdown_rclpy_tolerates_only_a_context_already_shut_down(monkeypatch):
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError

    from topomap_ros.nodes._main import shutdown_rclpy

    asked = []

    def raced(context=None):
        asked.append(('try_shutdown', context))
        raise RCLError('failed to shutdown: rcl_shutdown already called on the given context')
    monkeypatch.setattr(rclpy, 'try_shutdown', raced)
    # the signal thread won the race
    monkeypatch.setattr(rclpy, 'ok', lambda context=None: asked.append(('ok', context)))
    shutdown_rclpy()
    ctx = object()                                    # the recorder's own context
    shutdown_rclpy(ctx)
    assert asked == [('try_shutdown', None), ('ok', None), ('try_shutdown', ctx), ('ok', ctx)]
    monkeypatch.setattr(rclpy, 'ok', lambda context=None: True)  # other failures not hidden
    with pytest.raises(RCLError):
        shutdown_rclpy()
