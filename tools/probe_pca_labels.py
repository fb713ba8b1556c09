#!/usr/bin/env python3
"""Probe: does projecting the labels on the history's main directions stop the splits?

Colour maps go wrong by splitting a place into groups of its recordings and by merging
look-alike places. If the recordings of one place differed mostly in directions in
which places do not, a projection of the label vectors (the Hellinger embedding the
label term uses) on the first k principal components of the *history* would drop
that within-place variation, and with it the label gain of such splits, while keeping
what tells places apart. The projection needs no place labels; only its unit, the
typical within-place spread in the projected space, is measured on the database, as
the unprojected one is (``LABEL_SCALES``).

For every k the filter (10 particles, n = 5, the kind's psi and gram weight) runs on
the projected, rescaled history; k = 0 is the filter on the fingerprints themselves.
Prints the isomorphic count per k. A history of T steps spans at most T - 1
directions, so k = T - 1 is the unprojected label space up to a rotation (a control).

Usage: ``.venv/bin/python tools/probe_pca_labels.py --kind rgb_hist_5x5x5
--traversals 40 --ks 0 5 10 20 99``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: E402
from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: E402
from topomap_ros.core.particle_filter import (  # noqa: E402
    VectorSpace, default_params, induce_pf, label_features)
from topomap_ros.experiments import _pf_common as C  # noqa: E402


def isomorphic_per_k(kind: str, seed: int, length: int, ks: list[int]) -> dict[int, bool]:
    """Whether the filter's map of traversal ``seed`` is right, for every k."""
    space = FingerprintSpace(kind)
    phi = label_features(space)
    db = [phi(v) for v in wean_hall.database(kind).values()]
    params = default_params(space)
    walk, X = C.traversal(kind, length, seed)
    truth = C.visited_subgraph(wean_hall.wean_graph(), walk)
    P = phi(X)
    centre = P.mean(axis=0)
    _, _, Vt = np.linalg.svd(P - centre, full_matrices=False)
    out = {}
    for k in ks:
        if k == 0:
            res = induce_pf(X, 5, seed=seed, space=space, whiten_labels=0)  # as measured
        else:
            V = Vt[:k].T
            spread = np.sqrt(np.concatenate(
                [((d @ V - (d @ V).mean(axis=0)) ** 2).sum(axis=1) for d in db]).mean())
            Z = (P - centre) @ V / spread
            res = induce_pf(Z, 5, seed=seed, space=VectorSpace(Z.shape[1], 1.0),
                            psi=params['psi'], gram_weight=params['gram_weight'], sigma_l=1.0)
        out[k] = bool(structure_isomorphic(res.graph, truth))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--kind', default='rgb_hist_5x5x5')
    ap.add_argument('--traversals', type=int, default=40)
    ap.add_argument('--length', type=int, default=100)
    ap.add_argument('--seed', type=int, default=1, help='1: the tuning traversals')
    ap.add_argument('--ks', type=int, nargs='+', default=[0, 5, 10, 20, 99])
    args = ap.parse_args()
    rows = Parallel(n_jobs=2)(delayed(isomorphic_per_k)(args.kind, s, args.length, args.ks)
                              for s in C.seeds(args.seed, args.traversals))
    for k in args.ks:
        print(f'{args.kind} k = {k}: isomorphic {sum(r[k] for r in rows)}/{len(rows)}')


if __name__ == '__main__':
    main()
