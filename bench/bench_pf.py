"""Benchmark of the particle filter (topomap_ros.core.particle_filter).

Run: ``.venv/bin/python bench/bench_pf.py [--traversals 200] [--jobs 2] [--skip-experiment]``

Prints

* the median / 90th-percentile time of one ``ParticleFilter.update`` (10 particles,
  n = 5, Wean Hall traversals of 100 places, so maps of about 11 places) for sonar and
  colour, replay and online mode: the default objective without and with the per-step
  Hausdorff report (``track_consistency``, what the ROS mapper uses), and with the
  Hausdorff term in the weights (``sigma_c``);
* the time of the final refinement (local search) per traversal;
* the wall time of the whole 200 x 100 sonar experiment (filter + refinement, and
  filter alone) on ``--jobs`` processes.

Targets (from the project brief): median update <= 2 ms; the 200 x 100 sonar experiment
<= 20 s on 2 cores. Asserts nothing.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: E402
from topomap_ros.core.particle_filter import ParticleFilter, induce_pf  # noqa: E402
from topomap_ros.experiments import _pf_common  # noqa: E402


def _updates(kind: str, mode: str, seeds: list[int], **kw) -> list[float]:
    space = FingerprintSpace(kind)
    times = []
    for s in seeds:
        _, X = _pf_common.traversal(kind, 100, s)
        pf = ParticleFilter(space, n=5, particles=10, seed=s,
                            gamma_env=X if mode == 'replay' else None, **kw)
        for x in X:
            t0 = time.perf_counter()
            pf.update(x)
            times.append(time.perf_counter() - t0)
    return times


def _refine_time(kind: str, seeds: list[int]) -> list[float]:
    space = FingerprintSpace(kind)
    out = []
    for s in seeds:
        _, X = _pf_common.traversal(kind, 100, s)
        pf = ParticleFilter(space, n=5, particles=10, seed=s, gamma_env=X,
                            track_consistency=False)
        for x in X:
            pf.update(x)
        t0 = time.perf_counter()
        pf.best(refine=True)
        out.append(time.perf_counter() - t0)
    return out


def _task(seed: int, refine: bool) -> float:
    _, X = _pf_common.traversal('sonar_radius', 100, seed)
    t0 = time.perf_counter()
    induce_pf(X, 5, seed=seed, space=FingerprintSpace('sonar_radius'), refine=refine)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--traversals', type=int, default=200)
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--seeds', type=int, default=5, help='traversals per update timing')
    ap.add_argument('--skip-experiment', action='store_true')
    args = ap.parse_args()
    seeds = list(range(args.seeds))
    print('update time per observation (10 particles, n = 5, 100-place traversals)')
    print(f"{'kind':16s} {'mode':7s} {'variant':28s} {'median ms':>10s} {'p90 ms':>8s}")
    for kind in ('sonar_radius', 'rgb_hist_5x5x5'):
        for mode in ('replay', 'online'):
            for name, kw in (('default', dict(track_consistency=False)),
                             ('default + Hausdorff report', dict(track_consistency=True)),
                             ('Hausdorff in weights (sc=0.2)', dict(sigma_c=0.2))):
                if name.startswith('Hausdorff in') and mode == 'online':
                    continue
                ts = _updates(kind, mode, seeds[:2] if 'weights' in name else seeds, **kw)
                print(f'{kind:16s} {mode:7s} {name:28s} {1e3 * statistics.median(ts):10.2f} '
                      f'{1e3 * float(np.percentile(ts, 90)):8.2f}')
    for kind in ('sonar_radius', 'rgb_hist_5x5x5'):
        rt = _refine_time(kind, seeds)
        print(f'refinement (local search) per traversal, {kind}: median '
              f'{statistics.median(rt):.2f} s, max {max(rt):.2f} s')
    if args.skip_experiment:
        return
    from topomap_ros.experiments._runner import run_parallel  # noqa: PLC0415
    tseeds = _pf_common.seeds(0, args.traversals)
    for refine in (False, True):
        t0 = time.perf_counter()
        run_parallel(_task, [(s, refine) for s in tseeds], n_jobs=args.jobs, progress=False)
        wall = time.perf_counter() - t0
        print(f'{args.traversals} x 100 sonar traversals, {args.jobs} jobs, '
              f"{'filter + refinement' if refine else 'filter only'}: {wall:.1f} s wall")


if __name__ == '__main__':
    main()
