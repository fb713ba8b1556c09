"""Benchmark of n-gram enumeration and counting (prints numbers, asserts nothing).

Run: ``.venv/bin/python bench/bench_grams.py``

* ``grams_of_graph`` / ``gram_array`` on the full 10x10 grid at n = 7 with unique
  labels (every walk is a distinct gram);
* ``count_grams`` for n = 3 .. 11 on the full 10x10 grid for label ratios 1.0,
  0.75 and 0.5 (the quantity of the paper's Fig. 5).
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core.environments import grid_environment  # noqa: E402
from topomap_ros.core.grams import count_grams, gram_array, grams_of_graph  # noqa: E402


def timed(func, *args, repeat=5):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = func(*args)
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times), min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=5)
    args = ap.parse_args(argv)
    G = grid_environment(100, 'full', 1.0, seed=0)
    (rows, _), med, best = timed(gram_array, G, 7, repeat=args.repeat)
    print(f'gram_array     10x10 full grid, unique labels, n=7: {len(rows)} grams, '
          f'median {med * 1e3:.1f} ms (best {best * 1e3:.1f} ms)')
    grams, med, best = timed(grams_of_graph, G, 7, repeat=args.repeat)
    print(f'grams_of_graph 10x10 full grid, unique labels, n=7: {len(grams)} grams, '
          f'median {med * 1e3:.1f} ms (best {best * 1e3:.1f} ms)')
    for ratio in (1.0, 0.75, 0.5):
        G = grid_environment(100, 'full', ratio, seed=0)
        for n in (3, 5, 7, 9, 11):
            c, med, _ = timed(count_grams, G, n, repeat=args.repeat)
            print(f'count_grams    10x10 full grid, label ratio {ratio:4.2f}, n={n:2d}: '
                  f'{c:>12d} grams, median {med * 1e3:7.2f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
