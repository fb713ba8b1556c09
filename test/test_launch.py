"""``launch/demo.launch.py`` built with stand-ins for ``launch`` and ``launch_ros``.

``ros2 launch`` cannot run here; what the file declares and passes to each node can be
checked all the same: every action class is replaced by one that records its arguments,
and ``generate_launch_description()`` is called.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import pytest

LAUNCH = Path(__file__).resolve().parent.parent / 'launch' / 'demo.launch.py'


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub(name: str, **attrs) -> types.ModuleType:
    mod = types.ModuleType(name)
    mod.__dict__.update(attrs)
    return mod


def _kind(name: str) -> type:
    return type(name, (_Recorded,), {})


@pytest.fixture()
def description(monkeypatch, tmp_path):
    classes = {n: _kind(n) for n in ('LaunchDescription', 'DeclareLaunchArgument', 'EmitEvent',
                                     'RegisterEventHandler', 'OnProcessExit', 'Shutdown',
                                     'LaunchConfiguration', 'Node', 'ParameterValue')}
    c = classes
    mods = {
        'launch': _stub('launch', LaunchDescription=c['LaunchDescription']),
        'launch.actions': _stub('launch.actions', DeclareLaunchArgument=c['DeclareLaunchArgument'],
                                EmitEvent=c['EmitEvent'],
                                RegisterEventHandler=c['RegisterEventHandler']),
        'launch.event_handlers': _stub('launch.event_handlers',
                                       OnProcessExit=c['OnProcessExit']),
        'launch.events': _stub('launch.events', Shutdown=c['Shutdown']),
        'launch.substitutions': _stub('launch.substitutions',
                                      LaunchConfiguration=c['LaunchConfiguration']),
        'launch_ros': _stub('launch_ros'),
        'launch_ros.actions': _stub('launch_ros.actions', Node=c['Node']),
        'launch_ros.parameter_descriptions': _stub('launch_ros.parameter_descriptions',
                                                   ParameterValue=c['ParameterValue']),
        'ament_index_python': _stub('ament_index_python'),
        'ament_index_python.packages': _stub(
            'ament_index_python.packages', get_package_share_directory=lambda p: str(tmp_path)),
    }
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location('demo_launch', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _config(value) -> str:
    """The launch argument a LaunchConfiguration (possibly in a ParameterValue) reads."""
    if type(value).__name__ == 'ParameterValue':
        value = value.args[0]
    assert type(value).__name__ == 'LaunchConfiguration', value
    return value.args[0]


def _arguments(desc) -> dict:
    return {a.args[0]: a.kwargs for a in desc.args[0]
            if type(a).__name__ == 'DeclareLaunchArgument'}


def _node(desc, executable: str):
    (node,) = [a for a in desc.args[0] if type(a).__name__ == 'Node'
               and a.kwargs['executable'] == executable]
    return node


def test_colour_histogram_is_a_launch_argument_of_the_place_detector(description):
    arg = _arguments(description)['colour_histogram']
    assert arg['default_value'] == 'rgb' and arg['choices'] == ['rgb', 'chromaticity']
    params = _node(description, 'place_detector').kwargs['parameters'][1]
    assert _config(params['colour_histogram']) == 'colour_histogram'
    assert _config(params['kind']) == 'kind'


def test_every_launch_configuration_is_declared(description):
    # a LaunchConfiguration without its DeclareLaunchArgument fails only at launch time
    declared = set(_arguments(description))
    used = set()
    for node in (a for a in description.args[0] if type(a).__name__ == 'Node'):
        for params in node.kwargs.get('parameters', []):
            if isinstance(params, dict):
                used |= {_config(v) for v in params.values()
                         if type(v).__name__ in ('ParameterValue', 'LaunchConfiguration')}
        words = [w for v in node.kwargs.get('arguments', [])
                 for w in (v if isinstance(v, list) else [v])]   # a list is one argument
        used |= {_config(v) for v in words if type(v).__name__ == 'LaunchConfiguration'}
    assert used and used <= declared, used - declared


def test_the_client_title_names_the_maps_kind(description):
    # no --kind for the client: it would call a chromaticity map "both"
    assert '--kind' not in _node(description, 'demo_client').kwargs['arguments']


def test_the_environment_reaches_the_traversal_and_the_clients_ground_truth(description):
    # before: the launch walked Wean Hall only, and the client reported against it
    arg = _arguments(description)['environment']
    assert arg['default_value'] == ''                     # the traversal's own default
    params = _node(description, 'traversal').kwargs['parameters'][1]
    assert _config(params['environment']) == 'environment' and params['mode'] == 'sensors'
    words = _node(description, 'demo_client').kwargs['arguments']
    # one argument '--environment=<file>', never a bare '' a launch might drop
    (joined,) = [w for w in words if isinstance(w, list)]
    assert joined[0] == '--environment=' and _config(joined[1]) == 'environment'


def test_each_node_reads_its_own_config_and_the_clients_exit_ends_the_launch(description,
                                                                             tmp_path):
    for name in ('mapper', 'place_detector', 'traversal'):
        config = _node(description, name).kwargs['parameters'][0]
        assert config == str(tmp_path / 'config' / f'{name}.yaml'), name
    client = _node(description, 'demo_client')
    (handler,) = [a for a in description.args[0] if type(a).__name__ == 'RegisterEventHandler']
    (on_exit,) = handler.args
    assert on_exit.kwargs['target_action'] is client
    (emit,) = on_exit.kwargs['on_exit']
    assert type(emit.kwargs['event']).__name__ == 'Shutdown'


def test_the_client_judges_the_walk_the_traversal_makes(description):
    # the same seed and length: the client's report is of this walk, not of another
    params = _node(description, 'traversal').kwargs['parameters'][1]
    assert params['mode'] == 'sensors' and params['exit_when_done'] is False
    words = _node(description, 'demo_client').kwargs['arguments']
    for arg in ('seed', 'length'):
        assert _config(params[arg]) == _config(words[words.index(f'--{arg}') + 1]) == arg
        assert params[arg].kwargs['value_type'] is int
