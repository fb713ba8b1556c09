#!/usr/bin/env python3
"""Probe: does the whitened label metric still help when no recording repeats?

A traversal of the embedded database replays each place's 4-5 panoramas (and its
recorded sonar radii), so a place's fingerprints repeat exactly. A robot's camera never
gives the same panorama twice. This probe runs the same walks twice:

* ``replayed``: the database's recordings (the experiments' traversals);
* ``fresh``: every visit a new recording, as the database was made
  (``tools/generate_wean_data.py``): the place's scene rendered with a new exposure,
  flicker, pixel noise and rotation, and a sonar radius drawn from the normal of the
  place's Table 2 mean and variance;

and induces each with the particle filter (10 particles, n = 5, the kind's defaults),
with and without ``whiten_labels``. It prints the isomorphic counts, the partition
accuracies and the rank of the within-place deviations of one fresh traversal.

Usage: ``.venv/bin/python tools/probe_fresh_recordings.py [--kind
sonar_radius+rgb_hist_5x5x5] [--traversals 40] [--length 300] [--seed 1] [--whiten 1]``
"""

from __future__ import annotations

import sys
import time

import numpy as np
from joblib import Parallel, delayed

import _probe  # first: puts the package on sys.path
import generate_wean_data as gen
from topomap_ros.core import wean_hall
from topomap_ros.core.fingerprints import FingerprintSpace, rgb_histogram_3d
from topomap_ros.core.isomorphism import structure_isomorphic
from topomap_ros.core.particle_filter import induce_pf
from topomap_ros.core.pf_oracle import partition_accuracy
from topomap_ros.experiments import _pf_common as C


def layouts(seed: int = gen.PANORAMA_SEED) -> dict[int, dict]:
    """Each place's scene, drawn as ``generate_panoramas`` draws it."""
    ss = np.random.SeedSequence(seed)
    place_seeds = ss.spawn(len(gen.TABLE2))
    group_seeds = dict(zip(gen.PALETTES, ss.spawn(len(gen.PALETTES))))
    out = {}
    for place, pss in zip(sorted(gen.TABLE2), place_seeds):
        layout_ss, _ = pss.spawn(2)
        group_rng = np.random.default_rng(group_seeds[gen.PALETTE_OF[place]])
        out[place] = gen._layout(place, group_rng, np.random.default_rng(layout_ss))
    return out


def check_layouts(scenes: dict[int, dict]) -> None:
    """The scenes give the shipped panoramas back (the first recording of each place)."""
    ss = np.random.SeedSequence(gen.PANORAMA_SEED)
    shipped = wean_hall.panoramas()
    for place, pss in zip(sorted(gen.TABLE2), ss.spawn(len(gen.TABLE2))):
        _, rec_ss = pss.spawn(2)
        rng = np.random.default_rng(rec_ss.spawn(gen.RECORDINGS_PER_PLACE[place])[0])
        if not np.array_equal(gen._render(place, scenes[place], rng), shipped[place][0]):
            sys.exit(f'place {place}: the scene does not give the shipped panorama')


def fresh_history(walk: list[int], kind: str, scenes: dict[int, dict],
                  seed: int) -> np.ndarray:
    """One new recording per visit (module docstring)."""
    space = FingerprintSpace(kind)
    rng = np.random.default_rng([seed, 7])
    rows = []
    for place in walk:
        parts = []
        for part in space.parts:
            if part == 'sonar_radius':
                _, mean, var = wean_hall.TABLE2[place]
                parts.append([rng.normal(mean, np.sqrt(var))])
            else:
                img = gen._render(place, scenes[place], rng)
                parts.append(rgb_histogram_3d(img, 5, True))
        rows.append(np.concatenate(parts))
    return np.asarray(rows)


def run(kind: str, seed: int, length: int, whiten: int, scenes: dict[int, dict]) -> dict:
    walk, replayed = C.traversal(kind, length, seed)
    fresh = fresh_history(walk, kind, scenes, seed)
    truth = C.visited_subgraph(wean_hall.wean_graph(), walk)
    out = {}
    for name, X in (('replayed', replayed), ('fresh', fresh)):
        for w in (0, whiten):
            res = induce_pf(X, 5, particles=10, seed=seed, space=FingerprintSpace(kind),
                            whiten_labels=w)
            out[name, w] = (structure_isomorphic(res.graph, truth),
                            partition_accuracy(walk, res.assignment))
    out['distinct'] = len({r.tobytes() for r in replayed}), len({r.tobytes() for r in fresh})
    return out


def deviation_rank(kind: str, seed: int, length: int, scenes: dict[int, dict]) -> tuple:
    """Rank of the within-place deviations (true places) of replayed and fresh labels."""
    walk, replayed = C.traversal(kind, length, seed)
    fresh = fresh_history(walk, kind, scenes, seed)
    w = np.asarray(walk)
    ranks = []
    for X in (replayed, fresh):
        dev = np.concatenate([X[w == p] - X[w == p].mean(0) for p in set(walk)])
        ranks.append(int(np.linalg.matrix_rank(dev, tol=1e-9)))
    return tuple(ranks)


def main() -> int:
    args = _probe.arguments(__doc__, lambda ap: ap.add_argument(
        '--whiten', type=int, default=1, help='whiten_labels rounds to compare with 0'))
    whiten = args.whiten
    scenes = layouts()
    check_layouts(scenes)
    t0 = time.time()
    seeds = list(C.seeds(args.seed, args.traversals))
    res = Parallel(n_jobs=2)(delayed(run)(args.kind, s, args.length, whiten, scenes)
                             for s in seeds)
    print(f'{args.traversals} traversals of {args.length} steps (seed {args.seed}), '
          f'kind {args.kind}, 10 particles, n = 5 ({time.time() - t0:.0f} s)')
    print(f'distinct fingerprints per traversal: replayed median '
          f'{np.median([r["distinct"][0] for r in res]):.0f}, fresh median '
          f'{np.median([r["distinct"][1] for r in res]):.0f}')
    print('within-place deviation rank (first traversal): replayed %d, fresh %d'
          % deviation_rank(args.kind, seeds[0], args.length, scenes))
    print(f'{"history":<9} {"whiten_labels":>13} {"isomorphic":>10} {"accuracy":>8}')
    for name in ('replayed', 'fresh'):
        for w in (0, whiten):
            iso = sum(r[name, w][0] for r in res)
            acc = np.mean([r[name, w][1] for r in res])
            print(f'{name:<9} {w:>13} {iso:>6}/{len(res):<3} {acc:>8.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
