"""`python -m topomap_ros.demo` as the README runs it (shortened walk for speed)."""

from __future__ import annotations

import sys

import pytest
from _demo_run import run_demo
from _stalled_import import signalled_during_import

pytest.importorskip('rclpy')

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(280)]


def test_demo_runs_and_writes_picture(tmp_path):
    png = tmp_path / 'pics' / 'demo_map.png'
    proc = run_demo('--seed', '2', '--length', '40', '--out', str(png))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert 'Traceback' not in proc.stderr
    assert out.count('  vertex ') >= 2
    assert '  edges: ' in out
    assert 'isomorphic to the ground truth: ' in out
    assert 'partition accuracy: ' in out
    assert 'fingerprints: 40 for 40 visits (one per visit)' in out
    acc = float(out.split('partition accuracy: ')[1].split()[0])
    assert 0.0 < acc <= 1.0
    assert png.is_file() and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_demo_with_compressed_panoramas(tmp_path):
    # the traversal publishes PNGs on camera/panorama/compressed, the detector decodes
    # them: lossless, so one colour fingerprint per visit as from raw panoramas
    proc = run_demo('--seed', '3', '--length', '20', '--kind', 'colour', '--image-transport',
                    'compressed', '--logs', str(tmp_path), '--out', str(tmp_path / 'm.svg'))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'fingerprints: 20 for 20 visits (one per visit)' in proc.stdout
    assert 'kind rgb_hist_5x5x5' in proc.stdout
    assert (tmp_path / 'm.svg').read_bytes().startswith(b'<?xml')
    log = (tmp_path / 'place_detector.log').read_text()
    assert 'panoramas from /camera/panorama/compressed' in log


@pytest.mark.parametrize('mode, kind', [('sensors', 'both'), ('fingerprints', 'colour'),
                                        ('bag', 'both')])
def test_demo_with_chromaticity_histograms(tmp_path, mode, kind):
    # sensors: the detector's colour_histogram; fingerprints, bag: database fingerprints
    # of the chromaticity kind. Before: no --colour-histogram (exit 2).
    label = {'both': 'sonar_radius+rgb_chroma_5x5x5', 'colour': 'rgb_chroma_5x5x5'}[kind]
    proc = run_demo('--seed', '4', '--length', '20', '--kind', kind, '--colour-histogram',
                    'chromaticity', '--mode', mode, '--online', '--logs', str(tmp_path), '--out',
                    str(tmp_path / 'm.svg'))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f'kind {label}; ' in proc.stdout                  # the start line
    assert f'(n = 5, kind {label}, 20 fingerprints' in proc.stdout
    assert 'fingerprints: 20 for 20 visits (one per visit)' in proc.stdout


def test_demo_bad_arguments_exit_2():
    proc = run_demo('--n', '4', timeout=60)
    assert proc.returncode == 2
    assert 'odd' in proc.stderr and 'Traceback' not in proc.stderr
    proc = run_demo('--mode', 'fingerprints', '--image-transport', 'compressed', timeout=60)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    assert len(proc.stderr.splitlines()) == 1 and 'needs --mode sensors' in proc.stderr


def test_demo_unwritable_picture_is_one_line_and_exit_2_before_the_run(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('')       # a file where the picture's folder should be
    proc = run_demo('--length', '10', '--mode', 'fingerprints', '--out', str(blocker / 'map.png'),
                    timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stdout == ''                               # no node was started
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('topomap_ros.demo: error: cannot write '), lines
    assert 'Not a directory' in lines[0] and 'Traceback' not in proc.stderr


@pytest.mark.parametrize('module, sig', [('numpy', 'SIGINT'), ('numpy', 'SIGTERM'),
                                         ('rclpy', 'SIGINT'), ('matplotlib', 'SIGINT'),
                                         ('matplotlib', 'SIGTERM')])
def test_a_signal_during_the_imports_is_an_interruption(tmp_path, module, sig):
    # numpy: the module's own imports; rclpy: the client's, before any node starts;
    # matplotlib: the picture's, after the run (the nodes are stopped by then).
    # before: a KeyboardInterrupt traceback and death by SIGINT, or death by SIGTERM
    code, out, err = signalled_during_import(
        tmp_path, [sys.executable, '-m', 'topomap_ros.demo', '--length', '5', '--mode',
                   'fingerprints', '--online', '--out', str(tmp_path / 'x.png')],
        module, sig, start_wait=100)
    assert code == 130, err
    assert err.splitlines()[-1] == 'topomap_ros.demo: interrupted' and 'Traceback' not in err, err
    assert not (tmp_path / 'x.png').exists()
