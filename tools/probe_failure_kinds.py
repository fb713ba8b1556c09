#!/usr/bin/env python3
"""Probe: what kind of mistake is each wrong particle-filter map?

For every traversal whose filter map is not isomorphic to the visited part of Wean Hall,
each place gets its *main* vertex (the one most of its steps are assigned to), and the
failure is classed as

* ``merge``: one vertex is the main vertex of two or more places;
* ``split``: no merge, but a vertex that is no place's main vertex holds two or more
  steps of one place;
* ``few-steps``: neither, and at most two steps are off their place's main vertex (an
  excursion attributed to a neighbour, which drops an edge the robot used once);
* ``other``.

For every split place it also scores, with the filter's own objective
(:func:`~topomap_ros.core.particle_filter.map_score`), the ground truth with only that
split applied, against the ground truth: a positive difference means the objective
prefers the split by itself. It prints one line per failure and per split, then the
counts quoted in results/README.md.

Usage: ``.venv/bin/python tools/probe_failure_kinds.py [--kind sonar_radius+rgb_hist_5x5x5]
[--traversals 100] [--length 100] [--seed 1]`` (the seed of the tuning traversals).
"""

from __future__ import annotations

import collections
import sys

import _probe  # first: puts the package on sys.path
from topomap_ros.core.particle_filter import default_params, map_score

TERMS = ('log_score', 'label', 'prior', 'walk', 'grams')


def classify(walk: list[int], assignment: list[int]
             ) -> tuple[str, list, list[int], set[int]]:
    """(kind, merged place groups, split places, the places' main vertices) of a wrong
    assignment (module docstring)."""
    steps = collections.defaultdict(collections.Counter)
    for p, v in zip(walk, assignment):
        steps[p][v] += 1
    main = {p: c.most_common(1)[0][0] for p, c in steps.items()}
    owners = collections.defaultdict(list)
    for p, v in main.items():
        owners[v].append(p)
    merged = sorted(sorted(ps) for ps in owners.values() if len(ps) > 1)
    split = sorted(p for p, c in steps.items()
                   if any(v not in owners and k > 1 for v, k in c.items()))
    off = sum(main[p] != v for p, v in zip(walk, assignment))
    kind = ('merge' if merged else 'split' if split else
            'few-steps' if off <= 2 else 'other')
    return kind, merged, split, set(owners)


def one(f: _probe.Failure) -> tuple:
    walk, X, space, found = f.walk, f.X, f.space, list(f.result.assignment)
    cls, merged, split, owned = classify(walk, found)
    params = default_params(space)
    base = map_score(walk, X, 5, space=space, **params)
    splits = []
    for p in split:
        # the truth with only place p's steps on its extra vertices moved there
        a = [('split', v) if q == p and v not in owned else q for q, v in zip(walk, found)]
        sc = map_score(a, X, 5, space=space, **params)
        splits.append((p, {t: sc[t] - base[t] for t in TERMS}))
    return f.seed, cls, merged, splits


def main() -> int:
    args = _probe.arguments(__doc__)
    fails = _probe.over_failures(one, args)
    kinds = collections.Counter()
    total, alone = 0, []
    for seed, cls, merged, splits in fails:
        kinds[cls] += 1
        print(f'{seed:>10} {cls:<9} merged {merged}')
        for p, d in splits:
            total += 1
            if d['log_score'] >= 0:
                alone.append((p, d))
            print(f'{"":>10} split of place {p}: ' + ', '.join(f'{t} {d[t]:+.1f}' for t in TERMS))
    print(f'{len(fails)} failures of {args.traversals}: '
          + ', '.join(f'{k} {kinds[k]}' for k in ('merge', 'split', 'few-steps', 'other')))
    print(f'split places: {total}; the split alone scores at least as high as the truth '
          f'in {len(alone)}')
    if alone:
        lab = [d['label'] for _, d in alone]
        rest = [d['walk'] + d['grams'] for _, d in alone]
        where = collections.Counter(p for p, _ in alone)
        print(f'  those: label gain {min(lab):+.1f} .. {max(lab):+.1f} (median '
              f'{sorted(lab)[len(lab) // 2]:+.1f}), walk + grams {min(rest):+.1f} .. '
              f'{max(rest):+.1f}; places {dict(where.most_common())}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
