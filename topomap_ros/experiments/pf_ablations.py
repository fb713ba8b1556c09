"""Ablations of the particle filter: n = 1 and 3, fused sonar + colour, discrete labels.

Variants (``--variants``, default all), each run on ``--traversals`` random Wean Hall
traversals (the same traversals for every variant of a kind) with its own gram length n
(there is no ``--n``):

``sonar-n1``, ``sonar-n3``, ``colour-n1``, ``colour-n3``, ``paper-colour-n5``
    Shorter grams, with the paper's objective: the Eq. 9 prior without the random-walk
    term (walk weight 0) and the Hausdorff consistency term in the weights
    (``--paper-sigma-c``). With the default objective n only enters the reported
    Hausdorff distance, so the paper's claim (shorter grams give fewer vertices than
    places) can only show with the consistency term in the weights;
    ``paper-colour-n5`` is the n = 5 reference of that objective.
``fused``
    Sonar radius and 3-D colour histogram fused (kind ``sonar_radius+rgb_hist_5x5x5``).
``discrete``
    Label-noise-free sanity run: the colour look-alike groups as discrete labels
    (0/8, 5/7, 3/9, 1/4 share a label), one-hot fingerprints, the same filter.

With ``--environment FILE`` the variants run on that environment: those of its kind of
recordings and ``discrete`` (its node labels) if they are strings or integers; by
default all of those, a variant of another kind is refused.

Outputs: ``pf-ablations.csv`` (one row per variant and traversal, columns as in
:mod:`topomap_ros.experiments._pf_common`), ``pf-ablations.png`` (isomorphic rate,
partition and oracle accuracy, mean number of vertices per variant), and a summary line
per variant on stdout.
"""

from __future__ import annotations

import argparse
import logging
from typing import Any

import numpy as np

from topomap_ros._cli_util import Distinct, sigma_arg, warn
from topomap_ros.core.errors import InputError
from topomap_ros.experiments import _pf_common, _runner

__all__ = ['DESCRIPTION', 'VARIANTS', 'add_arguments', 'run']

DESCRIPTION = 'Particle-filter ablations: n = 1, 3, paper objective, fused kind, discrete labels'

_log = logging.getLogger(__name__)

#: variant -> (kind, n, objective) with objective 'default' or 'paper'
VARIANTS: dict[str, tuple[str, int, str]] = {
    'sonar-n1': ('sonar_radius', 1, 'paper'),
    'sonar-n3': ('sonar_radius', 3, 'paper'),
    'colour-n1': ('rgb_hist_5x5x5', 1, 'paper'),
    'colour-n3': ('rgb_hist_5x5x5', 3, 'paper'),
    'paper-colour-n5': ('rgb_hist_5x5x5', 5, 'paper'),
    'fused': ('sonar_radius+rgb_hist_5x5x5', 5, 'default'),
    'discrete': ('discrete', 5, 'default'),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment pf-ablations``."""
    _runner.add_common_arguments(parser)
    _pf_common.add_pf_arguments(parser, traversals=100, gram_length=False)
    # not in --help; without it argparse would take --n for an ambiguous abbreviation
    # of --no-refine, --no-progress, ...
    parser.add_argument('--n', type=_no_gram_length, help=argparse.SUPPRESS)
    parser.add_argument('--variants', nargs='+', action=Distinct, choices=sorted(VARIANTS),
                        default=None, help='variants to run (default all; with '
                                           '--environment all of its kind)')
    parser.add_argument('--paper-sigma-c', type=sigma_arg, default=0.2,
                        help="sigma_c of the paper's objective (0.2)")
    _pf_common.add_environment_argument(parser)


def _no_gram_length(text: str) -> int:
    ns = ', '.join(f'{name} {n}' for name, (_, n, _) in VARIANTS.items())
    raise argparse.ArgumentTypeError(f'each variant has its own n ({ns}), so pf-ablations '
                                     f'takes none; choose variants with --variants')


def _params(args: argparse.Namespace, objective: str) -> dict:
    p = _pf_common.pf_params(args)
    if objective == 'paper':
        p['walk_weight'] = 0.0
        p['sigma_c'] = args.paper_sigma_c
    return p


def plot(summaries: dict[str, dict], path, name: str = 'Wean Hall') -> None:
    """Bars per variant: isomorphic rate, partition and oracle accuracy; mean vertices."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415

    names = list(summaries)
    x = np.arange(len(names))
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    w = 0.27
    ax[0].bar(x - w, [summaries[k]['iso_rate'] for k in names], w, label='isomorphic rate')
    ax[0].bar(x, [summaries[k]['partition_accuracy'] for k in names], w,
              label='partition accuracy')
    ax[0].bar(x + w, [summaries[k]['oracle_accuracy'] for k in names], w,
              label='oracle accuracy')
    ax[0].set_xticks(x, names, rotation=30, ha='right')
    ax[0].set_ylim(0, 1.05)
    ax[0].legend(fontsize=8)
    ax[1].bar(x, [summaries[k]['mean_vertices'] for k in names], color='0.4')
    places = next(iter(summaries.values()))['places']
    ax[1].axhline(places, color='tab:red', ls='--', lw=1, label=f'places ({places})')
    ax[1].set_xticks(x, names, rotation=30, ha='right')
    ax[1].set_ylabel('mean number of vertices')
    ax[1].legend(fontsize=8)
    fig.suptitle(f'particle-filter ablations ({name})', fontsize=10)
    fig.tight_layout()
    _runner.save_png(fig, path)
    plt.close(fig)


def _variants(args: argparse.Namespace, source: Any) -> list[str]:
    """``--variants``, or all those the environment can run (Wean Hall: all)."""
    if args.variants is not None:
        return list(args.variants)
    if source is None:
        return list(VARIANTS)
    kinds = _pf_common.available_kinds(source)
    out = [name for name, (kind, _, _) in VARIANTS.items() if kind in kinds]
    if not out:
        raise InputError(f'--environment {source.name} has {source.kind} recordings and '
                         f'no discrete labels: no variant runs on it (their kinds: '
                         f'{", ".join(sorted({k for k, _, _ in VARIANTS.values()}))})')
    if all(VARIANTS[name][0] == _pf_common.DISCRETE for name in out):
        # the recordings themselves take no part: say so rather than let it pass unseen
        warn(f'pf-ablations: no variant is of {source.kind}, the kind of {source.name}; '
             f'only the discrete labels run')
    return out


def run(args: argparse.Namespace) -> int:
    """Run the ablations; returns the exit code."""
    source = _pf_common.read_source(args.environment)
    variants = _variants(args, source)
    envs = {name: _pf_common.environments(source, [VARIANTS[name][0]],
                                          f'variant {name}')[VARIANTS[name][0]]
            for name in variants}
    env = next(iter(envs.values()))
    # each variant has its own n (there is no --n)
    _pf_common.check_gram_length(args.length, max(VARIANTS[name][1] for name in variants),
                                 environment=env)
    out = _runner.prepare(args, ('pf-ablations.csv', 'pf-ablations.png'))
    traversal_seeds = _pf_common.seeds(args.seed, args.traversals)
    tasks = []
    for name in variants:
        kind, n, objective = VARIANTS[name]
        params = _params(args, objective)
        tasks.extend((kind, s, args.length, n, params, name, envs[name])
                     for s in traversal_seeds)
    rows = _runner.run_parallel(_pf_common.run_traversal, tasks, n_jobs=args.jobs,
                                backend=args.backend, desc='pf-ablations',
                                progress=not args.no_progress)
    for r in rows:
        r['objective'] = VARIANTS[r['variant']][2]
    _runner.write_csv(out / 'pf-ablations.csv', rows)
    summaries = {name: _pf_common.summarise([r for r in rows if r['variant'] == name])
                 for name in variants}
    plot(summaries, out / 'pf-ablations.png', env.name)
    for name, s in summaries.items():
        line = _pf_common.format_summary(
            f'{name} ({env.name})' if args.environment else name, s)
        _log.info(line)
        print(line)  # noqa: T201 (experiment output)
    return 0
