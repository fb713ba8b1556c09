"""Sphinx configuration of the topomap_ros API reference (``make docs``).

``doc/conf.py`` is where rosdoc2 looks for a package's own Sphinx project; it runs this
file inside a configuration of its own (theme, intersphinx, autodoc mocks of the ROS
packages it cannot import), so nothing here may rely on being run by ``make docs``.
"""

import os
import sys

# Import the package from this checkout when it is not installed (rosdoc2 builds an
# installed package and runs this file from elsewhere: then the test below is false).
_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
if os.path.isfile(os.path.join(_ROOT, 'topomap_ros', '__init__.py')):
    sys.path.insert(0, _ROOT)

import topomap_ros  # noqa: E402

project = 'topomap_ros'
author = 'topomap_ros maintainers'
copyright = 'topomap_ros maintainers, BSD-3-Clause'  # noqa: A001
release = topomap_ros.__version__
version = '.'.join(release.split('.')[:2])

extensions = [
    'sphinx.ext.autodoc',
    'sphinx.ext.napoleon',   # numpydoc sections (Parameters, Returns, Raises, ...)
]

master_doc = 'index'
# rosdoc2 runs sphinx-apidoc into this folder first: its pages would document every
# object a second time.
exclude_patterns = ['_build', 'modules.rst', 'topomap_ros.rst', 'topomap_ros.*.rst']
html_theme = 'alabaster'

# numpydoc only: the docstrings have no Google-style sections
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
# Parameters as one field list: their types are free text ("ndarray, shape (T, D)"),
# which a :type: field would cross-reference word by word.
napoleon_use_param = False

autodoc_member_order = 'bysource'
autodoc_default_options = {'members': True, 'show-inheritance': True}
autodoc_typehints = 'signature'

# Nitpicky mode (make docs: -n) checks every cross-reference; without intersphinx (no
# network needed) the standard library's, numpy's, networkx's and ROS's types cannot
# resolve, so those are ignored, by name. A reference to an object of topomap_ros that
# does not exist is still an error.
nitpick_ignore_regex = [
    (r'py:.*', r'(builtins\.)?(int|float|str|bool|bytes|dict|list|tuple|set|frozenset|object|'
               r'type|callable|None|Ellipsis|Exception|ValueError|TypeError|OSError|'
               r'KeyError|RuntimeError|ImportError|KeyboardInterrupt|BaseException)'),
    (r'py:.*', r'(typing|collections|collections\.abc|os|pathlib|io|argparse|logging|'
               r'threading|multiprocessing|concurrent\.futures|queue|signal|subprocess|'
               r'dataclasses|enum|abc|json|random|numbers)\..*'),
    (r'py:.*', r'(numpy|np|numpy\.typing|npt|networkx|nx|scipy|cv2|matplotlib|pysat|'
               r'rosbags)(\..*)?'),
    (r'py:.*', r'(rclpy|ament_index_python|launch|launch_ros|builtin_interfaces|'
               r'[a-z_]+_msgs|[a-z_]+_srvs|[a-z_]+_interfaces)(\..*)?'),
    # numpydoc types of an Attributes section are free text ("ndarray, shape (B,), float64",
    # "{'optimal', 'unknown'}", "dict of str to str"), which a :type: option
    # cross-references word by word
    (r'py:class', r'.*[^\w.].*|ndarray|u?int(8|16|32|64)|float(32|64)|shape|optional|'
                  r'array_like|[A-Z]\w?'),
    # private names (``_GramTerm``, an annotation of a private class): not documented
    (r'py:.*', r'([\w.]+\.)?_[A-Za-z]\w*(\.\w+)*'),
]


def _untyped_inline_attribute(self):
    # napoleon reads the first line of an attribute's or property's docstring as
    # "type: description" (Google style); here a colon there is prose ("Smallest sigma:
    # below, ..."), and the types come from the annotations.
    lines = self._dedent(self._consume_to_end())
    return '', self.__class__(lines, self._config).lines()


def _subpackage_data_docs():
    """Let autodoc find the ``#:`` comments of the constants a core subpackage re-exports.

    autodoc reads a constant's comment with the source analyser of the module it
    documents, for a subpackage (``particle_filter/``) its ``__init__``, while the
    comments are in the submodules that define the constants: without this it would
    leave them out as undocumented. The analyser of a module is made once and cached,
    so the comments (and the constants' annotated types) are added to the package's.
    """
    import importlib
    import pkgutil

    import topomap_ros.core
    from sphinx.pycode import ModuleAnalyzer

    for pkg in pkgutil.iter_modules(topomap_ros.core.__path__, 'topomap_ros.core.'):
        if not pkg.ispkg:
            continue
        module = importlib.import_module(pkg.name)
        package = ModuleAnalyzer.for_module(pkg.name)
        package.analyze()
        for sub in pkgutil.iter_modules(module.__path__, pkg.name + '.'):
            analyzer = ModuleAnalyzer.for_module(sub.name)
            for key, comment in analyzer.find_attr_docs().items():
                scope, name = key
                if not scope and name in getattr(module, '__all__', ()):
                    package.attr_docs.setdefault(key, comment)
                    if key in analyzer.annotations:         # shown as a module's would be
                        package.annotations.setdefault(key, analyzer.annotations[key])


def setup(app):
    from sphinx.ext.napoleon.docstring import GoogleDocstring
    if hasattr(GoogleDocstring, '_consume_inline_attribute'):
        GoogleDocstring._consume_inline_attribute = _untyped_inline_attribute
    _subpackage_data_docs()
