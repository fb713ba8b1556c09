#!/usr/bin/env python3
"""Probe: do the filter's wrong maps explain the fingerprints as well as the truth does
under the *true* noise model?

For every traversal whose filter map is not isomorphic to the visited part of Wean Hall,
it compares two log likelihoods of the fingerprint history
(:func:`~topomap_ros.core.pf_oracle.forward_log_likelihood`: the random walk summed over
all paths, with the oracle's emission densities fitted to the database):

* the truth: the visited subgraph, each place with its own density;
* the filter's map: its graph, each vertex with the density of the place most of its
  steps belong to.

It prints one line per failure (likelihood difference, vertices and edges of both) and
the counts quoted in results/README.md: wrong maps less likely than the truth (the
per-place noise model refutes them), at least as likely but larger (a prior must decide),
and at least as likely with no more vertices and edges (the traversal is ambiguous even
for an observer that knows the noise model).

Usage: ``.venv/bin/python tools/probe_oracle_likelihood.py [--kind sonar_radius+rgb_hist_5x5x5]
[--traversals 100] [--length 100] [--seed 1]`` (the seed of the tuning traversals).
"""

from __future__ import annotations

import collections
import sys

import _probe  # first: puts the package on sys.path
from topomap_ros.core import wean_hall
from topomap_ros.core.particle_filter import label_scales
from topomap_ros.core.pf_oracle import fit_emissions, forward_log_likelihood
from topomap_ros.experiments import _pf_common as C


def one(f: _probe.Failure) -> tuple:
    kind, walk, X, space, res, truth = f.space.kind, f.walk, f.X, f.space, f.result, f.truth
    em = fit_emissions(wean_hall.database(kind), scales=label_scales(space))
    logE = em.log_density(X)
    col = {p: i for i, p in enumerate(em.places)}
    places = list(truth.nodes)
    ll_truth = forward_log_likelihood(truth, logE[:, [col[p] for p in places]], places)
    found = C.map_of_assignment(list(res.assignment))
    steps = collections.defaultdict(collections.Counter)
    for p, v in zip(walk, res.assignment):
        steps[v][p] += 1
    verts = list(found.nodes)
    cols = [col[steps[v].most_common(1)[0][0]] for v in verts]
    ll_found = forward_log_likelihood(found, logE[:, cols], verts)
    return (f.seed, ll_found - ll_truth, found.number_of_nodes(), truth.number_of_nodes(),
            found.number_of_edges(), truth.number_of_edges())


def main() -> int:
    args = _probe.arguments(__doc__)
    fails = _probe.over_failures(one, args)
    print(f'{"seed":>10} {"dLL":>9} {"V found/truth":>13} {"E found/truth":>13}')
    for seed, d, vf, vt, ef, et in fails:
        print(f'{seed:>10} {d:>9.1f} {vf:>6}/{vt:<6} {ef:>6}/{et:<6}')
    worse = sum(d < 0 for _, d, *_ in fails)
    ambiguous = sum(d >= 0 and vf <= vt and ef <= et for _, d, vf, vt, ef, et in fails)
    print(f'{args.kind}, {args.traversals} traversals of {args.length}: {len(fails)} not '
          f'isomorphic; less likely than the truth: {worse}; at least as likely and larger: '
          f'{len(fails) - worse - ambiguous}; at least as likely, no larger: {ambiguous}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
