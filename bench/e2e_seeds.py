"""End to end over many seeds: isomorphic maps and one fingerprint per place visit.

For each seed, :func:`topomap_ros.demo.run_pipeline` runs traversal (sensors mode, 100
visits) + place_detector + mapper as processes and fetches the final map like a client.
Prints one line per seed and the totals: how many maps are structure-isomorphic to the
visited part of Wean Hall (target >= 19/20), and whether the detector emitted exactly one
fingerprint per visit in every run (fingerprints seen == ``traversal/true_place`` count).

Usage: ``.venv/bin/python bench/e2e_seeds.py [--seeds 20] [--first 1] [--kind sonar]
[--colour-histogram rgb|chromaticity] [--mode sensors] [-p NAME:=VALUE ...]``  (about
10-15 s per seed). ``-p`` sets a mapper parameter, e.g. ``-p whiten_labels:=1``.
``--colour-histogram chromaticity`` runs the chromaticity kinds (``rgb_chroma_5x5x5``,
``sonar_radius+rgb_chroma_5x5x5``), as the demo's option does.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from _bench_client import isolate_domain


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--first', type=int, default=1)
    ap.add_argument('--kind', default='sonar', choices=('sonar', 'colour', 'both'))
    ap.add_argument('--colour-histogram', default='rgb', choices=('rgb', 'chromaticity'),
                    help='colour part of the kind (chromaticity: rgb_chroma_5x5x5; not '
                         'with --kind sonar)')
    ap.add_argument('--mode', default='sensors', choices=('sensors', 'fingerprints', 'bag'))
    ap.add_argument('--length', type=int, default=100)
    ap.add_argument('--n', type=int, default=5)
    ap.add_argument('--particles', type=int, default=10)
    ap.add_argument('--start-delay', type=float, default=2.0)
    ap.add_argument('--online', action='store_true',
                    help='skip ~/reinduce (default: count both the online map and the '
                         'replayed one, like the demo)')
    ap.add_argument('-p', dest='mapper_params', action='append', default=[],
                    metavar='NAME:=VALUE', help='a mapper parameter (repeatable)')
    args = ap.parse_args()
    from topomap_ros.demo import detector_counts, fingerprint_kind, run_pipeline
    try:
        label = fingerprint_kind(args.kind, args.colour_histogram)
    except ValueError as err:
        ap.error(str(err))
    isolate_domain()

    iso = one = ok = iso_online = retried = 0
    acc, secs, sizes = [], [], []
    print(f'{args.seeds} seeds from {args.first}, {args.mode} mode, kind {label}, '
          f'{args.length} visits, n={args.n}, {args.particles} particles'
          f'{"".join(", " + p for p in args.mapper_params)}', flush=True)
    print(f'{"seed":>4} {"ok":>3} {"visits":>6} {"fps":>4} {"1/visit":>7} {"V":>3} {"E":>3} '
          f'{"truth V/E":>9} {"iso":>4} {"acc":>5} {"online iso/acc":>14} {"s":>5}')
    for seed in range(args.first, args.first + args.seeds):
        for attempt in range(3):
            r = run_pipeline(seed=seed, length=args.length, kind=args.kind, mode=args.mode,
                             n=args.n, particles=args.particles,
                             colour_histogram=args.colour_histogram,
                             start_delay=args.start_delay * (1 + attempt),
                             reinduce=not args.online,
                             mapper_args=[a for p in args.mapper_params for a in ('-p', p)])
            if not r.ok or r.truth_complete:
                break
            retried += 1
            print(f'{seed:>4} ground truth incomplete ({len(r.true_places)}/{r.visits} '
                  f'visits seen: the client matched late); again with a longer start delay',
                  flush=True)
        secs.append(r.seconds)
        if not r.ok:
            print(f'{seed:>4}  no  {r.problem.splitlines()[0]}', flush=True)
            continue
        ok += 1
        G, T = r.graph, r.truth
        i, o = r.isomorphic, r.one_per_visit
        iso += i
        one += o
        iso_online += r.online_isomorphic
        acc.append(r.accuracy)
        sizes.append(G.number_of_nodes())
        print(f'{seed:>4} yes {r.visits:>6} {r.fingerprints:>4} '
              f'{"yes" if o else "NO":>7} {G.number_of_nodes():>3} {G.number_of_edges():>3} '
              f'{T.number_of_nodes():>4}/{T.number_of_edges():<4} {"yes" if i else "no":>4} '
              f'{r.accuracy:>5.2f} {"yes" if r.online_isomorphic else "no":>9} '
              f'{r.online_accuracy:>4.2f} {r.seconds:>5.1f}', flush=True)
        if not o and r.detector_diag:
            print(f'     {detector_counts(r)}', flush=True)
    print(f'online maps isomorphic to the ground truth: {iso_online}/{args.seeds}')
    print(f'final maps isomorphic to the ground truth: {iso}/{args.seeds}  (target >= '
          f'{int(np.ceil(0.95 * args.seeds))}/{args.seeds})')
    if retried:
        print(f'({retried} run(s) repeated because the ground truth arrived incomplete)')
    print(f'exactly one fingerprint per visit: {one}/{ok} runs '
          f'({"all" if one == ok == args.seeds else "NOT all"})')
    if acc:
        print(f'partition accuracy: mean {np.mean(acc):.3f}, min {np.min(acc):.3f}; '
              f'vertices: median {np.median(sizes):.0f}; {np.mean(secs):.1f} s per run')
    return 0 if ok == args.seeds else 1


if __name__ == '__main__':
    sys.exit(main())
