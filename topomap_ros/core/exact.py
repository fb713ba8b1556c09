"""Smallest n-consistent map of a gram set, with a certificate (SAT).

Given a set ``Γ`` of n-grams of discrete, noise-free labels, :func:`solve_exact`
finds a labelled graph ``G`` without self-loops with ``Grams(G, n) == Γ``
(Definition 5; walks of ``n`` vertices, U-turns allowed) that has the fewest
vertices, proves that no such consistent map with fewer vertices exists, and
optionally decides whether that smallest map is unique up to label-preserving
isomorphism.  Maps are loop-free throughout, as the SLS builds them and as a
place detector that emits one event per visit implies (consecutive
observations are distinct places): a smaller map with a self-loop may be
consistent too (``{AAA}``: one ``A`` with a loop; the answer has two).  This is the
target of the Occam principle of section 4.1 [1]_; :func:`identifiable` turns it
into the ceiling no Occam method can pass: the environment graph can only be
recovered from its n-grams if it *is* the unique smallest consistent map.

Encoding
--------
Let ``r = (n - 1) // 2``.  Every walk of ``n`` vertices has a centre vertex
``v`` and splits into two walks of ``r + 1`` vertices that start at ``v``
(read the first half backwards).  Because U-turns are allowed, the two halves
are independent, so with ``Out(v)`` the label strings of walks of ``r + 1``
vertices starting at ``v``::

    Grams(G, n) = ⋃_v { reverse(a) + b[1:] : a, b ∈ Out(v) }.

The half strings that can occur are ``H = {γ[r:] : γ ∈ Γ}``; two of them,
``a`` and ``b`` with the same first label, are *compatible* when
``reverse(a) + b[1:] ∈ Γ``.  A map is n-consistent iff every ``Out(v)`` is a
set of pairwise compatible strings (soundness, ``Grams(G) ⊆ Γ``) and every
compatible pair lies in some common ``Out(v)`` (completeness).

The SAT model has, per label ``c``, a pool of vertex *slots* of label ``c``
(labels are fixed per slot: no label variables).  Variables:

* ``used[s]`` per slot, with ``used[c, i] ⇒ used[c, i - 1]``;
* ``e[s, t]`` per slot pair whose labels form a bigram of ``Γ``;
* ``P[s, w]`` for every prefix ``w`` (length ``2 .. r + 1``) of a half string
  starting with the slot's label: "a walk from ``s`` has labels ``w``",
  defined exactly by ``P[s, c·w'] ⇔ ⋁_t (e[s, t] ∧ P[t, w'])`` (the backward
  direction needs an auxiliary ``e ∧ P`` literal per slot pair and string);
* incompatible pairs: ``¬P[s, a] ∨ ¬P[s, b]``;
* completeness: for every gram (up to reversal), ``⋁_s P[s, a] ∧ P[s, b]``.

Lower bound and symmetry breaking: the strings ``a ∈ H`` starting with ``c``
each need a vertex of label ``c`` (``reverse(a) + a[1:]`` is a gram) and
pairwise incompatible strings need distinct vertices, so a maximum set
``I_c`` of pairwise incompatible strings (a maximum independent set of the
compatibility graph) gives ``|I_c|`` mandatory vertices of label ``c``, and
the sum over labels is a lower bound on the map size.  Slot ``(c, i)`` is
pinned to contain the ``i``-th string of ``I_c``; the remaining slots of a
label are used as a prefix and ordered lexicographically by their ``Out``
vectors.  The optional slots are counted with an incremental totalizer, so
"at most ``k`` vertices" is an assumption and one solver is queried for
``k = LB, LB + 1, ...``; an UNSAT answer at ``k`` covers every smaller size
(slots may stay unused), so the last UNSAT call is the minimality proof.
Slot pools are sized so that every map of at most ``k`` vertices fits
(``LB_c + (k - LB)`` slots for label ``c``); when ``k`` outgrows them the
model is rebuilt with a larger slack.

Connectivity (the paper's maps are connected graphs) is enforced lazily: a
disconnected model gets a cut clause "some edge leaves this component" and
the same size is solved again.

Uniqueness: models of the optimal size are enumerated with blocking clauses
and compared with the first one by label-preserving isomorphism until a
non-isomorphic one appears (not unique) or the solver reports UNSAT (unique).
Smallest maps are often non-unique only because of *redundant edges* (an
edge all of whose walks produce grams that are there anyway);
``minimize_edges=True`` breaks such ties by the number of edges.

Γ must be exactly a graph's gram set: a label history yields one only when it
contains every n-gram of the explored graph, U-turns included (the 17-step
history of the paper's Table 1 does not, so no map matches it exactly).

References
----------
.. [1] "Topological Map Induction using Neighbourhood Information of Places",
   sections 3-4.
"""

from __future__ import annotations

import itertools
import inspect
import logging
import time
from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core._args import flag, no_nan_labels, nonnegative_real, whole
from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_n, gram_length, grams_of_graph, grams_of_history

__all__ = ['ExactResult', 'solve_exact', 'solve_exact_history', 'identifiable',
           'gram_lower_bound']

_log = logging.getLogger(__name__)

#: Conflicts per ``solve_limited`` chunk at first; adapted to ~0.2 s chunks.
_FIRST_CHUNK = 2000
#: Largest compatibility graph for which the exact independence number is computed.
_EXACT_MIS_LIMIT = 120


@dataclass
class ExactResult:
    """Outcome of :func:`solve_exact`.

    Attributes
    ----------
    status : {'optimal', 'unknown', 'infeasible'}
        ``'optimal'``: ``graph`` is a smallest n-consistent map (proved).
        ``'unknown'``: the time limit ran out; ``graph`` is the best map found
        so far (or None) and ``lower_bound`` what was proved.
        ``'infeasible'``: no n-consistent map exists with at most
        ``max_vertices`` vertices (or at all, see ``reason``).
    graph : networkx.Graph or None
        Nodes ``0 .. size - 1`` with attribute ``label``.
    size : int or None
        Number of vertices of ``graph``.
    lower_bound : int
        Every consistent map has at least this many vertices (largest size
        proved impossible, plus one).  For ``'optimal'`` it equals ``size``.
    unique : bool or None
        Whether the smallest map is unique up to label isomorphism; None if
        not checked or undecided within the time limit.
    seconds : float
        Wall-clock time.
    sat_calls : int
        Number of SAT solver calls (``solve_limited`` chunks not counted).
    label_lower_bounds : dict
        Proven minimum number of vertices per label (from the compatibility
        graphs), before any SAT call.
    alternative : networkx.Graph or None
        A second smallest map, not label-isomorphic to ``graph``, when
        ``unique`` is False.
    solutions_checked : int
        Optimal models enumerated during the uniqueness check.
    connectivity_cuts : int
        Lazy connectivity clauses added.
    reason : str
        Short human-readable note (why infeasible / unknown).
    """

    status: str
    graph: nx.Graph | None
    size: int | None
    lower_bound: int
    unique: bool | None
    seconds: float
    sat_calls: int = 0
    label_lower_bounds: dict = field(default_factory=dict)
    alternative: nx.Graph | None = None
    solutions_checked: int = 0
    connectivity_cuts: int = 0
    reason: str = ''


class _Timeout(Exception):
    """Internal: the deadline passed during a SAT call."""


# ---------------------------------------------------------------------------
# Input handling and gram-set analysis
# ---------------------------------------------------------------------------

def _label_key(x: Hashable) -> tuple[str, str]:
    return (type(x).__name__, repr(x))


def _normalise(gamma: Iterable[Sequence[Hashable]], n: int
               ) -> tuple[set[tuple[int, ...]], list[Hashable]]:
    """Validate ``Γ`` and recode labels as ``0 .. |L| - 1`` (sorted order)."""
    n = check_n(n)
    if isinstance(gamma, (str, bytes)):
        raise InputError('gamma must be a set of grams (tuples of labels), not a string')
    try:
        grams = [tuple(g) if not isinstance(g, (str, bytes)) else g for g in gamma]
    except TypeError:
        raise InputError('gamma must be an iterable of grams (tuples of labels)') from None
    length = gram_length(grams)
    if length != n:
        raise InputError(f'grams have length {length} but n = {n}')
    try:
        distinct = {x for g in grams for x in g}
    except TypeError:
        raise InputError('labels must be hashable (discrete labels)') from None
    no_nan_labels('the gram set', distinct)
    labels = sorted(distinct, key=_label_key)
    code = {x: i for i, x in enumerate(labels)}
    return {tuple(code[x] for x in g) for g in grams}, labels


def _closure_violation(gamma: set[tuple[int, ...]], n: int, n_labels: int,
                       clock: _Clock | None = None) -> tuple | None:
    """A gram that every consistent map would also produce but Γ lacks, if any.

    The vertices of a walk realising ``γ`` form a homomorphic image of the
    path ``γ_0 - γ_1 - ... - γ_{n-1}``, so every n-walk on that labelled path
    must be in Γ as well (in particular ``reverse(γ)``).  A quick necessary
    test; the SAT model decides the rest.
    """
    for g in gamma:
        if g[::-1] not in gamma:
            return g[::-1]
    base = max(n_labels, 1)
    if base ** n >= 2 ** 62:
        return None  # codes would overflow int64; the SAT model catches it anyway
    # before listing them: about n 2^(n-1); counted only up to what the limits need
    count = _count_path_walks(n, cap=20_000_001)
    if count * n > 4_000_000 or len(gamma) * count > 20_000_000:
        return None  # large n (above 15): leave it to the SAT model
    rows = np.array(sorted(gamma), dtype=np.int64)
    weights = base ** np.arange(n - 1, -1, -1, dtype=np.int64)
    known = np.sort(rows @ weights)
    walks = np.array(_path_walks(n), dtype=np.int64)
    for start in range(0, rows.shape[0], 4096):
        if clock is not None:
            clock.check()
        block = rows[start:start + 4096]
        codes = block[:, walks] @ weights          # (B, W)
        pos = np.searchsorted(known, codes)
        pos[pos >= known.size] = 0
        missing = known[pos] != codes
        if missing.any():
            i, w = np.argwhere(missing)[0]
            return tuple(int(x) for x in block[i, walks[w]])
    return None


def _count_path_walks(n: int, cap: int | None = None) -> int:
    """How many walks of ``n`` vertices the path ``0 .. n-1`` has (about n 2^(n-1)).

    With ``cap``, ``min(count, cap)``: the count of the exact numbers has n-bit integers
    and takes a minute at n = 9999, past any time limit.
    """
    ends = [1] * n                     # walks of the current length ending at each vertex
    for _ in range(n - 1):
        # every walk extends (each vertex of a path of n >= 2 has a neighbour), so the
        # total never falls: once at the cap it stays there
        if cap is not None and sum(ends) >= cap:
            return cap
        ends = [(ends[j - 1] if j else 0) + (ends[j + 1] if j + 1 < n else 0)
                for j in range(n)]
    total = sum(ends)
    return total if cap is None else min(total, cap)


def _path_walks(n: int) -> list[tuple[int, ...]]:
    """Index sequences of all walks of ``n`` vertices on the path ``0 .. n-1``."""
    walks: list[tuple[int, ...]] = [(i,) for i in range(n)]
    for _ in range(n - 1):
        walks = [w + (j,) for w in walks for j in (w[-1] - 1, w[-1] + 1) if 0 <= j < n]
    return walks


@dataclass
class _Analysis:
    n: int
    r: int
    n_labels: int
    gamma: set
    halves: dict            # label -> sorted list of half strings (length r+1)
    prefixes: list          # prefixes[j] = set of prefixes of length j (j = 0..r+1)
    bigrams: set
    compat: dict            # label -> set of frozenset({a, b}) / (a,) compatible pairs
    independent: dict       # label -> list of pairwise incompatible half strings
    orbits: list            # one gram per reversal orbit


def _analyse(gamma: set[tuple[int, ...]], n: int, n_labels: int,
             clock: _Clock | None = None) -> _Analysis:
    r = (n - 1) // 2
    half_set = {g[r:] for g in gamma}
    halves: dict[int, list] = {c: [] for c in range(n_labels)}
    for a in sorted(half_set):
        halves[a[0]].append(a)
    prefixes: list[set] = [set() for _ in range(r + 2)]
    for a in half_set:
        for j in range(1, r + 2):
            prefixes[j].add(a[:j])
    bigrams = {(g[i], g[i + 1]) for g in gamma for i in range(n - 1)}
    compat: dict[int, set] = {}
    independent: dict[int, list] = {}
    for c, hs in halves.items():
        pairs: set[tuple[tuple[int, ...], tuple[int, ...]]] = set()
        for k, a in enumerate(hs):
            if clock is not None and k % 64 == 0:
                clock.check()
            ra = a[::-1]
            pairs.update((a, b) for b in hs[k:] if ra + b[1:] in gamma)
        compat[c] = pairs
        independent[c] = _max_incompatible_set(hs, pairs)
    orbits = sorted({min(g, g[::-1]) for g in gamma})
    return _Analysis(n, r, n_labels, gamma, halves, prefixes, bigrams, compat,
                     independent, orbits)


def _max_incompatible_set(strings: list, compatible_pairs: set) -> list:
    """Largest set of pairwise incompatible strings (exact when small, else greedy)."""
    if not strings:
        return []
    g: nx.Graph = nx.Graph()
    g.add_nodes_from(strings)
    g.add_edges_from((a, b) for a, b in compatible_pairs if a != b)
    if len(strings) <= _EXACT_MIS_LIMIT:
        clique, _ = nx.max_weight_clique(nx.complement(g), weight=None)
        return sorted(clique)
    chosen: list = []
    rest = set(strings)
    while rest:  # min-degree greedy independent set
        v = min(rest, key=lambda x: (len(rest.intersection(g[x])), x))
        chosen.append(v)
        rest.discard(v)
        rest.difference_update(g[v])
    return sorted(chosen)


def gram_lower_bound(gamma: Iterable[Sequence[Hashable]], n: int) -> dict[Hashable, int]:
    """Per-label lower bound on the vertices of any n-consistent map.

    Parameters
    ----------
    gamma : iterable of tuple
        Gram set ``Γ`` (discrete labels, all of length ``n``).
    n : int
        Gram length (odd, ``>= 1``).

    Returns
    -------
    dict
        ``label -> k``: every map with ``Grams(G, n) == Γ`` has at least ``k``
        vertices with that label.  The bound is the largest number of half
        walks (``r + 1`` labels from a vertex of that label) no two of which
        can start at the same vertex.

    Raises
    ------
    InputError
        On an empty set, mixed gram lengths, lengths different from ``n``, a
        bad ``n`` or unhashable labels.

    Examples
    --------
    >>> gram_lower_bound({('A', 'B', 'A'), ('B', 'A', 'B')}, 3)
    {'A': 1, 'B': 1}
    """
    codes, labels = _normalise(gamma, n)
    if n == 1:
        return {x: 1 for x in labels}
    an = _analyse(codes, n, len(labels))
    return {labels[c]: len(an.independent[c]) for c in range(len(labels))}


# ---------------------------------------------------------------------------
# The SAT model
# ---------------------------------------------------------------------------

class _Model:
    """CNF for "n-consistent map within the slot pools", plus a totalizer."""

    #: The slot graph of the last optimal model found (set by the search).
    best: nx.Graph

    def __init__(self, an: _Analysis, caps: dict[int, int], solver_name: str,
                 connected: bool, max_extra: int, clock: _Clock) -> None:
        from pysat.card import ITotalizer
        from pysat.solvers import Solver

        self.an = an
        self.clock = clock
        self.connected = connected
        self.nvars = 0
        self.clauses: list[list[int]] = []
        r = an.r
        # Slots: (label, index); mandatory = pinned independent strings.
        self.slots: list[tuple[int, int]] = []
        for c in range(an.n_labels):
            self.slots.extend((c, i) for i in range(caps[c]))
        lab = [c for c, _ in self.slots]
        self.lab = lab
        S = len(self.slots)
        self.used = [self._new() for _ in range(S)]
        slot_id = {s: i for i, s in enumerate(self.slots)}
        self.optional: list[int] = []
        for i, (c, k) in enumerate(self.slots):
            mandatory = k < len(an.independent[c])
            if mandatory:
                self.clauses.append([self.used[i]])
            else:
                self.optional.append(self.used[i])
            if k > 0:
                self.clauses.append([-self.used[i], self.used[slot_id[(c, k - 1)]]])
        # Edges between slots whose labels form a bigram (both directions).
        self.edge: dict[tuple[int, int], int] = {}
        self.nbrs: list[list[int]] = [[] for _ in range(S)]
        for i in range(S):
            for j in range(i + 1, S):
                if (lab[i], lab[j]) in an.bigrams and (lab[j], lab[i]) in an.bigrams:
                    x = self._new()
                    self.edge[(i, j)] = self.edge[(j, i)] = x
                    self.nbrs[i].append(j)
                    self.nbrs[j].append(i)
                    self.clauses.append([-x, self.used[i]])
                    self.clauses.append([-x, self.used[j]])
        self.edge_vars = sorted({x for x in self.edge.values()})
        # P[i][w]: a walk from slot i has label string w (len(w) >= 2).
        self.P: list[dict[tuple, int]] = [dict() for _ in range(S)]
        for i in range(S):
            for j in range(2, r + 2):
                for w in an.prefixes[j]:
                    if w[0] == lab[i]:
                        x = self._new()
                        self.P[i][w] = x
                        self.clauses.append([-x, self.used[i]])
        self._walk_clauses()
        self._gram_clauses()
        self._symmetry_clauses()
        self.solver = Solver(name=solver_name, bootstrap_with=self.clauses)
        self.n_clauses = len(self.clauses)
        self.clauses = []
        self.tot = None
        if self.optional:
            self.tot = ITotalizer(lits=self.optional,
                                  ubound=min(len(self.optional), max(max_extra, 0)),
                                  top_id=self.nvars)
            self.solver.append_formula(self.tot.cnf.clauses)
            self.nvars = max(self.nvars, self.tot.top_id)
        self.n_mandatory = S - len(self.optional)

    def _new(self) -> int:
        self.nvars += 1
        return self.nvars

    def _P(self, i: int, w: tuple) -> int | None:
        """Literal for "walk from slot i has labels w" (w of length >= 1)."""
        if len(w) == 1:
            return self.used[i] if w[0] == self.lab[i] else None
        return self.P[i].get(w)

    def _half(self, i: int, w: tuple) -> int:
        """``_P`` of a half string of slot i's label: every slot has a literal for it."""
        x = self._P(i, w)
        assert x is not None, (i, w)
        return x

    def _walk_clauses(self) -> None:
        an, lab, cl = self.an, self.lab, self.clauses
        for i, Pi in enumerate(self.P):
            self.clock.check()
            for w, x in Pi.items():
                rest = w[1:]
                support = []
                for j in self.nbrs[i]:
                    if lab[j] != rest[0]:
                        continue
                    e = self.edge[(i, j)]
                    p = self._P(j, rest)
                    if p is None:
                        continue
                    if len(rest) == 1:
                        support.append(e)  # e implies used[j]
                    else:
                        t = self._new()
                        cl.append([-t, e])
                        cl.append([-t, p])
                        cl.append([-e, -p, t])
                        support.append(t)
                # exact definition: x <=> OR(support)
                cl.append([-x] + support)
                for t in support:
                    cl.append([-t, x])
        # Upward closure for strings outside the prefix sets: forbid the walk.
        # Each slot's strings, all lengths at once (one pass over P[j] per length made
        # this O(r^2) per edge: seconds past the time limit at n = 9999).
        strings = [[((lab[j],), None)] + list(self.P[j].items()) for j in range(len(self.P))]
        for i in range(len(self.slots)):
            self.clock.check()
            for j in self.nbrs[i]:
                e = self.edge[(i, j)]
                for w, p in strings[j]:
                    if len(w) <= an.r and (lab[i],) + w not in an.prefixes[len(w) + 1]:
                        cl.append([-e] if p is None else [-e, -p])

    def _gram_clauses(self) -> None:
        an, cl = self.an, self.clauses
        by_label: dict[int, list[int]] = {}
        for i, c in enumerate(self.lab):
            by_label.setdefault(c, []).append(i)
        r = an.r
        # Soundness: incompatible half strings never start at the same slot.
        for c, hs in an.halves.items():
            self.clock.check()
            ok = an.compat[c]
            for a, b in itertools.combinations_with_replacement(hs, 2):
                if (a, b) in ok:
                    continue
                for i in by_label.get(c, []):
                    pa, pb = self._half(i, a), self._half(i, b)
                    cl.append([-pa] if a == b else [-pa, -pb])
        # Completeness: every gram is centred at some slot.
        for g in an.orbits:
            a, b = g[:r + 1][::-1], g[r:]
            slots = by_label.get(g[r], [])
            if a == b:
                cl.append([self._half(i, a) for i in slots])
                continue
            lits = []
            for i in slots:
                t = self._new()
                cl.append([-t, self._half(i, a)])
                cl.append([-t, self._half(i, b)])
                lits.append(t)
            cl.append(lits)

    def _symmetry_clauses(self) -> None:
        an, cl = self.an, self.clauses
        for i, (c, k) in enumerate(self.slots):
            ind = an.independent[c]
            if k < len(ind):
                cl.append([self._half(i, ind[k])])
        # Lex order (descending) of Out vectors among the non-pinned slots of a label.
        for i in range(len(self.slots) - 1):
            (c, k), (c2, _) = self.slots[i], self.slots[i + 1]
            if c2 != c or k < len(an.independent[c]):
                continue
            xs = [self._half(i, a) for a in an.halves[c]]
            ys = [self._half(i + 1, a) for a in an.halves[c]]
            eq = self.used[i + 1]
            for m, (x, y) in enumerate(zip(xs, ys)):
                cl.append([-eq, x, -y])
                if m == len(xs) - 1:
                    break
                nxt = self._new()
                cl.append([-eq, -x, -y, nxt])
                cl.append([-eq, x, y, nxt])
                eq = nxt

    # -- solving -----------------------------------------------------------

    def bound(self, extra: int) -> list[int]:
        """Assumptions for "at most ``extra`` optional slots used"."""
        if self.tot is None or extra >= len(self.optional):
            return []
        if extra >= len(self.tot.rhs):
            raise AssertionError('internal error: totalizer bound too small')
        return [-self.tot.rhs[extra]]

    def decode(self, model: list[int]) -> tuple[nx.Graph, list[int]]:
        val = set(x for x in model if x > 0)
        used = [i for i in range(len(self.slots)) if self.used[i] in val]
        G: nx.Graph = nx.Graph()
        for i in used:
            G.add_node(i, label=self.lab[i])
        for (i, j), x in self.edge.items():
            if i < j and x in val:
                G.add_edge(i, j)
        return G, used

    def graph(self, G: nx.Graph, labels: list) -> nx.Graph:
        """The map of slot graph ``G`` with original labels, checked against Γ."""
        H = _relabel(G, labels)
        coded = {x: i for i, x in enumerate(labels)}
        if {tuple(coded[x] for x in g) for g in grams_of_graph(H, self.an.n)} != self.an.gamma:
            raise AssertionError('internal error: SAT model is not n-consistent')
        return H

    def cut(self, G: nx.Graph) -> int:
        """Add "some edge leaves this component" for each component; return count."""
        comps = list(nx.connected_components(G))
        if len(comps) < 2:
            return 0
        for k, comp in enumerate(comps):
            other = comps[(k + 1) % len(comps)]
            s0, t0 = min(comp), min(other)
            lits = [-self.used[s0], -self.used[t0]]
            for i in comp:
                lits.extend(self.edge[(i, j)] for j in self.nbrs[i] if j not in comp)
            self.solver.add_clause(lits)
        return len(comps)

    def block(self, G: nx.Graph) -> None:
        """Exclude the slot graph ``G`` (same used slots and same edges)."""
        val = {self.used[i] for i in G.nodes}
        val.update(self.edge[(i, j)] for i, j in G.edges)
        lits = [(-x if x in val else x) for x in self.optional + self.edge_vars]
        self.solver.add_clause(lits)


class _Clock:
    def __init__(self, time_limit: float | None) -> None:
        self.t0 = time.perf_counter()
        if time_limit is not None:   # inf is no limit, as None
            time_limit = nonnegative_real('time_limit', time_limit, finite=False)
        self.deadline = None if time_limit is None else self.t0 + time_limit
        self.chunk = _FIRST_CHUNK
        self.calls = 0

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def check(self) -> None:
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            raise _Timeout

    def solve(self, solver: Any, assumptions: list[int]) -> bool:
        """One SAT call, in conflict-budget chunks so the deadline is honoured."""
        self.calls += 1
        if self.deadline is None:
            return solver.solve(assumptions=assumptions)
        while True:
            self.check()
            solver.conf_budget(self.chunk)
            t = time.perf_counter()
            res = solver.solve_limited(assumptions=assumptions)
            dt = time.perf_counter() - t
            if res is not None:
                return res
            if dt < 0.05:
                self.chunk = min(self.chunk * 2, 1_000_000)
            elif dt > 0.3:
                self.chunk = max(self.chunk // 2, 100)


# ---------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------

def _relabel(G: nx.Graph, labels: list[Hashable]) -> nx.Graph:
    """Nodes 0..k-1 in slot order, original labels."""
    order = sorted(G.nodes)
    index = {v: k for k, v in enumerate(order)}
    H: nx.Graph = nx.Graph()
    for v in order:
        H.add_node(index[v], label=labels[G.nodes[v]['label']])
    H.add_edges_from((index[u], index[v]) for u, v in G.edges)
    return H


def _label_iso(G1: nx.Graph, G2: nx.Graph) -> bool:
    if G1.number_of_nodes() != G2.number_of_nodes() or \
            G1.number_of_edges() != G2.number_of_edges():
        return False
    return nx.is_isomorphic(G1, G2, node_match=lambda a, b: a['label'] == b['label'])


def _check_solver(name: Any) -> str:
    from pysat.solvers import SolverNames

    known = {alias for key, aliases in vars(SolverNames).items()
             if not key.startswith('_') and isinstance(aliases, tuple) for alias in aliases}
    if not isinstance(name, str) or name not in known:
        raise InputError(f'unknown SAT solver {name!r}; one of {sorted(known)}')
    return name


def _solve_n1(labels: list, connected: bool, minimize_edges: bool, t0: float) -> ExactResult:
    """n = 1: one vertex per label; 1-grams do not constrain the edges at all."""
    k = len(labels)
    G: nx.Graph = nx.Graph()
    G.add_nodes_from((i, {'label': x}) for i, x in enumerate(labels))
    if connected:  # a path (a tree: fewest edges)
        G.add_edges_from((i, i + 1) for i in range(k - 1))
    alt = G.copy()
    if connected and k >= 3:
        alt.add_edge(0, k - 1)    # the cycle: same 1-grams
        if minimize_edges:        # a star centred elsewhere: another tree
            alt = nx.star_graph(k - 1)
            nx.set_node_attributes(alt, dict(enumerate(labels)), 'label')
    elif not connected and k >= 2 and not minimize_edges:
        alt.add_edge(0, 1)
    unique = nx.utils.graphs_equal(alt, G)
    return ExactResult('optimal', G, k, k, unique, time.perf_counter() - t0,
                       label_lower_bounds={x: 1 for x in labels},
                       alternative=None if unique else alt,
                       reason='n = 1: one vertex per label; edges are unconstrained')


def solve_exact(gamma: Iterable[Sequence[Hashable]], n: int, *,
                time_limit: float | None = None, check_unique: bool = True,
                max_vertices: int | None = None, connected: bool = True,
                minimize_edges: bool = False, solver: str = 'cadical153',
                max_solutions: int = 10_000) -> ExactResult:
    """Smallest loop-free map ``G`` with ``Grams(G, n) == Γ``, with a minimality proof.

    The search, the minimality proof and the uniqueness check are over maps without
    self-loops (simple undirected graphs), as the SLS builds them and as the place
    detector's one event per visit implies.

    Parameters
    ----------
    gamma : iterable of tuple
        The gram set ``Γ``: tuples of ``n`` hashable (discrete) labels.
    n : int
        Gram length (odd, ``>= 1``).
    time_limit : float, optional
        Wall-clock seconds.  Past it the answer is ``'unknown'`` with the best
        map found so far and the proved lower bound.  None: no limit.
    check_unique : bool
        Also decide whether the smallest map is unique up to label
        isomorphism (enumerates optimal models; sets ``unique``).
    max_vertices : int, optional
        Largest map size considered; if no consistent map has at most this
        many vertices the status is ``'infeasible'``.  Default: the number of
        grams up to reversal times ``n`` (a consistent map always has a
        consistent induced subgraph of at most that size, the union of one
        witness walk per gram; with ``connected`` the bound is a heuristic).
    connected : bool
        Require the map to be connected (the paper's topological maps are).
    minimize_edges : bool
        Among the maps with fewest vertices, also minimise the number of
        edges (an edge all of whose walks are already explained elsewhere is
        otherwise free, which makes many smallest maps non-unique).  The
        uniqueness check then refers to maps with fewest vertices *and*
        fewest edges among those.
    solver : str
        pysat solver name (``'cadical153'``, ``'glucose4'``, ...).
    max_solutions : int
        Cap on optimal models enumerated by the uniqueness check; when it is
        reached ``unique`` stays None.

    Returns
    -------
    ExactResult
        See :class:`ExactResult`.  Node ids of ``graph`` are ``0 .. size-1``.

    Raises
    ------
    InputError
        Empty ``Γ``, mixed gram lengths, lengths different from ``n``, even or
        non-positive ``n``, unhashable or NaN labels, an unknown ``solver``, or bad
        ``time_limit`` (not a number >= 0), ``max_vertices`` or ``max_solutions`` (not
        integers >= 1; numpy numbers count), or ``check_unique``, ``connected`` or
        ``minimize_edges`` not a bool.

    Notes
    -----
    ``Γ`` must be closed under reversal and under re-walking a gram's own
    path (every graph's gram set is); otherwise the answer is immediately
    ``'infeasible'``.  See the module docstring for the encoding.

    A map with self-loops can be consistent with fewer vertices than the answer:
    ``{('A', 'A', 'A')}`` is the gram set of one ``A`` with a loop, and the answer is
    the loop-free ``A - A`` (second example).

    Examples
    --------
    >>> res = solve_exact({('A', 'B', 'A'), ('B', 'A', 'B')}, 3)
    >>> res.status, res.size, res.unique
    ('optimal', 2, True)
    >>> res = solve_exact({('A', 'A', 'A')}, 3)
    >>> res.size, nx.number_of_selfloops(res.graph)
    (2, 0)
    """
    clock = _Clock(time_limit)
    solver = _check_solver(solver)
    max_solutions = whole('max_solutions', max_solutions)
    check_unique = bool(flag('check_unique', check_unique))
    connected = bool(flag('connected', connected))
    minimize_edges = bool(flag('minimize_edges', minimize_edges))
    codes, labels = _normalise(gamma, n)
    n = check_n(n)
    if max_vertices is not None:
        max_vertices = whole('max_vertices', max_vertices)
    if n == 1:
        res = _solve_n1(labels, connected, minimize_edges, clock.t0)
        if max_vertices is not None and res.size is not None and res.size > max_vertices:
            return ExactResult('infeasible', None, None, res.size, None, clock.elapsed(),
                               label_lower_bounds=res.label_lower_bounds,
                               reason=f'needs {res.size} > max_vertices vertices')
        if not check_unique:               # as for n > 1: None when not asked
            res.unique, res.alternative = None, None
        return res
    result = ExactResult('unknown', None, None, len(labels), None, 0.0)
    try:
        _solve(codes, labels, n, result, clock, max_vertices=max_vertices,
               connected=connected, check_unique=check_unique,
               minimize_edges=minimize_edges, solver=solver, max_solutions=max_solutions)
    except _Timeout:
        result.reason = result.reason or 'time limit reached'
        if result.status == 'optimal':  # uniqueness (or the edge minimum) undecided
            result.unique = None
        else:
            result.status = 'unknown'
    return _finish(result, clock)


def _solve(codes: set, labels: list, n: int, result: ExactResult, clock: _Clock, *,
           max_vertices: int | None, connected: bool, check_unique: bool,
           minimize_edges: bool, solver: str, max_solutions: int) -> None:
    """Fill ``result``; raises ``_Timeout`` past the deadline."""
    bad = _closure_violation(codes, n, len(labels), clock)
    if bad is not None:
        missing = tuple(labels[x] for x in bad)
        result.status = 'infeasible'
        result.reason = (f'gram {missing!r} is produced by every graph realising the '
                         'others but is not in gamma')
        return
    an = _analyse(codes, n, len(labels), clock)
    label_lb = {c: len(an.independent[c]) for c in range(len(labels))}
    lb = sum(label_lb.values())
    limit = max_vertices if max_vertices is not None else len(an.orbits) * n
    result.label_lower_bounds = {labels[c]: k for c, k in label_lb.items()}
    result.lower_bound = lb
    if lb > limit:
        result.status = 'infeasible'
        result.reason = f'at least {lb} vertices needed, max_vertices = {limit}'
        return
    slack = 0
    k = lb  # smallest size not yet refuted
    while True:
        top = min(lb + slack, limit)
        caps = {c: label_lb[c] + (top - lb) for c in label_lb}
        clock.check()
        model = _Model(an, caps, solver, connected, top - lb, clock)
        _log.debug('model: slack %d, %d slots, %d vars, %d clauses',
                   top - lb, len(model.slots), model.nvars, model.n_clauses)
        try:
            found = _search(model, an, k, top, clock, result, labels, n,
                            check_unique, max_solutions, minimize_edges)
        finally:
            model.solver.delete()
        if found:
            return
        k = top + 1
        result.lower_bound = k
        if top >= limit:
            result.status = 'infeasible'
            result.reason = f'no n-consistent map with at most {limit} vertices'
            return
        slack = max(1, 2 * slack)


def _finish(result: ExactResult, clock: _Clock) -> ExactResult:
    result.seconds = clock.elapsed()
    result.sat_calls = clock.calls
    return result


def _solve_connected(model: _Model, clock: _Clock, assumptions: list[int],
                     result: ExactResult) -> nx.Graph | None:
    """SAT call repeated with connectivity cuts; the slot graph or None if UNSAT."""
    while True:
        if not clock.solve(model.solver, assumptions):
            return None
        G, _ = model.decode(model.solver.get_model())
        if model.connected and nx.number_connected_components(G) > 1:
            result.connectivity_cuts += model.cut(G)
            continue
        return G


def _search(model: _Model, an: _Analysis, k: int, top: int, clock: _Clock,
            result: ExactResult, labels: list, n: int, check_unique: bool,
            max_solutions: int, minimize_edges: bool) -> bool:
    """Search sizes ``k .. top`` in one model; True when the optimum was found."""
    for size in range(k, top + 1):
        assumptions = model.bound(size - model.n_mandatory)
        G = _solve_connected(model, clock, assumptions, result)
        if G is None:
            result.lower_bound = size + 1
            continue
        model.best = G
        best = model.graph(G, labels)
        result.status, result.graph, result.size = 'optimal', best, best.number_of_nodes()
        result.lower_bound = result.size
        if minimize_edges:
            assumptions = _fewest_edges(model, clock, assumptions, result, labels)
        if check_unique:
            _uniqueness(model, assumptions, clock, result, labels, max_solutions)
        return True
    return False


def _fewest_edges(model: _Model, clock: _Clock, assumptions: list[int],
                  result: ExactResult, labels: list) -> list[int]:
    """Lower the edge count of ``result.graph`` to the minimum at its size.

    Returns the assumptions that pin "at most that many edges".  A timeout
    leaves ``result.graph`` at the best edge count found so far.
    """
    from pysat.card import ITotalizer

    assert result.graph is not None         # the search found it
    m = result.graph.number_of_edges()
    tot = ITotalizer(lits=model.edge_vars, ubound=m, top_id=model.nvars)
    model.solver.append_formula(tot.cnf.clauses)
    model.nvars = max(model.nvars, tot.top_id)
    while m > 0:
        bound = assumptions + [-tot.rhs[m - 1]]
        G = _solve_connected(model, clock, bound, result)
        if G is None:
            break
        model.best = G
        result.graph = model.graph(G, labels)
        m = result.graph.number_of_edges()
    if m >= len(tot.rhs):
        return assumptions
    return assumptions + [-tot.rhs[m]]


def _uniqueness(model: _Model, assumptions: list[int], clock: _Clock,
                result: ExactResult, labels: list, max_solutions: int) -> None:
    model.block(model.best)
    checked = 1
    while checked < max_solutions:
        G = _solve_connected(model, clock, assumptions, result)
        if G is None:
            result.unique = True
            result.solutions_checked = checked
            return
        checked += 1
        other = model.graph(G, labels)
        assert result.graph is not None     # the search found it
        if not _label_iso(other, result.graph):
            result.unique = False
            result.alternative = other
            result.solutions_checked = checked
            return
        model.block(G)
    result.solutions_checked = checked
    result.reason = f'uniqueness undecided after {checked} isomorphic models'


def solve_exact_history(history: Sequence[Hashable], n: int, **kwargs: Any) -> ExactResult:
    """:func:`solve_exact` on ``Γ = Grams(H, n)`` of a label history.

    Parameters
    ----------
    history : sequence
        Discrete labels in visiting order (length ``>= n``).
    n : int
        Gram length (odd, ``>= 1``).
    **kwargs
        Passed to :func:`solve_exact`.

    Returns
    -------
    ExactResult
        As :func:`solve_exact`.

    Raises
    ------
    InputError
        On a bad ``n``, a history that is not a sequence or is shorter than ``n``, a
        keyword :func:`solve_exact` does not take, or anything it rejects.
    """
    known = [p for p in inspect.signature(solve_exact).parameters if p not in ('gamma', 'n')]
    unknown = sorted(set(kwargs) - set(known))
    if unknown:
        raise InputError(f'solve_exact_history got unknown keyword(s) {", ".join(unknown)}; '
                         f'known: {", ".join(known)}')
    return solve_exact(grams_of_history(history, n), n, **kwargs)


def identifiable(G_env: nx.Graph, n: int, *, time_limit: float | None = None,  # noqa: N803
                 connected: bool | None = None, minimize_edges: bool = False,
                 solver: str = 'cadical153') -> bool | None:
    """Whether ``G_env`` is the unique smallest n-consistent map of its own grams.

    This is the ceiling of every Occam (fewest-vertices) induction method on
    exhaustive noise-free data: it can only return a map isomorphic to
    ``G_env`` if no smaller map and no other map of the same size explains
    ``Grams(G_env, n)``.

    Parameters
    ----------
    G_env : networkx.Graph
        Environment graph; node attribute ``label`` (hashable).
    n : int
        Gram length (odd, ``>= 1``).
    time_limit : float, optional
        Wall-clock seconds; past it the answer is None.
    connected : bool, optional
        Only consider connected maps.  Default: whether ``G_env`` is connected.
    minimize_edges : bool
        Break ties between smallest maps by the number of edges (see
        :func:`solve_exact`).  False (default): any extra edge whose walks add
        no new gram makes ``G_env`` unidentifiable.
    solver : str
        pysat solver name.

    Returns
    -------
    bool or None
        True iff the smallest consistent map (fewest vertices; then fewest
        edges with ``minimize_edges``) is unique and label-isomorphic to
        ``G_env``; None if undecided within the time limit.

    Raises
    ------
    InputError
        If ``G_env`` is empty, directed, a multigraph, has self-loops or
        unlabelled nodes, ``n`` is invalid, ``connected`` is not a bool or None, or
        :func:`solve_exact` rejects ``time_limit``, ``minimize_edges`` or ``solver``.

    Examples
    --------
    >>> G = nx.path_graph(3)
    >>> nx.set_node_attributes(G, dict(zip(G, 'ABC')), 'label')
    >>> identifiable(G, 3)
    True
    """
    if not isinstance(G_env, nx.Graph) or G_env.number_of_nodes() == 0:
        raise InputError('G_env must be a non-empty networkx.Graph')
    if G_env.is_directed() or G_env.is_multigraph():
        raise InputError('G_env must be a simple undirected graph')
    n = check_n(n)
    if any(u == v for u, v in G_env.edges):
        raise InputError('G_env must not have self-loops')
    connected = flag('connected', connected, none=True)
    if connected is None:
        connected = nx.is_connected(G_env)
    gamma = grams_of_graph(G_env, n)
    if n > 1 and (not gamma or any(G_env.degree(v) == 0 for v in G_env)):
        return False  # isolated vertices leave no n-grams: never recoverable
    res = solve_exact(gamma, n, time_limit=time_limit, check_unique=True,
                      max_vertices=G_env.number_of_nodes(), connected=connected,
                      minimize_edges=minimize_edges, solver=solver)
    if res.status == 'infeasible':
        # decided: no map of at most |V| vertices qualifies (G_env itself is no
        # connected map when connected=True is asked of a disconnected one)
        return False
    if res.status != 'optimal':
        return None
    assert res.size is not None and res.graph is not None   # optimal: a map was found
    if res.size < G_env.number_of_nodes():
        return False
    if minimize_edges and res.graph.number_of_edges() < G_env.number_of_edges():
        return False
    if res.unique is None:
        return None
    return bool(res.unique) and _label_iso(res.graph, _plain(G_env))


def _plain(G: nx.Graph) -> nx.Graph:
    H: nx.Graph = nx.Graph()
    H.add_nodes_from((v, {'label': d['label']}) for v, d in G.nodes(data=True))
    H.add_edges_from(G.edges)
    return H
