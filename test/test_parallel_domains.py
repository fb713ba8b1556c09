"""The suite's worker processes (``make test`` runs two) each talk on a DDS domain of their own."""

import os
import pathlib
import shutil
import subprocess
import sys

_PROBE = '''
import os
import pathlib


def test_domain():
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'main')
    out = pathlib.Path(os.environ['DOMAIN_PROBE_OUT'])
    (out / worker).write_text(os.environ['ROS_DOMAIN_ID'])
'''


def _domains(tmp_path: pathlib.Path, base: str, *pytest_args: str) -> dict[str, str]:
    suite = tmp_path / 'suite'
    suite.mkdir()
    shutil.copy(pathlib.Path(__file__).with_name('conftest.py'), suite / 'conftest.py')
    (suite / 'test_probe.py').write_text(_PROBE)
    out = tmp_path / 'out'
    out.mkdir()
    env = dict(os.environ, ROS_DOMAIN_ID=base, DOMAIN_PROBE_OUT=str(out))
    env.pop('PYTEST_XDIST_WORKER', None)
    proc = subprocess.run(
        [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', '--rootdir',
         str(suite), *pytest_args, str(suite)],
        env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return {p.name: p.read_text() for p in out.iterdir()}


def test_each_worker_takes_the_next_domain_within_the_safe_range(tmp_path):
    # 101 is the last safe id: the second worker wraps round to 1.
    assert _domains(tmp_path, '101', '-n', '2', '--dist', 'each') == {'gw0': '101', 'gw1': '1'}


def test_without_workers_the_runs_domain_is_kept(tmp_path):
    assert _domains(tmp_path, '17', '-n', '0') == {'main': '17'}
