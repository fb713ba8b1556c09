"""Figure 3: share of SLS maps isomorphic to the environment, next to the exact ceiling.

For every environment graph (grid of ``size`` vertices, edge ``density``,
``label_ratio`` * size labels) and every n, the n-grams of the whole graph
(exhaustive exploration, section 4.3.1) are given to the SLS of Algorithm 1
with restarts; the smallest consistent map is compared with the graph up to a
label-preserving isomorphism. The *ceiling* is what any method that returns a
smallest n-consistent map can reach: the share of graphs whose smallest
consistent map is unique and isomorphic to the graph (decided by the exact SAT
solver; ``unknown`` when its time limit hits first, counted separately).

The ceiling is not an upper bound of the SLS rate: when several smallest
maps exist (so the graph is not identifiable) SLS may still return the
environment, so SLS can exceed it. ``gt_minimal`` (the environment is *a*
smallest map, ties allowed) is the bound for a method that always returns a
smallest map. Like :func:`~topomap_ros.core.exact.identifiable`, the exact
solve only considers connected maps with at most |V| vertices; an SLS map
may be disconnected (column ``sls_connected``), which is how SLS can miss an
identifiable graph with a map of the right size.

Counts. The paper shows "700 environment graphs" per chart; a chart is one
(n, density) pair with 4 sizes x 3 label ratios = 12 bars, so we read it as
700 graphs per chart spread evenly over the bars: ``--full`` uses
ceil(700 / 12) = 59 graphs per (size, density, label ratio) cell (708 per
chart) with all four sizes. The same graphs are mapped with every n (paired
comparison), as the figure's rows suggest.

Seeds. Graph ``i`` of a cell is ``grid_environment(size, density, ratio,
seed=s)`` with ``s`` derived from ``(--seed, size, density, ratio, i)`` (see
:func:`graph_seed`) and written to the CSV, so any row can be re-created; the
same graph seeds are used by fig4 and fig5.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros._cli_util import (MAX_GRAPHS, MAX_RESTARTS, Distinct, count_arg,
                                   count_upto, float_arg, int_arg, positive_arg)
from topomap_ros.core.errors import InputError
from topomap_ros.experiments import _runner

__all__ = ['DESCRIPTION', 'add_arguments', 'add_grid_arguments', 'check_ns', 'run_counts', 'run',
           'graph_seed', 'DENSITIES', 'LABEL_RATIOS', 'PAPER_SIZES', 'SIZE_ARG', 'RATIO_ARG',
           'NS_ARG', 'check_gram_listing']

DESCRIPTION = 'Fig. 3: % of SLS maps isomorphic to the environment vs. the exact ceiling'

DENSITIES = ('full', 'half', 'minimal')
LABEL_RATIOS = (0.5, 0.75, 1.0)
PAPER_SIZES = (25, 36, 49, 100)
DEFAULT_SIZES = (25, 36)
DEFAULT_GRAPHS = 10
GRAPHS_PER_CHART = 700

# Bar colours of the paper: white = unaliased, grey = 75 % labels, black = 50 % labels.
RATIO_COLOURS = {1.0: 'white', 0.75: '0.6', 0.5: 'black'}

#: --sizes and --label-ratios of fig3, fig4 and fig5: what grid_environment accepts,
#: checked when parsing, so that no worker fails after the progress bar started.
SIZE_ARG = int_arg(lambda v: 4 <= v <= 10_000 and math.isqrt(v) ** 2 == v,
                   'a square number in 4..10000 (side x side grid)')
#: --ns of fig3, fig4 and fig5: the mapper's range; past it fig5's counts overflow
#: a float and the grids' walks cannot be listed anyway.
NS_ARG = int_arg(lambda v: 1 <= v <= 99 and v % 2 == 1, 'an odd integer in 1..99')
RATIO_ARG = float_arg(lambda v: 0 < v <= 1, 'a number in (0, 1]')


def graph_seed(master: int, size: int, density: str, ratio: float, index: int) -> int:
    """Seed of graph ``index`` of a (size, density, ratio) cell, independent of other cells.

    Parameters
    ----------
    master : int
        The experiment's ``--seed``.
    size, density, ratio, index
        The cell and the graph's index in it.

    Returns
    -------
    int
        A 63-bit seed for :func:`~topomap_ros.core.environments.grid_environment`.
    """
    ss = np.random.SeedSequence([master, size, DENSITIES.index(density),
                                 int(round(ratio * 1000)), index])
    return int(ss.generate_state(2, dtype=np.uint64)[0] >> np.uint64(1))


def check_gram_listing(cells: Iterable[tuple[int, str, float, int]], ns: Iterable[int]
                       ) -> None:
    """Before any work: refuse a gram length whose grams an environment cannot list.

    The SLS lists the environment's distinct n-grams; past
    :data:`~topomap_ros.core.grams.MAX_WALKS` of them a worker would fail after the
    progress bar started. A full grid of the largest size bounds every cell; only when it
    does not pass are the cells' graphs themselves counted (:func:`count_grams`).

    Parameters
    ----------
    cells : iterable of (size, density, label ratio, graph seed)
        The environment graphs of the run.
    ns : iterable of int
        The gram lengths.

    Raises
    ------
    InputError
        Naming the first graph with too many grams and its n.
    """
    from topomap_ros.core.environments import grid_edges, grid_environment  # noqa: PLC0415
    from topomap_ros.core.grams import MAX_WALKS, count_grams, count_walks  # noqa: PLC0415
    cells = sorted(set(cells))
    if not cells:
        return
    n = max(ns)
    side = math.isqrt(max(c[0] for c in cells))
    full = nx.to_numpy_array(nx.Graph(grid_edges(side)), dtype=bool)
    if count_walks(full, n) <= MAX_WALKS:
        return
    for size, density, ratio, seed in cells:
        grams = count_grams(grid_environment(size, density, ratio, seed=seed), n)
        if grams > MAX_WALKS:
            raise InputError(f'--ns {n}: a {density} {size}-vertex grid with label ratio '
                             f'{ratio} has {grams:.3g} distinct {n}-grams, more than the '
                             f'{MAX_WALKS:.3g} the SLS can list; use a smaller n')


def _sub_seed(seed: int, *tags: int) -> int:
    return int(np.random.SeedSequence([seed, *tags]).generate_state(1)[0])


def add_grid_arguments(parser: argparse.ArgumentParser, *, ns: tuple[int, ...],
                       sizes_help: str) -> None:
    """``--sizes``, ``--densities``, ``--label-ratios``, ``--ns`` of fig3, fig4 and fig5.

    Each is a list whose repeats are dropped (:class:`~topomap_ros._cli_util.Distinct`).
    """
    # default None: run_counts tells a given --sizes from the default (--full)
    parser.add_argument('--sizes', type=SIZE_ARG, nargs='+', action=Distinct,
                        default=None, help=sizes_help)
    parser.add_argument('--densities', nargs='+', action=Distinct, choices=DENSITIES,
                        default=list(DENSITIES),
                        help='edge densities: full (every grid edge), half (half of them, '
                             'at least a spanning tree), minimal (a Hamiltonian path); all '
                             'three by default')
    parser.add_argument('--label-ratios', type=RATIO_ARG, nargs='+', action=Distinct,
                        default=list(LABEL_RATIOS), metavar='RATIO',
                        help='distinct labels per vertex, in (0, 1]; 1: no aliasing '
                             f'({" ".join(map(str, LABEL_RATIOS))})')
    parser.add_argument('--ns', type=NS_ARG, nargs='+', action=Distinct, default=list(ns),
                        help=f'gram lengths ({" ".join(map(str, ns))})')


def check_ns(ns: Iterable[Any]) -> None:
    """Refuse a gram length of ``--ns`` that is no odd integer >= 1 (InputError), as
    :func:`~topomap_ros.core.grams.check_n`: ``args`` made in Python skip the parser."""
    from topomap_ros.core.grams import check_n  # noqa: PLC0415
    for n in ns:
        check_n(n)


def run_counts(args: argparse.Namespace, *, sizes: tuple[int, ...], graphs: int,
               full_graphs: int, full_sizes: tuple[int, ...] | None = None
               ) -> tuple[list[int], int]:
    """(grid sizes, graphs per cell) of a fig3 / fig4 / fig5 run.

    ``--full`` is the paper's count of graphs per cell (and, with ``full_sizes``, its
    sizes); given with ``--graphs`` (or, then, ``--sizes``) it would silently override
    them, so the combination is refused. Otherwise ``--sizes`` and ``--graphs``, or the
    experiment's defaults ``sizes`` and ``graphs``.
    """
    if args.full:
        given = [flag for flag, value in (('--graphs', args.graphs),
                                          ('--sizes', args.sizes if full_sizes else None))
                 if value is not None]
        if given:
            raise InputError(f'--full runs the paper\'s counts; leave out {" and ".join(given)}')
        return sorted(set(full_sizes or args.sizes or sizes)), full_graphs
    return (sorted(set(args.sizes or sizes)),
            graphs if args.graphs is None else args.graphs)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment fig3``."""
    _runner.add_common_arguments(parser)
    parser.add_argument('--graphs', type=count_upto(MAX_GRAPHS), default=None,
                        help='environment graphs per (size, density, label ratio) cell '
                             f'(10, at most {MAX_GRAPHS})')
    add_grid_arguments(parser, ns=(3, 5),
                       sizes_help='grid sizes (default 25 36; the paper also uses 49 100)')
    parser.add_argument('--restarts', type=count_upto(MAX_RESTARTS), default=10,
                        help=f'SLS restarts per graph (10, at most {MAX_RESTARTS})')
    parser.add_argument('--max-trials', type=count_arg, default=None,
                        help='SLS merge trials per restart (default: automatic)')
    parser.add_argument('--exact-time-limit', type=positive_arg, default=10.0,
                        help='seconds per exact solve (10); beyond it the ceiling is "unknown"')
    parser.add_argument('--exact-max-size', type=int_arg(lambda v: v >= 0, 'an integer >= 0'),
                        default=100,
                        help='run the exact ceiling only for graphs of at most this many '
                             'vertices (100: all paper sizes); 0 disables it')
    parser.add_argument('--full', action='store_true',
                        help=f'paper counts: sizes {" ".join(map(str, PAPER_SIZES))} and '
                             f'ceil({GRAPHS_PER_CHART}/12) graphs per cell (not with --sizes, '
                             f'--graphs)')


def _counts(args: argparse.Namespace) -> tuple[list[int], int]:
    return run_counts(args, sizes=DEFAULT_SIZES, graphs=DEFAULT_GRAPHS,
                      full_graphs=math.ceil(GRAPHS_PER_CHART
                                            / (len(PAPER_SIZES) * len(LABEL_RATIOS))),
                      full_sizes=PAPER_SIZES)


def _task(size: int, density: str, ratio: float, index: int, seed: int, n: int,
          restarts: int, max_trials: int | None, exact_time_limit: float,
          do_exact: bool) -> dict[str, Any]:
    """One (graph, n): SLS map vs. ground truth, and the exact ceiling."""
    import networkx as nx  # noqa: PLC0415

    from topomap_ros.core.environments import grid_environment  # noqa: PLC0415
    from topomap_ros.core.grams import grams_of_graph  # noqa: PLC0415
    from topomap_ros.core.isomorphism import is_label_isomorphic  # noqa: PLC0415
    from topomap_ros.core.sls import induce_sls  # noqa: PLC0415

    G = grid_environment(size, density, ratio, seed=seed)
    gamma = grams_of_graph(G, n)
    t0 = time.perf_counter()
    res = induce_sls(gamma, n, restarts=restarts, max_trials=max_trials,
                     seed=_sub_seed(seed, n))
    sls_seconds = time.perf_counter() - t0
    gt = G.number_of_nodes()
    sls_vertices = res.graph.number_of_nodes() if res.success and res.graph is not None else None
    iso = bool(sls_vertices is not None and is_label_isomorphic(res.graph, G))
    row: dict[str, Any] = {
        'size': size, 'density': density, 'label_ratio': ratio, 'n': n, 'index': index,
        'seed': seed, 'gt_vertices': gt, 'gt_edges': G.number_of_edges(),
        'labels': len({lab for _, lab in G.nodes(data='label')}), 'grams': len(gamma),
        'sls_vertices': sls_vertices if sls_vertices is not None else '',
        'sls_isomorphic': int(iso),
        'sls_larger': int(sls_vertices is not None and sls_vertices > gt),
        'sls_smaller': int(sls_vertices is not None and sls_vertices < gt),
        'sls_failed': int(sls_vertices is None),
        'sls_connected': '' if sls_vertices is None else int(nx.is_connected(res.graph)),
        'exact_status': '', 'exact_size': '', 'exact_unique': '', 'identifiable': '',
        'gt_minimal': '', 'sls_at_minimum': '',
        'sls_seconds': round(sls_seconds, 4), 'exact_seconds': '',
    }
    if do_exact:
        from topomap_ros.core.exact import solve_exact  # noqa: PLC0415
        t0 = time.perf_counter()
        # As exact.identifiable: maps up to |V(G)| vertices (G itself is one), connected.
        ex = solve_exact(gamma, n, time_limit=exact_time_limit, check_unique=True,
                         max_vertices=gt, connected=True)
        row['exact_seconds'] = round(time.perf_counter() - t0, 4)
        row['exact_status'] = ex.status
        row['exact_size'] = ex.size if ex.size is not None else ''
        row['exact_unique'] = '' if ex.unique is None else int(bool(ex.unique))
        row['identifiable'] = _identifiable(ex, G, is_label_isomorphic)
        if ex.status == 'optimal' and ex.size is not None:
            row['gt_minimal'] = int(ex.size == gt)        # GT is *a* smallest map (ties ok)
            row['sls_at_minimum'] = '' if sls_vertices is None else int(sls_vertices == ex.size)
    return row


def _identifiable(ex: Any, G: Any, iso: Any) -> str | int:
    """1: the smallest consistent map is unique and isomorphic to G; 0: not; 'unknown'.

    Same decision as :func:`topomap_ros.core.exact.identifiable`, computed from
    the one solve that also gives the status and size for the CSV.
    """
    if ex.status != 'optimal' or ex.graph is None:
        return 'unknown'
    if ex.size is not None and ex.size < G.number_of_nodes():
        return 0                     # a smaller consistent map exists: GT is not minimal
    if not iso(ex.graph, G):
        return 0
    if ex.unique is None:
        return 'unknown'
    return int(bool(ex.unique))


def _tasks(args: argparse.Namespace) -> list[tuple]:
    sizes, per_cell = _counts(args)
    tasks = []
    for size in sizes:
        for density in args.densities:
            for ratio in args.label_ratios:
                for i in range(per_cell):
                    seed = graph_seed(args.seed, size, density, ratio, i)
                    for n in args.ns:
                        do_exact = args.exact_max_size > 0 and size <= args.exact_max_size
                        tasks.append((size, density, ratio, i, seed, n, args.restarts,
                                      args.max_trials, args.exact_time_limit, do_exact))
    return tasks


def _check_args(args: argparse.Namespace) -> None:
    check_ns(args.ns)
    sizes, graphs = _counts(args)
    if graphs < 1 or args.restarts < 1:
        raise InputError('--graphs and --restarts must be >= 1')
    for s in sizes:
        if s < 4 or math.isqrt(s) ** 2 != s:
            raise InputError(f'--sizes: {s} is not a square number >= 4 (side x side grid)')
    for r in args.label_ratios:
        if not 0 < r <= 1:
            raise InputError(f'--label-ratios: {r} is not in (0, 1]')


def _pct(rows: list[dict[str, Any]], key: str) -> float | str:
    vals = [int(r[key]) for r in rows if r[key] not in ('', None)]
    return 100.0 * sum(vals) / len(vals) if vals else ''


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per (n, density, size, label ratio): rates in percent.

    ``ceiling`` is the share of graphs proven identifiable, ``unknown`` the
    share whose exact solve hit the time limit (the true ceiling lies in
    [ceiling, ceiling + unknown]); both are empty when no exact run was made.
    ``gt_minimal`` is the share where the environment is *a* smallest map
    (possibly tied with others: an upper bound for any method returning a
    smallest map, since SLS can pick the environment among ties and so exceed
    ``ceiling``); ``sls_at_minimum`` the share where the SLS map has the
    proven minimum size; ``sls_disconnected`` the share of disconnected SLS maps.
    """
    cells: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        cells[(int(r['n']), r['density'], int(r['size']), float(r['label_ratio']))].append(r)
    out = []
    order = {d: i for i, d in enumerate(DENSITIES)}
    for (n, density, size, ratio), rs in sorted(cells.items(),
                                               key=lambda kv: (kv[0][0], order[kv[0][1]],
                                                               kv[0][2], -kv[0][3])):
        k = len(rs)
        exact = [r for r in rs if r['identifiable'] != '']
        s = {
            'n': n, 'density': density, 'size': size, 'label_ratio': ratio, 'graphs': k,
            'sls_isomorphic_pct': 100.0 * sum(int(r['sls_isomorphic']) for r in rs) / k,
            'sls_larger_pct': 100.0 * sum(int(r['sls_larger']) for r in rs) / k,
            'sls_failed_pct': 100.0 * sum(int(r['sls_failed']) for r in rs) / k,
            'exact_graphs': len(exact),
            'ceiling_pct': (100.0 * sum(r['identifiable'] in (1, '1') for r in exact)
                            / len(exact)) if exact else '',
            'unknown_pct': (100.0 * sum(r['identifiable'] == 'unknown' for r in exact)
                            / len(exact)) if exact else '',
            'gt_minimal_pct': _pct(rs, 'gt_minimal'),
            'sls_at_minimum_pct': _pct(rs, 'sls_at_minimum'),
            'sls_disconnected_pct': 100.0 * sum(r['sls_connected'] in (0, '0') for r in rs) / k,
            'sls_seconds_mean': float(np.mean([float(r['sls_seconds']) for r in rs])),
        }
        out.append(s)
    return out


def _format_summary(summary: list[dict[str, Any]]) -> str:
    head = (f'{"n":>2} {"density":8} {"size":>4} {"ratio":>5} {"graphs":>6} {"SLS iso%":>8} '
            f'{"ceiling%":>8} {"unknown%":>8} {"GTmin%":>6} {"SLSmin%":>7} {"larger%":>7} '
            f'{"discon%":>7} {"failed%":>7} {"SLS s":>6}')
    lines = [head, '-' * len(head)]

    def fmt(value: Any, width: int) -> str:
        return f'{value:{width}.1f}' if value != '' else f'{"-":>{width}}'

    for s in summary:
        lines.append(f'{s["n"]:>2} {s["density"]:8} {s["size"]:>4} {s["label_ratio"]:>5.2f} '
                     f'{s["graphs"]:>6} {s["sls_isomorphic_pct"]:8.1f} '
                     f'{fmt(s["ceiling_pct"], 8)} {fmt(s["unknown_pct"], 8)} '
                     f'{fmt(s["gt_minimal_pct"], 6)} {fmt(s["sls_at_minimum_pct"], 7)} '
                     f'{s["sls_larger_pct"]:7.1f} {s["sls_disconnected_pct"]:7.1f} '
                     f'{s["sls_failed_pct"]:7.1f} {s["sls_seconds_mean"]:6.2f}')
    return '\n'.join(lines)


def plot(summary: list[dict[str, Any]], path: Path) -> Path:
    """Paper-style grid of bar charts: rows n, columns densities, x sizes, bars label ratios.

    The exact ceiling is a red tick over each bar; a thin red line above it
    spans the 'unknown' share (where the true ceiling may lie); a blue
    triangle marks the share of graphs that are *a* smallest map (ties allowed).
    """
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.lines import Line2D  # noqa: PLC0415
    from matplotlib.patches import Patch  # noqa: PLC0415

    ns = sorted({s['n'] for s in summary})
    densities = [d for d in DENSITIES if any(s['density'] == d for s in summary)]
    sizes = sorted({s['size'] for s in summary})
    ratios = sorted({s['label_ratio'] for s in summary}, reverse=True)
    fig, axes = plt.subplots(len(ns), len(densities), squeeze=False, sharey=True,
                             figsize=(3.6 * len(densities), 2.9 * len(ns)))
    width = 0.8 / max(len(ratios), 1)
    by_key = {(s['n'], s['density'], s['size'], s['label_ratio']): s for s in summary}
    for i, n in enumerate(ns):
        for j, density in enumerate(densities):
            ax = axes[i][j]
            for k, ratio in enumerate(ratios):
                xs, ys = [], []
                for x, size in enumerate(sizes):
                    s = by_key.get((n, density, size, ratio))
                    if s is None:
                        continue
                    xpos = x + (k - (len(ratios) - 1) / 2) * width
                    xs.append(xpos)
                    ys.append(s['sls_isomorphic_pct'])
                    if s['ceiling_pct'] != '':
                        c, u = s['ceiling_pct'], s['unknown_pct']
                        ax.plot([xpos - width / 2, xpos + width / 2], [c, c], color='red', lw=2)
                        if u:
                            ax.plot([xpos, xpos], [c, c + u], color='red', lw=1)
                    if s['gt_minimal_pct'] != '':
                        ax.plot([xpos], [s['gt_minimal_pct']], marker='v', ms=4,
                                color='tab:blue', linestyle='none')
                ax.bar(xs, ys, width=width, color=RATIO_COLOURS.get(ratio, 'C0'),
                       edgecolor='black', linewidth=0.8)
            ax.set_xticks(range(len(sizes)), [str(s) for s in sizes])
            ax.set_ylim(0, 105)
            ax.set_title(f'{density} connected, n = {n}', fontsize=9)
            if j == 0:
                ax.set_ylabel('isomorphic maps [%]')
            if i == len(ns) - 1:
                ax.set_xlabel('vertices')
    handles = [Patch(facecolor=RATIO_COLOURS.get(r, 'C0'), edgecolor='black',
                     label=f'{int(r * 100)} % labels') for r in ratios]
    handles.append(Line2D([], [], color='red', lw=2, label='ceiling: unique smallest = GT'))
    handles.append(Line2D([], [], color='tab:blue', marker='v', linestyle='none', ms=4,
                          label='GT is a smallest map'))
    fig.legend(handles=handles, loc='lower center', ncol=len(handles), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    _runner.save_png(fig, path)
    return path


def run(args: argparse.Namespace) -> int:
    """Run the experiment; write ``fig3.csv``, ``fig3_summary.csv``, ``fig3.png``."""
    _check_args(args)
    tasks = _tasks(args)
    check_gram_listing([(t[0], t[1], t[2], t[4]) for t in tasks], args.ns)
    outputs = ('fig3.csv', 'fig3_summary.csv', 'fig3.png')
    out = _runner.prepare(args, outputs)
    rows = _runner.run_parallel(_task, tasks, n_jobs=args.jobs, backend=args.backend,
                                desc='fig3', progress=not args.no_progress)
    _runner.write_csv(out / 'fig3.csv', rows)
    summary = summarise(rows)
    _runner.write_csv(out / 'fig3_summary.csv', summary)
    plot(summary, out / 'fig3.png')
    print(_format_summary(summary))
    _runner.print_written(out, outputs)
    return 0
