"""Figure 5: mean number of distinct n-grams |Grams(G, n)| of the environment graphs.

For n = 3, 5, 7, 9, 11 and every (size, density, label ratio) series the mean
of ``count_grams(G, n)`` over the series' graphs (the same graphs as fig3 for
the same ``--seed``, see :func:`topomap_ros.experiments.fig3.graph_seed`).
``count_grams`` counts distinct label sequences without enumerating every walk,
so n = 11 on 100-vertex graphs is cheap. The plot has a logarithmic y axis, as
in the paper; one panel per density, colour = size, line style = label ratio.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from topomap_ros._cli_util import MAX_GRAPHS, count_upto
from topomap_ros.experiments import _runner
from topomap_ros.experiments.fig3 import (DENSITIES, PAPER_SIZES, add_grid_arguments, check_ns,
                                          graph_seed, run_counts)

__all__ = ['DESCRIPTION', 'add_arguments', 'run', 'summarise']

DESCRIPTION = 'Fig. 5: mean |Grams(G, n)| for n = 3..11 (log scale)'

LINESTYLES = {1.0: '-', 0.75: '--', 0.5: ':'}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment fig5``."""
    _runner.add_common_arguments(parser)
    parser.add_argument('--graphs', type=count_upto(MAX_GRAPHS), default=None,
                        help=f'graphs per (size, density, label ratio) series (5, at most '
                             f'{MAX_GRAPHS})')
    add_grid_arguments(parser, ns=(3, 5, 7, 9, 11),
                       sizes_help='grid sizes (25 36 49 100)')
    parser.add_argument('--full', action='store_true',
                        help='the fig3 --full count: ceil(700/12) graphs per series, sizes '
                             '25 36 49 100 (not with --sizes, --graphs)')


def _task(size: int, density: str, ratio: float, index: int, seed: int,
          ns: tuple[int, ...]) -> list[dict[str, Any]]:
    from topomap_ros.core.environments import grid_environment  # noqa: PLC0415
    from topomap_ros.core.grams import count_grams  # noqa: PLC0415

    G = grid_environment(size, density, ratio, seed=seed)
    rows = []
    for n in ns:
        t0 = time.perf_counter()
        count = count_grams(G, n)
        rows.append({'size': size, 'density': density, 'label_ratio': ratio, 'index': index,
                     'seed': seed, 'n': n, 'edges': G.number_of_edges(),
                     'labels': len({lab for _, lab in G.nodes(data='label')}),
                     'grams': int(count), 'seconds': round(time.perf_counter() - t0, 4)})
    return rows


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean and standard deviation of the gram count per (size, density, ratio, n)."""
    series: dict[tuple, list[int]] = defaultdict(list)
    for r in rows:
        series[(int(r['size']), r['density'], float(r['label_ratio']), int(r['n']))].append(
            int(r['grams']))
    order = {d: i for i, d in enumerate(DENSITIES)}
    return [{'size': size, 'density': d, 'label_ratio': ratio, 'n': n, 'graphs': len(v),
             'mean_grams': float(np.mean(v)), 'std_grams': float(np.std(v))}
            for (size, d, ratio, n), v in sorted(series.items(), key=lambda kv: (
                order[kv[0][1]], kv[0][0], -kv[0][2], kv[0][3]))]


def plot(summary: list[dict[str, Any]], path: Path) -> Path:
    """One panel per density: mean |Grams| against n, log y."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415

    densities = [d for d in DENSITIES if any(s['density'] == d for s in summary)]
    sizes = sorted({s['size'] for s in summary})
    colours = {size: f'C{i}' for i, size in enumerate(sizes)}
    fig, axes = plt.subplots(1, len(densities), squeeze=False, sharey=True,
                             figsize=(4.0 * len(densities), 3.4))
    for j, density in enumerate(densities):
        ax = axes[0][j]
        lines: dict[tuple, list[tuple[int, float]]] = defaultdict(list)
        for s in summary:
            if s['density'] == density:
                lines[(s['size'], s['label_ratio'])].append((s['n'], s['mean_grams']))
        for (size, ratio), pts in sorted(lines.items()):
            pts.sort()
            ax.plot([p[0] for p in pts], [max(p[1], 1) for p in pts], marker='o', ms=3,
                    color=colours[size], linestyle=LINESTYLES.get(ratio, '-.'),
                    label=f'{size} v, {int(ratio * 100)} % labels')
        ax.set_yscale('log')
        ax.set_xlabel('n')
        ax.set_title(f'{density} connected', fontsize=9)
        ax.set_xticks(sorted({s['n'] for s in summary}))
        if j == 0:
            ax.set_ylabel('mean |Grams(G, n)|')
    from matplotlib.lines import Line2D  # noqa: PLC0415
    ratios = sorted({s['label_ratio'] for s in summary}, reverse=True)
    handles = [Line2D([], [], color=colours[size], label=f'{size} vertices') for size in sizes]
    handles += [Line2D([], [], color='black', linestyle=LINESTYLES.get(r, '-.'),
                       label=f'{int(r * 100)} % labels') for r in ratios]
    axes[0][0].legend(handles=handles, fontsize=7, frameon=False, loc='upper left')
    fig.tight_layout()
    _runner.save_png(fig, path)
    return path


def run(args: argparse.Namespace) -> int:
    """Run the experiment; write ``fig5.csv``, ``fig5_summary.csv``, ``fig5.png``."""
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    check_ns(args.ns)
    sizes, per = run_counts(args, sizes=PAPER_SIZES, graphs=5,
                            full_graphs=math.ceil(700 / 12), full_sizes=PAPER_SIZES)
    if per < 1:
        raise InputError('--graphs must be >= 1')
    ns = tuple(sorted(set(args.ns)))
    tasks = [(size, d, ratio, i, graph_seed(args.seed, size, d, ratio, i), ns)
             for size in sizes for d in args.densities for ratio in args.label_ratios
             for i in range(per)]
    outputs = ('fig5.csv', 'fig5_summary.csv', 'fig5.png')
    out = _runner.prepare(args, outputs)
    chunks = _runner.run_parallel(_task, tasks, n_jobs=args.jobs, backend=args.backend,
                                  desc='fig5', progress=not args.no_progress)
    rows = [r for chunk in chunks for r in chunk]
    _runner.write_csv(out / 'fig5.csv', rows)
    summary = summarise(rows)
    _runner.write_csv(out / 'fig5_summary.csv', summary)
    plot(summary, out / 'fig5.png')
    print(f'{"density":8} {"size":>4} {"ratio":>5} ' + ' '.join(f'{"n=" + str(n):>10}'
                                                             for n in ns))
    table: dict[tuple, dict[int, float]] = defaultdict(dict)
    for s in summary:
        table[(s['density'], s['size'], s['label_ratio'])][s['n']] = s['mean_grams']
    for (d, size, ratio), vals in table.items():
        print(f'{d:8} {size:>4} {ratio:>5.2f} ' + ' '.join(f'{vals.get(n, float("nan")):10.4g}'
                                                         for n in ns))
    _runner.print_written(out, outputs)
    return 0
