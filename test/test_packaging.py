"""The package builds on a real ROS 2 install: package.xml and the requirements files
cover every import of the installed code (package, launch files), and the pins agree."""

from __future__ import annotations

import ast
import configparser
import importlib.metadata
import re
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
