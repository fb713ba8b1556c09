"""Benchmark of one SLS trial (Algorithm 1) on the full 10x10 grid at n = 5.

Run: ``.venv/bin/python bench/bench_sls.py [--seeds 20] [--n 5] [--density full]``

For each label ratio (1.0, 0.75, 0.5) and seed, a random environment is built,
its gram set is indexed once (``prepare_grams``, reported separately: restarts
share it) and one trial is timed.  Prints median / quartiles of the trial time,
the indexing time, the gram count, and how many trials gave a map isomorphic
to the environment or with its number of vertices.  Asserts nothing.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core.consistency import is_consistent  # noqa: E402
from topomap_ros.core.environments import grid_environment  # noqa: E402
from topomap_ros.core.grams import grams_of_graph  # noqa: E402
from topomap_ros.core.isomorphism import is_label_isomorphic  # noqa: E402
from topomap_ros.core.sls import prepare_grams, sls_trial  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--n', type=int, default=5)
    ap.add_argument('--vertices', type=int, default=100)
    ap.add_argument('--density', default='full', choices=['full', 'half', 'minimal'])
    ap.add_argument('--ratios', type=float, nargs='+', default=[1.0, 0.75, 0.5])
    args = ap.parse_args(argv)
    print(f'one SLS trial, {args.vertices} vertices, {args.density} grid, n={args.n}, '
          f'{args.seeds} seeds')
    for ratio in args.ratios:
        trial, prep, sizes, cpu = [], [], [], []
        iso = same_size = 0
        ngrams = []
        for seed in range(args.seeds):
            env = grid_environment(args.vertices, args.density, ratio, seed=seed)
            gamma = grams_of_graph(env, args.n)
            ngrams.append(len(gamma))
            t0 = time.perf_counter()
            index = prepare_grams(gamma, args.n)
            t1 = time.perf_counter()
            c1 = time.process_time()
            G = sls_trial(index, args.n, seed=seed)
            t2 = time.perf_counter()
            cpu.append(time.process_time() - c1)
            prep.append(t1 - t0)
            trial.append(t2 - t1)
            assert G is not None and is_consistent(G, gamma, args.n)
            sizes.append(G.number_of_nodes())
            same_size += G.number_of_nodes() == env.number_of_nodes()
            iso += is_label_isomorphic(G, env)
        q = statistics.quantiles(trial, n=4) if len(trial) > 1 else [trial[0]] * 3
        print(f'label ratio {ratio:4.2f}: trial median {statistics.median(trial) * 1e3:6.1f} ms '
              f'(quartiles {q[0] * 1e3:.1f} / {q[2] * 1e3:.1f} ms, max {max(trial) * 1e3:.1f}; '
              f'CPU median {statistics.median(cpu) * 1e3:.1f} ms), '
              f'prepare_grams median {statistics.median(prep) * 1e3:5.1f} ms, '
              f'median {int(statistics.median(ngrams))} grams; '
              f'isomorphic {iso}/{len(trial)}, |V| = |V_env| {same_size}/{len(trial)}, '
              f'sizes {min(sizes)}..{max(sizes)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
