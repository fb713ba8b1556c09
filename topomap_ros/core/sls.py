"""Map induction by stochastic local search (paper section 4.2, Algorithm 1).

Starting from an empty map, the search repeatedly picks an arbitrary n-gram
``gamma`` of the remaining set ``Gamma`` (uniformly, from a seeded RNG) and
merges it into the map: ``gamma`` is embedded as a walk ``p_0 .. p_{n-1}``
where every position is an existing map vertex with the same label or a new
vertex, consecutive positions are adjacent or become adjacent through a new
edge, and the walk may repeat vertices and make U-turns.  Of the embeddings
whose new walks only produce grams of ``Gamma`` (mapping constraint 1:
``Grams(G_map, n) <= Gamma``) one with the fewest new vertices is taken
(constraint 2); ties are broken by fewer new edges and then at random.  The
grams the map now produces are removed from the remaining set.  A trial
succeeds when no gram remains, so the result is n-consistent with ``Gamma``
by construction (Definition 5).  :func:`induce_sls` restarts the search and
keeps the smallest map (section 4.2.2).

Implementation
--------------
Labels are integers ``0 .. |L|-1`` and a label sequence is the integer
``sum_j l_j |L|^(n-1-j)``.  Embeddings are enumerated by a depth-first search
over the positions of ``gamma`` (with an explicit stack, so any n up to the
CLI's 9999 works) that edits the map in place and undoes its edits on
backtracking.  Each new edge ``(x, y)`` is checked as soon as it is
added: a walk that crosses the edge from ``x`` to ``y`` at step ``i`` is a
reversed walk of ``i + 1`` vertices ending at ``x`` followed by a walk of
``k - 1 - i`` vertices from ``y``.  With U-turns every walk of ``k < n``
vertices extends to an n-walk, so its label sequence must be a length-``k``
prefix of a gram in ``Gamma``; the check runs ``k = 2, 3, ..., 16``, then
``32, 64, ...`` and ``n``, and stops at the first violation, which prunes the
search early (a violation at length ``k`` is one at every longer length, so
skipping lengths changes no answer; checking all n lengths cost O(n^3) digit
operations per edge, minutes at n = 9999).  Walks that cross the
edge the other way are reversals of these; ``Gamma`` must be closed under
reversal for any consistent map to exist (walks of an undirected graph are),
which is tested once.  Edges only ever get added during the search, so a
partial embedding that fails can be cut, and the union of the per-edge checks
is exactly the set of new walks of the final embedding.  A branch is also cut
as soon as it needs more new vertices (then edges) than the best embedding
found so far.

A gram whose merge fails stays in ``Gamma``; it is retried after the map has
changed.  The trial fails when more than ``max_trials`` merges failed, or when
every remaining gram failed on the current map (then nothing can change any
more).  For ``Gamma = Grams(G_env, n)`` of a graph a merge never fails: a
path of new vertices labelled ``gamma`` maps onto a walk of ``G_env``, so all
its grams are in ``Gamma``.  Self-loops are never created.

References
----------
Topological Map Induction using Neighbourhood Information of Places,
Algorithm 1 and section 4.2.
"""

from __future__ import annotations

import gc
import logging
import time
from collections import deque
from itertools import chain
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core._args import flag, make_rng, no_nan_labels, whole
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_n, gram_length

__all__ = ['GramIndex', 'SLSResult', 'prepare_grams', 'sls_trial', 'induce_sls']

_log = logging.getLogger(__name__)

_INT64_MAX = np.iinfo(np.int64).max

SeedLike = int | np.random.Generator | None

# what a frame of the merge search undoes when the search returns to it
_EDGE, _VERTEX = 1, 2

#: check_edge runs the prefix check of every walk length k <= _DENSE_LEVELS, then of
#: k = 2 _DENSE_LEVELS, 4 _DENSE_LEVELS, ... and n (see :func:`_check_levels`).
_DENSE_LEVELS = 16


def _sorted_labels(labels: set) -> list:
    try:
        return sorted(labels)
    except TypeError:  # mixed types: still deterministic
        return sorted(labels, key=lambda x: (type(x).__name__, repr(x)))


@contextmanager
def _gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector.

    A trial allocates many short-lived small sets; with large gram sets alive the
    collector's generation scans would otherwise dominate the run time.  Nothing
    here depends on cycle collection, and the previous state is restored.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


class GramIndex:
    """A gram set prepared for the SLS (shared by all restarts).

    Parameters
    ----------
    gamma : iterable of tuple
        Non-empty set of n-grams of hashable labels.
    n : int
        Gram length (odd, ``>= 1``); every gram must have this length.

    Attributes
    ----------
    n : int
        Gram length.
    labels : list
        Sorted distinct labels; label ``labels[i]`` has code ``i``.
    base : int
        ``len(labels)``.
    codes : list of int
        Gram codes in increasing order (deterministic for a given gram set).
    rows : ndarray of int64, shape (K, n)
        ``rows[j]`` are the label codes of the gram with code ``codes[j]``.
    closed : bool
        Whether the set is closed under reversal (necessary for a map).
    rev : dict
        Gram code -> code of the reversed gram.
    prefix : list of set of int
        ``prefix[k]`` holds the codes of the length-``k`` prefixes of the grams
        (``prefix[0]`` empty, ``prefix[n]`` the gram codes themselves).
    all : set of int
        ``set(codes)``.
    pow : list of int
        ``base ** k`` for ``k = 0 .. n``.

    Raises
    ------
    InputError
        On invalid ``n``, a ``gamma`` that is not an iterable (None), an empty or
        mixed-length set, grams whose length is not ``n``, or unhashable or NaN
        labels.
    """

    def __init__(self, gamma: Iterable[tuple], n: int) -> None:
        with _gc_paused():
            self._build(gamma, n)

    def _build(self, gamma: Iterable[tuple], n: int) -> None:
        n = check_n(n)
        if not isinstance(gamma, (set, frozenset)):
            try:
                gamma = list(gamma)
            except TypeError:
                raise InputError(f'gamma must be an iterable of grams, '
                                 f'got {type(gamma).__name__}') from None
            gram_length(gamma)  # every element a sequence, all of one length
            try:
                gamma = {tuple(g) for g in gamma}
            except TypeError:
                raise InputError('gram labels must be hashable') from None
        length = gram_length(gamma)
        if length != n:
            raise InputError(f'the grams have length {length}, expected n={n}')
        flat = list(chain.from_iterable(gamma))
        try:
            distinct = set(flat)
        except TypeError:
            raise InputError('gram labels must be hashable') from None
        no_nan_labels('the gram set', distinct)
        labels = _sorted_labels(distinct)
        index = {x: i for i, x in enumerate(labels)}
        base = len(labels)
        rows = np.fromiter(map(index.__getitem__, flat), dtype=np.int64,
                           count=len(flat)).reshape(len(gamma), n)
        self.n = n
        self.labels = labels
        self.base = base
        self.pow = [base ** k for k in range(n + 1)]
        if base ** n <= _INT64_MAX:
            w = base ** np.arange(n - 1, -1, -1, dtype=np.int64)
            codes = rows @ w
            order = np.argsort(codes)
            rows, codes = rows[order], codes[order]
            rev = rows[:, ::-1] @ w
            self.codes = codes.tolist()
            rev_list = rev.tolist()
            self.prefix = [set()] + [
                set(np.unique(rows[:, :k] @ w[n - k:]).tolist()) for k in range(1, n)]
        else:  # Python integers (arbitrary precision)
            def code(seq: Iterable[int]) -> int:
                c = 0
                for x in seq:
                    c = c * base + int(x)
                return c
            pairs = sorted((code(r), i) for i, r in enumerate(rows.tolist()))
            rows = rows[[i for _, i in pairs]]
            self.codes = [c for c, _ in pairs]
            lists = rows.tolist()
            rev_list = [code(r[::-1]) for r in lists]
            # prefix codes incrementally: O(n) big-integer steps per gram, not O(n^2)
            self.prefix = [set() for _ in range(n)]
            for r in lists:
                c = 0
                for k in range(1, n):
                    c = c * base + r[k - 1]
                    self.prefix[k].add(c)
        self.all = set(self.codes)
        self.prefix.append(self.all)
        self.rev = dict(zip(self.codes, rev_list))
        self.closed = set(rev_list) == self.all
        self.rows = rows

    def __len__(self) -> int:
        return len(self.codes)

    def tuples(self) -> set[tuple]:
        """The gram set with the original labels.

        Returns
        -------
        set of tuple
        """
        lab = self.labels
        return {tuple(lab[i] for i in g) for g in self.rows.tolist()}


def prepare_grams(gamma: Iterable[tuple] | GramIndex, n: int) -> GramIndex:
    """Index a gram set once for many SLS trials.

    Parameters
    ----------
    gamma : iterable of tuple or GramIndex
        The n-grams (an existing index is returned as is).
    n : int
        Gram length.

    Returns
    -------
    GramIndex

    Raises
    ------
    InputError
        On a bad gram set or ``n`` (also when an index of another ``n`` is given).
    """
    if isinstance(gamma, GramIndex):
        if check_n(n) != gamma.n:
            raise InputError(f'gram index has n={gamma.n}, expected n={n}')
        return gamma
    return GramIndex(gamma, n)


def _check_levels(n: int) -> list[bool]:
    """``checked[k]``: whether :meth:`_Search.check_edge` checks the walks of k vertices.

    Every k up to ``_DENSE_LEVELS`` (a violation is usually found in a short walk,
    cheaply), then ``2 _DENSE_LEVELS``, ``4 _DENSE_LEVELS``, ... and always n, so a
    violation first visible at length k is still found by length 2 k.
    """
    checked = [2 <= k <= _DENSE_LEVELS for k in range(n + 1)]
    k = 2 * _DENSE_LEVELS
    while k < n:
        checked[k] = True
        k *= 2
    checked[n] = True
    return checked


class _Search:
    """State of one SLS trial: the map being built and the merge search."""

    def __init__(self, index: GramIndex, rng: np.random.Generator,
                 prefer_fewer_edges: bool):
        self.ix = index
        self.rng = rng
        self.prefer_edges = prefer_fewer_edges
        self.lab: list[int] = []
        self.adj: list[set[int]] = []
        self.by_label: list[list[int]] = [[] for _ in range(index.base)]
        self.checked = _check_levels(index.n)

    # -- incremental check of one new edge -------------------------------------------
    def check_edge(self, x: int, y: int
                   ) -> list[tuple[set[int], set[int], int]] | None:
        """Check the walks that cross the (already added) edge x -> y.

        Returns the per-split (left codes, right codes, multiplier) triples of the
        n-walks (their products are the new grams, one orientation), or None if a
        walk produces a label sequence that is not a prefix of a gram.

        The walks of k vertices are checked for the lengths k of
        :func:`_check_levels` only (all k up to ``_DENSE_LEVELS``, then doubling, and
        n): a bad walk of k vertices is the start of a bad n-walk crossing the edge at
        the same step (every walk extends, with U-turns), so the answer is the same
        as with every k, while a large n needs O(n) split checks (k - 1 at each
        checked length) instead of O(n^2), each on codes of O(n) digits.
        """
        ix = self.ix
        n, pw, B = ix.n, ix.pow, ix.base
        lab, adj = self.lab, self.adj
        # level 0 is never read: left[i] holds the codes of i-vertex prefixes
        left: list[set[int]] = [set(), {lab[x]}]
        right: list[set[int]] = [set(), {lab[y]}]
        # frontiers: (code, end vertex) of the walk prefixes, deduplicated
        lfront = {(lab[x], x)}
        rfront = {(lab[y], y)}
        checked = self.checked
        for k in range(2, n + 1):
            t = k - 1  # levels 1 .. k-1 are needed
            if t >= 2:
                p = pw[t - 1]
                lfront = {(c + lab[w] * p, w) for c, v in lfront for w in adj[v]}
                left.append({c for c, _ in lfront})
                rfront = {(c * B + lab[w], w) for c, v in rfront for w in adj[v]}
                right.append({c for c, _ in rfront})
            if not checked[k]:
                continue
            P = ix.prefix[k]
            for i in range(k - 1):
                Ls = left[i + 1]
                Rs = right[k - 1 - i]
                m = pw[k - 1 - i]
                if len(Ls) <= len(Rs):
                    for code in Ls:
                        if not P.issuperset(map((code * m).__add__, Rs)):
                            return None
                else:
                    Lm = [code * m for code in Ls]
                    for code in Rs:
                        if not P.issuperset(map(code.__add__, Lm)):
                            return None
        return [(left[i + 1], right[n - 1 - i], pw[n - 1 - i]) for i in range(n - 1)]

    # -- joining components ---------------------------------------------------------------
    def connect_components(self) -> int:
        """Join the map's components by edges whose new walks stay inside Gamma.

        Once every gram is produced, an edge whose walks only give grams of Gamma
        keeps the map n-consistent.  A topological map is one connected graph (a
        history is one walk), so components that Algorithm 1 left apart are joined
        where Gamma allows it; vertex pairs are tried in random order.  Returns the
        number of edges added.
        """
        adj = self.adj
        comp = list(range(len(adj)))  # union-find over vertices

        def find(v: int) -> int:
            while comp[v] != v:
                comp[v] = comp[comp[v]]
                v = comp[v]
            return v

        for v, nb in enumerate(adj):
            for w in nb:
                comp[find(v)] = find(w)
        roots = {find(v) for v in range(len(adj))}
        if len(roots) < 2:
            return 0
        added = 0
        order = self.rng.permutation(len(adj)).tolist()
        for x in order:
            for y in order:
                if x >= y or find(x) == find(y):
                    continue
                adj[x].add(y)
                adj[y].add(x)
                if self.check_edge(x, y) is None:
                    adj[x].discard(y)
                    adj[y].discard(x)
                    continue
                comp[find(x)] = find(y)
                added += 1
                if added == len(roots) - 1:
                    return added
        return added

    # -- merge search ------------------------------------------------------------------
    def merge_options(self, g: tuple[int, ...]) -> tuple[int, list]:
        """All embeddings of gram g with the fewest new vertices (then edges).

        A depth-first search over the positions of g with an explicit stack (one
        frame per position, so any n works; one or two nested calls per position hit
        Python's recursion limit from n of about 1000).  The frame of position i
        keeps the walk's previous vertex, the new vertices and edges so far, the next
        candidate to try, and what the branch it descended into added (an edge, a new
        vertex, or both), which is undone when the search comes back to it.  The
        options come in the order of the recursive formulation: existing vertices of
        the label in map order, then a new vertex.
        """
        n = self.ix.n
        lab, adj, by_label = self.lab, self.adj, self.by_label
        check_edge = self.check_edge
        prefer_edges = self.prefer_edges
        v0 = len(lab)
        best_nv, best_ne = n + 1, 2 * n  # anything real is smaller
        options: list = []
        path = [0] * n
        stack: list = []  # (x, y, record) of the new edges on the current branch
        # frame of position i: previous vertex, new vertices / edges before position i,
        # index of the next candidate (-1: the new-vertex branch is done), undo bits
        f_prev = [-1] * n
        f_nv = [0] * n
        f_ne = [0] * n
        f_next = [0] * n
        f_undo = [0] * n  # _EDGE: the edge (prev, path[i]); _VERTEX: path[i] is new
        i = 0
        while i >= 0:
            undo = f_undo[i]
            if undo:  # back from the branch below position i
                prev, v = f_prev[i], path[i]
                if undo & _EDGE:
                    stack.pop()
                    adj[prev].discard(v)
                    adj[v].discard(prev)
                if undo & _VERTEX:
                    by_label[g[i]].pop()
                    adj.pop()
                    lab.pop()
                f_undo[i] = 0
            j = f_next[i]
            if j < 0:
                i -= 1
                continue
            prev, nv, ne = f_prev[i], f_nv[i], f_ne[i]
            a = g[i]
            cands = by_label[a]
            child = -1  # vertex of the branch to descend into
            while j < len(cands):
                v = cands[j]
                j += 1
                if v == prev:
                    continue
                if prev < 0 or v in adj[prev]:
                    # worse(nv, ne)?
                    if nv > best_nv if nv != best_nv else (prefer_edges and ne > best_ne):
                        continue
                    path[i] = v
                    child, cnv, cne = v, nv, ne
                    break
                if nv > best_nv if nv != best_nv else (prefer_edges and ne + 1 > best_ne):
                    continue
                path[i] = v
                adj[prev].add(v)
                adj[v].add(prev)
                rec = check_edge(prev, v)
                if rec is not None:
                    stack.append((prev, v, rec))
                    f_undo[i] = _EDGE
                    child, cnv, cne = v, nv, ne + 1
                    break
                adj[prev].discard(v)
                adj[v].discard(prev)
            if child < 0:
                # a new vertex at position i (the last branch of this frame)
                j = -1
                cnv, cne = nv + 1, ne + (prev >= 0)
                if cnv > best_nv if cnv != best_nv else (prefer_edges and cne > best_ne):
                    i -= 1
                    continue
                child = len(lab)
                lab.append(a)
                adj.append(set())
                cands.append(child)
                path[i] = child
                if prev < 0:
                    f_undo[i] = _VERTEX
                else:
                    adj[prev].add(child)
                    adj[child].add(prev)
                    rec = check_edge(prev, child)
                    if rec is None:
                        adj[prev].discard(child)
                        adj[child].discard(prev)
                        cands.pop()
                        adj.pop()
                        lab.pop()
                        i -= 1
                        continue
                    stack.append((prev, child, rec))
                    f_undo[i] = _EDGE | _VERTEX
            f_next[i] = j
            if i + 1 == n:  # a complete embedding; frame i resumes next
                if cnv < best_nv or (prefer_edges and cnv == best_nv and cne < best_ne):
                    best_nv, best_ne = cnv, cne
                    options.clear()
                options.append((cnv, tuple(path), tuple(stack)))
                continue
            i += 1
            f_prev[i], f_nv[i], f_ne[i], f_next[i] = child, cnv, cne, 0
        return v0, options

    def apply(self, g: tuple[int, ...], v0: int, option: tuple) -> list:
        """Add the chosen embedding to the map; return its n-walk records."""
        nv, path, edges = option
        for f in range(v0, v0 + nv):
            a = g[path.index(f)]
            self.lab.append(a)
            self.adj.append(set())
            self.by_label[a].append(f)
        records = []
        for x, y, rec in edges:
            self.adj[x].add(y)
            self.adj[y].add(x)
            records.append(rec)
        return records

    def graph(self) -> nx.Graph:
        G: nx.Graph = nx.Graph()
        labels = self.ix.labels
        G.add_nodes_from((v, {'label': labels[a]}) for v, a in enumerate(self.lab))
        G.add_edges_from((v, w) for v, nb in enumerate(self.adj) for w in nb if v < w)
        return G


@dataclass
class _TrialStats:
    picks: int = 0
    failed: int = 0


def _run_trial(index: GramIndex, rng: np.random.Generator, max_trials: int | None,
               prefer_fewer_edges: bool, stats: _TrialStats,
               require_connected: bool = False) -> nx.Graph | None:
    with _gc_paused():
        G = _trial(index, rng, max_trials, prefer_fewer_edges, stats)
    if G is not None and require_connected and not nx.is_connected(G):
        _log.debug('trial map has %d components: counted as failed',
                   nx.number_connected_components(G))
        return None
    return G


def _trial(index: GramIndex, rng: np.random.Generator, max_trials: int | None,
           prefer_fewer_edges: bool, stats: _TrialStats) -> nx.Graph | None:
    n = index.n
    if not index.closed:
        _log.info('gram set is not closed under reversal: no map can be %d-consistent', n)
        return None
    search = _Search(index, rng, prefer_fewer_edges)
    if n == 1:  # Grams(G, 1) is the label set: one isolated vertex per label
        for a in range(index.base):
            search.lab.append(a)
            search.adj.append(set())
        stats.picks += index.base
        search.connect_components()  # every edge keeps 1-consistency: a connected map
        return search.graph()
    remaining = set(index.codes)
    rev = index.rev
    codes, rows = index.codes, index.rows
    failed_before = stats.failed    # stats run over all trials; max_trials is per trial
    pending = deque(rng.permutation(len(codes)).tolist())
    failed: list[int] = []          # grams whose merge failed, to retry later
    failed_at: dict[int, int] = {}  # gram position -> map version when it failed
    version = 0                     # number of successful merges so far
    while remaining:
        if not pending:
            if all(failed_at[j] == version for j in failed):
                _log.debug('no remaining gram can be merged into the current map')
                return None
            pending.extend(failed[i] for i in rng.permutation(len(failed)).tolist())
            failed = []
        j = pending.popleft()
        c = codes[j]
        if c not in remaining:
            continue
        if failed_at.get(j) == version:  # failed on this very map already
            failed.append(j)
            continue
        stats.picks += 1
        g = tuple(rows[j].tolist())
        v0, options = search.merge_options(g)
        if not options:
            stats.failed += 1
            failed.append(j)
            failed_at[j] = version
            if max_trials is not None and stats.failed - failed_before > max_trials:
                _log.debug('more than %d failed merges', max_trials)
                return None
            continue
        option = options[int(rng.integers(len(options)))] if len(options) > 1 else options[0]
        for rec in search.apply(g, v0, option):
            # new grams of one edge: per split, left x right products, and reversals
            for Ls, Rs, m in rec:
                new = [code * m + r for code in Ls for r in Rs]
                remaining.difference_update(new)
                remaining.difference_update(map(rev.__getitem__, new))
        version += 1
    search.connect_components()
    return search.graph()


def _check_max_trials(max_trials: Any) -> int | None:
    return None if max_trials is None else whole('max_trials', max_trials, lo=0)


def _check_flags(**flags: Any) -> list[bool]:
    """The flags as bools; InputError for one that is not (``'no'`` would be truthy)."""
    return [bool(flag(name, value)) for name, value in flags.items()]


def sls_trial(gamma: Iterable[tuple] | GramIndex, n: int, *, seed: SeedLike = None,
              max_trials: int | None = None, prefer_fewer_edges: bool = True,
              require_connected: bool = False) -> nx.Graph | None:
    """One run of Algorithm 1.

    Parameters
    ----------
    gamma : iterable of tuple or GramIndex
        The n-grams ``Grams(H, n)`` (or a :func:`prepare_grams` index of them).
    n : int
        Gram length (odd, ``>= 1``).
    seed : int, numpy.random.Generator or None
        Random seed for the gram order and the choice among equally small merges.
    max_trials : int, optional
        Maximum number of failed merges before the trial gives up (Algorithm 1,
        line 8).  ``None``: no limit; the trial still stops as soon as no
        remaining gram can be merged into the current map.
    prefer_fewer_edges : bool
        Break ties between merges with equally few new vertices by the number of
        new edges (default True) before choosing at random.
    require_connected : bool
        Count a map with several components as a failed trial.  Algorithm 1
        has no connectivity constraint, and a consistent map may split into
        components (a history is one walk, so its environment is connected).
        Components are joined first wherever an edge keeps the map consistent
        (an extension of Algorithm 1), so only maps that cannot be joined count.

    Returns
    -------
    networkx.Graph or None
        A map with ``Grams(G, n) == gamma`` (nodes ``0 .. V-1``, attribute
        ``label``), or None if the trial failed.

    Raises
    ------
    InputError
        On a bad gram set, ``n`` or ``max_trials``, or ``prefer_fewer_edges`` or
        ``require_connected`` not a bool.

    Examples
    --------
    >>> gamma = {('A', 'B', 'A'), ('B', 'A', 'B')}
    >>> G = sls_trial(gamma, 3, seed=0)
    >>> sorted(nx.get_node_attributes(G, 'label').values()), G.number_of_edges()
    (['A', 'B'], 1)
    """
    index = prepare_grams(gamma, n)
    rng = make_rng(seed)
    prefer_fewer_edges, require_connected = _check_flags(
        prefer_fewer_edges=prefer_fewer_edges, require_connected=require_connected)
    return _run_trial(index, rng, _check_max_trials(max_trials), prefer_fewer_edges,
                      _TrialStats(), require_connected)


@dataclass
class SLSResult:
    """Outcome of :func:`induce_sls`.

    Attributes
    ----------
    graph : networkx.Graph or None
        The smallest map found over all restarts (None if every trial failed).
    success : bool
        Whether some trial produced an n-consistent map.
    sizes : list of int or None
        Number of vertices of each trial's map (None for a failed trial).
    first_success : int or None
        Index of the first successful trial.
    trials : int
        Number of trials (``restarts``). A gram set that is not closed under
        reversal stops the search after the first trial; the others count as
        failed without being run.
    picks : int
        Merge attempts (gram picks) summed over all trials.
    failed_merges : int
        Merge attempts that found no consistent option.
    seconds : float
        Wall time.
    graphs : list of networkx.Graph or None
        Every trial's map, only when ``keep_graphs=True`` (else empty).
    """

    graph: nx.Graph | None
    success: bool
    sizes: list[int | None]
    first_success: int | None
    trials: int
    picks: int = 0
    failed_merges: int = 0
    seconds: float = 0.0
    graphs: list = field(default_factory=list)


def induce_sls(gamma: Iterable[tuple] | GramIndex, n: int, *, restarts: int = 10,
               max_trials: int | None = None, seed: SeedLike = None,
               prefer_fewer_edges: bool = True, require_connected: bool = False,
               keep_graphs: bool = False) -> SLSResult:
    """Algorithm 1 with restarts; keeps the smallest map (section 4.2.2).

    Parameters
    ----------
    gamma : iterable of tuple or GramIndex
        The n-grams ``Grams(H, n)``.
    n : int
        Gram length (odd, ``>= 1``).
    restarts : int
        Number of independent trials (``>= 1``).
    max_trials : int, optional
        Per trial, the maximum number of failed merges (see :func:`sls_trial`).
    seed : int, numpy.random.Generator or None
        Random seed; trial ``i`` uses the ``i``-th child of ``seed``, so results
        are reproducible.
    prefer_fewer_edges : bool
        Secondary merge criterion, see :func:`sls_trial`.
    require_connected : bool
        Count disconnected maps as failed trials, see :func:`sls_trial`.
    keep_graphs : bool
        Also return every trial's map in ``SLSResult.graphs``.

    Returns
    -------
    SLSResult
        ``graph`` is the first of the smallest maps found (connected ones
        preferred among equally small maps); ``success`` is False
        (and ``graph`` None) if every trial failed.

    Raises
    ------
    InputError
        On a bad gram set, ``n``, ``restarts`` or ``max_trials``, or a flag
        (``prefer_fewer_edges``, ...) that is not a bool.
    """
    t0 = time.perf_counter()
    index = prepare_grams(gamma, n)
    restarts = whole('restarts', restarts)
    max_trials = _check_max_trials(max_trials)
    prefer_fewer_edges, require_connected, keep_graphs = _check_flags(
        prefer_fewer_edges=prefer_fewer_edges, require_connected=require_connected,
        keep_graphs=keep_graphs)
    rngs = make_rng(seed).spawn(restarts)
    best: nx.Graph | None = None
    best_key: tuple[int, bool] | None = None
    sizes: list[int | None] = []
    graphs: list = []
    first = None
    stats = _TrialStats()
    for i, rng in enumerate(rngs):
        G = _run_trial(index, rng, max_trials, prefer_fewer_edges, stats, require_connected)
        sizes.append(None if G is None else G.number_of_nodes())
        if keep_graphs:
            graphs.append(G)
        if G is not None:
            if first is None:
                first = i
            # smallest first; among equally small maps a connected one
            key = (G.number_of_nodes(), not nx.is_connected(G))
            if best_key is None or key < best_key:
                best, best_key = G, key
        if not index.closed:  # every further trial fails the same way
            sizes.extend([None] * (len(rngs) - i - 1))
            if keep_graphs:
                graphs.extend([None] * (len(rngs) - i - 1))
            break
    _log.debug('SLS: sizes %s', sizes)
    return SLSResult(graph=best, success=best is not None, sizes=sizes, first_success=first,
                     trials=len(sizes), picks=stats.picks, failed_merges=stats.failed,
                     seconds=time.perf_counter() - t0, graphs=graphs)
