"""The ``mapper`` console script on SIGINT / SIGTERM: exit 0, no traceback, map saved."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float32MultiArray, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from topomap_ros.core.mapio import read_map_json  # noqa: E402
from topomap_ros.demo import config_dir, console_script  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402
from _ros_spin import spin_until  # noqa: E402
from _session import end_session  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.timeout(90)]


@pytest.fixture
def client():
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('signal_test_client', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    yield node, ex
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def _signalled(proc: subprocess.Popen, sig: int) -> str:
    """Send ``sig`` to a running ``proc`` and return its output; killed if it has not
    ended 20 s later."""
    try:
        if proc.poll() is None:
            proc.send_signal(sig)
        return proc.communicate(timeout=20)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_exits_0_without_traceback_and_saves(client, tmp_path, sig):
    node, ex = client
    target = tmp_path / 'saved' / 'map.json'
    proc = subprocess.Popen(
        [console_script('mapper'), '--ros-args', '--params-file',
         str(config_dir() / 'mapper.yaml'), '-p', 'n:=3', '-p', 'save_on_shutdown:=true',
         '-p', f'map_path:={target}'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy())
    try:
        pub = node.create_publisher(Float32MultiArray, 'place_fingerprint',
                                    conv.fingerprint_qos())
        maps = []
        node.create_subscription(String, 'topological_map',
                                 lambda m: maps.append(json.loads(m.data)), conv.map_qos())
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 20), \
            'mapper did not subscribe'
        values = [1.17, 1.36, 2.16, 1.36, 1.17, 1.36, 2.16, 2.16]
        for v in values:
            pub.publish(conv.fingerprint_to_msg('sonar_radius', [v]))
        assert spin_until(ex, lambda: maps and len(maps[-1]['assignment']) == len(values), 20)
    finally:
        out = _signalled(proc, sig)
    assert proc.returncode == 0, out
    assert 'Traceback' not in out, out
    assert 'map saved to' in out, out
    assert 'Failed to publish log message' not in out, out   # to the /rosout that is gone
    G, meta = read_map_json(target)
    assert len(meta['assignment']) == len(values)
    assert meta['assignment'] == maps[-1]['assignment']
    assert target.with_suffix('.graphml').is_file()


def test_the_shutdown_log_in_a_namespace_comes_from_the_node_s_logger(client, tmp_path):
    # before: '[mapper.shutdown]', whatever the namespace
    node, ex = client
    proc = subprocess.Popen(
        [console_script('mapper'), '--ros-args', '-r', '__ns:=/robot1', '-p',
         'save_on_shutdown:=true', '-p', f'map_path:={tmp_path / "map.json"}'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy())
    try:
        ready = proc.stdout.readline()           # built, not yet spinning
        assert '[robot1.mapper]: mapper ready' in ready, ready
        # a signal before the spin ends start-up without the shutdown path: wait until
        # the mapper answers a service, i.e. spins
        cli = node.create_client(Trigger, '/robot1/mapper/save_map')
        assert spin_until(ex, cli.service_is_ready, 20)
        answer = cli.call_async(Trigger.Request())
        assert spin_until(ex, answer.done, 20)
    finally:
        out = _signalled(proc, signal.SIGINT)
    assert proc.returncode == 0, out
    assert ('[robot1.mapper.shutdown]: nothing to save on shutdown: no map yet (no '
            'fingerprint received)') in out, out
    assert 'Failed to publish log message' not in out, out


def test_bad_parameter_exits_2_with_one_line(tmp_path):
    proc = subprocess.run([console_script('mapper'), '--ros-args', '-p', 'n:=4'],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr
    assert 'odd' in proc.stderr


@pytest.mark.parametrize('arg, line', [
    # before: 'parameter n: n must be odd ...', the name twice
    ('n:=4', 'n must be odd and >= 1, got 4'),
    ('queue_depth:=5', 'queue_depth must be 0 (keep all) or >= 100, got 5'),
    ('kind:=bogus', "kind: unknown fingerprint kind 'bogus'; known: "),
    ('initial_map:=/no/such.json', "initial_map '/no/such.json' is not a file"),
])
def test_a_refused_parameter_is_named_once(arg, line):
    proc = subprocess.run([console_script('mapper'), '--ros-args', '-p', arg],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'mapper: bad parameter: {line}'), lines


def test_a_map_path_under_a_file_is_refused_at_start_up(tmp_path):
    # before: accepted, and with save_on_shutdown the map was lost at the shutdown
    (tmp_path / 'notes').write_text('')
    target = tmp_path / 'notes' / 'maps' / 'm.json'
    proc = subprocess.run([console_script('mapper'), '--ros-args', '-p',
                           f'map_path:={target}', '-p', 'save_on_shutdown:=true'],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [
        f"mapper: bad parameter: map_path '{target}': {tmp_path / 'notes'} is not a folder"]


@pytest.mark.parametrize('arg, words', [
    ('n:=0', 'n'),                        # outside the declared range (rclpy's check)
    ('psi:=1.5', 'psi'),
    ('n:=5.0', 'n'),                      # wrong type
    ('queue_depth:=10', 'queue_depth'),   # below the contract's depth 100
])
def test_out_of_range_or_mistyped_parameter_exits_2_with_one_line(arg, words):
    proc = subprocess.run([console_script('mapper'), '--ros-args', '-p', arg],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith('mapper: ') and words in lines[0], lines


@pytest.mark.parametrize('node, arg, line', [
    ('mapper', 'reinduce_idle:=2',
     'reinduce_idle must be a double, got an integer: 2 (write 2.0)'),
    ('mapper', 'n:=101', 'n must be in 1..99, got 101'),
    ('mapper', 'psi:=1.5', 'psi must be in 0.0..1.0, got 1.5'),
    ('mapper', 'n:=5.0', 'n must be an integer, got a double: 5.0'),
    ('mapper', 'publish_markers:=1', 'publish_markers must be true or false, got an '
                                     'integer: 1'),
    ('mapper', 'frame_id:=12', "frame_id must be a string, got an integer: 12 (quote it: "
                               "'12')"),
    ('traversal', 'length:=0', 'length must be in 1..1000000, got 0'),
    ('place_detector', 'tolerance:=1', 'tolerance must be a double, got an integer: 1 '
                                       '(write 1.0)'),
])
def test_a_mistyped_or_out_of_range_parameter_is_one_line_naming_what_is_wanted(node, arg,
                                                                                 line):
    # before: rclpy's "Trying to set parameter 'reinduce_idle' to '2' of type 'INTEGER',
    # expecting type 'DOUBLE': reinduce_idle" and "Invalid parameter value (101) for
    # parameter. Reason: Parameter n out of range. Min: 1, Max: 99, value: 101: n"
    proc = subprocess.run([console_script(node), '--ros-args', '-p', arg],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [f'{node}: bad parameter: {line}']


@pytest.mark.parametrize('node', ['mapper', 'place_detector', 'traversal'])
@pytest.mark.parametrize('ros_args', [['--params-file', '/no/such/params.yaml'],
                                      ['-p', 'n']], ids=['missing-params-file', 'no-value'])
def test_arguments_rcl_cannot_parse_exit_2_with_one_line(node, ros_args):
    # before: rclpy.init's RCLError as a 15-line traceback and exit code 1
    proc = subprocess.run([console_script(node), '--ros-args', *ros_args],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines[-1].startswith(f'{node}: cannot start: '), lines
    assert ' at /' not in lines[-1]           # rcl's source locations are cut off
    if ros_args[0] == '--params-file':        # checked before rcl logs a line of its own
        assert lines == [f'{node}: cannot start: --params-file /no/such/params.yaml: '
                         f'no such file']
    else:                                     # rcl's own error line, then ours
        assert len(lines) == 2 and '[rcl]' in lines[0], lines



def test_a_parameter_without_a_value_is_one_line_before_rcl():
    # before: rcl's line, then "Couldn't parse parameter override rule: '-p kind:='.
    # Error: error not set" (a shell's kind:='' for the documented empty string)
    proc = subprocess.run([console_script('mapper'), '--ros-args', '-p', 'kind:='],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines == ['mapper: cannot start: -p kind:= has no value; an empty string is '
                     '-p "kind:=\'\'"'], lines


def test_a_folder_as_params_file_is_one_line_before_rcl(tmp_path):
    # a folder is no parameters file: refused by our check, before rcl logs its own line
    proc = subprocess.run([console_script('mapper'), '--ros-args', '--params-file',
                           str(tmp_path)],
                          capture_output=True, text=True, timeout=30, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines == [f'mapper: cannot start: --params-file {tmp_path}: no such file'], lines

def _mapper_reinducing(node, ex, steps: int) -> subprocess.Popen:
    """A mapper (own session) given ``steps`` fused fingerprints; its idle re-induction's
    process has been started when this returns."""
    from topomap_ros.core import wean_hall
    from topomap_ros.core.environments import random_traversal

    kind = 'sonar_radius+rgb_hist_5x5x5'          # its replay of 1000 takes ~10 s
    walk = random_traversal(wean_hall.wean_graph(), steps, seed=2)
    X = wean_hall.sample_fingerprints(walk, kind, seed=2)
    proc = subprocess.Popen(
        [console_script('mapper'), '--ros-args', '--params-file',
         str(config_dir() / 'mapper.yaml'), '-p', 'reinduce_idle:=0.3',
         '-p', 'reinduce_every:=0'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy(),
        start_new_session=True)
    try:
        pub = node.create_publisher(Float32MultiArray, 'place_fingerprint',
                                    QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                               reliability=ReliabilityPolicy.RELIABLE))
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 20)
        for x in X:
            pub.publish(conv.fingerprint_to_msg(kind, x))
        # the idle re-induction starts its process 0.3 s after the last fingerprint; the
        # resource tracker comes up just before it, so wait for the process itself
        deadline = time.monotonic() + 60.0
        while not _induction_children(proc.pid):
            assert time.monotonic() < deadline and proc.poll() is None, \
                'no re-induction process'
            time.sleep(0.002)
    except BaseException:
        _end(proc)
        raise
    return proc


def _end(proc: subprocess.Popen) -> str:
    """The mapper's output once it ended (killed with its session after 30 s)."""
    return end_session(proc, 30)[0]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_during_a_reinduction_exits_0_and_ends_its_process(client, tmp_path, sig):
    # Ctrl-C in a terminal signals the whole process group, the re-induction's process too
    node, ex = client
    proc = _mapper_reinducing(node, ex, 1000)
    try:
        children = _children(proc.pid)
        # once it ignores SIGINT, i.e. is running the re-induction
        assert spin_until(ex, lambda: all(_sigint_in(c, 'SigIgn') for c in
                                          _induction_children(proc.pid)), 60)
        spin_until(ex, lambda: False, 0.5)
        os.killpg(proc.pid, sig) if sig == signal.SIGINT else proc.send_signal(sig)
    finally:
        out = _end(proc)
    assert proc.returncode == 0, out
    assert 'Traceback' not in out, out
    deadline = time.monotonic() + 10.0          # reaped by now on a loaded machine too
    while [c for c in children if _alive(c)] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [c for c in children if _alive(c)], 'the re-induction process outlived the node'


def test_ctrl_c_while_the_reinduction_process_starts_prints_no_traceback(client):
    # Between Python's start (its SIGINT handler installed) and the loop that ignores
    # SIGINT, the process imports for about a second; a Ctrl-C then used to end it with
    # a KeyboardInterrupt traceback on the mapper's terminal.
    node, ex = client
    proc = _mapper_reinducing(node, ex, 60)
    try:
        deadline = time.monotonic() + 30.0
        while not (starting := [c for c in _induction_children(proc.pid)
                                if _sigint_in(c, 'SigCgt')]):
            if time.monotonic() > deadline or not _induction_children(proc.pid):
                break
            time.sleep(0.002)
        if starting:
            os.killpg(proc.pid, signal.SIGINT)
    finally:
        out = _end(proc)
    if not starting:
        pytest.skip('the re-induction process ignored SIGINT before it could be signalled')
    assert proc.returncode == 0, out
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out


def _children(pid: int) -> list[int]:
    """Child processes of ``pid``, started by any of its threads."""
    out = []
    for task in Path(f'/proc/{pid}/task').glob('*'):
        try:
            out += [int(c) for c in (task / 'children').read_text().split()]
        except OSError:
            pass
    return out


def _sigint_in(pid: int, mask: str) -> bool:
    """Whether SIGINT is in a signal mask of process ``pid`` (``SigIgn``, ``SigCgt``: its
    status in /proc)."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return False
    bits = int(next(ln for ln in status.splitlines() if ln.startswith(f'{mask}:')).split()[1],
               16)
    return bool(bits >> (signal.SIGINT - 1) & 1)


def _induction_children(pid: int) -> list[int]:
    """Children of ``pid`` started by multiprocessing's spawn (the re-induction process)."""
    out = []
    for child in _children(pid):
        try:
            cmdline = Path(f'/proc/{child}/cmdline').read_bytes()
        except OSError:
            continue
        if b'spawn_main' in cmdline:
            out.append(child)
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split()[2] != 'Z'
    except OSError:
        return False
