"""Pauses of a sensors-mode walk across three processes: longest fingerprint gap, walk time.

Starts ``mapper``, ``place_detector`` (kind both) and ``traversal`` (rate 100, 100 visits,
seed 1) with the files in ``config/``, as a user would, and records when the fingerprints
reach a reliable keep-all subscriber here. A walk of 500 scans at 100 Hz takes ~5 s; each
pause of the traversal's acknowledgement window waiting for Fast DDS's periodic heartbeat
shows as a gap of about its period. The traversal sets ``config/fastdds_heartbeat.xml``
(0.1 s) itself; ``--fastdds-default`` gives it a profile of Fast DDS's defaults (3 s)
instead, as a user's own profile file does, to see the pauses.

Usage: ``ROS_DOMAIN_ID=.. .venv/bin/python bench/bench_walk_gaps.py [--repeat 3]
[--rate 100] [--fastdds-default]``
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float32MultiArray

from topomap_ros.demo import config_dir, console_script


DEFAULTS_PROFILE = ('<?xml version="1.0" encoding="UTF-8" ?>\n<profiles xmlns='
                    '"http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
                    '  <data_writer profile_name="defaults" is_default_profile="true"/>\n'
                    '</profiles>\n')


def one_walk(rate: float, defaults: bool, logs: Path, node) -> tuple[list[float], float]:
    """Arrival times of the walk's fingerprints and the traversal's run time [s]."""
    cfg = config_dir()
    arrivals: list[float] = []
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    sub = node.create_subscription(Float32MultiArray, 'place_fingerprint',
                                   lambda _m: arrivals.append(time.monotonic()), qos)
    procs = []

    def start(name: str, args: list[str], env: dict | None = None) -> subprocess.Popen:
        fh = open(logs / f'{name}.log', 'w')  # noqa: SIM115  (the child keeps it)
        p = subprocess.Popen([console_script(name), '--ros-args', *args], stdout=fh,
                             stderr=subprocess.STDOUT, env=env or os.environ.copy())
        fh.close()
        procs.append(p)
        return p

    try:
        start('mapper', ['--params-file', str(cfg / 'mapper.yaml')])
        start('place_detector', ['--params-file', str(cfg / 'place_detector.yaml'),
                                 '-p', 'kind:=both'])
        end = time.monotonic() + 4.0          # the two come up and match this node
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        env = os.environ.copy()
        if defaults:
            (logs / 'defaults.xml').write_text(DEFAULTS_PROFILE)
            env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(logs / 'defaults.xml')
        t0 = time.monotonic()
        trav = start('traversal', ['--params-file', str(cfg / 'traversal.yaml'),
                                   '-p', f'rate:={rate}', '-p', 'exit_when_done:=true'], env)
        while trav.poll() is None and time.monotonic() - t0 < 120:
            rclpy.spin_once(node, timeout_sec=0.05)
        seconds = time.monotonic() - t0
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return arrivals, seconds
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        node.destroy_subscription(sub)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--rate', type=float, default=100.0)
    ap.add_argument('--fastdds-default', action='store_true',
                    help="the traversal with Fast DDS's default heartbeat period (3 s)")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_walk_gaps')
    try:
        for i in range(args.repeat):
            with tempfile.TemporaryDirectory(prefix='walk_gaps_') as d:
                t, seconds = one_walk(args.rate, args.fastdds_default, Path(d), node)
            gaps = [b - a for a, b in zip(t, t[1:])]
            longest = max(gaps, default=float('nan'))
            span = t[-1] - t[0] if t else float('nan')
            print(f'walk {i + 1}: {len(t)} fingerprints over {span:.2f} s, longest gap '
                  f'{longest:.2f} s, {sum(g > 1.0 for g in gaps)} gap(s) > 1 s; '
                  f'traversal ran {seconds:.2f} s', flush=True)
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == '__main__':
    main()
