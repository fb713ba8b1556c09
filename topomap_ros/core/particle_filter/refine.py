"""The refinement: a greedy local search on the log target after the last observation.

:func:`refine_assignment` (and ``ParticleFilter.best(refine=True)``) improve an
assignment by single-step reassignments, vertex merges and splits and a hard-EM (Viterbi)
step (:class:`_Partition`), optionally with an iterated local search and, with the
unseen-gram term (:class:`_GramTerm`), a look-ahead search. The package's docstring says
why the filter needs it and what each part measured.
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Iterator, Sequence
from typing import Any, TypeVar

import numpy as np

from topomap_ros.core._args import history_list, make_rng
from topomap_ros.core.grams import walks_of_adjacency
from topomap_ros.core.particle_filter.spaces import default_params, label_features
from topomap_ros.core.particle_filter.hausdorff import _walk_gram_distances, _windows
from topomap_ros.core.particle_filter.common import (
    SeedLike, _check_gram, _check_history, _check_iters, _check_target, _grow, _log_deg,
    _walk_of_assignment)

#: Label-term magnitudes: one per candidate, or a single one.
_Magnitude = TypeVar('_Magnitude', np.ndarray, float)


#: Walk length of the unseen-gram term of the refinement (:class:`_GramTerm`).
GRAM_N = 3
#: Saturation (squared label distance in units of sigma_l^2) of the unseen-gram term.
GRAM_SCALE = 8.0
#: Pair splits (two adjacent vertices split together) the look-ahead search tries per
#: round, the best by the score without the gram term (:meth:`_Partition.deep_search`).
#: 10 and 30 gave the same isomorphic counts on 200 tuning traversals (colour 52 / 56,
#: fused 108 / 107) at 1.5 times the cost for 30.
PAIR_SPLITS = 10


#: Default rounds of the iterated local search of the refinement (perturb the best
#: assignment, local search, keep it if it scores higher; ``search_iters`` of
#: :func:`induce_pf`). 0 = off: on 200 colour traversals 30 rounds raised the number of
#: maps scoring at least as high as the truth from 147 to 166 but not the isomorphic
#: count (6 -> 4), i.e. the higher-scoring maps it finds are wrong maps (module
#: docstring), at 5 times the refinement cost.
REFINE_ITERS = 0


def whitened_labels(xs: np.ndarray, assignment: Sequence[int]) -> np.ndarray:
    """Label features whitened by their within-vertex covariance under an assignment.

    The hard-EM label metric of :func:`induce_pf` (``whiten_labels``): the pooled
    covariance of the observations' deviations from their vertex means, shrunk towards
    a scaled identity by the oracle approximating shrinkage (OAS; Chen, Wiesel, Eldar &
    Hero 2010), since about 100 observations in 125 dimensions make it singular. The
    whitened features are rescaled so that the assignment's within-vertex sum of
    squares is what it was, i.e. the label term keeps its unit. A 1-D history is
    returned unchanged.

    Parameters
    ----------
    xs : ndarray (T, D)
        Label features (:func:`label_features` of the history).
    assignment : sequence of int
        The vertex of every step.

    Returns
    -------
    ndarray (T, D)
        ``xs`` times a fixed (D, D) matrix; ``xs`` itself if no vertex has two
        observations or D is 1.
    """
    xs = np.asarray(xs, float)
    _, a = np.unique(np.asarray(assignment), return_inverse=True)
    k = int(a.max()) + 1
    dof = len(a) - k
    if xs.shape[1] == 1 or dof < 1:
        return xs
    cnt = np.bincount(a, minlength=k).astype(float)
    means = np.zeros((k, xs.shape[1]))
    np.add.at(means, a, xs)
    R = xs - (means / cnt[:, None])[a]
    ss = float((R ** 2).sum())
    if not ss > 0:
        return xs
    S = R.T @ R / dof
    p = S.shape[0]
    mu = float(np.trace(S)) / p
    alpha = float((S ** 2).mean())
    den = (dof + 1.0) * (alpha - mu ** 2 / p)
    rho = 1.0 if den <= 0 else min((alpha + mu ** 2) / den, 1.0)
    ev, U = np.linalg.eigh((1 - rho) * S + rho * mu * np.eye(p))
    W = U / np.sqrt(np.maximum(ev, ev.max() * 1e-12))
    W *= math.sqrt(ss / float(((R @ W) ** 2).sum()))
    return xs @ W


class _GramTerm:
    """Soft count of the map walks whose label sequence the history never showed.

    For every walk w of ``n`` vertices of the map (U-turns allowed), ``g(w)`` is the
    squared label distance (units of sigma_l^2) of its label sequence to the nearest
    n-gram of the history, taken as the largest over the n positions (the max-norm of
    Eq. 12); the term is ``-weight * sum_w min(1, g(w) / scale)``. Seen walks cost
    little, walks the history never showed cost ``weight`` each; a merge of look-alike
    places creates walks that cross between their neighbourhoods, which the history
    never made.
    """

    def __init__(self, xs: np.ndarray, n: int, weight: float, scale: float,
                 inv_var: float) -> None:
        self.xs = np.asarray(xs, float)
        self.n, self.weight = n, weight
        self.limit = scale / inv_var  # squared feature distance that saturates
        self.G = len(self.xs) - n + 1
        self._xx = np.einsum('ij,ij->i', self.xs, self.xs)

    def value(self, mu: np.ndarray, adj: np.ndarray) -> float:
        """The term for vertex labels ``mu`` (k, D) and adjacency ``adj`` (k, k)."""
        if self.weight == 0 or self.G <= 0 or len(mu) == 0:
            return 0.0
        walks = walks_of_adjacency(adj, self.n)
        if not len(walks):
            return 0.0
        d2 = self._xx[None, :] - 2.0 * mu @ self.xs.T + np.einsum('ij,ij->i', mu, mu)[:, None]
        dg = _windows(d2, self.n, self.G)
        g = _walk_gram_distances(dg, walks)
        unseen = np.minimum(1.0, np.maximum(g.min(axis=1), 0.0) / self.limit)
        return -self.weight * float(unseen.sum())


def _skip_sets(vertices: Sequence[int], most: int) -> list[tuple[int, ...]]:
    """Every set of at most ``most`` of ``vertices`` (the empty one first), smallest first."""
    return [c for k in range(most + 1) for c in itertools.combinations(vertices, k)]


def _link_groups(ends: Sequence[Sequence[int]], feats: np.ndarray,
                 skip: Sequence[int] = ()) -> np.ndarray:
    """Groups of items (visits, excursions) by the outside vertices they connect.

    Item i touches the vertices ``ends[i]``; two vertices are joined when one item
    touches both (union-find), except vertices in ``skip``, which join nothing. An item
    that touches only skipped vertices joins the group whose mean of ``feats`` (one
    row per item) is nearest. Returns one group index per item (-1: no group at all).
    """
    parent: dict[int, int] = {}
    skipped = set(skip)

    def find(z: int) -> int:
        while parent[z] != z:
            parent[z] = parent[parent[z]]
            z = parent[z]
        return z
    sides = []
    for e in ends:
        nb = [z for z in e if z not in skipped]
        sides.append(nb)
        for z in nb:
            parent.setdefault(z, z)
        for z in nb[1:]:
            parent[find(nb[0])] = find(z)
    rank = {r: i for i, r in enumerate(sorted({find(z) for z in parent}))}
    group = np.array([rank[find(nb[0])] if nb else -1 for nb in sides])
    free = np.flatnonzero(group < 0)
    if len(rank) > 1 and len(free):
        means = np.stack([feats[group == r].mean(axis=0) for r in range(len(rank))])
        group[free] = ((feats[free][:, None, :] - means[None]) ** 2).sum(axis=2).argmin(axis=1)
    return group


class _Partition:
    """An assignment with the sufficient statistics of the log target (no consistency).

    With ``gram`` the score also holds the unseen-gram term (:class:`_GramTerm`).
    """

    #: Skip the reassignments and merges that a vectorised bound shows cannot raise the
    #: score (:meth:`_reassign_screen`, :meth:`_merge_screen`); off, every candidate is
    #: evaluated on its own (the reference the screens are tested against).
    screen = True

    def __init__(self, xs: np.ndarray, a: np.ndarray, inv_var: float, log_psi: float,
                 walk_weight: float, edge_cost: float = 0.0,
                 gram: _GramTerm | None = None) -> None:
        self.xs = np.asarray(xs, float)
        self.a = np.asarray(a, dtype=np.int64).copy()
        self.inv_var, self.log_psi, self.lw = inv_var, log_psi, walk_weight
        self.edge_cost = edge_cost
        self.gram = gram if gram is not None and gram.weight > 0 else None
        self.T = len(self.a)
        self._xx = np.einsum('ij,ij->i', self.xs, self.xs)
        self.rebuild()

    def rebuild(self) -> None:
        a, xs = self.a, self.xs
        cap = max(int(a.max()) + 2, getattr(self, 'cap', 0))
        self.cap = cap
        self.c = np.bincount(a, minlength=cap).astype(float)
        onehot = np.zeros((cap, len(a)))
        onehot[a, np.arange(len(a))] = 1.0
        self.s1 = onehot @ xs
        self.sq = onehot @ self._xx
        N = np.bincount(a[:-1] * cap + a[1:], minlength=cap * cap).reshape(cap, cap)
        self.N = N + N.T
        self.dep = np.bincount(a[:-1], minlength=cap).astype(float)

    def _ensure(self, v: int) -> None:
        if v >= self.cap:
            ncap = v + 2
            self.c = _grow(self.c, ncap, (0,))
            self.s1 = _grow(self.s1, ncap, (0,))
            self.sq = _grow(self.sq, ncap, (0,))
            self.N = _grow(self.N, ncap, (0, 1))
            self.dep = _grow(self.dep, ncap, (0,))
            self.cap = ncap

    def total(self) -> float:
        alive = self.c > 0
        c = self.c[alive]
        ss = self.sq[alive] - np.einsum('ij,ij->i', self.s1[alive], self.s1[alive]) / c
        deg = (self.N > 0).sum(axis=1)
        walk = float((self.dep * _log_deg(self.cap + 1)[deg]).sum()) if self.lw else 0.0
        return (-float(ss.sum()) * self.inv_var + int(alive.sum()) * self.log_psi
                - self.lw * walk - self.edge_cost * 0.5 * float(deg.sum())
                + self.gram_value())

    def gram_value(self) -> float:
        """The unseen-gram term of the current map (0 without one)."""
        if self.gram is None:
            return 0.0
        alive = np.flatnonzero(self.c > 0)
        mu = self.s1[alive] / self.c[alive, None]
        return self.gram.value(mu, self.N[np.ix_(alive, alive)] > 0)

    def _move(self, t: int, b: int) -> None:
        a = self.a
        u = int(a[t])
        self._ensure(b)
        x = self.xs[t]
        xx = float(x @ x)
        self.c[u] -= 1
        self.s1[u] -= x
        self.sq[u] -= xx
        self.c[b] += 1
        self.s1[b] += x
        self.sq[b] += xx
        if t > 0:
            p = int(a[t - 1])
            self.N[p, u] -= 1
            self.N[u, p] -= 1
            self.N[p, b] += 1
            self.N[b, p] += 1
        if t < self.T - 1:
            q = int(a[t + 1])
            self.N[q, u] -= 1
            self.N[u, q] -= 1
            self.N[q, b] += 1
            self.N[b, q] += 1
            self.dep[u] -= 1
            self.dep[b] += 1
        a[t] = b

    def _free_vertex(self) -> int:
        dead = np.flatnonzero(self.c == 0)
        return int(dead[0]) if len(dead) else self.cap

    def sweep_reassign(self, current: float, window: float = 12.0,
                       exact: bool = True) -> tuple[float, bool]:
        """Move single steps to the vertex (or a new one) that raises the score most.

        The score change of every candidate is computed in closed form from the
        sufficient statistics (label term of the two vertices, the degrees and
        departures of the at most four vertices involved, the prior), vectorised over
        the candidates; the accepted move is applied with :meth:`_move`. The returned
        score is recomputed with :meth:`total` unless ``exact`` is False (then it is the
        start plus the sum of the closed-form gains). With the unseen-gram term the sweep is
        kept only if the full score rises (:meth:`_sweep_reassign_gram`).

        Few steps move in a sweep (under 1 % on Wean Hall traversals), so the steps that
        cannot move are found first, a run of steps at a time, by
        :meth:`_reassign_screen` (unless :attr:`screen` is off). Moves come in clusters,
        so after one the next few steps (2 to 64) are evaluated one by one before the
        screened runs grow again. The moves made are the same as without the screen.
        """
        if self.gram is not None:
            return self._sweep_reassign_gram(current, window)
        improved = False
        a = self.a
        T = self.T
        lw, ec = self.lw, self.edge_cost
        # x * log(deg) by table lookup: degrees are integers <= T + 1 (+2 gained edges)
        logd = _log_deg(T + 4)
        logl = logd.tolist()
        stale = True
        todo: list[int] = []   # steps to evaluate, last first
        scanned = 0            # the first step not yet in a run
        chunk = T              # steps in the next run: short after a move, growing again
        after = 2              # steps evaluated one by one after a move
        screened = False       # whether the current run of steps is screened
        moved = False          # a step moved: the next run is evaluated one by one
        while True:
            if stale:  # the vertex set, means and degrees change only when a step moves
                free = self._free_vertex()
                self._ensure(free)  # its zero row is the candidate "new vertex"
                alive = np.flatnonzero(self.c > 0)
                cb = self.c[alive]
                mu = self.s1[alive] / cb[:, None]
                shrink = cb / (cb + 1) * self.inv_var
                N = self.N
                deg = (N > 0).sum(axis=1)
                degl = deg.tolist()
                stale = False
                todo = []
            if not todo:
                if scanned >= T:
                    break
                # a run at a time: a move makes the rest of a screen stale, so the run
                # after a move is short and evaluated step by step
                stop = min(T, scanned + chunk) if self.screen else T
                screened, moved = self.screen and not moved, False
                if screened:
                    best, margin = self._reassign_screen(scanned, stop, free, alive, mu,
                                                         shrink, deg, window, logd)
                    todo = (scanned + np.flatnonzero(~(best <= 1e-9 - margin))).tolist()[::-1]
                else:
                    todo = list(range(stop - 1, scanned - 1, -1))
                scanned = stop
                chunk *= 4
                continue
            t = todo.pop()
            u = int(a[t])
            x = self.xs[t]
            cu = self.c[u]
            if cu > 1:
                mu_wo = (self.s1[u] - x) / (cu - 1)
                d = x - mu_wo
                gain_u = (cu - 1) / cu * float(d @ d) * self.inv_var
            else:
                gain_u = 0.0
            diff = x[None, :] - mu
            lab = gain_u - shrink * np.einsum('ij,ij->i', diff, diff)
            p = int(a[t - 1]) if t > 0 else -1
            q = int(a[t + 1]) if t < T - 1 else -1
            ok = (alive != u) & (alive != p) & (alive != q) & (lab > -window)
            B = alive[ok]
            lab = lab[ok]
            new = cu > 1
            if not len(B) and not new:
                continue
            dec: dict[int, int] = {}
            if p >= 0:
                dec[p] = dec.get(p, 0) + 1
            if q >= 0:
                dec[q] = dec.get(q, 0) + 1
            step = 1 if q >= 0 else 0
            if new:
                B = np.append(B, free)
                lab = np.append(lab, gain_u + self.log_psi)
            elif cu == 1:  # u disappears
                lab = lab - self.log_psi
            Nb = N[B]
            deg_b = deg[B]
            dep_b = self.dep[B]
            lost_u = sum(1 for w, k in dec.items() if N[u, w] == k)
            deg_u = degl[u] - lost_u
            dep_u = float(self.dep[u])
            dW = (dep_u - step) * logl[deg_u] - dep_u * logl[degl[u]]
            # change of the number of edge ends (only the edge prior needs it)
            dD = float(deg_u - degl[u])
            gain_b = np.zeros(len(lab), dtype=np.int64)
            for w, k in dec.items():
                gw = (Nb[:, w] == 0).astype(np.int64)
                gain_b += gw
                dw_deg = gw - int(N[w, u] == k)
                dep_w = self.dep[w]
                dW = dW + dep_w * logd[degl[w] + dw_deg] - dep_w * logl[degl[w]]
                if ec:
                    dD = dD + dw_deg
            dW = dW + (dep_b + step) * logd[deg_b + gain_b] - dep_b * logd[deg_b]
            gain = lab - lw * dW
            if ec:
                gain = gain - ec * 0.5 * (dD + gain_b)
            j = int(np.argmax(gain))
            if gain[j] > 1e-9:
                v = int(B[j])
                self._move(t, v)
                current += float(gain[j])
                improved = True
                stale = True
                # moves that come close together are cheaper found one by one
                after = max(2, after // 2) if screened else min(64, 2 * after)
                scanned, chunk, moved = t + 1, after, True
        if improved and exact:
            current = self.total()
        return current, improved

    def _reassign_screen(self, t0: int, t1: int, free: int, alive: np.ndarray,
                         mu: np.ndarray, shrink: np.ndarray, deg: np.ndarray, window: float,
                         logd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The best gain of a single-step move for every step ``t0 .. t1 - 1``, at once.

        The closed-form gains of :meth:`sweep_reassign`, from the current state (the
        sweep's ``free``, ``alive``, ``mu``, ``shrink`` and ``deg``), over a superset of
        its candidates (the label window widened by 1). Returns the best gains and a
        rounding margin per step, far above the differences between the two
        computations: the sweep skips a step only when its best gain is below the
        threshold by the margin, so it makes the same moves as without the screen (its
        per-step computation still decides every move).
        """
        a, T, N, dep = self.a, self.T, self.N, self.dep
        ts = np.arange(t0, t1)
        u = a[ts]
        X = self.xs[ts]
        cu = self.c[u]
        many = cu > 1
        d = X - (self.s1[u] - X) / np.maximum(cu - 1, 1)[:, None]
        gain_u = np.where(many, (cu - 1) / cu * np.einsum('ij,ij->i', d, d), 0.0) * self.inv_var
        xx = self._xx[ts]
        mm = np.einsum('ij,ij->i', mu, mu)
        d2 = np.maximum(xx[:, None] - 2.0 * X @ mu.T + mm[None, :], 0.0)
        margin = self._screen_margin(np.abs(gain_u)
                                     + 4.0 * self.inv_var * (xx + mm.max(initial=0.0)))
        p = np.where(ts > 0, a[np.maximum(ts - 1, 0)], -1)
        q = np.where(ts < T - 1, a[np.minimum(ts + 1, T - 1)], -1)
        lab = gain_u[:, None] - shrink[None, :] * d2
        ok = ((alive[None, :] != u[:, None]) & (alive[None, :] != p[:, None])
              & (alive[None, :] != q[:, None]) & ~(lab <= -window - 1.0 - margin[:, None]))
        lab = np.where(many[:, None], lab, lab - self.log_psi)  # u disappears
        # the new vertex (the free one, with zero statistics) when u keeps other visits
        B = np.append(alive, free)
        lab = np.concatenate([lab, (gain_u + self.log_psi)[:, None]], axis=1)
        ok = np.concatenate([ok, many[:, None]], axis=1)
        # the walk term: p and q lose the edge to u if this was its last use, and gain
        # one to b if it is new (p == q counts twice)
        step = (q >= 0).astype(float)
        same = (p >= 0) & (p == q)
        has_p, has_q = p >= 0, (q >= 0) & ~same
        pi, qi = np.maximum(p, 0), np.maximum(q, 0)
        lost_p = has_p & (N[u, pi] == 1 + same)
        lost_q = has_q & (N[u, qi] == 1)
        deg_u = deg[u]
        deg_u2 = deg_u - lost_p - lost_q
        dep_u = dep[u]
        dW = ((dep_u - step) * logd[deg_u2] - dep_u * logd[deg_u])[:, None]
        gain_b = np.zeros(lab.shape, dtype=np.int64)
        dD = (deg_u2 - deg_u)[:, None].astype(float)
        for w, has, lost in ((pi, has_p, lost_p), (qi, has_q, lost_q)):
            gw = has[:, None] & (N[B[None, :], w[:, None]] == 0)
            dw = gw.astype(np.int64) - lost[:, None]
            dW = dW + has[:, None] * dep[w][:, None] * (logd[deg[w][:, None] + dw]
                                                        - logd[deg[w]][:, None])
            gain_b += gw
            dD = dD + dw
        dep_b, deg_b = dep[B][None, :], deg[B][None, :]
        dW = dW + (dep_b + step[:, None]) * logd[deg_b + gain_b] - dep_b * logd[deg_b]
        gain = lab - self.lw * dW
        if self.edge_cost:
            gain = gain - self.edge_cost * 0.5 * (dD + gain_b)
        return np.where(ok, gain, -np.inf).max(axis=1), margin

    def _sweep_reassign_gram(self, current: float, window: float) -> tuple[float, bool]:
        """A whole sweep of closed-form single-step moves, kept if the full score rises.

        The unseen-gram term has no closed-form change per move and scoring every
        candidate with it costs O(T) each (90 s instead of 12 s for one 1000-step colour
        history, the same isomorphic count on 200 of 100 steps), so the moves are
        chosen without it and the sweep as a whole is accepted or undone.
        """
        old = self.a.copy()
        with self._without_gram():
            _, improved = self.sweep_reassign(current, window)
        if not improved:
            return current, False
        return self._keep_if_better(old, current)

    @contextlib.contextmanager
    def _without_gram(self) -> Iterator[None]:
        """Score without the unseen-gram term inside the block (cheap ranking of moves)."""
        gram, self.gram = self.gram, None
        try:
            yield
        finally:
            self.gram = gram

    def _keep_if_better(self, old: np.ndarray, current: float) -> tuple[float, bool]:
        """Keep the current assignment if it scores above ``current``, else restore ``old``."""
        s = self.total()
        if s > current + 1e-9:
            return s, True
        self.a = old
        self.rebuild()
        return current, False

    def _try(self, new_a: np.ndarray, current: float) -> tuple[float, bool]:
        old = self.a
        self.a = new_a
        self.rebuild()
        return self._keep_if_better(old, current)

    def sweep_merge(self, current: float) -> tuple[float, bool]:
        """Merge two vertices never visited consecutively, pair by pair, where it gains.

        The pairs whose merge cannot raise the score are skipped first, all at once
        (:meth:`_merge_screen`); the merges made are the same as without it.
        """
        improved = False
        alive = np.flatnonzero(self.c > 0).tolist()
        pairs = [(u, v) for i, u in enumerate(alive) for v in alive[i + 1:]]
        maybe: np.ndarray | None = None
        first = 0
        for k, (u, v) in enumerate(pairs):
            if self.c[u] == 0 or self.c[v] == 0 or self.N[u, v] > 0:
                continue
            if self.screen:
                if maybe is None:  # screen the pairs left, from the current state
                    maybe, first = self._merge_screen(pairs[k:], current), k
                if not maybe[k - first]:
                    continue
            new_a = self.a.copy()
            new_a[new_a == v] = u
            current, ok = self._try(new_a, current)
            if ok:
                improved = True
                maybe = None
        return current, improved

    def _merge_screen(self, pairs: Sequence[tuple[int, int]], current: float) -> np.ndarray:
        """Which merges of ``pairs`` (u, v) might score above ``current``.

        The score change of each merge in closed form, for all pairs at once: the label
        term of the two vertices, one vertex less in the prior, the merged vertex's
        degree and departures, and the common neighbours' lost edge. The unseen-gram
        term has no closed form; it is at most 0, so the merged score without it bounds
        the score with it. A pair is ruled out only when that falls short of the
        threshold of :meth:`_keep_if_better` by a margin far above rounding. Pairs of
        dead or adjacent vertices (skipped by the sweep) and maps with self-loops are
        not ruled out.
        """
        P = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        U, V = P[:, 0], P[:, 1]
        c, N, dep = self.c, self.N, self.dep
        if np.diagonal(N).any():
            return np.ones(len(P), dtype=bool)
        valid = (c[U] > 0) & (c[V] > 0) & (N[U, V] == 0)
        cu, cv = np.maximum(c[U], 1), np.maximum(c[V], 1)
        dmu = self.s1[U] / cu[:, None] - self.s1[V] / cv[:, None]
        dlab = -self.inv_var * cu * cv / (cu + cv) * np.einsum('ij,ij->i', dmu, dmu)
        A = N > 0
        deg = A.sum(axis=1)
        logd = _log_deg(self.T + 4)
        common = A[U] & A[V]
        ncommon = common.sum(axis=1)
        deg_m = deg[U] + deg[V] - ncommon
        lost = dep * (logd[deg] - logd[np.maximum(deg - 1, 0)])  # a neighbour's lost edge
        dW = ((dep[U] + dep[V]) * logd[deg_m] - dep[U] * logd[deg[U]]
              - dep[V] * logd[deg[V]] - common @ lost)
        dD = deg_m - deg[U] - deg[V] - ncommon
        with self._without_gram():
            base = self.total()
        gain = dlab - self.log_psi - self.lw * dW - self.edge_cost * 0.5 * dD
        margin = self._screen_margin(abs(base)
                                     + self.inv_var * float(np.abs(self.sq[c > 0]).sum()))
        return ~valid | ~(base + gain <= current + 1e-9 - margin)

    def _screen_margin(self, labels: _Magnitude) -> _Magnitude:
        """How far below the threshold a screened gain must be to rule its move out.

        Far above the rounding differences between a screen and the per-candidate
        computation: relative to ``labels`` (the magnitudes of the label terms
        involved) and to the largest walk and edge terms of this history.
        """
        T = self.T
        size = (labels + 4.0 * self.lw * (T + 1) * math.log(T + 3)
                + 4.0 * abs(self.edge_cost) * (T + 4))
        return 1e-6 + 1e-9 * size

    def _visit_groups(self, idx: np.ndarray, skip: Sequence[int] = ()) -> np.ndarray:
        """Groups of the visits ``idx`` of a vertex, by the neighbours they connect.

        Two neighbours are joined when a visit goes from one to the other (union-find),
        except through the vertices in ``skip``. A visit whose only neighbours are in
        ``skip`` joins the group with the nearest label mean. Returns one group index
        per visit.
        """
        ends = [[int(self.a[s]) for s in (t - 1, t + 1) if 0 <= s < self.T]
                for t in idx.tolist()]
        return _link_groups(ends, self.xs[idx], skip)

    def sweep_split(self, current: float) -> tuple[float, bool]:
        """Split a vertex whose visits fall into groups that connect disjoint neighbours.

        The groups are tried first over all neighbours, then with the links through
        each single neighbour ignored: two look-alike places merged into one vertex
        usually share a neighbour (1 and 4 of Wean Hall both border 2), which joins all
        their visits into one group otherwise. One group moves to a new vertex; the
        first split that raises the score is kept.
        """
        improved = False
        for v in np.flatnonzero(self.c > 1).tolist():
            nbrs = np.flatnonzero(self.N[v] > 0).tolist()
            for moved in self._split_candidates(v, _skip_sets(nbrs, 1)):
                new_a = self.a.copy()
                new_a[moved] = self._free_vertex()
                current, ok = self._try(new_a, current)
                if ok:
                    improved = True
                    break
        return current, improved

    def _split_candidates(self, v: int, skips: Sequence[Sequence[int]]) -> Iterator[np.ndarray]:
        """The visits of v to move to a new vertex: each group of each skip set in turn."""
        idx = np.flatnonzero(self.a == v)
        for skip in skips:
            group = self._visit_groups(idx, skip)
            if group.max() < 1:  # one group (visits with no other neighbour stay put)
                continue
            for r in range(int(group.max()) + 1):
                moved = idx[group == r]
                if 0 < len(moved) < len(idx):
                    yield moved

    def _merge_candidates(self, window: float) -> Iterator[tuple[int, int]]:
        """Non-adjacent vertex pairs whose label means lie within ``window`` (sigma_l^2)."""
        alive = np.flatnonzero(self.c > 0)
        mu = self.s1[alive] / self.c[alive, None]
        d2 = ((mu[:, None, :] - mu[None, :, :]) ** 2).sum(axis=2) * self.inv_var
        for i, j in zip(*np.triu_indices(len(alive), 1)):
            u, v = int(alive[i]), int(alive[j])
            if d2[i, j] <= window and self.N[u, v] == 0:
                yield u, v

    def deep_search(self, current: float, max_sweeps: int = 30,
                    merge_window: float = 9.0, pair_splits: int | None = None) -> float:
        """Look-ahead moves: a split or merge, then a local search, kept if it ends higher.

        Splits: the groups of :meth:`sweep_split`, also with the links through any two
        neighbours ignored, for vertices with at least 3 visits. Merges: non-adjacent
        vertices whose label means lie within ``merge_window`` squared label spreads.
        Pair splits: the ``pair_splits`` (default :data:`PAIR_SPLITS`) best splits of two
        adjacent vertices together (:meth:`_pair_splits`).
        Coupled merges (two look-alike pairs whose edges coincide in the merged map) are
        undone only by a split followed by a second one, which a greedy search never
        takes because the first lowers the score. Repeats until no move helps; ``current``
        must be the score of the current assignment (a local optimum).
        """
        pair_splits = PAIR_SPLITS if pair_splits is None else pair_splits
        while True:
            for new_a in self._deep_moves(merge_window, pair_splits):
                old = self.a
                self.a = new_a
                self.rebuild()
                s = self.local_search(max_sweeps)
                if s > current + 1e-9:
                    current = s
                    break
                self.a = old
                self.rebuild()
            else:
                return current

    def _deep_moves(self, merge_window: float, pair_splits: int) -> Iterator[np.ndarray]:
        """The candidate assignments of :meth:`deep_search`: splits, merges, pair splits."""
        for v in np.flatnonzero(self.c >= 3).tolist():
            nbrs = np.flatnonzero(self.N[v] > 0).tolist()
            for moved in self._split_candidates(v, _skip_sets(nbrs, 2)):
                new_a = self.a.copy()
                new_a[moved] = self._free_vertex()
                yield new_a
        for u, v in self._merge_candidates(merge_window):
            new_a = self.a.copy()
            new_a[new_a == v] = u
            yield new_a
        yield from self._pair_splits(pair_splits)

    def _pair_splits(self, top: int) -> list[np.ndarray]:
        """Splits of two adjacent vertices together, the ``top`` best without the gram term.

        For adjacent u, v (3 or more visits each) the excursions into {u, v} (maximal
        runs of steps on either) are grouped by the vertices outside at their two ends
        (:func:`_link_groups`, also ignoring any one or two of those); one group's
        excursions move to two new vertices u', v'. A chain of merged look-alike pairs
        (Wean Hall 1/4, 5/7, 3/9) is undone this way one link at a time: splitting one
        merged vertex alone leaves its merged neighbour joined to both halves.
        """
        a, T = self.a, self.T
        cands = []
        for u in np.flatnonzero(self.c >= 3).tolist():
            for v in np.flatnonzero(self.N[u] > 0).tolist():
                if v <= u or self.c[v] < 3:
                    continue
                on = (a == u) | (a == v)
                starts = np.flatnonzero(on & ~np.r_[False, on[:-1]])
                stops = np.flatnonzero(on & ~np.r_[on[1:], False])
                if len(starts) < 2:
                    continue
                ends = [[int(a[t]) for t in (r0 - 1, r1 + 1) if 0 <= t < T]
                        for r0, r1 in zip(starts, stops)]
                feats = np.stack([self.xs[r0:r1 + 1].mean(axis=0)
                                  for r0, r1 in zip(starts, stops)])
                outside = sorted({z for e in ends for z in e})
                seen: set[tuple[int, ...]] = set()
                for skip in _skip_sets(outside, 2):
                    group = _link_groups(ends, feats, skip)
                    for r in range(int(group.max()) + 1 if group.max() >= 1 else 0):
                        sel = tuple(np.flatnonzero(group == r).tolist())
                        if not 0 < len(sel) < len(starts) or sel in seen:
                            continue
                        seen.add(sel)
                        new_a = a.copy()
                        for i in sel:
                            seg = new_a[starts[i]:stops[i] + 1]
                            seg[seg == u] = self.cap          # two unused vertex ids
                            seg[seg == v] = self.cap + 1
                        cands.append(new_a)
        if not cands:
            return []
        # rank by the score without the gram term (cheap), look ahead from the best
        old = self.a
        raw = []
        with self._without_gram():
            for new_a in cands:
                self.a = new_a
                self.rebuild()
                raw.append(self.total())
        self.a = old
        self.rebuild()
        return [cands[i] for i in np.argsort(raw)[::-1][:top]]

    def viterbi_move(self, current: float) -> tuple[float, bool]:
        """Re-decode the whole history on the current map (hard EM step).

        Viterbi over the map's vertices: moves along the map's edges with probability
        1 / deg (the walk term), emissions ``-||x - mean||^2 / sigma_l^2``; the decoded
        assignment uses a subset of the edges, so unused (spurious) edges and vertices
        disappear. Accepted if the log target improves.
        """
        alive = np.flatnonzero(self.c > 0)
        k = len(alive)
        if k < 2:
            return current, False
        mu = self.s1[alive] / self.c[alive, None]
        d2 = (np.einsum('ij,ij->i', self.xs, self.xs)[:, None] - 2 * self.xs @ mu.T
              + np.einsum('ij,ij->i', mu, mu)[None, :])
        E = -np.maximum(d2, 0.0) * self.inv_var
        adj = self.N[np.ix_(alive, alive)] > 0
        deg = np.maximum(adj.sum(axis=1), 1)
        logA = np.where(adj, -self.lw * np.log(deg)[:, None] - self.edge_cost * 0.0, -np.inf)
        delta = E[0].copy()
        back = np.zeros((self.T, k), dtype=np.int64)
        for t in range(1, self.T):
            sc = delta[:, None] + logA
            back[t] = np.argmax(sc, axis=0)
            delta = sc[back[t], np.arange(k)] + E[t]
        path = np.empty(self.T, dtype=np.int64)
        path[-1] = int(np.argmax(delta))
        for t in range(self.T - 1, 0, -1):
            path[t - 1] = back[t, path[t]]
        new_a = alive[path]
        if np.array_equal(new_a, self.a):
            return current, False
        return self._try(new_a, current)

    def perturb(self, rng: np.random.Generator) -> None:
        """A random jump of the iterated local search (the score may drop).

        One of (chosen with equal probability):

        * split: a vertex with at least 4 visits is split in two by a 2-means of its
          visits' labels (undoes a merge of two places whose labels differ);
        * transfer: the visits of a vertex u within a random time window move to
          another vertex v (drawn with a preference for labels close to u's) or to a
          new vertex (undoes a confusion of look-alike places that the filter kept up
          for a stretch of the history, which no single-step move can undo because
          each step alone would add edges).

        Steps whose move would put two consecutive steps on one vertex keep their
        vertex. All randomness comes from ``rng``.
        """
        alive = np.flatnonzero(self.c > 0)
        if int(rng.integers(2)) == 0:
            big = alive[self.c[alive] >= 4]
            if len(big):
                v = int(rng.choice(big))
                idx = np.flatnonzero(self.a == v)
                xv = self.xs[idx]
                cen = xv[rng.choice(len(idx), 2, replace=False)]
                lab = np.zeros(len(idx), dtype=np.int64)
                for _ in range(5):
                    lab = ((xv[:, None, :] - cen[None]) ** 2).sum(axis=2).argmin(axis=1)
                    if lab.min() == lab.max():
                        break
                    cen = np.stack([xv[lab == j].mean(axis=0) for j in range(2)])
                if 0 < lab.sum() < len(lab):
                    self.a[idx[lab == 1]] = self._free_vertex()
                    self.rebuild()
                    return
        if len(alive) < 2:
            return
        several = alive[self.c[alive] >= 2]
        u = int(rng.choice(several)) if len(several) else int(alive[0])
        mu = self.s1[alive] / self.c[alive, None]
        d = ((mu - self.s1[u] / self.c[u]) ** 2).sum(axis=1) * self.inv_var
        w = np.exp(-0.25 * (d - d[alive != u].min()))
        w[alive == u] = 0.0
        w = np.append(w, 0.5 * w.max())  # last: a new vertex
        j = int(rng.choice(len(w), p=w / w.sum()))
        v = int(alive[j]) if j < len(alive) else self._free_vertex()
        L = int(rng.integers(min(5, self.T), self.T + 1))
        t0 = int(rng.integers(0, self.T - L + 1))
        a = self.a
        for t in range(t0, t0 + L):
            if a[t] == u and (t == 0 or a[t - 1] != v) and (t + 1 >= self.T or a[t + 1] != v):
                a[t] = v
        self.rebuild()

    def iterated_search(self, rng: np.random.Generator, iters: int,
                        max_sweeps: int = 30) -> float:
        """Local search, then ``iters`` rounds of perturb + local search from the best.

        Never returns a lower score than the plain local search: a round is kept only
        if it ends higher than the best so far.
        """
        best = self.local_search(max_sweeps)
        best_a = self.a.copy()
        for _ in range(iters):
            self.perturb(rng)
            s = self.local_search(max_sweeps)
            if s > best + 1e-9:
                best, best_a = s, self.a.copy()
            else:
                self.a = best_a.copy()
                self.rebuild()
        self.a = best_a
        self.rebuild()
        return best

    def local_search(self, max_sweeps: int = 30) -> float:
        current = self.total()
        for _ in range(max_sweeps):
            current, i0 = self.viterbi_move(current)
            current, i1 = self.sweep_merge(current)
            current, i2 = self.sweep_split(current)
            current, i3 = self.sweep_reassign(current)
            if not (i0 or i1 or i2 or i3):
                break
        return current

    def compact_assignment(self) -> list[int]:
        relabel: dict[int, int] = {}
        return [relabel.setdefault(int(v), len(relabel)) for v in self.a]


def refine_assignment(assignment: Sequence[int], fingerprints: np.ndarray, *,
                      space: Any = None, psi: float | None = None,
                      sigma_l: float | None = None, walk_weight: float | None = None,
                      edge_cost: float | None = None, gram_weight: float | None = None,
                      gram_n: int = GRAM_N, gram_scale: float = GRAM_SCALE,
                      max_sweeps: int = 30, iters: int = 0,
                      seed: SeedLike = None) -> tuple[list[int], float]:
    """Greedy local search on the filter's log target (without the consistency term).

    The target includes the unseen-gram term (:class:`_GramTerm`) when ``gram_weight``
    (default per kind) is positive.

    Moves: reassign one step to another (or a new) vertex, merge two vertices that are
    never visited consecutively, split a vertex whose visits fall into groups with
    disjoint neighbour sets, re-decode the history by Viterbi on the current map.
    Accepts improvements until none is left. With ``iters`` > 0, then that many rounds
    of an iterated local search (random split / time-window transfer, local search,
    kept only if the score rises; randomness from ``seed``). The result never scores
    lower than the start.

    Parameters
    ----------
    assignment : sequence of hashable
        Start: the map vertex of every step (any ids).
    fingerprints : ndarray (T, D)
        The history (``(T,)`` is read as ``D = 1`` for a one-dimensional ``space``).
    space : fingerprint space, optional
        Inferred from D when omitted (:func:`default_space`).
    psi, sigma_l, walk_weight, edge_cost, gram_weight : float, optional
        As for :class:`ParticleFilter`; defaults per kind (:data:`DEFAULTS`; edge
        cost 0).
    gram_n, gram_scale
        As for :class:`ParticleFilter`.
    max_sweeps : int
        Most sweeps of the local search (each sweep tries every kind of move).
    iters : int
        Rounds of the iterated local search (0: off).
    seed : int, numpy.random.Generator or None
        Randomness of the iterated local search.

    Returns
    -------
    assignment : list of int
        Vertices numbered in order of first use.
    log_score : float
        Its log target without the consistency term (label, prior, walk and edge
        terms, plus the unseen-gram term when ``gram_weight`` is positive).

    Raises
    ------
    InputError
        On a bad history, an assignment that is no sequence (None, a set), of another
        length or one that stays at a vertex, bad ``gram_weight``, ``gram_n``,
        ``gram_scale`` or ``iters``.
    """
    arr, space = _check_history(fingerprints, space)
    ids = history_list(assignment, 'the assignment', 'vertices')
    inv = _walk_of_assignment(ids, len(arr))
    try:                        # sortable ids are numbered in sorted order, as always
        rank = {v: i for i, v in enumerate(sorted(set(ids)))}
        inv = [rank[v] for v in ids]
    except TypeError:           # else in order of first use
        pass
    walk = np.asarray(inv, dtype=np.int64)
    d = default_params(space)
    psi, sigma_l, walk_weight, edge_cost = _check_target(
        d['psi'] if psi is None else psi, d['sigma_l'] if sigma_l is None else sigma_l,
        d['walk_weight'] if walk_weight is None else walk_weight,
        d.get('edge_cost', 0.0) if edge_cost is None else edge_cost)
    gram_weight, gram_n, gram_scale = _check_gram(
        d.get('gram_weight') if gram_weight is None else gram_weight, gram_n, gram_scale)
    phi = label_features(space)
    xs = phi(arr)
    gram = _GramTerm(xs, gram_n, gram_weight, gram_scale,
                     1.0 / sigma_l ** 2) if gram_weight else None
    part = _Partition(xs, walk, 1.0 / sigma_l ** 2, math.log(psi),
                      walk_weight, edge_cost, gram)
    iters = _check_iters(iters)
    if iters:
        part.iterated_search(make_rng(seed), iters, max_sweeps)
    else:
        part.local_search(max_sweeps)
    out = part.compact_assignment()
    part = _Partition(xs, np.asarray(out), 1.0 / sigma_l ** 2,
                      math.log(psi), walk_weight, edge_cost, gram)
    return out, part.total()
