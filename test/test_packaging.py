"""The package builds on a real ROS 2 install: package.xml and the requirements files
cover every import of the installed code (package, launch files), the pins agree, and
``colcon build`` installs scripts, data and share files where ``ros2 run`` and
``ros2 launch`` look for them."""

from __future__ import annotations

import ast
import os
import configparser
import importlib.metadata
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: ROS packages that are not installed by the pip route (only on a ROS install).
ROS_ONLY = {'launch', 'launch_ros'}
#: Cluster backends of the experiments, imported only when asked for (README).
OPTIONAL = {'dask', 'ray'}
#: Distributions whose rosdep key is not python3-<name>.
ROSDEP_KEY = {'opencv-python-headless': 'python3-opencv', 'PyYAML': 'python3-yaml'}


def _package_xml() -> dict[str, set[str]]:
    deps: dict[str, set[str]] = {}
    for el in ET.parse(ROOT / 'package.xml').getroot():
        if el.tag.endswith('depend'):
            deps.setdefault(el.tag, set()).add(el.text.strip())
    return deps


def _pins(name: str) -> dict[str, str]:
    pins = {}
    for line in (ROOT / name).read_text().splitlines():
        m = re.match(r'([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==(\S+)', line.strip())
        if m:
            pins[m.group(1)] = m.group(3)
    return pins


def _imports(paths: list[Path]) -> set[str]:
    """Top-level modules imported by the files (absolute imports only)."""
    mods = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                mods |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods.add(node.module.split('.')[0])
    return mods - set(sys.stdlib_module_names) - {'topomap_ros', '__future__'}


def _installed_code() -> list[Path]:
    return sorted((ROOT / 'topomap_ros').rglob('*.py')) + sorted((ROOT / 'launch').glob('*.py'))


def test_every_import_of_the_installed_code_has_a_dependency():
    deps = _package_xml()
    exec_deps = deps.get('exec_depend', set())
    ros_pins = _pins('requirements-ros.txt')
    dists = importlib.metadata.packages_distributions()
    missing = []
    for mod in sorted(_imports(_installed_code()) - OPTIONAL):
        if mod in ROS_ONLY:
            ok = mod in exec_deps
        else:
            assert mod in dists, f'{mod} is imported but not installed'
            if any(d.startswith('ros-') for d in dists[mod]):
                ok = mod in exec_deps          # a ROS package: its own rosdep key
            else:
                dist = dists[mod][0]
                key = ROSDEP_KEY.get(dist, f'python3-{dist.lower()}')
                ok = key in exec_deps or dist in ros_pins
        if not ok:
            missing.append(mod)
    assert not missing, f'imported, but neither in package.xml nor requirements-ros.txt: {missing}'


def test_requirements_ros_pins_agree_with_the_pip_route_and_hold_no_ros_wheels():
    main, ros = _pins('requirements.txt'), _pins('requirements-ros.txt')
    assert ros and all(main.get(k) == v for k, v in ros.items()), (ros, main)
    assert not any(k.startswith('ros-jazzy-') for k in ros)


def test_setup_cfg_installs_the_scripts_where_ros2_run_finds_them():
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / 'setup.cfg')
    assert cfg['develop']['script_dir'] == '$base/lib/topomap_ros'
    assert cfg['install']['install_scripts'] == '$base/lib/topomap_ros'


def test_the_license_file_names_the_license_package_xml_declares():
    declared = re.search(r'<license>([^<]+)</license>', (ROOT / 'package.xml').read_text())
    assert declared and declared.group(1) == 'BSD-3-Clause'
    text = (ROOT / 'LICENSE').read_text()
    assert text.startswith('BSD 3-Clause License') and 'Neither the name of' in text
    assert "'LICENSE'" in (ROOT / 'setup.py').read_text()       # installed with the package


def test_the_package_ships_its_py_typed_marker(tmp_path):
    # PEP 561: a type checker reads an installed package's hints only with the marker
    assert (ROOT / 'topomap_ros' / 'py.typed').read_bytes() == b''
    proc = subprocess.run([sys.executable, 'setup.py', '-q', 'build_py', '-d', str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / 'topomap_ros' / 'py.typed').is_file()
    assert (tmp_path / 'topomap_ros' / 'core' / 'data' / 'sonar.json').is_file()


def _colcon_install(tmp: Path) -> Path:
    """``colcon build`` of this source tree into ``tmp``; the package's install prefix."""
    colcon = Path(sys.executable).parent / 'colcon'
    proc = subprocess.run(
        [str(colcon), '--log-base', str(tmp / 'log'), 'build', '--paths', str(ROOT),
         '--build-base', str(tmp / 'build'), '--install-base', str(tmp / 'install')],
        cwd=tmp, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return tmp / 'install' / 'topomap_ros'


def test_colcon_build_installs_what_ros2_run_and_ros2_launch_look_for(tmp_path):
    prefix = _colcon_install(tmp_path)
    scripts = {ep.name for ep in importlib.metadata.distribution('topomap_ros').entry_points
               if ep.group == 'console_scripts'}
    assert scripts >= {'mapper', 'place_detector', 'traversal', 'demo_client', 'topomap'}
    assert {p.name for p in (prefix / 'lib' / 'topomap_ros').iterdir()} == scripts
    share = prefix / 'share' / 'topomap_ros'
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'topomap_ros').is_file()
    for rel in ['package.xml', 'LICENSE', *(f'config/{p.name}' for p in ROOT.glob('config/*')),
                *(f'launch/{p.name}' for p in ROOT.glob('launch/*.py'))]:
        assert (share / rel).read_bytes() == (ROOT / rel).read_bytes(), rel

    # The installed copy, not this source tree, answers, and finds its data and scripts
    # the way it would after `source install/setup.bash` (no scripts on PATH).
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    assert (site / 'topomap_ros' / 'py.typed').is_file()
    env = {**os.environ, 'PYTHONPATH': str(site), 'AMENT_PREFIX_PATH': str(prefix),
           'PATH': '/usr/bin:/bin'}
    probe = ("import sys; sys.executable = '/nonexistent/python'\n"
             "import topomap_ros, topomap_ros.demo as d\n"
             "from topomap_ros.core import particle_filter, wean_hall\n"
             "print(topomap_ros.__file__); print(d.config_dir()); print(d.console_script('mapper'))\n"
             "print(sum(len(v) for v in wean_hall.sonar_recordings().values()),"
             " sum(len(v) for v in wean_hall.panoramas().values()))\n")
    proc = subprocess.run([sys.executable, '-c', probe], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    module, config, mapper, counts = proc.stdout.splitlines()
    assert Path(module).is_relative_to(site)
    assert Path(config) == share / 'config'
    assert Path(mapper) == prefix / 'lib' / 'topomap_ros' / 'mapper'
    assert counts == '105 45'

    # An installed console script runs (as `ros2 run topomap_ros topomap` would start it).
    topomap = prefix / 'lib' / 'topomap_ros' / 'topomap'
    (tmp_path / 'labels.txt').write_text('\n'.join('ababcbcbab'))   # a path a-b-c
    for args in (['induce', '--history', 'labels.txt', '--n', '3', '--method', 'sls',
                  '--seed', '0', '--out', 'map.json'],
                 ['grams', '--graph', 'map.json', '--n', '3', '--count']):
        proc = subprocess.run([str(topomap), *args], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) == 6    # aba abc bab bcb cba cbc


def test_every_public_core_module_has_a_page_in_the_api_reference():
    # `make docs` builds doc/ with Sphinx, which the test venv does not have; a module
    # added without a page would be missing from the reference without any warning
    core = ROOT / 'topomap_ros' / 'core'
    # subpackages (particle_filter/) have one page, as a module does
    names = ([p.stem for p in core.glob('*.py')]
             + [p.parent.name for p in core.glob('*/__init__.py')])
    modules = sorted(name for name in names if not name.startswith('_'))
    index = (ROOT / 'doc' / 'api' / 'index.rst').read_text()
    listed = {line.strip() for line in index.splitlines()}
    for name in modules:
        page = ROOT / 'doc' / 'api' / f'{name}.rst'
        assert page.is_file(), f'doc/api/{name}.rst is missing'
        assert f'.. automodule:: topomap_ros.core.{name}' in page.read_text()
        assert name in listed, f'doc/api/index.rst does not list {name}'
