#!/usr/bin/env python3
"""Probe: how the label width sigma_l decides whether long sonar maps grow or merge.

The filter's label term is ``-SS_v / sigma_l^2`` (Eq. 10's ``exp(-(d / sigma_l)^2)``),
with sigma_l in units of the kind's typical within-place spread. At the default 1 that
is a Gaussian of half the recordings' variance, so splitting a place by value gains
label fit in proportion to its visits, and online sonar maps grow on long streams.
sigma_l = sqrt(2) is the Gaussian of the recordings' own spread.

For every sigma_l and traversal seed it runs the online filter (10 particles, n = 5,
the kind's other defaults) over one random Wean Hall stream and prints the map's
vertex count at checkpoints, the partition accuracy, the filter's and the truth's log
target (:func:`map_score` with the same sigma_l: truth higher means the search failed,
lower that the objective prefers the wrong map), and the refined map
(``best(refine=True)``: the final particles improved by the local search): vertices,
isomorphic to the visited part of the graph, accuracy.

Usage: ``.venv/bin/python tools/probe_long_streams.py --length 3000 --seeds 0 1 2
--sigmas 1 1.2 1.414 1.7``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from joblib import Parallel, delayed

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: E402
from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: E402
from topomap_ros.core.particle_filter import ParticleFilter, map_score  # noqa: E402
from topomap_ros.core.pf_oracle import partition_accuracy  # noqa: E402
from topomap_ros.experiments import _pf_common as C  # noqa: E402

CHECKPOINTS = (100, 300, 1000, 3000, 10000)


def run(kind: str, length: int, seed: int, sigma_l: float) -> str:
    """One stream through the online filter at ``sigma_l``: a printed row."""
    walk, X = C.traversal(kind, length, seed)
    space = FingerprintSpace(kind)
    pf = ParticleFilter(space, n=5, particles=10, seed=seed, track_consistency=False,
                        sigma_l=sigma_l)
    sizes = []
    for t, x in enumerate(X, start=1):
        pf.update(x)
        if t in CHECKPOINTS or t == length:
            sizes.append(pf.best().graph.number_of_nodes())
    online = pf.best()
    score = map_score(online.assignment, X, 5, space=space, sigma_l=sigma_l)['log_score']
    truth = map_score(walk, X, 5, space=space, sigma_l=sigma_l)['log_score']
    refined = pf.best(refine=True)
    iso = structure_isomorphic(refined.graph, C.visited_subgraph(wean_hall.wean_graph(), walk))
    return (f'{sigma_l:7.3f} {seed:4d}  {"/".join(map(str, sizes)):>16s} '
            f'{partition_accuracy(walk, online.assignment):6.3f} {score:9.0f} {truth:9.0f}   '
            f'{refined.graph.number_of_nodes():4d} {"yes" if iso else "no":>4s} '
            f'{partition_accuracy(walk, refined.assignment):6.3f}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--kind', default='sonar_radius')
    ap.add_argument('--length', type=int, default=3000)
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2])
    ap.add_argument('--sigmas', type=float, nargs='+', default=[1.0, 1.2, 2 ** 0.5, 1.7])
    ap.add_argument('--jobs', type=int, default=2)
    args = ap.parse_args()
    if args.length < 2:
        ap.error('--length must be at least 2')
    if min(args.sigmas) <= 0:
        ap.error('--sigmas must be positive')
    marks = [c for c in CHECKPOINTS if c < args.length] + [args.length]
    print(f'{args.kind}, {args.length} steps online, 10 particles, n = 5')
    print(f'{"sigma_l":>7s} {"seed":>4s}  {"K at " + "/".join(map(str, marks)):>16s} '
          f'{"acc":>6s} {"score":>9s} {"truth":>9s}   refined: K iso acc')
    rows = Parallel(n_jobs=args.jobs)(
        delayed(run)(args.kind, args.length, seed, s) for s in args.sigmas for seed in args.seeds)
    for row in rows:
        print(row)


if __name__ == '__main__':
    main()
