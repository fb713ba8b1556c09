"""Online filter update time while a re-induction runs: alone, in a thread, in a process.

The mapper re-induces (``~/reinduce``, or when idle) while the online filter keeps
mapping. This measures the filter update alone (no DDS), as the mapper's worker runs
it, with a replay of ``--history`` fused fingerprints running next to it in a thread
of the same interpreter and in a spawned process (what the mapper does).

Usage: ``.venv/bin/python bench/bench_reinduce_isolation.py [--history 1500]``
"""

from __future__ import annotations

import argparse
import multiprocessing
import threading
import time
from collections.abc import Callable

import numpy as np

from topomap_ros.core import wean_hall
from topomap_ros.core.environments import random_traversal
from topomap_ros.core.fingerprints import FingerprintSpace
from topomap_ros.core.particle_filter import ParticleFilter, induce_pf

KIND = 'sonar_radius+rgb_hist_5x5x5'


def updates(X: np.ndarray, space: FingerprintSpace, running: Callable[[], bool]) -> np.ndarray:
    """Update times [ms] of an online filter over ``X`` while ``running()`` holds."""
    pf = ParticleFilter(space, n=5, particles=10, seed=0, track_consistency=False)
    out = []
    for x in X:
        if not running():
            break
        t = time.perf_counter()
        pf.update(x)
        out.append((time.perf_counter() - t) * 1e3)
        time.sleep(0.002)                 # fingerprints arrive, not a burst
    return np.array(out[20:])


def report(label: str, ms: np.ndarray) -> None:
    print(f'{label:<28} {len(ms):>4} updates: median {np.median(ms):.2f} ms, '
          f'p95 {np.percentile(ms, 95):.2f} ms')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--history', type=int, default=1500)
    args = ap.parse_args()
    space = FingerprintSpace(KIND)
    walk = random_traversal(wean_hall.wean_graph(), args.history, seed=3)
    X = wean_hall.sample_fingerprints(walk, KIND, seed=3)
    online = X[:600]
    report('alone', updates(online, space, lambda: True))
    th = threading.Thread(target=induce_pf, args=(X, 5), kwargs=dict(space=space, seed=0))
    th.start()
    report('re-induction in a thread', updates(online, space, th.is_alive))
    th.join()
    with multiprocessing.get_context('spawn').Pool(1) as pool:
        pool.apply(int, (1,))                # started and imported before timing
        job = pool.apply_async(induce_pf, (X, 5), dict(space=space, seed=0))
        report('re-induction in a process', updates(online, space, lambda: not job.ready()))
        job.get()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
