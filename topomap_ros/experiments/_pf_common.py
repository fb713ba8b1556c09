"""Shared code of the particle-filter experiments (fig7, fig10, pf-ablations, pf-tradeoff).

One *traversal task* is a random walk of ``--length`` places on the ground-truth graph of
an environment (:class:`~topomap_ros.core.recorded.RecordedEnvironment`: the embedded
Wean Hall database, or an environment file given with ``--environment``) from a random
start, a fingerprint history sampled from its recordings (one random recording per
visit, section 5.2.2), the particle filter on it, and the oracle
(:mod:`topomap_ros.core.pf_oracle`) on the same history. A row reports:

``environment``, ``places``
    the environment's name (``Wean Hall`` or the file name) and number of places;

``n_vertices``, ``hausdorff``
    size and Hausdorff consistency (Eqs. 11-12) of the induced map (Figs. 7 and 10);
``isomorphic``
    the map's structure is isomorphic to the part of the ground truth the traversal
    visited (the subgraph of visited places and traversed corridors);
``visited_all``
    the traversal visited every place and every corridor (then that part is the whole
    graph);
``partition_accuracy``
    share of steps assigned to the right place under the best vertex-place matching
    (Hungarian algorithm on the contingency table);
``oracle_accuracy``, ``oracle_perfect``, ``oracle_isomorphic``
    the same for the oracle's Viterbi decoding with the true graph and a noise model
    fitted to the environment's recordings
    (``oracle_perfect``: every step decoded right). The oracle's decoded map is
    isomorphic far more often than its decoding is perfect, because Viterbi only moves
    along true edges: a wrongly decoded step lands on a true neighbour;
``log_score``, ``true_log_score``, ``found_ge_true``
    the filter's log target of its map and of the ground-truth assignment: if the
    filter's map scores at least as high as the truth, a non-isomorphic result is a
    failure of the model (the objective prefers a wrong map), otherwise of the search.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Hashable, Iterable, Sequence
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros._cli_util import (float_arg, integer_arg, length_arg, odd_arg, particles_arg,
                                   positive_arg, sigma_arg, weight_arg, whiten_arg)
from topomap_ros.core.bounds import MAX_WHITEN_ROUNDS
from topomap_ros.core.errors import InputError
from topomap_ros.core.pf_oracle import visited_subgraph

__all__ = ['add_pf_arguments', 'add_environment_argument', 'read_source', 'environments',
           'available_kinds', 'check_gram_length',
           'pf_params', 'traversal', 'run_traversal', 'summarise', 'plot_histograms',
           'map_of_assignment', 'seeds', 'discrete_space', 'hist_bins',
           'PSI_ARG']

#: The kind of the label-noise-free sanity run: the environment's discrete labels
#: (Wean Hall: its colour look-alike groups) as one-hot fingerprints.
DISCRETE = 'discrete'

#: The filter's new-vertex prior is a probability.
PSI_ARG = float_arg(lambda v: 0 < v <= 1, 'a number in (0, 1]')


def add_pf_arguments(parser: argparse.ArgumentParser, *, traversals: int = 200,
                     gram_length: bool = True) -> None:
    """Flags shared by the particle-filter experiments (``--n`` only with ``gram_length``)."""
    parser.add_argument('--traversals', type=length_arg, default=traversals,
                        help=f'number of random traversals ({traversals})')
    parser.add_argument('--length', type=length_arg, default=100,
                        help='places per traversal (100; at least n)')
    parser.add_argument('--particles', type=particles_arg, default=10, help='particles N (10)')
    if gram_length:
        parser.add_argument('--n', type=odd_arg, default=5, help='gram length n (odd; 5)')
    parser.add_argument('--mode', choices=('replay', 'online'), default='replay',
                        help="'replay' (the paper's) or 'online'")
    parser.add_argument('--psi', type=PSI_ARG, default=None,
                        help='new-vertex prior in (0, 1] (per kind)')
    parser.add_argument('--sigma-l', type=sigma_arg, default=None,
                        help='label sigma, relative to the typical within-place spread')
    parser.add_argument('--sigma-c', type=sigma_arg, default=None,
                        help='consistency sigma, in the units of the gram distance '
                             '(default: Hausdorff term off, see docs)')
    parser.add_argument('--walk-weight', type=weight_arg, default=None,
                        help='weight of the random-walk term (0 = paper Eq. 9)')
    parser.add_argument('--edge-cost', type=weight_arg, default=None,
                        help='log-prior cost of every map edge in nats (per kind)')
    parser.add_argument('--gram-weight', type=weight_arg, default=None,
                        help='weight of the unseen-gram term of the refinement in nats '
                             '(per kind; 0 = off)')
    parser.add_argument('--temperature', type=positive_arg, default=None,
                        help='resampling temperature (weights ** (1 / T)); 1 = none')
    parser.add_argument('--resampling', choices=('optimal', 'systematic'), default='optimal',
                        help="optimal (Fearnhead & Clifford's, the default) or textbook "
                             'systematic resampling')
    parser.add_argument('--no-refine', action='store_true',
                        help='return the best particle without the final local search '
                             '(always off when --sigma-c is given)')
    parser.add_argument('--passes', type=integer_arg, choices=(1, 2), default=1,
                        help='2: also run the filter on the reversed history and refine '
                             'from both')
    parser.add_argument('--no-deep-search', action='store_true',
                        help='refine without the look-ahead splits and merges (they run '
                             'only with the unseen-gram term)')
    parser.add_argument('--whiten-labels', type=whiten_arg, default=None, metavar='ROUNDS',
                        help='rounds of the hard-EM label metric after the refinement '
                             '(the labels whitened by the map\'s within-vertex covariance; '
                             f'0-{MAX_WHITEN_ROUNDS}, 0 = off; default per kind: 1 for '
                             'the colour and fused kinds, else 0)')
    parser.add_argument('--cluster-starts', action='store_true',
                        help='also refine from Ward clusterings of the labels')
    parser.add_argument('--prune', type=positive_arg, default=None,
                        help='pruning bound in nats for the consistency evaluation')


def add_environment_argument(parser: argparse.ArgumentParser) -> None:
    """``--environment FILE``: an environment file instead of the embedded Wean Hall."""
    parser.add_argument('--environment', metavar='FILE', default=None,
                        help='environment file: a ground-truth map JSON with "kind" and '
                             '"recordings" per place (README, "File formats"); default '
                             'the embedded Wean Hall database')


def read_source(path: str | None) -> Any:
    """``--environment``: the environment file read and checked, or None (Wean Hall).

    Raises
    ------
    InputError
        A bad file (:func:`~topomap_ros.core.recorded.read_environment`).
    """
    from topomap_ros.core.recorded import read_environment  # noqa: PLC0415
    return None if path is None else read_environment(path)


def environments(source: Any, kinds: Iterable[str], what: str = '', *,
                 option: str = '') -> dict[str, Any]:
    """The environment of every kind an experiment runs, checked before any work.

    Parameters
    ----------
    source : RecordedEnvironment or None
        An environment file's (:func:`read_source`), or None for the embedded Wean
        Hall database (:func:`~topomap_ros.core.wean_hall.environment`).
    kinds : iterable of str
        Fingerprint kinds, or :data:`DISCRETE` (the environment's discrete labels).
    what : str
        Who asks for a kind (``'variant fused'``), for the error message.
    option : str
        The option the kinds came from (``'--kinds'``): a kind the file does not record
        is then refused with what to pass to it instead.

    Returns
    -------
    dict
        Kind -> :class:`~topomap_ros.core.recorded.RecordedEnvironment`.

    Raises
    ------
    InputError
        A kind other than the file's, or :data:`DISCRETE` on a file whose node labels
        are not all strings or integers.
    """
    from topomap_ros.core import wean_hall  # noqa: PLC0415
    kinds = list(kinds)
    if source is None:
        return {k: wean_hall.environment('sonar_radius' if k == DISCRETE else k)
                for k in kinds}
    who = f'{what} needs' if what else 'needs'
    for k in kinds:
        if k == DISCRETE and source.labels is None:
            raise InputError(f'--environment {source.name}: {who} discrete labels, and its '
                             f'node labels are not all strings or integers')
        if k != DISCRETE and k != source.kind and option:
            raise InputError(f'--environment {source.name} has {source.kind} recordings, '
                             f'not {k}: use {option} {source.kind}')
        if k != DISCRETE and k != source.kind:
            raise InputError(f'--environment {source.name} has {source.kind} recordings; '
                             f'{who} {k}')
    return {k: source for k in kinds}


def available_kinds(env: Any) -> list[str]:
    """The kinds an environment can run: its recordings', and discrete if it has labels."""
    return [env.kind] + ([DISCRETE] if env.labels is not None else [])


def discrete_space(env: Any) -> Any:
    """The one-hot space of an environment's discrete labels (in a fixed order)."""
    from topomap_ros.core.particle_filter import DiscreteSpace  # noqa: PLC0415
    return DiscreteSpace(sorted(set(env.labels.values()),
                                key=lambda x: (isinstance(x, str), x)))


def check_gram_length(length: int, n: int, headroom: float = 1.0,
                      environment: Any = None) -> None:
    """Before any work: n must fit the traversals and the consistency check.

    A traversal shorter than n has no n-gram to fit; past
    :data:`~topomap_ros.core.grams.MAX_WALKS` walks of n vertices of the environment's
    graph (default Wean Hall) the true map's Hausdorff distance cannot be computed, and
    every traversal would fail after the progress bar started. ``headroom`` > 1 asks for
    that many times the true map's walks (for maps that must be scored, such as splits
    of the truth); an induced map past the limit only loses its Hausdorff distance (NaN,
    ``too_many_walks``).
    """
    from topomap_ros.core.grams import MAX_WALKS, count_walks  # noqa: PLC0415
    if length < n:
        raise InputError(f'--length {length} is shorter than the gram length n = {n}')
    env = _environment(environment, 'sonar_radius')
    walks = count_walks(nx.to_numpy_array(env.graph, dtype=bool), n)
    if walks * headroom > MAX_WALKS:
        room = f' (times {headroom:g} for its split maps)' if headroom != 1 else ''
        count = f'{walks:.3g}' if math.isfinite(walks) else 'over 1e308'
        raise InputError(f'n = {n}: the {env.name} graph has {count} walks of {n} '
                         f'vertices{room}, more than the {MAX_WALKS:.3g} the consistency '
                         f'check can list; use a smaller n')


def pf_params(args: argparse.Namespace) -> dict[str, Any]:
    """Filter keyword arguments from parsed flags (None = per-kind default)."""
    # a map with too many walks of n vertices gets no Hausdorff distance (NaN in its row)
    # instead of ending the experiment after its progress bar started
    out = dict(particles=args.particles, mode=args.mode, resampling=args.resampling,
               too_many_walks='nan')
    if args.no_refine:
        out['refine'] = False
    if args.passes != 1:
        out['passes'] = args.passes
    if getattr(args, 'no_deep_search', False):
        out['deep_search'] = False
    if getattr(args, 'whiten_labels', None) is not None:   # unset: the kind's default
        out['whiten_labels'] = args.whiten_labels
    if getattr(args, 'cluster_starts', False):
        out['cluster_starts'] = True
    for key in ('psi', 'sigma_l', 'sigma_c', 'walk_weight', 'edge_cost', 'prune',
                'temperature', 'gram_weight'):
        val = getattr(args, key)
        if val is not None:
            out[key] = val
    return out


def seeds(master: int, k: int) -> list[int]:
    """k independent integer seeds derived from a master seed."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(master).spawn(k)]


def _environment(environment: Any, kind: str) -> Any:
    """``environment``, or the Wean Hall one of ``kind`` for None."""
    return environment if environment is not None else environments(None, [kind])[kind]


def traversal(kind: str, length: int, seed: int, environment: Any = None
              ) -> tuple[list, np.ndarray | None]:
    """A random traversal and its sampled fingerprints (None for the discrete kind).

    ``environment`` is a :class:`~topomap_ros.core.recorded.RecordedEnvironment` of
    ``kind`` (default: Wean Hall's).
    """
    from topomap_ros.core.environments import random_traversal  # noqa: PLC0415
    env = _environment(environment, kind)
    rng = np.random.default_rng(seed)
    walk = random_traversal(env.graph, length, seed=rng)
    if kind == DISCRETE:
        return walk, None
    return walk, env.sample(walk, seed=rng)


def map_of_assignment(assignment: Sequence[Hashable]) -> nx.Graph:
    """The map a step assignment traces: its vertices and the moves between them."""
    M = nx.Graph()
    M.add_nodes_from(assignment)
    M.add_edges_from((a, b) for a, b in zip(assignment[:-1], assignment[1:]) if a != b)
    return M


def run_traversal(kind: str, seed: int, length: int, n: int, params: dict[str, Any],
                  variant: str = '', environment: Any = None) -> dict[str, Any]:
    """One traversal through the particle filter and the oracle; one CSV row.

    ``environment`` as for :func:`traversal` (default: Wean Hall's of ``kind``).
    """
    from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: PLC0415
    from topomap_ros.core.particle_filter import (  # noqa: PLC0415
        induce_pf, label_scales, map_score)
    from topomap_ros.core.pf_oracle import (  # noqa: PLC0415
        fit_emissions, partition_accuracy, viterbi)

    env = _environment(environment, kind)
    G = env.graph
    walk, X = traversal(kind, length, seed, env)
    if kind == DISCRETE:
        labels = [env.labels[p] for p in walk]
        space = discrete_space(env)
        X = space.encode(labels)
    else:
        space = env.space
    p = dict(params)
    mode = p.pop('mode', 'replay')
    particles = p.pop('particles', 10)
    t0 = time.perf_counter()
    res = induce_pf(X, n, mode=mode, particles=particles, seed=seed, space=space, **p)
    seconds = time.perf_counter() - t0
    truth = visited_subgraph(G, walk)
    score_kw = {k: v for k, v in p.items()
                if k in ('psi', 'sigma_l', 'sigma_c', 'walk_weight', 'edge_cost',
                         'gram_weight', 'too_many_walks')}
    if p.get('refine') is False or p.get('sigma_c') is not None:
        score_kw['gram_weight'] = 0.0  # only the refinement uses the unseen-gram term
    true_score = map_score(walk, X, n, space=space, mode=mode, **score_kw)['log_score']
    # oracle: true graph, noise model fitted to the recordings
    if kind == DISCRETE:
        E = np.where(np.array([[env.labels[q] == lab for q in G.nodes]
                               for lab in labels]), 0.0, -np.inf)
        path = viterbi(G, E, list(G.nodes))
    else:
        em = fit_emissions(env.database(), scales=label_scales(space))
        path = viterbi(G, em.log_density(X), em.places)
    oracle_accuracy = partition_accuracy(walk, path)
    return dict(
        variant=variant or kind, kind=kind, seed=seed, length=length, n=n,
        environment=env.name, places=G.number_of_nodes(),
        start=walk[0], visited_places=truth.number_of_nodes(),
        visited_edges=truth.number_of_edges(),
        visited_all=bool(truth.number_of_nodes() == G.number_of_nodes()
                         and truth.number_of_edges() == G.number_of_edges()),
        n_vertices=res.graph.number_of_nodes(), n_edges=res.graph.number_of_edges(),
        isomorphic=bool(structure_isomorphic(res.graph, truth)),
        hausdorff=res.consistency,
        partition_accuracy=partition_accuracy(walk, res.assignment),
        oracle_accuracy=oracle_accuracy,
        oracle_perfect=bool(oracle_accuracy == 1.0),
        oracle_isomorphic=bool(structure_isomorphic(map_of_assignment(path), truth)),
        log_score=res.log_score, true_log_score=true_score,
        found_ge_true=bool(res.log_score >= true_score - 1e-6),
        seconds=seconds)


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Counts and means of a set of rows (one variant)."""
    k = len(rows)
    if not k:
        return {}
    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in rows]))
    iso = sum(r['isomorphic'] for r in rows)
    hd = np.array([r['hausdorff'] for r in rows], float)
    return dict(traversals=k, isomorphic=iso, iso_rate=iso / k,
                visited_all=sum(r['visited_all'] for r in rows),
                iso_among_visited_all=sum(r['isomorphic'] for r in rows if r['visited_all']),
                places=rows[0]['places'],
                as_many_vertices_as_places=sum(r['n_vertices'] == r['places'] for r in rows),
                mean_vertices=mean('n_vertices'),
                mean_hausdorff=float(np.nanmean(hd)) if np.isfinite(hd).any() else math.nan,
                hausdorff_unavailable=int(np.isnan(hd).sum()),
                partition_accuracy=mean('partition_accuracy'),
                oracle_accuracy=mean('oracle_accuracy'),
                oracle_isomorphic=sum(r['oracle_isomorphic'] for r in rows),
                oracle_perfect=sum(r['oracle_perfect'] for r in rows),
                found_ge_true=sum(r['found_ge_true'] for r in rows),
                mean_seconds=mean('seconds'))


def hist_bins(values: Any, bins: int) -> Any:
    """``bins`` equal bins over ``values``, as a histogram takes them; values that differ only
    in round-off (the same Hausdorff distance computed along other walks, 1 - 1e-16 and 1)
    get the bins of equal values (width 1 around them), where numpy refuses the range."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return bins
    lo, hi = float(x.min()), float(x.max())
    if (hi - lo) / bins <= 4 * np.spacing(max(abs(lo), abs(hi))):
        mid = lo + (hi - lo) / 2
        return np.linspace(mid - 0.5, mid + 0.5, bins + 1)
    return bins


def format_summary(name: str, s: dict[str, Any]) -> str:
    """One human-readable line."""
    return (f"{name}: isomorphic {s['isomorphic']}/{s['traversals']} "
            f"(oracle: every step right {s['oracle_perfect']}, map isomorphic "
            f"{s['oracle_isomorphic']}), "
            f"{s['places']} vertices {s['as_many_vertices_as_places']}, "
            f"visited all {s['visited_all']} "
            f"(of those isomorphic {s['iso_among_visited_all']}), "
            f"partition accuracy {s['partition_accuracy']:.3f} "
            f"(oracle {s['oracle_accuracy']:.3f}), map score >= truth's "
            f"{s['found_ge_true']}, mean Hausdorff {s['mean_hausdorff']:.3f}"
            + (f" (not computed for {s['hausdorff_unavailable']}: more walks of n vertices "
               f"than can be listed)" if s.get('hausdorff_unavailable') else '') + ", "
            f"{s['mean_seconds']:.2f} s/traversal")


def plot_histograms(rows: Sequence[dict[str, Any]], path: Path, title: str,
                    unit: str = '') -> None:
    """Figs. 7/10: histograms of the number of vertices and of the Hausdorff distance."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415

    s = summarise(rows)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    nv = np.array([r['n_vertices'] for r in rows])
    bins = np.arange(nv.min() - 0.5, nv.max() + 1.5)
    ax[0].hist(nv, bins=bins, color='0.4', edgecolor='k')
    ax[0].axvline(s['places'], color='tab:red', ls='--', lw=1, label=f"places ({s['places']})")
    ax[0].set_xlabel('number of vertices')
    ax[0].set_ylabel('maps')
    ax[0].set_title('(a) number of vertices of the induced maps')
    ax[0].legend()
    hd = np.array([r['hausdorff'] for r in rows], float)
    ax[1].hist(hd[np.isfinite(hd)], bins=hist_bins(hd[np.isfinite(hd)], 20), color='0.4',
               edgecolor='k')
    ax[1].set_xlabel(f'Hausdorff distance{unit}')
    ax[1].set_ylabel('maps')
    for a in ax:       # counts of maps (and vertex numbers): whole ticks on small runs
        a.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax[0].xaxis.set_major_locator(MaxNLocator(integer=True))
    missing = int(np.isnan(hd).sum())
    # as the summary line: else an empty panel (every map too many walks) looks like data
    ax[1].set_title('(b) consistency of the induced maps'
                    + (f'\n(not computed for {missing} of {len(hd)}: too many walks)'
                       if missing else ''))
    fig.suptitle(f"{title}: isomorphic {s['isomorphic']}/{s['traversals']}, "
                 f"partition accuracy {s['partition_accuracy']:.3f} "
                 f"(oracle {s['oracle_accuracy']:.3f})", fontsize=10)
    fig.tight_layout()
    from topomap_ros.experiments import _runner  # noqa: PLC0415
    _runner.save_png(fig, path)


def run_figure(args: argparse.Namespace, *, name: str, kind: str, title: str,
               unit: str = '') -> int:
    """fig7 / fig10: ``--traversals`` traversals of one kind; CSV, PNG, summary line.

    On Wean Hall the figure's ``kind``; with ``--environment`` the file's kind (its
    recordings are of one kind), named in the title and the summary line.
    """
    from topomap_ros.experiments import _runner  # noqa: PLC0415
    env = read_source(args.environment)
    if env is None:
        env = environments(None, [kind])[kind]
    else:
        kind, title = env.kind, f'{name} protocol, {env.kind}'
        unit = ' [m]' if kind == 'sonar_radius' else ''     # radii; others have no unit
    check_gram_length(args.length, args.n, environment=env)
    outputs = (f'{name}.csv', f'{name}.png')
    out = _runner.prepare(args, outputs)
    params = pf_params(args)
    tasks = [(kind, s, args.length, args.n, params, kind, env)
             for s in seeds(args.seed, args.traversals)]
    rows = _runner.run_parallel(run_traversal, tasks, n_jobs=args.jobs, backend=args.backend,
                                desc=name, progress=not args.no_progress)
    _runner.write_csv(out / f'{name}.csv', rows)
    plot_histograms(rows, out / f'{name}.png', f'{title} ({env.name})', unit)
    line = format_summary(f'{name} ({env.name}, {kind})' if args.environment else name,
                          summarise(rows))
    print(line)  # noqa: T201 (experiment runner output, not core)
    _runner.print_written(out, outputs)
    return 0
