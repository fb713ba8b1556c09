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

With ``--during-reinduce K`` it first sends K fingerprints as a burst (not measured),
calls ``~/reinduce`` and measures the next ``--count`` fingerprints while the
re-induction runs (in the mapper's re-induction process, on the same 2 cores): only the
external latency of those sent before the service answered is reported.

The mapper runs with the shipped defaults, so its re-induction every ``reinduce_every``
(50) fingerprints runs in its process on the same cores meanwhile; ``-p
reinduce_every:=0`` measures without it.

Usage: ``.venv/bin/python bench/bench_mapper_latency.py [--count 200] [--kind sonar]
[--during-reinduce 1500] [-p NAME:=VALUE ...]``
Target: internal median <= 5 ms.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time

import numpy as np

from _bench_client import client_node, isolate_domain, shutdown


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--count', type=int, default=200)
    ap.add_argument('--kind', default='sonar_radius',
                    choices=('sonar_radius', 'rgb_hist_5x5x5', 'sonar_radius+rgb_hist_5x5x5'))
    ap.add_argument('--gap', type=float, default=0.05, help='s between fingerprints')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--during-reinduce', type=int, default=0, metavar='K',
                    help='measure during a ~/reinduce of K fingerprints sent first')
    ap.add_argument('-p', dest='mapper_params', action='append', default=[],
                    metavar='NAME:=VALUE', help='a mapper parameter (repeatable)')
    args = ap.parse_args()
    isolate_domain()

    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float32MultiArray, String

    from topomap_ros.core import wean_hall
    from topomap_ros.core.environments import random_traversal
    from topomap_ros.demo import config_dir, console_script
    from topomap_ros.nodes import conversions as conv

    from std_srvs.srv import Trigger

    pre = args.during_reinduce
    walk = random_traversal(wean_hall.wean_graph(), pre + args.count, seed=args.seed)
    X = wean_hall.sample_fingerprints(walk, args.kind, seed=args.seed)
    proc = subprocess.Popen([console_script('mapper'), '--ros-args', '--params-file',
                             str(config_dir() / 'mapper.yaml'), '-p',
                             'diagnostics_period:=0.2', '-p',
                             # only the re-induction asked for (no automatic one)
                             f'reinduce_idle:={0.0 if pre else 2.0}',
                             *(['-p', 'reinduce_every:=0'] if pre else []),
                             *[a for q in args.mapper_params for a in ('-p', q)]],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node, ex = client_node('latency_bench')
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
        pending = None
        if pre:
            for x in X[:pre]:
                pub.publish(conv.fingerprint_to_msg(args.kind, x))
            if not spin_until(lambda: diag.get('processed') == str(pre), 120):
                print('the burst was not mapped in time', file=sys.stderr)
                return 1
            cli = node.create_client(Trigger, '/mapper/reinduce')
            spin_until(cli.service_is_ready, 10)
            pending = cli.call_async(Trigger.Request())
            spin_until(lambda: False, 0.2)
        sent: dict[int, float] = {}
        answered_at = math.inf
        for i, x in enumerate(X[pre:], start=pre + 1):
            msg = conv.fingerprint_to_msg(args.kind, x)
            sent[i] = time.perf_counter()
            pub.publish(msg)
            spin_until(lambda: i in arrivals, 5.0)
            spin_until(lambda: False, args.gap)
            if pending is not None and pending.done() and answered_at == math.inf:
                answered_at = time.perf_counter()
        spin_until(lambda: diag.get('processed') == str(pre + args.count), 5.0)
        if pending is not None:
            if not spin_until(pending.done, 600):
                print('~/reinduce did not answer', file=sys.stderr)
                return 1
            during = {i: t for i, t in sent.items() if t < answered_at}
            ext = np.array([(arrivals[i] - t) * 1e3 for i, t in during.items()
                            if i in arrivals])
            print(f'during ~/reinduce of {pre} {args.kind} fingerprints '
                  f'({pending.result().message}):')
            if len(ext):
                print(f'  external latency of the {len(ext)} fingerprints sent before it '
                      f'answered: median {np.median(ext):.2f} ms, p95 '
                      f'{np.percentile(ext, 95):.2f} ms, max {ext.max():.2f} ms')
            else:
                print('  it answered before the first measured fingerprint')
            return 0
        ext = np.array([(arrivals[i] - sent[i]) * 1e3 for i in sent if i in arrivals])
        print(f'mapper latency over {args.count} {args.kind} fingerprints '
              f'(n=5, 10 particles, {args.gap * 1e3:.0f} ms apart'
              f'{"".join(", " + q for q in args.mapper_params)})')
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
        shutdown(node, ex)
        proc.terminate()
        proc.wait(timeout=15)


if __name__ == '__main__':
    sys.exit(main())
