"""A parameter override a node does not declare (a typo in a params file or a ``-p``) is
one warning at start-up, with the closest declared name; rclpy's own parameters, the
shipped config files and the sections of other nodes give none. ``--help`` lists the
parameters the node declares."""

from __future__ import annotations

import os
import re
import subprocess
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from topomap_ros.demo import console_script  # noqa: E402
from topomap_ros.nodes._main import declared_parameters  # noqa: E402
from topomap_ros.nodes.mapper import Mapper  # noqa: E402
from topomap_ros.nodes.place_detector import PlaceDetector  # noqa: E402
from topomap_ros.nodes.traversal import Traversal  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.timeout(60)]

NODES = {'mapper': Mapper, 'place_detector': PlaceDetector, 'traversal': Traversal}
CONFIG = Path(__file__).resolve().parents[2] / 'config'


def _warnings(capfd, node: str, ros_args=(), **kwargs) -> list[str]:
    """The WARN lines that building ``node`` in a fresh context logs."""
    ctx = Context()
    rclpy.init(context=ctx, args=['node', '--ros-args', *ros_args] if ros_args else None)
    try:
        capfd.readouterr()
        NODES[node](context=ctx, **kwargs).destroy_node()
        err = capfd.readouterr().err
    finally:
        rclpy.shutdown(context=ctx)
    return [line for line in err.splitlines() if '[WARN]' in line]


@pytest.mark.parametrize('node, typo, meant', [('mapper', 'particle', 'particles'),
                                               ('place_detector', 'tolerence', 'tolerance'),
                                               ('traversal', 'lenght', 'length'),
                                               ('mapper', 'kidn', 'kind'),
                                               ('mapper', 'psii', 'psi')])
def test_an_undeclared_override_is_one_warning_with_the_closest_name(capfd, node, typo,
                                                                     meant):
    warnings = _warnings(capfd, node, parameter_overrides=[
        Parameter(typo, value=50), Parameter('use_sim_time', value=False)])
    assert len(warnings) == 1, warnings
    assert warnings[0].endswith(f"[{node}]: parameter '{typo}' is not a {node} parameter "
                                f"(did you mean '{meant}'?); ignored")


@pytest.mark.parametrize('node, other', [('place_detector', 'gram_weight'),
                                         ('mapper', 'bag_path'),
                                         ('traversal', 'image_timeout')])
def test_another_nodes_parameter_gets_no_suggestion(capfd, node, other):
    # a /** section gives every node the others' parameters; before, difflib's default
    # cutoff suggested 'image_height' for the mapper's 'gram_weight'
    warnings = _warnings(capfd, node, parameter_overrides=[Parameter(other, value=1)])
    assert len(warnings) == 1, warnings
    assert warnings[0].endswith(f"[{node}]: parameter '{other}' is not a {node} parameter; "
                                f"ignored")


def test_a_params_file_warns_for_its_own_sections_only(capfd, tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text('\n'.join([
        '/**:',
        '  ros__parameters:',
        '    particle: 50',            # a typo, in the section every node reads
        '    n: 3',
        'mapper:',
        '  ros__parameters:',
        '    seed: 2',
        '    zzz: 1',                  # nothing close
        'place_detector:',             # another node's section: not the mapper's business
        '  ros__parameters:',
        '    tolerance: 0.1',
        '',
    ]))
    warnings = _warnings(capfd, 'mapper', ['--params-file', str(params),
                                           '-p', 'psii:=0.5', '-p', 'traversal:rate:=5.0'])
    assert len(warnings) == 1, warnings
    assert warnings[0].endswith(
        "[mapper]: parameters 'particle' (did you mean 'particles'?), 'psii' (did you mean "
        "'psi'?) and 'zzz' are not mapper parameters; ignored")


@pytest.mark.parametrize('node', sorted(NODES))
def test_the_shipped_config_files_give_no_warning(capfd, node):
    assert _warnings(capfd, node, ['--params-file', str(CONFIG / f'{node}.yaml'),
                                   '-p', 'use_sim_time:=false']) == []


@pytest.mark.parametrize('ros_args, warning', [
    # a bag_path without mode:=bag walked Wean Hall without a hint
    (['-p', 'bag_path:=walk_bag'],
     "parameter 'bag_path' (bag mode) is not read in sensors mode; ignored"),
    (['-p', 'mode:=fingerprints', '-p', 'beams:=90', '-p', 'frame_id:=sonar',
      '-p', 'playback_rate:=2.0'],
     "parameters 'playback_rate' (bag mode), 'beams' (sensors mode) and 'frame_id' "
     "(sensors mode) are not read in fingerprints mode; ignored"),
    # the shipped file lists every parameter: only its non-default ones count
    (['--params-file', str(CONFIG / 'traversal.yaml'), '-p', 'mode:=fingerprints'],
     "parameter 'sensor_qos' (sensors and bag modes) is not read in fingerprints mode; "
     "ignored"),
])
def test_a_parameter_the_traversal_mode_does_not_read_is_one_warning(capfd, ros_args,
                                                                     warning):
    warnings = _warnings(capfd, 'traversal', ros_args)
    assert len(warnings) == 1, warnings
    assert warnings[0].endswith(f'[traversal]: {warning}')


def test_parameters_the_mode_reads_or_left_at_their_defaults_give_no_warning(capfd):
    # the defaults of other modes' parameters, given explicitly, change nothing
    assert _warnings(capfd, 'traversal', [
        '-p', 'mode:=fingerprints', '-p', 'kind:=sonar', '-p', 'seed:=4',
        '-p', 'beams:=72', '-p', "bag_path:=''", '-p', 'wait_for_topics:=x']) == []
    assert _warnings(capfd, 'traversal', ['-p', "kind:=''", '-p', 'beams:=90',
                                          '-p', 'sensor_qos:=reliable']) == []


@pytest.mark.parametrize('node, waits', [
    ('traversal', 'the walk (or replay) and /diagnostics wait'),
    ('mapper', '/diagnostics waits'),
    ('place_detector', '/diagnostics, image_timeout and the sending of held fingerprints '
                       'wait')])
def test_use_sim_time_without_a_clock_is_one_warning(capfd, monkeypatch, node, waits):
    # before: the traversal sat silent (its timer runs on ROS time, 0 without /clock)
    from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
    from topomap_ros.nodes import _main  # noqa: PLC0415
    monkeypatch.setattr(_main, 'SIM_TIME_WAIT', 0.2, raising=False)
    for sim_time in (True, False):
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            built = NODES[node](context=ctx, parameter_overrides=[
                Parameter('use_sim_time', value=sim_time),
                Parameter('wait_for_subscribers', value=False)] if node == 'traversal'
                else [Parameter('use_sim_time', value=sim_time)])
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(built)
            capfd.readouterr()
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            ex.shutdown()
            built.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
        warnings = [line for line in capfd.readouterr().err.splitlines() if '[WARN]' in line]
        if sim_time:
            assert len(warnings) == 1, warnings       # once, though 5 periods went by
            assert warnings[0].endswith(
                f'[{node}]: use_sim_time is true and no /clock message has come in 0.2 s: '
                f'{waits} until one does (a simulator\'s, or ros2 bag play --clock); set '
                f'use_sim_time false to run on the computer\'s clock')
        else:
            assert warnings == []


# --------------------------------------------------------------------------- --help

def _help(node: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([console_script(node), *args], capture_output=True, text=True,
                          timeout=30, env=os.environ.copy())


@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize('node', sorted(NODES))
def test_help_prints_the_usage_with_every_parameter_and_exits_0(node, flag):
    # before: the node started (and spun until killed)
    proc = _help(node, flag, '--ros-args', '-p', 'n:=4')   # the ROS arguments not read
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ''
    out = proc.stdout
    assert out.startswith(f'usage: {node} [-h] [--ros-args ')
    assert '-p name:=value' in out and '--params-file FILE' in out
    ctx = Context()
    rclpy.init(context=ctx, args=['node'])
    try:
        bare = rclpy.node.Node('bare', context=ctx)      # rclpy's own parameters
        built = NODES[node](context=ctx)
        declared = {name: built.get_parameter(name).value
                    for name in built._parameters if not bare.has_parameter(name)}
        built.destroy_node()
        bare.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    listed = dict(re.findall(r'^  (\w+) \(\w+, default ([^,)]+)', out, re.M))
    # every parameter the node declares, with its default, in the node's order
    assert list(listed) == list(declared)
    for name, value in declared.items():
        spelled = {True: 'true', False: 'false'}.get(value, None) if isinstance(
            value, bool) else (f"'{value}'" if isinstance(value, str) else repr(value))
        assert listed[name] == spelled, name


def test_the_help_gives_type_range_and_description():
    out = _help('mapper', '--help').stdout
    assert ('  reinduce_idle (double, default 2.0, 0.0..86400.0)\n'
            '      s without a fingerprint after which the history is re-induced as by '
            '~/reinduce, 0\n      = never\n') in out


@pytest.mark.parametrize('node, named, listed', [
    ('traversal', ['mode', 'sensor_qos', 'image_transport'], ['image_encoding']),
    ('place_detector', ['kind', 'colour_histogram', 'sensor_qos', 'image_transport'], []),
    ('mapper', ['kind'], [])])
def test_the_help_lists_the_choices_of_a_parameter_once(node, named, listed):
    # before: the description's own list, then '; one of: ...' with the same names
    out = _help(node, '--help').stdout
    blocks = dict(re.findall(r'^  (\w+) \(.*\n((?:      .*\n?)+)', out, re.M))
    choices = {name: desc.additional_constraints[len('one of: '):].split(', ')
               for name, _, desc in declared_parameters(NODES[node]._declare_parameters)
               if desc.additional_constraints}
    assert sorted(choices) == sorted(named + listed)
    for name in named + listed:
        text = ' '.join(blocks[name].split())
        for choice in choices[name]:
            assert re.search(rf'(?<![\w+]){re.escape(choice)}(?![\w+])', text), (name, choice)
        # a description that names every choice gets no list; one that does not, the list
        assert ('one of:' in text) == (name in listed), text


@pytest.mark.parametrize('node', sorted(NODES))
def test_help_into_a_closed_pipe_is_quiet_and_exits_0(node):
    # `mapper --help | head -1`: the reader may be gone before the text is written
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([console_script(node), '--help'], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=30,
                              env=os.environ.copy())
    finally:
        os.close(write)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ''


def test_help_creates_no_participant(monkeypatch, capsys):
    from topomap_ros.nodes import mapper, place_detector

    def refused(*args, **kwargs):
        raise AssertionError('rclpy.init called')
    monkeypatch.setattr(rclpy, 'init', refused)
    with pytest.raises(SystemExit) as ended:
        mapper.main(['mapper', '--help'])
    assert ended.value.code == 0
    assert place_detector.main(['place_detector', 'x', '-h']) == 0
    assert capsys.readouterr().out.count('usage: ') == 2


@pytest.mark.parametrize('argv, asked', [
    (['mapper', '--help'], True),
    (['mapper', '-h', '--ros-args', '-p', 'n:=3'], True),
    (['mapper', '--ros-args', '-p', 'n:=3'], False),
    (['mapper', '--ros-args', '-h'], False),      # rcl's argument, as before
    (['-h'], False),                              # the program's name
])
def test_help_is_asked_for_before_the_ros_arguments_only(argv, asked):
    from topomap_ros.nodes._main import help_requested
    assert help_requested(argv) is asked
