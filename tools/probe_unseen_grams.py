#!/usr/bin/env python3
"""Probe: would counting a map's unseen n-grams let the true map outscore wrong ones?

Exploratory measurement that led to the unseen-gram term of the refinement
(``gram_weight``, a soft 3-gram version of this count; results/README.md). On random Wean Hall traversals with noise-free discrete labels (the colour
look-alike groups, as in ``pf-ablations --variants discrete``) it scores the true map
and some wrong ones (the particle filter's map when it is not isomorphic, and the
merge of each look-alike pair of places) with

    |V| log psi - sum_v dep(v) log deg(v) - lam * |label n-grams of the map not in the history|

i.e. the filter's prior and random-walk term plus a count of the map's walks that the
history never showed, and prints, per (lam, psi), in how many traversals the truth
outscores every wrong map.

Usage: ``.venv/bin/python tools/probe_unseen_grams.py [--length 100] [--traversals 40]``
"""

from __future__ import annotations

import argparse
import collections
import math
import sys
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: E402
from topomap_ros.core.particle_filter import DiscreteSpace, induce_pf  # noqa: E402
from topomap_ros.experiments import _pf_common as C  # noqa: E402

LOOKALIKE_PAIRS = ((0, 8), (1, 4), (5, 7), (3, 9))


def label_grams(adj: dict, label: dict, n: int) -> set[tuple]:
    """Label sequences of all walks of n vertices (U-turns allowed)."""
    out: set[tuple] = set()

    def extend(path: list) -> None:
        if len(path) == n:
            out.add(tuple(label[v] for v in path))
            return
        for w in adj[path[-1]]:
            extend(path + [w])
    for v in adj:
        extend([v])
    return out


def summary(assignment, labels, n: int) -> tuple[int, float, set[tuple]]:
    """(vertices, random-walk cost, label n-grams) of the map an assignment induces."""
    a = list(assignment)
    adj: dict = collections.defaultdict(set)
    dep: collections.Counter = collections.Counter()
    for u, w in zip(a[:-1], a[1:]):
        adj[u].add(w)
        adj[w].add(u)
        dep[u] += 1
    label = {v: collections.Counter(lab for x, lab in zip(a, labels) if x == v)
             .most_common(1)[0][0] for v in set(a)}
    walk = sum(dep[v] * math.log(len(adj[v])) for v in dep)
    return len(set(a)), walk, label_grams(adj, label, n)


def one(seed: int, length: int, n: int):
    G = wean_hall.wean_graph()
    walk, _ = C.traversal('discrete', length, seed)
    labels = [wean_hall.LOOKALIKE_LABELS[p] for p in walk]
    space = DiscreteSpace(sorted(set(wean_hall.LOOKALIKE_LABELS.values())))
    history = {tuple(labels[i:i + n]) for i in range(len(labels) - n + 1)}
    truth = C.visited_subgraph(G, walk)
    wrong = []
    res = induce_pf(space.encode(labels), n, seed=seed, space=space, particles=10)
    if not structure_isomorphic(res.graph, truth):
        wrong.append(('filter', res.assignment))
    a = np.array(walk)
    for u, w in LOOKALIKE_PAIRS:
        b = a.copy()
        b[b == w] = u
        if (a == w).any() and not (b[1:] == b[:-1]).any():
            wrong.append(('merge', list(b)))
    true_summary = summary(walk, labels, n)
    return [(cat, true_summary, summary(x, labels, n)) for cat, x in wrong], history


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--length', type=int, default=100)
    ap.add_argument('--traversals', type=int, default=40)
    ap.add_argument('--n', type=int, default=5)
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()
    rows = Parallel(n_jobs=2)(delayed(one)(s, args.length, args.n)
                              for s in C.seeds(args.seed, args.traversals))
    for lam in (0.0, 0.1, 0.3, 1.0, 3.0):
        for psi in (0.05, 0.2):
            def score(s):
                return s[0] * math.log(psi) - s[1] - lam * len(s[2] - history)
            beats: collections.Counter = collections.Counter()
            total: collections.Counter = collections.Counter()
            all_beaten = 0
            for wrong, history in rows:
                ok = True
                for cat, t, w in wrong:
                    win = score(t) > score(w)
                    beats[cat] += win
                    total[cat] += 1
                    ok &= win
                all_beaten += ok
            cats = ', '.join(f'{c} {beats[c]}/{total[c]}' for c in sorted(total))
            print(f'lam={lam} psi={psi}: truth beats every wrong map in '  # noqa: T201
                  f'{all_beaten}/{len(rows)} traversals ({cats})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
