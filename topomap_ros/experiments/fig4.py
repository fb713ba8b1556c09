"""Figure 4: histogram of the first SLS trial that gives an isomorphic map (out of 100).

For each environment graph the SLS of Algorithm 1 is run one trial (restart)
at a time, each from its own seed, until a trial returns a map that is
label-isomorphic to the graph or ``--trials`` (100) trials are used up. The
index of that trial (1-based) is histogrammed; graphs without an isomorphic
map in 100 trials go into a separate "none" bar.

Counts. The paper uses "2160 environment graphs with 25 vertices (a)-(b) and
100 vertices (c)-(d)" -- panels (a)/(c) for n = 3, (b)/(d) for n = 5. We read
that as 2160 graphs = 2 sizes x 3 densities x 3 label ratios x 120, each graph
mapped with both n: ``--full`` uses 120 graphs per (size, density, ratio)
cell. Graph seeds are those of fig3 (:func:`topomap_ros.experiments.fig3.graph_seed`).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from topomap_ros._cli_util import MAX_GRAPHS, MAX_RESTARTS, count_arg, count_upto
from topomap_ros.experiments import _runner
from topomap_ros.experiments.fig3 import (RATIO_COLOURS, add_grid_arguments, check_ns,
                                          check_gram_listing, graph_seed, run_counts)

__all__ = ['DESCRIPTION', 'add_arguments', 'run', 'first_isomorphic_trial']

DESCRIPTION = 'Fig. 4: histogram of the first isomorphic SLS trial out of 100'

FULL_GRAPHS_PER_CELL = 120       # 2160 / (2 sizes * 3 densities * 3 ratios)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment fig4``."""
    _runner.add_common_arguments(parser)
    parser.add_argument('--graphs', type=count_upto(MAX_GRAPHS), default=None,
                        help=f'graphs per (size, density, label ratio) cell (3, at most '
                             f'{MAX_GRAPHS})')
    add_grid_arguments(parser, ns=(3, 5),
                       sizes_help='grid sizes (25 100, as the paper)')
    parser.add_argument('--trials', type=count_upto(MAX_RESTARTS), default=100,
                        help=f'SLS trials per graph (100, at most {MAX_RESTARTS})')
    parser.add_argument('--max-trials', type=count_arg, default=None,
                        help='merge trials inside one SLS trial (default: automatic)')
    parser.add_argument('--full', action='store_true',
                        help=f'paper count: {FULL_GRAPHS_PER_CELL} graphs per cell (2160 graphs; '
                             f'not with --graphs)')


def first_isomorphic_trial(G: Any, n: int, *, trials: int = 100, max_trials: int | None = None,
                           seed: int | np.random.Generator | None = None) -> dict[str, Any]:
    """Run SLS trials on Grams(G, n) until one is isomorphic to ``G``.

    Parameters
    ----------
    G : networkx.Graph
        Environment graph (node attribute ``label``).
    n : int
        Gram length.
    trials : int
        Maximum number of trials.
    max_trials : int, optional
        Passed to :func:`~topomap_ros.core.sls.sls_trial`.
    seed : int, Generator or None
        Trial ``k`` uses the ``k``-th child of this seed.

    Returns
    -------
    dict
        ``first_isomorphic`` (1-based trial index or None), ``trials_run``,
        ``consistent_trials`` (trials that returned a map), ``seconds``.
    """
    from topomap_ros.core.grams import grams_of_graph  # noqa: PLC0415
    from topomap_ros.core.isomorphism import is_label_isomorphic  # noqa: PLC0415
    from topomap_ros.core.sls import prepare_grams, sls_trial  # noqa: PLC0415

    gamma = prepare_grams(grams_of_graph(G, n), n)      # indexed once for all trials
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    consistent = 0
    first = None
    k = 0
    for k in range(1, trials + 1):
        child = np.random.default_rng(rng.integers(2**63))
        M = sls_trial(gamma, n, seed=child, max_trials=max_trials)
        if M is None:
            continue
        consistent += 1
        if is_label_isomorphic(M, G):
            first = k
            break
    return {'first_isomorphic': first, 'trials_run': k, 'consistent_trials': consistent,
            'seconds': round(time.perf_counter() - t0, 4)}


def _task(size: int, density: str, ratio: float, index: int, seed: int, n: int,
          trials: int, max_trials: int | None) -> dict[str, Any]:
    from topomap_ros.core.environments import grid_environment  # noqa: PLC0415

    G = grid_environment(size, density, ratio, seed=seed)
    res = first_isomorphic_trial(G, n, trials=trials, max_trials=max_trials,
                                 seed=np.random.SeedSequence([seed, n, 4]))
    return {'size': size, 'density': density, 'label_ratio': ratio, 'n': n, 'index': index,
            'seed': seed, 'gt_vertices': G.number_of_nodes(),
            'first_isomorphic': res['first_isomorphic'] if res['first_isomorphic'] else '',
            'trials_run': res['trials_run'], 'consistent_trials': res['consistent_trials'],
            'seconds': res['seconds']}


def plot(rows: list[dict[str, Any]], path: Path, trials: int) -> Path:
    """One histogram panel per (size, n); bars stacked by label ratio; last bar = none."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415

    sizes = sorted({int(r['size']) for r in rows})
    ns = sorted({int(r['n']) for r in rows})
    ratios = sorted({float(r['label_ratio']) for r in rows}, reverse=True)
    fig, axes = plt.subplots(len(sizes), len(ns), squeeze=False,
                             figsize=(4.2 * len(ns), 3.0 * len(sizes)))
    panel = iter('abcdefghijklmnopqrstuvwxyz')
    # one x range for all panels, so that they compare at a glance
    found = [int(r['first_isomorphic']) for r in rows if r['first_isomorphic'] != '']
    top = max(max(found, default=1), 5)
    for i, size in enumerate(sizes):
        for j, n in enumerate(ns):
            ax = axes[i][j]
            rs = [r for r in rows if int(r['size']) == size and int(r['n']) == n]
            xs = np.append(np.arange(1, top + 1), top + 2.0)     # last slot = "none"
            bottom = np.zeros(len(xs))
            for ratio in ratios:
                vals = [int(r['first_isomorphic']) for r in rs
                        if float(r['label_ratio']) == ratio and r['first_isomorphic'] != '']
                none = sum(1 for r in rs if float(r['label_ratio']) == ratio
                           and r['first_isomorphic'] == '')
                hist = np.bincount(vals, minlength=top + 1)[1:top + 1].astype(float)
                counts = np.append(hist, none)
                ax.bar(xs, counts, bottom=bottom, width=0.9,
                       color=RATIO_COLOURS.get(ratio, 'C0'), edgecolor='black', linewidth=0.5,
                       label=f'{int(ratio * 100)} % labels')
                bottom += counts
            step = 5 if top <= 20 else 10 if top <= 50 else 20
            ticks = [1] + list(range(step, top + 1, step))
            ax.set_xticks(ticks + [top + 2.0], [str(t) for t in ticks] + [f'none\n(>{trials})'])
            ax.set_title(f'({next(panel)}) {size} vertices, n = {n}', fontsize=9)
            ax.set_xlabel('first isomorphic trial')
            if j == 0:
                ax.set_ylabel('graphs')
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))   # counts of graphs
    axes[0][-1].legend(fontsize=7, frameon=False)
    fig.tight_layout()
    _runner.save_png(fig, path)
    return path


def run(args: argparse.Namespace) -> int:
    """Run the experiment; write ``fig4.csv``, ``fig4.png`` and print a summary."""
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    check_ns(args.ns)
    sizes, per = run_counts(args, sizes=(25, 100), graphs=3,
                            full_graphs=FULL_GRAPHS_PER_CELL)
    if per < 1 or args.trials < 1:
        raise InputError('--graphs and --trials must be >= 1')
    tasks = [(size, d, ratio, i, graph_seed(args.seed, size, d, ratio, i), n, args.trials,
              args.max_trials)
             for size in sizes for d in args.densities
             for ratio in args.label_ratios for i in range(per) for n in args.ns]
    check_gram_listing([(t[0], t[1], t[2], t[4]) for t in tasks], args.ns)
    outputs = ('fig4.csv', 'fig4.png')
    out = _runner.prepare(args, outputs)
    rows = _runner.run_parallel(_task, tasks, n_jobs=args.jobs, backend=args.backend,
                                desc='fig4', progress=not args.no_progress)
    _runner.write_csv(out / 'fig4.csv', rows)
    plot(rows, out / 'fig4.png', args.trials)
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r['size'], r['n'])].append(r)
    print(f'{"size":>4} {"n":>2} {"graphs":>6} {"trial 1%":>8} {"mean first":>10} '
          f'{"none%":>6} {"mean s":>7}')
    for (size, n), rs in sorted(groups.items()):
        found = [int(r['first_isomorphic']) for r in rs if r['first_isomorphic'] != '']
        print(f'{size:>4} {n:>2} {len(rs):>6} {100 * found.count(1) / len(rs):8.1f} '
              f'{(np.mean(found) if found else float("nan")):10.2f} '
              f'{100 * (len(rs) - len(found)) / len(rs):6.1f} '
              f'{np.mean([r["seconds"] for r in rs]):7.2f}')
    _runner.print_written(out, outputs)
    return 0
