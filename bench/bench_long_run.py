"""Benchmark of the ``mapper`` node on long fingerprint streams (a robot that runs for hours).

Run: ``.venv/bin/python bench/bench_long_run.py [--lengths 1000 2000 5000 10000]
[--kinds sonar_radius ...] [--seed 0] [--profile]``

One Mapper node (n = 5, 10 particles, ``reinduce_idle`` and ``reinduce_every`` 0) in a
private rclpy context of its own gets one Wean Hall random walk's fingerprints
(``sample_fingerprints``) through its subscription callback, each a lone one (the previous arrived
``INTAKE_WINDOW`` s before or more), as a robot at one place visit every 1-5 s sends
them: the callback maps it and publishes the map. The idle consistency thread is left
out of the stream (at 1 visit per second it runs between fingerprints; here it would
compete with them) and timed at each length L instead. At each L it prints

* fingerprint -> map publication time (the callback: check, filter update, map JSON
  published), median and p95 over the WINDOW fingerprints before L, and the filter
  update alone (the node's ``update_ms``);
* process RSS growth since the node started (VmRSS, MB);
* the off-path consistency of the current map (ms, as ``~/save_map`` computes it);
* the published map JSON's size (kB) and the markers' build time (ms) and size (kB);
* the number of vertices.

With ``--profile`` the WINDOW fingerprints before the longest L are run under cProfile
and its top functions (own time) printed. Asserts nothing.
"""

import argparse
import cProfile
import json
import math
import pstats
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from topomap_ros.experiments import _pf_common  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402
from topomap_ros.nodes import mapper as mapper_mod  # noqa: E402

WINDOW = 200


class _StreamMapper(mapper_mod.Mapper):
    """The mapper without the idle consistency thread (timed separately at each L)."""

    def _catch_up_consistency(self) -> None:
        self._cons_next = math.inf      # as while one runs: the idle worker waits


def _rss_mb() -> float:
    for line in Path('/proc/self/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024
    return float('nan')


def _run(kind: str, lengths: list[int], seed: int, profile: bool) -> None:
    _, X = _pf_common.traversal(kind, max(lengths), seed)
    msgs = [conv.fingerprint_to_msg(kind, x) for x in X]
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = _StreamMapper(context=ctx, parameter_overrides=[
            Parameter('kind', value=kind), Parameter('seed', value=seed),
            # the online filter's costs: no automatic re-induction replaces its map
            Parameter('reinduce_idle', value=0.0), Parameter('reinduce_every', value=0)])
        try:
            _stream(node, kind, msgs, lengths, profile)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def _stream(node, kind, msgs, lengths, profile) -> None:
    rss0 = _rss_mb()
    times: list[float] = []
    filt: list[float] = []
    queued = 0
    last = 0.0
    longest = max(lengths)
    prof = cProfile.Profile() if profile else None
    for t, msg in enumerate(msgs, start=1):
        wait = mapper_mod.INTAKE_WINDOW - (time.perf_counter() - last)
        if wait > 0:
            time.sleep(wait)                       # a lone fingerprint, not a burst
        if prof is not None and t == longest - WINDOW + 1:
            prof.enable()
        node._on_fingerprint(msg)
        last = time.perf_counter()
        if prof is not None and t == longest:
            prof.disable()
        if node._queue:                            # went to the worker: wait for it
            queued += 1
            while node._queue or node._processed < t or \
                    not node._busy.acquire(blocking=False):
                time.sleep(0.0005)
            node._busy.release()
        times.append(node.latencies_ms()[-1] / 1e3)   # received -> map published
        filt.append(node._last_update_ms)
        if t in lengths:
            _report(node, kind, t, times[-WINDOW:], filt[-WINDOW:], _rss_mb() - rss0)
    if queued:
        print(f'  ({queued} fingerprint(s) went through the worker queue)')
    if prof is not None:
        print(f'  cProfile, {kind}, fingerprints {longest - WINDOW + 1}..{longest}:')
        pstats.Stats(prof).sort_stats('tottime').print_stats(14)


def _report(node, kind, t, window, filt, rss) -> None:
    t0 = time.perf_counter()
    with node._lock:
        node._compute_consistency()
        cons_ms = (time.perf_counter() - t0) * 1e3
        data = node._published
        js_kb = len(json.dumps(data, allow_nan=False)) / 1e3
        k = node._result.graph.number_of_nodes()
    t0 = time.perf_counter()
    sent = []
    pub = node._marker_pub.publish
    node._marker_pub.publish = lambda m: (sent.append(m), pub(m))
    node._publish_markers()
    node._marker_pub.publish = pub
    mk_ms = (time.perf_counter() - t0) * 1e3
    mk_kb = len(serialize_message(sent[0])) / 1e3 if sent else float('nan')
    ms = 1e3 * np.asarray(window)
    print(f'{kind:28s} {t:6d} {np.median(ms):8.2f} {np.percentile(ms, 95):8.2f} '
          f'{statistics.median(filt):8.2f} {rss:8.1f} {cons_ms:9.1f} {js_kb:8.1f} '
          f'{mk_ms:7.1f} {mk_kb:7.1f} {k:4d}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--lengths', type=int, nargs='+', default=[1000, 2000, 5000, 10000])
    ap.add_argument('--kinds', nargs='+',
                    default=['sonar_radius', 'sonar_radius+rgb_hist_5x5x5'])
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--profile', action='store_true')
    args = ap.parse_args()
    if min(args.lengths) < 1:
        ap.error('--lengths must be positive')
    lengths = sorted(set(args.lengths))
    print(f'mapper node, lone fingerprints, n = 5, 10 particles; times over the {WINDOW} '
          f'fingerprints before L')
    print(f"{'kind':28s} {'L':>6s} {'fp->map':>8s} {'p95':>8s} {'update':>8s} "
          f"{'RSS+ MB':>8s} {'cons ms':>9s} {'JSON kB':>8s} {'mk ms':>7s} {'mk kB':>7s} "
          f"{'k':>4s}")
    print(f"{'':28s} {'':6s} {'ms':>8s} {'ms':>8s} {'ms':>8s}")
    for kind in args.kinds:
        _run(kind, lengths, args.seed, args.profile)


if __name__ == '__main__':
    main()
