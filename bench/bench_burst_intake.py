"""Mapper intake under a burst: how fast a burst leaves DDS for the mapper's queue.

Starts the ``mapper`` console script (n = 1, 1 particle: the cheapest filter, so that
the intake, not the filter, is measured) as its own process, publishes ``--count`` sonar
fingerprints as fast as it can (reliable, keep last ``--count``) and follows the mapper's
``/diagnostics`` for ``--watch`` seconds. Reports when every fingerprint had been received,
how many were processed by then (a burst that is received as fast as it is processed has
stayed in DDS, where ``~/reset`` cannot discard it), and the largest gap between two
diagnostics reports (the executor kept answering while the worker ran).

``--busy K`` runs K CPU-bound processes next to it, for a loaded machine. The intake
rate also depends on the DDS transport and on rclpy's executor (about 2-3 ms of Python
per message when the machine is slow), and it varies from hour to hour: compare two
versions with runs made alternately.

Usage: ``.venv/bin/python bench/bench_burst_intake.py [--count 10000] [--watch 30]
[--busy 4]``
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

from _bench_client import client_node, isolate_domain, shutdown

_SPIN = 'while True:\n    pass\n'


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--count', type=int, default=10_000)
    ap.add_argument('--watch', type=float, default=30.0, help='s to follow /diagnostics')
    ap.add_argument('--busy', type=int, default=0, metavar='K',
                    help='CPU-bound processes to run alongside')
    args = ap.parse_args()
    isolate_domain()

    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float32MultiArray

    from topomap_ros.demo import console_script
    from topomap_ros.nodes import conversions as conv

    hogs = [subprocess.Popen([sys.executable, '-c', _SPIN]) for _ in range(args.busy)]
    mapper = subprocess.Popen(
        [console_script('mapper'), '--ros-args', '-p', 'n:=1', '-p', 'particles:=1',
         '-p', 'diagnostics_period:=0.2', '-p', 'publish_markers:=false',
         '-p', 'reinduce_idle:=0.0'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node, ex = client_node('bench_burst_intake')
    reports: list[tuple[float, int, int]] = []     # (time, received, processed)

    def on_diag(arr: DiagnosticArray) -> None:
        for st in arr.status:
            if st.name.startswith('mapper:'):
                kv = {v.key: v.value for v in st.values}
                reports.append((time.monotonic(), int(kv.get('received', 0)),
                                int(kv['processed'])))

    try:
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag,
                                 conv.diagnostics_qos())
        pub = node.create_publisher(
            Float32MultiArray, 'place_fingerprint',
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.count,
                       reliability=ReliabilityPolicy.RELIABLE))
        end = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        if pub.get_subscription_count() == 0:
            print('bench_burst_intake: the mapper did not subscribe in 30 s', file=sys.stderr)
            return 1
        rng = np.random.default_rng(0)
        values = rng.choice([1.17, 1.36, 2.16, 1.34, 1.50], size=args.count) \
            + rng.normal(0, 0.01, args.count)
        msgs = [conv.fingerprint_to_msg('sonar_radius', [v]) for v in values]
        t0 = time.monotonic()
        for m in msgs:
            pub.publish(m)
        publish_s = time.monotonic() - t0
        end = t0 + args.watch
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
    finally:
        shutdown(node, ex)
        mapper.terminate()
        mapper.wait(15)
        for h in hogs:
            h.kill()
            h.wait()

    after = [r for r in reports if r[0] > t0]
    print(f'burst of {args.count} sonar fingerprints (n=1, 1 particle), '
          f'{args.busy} busy process(es) alongside; published in {publish_s:.2f} s')
    full = next((r for r in after if r[1] >= args.count), None)
    if full is None:
        last = after[-1] if after else (t0, 0, 0)
        print(f'  not all received in {args.watch:.0f} s: received {last[1]}, '
              f'processed {last[2]}')
    else:
        print(f'  all received after {full[0] - t0:.2f} s, processed by then {full[2]}')
    if len(after) > 1:
        gaps = np.diff([r[0] for r in after])
        print(f'  /diagnostics reports: {len(after)}, largest gap {gaps.max():.2f} s '
              f'(period 0.2 s)')
    if after:
        print(f'  processed after {args.watch:.0f} s: {after[-1][2]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
