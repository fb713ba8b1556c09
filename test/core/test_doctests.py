"""The Examples sections of the core's docstrings (and of the nodes' message
conversions) run as written: they are documentation, and an example that no longer
holds would mislead a reader."""

import doctest
import importlib
import inspect
import pkgutil

import pytest

import topomap_ros.core

# walk_packages: the modules of subpackages (particle_filter) hold examples too
MODULES = sorted(m.name for m in pkgutil.walk_packages(topomap_ros.core.__path__,
                                                       'topomap_ros.core.'))
NODE_MODULES = ['topomap_ros.nodes.conversions', 'topomap_ros.nodes.markers']


def test_the_core_modules_are_found():
    assert {'topomap_ros.core.grams', 'topomap_ros.core.particle_filter',
            'topomap_ros.core.particle_filter.filter'} <= set(MODULES)


@pytest.mark.parametrize('name', MODULES + NODE_MODULES)
def test_docstring_examples(name):
    if name in NODE_MODULES:
        pytest.importorskip('visualization_msgs')    # message types: a ROS install
    module = importlib.import_module(name)
    failed, attempted = doctest.testmod(module, optionflags=doctest.ELLIPSIS
                                        | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert failed == 0, f'{failed} docstring example(s) of {name} failed (output above)'
    if '>>> ' in inspect.getsource(module):
        assert attempted > 0, f'the examples of {name} were not collected'
