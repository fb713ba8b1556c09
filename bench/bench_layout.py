"""Benchmark of the stable display layout (prints numbers, asserts nothing).

Run: ``.venv/bin/python bench/bench_layout.py [--sizes 100 1000 2000] [--repeat 3]``

Maps are 2-D grids of about the given number of vertices (an indoor map's shape), ids in
row order. For each size it times :func:`incremental_layout`:

* ``scratch``: no previous positions (a seeded spring layout, networkx's cost);
* ``+1 new``: every vertex but the last already placed, the default 50 relaxation steps
  (what the mapper pays per map update for its markers);
* ``+10% new``: the last tenth of the vertices new, 50 steps;
* ``1 known``: only the first vertex placed, one relaxation step; ``1 known, 0 steps``
  the same without relaxation (the placement of N - 1 vertices one after another).
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import networkx as nx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core.layout import incremental_layout  # noqa: E402


def grid_map(n: int) -> nx.Graph:
    """The first ``n`` vertices, in row order, of a grid about twice as wide as high.

    Vertex ``v`` is ``(v // cols, v % cols)`` of the grid, in the node attribute ``rc``.
    """
    rows = max(1, round((n / 2) ** 0.5))
    cols = -(-n // rows)
    G = nx.grid_2d_graph(rows, cols)
    G = nx.Graph(G.subgraph(divmod(v, cols) for v in range(n)))
    return nx.convert_node_labels_to_integers(G, ordering='sorted', label_attribute='rc')


def timed(func, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[100, 1000, 2000])
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args(argv)
    for n in args.sizes:
        G = grid_map(n)
        N = G.number_of_nodes()
        grid = {v: (float(d['rc'][1]), float(d['rc'][0])) for v, d in G.nodes(data=True)}
        all_but_last = {v: p for v, p in grid.items() if v != N - 1}
        first_90 = {v: p for v, p in grid.items() if v < N - N // 10}
        cases = [
            ('scratch', lambda: incremental_layout(G, seed=0)),
            ('+1 new', lambda: incremental_layout(G, all_but_last, seed=0)),
            ('+10% new', lambda: incremental_layout(G, first_90, seed=0)),
            ('1 known', lambda: incremental_layout(G, {0: (0.0, 0.0)}, iterations=1, seed=0)),
            ('1 known, 0 steps',
             lambda: incremental_layout(G, {0: (0.0, 0.0)}, iterations=0, seed=0)),
        ]
        for name, func in cases:
            med = timed(func, 1 if name == 'scratch' and N > 1000 else args.repeat)
            print(f'incremental_layout {N:5d}-vertex grid map, {name:16s}: '
                  f'median {med * 1e3:9.1f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
