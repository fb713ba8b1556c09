"""How often the mapper's published map is right *during* a run, by ``reinduce_every``.

A robot that never stops gets no idle re-induction; ``reinduce_every: K`` re-induces
(``~/reinduce``: the replay with the refinement) whenever the history has grown by K.
This replays what the mapper does, in the core and without its timing: the online
filter maps each fingerprint; every K fingerprints the history so far is re-induced and
the online filter continues from that map, with that history as its prior one (the
mapper's ``_new_filter``). The re-induction is taken as instantaneous; in the node it
runs in a process of its own and the fingerprints that arrive meanwhile are replayed
onto its map.

Every ``--every-check`` steps (and at the end) the map a subscriber would have (the
re-induced one at a re-induction, else the online filter's best) is compared with the
part of Wean Hall the walk has used so far (structure isomorphism). Prints, per K, the
share of those checkpoints at which the map is right (all of them, and those in the
second half of the run), the share of runs whose final map is right, and the seconds
the re-inductions took in all (one core each run, two runs at a time).

Usage: ``.venv/bin/python bench/bench_reinduce_every.py [--every 0 50 100]
[--seeds 20] [--first 1] [--length 300] [--kind sonar_radius+rgb_hist_5x5x5]
[--jobs 2]`` (fused, 20 seeds, 300 steps: about 80 s). Asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402
from joblib import Parallel, delayed  # noqa: E402

from topomap_ros.bag import fingerprint_walk  # noqa: E402
from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: E402
from topomap_ros.core.particle_filter import ParticleFilter, induce_pf  # noqa: E402

N, PARTICLES, FILTER_SEED = 5, 10, 0      # the mapper's defaults (config/mapper.yaml)


def run(seed: int, every: int, length: int, kind: str, check: int
        ) -> tuple[list[bool], float]:
    """(map right at each checkpoint, seconds of re-induction) for one walk."""
    env = wean_hall.environment(kind)
    walk, X = fingerprint_walk(env, length, None, np.random.default_rng(seed))
    space = FingerprintSpace(kind)
    kw = dict(n=N, particles=PARTICLES, seed=FILTER_SEED, track_consistency=False)
    pf = ParticleFilter(space, **kw)
    right, spent = [], 0.0
    for t in range(1, length + 1):
        pf.update(X[t - 1])
        graph = None
        if every > 0 and t % every == 0 and t >= N:
            t0 = time.perf_counter()
            res = induce_pf(X[:t], N, mode='replay', space=space, particles=PARTICLES,
                            seed=FILTER_SEED, too_many_walks='nan')
            spent += time.perf_counter() - t0
            pf = ParticleFilter(space, initial_map=res.graph, prior_history=X[:t],
                                prior_assignment=list(res.assignment), **kw)
            graph = res.graph
        if t % check == 0 or t == length:
            if graph is None:
                graph = pf.best().graph
            used = nx.Graph([(a, b) for a, b in zip(walk[:t], walk[1:t]) if a != b])
            right.append(nx.is_isomorphic(graph, used))
    return right, spent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--every', type=int, nargs='+', default=[0, 50, 100])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--first', type=int, default=1)
    ap.add_argument('--length', type=int, default=300)
    ap.add_argument('--kind', default='sonar_radius+rgb_hist_5x5x5')
    ap.add_argument('--every-check', type=int, default=10, dest='check')
    ap.add_argument('--jobs', type=int, default=2)
    args = ap.parse_args()
    seeds = range(args.first, args.first + args.seeds)
    print(f'{args.seeds} walks from seed {args.first}, {args.length} steps, {args.kind}, '
          f'n={N}, {PARTICLES} particles; a checkpoint every {args.check} steps')
    print(f'{"K":>5} {"right at checkpoints":>21} {"second half":>12} {"final":>7} '
          f'{"re-induction s":>15}')
    for every in args.every:
        out = Parallel(n_jobs=args.jobs)(
            delayed(run)(s, every, args.length, args.kind, args.check) for s in seeds)
        marks = [r for rs, _ in out for r in rs]
        late = [r for rs, _ in out for r in rs[len(rs) // 2:]]
        final = sum(rs[-1] for rs, _ in out)
        spent = sum(s for _, s in out)
        print(f'{every:>5} {sum(marks) / len(marks):>21.3f} {sum(late) / len(late):>12.3f} '
              f'{final:>3}/{len(out):<3} {spent:>15.1f}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
