"""What the particle filter's objective is up against: the true map vs merged and split maps.

For ``--traversals`` random Wean Hall traversals per kind the ground-truth assignment is
scored against wrong ones built from it:

``merge``
    two places that are never visited consecutively share one vertex (every pair);
``split-time``
    the later half of the visits of one place (of k visits, the last ``k - k // 2``,
    the middle one included when k is odd) go to a new vertex (every place with two or
    more visits) -- the filter's typical error when it misses a revisit;
``split-context``
    the visits of one place arriving from its lowest-numbered neighbour go to a new
    vertex.

Every map is scored with the paper's Hausdorff distance (Eqs. 11-12, Gamma = all n-grams
of the history, the replay mode) and with the log target of the filter under two
objectives: ``default`` (the filter's defaults: label + psi + random-walk term, plus the
unseen-gram term of the refinement for colour and fused fingerprints, no consistency
term) and ``paper`` (label + psi + Hausdorff term with ``--paper-sigma-c``, no walk or
unseen-gram term: the filter runs that objective without the refinement). A wrong
map "beats" the truth under a criterion if it scores at least as well (Hausdorff: is
at most as large). The summary also reports, per kind, how often a greedy local search
started *at the truth* leaves it for a non-isomorphic map (the truth is then not even a
local optimum of the objective: a model limit no search can overcome), and the share of
the graph's distinct n-grams (discrete look-alike labels) a traversal shows.

With ``--environment FILE`` the traversals are of that environment, by default of its
kind of recordings and ``discrete`` (its node labels, if they are strings or integers);
the gram share is then of its node labels (not reported without them).

Outputs: ``pf-tradeoff.csv`` (one row per traversal and candidate), ``pf-tradeoff.png``
(share of wrong maps that beat the truth, per kind, candidate type and criterion; the
Hausdorff distance of the truth vs the candidates), a summary on stdout and
``pf-tradeoff_summary.csv``.
"""

from __future__ import annotations

import argparse
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros._cli_util import Distinct, length_arg, odd_arg, plural, sigma_arg
from topomap_ros.core.errors import InputError
from topomap_ros.core.pf_oracle import visited_subgraph
from topomap_ros.experiments import _pf_common, _runner

__all__ = ['DESCRIPTION', 'add_arguments', 'run', 'candidates', 'score_traversal']

DESCRIPTION = 'PF objective trade-off: true map vs merged/split maps (Hausdorff, psi, walk)'


#: How many times the true map's walks the candidates may have (a split of the hub adds
#: about a third at n = 11); n = 13 is refused up front rather than failing mid-run.
SPLIT_HEADROOM = 2.0
KINDS = ('sonar_radius', 'rgb_hist_5x5x5', 'sonar_radius+rgb_hist_5x5x5', 'discrete')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment pf-tradeoff``."""
    _runner.add_common_arguments(parser)
    parser.add_argument('--traversals', type=length_arg, default=30,
                        help='traversals per kind (30)')
    parser.add_argument('--length', type=length_arg, default=100,
                        help='places per traversal (100; at least n)')
    parser.add_argument('--n', type=odd_arg, default=5, help='gram length n (odd; 5)')
    # no choices: with --environment the file's own kind (any, e.g. vector_2) is one
    parser.add_argument('--kinds', nargs='+', action=Distinct, metavar='KIND',
                        default=None, help=f'kinds to run: of {", ".join(KINDS)} (default '
                                           f'all); with --environment its kind and '
                                           f'discrete (default both)')
    parser.add_argument('--psi', type=_pf_common.PSI_ARG, default=None,
                        help='new-vertex prior in (0, 1] (per kind)')
    parser.add_argument('--sigma-l', type=sigma_arg, default=None,
                        help='relative label sigma')
    parser.add_argument('--paper-sigma-c', type=sigma_arg, default=0.2,
                        help="sigma_c of the paper's objective (0.2)")
    _pf_common.add_environment_argument(parser)


def _order(v: Any) -> tuple[bool, Any]:
    """Sort key of place ids (integers, then strings, as an environment file may mix)."""
    return isinstance(v, str), v


def candidates(walk: list[int], G: nx.Graph) -> list[tuple[str, str, list[int]]]:
    """Wrong assignments built from the truth: (type, description, assignment)."""
    out = []
    places = sorted(set(walk), key=_order)
    consecutive = {frozenset(e) for e in zip(walk[:-1], walk[1:])}
    for i, a in enumerate(places):
        for b in places[i + 1:]:
            if frozenset((a, b)) in consecutive:
                continue
            out.append(('merge', f'{a}+{b}', [a if p == b else p for p in walk]))
    new = 1 + max((p for p in places if isinstance(p, int)), default=-1)   # a fresh id
    for a in places:
        idx = [t for t, p in enumerate(walk) if p == a]
        if len(idx) >= 2:
            w = list(walk)
            for t in idx[len(idx) // 2:]:
                w[t] = new
            out.append(('split-time', f'{a}', w))
        nb = min(G.adj[a], key=_order) if G.degree(a) else None
        moved = [t for t in idx if t > 0 and walk[t - 1] == nb]
        if moved and len(moved) < len(idx):
            w = list(walk)
            for t in moved:
                w[t] = new
            out.append(('split-context', f'{a}', w))
    return out


def _history(kind: str, walk: list, X: np.ndarray | None, env: Any
             ) -> tuple[np.ndarray, Any]:
    if kind == _pf_common.DISCRETE:
        space = _pf_common.discrete_space(env)
        return space.encode([env.labels[p] for p in walk]), space
    return X, env.space


def score_traversal(kind: str, seed: int, length: int, n: int, psi: float | None,
                    sigma_l: float | None, sigma_c: float, environment: Any = None
                    ) -> dict[str, Any]:
    """Rows of one traversal (truth and candidates) plus its local-search check.

    ``environment``: a :class:`~topomap_ros.core.recorded.RecordedEnvironment` of
    ``kind`` (default Wean Hall's).
    """
    from topomap_ros.core.grams import grams_of_graph, grams_of_history  # noqa: PLC0415
    from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: PLC0415
    from topomap_ros.core.particle_filter import map_score, refine_assignment  # noqa: PLC0415

    env = _pf_common._environment(environment, kind)
    G = env.graph
    walk, X = _pf_common.traversal(kind, length, seed, env)
    X, space = _history(kind, walk, X, env)
    common = {} if psi is None else {'psi': psi}
    if sigma_l is not None:
        common['sigma_l'] = sigma_l
    default = dict(common)
    paper = dict(common, walk_weight=0.0, sigma_c=sigma_c, gram_weight=0.0)

    def score(a: list[int]) -> dict[str, float]:
        d = map_score(a, X, n, space=space, **default)
        p = map_score(a, X, n, space=space, **paper)
        return dict(n_vertices=d['n_vertices'], hausdorff=d['hausdorff'], label=d['label'],
                    prior=d['prior'], walk=d['walk'], grams=d['grams'],
                    score_default=d['log_score'],
                    score_paper=p['log_score'])
    truth = score(walk)
    rows = [dict(kind=kind, seed=seed, environment=env.name, candidate='truth', what='', **truth,
                 beats_hausdorff=False, beats_default=False, beats_paper=False)]
    for typ, what, a in candidates(walk, G):
        s = score(a)
        rows.append(dict(kind=kind, seed=seed, environment=env.name, candidate=typ, what=what,
                         **s,
                         beats_hausdorff=bool(s['hausdorff'] <= truth['hausdorff'] + 1e-12),
                         beats_default=bool(s['score_default'] >= truth['score_default'] - 1e-9),
                         beats_paper=bool(s['score_paper'] >= truth['score_paper'] - 1e-9)))
    a, _ = refine_assignment(walk, X, space=space, **common)
    M = nx.Graph()
    M.add_edges_from(zip(a[:-1], a[1:]))
    visited = visited_subgraph(G, walk)
    share = float('nan')            # of the discrete labels, if the environment has them
    if env.labels is not None:
        lab = nx.Graph()
        for v in G:
            lab.add_node(v, label=env.labels[v])
        lab.add_edges_from(G.edges)
        hist = [env.labels[p] for p in walk]
        share = len(grams_of_history(hist, n)) / len(grams_of_graph(lab, n))
    return dict(rows=rows, truth_local_optimum_iso=bool(structure_isomorphic(M, visited)),
                gram_share=share)


def plot(summary: list[dict[str, Any]], rows: list[dict[str, Any]], path,
         environment: str = 'Wean Hall') -> None:
    """Bars of beat rates per kind x candidate x criterion; truth's Hausdorff vs others.

    ``environment``: its name, in the title (as the other experiments' PNGs).
    """
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(1, 2, figsize=(13, 4.2))
    labels = [f"{s['kind'].replace('rgb_hist_5x5x5', 'colour').replace('sonar_radius', 'sonar')}"
              f"\n{s['candidate']}" for s in summary]
    x = np.arange(len(summary))
    w = 0.27
    for off, key, name in ((-w, 'beats_hausdorff', 'Hausdorff <= truth'),
                           (0, 'beats_paper', 'paper objective'),
                           (w, 'beats_default', 'default objective')):
        ax[0].bar(x + off, [s[key] for s in summary], w, label=name)
    ax[0].set_xticks(x, labels, rotation=60, ha='right', fontsize=7)
    ax[0].set_ylabel('share of wrong maps scoring >= truth')
    ax[0].set_ylim(0, 1.05)
    ax[0].legend(fontsize=8)
    kinds = list(dict.fromkeys(r['kind'] for r in rows))
    for k in kinds:
        t = {r['seed']: r['hausdorff'] for r in rows if r['kind'] == k and r['candidate'] == 'truth'}
        d = [r['hausdorff'] - t[r['seed']] for r in rows
             if r['kind'] == k and r['candidate'] == 'merge' and np.isfinite(r['hausdorff'])]
        ax[1].hist(d, bins=_pf_common.hist_bins(d, 30), histtype='step', label=k)
    ax[1].axvline(0, color='k', lw=0.8)
    ax[1].set_xlabel('Hausdorff(merged map) - Hausdorff(true map)')
    ax[1].set_ylabel('merged maps')
    ax[1].legend(fontsize=7)
    fig.suptitle(f'wrong maps against the truth ({environment})', fontsize=10)
    fig.tight_layout()
    _runner.save_png(fig, path)


def run(args: argparse.Namespace) -> int:
    """Run the trade-off study; returns the exit code."""
    source = _pf_common.read_source(args.environment)
    kinds = (args.kinds if args.kinds is not None else list(KINDS) if source is None
             else _pf_common.available_kinds(source))
    if source is None and (bad := [k for k in kinds if k not in KINDS]):
        raise InputError(f'--kinds: unknown kind {bad[0]!r} (choose from '
                         f'{", ".join(KINDS)}, or give an --environment file of it)')
    envs = _pf_common.environments(source, kinds, '--kinds', option='--kinds')
    env = envs[kinds[0]]
    # the split candidates have more walks than the truth, and the paper's objective
    # needs every candidate's Hausdorff distance
    _pf_common.check_gram_length(args.length, args.n, headroom=SPLIT_HEADROOM,
                                 environment=env)
    outputs = ('pf-tradeoff.csv', 'pf-tradeoff_summary.csv', 'pf-tradeoff.png')
    out = _runner.prepare(args, outputs)
    tasks = [(kind, s, args.length, args.n, args.psi, args.sigma_l, args.paper_sigma_c,
              envs[kind])
             for kind in kinds for s in _pf_common.seeds(args.seed, args.traversals)]
    res = _runner.run_parallel(score_traversal, tasks, n_jobs=args.jobs, backend=args.backend,
                               desc='pf-tradeoff', progress=not args.no_progress)
    rows = [r for x in res for r in x['rows']]
    _runner.write_csv(out / 'pf-tradeoff.csv', rows)
    summary = []
    for kind in kinds:
        for cand in ('merge', 'split-time', 'split-context'):
            sel = [r for r in rows if r['kind'] == kind and r['candidate'] == cand]
            if not sel:
                continue
            summary.append(dict(kind=kind, environment=env.name, candidate=cand, maps=len(sel),
                                beats_hausdorff=float(np.mean([r['beats_hausdorff'] for r in sel])),
                                beats_paper=float(np.mean([r['beats_paper'] for r in sel])),
                                beats_default=float(np.mean([r['beats_default'] for r in sel])),
                                traversals_any_beats_default=len({r['seed'] for r in sel
                                                                 if r['beats_default']})))
    _runner.write_csv(out / 'pf-tradeoff_summary.csv', summary)
    plot(summary, rows, out / 'pf-tradeoff.png', env.name)
    where = f' ({env.name})' if source is not None else ''
    for s in summary:
        line = (f"{s['kind']}{where} {s['candidate']}: {plural(s['maps'], 'map')}; "
                f"scoring >= truth: "
                f"Hausdorff {s['beats_hausdorff']:.2f}, paper objective {s['beats_paper']:.2f}, "
                f"default objective {s['beats_default']:.2f} (in "
                f"{s['traversals_any_beats_default']} of "
                f"{plural(args.traversals, 'traversal')})")
        print(line)  # noqa: T201 (experiment output)
    for kind in kinds:
        sel = [x for x, t in zip(res, tasks) if t[0] == kind]
        truths = [r for r in rows if r['kind'] == kind and r['candidate'] == 'truth']
        share = np.mean([x['gram_share'] for x in sel])
        line = (f'{kind}{where}: local search from the truth stays isomorphic in '
                f"{sum(x['truth_local_optimum_iso'] for x in sel)}/"
                f"{plural(len(sel), 'traversal')}; "
                f"true map's Hausdorff {np.mean([r['hausdorff'] for r in truths]):.3f} "
                f'(mean)' + (f'; a traversal shows {share:.0%} of the distinct '
                             f'{"look-alike-" if source is None else "node-"}label '
                             f'{args.n}-grams' if np.isfinite(share) else ''))
        print(line)  # noqa: T201
    _runner.print_written(out, outputs)
    return 0
