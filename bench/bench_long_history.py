"""Benchmark of the online particle filter on long fingerprint streams.

Run: ``.venv/bin/python bench/bench_long_history.py [--lengths 250 1000 2000] [--seed 0]``

The consistency distance (Eqs. 11-12) compares the map's walks with the history's
grams, so its cost grows with the history. For one Wean Hall stream per kind (10
particles, n = 5, online mode) it prints, at each history length L,

* the median time of one ``ParticleFilter.update`` over the 50 updates before L, with
  the per-step Hausdorff report (``track_consistency=True``, the library default) and
  without it;
* the time of one ``hausdorff_task`` call on the best particle of an untracked filter
  at L (what the ROS mapper computes off its update path), median of 5.

Asserts nothing.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: E402
from topomap_ros.core.particle_filter import ParticleFilter  # noqa: E402
from topomap_ros.experiments import _pf_common  # noqa: E402

WINDOW = 50


def _run(kind: str, lengths: list[int], seed: int, tracked: bool
         ) -> tuple[dict[int, float], dict[int, float]]:
    _, X = _pf_common.traversal(kind, max(lengths), seed)
    pf = ParticleFilter(FingerprintSpace(kind), n=5, particles=10, seed=seed,
                        track_consistency=tracked)
    times, update_ms, task_ms = [], {}, {}
    for t, x in enumerate(X, start=1):
        t0 = time.perf_counter()
        pf.update(x)
        times.append(time.perf_counter() - t0)
        if t in lengths:
            update_ms[t] = 1e3 * statistics.median(times[-WINDOW:])
            if not tracked:
                best = pf._best_particle()
                calls = []
                for _ in range(5):
                    t0 = time.perf_counter()
                    pf.hausdorff_task(best)()
                    calls.append(time.perf_counter() - t0)
                task_ms[t] = 1e3 * statistics.median(calls)
    return update_ms, task_ms


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--lengths', type=int, nargs='+', default=[250, 1000, 2000])
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()
    if min(args.lengths) < 1:
        ap.error('--lengths must be positive')
    lengths = sorted(set(args.lengths))
    print('online filter, 10 particles, n = 5: median update over the 50 updates before L')
    print(f"{'kind':16s} {'L':>6s} {'update, report ms':>18s} {'update, none ms':>16s} "
          f"{'hausdorff_task ms':>18s}")
    for kind in ('sonar_radius', 'rgb_hist_5x5x5'):
        tracked, _ = _run(kind, lengths, args.seed, True)
        plain, task = _run(kind, lengths, args.seed, False)
        for L in lengths:
            print(f'{kind:16s} {L:6d} {tracked[L]:18.2f} {plain[L]:16.2f} {task[L]:18.2f}')


if __name__ == '__main__':
    main()
