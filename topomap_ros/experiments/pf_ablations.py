"""Ablations of the particle filter: n = 1 and 3, fused sonar + colour, chromaticity, discrete
labels.

Variants (``--variants``), each run on ``--traversals`` random traversals (the same seeds
for every variant) with its own gram length n (there is no ``--n``). Those of
the embedded Wean Hall database are named after its kinds:

``sonar-n1``, ``sonar-n3``, ``colour-n1``, ``colour-n3``, ``paper-colour-n5``
    Shorter grams, with the paper's objective: the Eq. 9 prior without the random-walk
    term (walk weight 0) and the Hausdorff consistency term in the weights
    (``--paper-sigma-c``). With the default objective n only enters the reported
    Hausdorff distance, so the paper's claim (shorter grams give fewer vertices than
    places) can only show with the consistency term in the weights;
    ``paper-colour-n5`` is the n = 5 reference of that objective.
``fused``
    Sonar radius and 3-D colour histogram fused (kind ``sonar_radius+rgb_hist_5x5x5``).
``chroma``, ``fused-chroma``
    The chromaticity histogram (kind ``rgb_chroma_5x5x5``, not moved by the camera's
    exposure), alone and fused with the sonar radius, with the default objective; their
    particle-filter defaults are the colour and fused ones, not tuned. Run only when
    named (or on an ``--environment`` file of that kind).
``discrete``
    Label-noise-free sanity run: the colour look-alike groups as discrete labels
    (0/8, 5/7, 3/9, 1/4 share a label), one-hot fingerprints, the same filter.

``n1``, ``n3``, ``paper-n5``
    The same three objectives (n = 1, 3, 5, the paper's objective) on the recordings of
    an ``--environment`` file, whatever their kind; the ``kind`` column says which. Wean
    Hall has several kinds, so there they are refused with the names to use instead.

Without ``--environment`` the default is every Wean Hall variant but ``chroma`` and
``fused-chroma``. With it, the variants run on that environment: a Wean Hall variant only
if the file has its kind, ``discrete`` (its node labels) only if they are strings or
integers; by default ``n1``, ``n3``, ``paper-n5``, then ``fused``, ``chroma`` or
``fused-chroma`` on a file of their kind (``sonar_radius+rgb_hist_5x5x5``,
``rgb_chroma_5x5x5``, ``sonar_radius+rgb_chroma_5x5x5``: the default objective, which
no n variant runs), and ``discrete`` if it has the labels. A variant the file cannot
run, or two names for the same run (``sonar-n1`` and ``n1`` on a sonar file), is refused
before any work.

Outputs: ``pf-ablations.csv`` (one row per variant and traversal, columns as in
:mod:`topomap_ros.experiments._pf_common`), ``pf-ablations.png`` (isomorphic rate,
partition and oracle accuracy, mean number of vertices per variant), and a summary line
per variant on stdout.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from topomap_ros._cli_util import Distinct, sigma_arg
from topomap_ros.core.errors import InputError
from topomap_ros.experiments import _pf_common, _runner

__all__ = ['DESCRIPTION', 'OWN_KIND', 'OPT_IN', 'VARIANTS', 'add_arguments', 'run']

DESCRIPTION = ('Particle-filter ablations: n = 1, 3, paper objective, fused kind, '
               'chromaticity histograms, discrete labels')


#: The kind of the variants that run an environment file's own recordings.
OWN_KIND = None

#: variant -> (kind, n, objective) with objective 'default' or 'paper'; kind
#: :data:`OWN_KIND`: the kind of the ``--environment`` file's recordings
VARIANTS: dict[str, tuple[str | None, int, str]] = {
    'sonar-n1': ('sonar_radius', 1, 'paper'),
    'sonar-n3': ('sonar_radius', 3, 'paper'),
    'colour-n1': ('rgb_hist_5x5x5', 1, 'paper'),
    'colour-n3': ('rgb_hist_5x5x5', 3, 'paper'),
    'paper-colour-n5': ('rgb_hist_5x5x5', 5, 'paper'),
    'fused': ('sonar_radius+rgb_hist_5x5x5', 5, 'default'),
    'chroma': ('rgb_chroma_5x5x5', 5, 'default'),
    'fused-chroma': ('sonar_radius+rgb_chroma_5x5x5', 5, 'default'),
    'discrete': ('discrete', 5, 'default'),
    'n1': (OWN_KIND, 1, 'paper'),
    'n3': (OWN_KIND, 3, 'paper'),
    'paper-n5': (OWN_KIND, 5, 'paper'),
}
#: Wean Hall variants run only when named (a kind the paper has not).
OPT_IN = ('chroma', 'fused-chroma')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment pf-ablations``."""
    _runner.add_common_arguments(parser)
    _pf_common.add_pf_arguments(parser, traversals=100, gram_length=False)
    # not in --help; without it argparse would take --n for an ambiguous abbreviation
    # of --no-refine, --no-progress, ...
    parser.add_argument('--n', type=_no_gram_length, help=argparse.SUPPRESS)
    parser.add_argument('--variants', nargs='+', action=Distinct, choices=sorted(VARIANTS),
                        default=None, metavar='VARIANT',
                        help=f'variants to run: {", ".join(VARIANTS)}. n1, n3, paper-n5: '
                             "the paper's objective at n = 1, 3, 5 on the --environment "
                             "file's own kind (on Wean Hall name its kind: sonar-n1, "
                             'colour-n1, ...). Default: every Wean Hall variant but '
                             'chroma and fused-chroma; with --environment n1, n3, '
                             'paper-n5, fused, chroma or fused-chroma on a file of their '
                             'kind, and discrete if its node labels are strings or '
                             'integers')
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


def _same_runs(name: str) -> list[str]:
    """The Wean Hall variants a kind-neutral one is on their kinds (n1: sonar-n1 and
    colour-n1), or the kind-neutral one a Wean Hall variant is on its kind."""
    kind, n, objective = VARIANTS[name]
    if kind == _pf_common.DISCRETE:
        return []
    return [other for other, (k, m, o) in VARIANTS.items()
            if (k is OWN_KIND) != (kind is OWN_KIND) and k != _pf_common.DISCRETE
            and (m, o) == (n, objective)]


def _variants(args: argparse.Namespace, source: Any) -> dict[str, str]:
    """Variant -> the kind it runs: ``--variants``, or the default; checked before any work.

    Raises
    ------
    InputError
        A kind-neutral variant on Wean Hall, a Wean Hall kind the file has not, or two
        names for one run on the file.
    """
    if source is None:
        names = list(args.variants or [v for v, (k, _, _) in VARIANTS.items()
                                       if k is not OWN_KIND and v not in OPT_IN])
        for name in names:
            if VARIANTS[name][0] is OWN_KIND:
                raise InputError(f'variant {name} runs the kind of an --environment file; '
                                 f'Wean Hall has several: use {" or ".join(_same_runs(name))}')
        return {name: VARIANTS[name][0] for name in names}
    if args.variants is None:
        # its own kind's ablations; fused too on a fused file (another objective)
        names = [v for v, (k, _, _) in VARIANTS.items()
                 if k is OWN_KIND or (k == source.kind and not _same_runs(v))
                 or (k == _pf_common.DISCRETE and source.labels is not None)]
    else:
        names = list(args.variants)
    out = {}
    for name in names:
        kind = VARIANTS[name][0]
        if kind is OWN_KIND:
            kind = source.kind
        elif kind not in (source.kind, _pf_common.DISCRETE):
            alias = ''.join(f' ({v} runs it on {source.kind})' for v in _same_runs(name))
            raise InputError(f'--environment {source.name} has {source.kind} recordings; '
                             f'variant {name} needs {kind}{alias}')
        twin = next((v for v in out if (out[v], *VARIANTS[v][1:]) ==
                     (kind, *VARIANTS[name][1:])), None)
        if twin is not None:
            raise InputError(f'variants {twin} and {name} are the same run on '
                             f'{source.name} ({kind}); name one')
        out[name] = kind
    return out


def _label(name: str, kind: str, where: str = '') -> str:
    """A variant in the plot and the summary lines: with its kind where its name does not
    say it (``n1 (vector_2)``), and ``where`` (an environment file's name)."""
    said = [where] if where else []
    if VARIANTS[name][0] is OWN_KIND:
        said.append(kind)
    return f'{name} ({", ".join(said)})' if said else name


def run(args: argparse.Namespace) -> int:
    """Run the ablations; returns the exit code."""
    source = _pf_common.read_source(args.environment)
    variants = _variants(args, source)
    envs = {name: _pf_common.environments(source, [kind], f'variant {name}')[kind]
            for name, kind in variants.items()}
    env = next(iter(envs.values()))
    # each variant has its own n (there is no --n)
    _pf_common.check_gram_length(args.length, max(VARIANTS[name][1] for name in variants),
                                 environment=env)
    outputs = ('pf-ablations.csv', 'pf-ablations.png')
    out = _runner.prepare(args, outputs)
    traversal_seeds = _pf_common.seeds(args.seed, args.traversals)
    tasks = []
    for name, kind in variants.items():
        _, n, objective = VARIANTS[name]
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
    # the bars without the file's name: it is in the title
    plot({_label(name, variants[name]): s for name, s in summaries.items()},
         out / 'pf-ablations.png', env.name)
    for name, s in summaries.items():
        line = _pf_common.format_summary(
            _label(name, variants[name], source.name if source else ''), s)
        print(line)  # noqa: T201 (experiment output)
    _runner.print_written(out, outputs)
    return 0
