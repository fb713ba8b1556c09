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

``--pool`` (see :func:`vertex_weights`) changes which vertices' scatter is pooled, to
keep merged look-alike places out of the metric without labels. On 40 tuning
traversals (colour / fused; ``all`` 17 / 22): dropping the high-scatter vertices
(``mad:2`` 2 / 5, ``top:0.15`` 0, ``loo:2`` 2, ``eig:0.8`` 11; ``--unit kept`` keeps the
kept vertices' unit instead: ``mad:2`` 2, ``mad:3`` 3, ``loo:3`` 1) breaks the maps:
their within-place directions then get only the shrinkage's variance; soft weights
(``huber:1`` 15, ``huber:2`` 16 / 22, ``equal`` 18 / 22, ``cap:2`` 18 / 22, ``cap:3`` 17)
change nothing. Two bounds: ``truth`` (the vertices that merge places left out) 18 /
21, ``truth-splits`` (the vertices of one true place pooled as one) 20 / 26; the
oracle's gain is as much the split places' pooled spread as the merges' absence.
``mnn`` (mutual nearest vertices by label mean pooled as one, without labels) 14 / 22:
it pools the look-alike pairs too (merges 10 -> 17). Of those only the pairs whose
neighbour sets in the map overlap (``nbr:J``, Jaccard, each other left out; ``nbrw:C``,
cosine of the step counts): ``nbr:0.25`` 17, ``nbr:0.3`` 17, ``nbr:0.4`` 17,
``nbr:0.5`` 18 / 24, ``nbr:0.6`` 18 / 23, ``nbrw:0.7`` 18 / 23, ``nbrw:0.8`` 17: the
overlap tells split halves from look-alikes (``nbr:0.6`` pools 5 of 26 split pairs and
none of 136 look-alike pairs) but pools few halves, and the gain stays within one or
two.
With ``mnn`` and ``nbr``/``nbrw`` the probe counts the mutual nearest pairs by the truth.

Usage: ``.venv/bin/python tools/probe_whitened_labels.py [--kind rgb_hist_5x5x5]
[--traversals 100] [--seed 1] [--mode refine|filter] [--shrink oas|lw|RHO] [--unit
match|one|kept] [--iters 3] [--oracle] [--pool all]``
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


def vertex_weights(R: np.ndarray, a: np.ndarray, cnt: np.ndarray, pool: str) -> np.ndarray:
    """Weight of every vertex's scatter in the pooled covariance (``--pool``).

    ``all``: one each. ``mad:K``: 0 for the vertices whose mean squared deviation per
    degree of freedom is above the median + K MAD over the vertices with two or more
    observations. ``top:Q``: 0 for the top fraction Q of them by that scatter.
    ``huber:C``: min(1, C * median / scatter), a soft version. ``eig:S``: 0 for the
    vertices of three or more observations whose largest eigenvalue carries more than
    the share S of their scatter (a merged pair spreads along one direction).
    ``equal``: each vertex's own covariance counts once (a merge has many visits).
    ``loo:K``: 0 for the vertices whose scatter under the covariance of the others is
    above K times the median. ``cap:N``: in every eigendirection of the pooled scatter
    each vertex's part is capped at the N-th largest vertex's (in :func:`whiten`).
    """
    K = len(cnt)
    w = np.ones(K)
    if pool == 'all':
        return w
    how, _, val = pool.partition(':')
    val = float(val or 0)
    ss = np.bincount(a, weights=(R ** 2).sum(axis=1), minlength=K)
    multi = cnt >= 2
    per = np.where(multi, ss / np.maximum(cnt - 1, 1), 0.0)
    med = float(np.median(per[multi]))
    if how == 'cap':
        pass   # whiten() caps per direction
    elif how == 'mad':
        mad = float(np.median(np.abs(per[multi] - med)))
        w[multi & (per > med + val * 1.4826 * mad)] = 0.0
    elif how == 'top':
        n_drop = int(math.floor(val * multi.sum()))
        if n_drop:
            idx = np.flatnonzero(multi)
            w[idx[np.argsort(-per[idx])[:n_drop]]] = 0.0
    elif how == 'huber':
        w[multi] = np.minimum(1.0, val * med / np.maximum(per[multi], 1e-300))
    elif how == 'eig':
        for v in np.flatnonzero(cnt >= 3):
            sv = np.linalg.svd(R[a == v], compute_uv=False) ** 2
            if sv[0] > val * sv.sum():
                w[v] = 0.0
    elif how == 'equal':   # every vertex's covariance counts once, whatever its size
        w[multi] = (cnt[multi] - 1).mean() / (cnt[multi] - 1)
    elif how == 'loo':
        # trimmed by the Mahalanobis scatter under the covariance of the other vertices
        score = np.zeros(K)
        for v in np.flatnonzero(multi):
            m = a == v
            S = shrunk_covariance(R[~m], int(len(a) - cnt[v] - (K - 1)), 'oas')
            score[v] = float(np.einsum('ij,ij->', R[m], np.linalg.solve(S, R[m].T).T))
            score[v] /= cnt[v] - 1
        w[multi & (score > val * float(np.median(score[multi])))] = 0.0
    else:
        raise ValueError(pool)
    return w


def whiten(xs: np.ndarray, a: np.ndarray, how: str, unit: str, pool: str = 'all',
           walk: list[int] | None = None,
           pairs_out: list | None = None) -> tuple[np.ndarray, float]:
    """Features whitened by the shrunk within-vertex covariance of assignment a.

    With ``mnn`` or ``nbr:J`` and ``walk``, every mutual nearest pair is appended to
    ``pairs_out`` as (``split`` if both halves are mostly one true place, ``alike`` if
    they are a look-alike group's, else ``other``; pooled; Jaccard of the neighbour
    sets)."""
    _, a = np.unique(a, return_inverse=True)
    if pool == 'truth-splits':   # a bound: the vertices of one true place pooled as one
        wk = np.asarray(walk)
        major = [np.bincount(wk[a == v]).argmax() for v in range(int(a.max()) + 1)]
        a = np.unique(np.asarray(major)[a], return_inverse=True)[1]
    if pool == 'mnn' or pool.startswith(('nbr:', 'nbrw:')):
        # mutual nearest vertices (by label mean) pooled as one; ``nbr:J`` only those
        # whose neighbour sets in the map (each other left out) have Jaccard >= J,
        # ``nbrw:C`` whose step counts to the other vertices have cosine >= C: the
        # halves of a split place border the same places, look-alikes do not
        k0 = int(a.max()) + 1
        mu = np.array([xs[a == v].mean(axis=0) for v in range(k0)])
        d = ((mu[:, None] - mu[None]) ** 2).sum(axis=2)
        np.fill_diagonal(d, np.inf)
        nn = d.argmin(axis=1)
        T = np.zeros((k0, k0))   # steps between vertices, both ways
        for s, t in zip(a[:-1], a[1:]):
            if s != t:
                T[s, t] += 1
                T[t, s] += 1
        how, _, val = pool.partition(':')
        jmin = float(val) if how in ('nbr', 'nbrw') else -1.0
        lab = np.arange(k0)
        for v in range(k0):
            u = int(nn[v])
            if nn[u] != v or u < v:
                continue
            tu, tv = T[u].copy(), T[v].copy()
            tu[[u, v]] = tv[[u, v]] = 0
            if how == 'nbrw':   # cosine of the step counts to the other vertices
                jac = float(tu @ tv) / max(float(np.linalg.norm(tu) * np.linalg.norm(tv)),
                                           1e-300)
            else:
                jac = float(np.sum((tu > 0) & (tv > 0))) / max(
                    float(np.sum((tu > 0) | (tv > 0))), 1.0)
            if jac >= jmin:
                lab[u] = v
            if pairs_out is not None and walk is not None:
                wk = np.asarray(walk)
                mv, mu_ = (int(np.bincount(wk[a == x]).argmax()) for x in (v, u))
                cls = ('split' if mv == mu_ else 'alike'
                       if (min(mv, mu_), max(mv, mu_)) in wean_hall.LOOKALIKE_GROUPS
                       else 'other')
                pairs_out.append((cls, jac >= jmin, jac))
        a = np.unique(lab[a], return_inverse=True)[1]
    K = int(a.max()) + 1
    cnt = np.bincount(a, minlength=K).astype(float)
    means = np.zeros((K, xs.shape[1]))
    np.add.at(means, a, xs)
    means /= cnt[:, None]
    R = xs - means[a]
    dof = len(a) - K
    if pool == 'truth':   # a bound: leave out the vertices that merge places
        w = np.ones(K)
        for v in range(K):
            _u, c = np.unique(np.asarray(walk)[a == v], return_counts=True)
            if (c >= max(2, 0.25 * cnt[v])).sum() > 1:
                w[v] = 0.0
    else:
        plain = pool in ('truth-splits', 'mnn') or pool.startswith(('nbr:', 'nbrw:'))
        w = vertex_weights(R, a, cnt, 'all' if plain else pool)
    # the pooled scatter of the kept (weighted) vertices; the rescaling below uses all
    Rw = R * np.sqrt(w[a])[:, None]
    dof_w = float((w * np.maximum(cnt - 1, 0)).sum())
    if pool.startswith('cap:'):
        # in every eigendirection of the pooled scatter, no vertex's share above the
        # N-th largest vertex's: a direction only one vertex spreads in counts less
        nth = int(pool.partition(':')[2])
        lam, U = np.linalg.eigh(R.T @ R)
        c = np.zeros((K, R.shape[1]))
        np.add.at(c, a, (R @ U) ** 2)
        cap = -np.sort(-c, axis=0)[min(nth, K) - 1]
        lam_c = np.minimum(c, cap).sum(axis=0)
        f = np.sqrt(np.where(lam > 1e-12 * lam.max(), lam_c / np.maximum(lam, 1e-300), 0.0))
        Rw = R @ (U * f) @ U.T
    if not float((Rw ** 2).sum()) > 0:
        Rw, dof_w = R, dof
    Sig = shrunk_covariance(Rw, dof_w, how) if dof_w >= 1 else shrunk_covariance(R, dof, how)
    ev, U = np.linalg.eigh(Sig)
    W = U / np.sqrt(np.maximum(ev, ev.max() * 1e-12))
    Z, Rz = xs @ W, R @ W
    if unit == 'kept':   # the kept vertices' label term stays what it was
        target, got = float((Rw ** 2).sum()), float(((Rw @ W) ** 2).sum())
    else:
        target = float((R ** 2).sum()) if unit == 'match' else float(dof)
        got = float((Rz ** 2).sum())
    c = math.sqrt(target / got)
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
    if best is None:   # no finite score (a degenerate metric): keep the start
        return list(start)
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
    # round 0: the refinement alone (the metric's own first round is this probe's work)
    a = list(induce_pf(X, 5, particles=10, seed=seed, space=space,
                       whiten_labels=0).assignment)
    out = []

    def record(a: list[int], Z: np.ndarray, pairs: list) -> None:
        iso = structure_isomorphic(C.map_of_assignment(a), truth)
        kindname = 'ok' if iso else classify(walk, a)[0]
        vs = VectorSpace(Z.shape[1])
        t_s = map_score(walk, Z, 5, space=vs, **p)['log_score']
        f_s = map_score(a, Z, 5, space=vs, **p)['log_score']
        out.append((iso, kindname, t_s >= f_s - 1e-6, len(set(a)), pairs))

    record(a, xs, [])
    for _ in range(args.iters):
        pairs: list = []
        Z, _c = whiten(xs, np.asarray(walk if args.oracle else a), args.shrink, args.unit,
                       args.pool, walk, pairs)
        a = refine_from(Z, a, p) if args.mode == 'refine' else filter_from(Z, a, p, seed)
        record(a, Z, pairs)
        if args.oracle:
            break
    return out


def _flags(ap: argparse.ArgumentParser) -> None:
    """This probe's flags, beside the probes' shared ones (:func:`_probe.arguments`)."""
    ap.add_argument('--mode', choices=('refine', 'filter'), default='refine')
    ap.add_argument('--shrink', default='oas', help="'oas', 'lw' or a fixed intensity")
    ap.add_argument('--unit', choices=('match', 'one', 'kept'), default='match')
    ap.add_argument('--iters', type=int, default=3)
    ap.add_argument('--oracle', action='store_true')
    ap.add_argument('--pool', default='all',
                    help="vertices pooled: 'all', 'mad:K', 'top:Q', 'huber:C', 'eig:S', "
                    "'equal', 'loo:K', 'cap:N', 'mnn', 'nbr:J', 'nbrw:C'; 'truth', "
                    "'truth-splits' (bounds)")


def main() -> int:
    args = _probe.arguments(__doc__, _flags)
    if args.shrink not in ('oas', 'lw'):
        args.shrink = float(args.shrink)
    runs = Parallel(n_jobs=2)(delayed(one)(args.kind, s, args.length, args)
                              for s in C.seeds(args.seed, args.traversals))
    for it in range(max(len(r) for r in runs)):
        rows = [r[min(it, len(r) - 1)] for r in runs]
        kinds = collections.Counter(r[1] for r in rows)
        fails = [r for r in rows if not r[0]]
        ge = sum(r[2] for r in fails)
        print(f'iteration {it}: isomorphic {sum(r[0] for r in rows)}/{len(rows)}; '
              + ', '.join(f'{k} {kinds[k]}' for k in ('merge', 'split', 'few-steps', 'other'))
              + f'; truth scores >= found map in {ge}/{len(fails)} failures; '
              f'mean vertices {np.mean([r[3] for r in rows]):.2f}')
        pairs = [q for r in rows for q in r[4]]
        if pairs:   # the mutual nearest pairs of the map this round's metric came from
            n = collections.Counter((cls, pooled) for cls, pooled, _ in pairs)
            print('  mutual nearest pairs (pooled / not; Jaccard quartiles): ' + ', '.join(
                f'{c} {n[c, True]} / {n[c, False]} ('
                + ' '.join(f'{q:.2f}' for q in np.quantile(
                    [j for k, _, j in pairs if k == c] or [np.nan], [0.25, 0.5, 0.75]))
                + ')' for c in ('split', 'alike', 'other')))
    return 0


if __name__ == '__main__':
    sys.exit(main())
