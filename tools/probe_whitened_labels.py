#!/usr/bin/env python3
"""Probe: a label metric estimated from the map's own assignment (hard EM), no labels.

After the particle filter (and its refinement) gives a map, the pooled within-vertex
covariance of the history's label features (the Hellinger embedding the label term
uses) under its assignment is shrunk towards a scaled identity (``--shrink oas`` or
``lw``, Ledoit-Wolf; about 100 observations in 125-126 dimensions make it singular),
the features are whitened with it and rescaled so that the within-vertex sum of squares
of that assignment is what it was in the filter's units (``--unit match``) or one
per observation and degree of freedom (``--unit one``: ``T - K`` in all). Then the
refinement (local search without and with the unseen-gram term, then the look-ahead
search, as :meth:`ParticleFilter._refined` does) runs again on the whitened features,
started from that assignment (``--mode refine``), or the whole filter and refinement
run on them with that assignment as an extra start (``--mode filter``). This repeats
``--iters`` times, each time with the metric of the last assignment.

The metric is fixed within a refinement, so maps are compared there without the
log-determinant of the covariance; across iterations nothing is compared (the last
iteration's map is the result), so no log-determinant is needed either.

``--oracle`` estimates the metric once from the true assignment instead (a bound on
what the idea could give, not a method).

It prints per iteration the isomorphic count, the failure kinds
(``tools/probe_failure_kinds.py``) and in how many wrong maps the truth scores at least
as high as the found map under that iteration's whitened objective.

Measured on the tuning traversals (seed 1; its defaults are what ``induce_pf(...,
whiten_labels=R)`` does, and give the same counts): colour 28/100 -> 41 (round 1) -> 40
(round 2), fused 55/100 -> 59 -> 59. Colour failures merge / split / few steps /
other: 34 / 30 / 2 / 6 -> 28 / 23 / 6 / 2; fused 14 / 21 / 7 / 3 -> 14 / 18 / 8 / 1.
On 40 colour traversals (10 with the isotropic metric): 17 with OAS or Ledoit-Wolf,
17 / 17 / 17 / 16 / 10 with the intensity fixed at 0.01 / 0.2 / 0.5 / 0.8 / 1 (1 is
the isotropic metric: the gain is the metric's, not the second search's), 15 with
``--unit one``; ``--mode filter`` 44/100 colour; ``--oracle`` 27/40 colour and 29/40
fused (22 with the map's own metric), no merges left. results/README.md discusses it.

Usage: ``.venv/bin/python tools/probe_whitened_labels.py [--kind rgb_hist_5x5x5]
[--traversals 100] [--seed 1] [--mode refine|filter] [--shrink oas|lw|RHO] [--unit
match|one] [--iters 3] [--oracle]``
"""

from __future__ import annotations

import argparse
import collections
import math
import sys
from typing import Any

import numpy as np
from joblib import Parallel, delayed

import _probe  # first: puts the package on sys.path
from probe_failure_kinds import classify
from topomap_ros.core import wean_hall
from topomap_ros.core.fingerprints import FingerprintSpace
from topomap_ros.core.isomorphism import structure_isomorphic
from topomap_ros.core.particle_filter import (
    ParticleFilter, VectorSpace, _GramTerm, _Partition, default_params, induce_pf,
    label_features, map_score)
from topomap_ros.core.particle_filter.refine import GRAM_N, GRAM_SCALE
from topomap_ros.experiments import _pf_common as C


def shrunk_covariance(R: np.ndarray, dof: int, how: str | float) -> np.ndarray:
    """Pooled covariance of residual rows R (``dof`` degrees of freedom), shrunk
    towards ``mu I`` by OAS (Chen et al. 2010) or Ledoit-Wolf (2004)."""
    n, p = R.shape
    S = R.T @ R / dof
    mu = float(np.trace(S)) / p
    if not isinstance(how, str):
        rho = float(how)
    elif how == 'oas':
        alpha = float((S ** 2).mean())
        num = alpha + mu ** 2
        den = (dof + 1.0) * (alpha - mu ** 2 / p)
        rho = 1.0 if den <= 0 else min(num / den, 1.0)
    else:   # Ledoit-Wolf, as sklearn's ledoit_wolf_shrinkage with n = dof
        X2 = R ** 2
        beta_ = float((X2.T @ X2).sum())
        delta_ = float(((R.T @ R) ** 2).sum()) / dof ** 2
        beta = (beta_ / dof - delta_) / (p * dof)
        delta = (delta_ - 2 * mu * float(X2.sum()) / dof + p * mu ** 2) / p
        rho = 0.0 if beta == 0 else min(beta, delta) / delta
    return (1 - rho) * S + rho * mu * np.eye(p)


def whiten(xs: np.ndarray, a: np.ndarray, how: str, unit: str) -> tuple[np.ndarray, float]:
    """Features whitened by the shrunk within-vertex covariance of assignment a."""
    _, a = np.unique(a, return_inverse=True)
    K = int(a.max()) + 1
    cnt = np.bincount(a, minlength=K).astype(float)
    means = np.zeros((K, xs.shape[1]))
    np.add.at(means, a, xs)
    means /= cnt[:, None]
    R = xs - means[a]
    dof = len(a) - K
    Sig = shrunk_covariance(R, dof, how)
    ev, U = np.linalg.eigh(Sig)
    W = U / np.sqrt(np.maximum(ev, ev.max() * 1e-12))
    Z, Rz = xs @ W, R @ W
    target = float((R ** 2).sum()) if unit == 'match' else float(dof)
    c = math.sqrt(target / float((Rz ** 2).sum()))
    return Z * c, c


def refine_from(Z: np.ndarray, a: list[int], p: dict[str, Any]) -> list[int]:
    """The refinement's gram-term stages on features Z from one start."""
    inv_var, log_psi, ww = 1.0 / p['sigma_l'] ** 2, math.log(p['psi']), p['walk_weight']
    start = np.unique(a, return_inverse=True)[1]
    part = _Partition(Z, start, inv_var, log_psi, ww)
    part.local_search()
    plain = part.compact_assignment()
    gram = _GramTerm(Z, GRAM_N, p['gram_weight'], GRAM_SCALE, inv_var)
    best, best_s = None, -np.inf
    for s in (start, np.asarray(plain)):
        part = _Partition(Z, np.unique(s, return_inverse=True)[1], inv_var, log_psi, ww,
                          0.0, gram)
        sc = part.local_search()
        if sc > best_s + 1e-9:
            best_s, best = sc, part.compact_assignment()
    part = _Partition(Z, np.asarray(best), inv_var, log_psi, ww, 0.0, gram)
    part.deep_search(part.local_search())
    return part.compact_assignment()


def filter_from(Z: np.ndarray, a: list[int], p: dict[str, Any], seed: int) -> list[int]:
    """The whole filter and refinement on Z, with ``a`` as an extra start."""
    pf = ParticleFilter(VectorSpace(Z.shape[1]), n=5, particles=10, seed=seed,
                        gamma_env=Z, track_consistency=False, **p)
    for z in Z:
        pf.update(z)
    return list(pf._refined([list(np.unique(a, return_inverse=True)[1])]).assignment)


def one(kind: str, seed: int, length: int, args: argparse.Namespace) -> list[tuple]:
    """(isomorphic, failure kind, truth >= found under the iteration's metric) per
    iteration (iteration 0: the filter as it is)."""
    walk, X = C.traversal(kind, length, seed)
    space = FingerprintSpace(kind)
    p = default_params(space)
    p = dict(psi=p['psi'], sigma_l=p['sigma_l'], walk_weight=p['walk_weight'],
             gram_weight=p['gram_weight'])
    truth = C.visited_subgraph(wean_hall.wean_graph(), walk)
    xs = label_features(space)(X)
    a = list(induce_pf(X, 5, particles=10, seed=seed, space=space).assignment)
    out = []

    def record(a: list[int], Z: np.ndarray) -> None:
        iso = structure_isomorphic(C.map_of_assignment(a), truth)
        kindname = 'ok' if iso else classify(walk, a)[0]
        vs = VectorSpace(Z.shape[1])
        t_s = map_score(walk, Z, 5, space=vs, **p)['log_score']
        f_s = map_score(a, Z, 5, space=vs, **p)['log_score']
        out.append((iso, kindname, t_s >= f_s - 1e-6, len(set(a))))

    record(a, xs)
    for _ in range(args.iters):
        Z, _c = whiten(xs, np.asarray(walk if args.oracle else a), args.shrink, args.unit)
        a = refine_from(Z, a, p) if args.mode == 'refine' else filter_from(Z, a, p, seed)
        record(a, Z)
        if args.oracle:
            break
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--kind', default='sonar_radius+rgb_hist_5x5x5')
    ap.add_argument('--traversals', type=int, default=100)
    ap.add_argument('--length', type=int, default=100)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--mode', choices=('refine', 'filter'), default='refine')
    ap.add_argument('--shrink', default='oas', help="'oas', 'lw' or a fixed intensity")
    ap.add_argument('--unit', choices=('match', 'one'), default='match')
    ap.add_argument('--iters', type=int, default=3)
    ap.add_argument('--oracle', action='store_true')
    args = ap.parse_args()
    if args.shrink not in ('oas', 'lw'):
        args.shrink = float(args.shrink)
    runs = Parallel(n_jobs=2)(delayed(one)(args.kind, s, args.length, args)
                              for s in C.seeds(args.seed, args.traversals))
    for it in range(max(len(r) for r in runs)):
        rows = [r[min(it, len(r) - 1)] for r in runs]
        kinds = collections.Counter(k for _, k, _, _ in rows)
        fails = [r for r in rows if not r[0]]
        ge = sum(t for _, _, t, _ in fails)
        print(f'iteration {it}: isomorphic {sum(r[0] for r in rows)}/{len(rows)}; '
              + ', '.join(f'{k} {kinds[k]}' for k in ('merge', 'split', 'few-steps', 'other'))
              + f'; truth scores >= found map in {ge}/{len(fails)} failures; '
              f'mean vertices {np.mean([r[3] for r in rows]):.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
