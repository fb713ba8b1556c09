"""Mapper latency: fingerprint received -> map published (median and p95).

Starts the ``mapper`` console script (``config/mapper.yaml``: n = 5, 10 particles) as its
own process and publishes the fingerprints of one simulated Wean Hall traversal (sonar,
database samples), one at a time, ``--gap`` seconds apart (no backlog). Reports

* internal: from the subscription callback's entry to just after ``topological_map`` was
  published, measured in the node (``latency_ms_*`` on ``/diagnostics``), the filter
  update alone (``update_ms_median``), and the last consistency computation
  (``consistency_ms``; done after the map is published, off this path);
* external: from ``publish()`` in this process to the map (with this fingerprint in its
  assignment) arriving here — adds DDS transport both ways and JSON parsing.

Usage: ``.venv/bin/python bench/bench_mapper_latency.py [--count 200] [--kind sonar]``
Target: internal median <= 5 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--count', type=int, default=200)
    ap.add_argument('--kind', default='sonar_radius',
                    choices=('sonar_radius', 'rgb_hist_5x5x5', 'sonar_radius+rgb_hist_5x5x5'))
    ap.add_argument('--gap', type=float, default=0.05, help='s between fingerprints')
    ap.add_argument('--seed', type=int, default=1)
    args = ap.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float32MultiArray, String

    from topomap_ros.core import wean_hall
    from topomap_ros.core.environments import random_traversal
    from topomap_ros.demo import config_dir, console_script
    from topomap_ros.nodes import conversions as conv

    walk = random_traversal(wean_hall.wean_graph(), args.count, seed=args.seed)
    X = wean_hall.sample_fingerprints(walk, args.kind, seed=args.seed)
    proc = subprocess.Popen([console_script('mapper'), '--ros-args', '--params-file',
                             str(config_dir() / 'mapper.yaml'), '-p',
                             'diagnostics_period:=0.2'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('latency_bench', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    arrivals: dict[int, float] = {}
    diag: dict[str, str] = {}

    def on_map(msg: String) -> None:
        t = time.perf_counter()
        data = json.loads(msg.data)
        arrivals.setdefault(len(data['assignment']), t)

    def on_diag(arr: DiagnosticArray) -> None:
        for st in arr.status:
            if st.name.startswith('mapper:'):
                diag.clear()
                diag.update({kv.key: kv.value for kv in st.values})

    def spin_until(cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not cond():
            ex.spin_once(timeout_sec=0.001)
        return cond()

    try:
        node.create_subscription(String, 'topological_map', on_map, conv.map_qos())
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag,
                                 conv.diagnostics_qos())
        pub = node.create_publisher(Float32MultiArray, 'place_fingerprint',
                                    conv.fingerprint_qos())
        if not spin_until(lambda: pub.get_subscription_count() > 0, 30):
            print('mapper did not come up', file=sys.stderr)
            return 1
        spin_until(lambda: False, 1.0)
        sent: dict[int, float] = {}
        for i, x in enumerate(X, start=1):
            msg = conv.fingerprint_to_msg(args.kind, x)
            sent[i] = time.perf_counter()
            pub.publish(msg)
            spin_until(lambda: i in arrivals, 5.0)
            spin_until(lambda: False, args.gap)
        spin_until(lambda: diag.get('processed') == str(args.count), 5.0)
        ext = np.array([(arrivals[i] - sent[i]) * 1e3 for i in sent if i in arrivals])
        print(f'mapper latency over {args.count} {args.kind} fingerprints '
              f'(n=5, 10 particles, {args.gap * 1e3:.0f} ms apart)')
        print(f'  internal (callback entry -> map published, last 1000): median '
              f'{diag.get("latency_ms_median")} ms, p95 {diag.get("latency_ms_p95")} ms')
        print(f'  filter update alone: median {diag.get("update_ms_median")} ms')
        print(f'  consistency (after publishing, not in the latency): last '
              f'{diag.get("consistency_ms")} ms, map {diag.get("consistency_update")} of '
              f'{diag.get("maps_published")}')
        print(f'  external (publish -> map received here): median {np.median(ext):.2f} ms, '
              f'p95 {np.percentile(ext, 95):.2f} ms, max {ext.max():.2f} ms '
              f'({len(ext)}/{args.count} maps matched)')
        return 0
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        proc.terminate()
        proc.wait(timeout=15)


if __name__ == '__main__':
    sys.exit(main())
