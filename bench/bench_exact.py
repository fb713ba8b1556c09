"""Benchmark of the exact (SAT) smallest-map solver on random grid environments.

Run: ``.venv/bin/python bench/bench_exact.py [--vertices 25 36] [--n 5] [--seeds 10]
[--densities full half minimal] [--ratios 0.5 0.75 1.0] [--time-limit 60] [--edges]``

For every (vertices, density, label ratio) and seed, a grid environment is
built (``grid_environment``), ``Γ = Grams(G_env, n)`` computed, and
``solve_exact(Γ, n)`` timed (minimality proof plus uniqueness check).  Prints
median / mean / max seconds, and the identifiability "ceiling": how many
environments are the unique smallest consistent map (``ident``), how many have
a smaller consistent map (``smaller``), and how many have another,
non-isomorphic map of the same size (``tied``).  With ``--edges`` the edge
tie-break (``minimize_edges=True``) is timed too and its ceiling printed
(``ident_e``).  Asserts nothing.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core.environments import grid_environment  # noqa: E402
from topomap_ros.core.exact import solve_exact  # noqa: E402
from topomap_ros.core.grams import grams_of_graph  # noqa: E402
from topomap_ros.core.isomorphism import is_label_isomorphic  # noqa: E402


def _ident(res, env) -> bool | None:
    if res.status != 'optimal' or res.unique is None:
        return None
    return res.size == env.number_of_nodes() and res.unique \
        and res.graph.number_of_edges() == env.number_of_edges() \
        and is_label_isomorphic(res.graph, env)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--vertices', type=int, nargs='+', default=[25, 36])
    ap.add_argument('--n', type=int, nargs='+', default=[5])
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--densities', nargs='+', default=['full', 'half', 'minimal'],
                    choices=['full', 'half', 'minimal'])
    ap.add_argument('--ratios', type=float, nargs='+', default=[0.5, 0.75, 1.0])
    ap.add_argument('--time-limit', type=float, default=60.0)
    ap.add_argument('--edges', action='store_true',
                    help='also run with minimize_edges=True')
    args = ap.parse_args(argv)
    print(f'solve_exact (proof + uniqueness), {args.seeds} seeds per row, '
          f'time limit {args.time_limit:g} s')
    head = (f'{"V":>4} {"n":>2} {"density":>8} {"ratio":>5} | {"median":>7} {"mean":>7} '
            f'{"max":>7} | {"|Γ|":>6} {"unknown":>7} {"smaller":>7} {"tied":>4} {"ident":>5}')
    if args.edges:
        head += f' | {"med_e":>6} {"max_e":>6} {"ident_e":>7}'
    print(head)
    for nv in args.vertices:
        for n in args.n:
            for density in args.densities:
                for ratio in args.ratios:
                    secs, secs_e, ngrams = [], [], []
                    unknown = smaller = tied = ident = ident_e = 0
                    for seed in range(args.seeds):
                        env = grid_environment(nv, density, ratio, seed=seed)
                        gamma = grams_of_graph(env, n)
                        ngrams.append(len(gamma))
                        t0 = time.perf_counter()
                        res = solve_exact(gamma, n, time_limit=args.time_limit)
                        secs.append(time.perf_counter() - t0)
                        if res.status != 'optimal' or res.unique is None:
                            unknown += 1
                        elif res.size < nv:
                            smaller += 1
                        elif not res.unique:
                            tied += 1
                        ident += bool(_ident(res, env))
                        if args.edges:
                            t0 = time.perf_counter()
                            res = solve_exact(gamma, n, time_limit=args.time_limit,
                                              minimize_edges=True)
                            secs_e.append(time.perf_counter() - t0)
                            ident_e += bool(_ident(res, env))
                    row = (f'{nv:4d} {n:2d} {density:>8} {ratio:5.2f} | '
                           f'{statistics.median(secs):7.2f} {statistics.mean(secs):7.2f} '
                           f'{max(secs):7.2f} | {statistics.mean(ngrams):6.0f} {unknown:7d} '
                           f'{smaller:7d} {tied:4d} {ident:5d}')
                    if args.edges:
                        row += (f' | {statistics.median(secs_e):6.2f} {max(secs_e):6.2f} '
                                f'{ident_e:7d}')
                    print(row, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
