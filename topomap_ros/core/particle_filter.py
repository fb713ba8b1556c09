"""Particle filter over (map, place) for noisy fingerprint histories (paper section 5).

The state of a particle is a topological map (vertices carrying a fingerprint label, the
running mean of the observations assigned to them) and the vertex the robot is at.
Every observation expands each of the N particles into K + 1 children (section 5.1.1):
a move to each of the K existing vertices other than the current one (the edge from the
current vertex is added if it is new) and a move to a new vertex. The children are
weighted (Eq. 10) and resampled back to N.

Target distribution and weights
-------------------------------
The filter tracks, for every particle ``s`` at time t, the log target density ::

    log pi_t(s) =   sum_tau -(d(x_tau, l_{a_tau}) / sigma_l)^2        label term, Eq. 10
                  + (#vertices) * log psi                            Eq. 9
                  - walk_weight * sum_v dep(v) * log deg(v)           random-walk term
                  - (d_H(Gamma, Grams(G_s, n)) / sigma_c)^2          consistency, Eqs. 10-12

where ``a_tau`` is the vertex step tau was assigned to, ``l_v`` the label of v when the
step was assigned (predictive; a new vertex takes the observation as its label, distance
0), ``dep(v)`` the number of departures from v and ``deg(v)`` its degree in the map.

*Weights do not simply multiply the Eq. 10 factor of every step.* The consistency term is
a property of the whole current map, evaluated afresh at every step (as the paper does),
so multiplying it in at every step would count the same map's inconsistency t times.
The filter is a sequential Monte Carlo sampler over the sequence of targets ``pi_t``
(Del Moral, Doucet & Jasra 2006): a child's importance weight is its parent's weight
times ``pi_t(child) / pi_{t-1}(parent)``. The label and prior factors of past steps thus
accumulate, while the consistency factor of the parent is replaced by the child's. The
proposal enumerates all K + 1 children exhaustively, so no proposal density enters.

Deviations from the paper (each switchable; see also ``experiments/pf_tradeoff.py``)
--------------------------------------------------------------------------------
* **Random-walk term** (``walk_weight``, default 1; 0 switches it off). Eq. 9 gives a
  move to an existing vertex the prior 1 whatever the map's edges. We use the uniform
  random walk over the map's neighbours (the traversal model of the paper's own
  simulation, "an arbitrary adjacent vertex") for the moves, 1/deg(v), evaluated with
  the current degrees. It makes merging two places (which raises the degree of the merged
  vertex) and spurious edges cost likelihood on every later pass. The pf-tradeoff study
  shows why: with 100-step traversals a traversal sees only a small share of the graph's
  5-grams, the max-based Hausdorff distance of the *true* map is dominated by walks the
  traversal never made, and it is as large for merged maps as for the true one (often
  larger), so it cannot separate them.
* **Resampling** (``resampling``): default ``'optimal'``, the stratified optimal
  resampling of Fearnhead & Clifford (2003) for exhaustively enumerated discrete children:
  no child is drawn twice, children with large weight are kept deterministically, the
  rest are thinned with a systematic (low-variance) draw. ``'systematic'`` is plain
  systematic resampling of all children to N equal-weight particles (the textbook SIR).
* **Pruning** (``prune``): children whose weight, bounded from above without the
  consistency term (which is <= 0), is below ``exp(-prune)`` times the best child's are
  not scored for consistency and get weight 0. With the default 30 nats this changes
  nothing measurable and saves most Hausdorff evaluations.
* No self-loops: consecutive observations are distinct place visits (a place detector
  emits one event per visit), so a child never stays at the current vertex.

Modes
-----
*replay* (the paper's): ``gamma_env`` holds the n-grams of the whole history (computed
after the exploration) and the history is then replayed step by step. *online*
(``gamma_env=None``): the grams are those of the history so far; the ROS mapper node
runs this, one :meth:`ParticleFilter.update` per observation.

Speed
-----
The per-vertex distances of a particle's labels to every gram position,
``Dg[v, j, k] = d(l_v, Gamma_j[k])``, are kept per particle; a child changes one row
(its target vertex's label) and at most one edge. The Hausdorff distance of a child is
then ``g[w, j] = max_k Dg[w_k, j, k]`` over the child's walk array, with min/max
reductions (Eqs. 11-12). Only children that survive the pruning bound are scored.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core.errors import InputError
from topomap_ros.core.grams import check_n

__all__ = [
    'PFStep', 'PFResult', 'ParticleFilter', 'induce_pf', 'induce_pf_labels',
    'DiscreteSpace', 'VectorSpace', 'default_space', 'DEFAULTS', 'default_params',
    'systematic_resample', 'optimal_resample', 'normalise_log_weights',
    'map_score', 'walks_of_adjacency', 'hausdorff_rows',
]

_log = logging.getLogger(__name__)

SeedLike = int | np.random.Generator | None

#: Default parameters per fingerprint kind (sigma_l in the kind's distance units).
#: Kinds not listed use ``sigma_l = space.scale`` and the ``'*'`` row.
DEFAULTS: dict[str, dict[str, float | None]] = {
    '*': dict(psi=0.05, sigma_c=None, walk_weight=1.0, sigma_l_scale=1.0),
    'sonar_radius': dict(psi=0.05, sigma_c=None, walk_weight=1.0, sigma_l_scale=1.0),
    'rgb_hist_5x5x5': dict(psi=0.05, sigma_c=None, walk_weight=1.0, sigma_l_scale=1.0),
    'sonar_radius+rgb_hist_5x5x5': dict(psi=0.05, sigma_c=None, walk_weight=1.0,
                                        sigma_l_scale=1.0),
    'discrete': dict(psi=0.05, sigma_c=None, walk_weight=1.0, sigma_l_scale=0.3),
}


# ----------------------------------------------------------------------------- spaces

class VectorSpace:
    """A generic fingerprint space: D floats, distance = max-abs over the D components.

    Used when no :class:`~topomap_ros.core.fingerprints.FingerprintSpace` is given and the
    fingerprint length matches no known kind.

    Parameters
    ----------
    dim : int
        Fingerprint length D.
    scale : float
        Typical distance between two recordings of the same place (sets the default
        sigma_l).
    """

    def __init__(self, dim: int, scale: float = 1.0) -> None:
        if int(dim) < 1:
            raise InputError(f'fingerprint length must be >= 1, got {dim}')
        if not (scale > 0 and math.isfinite(scale)):
            raise InputError(f'scale must be positive and finite, got {scale}')
        self.dim = int(dim)
        self.scale = float(scale)
        self.kind = f'vector_{self.dim}'

    def __repr__(self) -> str:
        return f'VectorSpace(dim={self.dim}, scale={self.scale:g})'

    def validate(self, x: object) -> np.ndarray:
        return _validate_array(x, self.dim, self.kind)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.abs(np.asarray(a, float) - np.asarray(b, float)).max(axis=-1)


class DiscreteSpace:
    """Discrete labels as one-hot fingerprints with the total-variation distance.

    The label-noise-free sanity run of the particle filter: a label becomes a one-hot
    vector, so a vertex's running-mean label is the frequency of the labels assigned
    to it, and the distance of an observation to a vertex is ``1 - freq[label]``
    (0 for a pure vertex with the same label, 1 for a different one). Eq. 12 then
    reduces to the 0/1 comparison of discrete grams.

    Parameters
    ----------
    labels : sequence of hashable
        The alphabet (order defines the one-hot positions); duplicates are dropped.

    Examples
    --------
    >>> s = DiscreteSpace(['A', 'B'])
    >>> s.encode(['A', 'B', 'A']).tolist()
    [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]
    >>> s.decode(np.array([0.25, 0.75]))
    'B'
    """

    kind = 'discrete'

    def __init__(self, labels: Sequence[Hashable]) -> None:
        seen: dict[Hashable, int] = {}
        for lab in labels:
            try:
                seen.setdefault(lab, len(seen))
            except TypeError:
                raise InputError(f'discrete labels must be hashable, got {lab!r}') from None
        if not seen:
            raise InputError('discrete space needs at least one label')
        self.labels = list(seen)
        self.index = seen
        self.dim = len(self.labels)
        self.scale = 1.0

    def __repr__(self) -> str:
        return f'DiscreteSpace({self.labels!r})'

    def encode(self, history: Sequence[Hashable]) -> np.ndarray:
        """One-hot rows (T, L) of a label history."""
        try:
            idx = np.fromiter((self.index[h] for h in history), dtype=np.int64)
        except KeyError as exc:
            raise InputError(f'label {exc.args[0]!r} is not in the alphabet') from None
        except TypeError as exc:
            raise InputError(f'labels must be hashable: {exc}') from None
        out = np.zeros((len(idx), self.dim))
        out[np.arange(len(idx)), idx] = 1.0
        return out

    def decode(self, vec: np.ndarray) -> Hashable:
        """The most frequent label of a (mean) one-hot vector."""
        return self.labels[int(np.argmax(vec))]

    def validate(self, x: object) -> np.ndarray:
        return _validate_array(x, self.dim, self.kind)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return 0.5 * np.abs(np.asarray(a, float) - np.asarray(b, float)).sum(axis=-1)


def _validate_array(x: object, dim: int, kind: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f'fingerprint is not numeric: {exc}') from None
    if arr.size == 0:
        raise InputError(f'empty fingerprint (shape {arr.shape}) for kind {kind!r}')
    if arr.ndim not in (1, 2):
        raise InputError(f'fingerprints must be (D,) or (T, D), got shape {arr.shape}')
    if arr.shape[-1] != dim:
        raise InputError(f'fingerprint length {arr.shape[-1]} does not match kind '
                         f'{kind!r} (D = {dim})')
    if not np.all(np.isfinite(arr)):
        raise InputError('fingerprint holds NaN or infinity')
    return arr


def default_space(dim: int) -> Any:
    """The fingerprint space a history of D-long fingerprints most likely comes from.

    D = 1: ``'sonar_radius'``; D = 125: ``'rgb_hist_5x5x5'``; D = 126: the fused kind;
    otherwise a :class:`VectorSpace` (max-abs distance, scale 1).
    """
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    known = {1: 'sonar_radius', 125: 'rgb_hist_5x5x5', 126: 'sonar_radius+rgb_hist_5x5x5'}
    if dim in known:
        return FingerprintSpace(known[dim])
    return VectorSpace(dim)


def default_params(space: Any) -> dict[str, float | None]:
    """Default psi, sigma_l, sigma_c and walk_weight for a space (see :data:`DEFAULTS`)."""
    row = dict(DEFAULTS.get(getattr(space, 'kind', '*'), DEFAULTS['*']))
    scale = float(getattr(space, 'scale', 1.0))
    row['sigma_l'] = row.pop('sigma_l_scale') * scale
    return row


# ------------------------------------------------------------------------- resampling

def normalise_log_weights(logw: np.ndarray) -> np.ndarray:
    """Normalised weights from log-weights with log-sum-exp; all -inf gives uniform."""
    logw = np.asarray(logw, dtype=np.float64)
    if logw.size == 0:
        raise InputError('no weights to normalise')
    if np.any(np.isnan(logw)):
        raise InputError('log-weights hold NaN')
    top = np.max(logw)
    if not np.isfinite(top):  # every weight is zero (or +inf)
        if top > 0:
            w = (logw == np.inf).astype(float)
            return w / w.sum()
        return np.full(logw.size, 1.0 / logw.size)
    w = np.exp(logw - top)
    return w / w.sum()


def _cumulative(w: np.ndarray) -> np.ndarray:
    cs = np.cumsum(w)
    cs /= cs[-1]
    cs[-1] = 1.0  # round-off must not leave the last bin short of 1 (filterpy PR #186)
    return cs


def systematic_resample(logw: np.ndarray, size: int, rng: np.random.Generator
                        ) -> np.ndarray:
    """Systematic (low-variance) resampling: indices of ``size`` draws.

    Parameters
    ----------
    logw : ndarray (M,)
        Log-weights (unnormalised; -inf allowed; all -inf resamples uniformly).
    size : int
        Number of draws.
    rng : numpy.random.Generator
        The filter's own generator (one uniform per call).

    Returns
    -------
    ndarray of int64 (size,)
        Sorted indices into ``logw``.
    """
    w = normalise_log_weights(logw)
    cs = _cumulative(w)
    pos = (rng.random() + np.arange(size)) / size
    return np.minimum(np.searchsorted(cs, pos, side='right'), len(w) - 1)


def optimal_resample(logw: np.ndarray, size: int, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Fearnhead-Clifford stratified optimal resampling to at most ``size`` particles.

    Children whose normalised weight q_i satisfies ``c q_i >= 1`` are kept with their
    weight; from the others ``size - kept`` are drawn by systematic sampling with
    spacing ``1 / c`` (so none twice), each with weight ``1 / c``; ``c`` solves
    ``sum_i min(1, c q_i) = size``.

    Returns
    -------
    idx : ndarray of int64
        Chosen children (distinct).
    logw_new : ndarray
        Their normalised log-weights (summing to 1 in linear space).
    """
    q = normalise_log_weights(logw)
    m = len(q)
    alive = np.flatnonzero(q > 0)
    if len(alive) <= size:
        return alive, np.log(q[alive] / q[alive].sum())
    order = alive[np.argsort(-q[alive], kind='stable')]
    qs = q[order]
    tail = np.cumsum(qs[::-1])[::-1]  # tail[k] = sum_{i >= k} qs[i]
    c = None
    for k in range(size):
        ck = (size - k) / tail[k]
        if ck * qs[k] < 1.0:
            c, kept = ck, k
            break
    if c is None:  # pragma: no cover - cannot happen when len(alive) > size
        return order[:size], np.log(qs[:size] / qs[:size].sum())
    keep = order[:kept]
    rest = np.sort(order[kept:])
    need = size - kept
    cs = _cumulative(q[rest])
    pos = (rng.random() + np.arange(need)) / need
    pick = rest[np.minimum(np.searchsorted(cs, pos, side='right'), len(rest) - 1)]
    pick = np.unique(pick)
    idx = np.concatenate([keep, pick])
    lw = np.concatenate([np.log(qs[:kept]), np.full(len(pick), -math.log(c))])
    lw -= np.logaddexp.reduce(lw)
    del m
    return idx, lw


# ----------------------------------------------------------------------- gram helpers

def walks_of_adjacency(adj: np.ndarray, n: int) -> np.ndarray:
    """All walks of ``n`` vertices (U-turns allowed) of a boolean adjacency matrix."""
    k = adj.shape[0]
    walks = np.arange(k, dtype=np.int64)[:, None]
    for _ in range(n - 1):
        r, c = np.nonzero(adj[walks[:, -1]])
        walks = np.concatenate([walks[r], c[:, None]], axis=1)
    return walks


def hausdorff_rows(dg: np.ndarray, walks: np.ndarray, mask: np.ndarray | None = None
                   ) -> float:
    """Hausdorff distance (Eqs. 11-12) from per-vertex gram-position distances.

    Parameters
    ----------
    dg : ndarray (K, G, n)
        ``dg[v, j, k]`` = distance of vertex v's label to position k of gram j.
    walks : ndarray (W, n)
        The map's walks as vertex indices.
    mask : ndarray of bool (W,), optional
        Walks that take part in the map -> grams direction (default all).

    Returns
    -------
    float
        ``max(max_j min_w g, max_w min_j g)`` with ``g[w, j] = max_k dg[w_k, j, k]``;
        0 when there are no grams; inf when there are grams but no walks.
    """
    n = walks.shape[1] if walks.ndim == 2 else dg.shape[2]
    if dg.shape[1] == 0:
        return 0.0
    if len(walks) == 0:
        return math.inf
    g = dg[walks[:, 0], :, 0]
    for k in range(1, n):
        g = np.maximum(g, dg[walks[:, k], :, k])
    h = g.min(axis=0).max()
    if mask is not None:
        if not mask.any():
            return float(h)
        g = g[mask]
    return float(max(h, g.min(axis=1).max()))


def _xlogy(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    out = np.zeros(np.broadcast(x, y).shape)
    nz = np.broadcast_to(x != 0, out.shape)
    with np.errstate(divide='ignore'):
        out[nz] = np.broadcast_to(x, out.shape)[nz] * np.log(np.broadcast_to(y, out.shape)[nz])
    return out


# ------------------------------------------------------------------------ data classes

@dataclass
class PFStep:
    """What one :meth:`ParticleFilter.update` reports (about the best particle)."""

    t: int
    current_place: int
    n_vertices: int
    consistency: float
    weight: float
    log_score: float
    new_vertex: bool


@dataclass
class PFResult:
    """The best map of a particle filter run.

    Attributes
    ----------
    graph : networkx.Graph
        Node attributes ``label`` (np.ndarray mean fingerprint; for a discrete run the
        most frequent label, with ``label_vector`` holding the frequencies) and
        ``count`` (observations assigned).
    assignment : list of int
        The map vertex of every history step.
    consistency : float
        Hausdorff distance (Eqs. 11-12) between the map's n-grams and Gamma.
    weight : float
        Normalised importance weight of the particle.
    current_place : int
        Vertex of the last step.
    log_score : float
        Its log target density (see the module docstring).
    n : int
    """

    graph: nx.Graph
    assignment: list[int]
    consistency: float
    weight: float
    current_place: int
    log_score: float = float('nan')
    n: int = 5
    params: dict[str, Any] = field(default_factory=dict)


# -------------------------------------------------------------------------- particles

class _Particle:
    __slots__ = ('assign', 'k', 'sums', 'counts', 'adj', 'deg', 'dep', 'visited',
                 'lab', 'nnew', 'cons', 'dh', 'logw', 'dg', 'cur')

    def copy(self) -> _Particle:
        p = _Particle.__new__(_Particle)
        p.assign = list(self.assign)
        p.k = self.k
        p.sums = self.sums.copy()
        p.counts = self.counts.copy()
        p.adj = self.adj.copy()
        p.deg = self.deg.copy()
        p.dep = self.dep.copy()
        p.visited = self.visited.copy()
        p.lab = self.lab
        p.nnew = self.nnew
        p.cons = self.cons
        p.dh = self.dh
        p.logw = self.logw
        p.dg = None if self.dg is None else self.dg.copy()
        p.cur = self.cur
        return p


def _grow(arr: np.ndarray, cap: int, axes: tuple[int, ...]) -> np.ndarray:
    pad = [(0, 0)] * arr.ndim
    for a in axes:
        pad[a] = (0, cap - arr.shape[a])
    return np.pad(arr, pad)


class ParticleFilter:
    """Bayes filter over (topological map, current place), paper section 5.1.

    Parameters
    ----------
    space : FingerprintSpace, DiscreteSpace, VectorSpace or None
        Fingerprint kind: ``.dim``, ``.distance(a, b)`` (vectorised over leading axes),
        ``.validate(x)`` and ``.scale``. ``None``: inferred from the first observation's
        length (see :func:`default_space`).
    n : int
        Gram length (odd, >= 1).
    particles : int
        N, the number of particles kept after resampling.
    psi : float, optional
        Prior of a move to a new vertex, Eq. 9, in (0, 1]. Default per kind
        (:data:`DEFAULTS`).
    sigma_l : float, optional
        Label standard deviation of Eq. 10, in the space's distance units. Default
        ``space.scale`` (a typical within-place distance), per kind.
    sigma_c : float or None, optional
        Consistency standard deviation of Eq. 10; ``None`` (the default, see the
        module docstring and pf-tradeoff) leaves the Hausdorff term out of the
        weights; it is still computed for the best map and reported.
    gamma_env : ndarray, optional
        Replay mode: the n-grams the maps are compared with, as an array (G, n, D),
        or a whole fingerprint history (T, D) whose n-grams are taken. ``None``:
        online mode, the grams of the history so far.
    seed : int, numpy.random.Generator or None
        Randomness of the resampling.
    initial_map : networkx.Graph, optional
        Start from a saved map (node attribute ``label``: fingerprint; optional
        ``count``, default 1). The current place is unknown: the first observation
        may be assigned to any vertex or a new one. Walks over vertices that the
        new session has not visited do not take part in the map -> grams direction
        of the Hausdorff distance (their grams are not in this session's history).
    walk_weight : float, optional
        Weight of the random-walk term (deviation, module docstring); 0 is the
        paper's Eq. 9.
    distance : callable, optional
        Per-fingerprint distance ``f(a, b) -> (...)`` vectorised over leading axes,
        replacing ``space.distance`` (Eq. 12 takes the max over gram positions).
    resampling : {'optimal', 'systematic'}
    prune : float
        Pruning bound in nats (module docstring); ``inf`` scores every child.

    Attributes
    ----------
    history : ndarray (T, D)
        Observations so far.

    Examples
    --------
    >>> from topomap_ros.core.fingerprints import FingerprintSpace
    >>> pf = ParticleFilter(FingerprintSpace('sonar_radius'), n=3, seed=0)
    >>> step = pf.update(np.array([1.2]))
    >>> step.n_vertices
    1
    """

    def __init__(self, space: Any = None, *, n: int = 5, particles: int = 10,
                 psi: float | None = None, sigma_l: float | None = None,
                 sigma_c: float | None = None, gamma_env: np.ndarray | None = None,
                 seed: SeedLike = None, initial_map: nx.Graph | None = None,
                 walk_weight: float | None = None,
                 distance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 resampling: str = 'optimal', prune: float = 30.0,
                 track_consistency: bool = True) -> None:
        self.n = check_n(n)
        if isinstance(particles, bool) or not isinstance(particles, (int, np.integer)) \
                or particles < 1:
            raise InputError(f'particles must be a positive integer, got {particles!r}')
        self.particles = int(particles)
        if resampling not in ('optimal', 'systematic'):
            raise InputError(f"resampling must be 'optimal' or 'systematic', "
                             f'got {resampling!r}')
        self.resampling = resampling
        if not (prune > 0):
            raise InputError(f'prune must be > 0, got {prune}')
        self.prune = float(prune)
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._user = dict(psi=psi, sigma_l=sigma_l, sigma_c=sigma_c, walk_weight=walk_weight)
        self._sigma_c_given = sigma_c is not None
        self._distance_fn = distance
        self.track_consistency = bool(track_consistency)
        self._gamma_input = gamma_env
        self._initial_map = initial_map
        self.space = None
        if space is not None:
            self._set_space(space)
        elif initial_map is not None and initial_map.number_of_nodes():
            lab = next(iter(initial_map.nodes(data='label')))[1]
            self._set_space(default_space(np.asarray(lab).size))
        elif gamma_env is not None:
            self._set_space(default_space(np.asarray(gamma_env).shape[-1]))
        self.reset()

    # ------------------------------------------------------------------ configuration

    def _set_space(self, space: Any) -> None:
        for attr in ('dim', 'distance', 'validate'):
            if not hasattr(space, attr):
                raise InputError(f'space must have .{attr} (got {space!r})')
        self.space = space
        self.dim = int(space.dim)
        defaults = default_params(space)
        p = {k: (v if v is not None else defaults.get(k)) for k, v in self._user.items()}
        if not self._sigma_c_given:
            p['sigma_c'] = defaults.get('sigma_c')
        psi, sl, sc, ww = p['psi'], p['sigma_l'], p['sigma_c'], p['walk_weight']
        if not (0 < psi <= 1):
            raise InputError(f'psi must be in (0, 1], got {psi}')
        if not (sl > 0 and math.isfinite(sl)):
            raise InputError(f'sigma_l must be positive and finite, got {sl}')
        if sc is not None and not (sc > 0):
            raise InputError(f'sigma_c must be positive (or None), got {sc}')
        if not (ww >= 0 and math.isfinite(ww)):
            raise InputError(f'walk_weight must be >= 0 and finite, got {ww}')
        self.psi, self.sigma_l, self.sigma_c, self.walk_weight = (
            float(psi), float(sl), None if sc is None or math.isinf(sc) else float(sc),
            float(ww))
        self._log_psi = math.log(self.psi)
        self._dist = self._distance_fn or space.distance

    @property
    def params(self) -> dict[str, Any]:
        """The parameters in use."""
        return dict(n=self.n, particles=self.particles, psi=getattr(self, 'psi', None),
                    sigma_l=getattr(self, 'sigma_l', None), sigma_c=getattr(self, 'sigma_c', None),
                    walk_weight=getattr(self, 'walk_weight', None),
                    resampling=self.resampling, prune=self.prune,
                    mode='online' if self._gamma_input is None else 'replay')

    @property
    def mode(self) -> str:
        return 'online' if self._gamma_input is None else 'replay'

    @property
    def history(self) -> np.ndarray:
        """Observations so far, (T, D) float64 (T may be 0)."""
        dim = self.dim if self.space is not None else 0
        return self._hist[:self._t].copy() if self._t else np.empty((0, dim))

    @property
    def t(self) -> int:
        """Number of observations so far."""
        return self._t

    @property
    def uses_consistency(self) -> bool:
        return self.sigma_c is not None

    # ------------------------------------------------------------------------ reset

    def reset(self) -> None:
        """Forget the history and start again (from ``initial_map`` if one was given).

        With an integer seed (or None) the generator is re-created from it, so a reset
        filter repeats its run on the same observations.
        """
        if not isinstance(self._seed, np.random.Generator):
            self._rng = np.random.default_rng(self._seed)
        self._t = 0
        self._hist = np.empty((0, self.dim if self.space is not None else 0))
        self._gamma = None
        self._particles: list[_Particle] = []
        self._last_step: PFStep | None = None
        if self.space is not None:
            self._init_state()

    def _init_state(self) -> None:
        d = self.dim
        self._hist = np.empty((64, d))
        if self._gamma_input is not None:
            g = np.asarray(self._gamma_input, dtype=np.float64)
            if g.ndim == 2:
                g = self.space.validate(g)
                if len(g) < self.n:
                    raise InputError(f'gamma_env history of length {len(g)} is shorter '
                                     f'than n={self.n}')
                g = np.lib.stride_tricks.sliding_window_view(g, self.n, axis=0)
                g = np.ascontiguousarray(np.swapaxes(g, 1, 2))
            elif g.ndim == 3:
                if g.shape[1] != self.n or g.shape[2] != d or g.shape[0] == 0:
                    raise InputError(f'gamma_env must be (G, n={self.n}, D={d}) grams, '
                                     f'got shape {g.shape}')
                if not np.all(np.isfinite(g)):
                    raise InputError('gamma_env holds NaN or infinity')
            else:
                raise InputError(f'gamma_env must be (G, n, D) grams or a (T, D) history, '
                                 f'got shape {g.shape}')
            self._gamma = g
            self._ngram = len(g)
        else:
            self._gamma = np.empty((64, self.n, d))
            self._ngram = 0
        self._ids: list[int] = []
        p = _Particle.__new__(_Particle)
        cap = 16
        p.assign, p.k, p.cur = [], 0, -1
        p.sums = np.zeros((cap, d))
        p.counts = np.zeros(cap, dtype=np.int64)
        p.adj = np.zeros((cap, cap), dtype=bool)
        p.deg = np.zeros(cap, dtype=np.int64)
        p.dep = np.zeros(cap, dtype=np.int64)
        p.visited = np.zeros(cap, dtype=bool)
        p.lab, p.nnew, p.cons, p.dh, p.logw = 0.0, 0, 0.0, 0.0, 0.0
        p.dg = None
        self._has_initial = False
        if self._initial_map is not None and self._initial_map.number_of_nodes():
            self._load_initial(p)
        if self.uses_consistency or self.track_consistency:
            p.dg = np.zeros((p.sums.shape[0], self._gamma.shape[0], self.n))
            if p.k and self._ngram:
                p.dg[:p.k, :self._ngram] = self._dg_rows(p.sums[:p.k] / p.counts[:p.k, None],
                                                        self._gamma[:self._ngram])
        self._particles = [p]

    def _load_initial(self, p: _Particle) -> None:
        G = self._initial_map
        nodes = list(G.nodes)
        k = len(nodes)
        cap = max(16, 2 * k)
        p.sums = np.zeros((cap, self.dim))
        p.counts = np.zeros(cap, dtype=np.int64)
        p.adj = np.zeros((cap, cap), dtype=bool)
        p.deg = np.zeros(cap, dtype=np.int64)
        p.dep = np.zeros(cap, dtype=np.int64)
        p.visited = np.zeros(cap, dtype=bool)
        index = {v: i for i, v in enumerate(nodes)}
        for v, data in G.nodes(data=True):
            if 'label' not in data:
                raise InputError(f'initial map vertex {v!r} has no label')
            lab = self.space.validate(data['label'])
            if lab.ndim != 1:
                raise InputError(f'initial map vertex {v!r}: label must be one fingerprint')
            c = data.get('count', 1)
            try:
                c = int(c)
            except (TypeError, ValueError):
                raise InputError(f'initial map vertex {v!r}: bad count {c!r}') from None
            c = max(c, 1)
            i = index[v]
            p.sums[i] = lab * c
            p.counts[i] = c
        for a, b in G.edges:
            if a == b:
                continue
            i, j = index[a], index[b]
            p.adj[i, j] = p.adj[j, i] = True
        p.deg[:k] = p.adj[:k, :k].sum(axis=1)
        p.k = k
        ints = [v for v in nodes if isinstance(v, (int, np.integer)) and not isinstance(v, bool)]
        if len(ints) == k and len(set(ints)) == k:
            self._ids = [int(v) for v in nodes]
        else:
            self._ids = list(range(k))
            _log.info('initial map node ids are not distinct ints; relabelled 0..%d', k - 1)
        self._has_initial = True

    # ---------------------------------------------------------------------- scoring

    def _dg_rows(self, labels: np.ndarray, grams: np.ndarray) -> np.ndarray:
        """(k, G, n) distances of k labels to every position of G grams."""
        return self._dist(labels[:, None, None, :], grams[None, :, :, :])

    def _walk_term(self, p: _Particle) -> float:
        if self.walk_weight == 0:
            return 0.0
        k = p.k
        return -self.walk_weight * float(_xlogy(p.dep[:k], p.deg[:k]).sum())

    def _log_pi_static(self, p: _Particle) -> float:
        return p.lab + p.nnew * self._log_psi + self._walk_term(p)

    def _ext_id(self, i: int) -> int:
        while len(self._ids) <= i:
            self._ids.append(max(self._ids, default=-1) + 1)
        return self._ids[i]

    # ----------------------------------------------------------------------- update

    def update(self, fingerprint: np.ndarray) -> PFStep:
        """Process one observation: expand, weight, resample.

        Parameters
        ----------
        fingerprint : ndarray (D,)

        Returns
        -------
        PFStep
            About the best particle: its current place (map vertex id), its number of
            vertices, its Hausdorff consistency (NaN when not tracked), weight.

        Raises
        ------
        InputError
            NaN/inf, wrong length, empty, or not one fingerprint.
        """
        if self.space is None:
            arr = np.asarray(fingerprint, dtype=np.float64) if np.size(fingerprint) else \
                np.asarray(fingerprint)
            if arr.ndim != 1 or arr.size == 0:
                raise InputError(f'one fingerprint (D,) expected, got shape {arr.shape}')
            self._set_space(default_space(arr.size))
            self._init_state()
        x = self.space.validate(fingerprint)
        if x.ndim != 1:
            raise InputError(f'one fingerprint (D,) expected, got shape {x.shape}')
        t = self._t
        if t >= len(self._hist):
            self._hist = _grow(self._hist, 2 * len(self._hist), (0,))
        self._hist[t] = x
        self._t = t + 1
        online = self._gamma_input is None
        tracked = self.uses_consistency or self.track_consistency
        if online and self._t >= self.n:
            j = self._ngram
            if j >= len(self._gamma):
                self._gamma = _grow(self._gamma, 2 * len(self._gamma), (0,))
            self._gamma[j] = self._hist[self._t - self.n:self._t]
            self._ngram = j + 1
            if tracked:
                for p in self._particles:
                    if p.dg.shape[1] <= j:
                        p.dg = _grow(p.dg, len(self._gamma), (1,))
                    if p.k:
                        mu = p.sums[:p.k] / p.counts[:p.k, None]
                        p.dg[:p.k, j] = self._dg_rows(mu, self._gamma[j:j + 1])[:, 0]
        children = self._expand(x)
        self._particles = self._select(children, x)
        best = self._best_particle()
        if self.track_consistency and not self.uses_consistency:
            best.dh = self._hausdorff(best)
        step = PFStep(t=t, current_place=self._ext_id(best.cur), n_vertices=best.k,
                      consistency=best.dh if tracked else float('nan'),
                      weight=float(math.exp(best.logw)),
                      log_score=self._log_pi_static(best) + best.cons,
                      new_vertex=bool(best.assign and best.counts[best.cur] == 1
                                      and best.cur >= (self._initial_k())))
        self._last_step = step
        return step

    def _initial_k(self) -> int:
        return self._initial_map.number_of_nodes() if self._has_initial else 0

    def _expand(self, x: np.ndarray) -> list[tuple]:
        """All children as (upper-bound logw, parent index, target vertex, static logpi)."""
        out = []
        lw = self.walk_weight
        for pi, p in enumerate(self._particles):
            k, u = p.k, p.cur
            static = self._log_pi_static(p)
            base = p.logw - static - p.cons
            targets = np.arange(k + 1)
            ll = np.zeros(k + 1)
            if k:
                mu = p.sums[:k] / p.counts[:k, None]
                d = np.asarray(self._dist(x[None, :], mu), dtype=float)
                ll[:k] = -(d / self.sigma_l) ** 2
            prior = np.zeros(k + 1)
            prior[k] = self._log_psi
            dw = np.zeros(k + 1)
            if u >= 0 and lw:
                du, deg_u = p.dep[u], p.deg[u]
                has = np.zeros(k + 1, dtype=bool)
                has[:k] = p.adj[u, :k]
                cur_u = _xlogy(du, deg_u)
                same = -float(_xlogy(du + 1, deg_u) - cur_u)
                grow_u = -float(_xlogy(du + 1, deg_u + 1) - cur_u)
                dv = np.zeros(k + 1)
                if k:
                    dd = p.dep[:k].astype(float)
                    dv[:k] = -(_xlogy(dd, p.deg[:k] + 1) - _xlogy(dd, p.deg[:k]))
                dw = np.where(has, same, grow_u + dv)
                dw = lw * dw
            child_static = static + ll + prior + dw
            ub = base + child_static
            if u >= 0:
                ub[u] = -np.inf  # no self-loops
            for v in range(k + 1):
                if ub[v] > -np.inf:
                    out.append((float(ub[v]), pi, int(targets[v]), float(child_static[v]),
                                float(ll[v])))
        return out

    def _child_state(self, p: _Particle, v: int, x: np.ndarray, ll: float) -> _Particle:
        c = p.copy()
        cap = c.sums.shape[0]
        if v == c.k:
            if v >= cap:
                ncap = 2 * cap
                c.sums = _grow(c.sums, ncap, (0,))
                c.counts = _grow(c.counts, ncap, (0,))
                c.adj = _grow(c.adj, ncap, (0, 1))
                c.deg = _grow(c.deg, ncap, (0,))
                c.dep = _grow(c.dep, ncap, (0,))
                c.visited = _grow(c.visited, ncap, (0,))
                if c.dg is not None:
                    c.dg = _grow(c.dg, ncap, (0,))
            c.k += 1
            c.nnew += 1
            c.sums[v] = x
            c.counts[v] = 1
        else:
            c.sums[v] += x
            c.counts[v] += 1
        u = c.cur
        if u >= 0:
            if not c.adj[u, v]:
                c.adj[u, v] = c.adj[v, u] = True
                c.deg[u] += 1
                c.deg[v] += 1
            c.dep[u] += 1
        c.visited[v] = True
        c.lab += ll
        c.assign.append(v)
        c.cur = v
        if c.dg is not None and self._ngram:
            mu = c.sums[v] / c.counts[v]
            c.dg[v, :self._ngram] = self._dg_rows(mu[None, :], self._gamma[:self._ngram])[0]
        return c

    def _hausdorff(self, p: _Particle) -> float:
        if not self._ngram or p.k == 0:
            return 0.0
        k = p.k
        walks = walks_of_adjacency(p.adj[:k, :k], self.n)
        mask = None
        if self._has_initial:
            mask = p.visited[:k][walks].all(axis=1)
        return hausdorff_rows(p.dg[:k, :self._ngram], walks, mask)

    def _select(self, children: list[tuple], x: np.ndarray) -> list[_Particle]:
        if not children:  # pragma: no cover - every particle has the new-vertex child
            raise InputError('no children to resample')
        ub = np.array([c[0] for c in children])
        if not self.uses_consistency:
            logw = ub
            states: dict[int, _Particle] = {}
        else:
            order = np.argsort(-ub, kind='stable')
            logw = np.full(len(children), -np.inf)
            states = {}
            best = -np.inf
            for i in order:
                if ub[i] < best - self.prune:
                    break
                _, pi, v, static, ll = children[i]
                c = self._child_state(self._particles[pi], v, x, ll)
                c.dh = self._hausdorff(c)
                c.cons = -(c.dh / self.sigma_c) ** 2 if math.isfinite(c.dh) else -np.inf
                parent = self._particles[pi]
                lw = parent.logw - (self._log_pi_static(parent) + parent.cons) + static + c.cons
                logw[i] = lw
                states[i] = c
                best = max(best, lw)
        if self.resampling == 'optimal':
            idx, new_lw = optimal_resample(logw, self.particles, self._rng)
        else:
            idx = systematic_resample(logw, self.particles, self._rng)
            new_lw = np.full(len(idx), -math.log(len(idx)))
        out = []
        for i, lw in zip(idx.tolist(), new_lw.tolist()):
            c = states.get(i)
            if c is None or any(c is o for o in out):
                _, pi, v, static, ll = children[i]
                c = self._child_state(self._particles[pi], v, x, ll)
                if self.uses_consistency:
                    c.dh = self._hausdorff(c)
                    c.cons = -(c.dh / self.sigma_c) ** 2
            c.logw = lw
            out.append(c)
        return out

    def _best_particle(self) -> _Particle:
        scores = [self._log_pi_static(p) + p.cons for p in self._particles]
        return self._particles[int(np.argmax(scores))]

    # ------------------------------------------------------------------------- best

    def best(self) -> PFResult:
        """The particle with the highest log target density, as a map.

        Raises
        ------
        InputError
            Before the first observation (without an initial map).
        """
        if self.space is None or not self._particles or (self._t == 0 and not self._has_initial):
            raise InputError('no observation yet: nothing to return')
        p = self._best_particle()
        dh = p.dh if (self.uses_consistency or self.track_consistency) else float('nan')
        if not self.uses_consistency and not self.track_consistency:
            dh = float('nan')
        return self._result(p, dh)

    def consistency_of_best(self) -> float:
        """Hausdorff distance of the best particle's map (computed now if needed)."""
        p = self._best_particle()
        if p.dg is None:
            p.dg = np.zeros((p.sums.shape[0], max(1, self._ngram), self.n))
            if p.k and self._ngram:
                p.dg[:p.k, :self._ngram] = self._dg_rows(
                    p.sums[:p.k] / p.counts[:p.k, None], self._gamma[:self._ngram])
        return self._hausdorff(p)

    def _result(self, p: _Particle, dh: float) -> PFResult:
        G = nx.Graph()
        discrete = isinstance(self.space, DiscreteSpace)
        for i in range(p.k):
            mu = p.sums[i] / p.counts[i]
            if discrete:
                G.add_node(self._ext_id(i), label=self.space.decode(mu), label_vector=mu,
                           count=int(p.counts[i]))
            else:
                G.add_node(self._ext_id(i), label=mu, count=int(p.counts[i]))
        rows, cols = np.nonzero(np.triu(p.adj[:p.k, :p.k]))
        G.add_edges_from((self._ext_id(int(a)), self._ext_id(int(b)))
                         for a, b in zip(rows, cols))
        return PFResult(graph=G, assignment=[self._ext_id(v) for v in p.assign],
                        consistency=float(dh), weight=float(math.exp(p.logw)),
                        current_place=self._ext_id(p.cur) if p.cur >= 0 else -1,
                        log_score=self._log_pi_static(p) + p.cons, n=self.n,
                        params=self.params)


# ------------------------------------------------------------------------ functions

def _check_history(fingerprints: Any, space: Any) -> tuple[np.ndarray, Any]:
    try:
        arr = np.asarray(fingerprints, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f'fingerprints are not numeric: {exc}') from None
    if arr.ndim == 1 and arr.size and space is not None and space.dim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f'fingerprint history must be a non-empty (T, D) array, '
                         f'got shape {arr.shape}')
    if space is None:
        space = default_space(arr.shape[1])
    arr = space.validate(arr)
    return arr, space


def induce_pf(fingerprints: np.ndarray, n: int, *, mode: str = 'replay',
              particles: int = 10, seed: SeedLike = None, space: Any = None,
              **params: Any) -> PFResult:
    """Induce a topological map from a fingerprint history with the particle filter.

    Parameters
    ----------
    fingerprints : ndarray (T, D)
        The history.
    n : int
        Gram length (odd, >= 1).
    mode : {'replay', 'online'}
        'replay' (the paper's): Gamma = the n-grams of the whole history, then the
        history is replayed; 'online': Gamma grows with the history.
    particles : int
    seed : int, Generator or None
    space : fingerprint space, optional
        Inferred from D when omitted (:func:`default_space`).
    **params
        Passed to :class:`ParticleFilter` (psi, sigma_l, sigma_c, walk_weight,
        distance, resampling, prune, initial_map).

    Returns
    -------
    PFResult
        With ``assignment`` (map vertex of every step) and ``consistency`` (Hausdorff
        distance of the map's n-grams to the history's).

    Raises
    ------
    InputError
        Bad history (empty, NaN, wrong length), bad n, T < n, bad mode or parameters.

    Examples
    --------
    >>> x = np.array([[1.2], [2.1], [1.2], [2.1], [1.2]])
    >>> r = induce_pf(x, 1, seed=0)
    >>> r.graph.number_of_nodes()
    2
    """
    n = check_n(n)
    if mode not in ('replay', 'online'):
        raise InputError(f"mode must be 'replay' or 'online', got {mode!r}")
    arr, space = _check_history(fingerprints, space)
    if len(arr) < n:
        raise InputError(f'history of length {len(arr)} is shorter than n={n}')
    params.setdefault('track_consistency', False)
    pf = ParticleFilter(space, n=n, particles=particles, seed=seed,
                        gamma_env=arr if mode == 'replay' else None, **params)
    for x in arr:
        pf.update(x)
    res = pf.best()
    if math.isnan(res.consistency):
        res.consistency = pf.consistency_of_best()
    return res


def induce_pf_labels(history: Sequence[Hashable], n: int, *, mode: str = 'replay',
                     particles: int = 10, seed: SeedLike = None, **params: Any) -> PFResult:
    """The particle filter on a discrete, noise-free label history (sanity run).

    Labels become one-hot fingerprints of a :class:`DiscreteSpace`; the returned map's
    ``label`` is the most frequent label of each vertex (a ``str`` when the history
    held strings).
    """
    hist = list(history)
    if not hist:
        raise InputError('label history is empty')
    space = DiscreteSpace(sorted(set(hist), key=str))
    return induce_pf(space.encode(hist), n, mode=mode, particles=particles, seed=seed,
                     space=space, **params)


def map_score(assignment: Sequence[int], fingerprints: np.ndarray, n: int, *,
              space: Any = None, mode: str = 'replay', **params: Any) -> dict[str, float]:
    """Score a given assignment (e.g. the ground truth) with the filter's own objective.

    Replays the assignment through a one-particle filter that is forced to follow it,
    so the result is directly comparable with :attr:`PFResult.log_score`; used to tell
    search failures (the true map scores higher than the filter's best) from model
    failures (the filter's map scores higher than the truth).

    Returns
    -------
    dict
        ``log_score``, ``label``, ``prior``, ``walk``, ``consistency_term``,
        ``hausdorff``, ``n_vertices``.
    """
    arr, space = _check_history(fingerprints, space)
    a = list(assignment)
    if len(a) != len(arr):
        raise InputError(f'assignment has {len(a)} steps, history {len(arr)}')
    # relabel vertices in order of first appearance (new vertex = next index)
    relabel: dict[Hashable, int] = {}
    seq = [relabel.setdefault(v, len(relabel)) for v in a]
    for i in range(1, len(seq)):
        if seq[i] == seq[i - 1]:
            raise InputError(f'assignment stays at vertex {a[i]!r} at step {i}')
    params = dict(params)
    params.setdefault('track_consistency', True)
    pf = ParticleFilter(space, n=n, particles=1, seed=0,
                        gamma_env=arr if mode == 'replay' else None, **params)
    for t, x in enumerate(arr):
        pf._t += 0  # noqa: B018 (keep attribute access explicit)
        # feed one observation by hand following the given assignment
        pf._hist = pf._hist if t < len(pf._hist) else _grow(pf._hist, 2 * len(pf._hist), (0,))
        pf._hist[t] = x
        pf._t = t + 1
        if pf._gamma_input is None and pf._t >= pf.n:
            j = pf._ngram
            if j >= len(pf._gamma):
                pf._gamma = _grow(pf._gamma, 2 * len(pf._gamma), (0,))
            pf._gamma[j] = pf._hist[pf._t - pf.n:pf._t]
            pf._ngram = j + 1
            p = pf._particles[0]
            if p.dg.shape[1] <= j:
                p.dg = _grow(p.dg, len(pf._gamma), (1,))
            if p.k:
                mu = p.sums[:p.k] / p.counts[:p.k, None]
                p.dg[:p.k, j] = pf._dg_rows(mu, pf._gamma[j:j + 1])[:, 0]
        p = pf._particles[0]
        v = seq[t]
        ll = 0.0
        if v < p.k:
            d = float(np.asarray(pf._dist(x, p.sums[v] / p.counts[v])))
            ll = -(d / pf.sigma_l) ** 2
        pf._particles = [pf._child_state(p, v, x, ll)]
    p = pf._particles[0]
    dh = pf._hausdorff(p)
    cons = -(dh / pf.sigma_c) ** 2 if pf.sigma_c else 0.0
    walk = pf._walk_term(p)
    prior = p.nnew * pf._log_psi
    return dict(log_score=p.lab + prior + walk + cons, label=p.lab, prior=prior, walk=walk,
                consistency_term=cons, hausdorff=dh, n_vertices=p.k)
