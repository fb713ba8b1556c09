#!/usr/bin/env python3
"""Probe: would a leave-one-out kernel label term prefer the truth to the filter's
wrong maps, and is that because the simulated recordings repeat?

The filter's label term scores each vertex by the squared distances of its
observations to their mean (a Gaussian around one label). This probe replaces it, in
:func:`~topomap_ros.core.particle_filter.map_score` of the truth and of the filter's
wrong map, by a kernel density of every observation given the others of its vertex::

    sum_v sum_{i in v} log( mean_{j in v, j != i} exp(-|phi_i - phi_j|^2 / (2 h^2)) )

(``phi`` the label features, in units of the within-place spread; a vertex with one
observation adds 0, as a new vertex does in the filter), keeping the prior, walk and
unseen-gram terms. It counts the failures where the truth then scores strictly higher,
for several bandwidths ``h``, by the size of the wrong map.

The traversals draw each visit's fingerprint from a place's few database recordings
(4-5 panoramas, 7-13 sonar readings), so two visits often carry the *same* recording;
a robot never sees the same panorama twice. ``--no-repeats`` leaves pairs that share a
recording (of any part, for a fused kind) out of the kernel sums (an observation whose
vertex holds only such pairs adds 0),
which shows how much of the preference comes from recognising repeated recordings.

Usage: ``.venv/bin/python tools/probe_kde_labels.py [--kind rgb_hist_5x5x5]
[--traversals 100] [--length 100] [--seed 1] [--no-repeats]``.
"""

from __future__ import annotations

import collections
import sys

import numpy as np

import _probe  # first: puts the package on sys.path
from topomap_ros.core.particle_filter import default_params, label_features, map_score

BANDWIDTHS = (0.35, 0.5, 0.7, 1.0, 1.5)
NO_REPEATS = '--no-repeats' in sys.argv
if NO_REPEATS:
    sys.argv.remove('--no-repeats')


def kernel_label(phi: np.ndarray, raw: np.ndarray, parts: list, assignment: list,
                 h: float) -> float:
    """The leave-one-out kernel label term of an assignment (module docstring)."""
    steps = collections.defaultdict(list)
    for t, v in enumerate(assignment):
        steps[v].append(t)
    total = 0.0
    for ts in steps.values():
        Y = phi[ts]
        K = np.exp(-((Y[:, None, :] - Y[None, :, :]) ** 2).sum(-1) / (2 * h * h))
        others = np.ones(K.shape, bool)
        np.fill_diagonal(others, False)
        if NO_REPEATS:
            for sl in parts:       # sharing any part's recording is a repeat
                R = raw[ts][:, sl]
                others &= np.abs(R[:, None, :] - R[None, :, :]).max(-1) > 0
        count = others.sum(1)
        ok = count > 0
        mass = np.where(others, K, 0.0).sum(1)[ok]
        total += float(np.log(np.maximum(mass, 1e-300) / count[ok]).sum())
    return total


def one(f: _probe.Failure) -> dict:
    walk, X, space, found = f.walk, f.X, f.space, list(f.result.assignment)
    params = default_params(space)
    phi = label_features(space)(X)
    parts = list(space.slices().values())
    truth = map_score(walk, X, 5, space=space, **params)
    wrong = map_score(found, X, 5, space=space, **params)
    row = dict(seed=f.seed, v_truth=truth['n_vertices'], v_found=wrong['n_vertices'],
               base=wrong['log_score'] - truth['log_score'])
    for h in BANDWIDTHS:
        row[h] = ((wrong['log_score'] - wrong['label'] + kernel_label(phi, X, parts, found, h))
                  - (truth['log_score'] - truth['label'] + kernel_label(phi, X, parts, walk, h)))
    return row


def main() -> int:
    args = _probe.arguments(__doc__)
    fails = _probe.over_failures(one, args)
    print(f'{"seed":>10} {"V found/truth":>13} {"base":>7} '
          + ' '.join(f'{"h=" + str(h):>8}' for h in BANDWIDTHS))
    for r in fails:
        print(f'{r["seed"]:>10} {r["v_found"]:>6}/{r["v_truth"]:<6} {r["base"]:>7.1f} '
              + ' '.join(f'{r[h]:>8.1f}' for h in BANDWIDTHS))
    print(f'{args.kind}, {args.traversals} traversals of {args.length}'
          f'{", repeated recordings left out" if NO_REPEATS else ""}: {len(fails)} not '
          'isomorphic; the truth scores strictly higher than the wrong map with')
    groups = (('all', lambda r: True), ('larger', lambda r: r['v_found'] > r['v_truth']),
              ('smaller', lambda r: r['v_found'] < r['v_truth']),
              ('same size', lambda r: r['v_found'] == r['v_truth']))
    for name, keep in groups:
        rs = [r for r in fails if keep(r)]
        print(f'  {name} ({len(rs)}): filter objective {sum(r["base"] < 0 for r in rs)}; '
              + ', '.join(f'h {h}: {sum(r[h] < 0 for r in rs)}' for h in BANDWIDTHS))
    return 0


if __name__ == '__main__':
    sys.exit(main())
