"""A parameter override a node does not declare (a typo in a params file or a ``-p``) is
one warning at start-up, with the closest declared name; rclpy's own parameters, the
shipped config files and the sections of other nodes give none."""

from __future__ import annotations

from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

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
