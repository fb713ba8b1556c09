"""The particle filter: :class:`ParticleFilter` and the records it returns.

:class:`PFStep` (one update) and :class:`PFResult` (a map and its scores), the
per-particle sufficient statistics (``_Particle``) and :class:`ParticleFilter`, which
expands every particle into its K + 1 children, weights them by the log target and
resamples; the package's docstring describes the target and where it departs from the
paper.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from topomap_ros.core._args import make_rng, positive_real, whole
from topomap_ros.core.bounds import MAX_SIGMA, MIN_SIGMA
from topomap_ros.core.errors import InputError, TooManyWalks
from topomap_ros.core.grams import check_n, check_undirected, check_walk_count, history_windows
from topomap_ros.core.particle_filter.spaces import (
    DiscreteSpace, VectorSpace, _check_magnitude, default_params, default_space, label_features)
from topomap_ros.core.particle_filter.resampling import optimal_resample, systematic_resample
from topomap_ros.core.particle_filter.hausdorff import _windows, hausdorff_of_adjacency
from topomap_ros.core.particle_filter.common import (
    SeedLike, _check_gram, _check_sigma_c, _check_target, _grow, _log_deg)
from topomap_ros.core.particle_filter.refine import (
    GRAM_N, GRAM_SCALE, REFINE_ITERS, _GramTerm, _Partition, whitened_labels)


_log = logging.getLogger(__package__)     # the package's name, as before the split

#: Largest visit count of an initial map's vertex: the counts are int64 and weight the
#: labels' float64 sums, which hold integers exactly up to 2**53.
_MAX_COUNT = 2**53


# ------------------------------------------------------------------------ data classes

@dataclass
class PFStep:
    """What one :meth:`ParticleFilter.update` reports (about the best particle).

    Attributes
    ----------
    t : int
        Index of the observation (0 for the first).
    current_place : int
        Map vertex id the observation was assigned to.
    n_vertices : int
        Number of vertices of the best particle's map.
    consistency : float
        Its Hausdorff distance (Eqs. 11-12) to Gamma; NaN when not tracked.
    weight : float
        Its normalised weight after resampling.
    log_score : float
        Its log target density without the unseen-gram term.
    new_vertex : bool
        Whether the observation opened a new vertex.
    """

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
        Normalised weight of the particle (after refinement: of the filter's best
        particle, which the refinement started from).
    current_place : int
        Vertex of the last step.
    log_score : float
        Its log target density (module docstring). The unseen-gram term is included
        only in a refined result, so only then (or with ``gram_weight`` 0) does it
        compare directly with :func:`map_score`.
    n : int
        Gram length.
    params : dict
        The parameters used.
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
    __slots__ = ('assign', 'k', 's1', 'raw', 'c', 'ss', 'adj', 'deg', 'dep', 'visited',
                 'nnew', 'cons', 'dh', 'logw', 'dg', 'cur', 'static', 'static_key')
    # the slots' types (annotations only: a slot cannot have a class-level default)
    assign: list[int]
    k: int
    s1: np.ndarray
    raw: np.ndarray
    c: np.ndarray
    ss: np.ndarray
    adj: np.ndarray
    deg: np.ndarray
    dep: np.ndarray
    visited: np.ndarray
    nnew: int
    cons: float
    dh: float
    logw: float
    dg: list[np.ndarray] | None     # None: the filter tracks no gram tables
    cur: int
    static: float
    static_key: tuple[float, float, float, float] | None

    def table(self, ngram: int) -> np.ndarray:
        """The (k, ngram, n) gram-distance table of the vertices (a new array).

        ``dg`` holds one (G capacity, n) row per vertex. A child shares its parent's
        rows and replaces the one of the vertex whose label it changes, so copies cost
        O(k), and a row shared by several particles belongs to the same label in all.
        """
        assert self.dg is not None          # the filter tracks the tables
        return np.stack([row[:ngram] for row in self.dg[:self.k]])

    def copy(self) -> _Particle:
        p = _Particle.__new__(_Particle)
        p.assign = list(self.assign)
        p.k = self.k
        p.s1 = self.s1.copy()
        p.raw = self.raw.copy()
        p.c = self.c.copy()
        p.ss = self.ss.copy()
        p.adj = self.adj.copy()
        p.deg = self.deg.copy()
        p.dep = self.dep.copy()
        p.visited = self.visited.copy()
        p.nnew = self.nnew
        p.cons = self.cons
        p.dh = self.dh
        p.logw = self.logw
        p.dg = None if self.dg is None else list(self.dg)   # rows shared until changed
        p.cur = self.cur
        p.static, p.static_key = 0.0, None  # a copy is made to be changed
        return p


def _empty_particle(cap: int, dim: int) -> _Particle:
    p = _Particle.__new__(_Particle)
    p.assign, p.k, p.cur = [], 0, -1
    p.s1 = np.zeros((cap, dim))
    p.raw = np.zeros((cap, dim))
    p.c = np.zeros(cap, dtype=np.int64)
    p.ss = np.zeros(cap)
    p.adj = np.zeros((cap, cap), dtype=bool)
    p.deg = np.zeros(cap, dtype=np.int64)
    p.dep = np.zeros(cap, dtype=np.int64)
    p.visited = np.zeros(cap, dtype=bool)
    p.nnew, p.cons, p.dh, p.logw = 0, 0.0, 0.0, 0.0
    p.dg = None
    p.static, p.static_key = 0.0, None
    return p


class ParticleFilter:
    """Bayes filter over (topological map, current place), paper section 5.1.

    Parameters
    ----------
    space : FingerprintSpace, DiscreteSpace, VectorSpace or None
        Fingerprint kind: ``.dim``, ``.distance(a, b)`` (vectorised over leading axes),
        ``.validate(x)`` and optionally ``.scale``. ``None``: inferred from the initial
        map's labels, else from ``gamma_env``, else from the first observation's length
        (see :func:`default_space`).
    n : int
        Gram length (odd, >= 1).
    particles : int
        N, the number of particles kept after resampling.
    psi : float, optional
        Prior of a move to a new vertex, Eq. 9, in (0, 1]. Default per kind
        (:data:`DEFAULTS`).
    sigma_l : float, optional
        Label standard deviation of Eq. 10, *relative* to the kind's typical
        within-place spread (:func:`label_scales`). Default per kind.
    sigma_c : float or None, optional
        Consistency standard deviation of Eq. 10 in the units of the gram distance
        (Eq. 12 with ``distance``); ``None`` (default, module docstring) leaves the
        Hausdorff term out of the weights; it is still computed and reported.
    gamma_env : ndarray, optional
        Replay mode: the n-grams the maps are compared with, as an array (G, n, D),
        or a whole fingerprint history (T, D) whose n-grams are taken. ``None``:
        online mode, the grams of the history so far.
    seed : int, numpy.random.Generator or None
        Randomness of the resampling.
    initial_map : networkx.Graph, optional
        Start from a saved map (node attribute ``label``: fingerprint; optional
        ``count``, default 1). The current place is unknown (unless
        ``prior_assignment`` says where the walk ended): the first observation
        may be assigned to any vertex or a new one. Walks over vertices that this
        session has not visited do not take part in the map -> grams direction of the
        Hausdorff distance (their grams are not in this session's history).
    walk_weight : float, optional
        Weight of the random-walk term (module docstring); 0 is the paper's Eq. 9.
    distance : callable, optional
        Per-fingerprint distance ``f(a, b) -> (...)`` vectorised over leading axes for
        Eq. 12 (default ``space.distance``; Eq. 12 takes the max over gram positions).
    resampling : {'optimal', 'systematic'}
        Resampling scheme (module docstring).
    weights : {'fresh', 'sequential'}
        'fresh' (default): a child's weight is its log target ``pi_t`` evaluated
        afresh; 'sequential': the SMC importance weight, parent weight times
        ``pi_t(child) / pi_{t-1}(parent)`` (module docstring).
    prune : float
        Pruning bound in nats (module docstring).
    edge_cost : float, optional
        Log-prior cost (nats) of every map edge (module docstring); default 0.
    temperature : float
        Resampling uses weights ** (1 / temperature); 1 = plain.
    max_scored : int, optional
        At most this many children per step (those with the highest weight bound) are
        scored for consistency when ``sigma_c`` is set; the others get weight 0.
        Default 3 N.
    track_consistency : bool
        Compute the best particle's Hausdorff distance at every step for
        :attr:`PFStep.consistency` (costs one evaluation per step); otherwise NaN.
        An evaluation compares the map with every gram of the history
        (:func:`hausdorff_of_adjacency`), and each particle keeps a table of its
        labels' distances to them, so the cost grows with the history (10 particles,
        sonar / colour: about 3 ms per update at 250 steps, 4 / 9 ms at 1,000 and
        9 / 12 ms at 2,000, against under 1 ms without it at any length;
        ``bench/bench_long_history.py``). For long streams turn it off and ask for
        the distance when it is wanted (:meth:`hausdorff_task`, as the mapper node
        does off its update path).
    gram_weight : float, optional
        Weight (nats) of the unseen-gram term of the refinement (module docstring);
        0 = off. Default per kind (:data:`DEFAULTS`).
    gram_n : int
        Walk length of that term (odd; default :data:`GRAM_N`).
    gram_scale : float
        Squared label distance, in units of ``sigma_l ** 2``, at which a map walk
        counts as wholly unseen (default :data:`GRAM_SCALE`).
    too_many_walks : {'raise', 'nan'}
        When a map has more than :data:`~topomap_ros.core.grams.MAX_WALKS` walks of
        ``n`` vertices its Hausdorff distance cannot be computed: raise
        :class:`~topomap_ros.core.errors.TooManyWalks` (the default), or report NaN.
        With ``sigma_c`` set the distance is in the weights, and it always raises
        (:meth:`update` then leaves the filter as it was; ``use_consistency=False``
        maps the observation without the term).
    prior_history : ndarray (T0, D), optional
        Online mode only: observations made before this filter started, typically the
        history ``initial_map`` was induced from. Gamma starts with their n-grams
        (and the windows that span both them and the first observations), so the
        Hausdorff distance and, with ``sigma_c``, the weights compare the map with the
        whole history. They are not observations of this filter: :attr:`t`,
        :attr:`history` and the assignments cover only those given to :meth:`update`.
    prior_assignment : sequence, optional
        With ``prior_history`` and ``initial_map``: the ``initial_map`` vertex of every
        prior observation, e.g. :attr:`PFResult.assignment` of the run that built the
        map. The filter then goes on with that walk: those vertices count as visited
        (see ``initial_map``), their departures, the prior observations' spread about
        their labels and their creation enter the score as in one run over the whole
        history, and the current place is the walk's last vertex (the next
        observation moves on from it). Without it no vertex of ``initial_map`` counts
        as visited until this filter visits it.

    Raises
    ------
    InputError
        On a bad ``n``, ``particles``, ``resampling``, ``weights``, ``prune``,
        ``temperature``, ``max_scored``, ``gram_n`` or ``gram_scale``; a ``space``
        without ``.dim``/``.distance``/``.validate``; an ``initial_map`` that is not
        a graph or has unlabelled vertices; a ``gamma_env`` of the wrong shape, with
        NaN/inf or values beyond :data:`MAX_MAGNITUDE`, or shorter than ``n``; a
        ``prior_history`` with ``gamma_env`` or that the space rejects; a
        ``prior_assignment`` without ``prior_history`` and ``initial_map``, of another
        length, or naming a vertex ``initial_map`` does not have; and,
        once the space is known (here, or at the first :meth:`update`), out-of-range
        ``psi``, ``sigma_l``, ``sigma_c``, ``walk_weight``, ``edge_cost`` or
        ``gram_weight``.

    Examples
    --------
    >>> from topomap_ros.core.fingerprints import FingerprintSpace
    >>> pf = ParticleFilter(FingerprintSpace('sonar_radius'), n=3, seed=0)
    >>> step = pf.update(np.array([1.2]))
    >>> step.n_vertices
    1

    Continue online from a map induced from a history ``X``, so that Gamma is the
    n-grams of ``X`` followed by the new observations:

    >>> from topomap_ros.core.particle_filter import induce_pf
    >>> X = np.array([[1.0], [2.0], [1.0], [2.0]])
    >>> res = induce_pf(X, 3, particles=2, seed=0, space=FingerprintSpace('sonar_radius'))
    >>> pf = ParticleFilter(FingerprintSpace('sonar_radius'), n=3, seed=0,
    ...                     initial_map=res.graph, prior_history=X,
    ...                     prior_assignment=res.assignment)
    >>> pf.t, pf.gamma_size
    (0, 2)
    """

    def __init__(self, space: Any = None, *, n: int = 5, particles: int = 10,
                 psi: float | None = None, sigma_l: float | None = None,
                 sigma_c: float | None = None, gamma_env: np.ndarray | None = None,
                 seed: SeedLike = None, initial_map: nx.Graph | None = None,
                 walk_weight: float | None = None, edge_cost: float | None = None,
                 distance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 resampling: str = 'optimal', weights: str = 'fresh', prune: float = 30.0,
                 max_scored: int | None = None, temperature: float = 1.0,
                 track_consistency: bool = True, gram_weight: float | None = None,
                 gram_n: int = GRAM_N, gram_scale: float = GRAM_SCALE,
                 too_many_walks: str = 'raise', prior_history: np.ndarray | None = None,
                 prior_assignment: Sequence[Hashable] | None = None) -> None:
        self.n = check_n(n)
        if too_many_walks not in ('raise', 'nan'):
            raise InputError(f"too_many_walks must be 'raise' or 'nan', got {too_many_walks!r}")
        self.too_many_walks = too_many_walks
        if isinstance(particles, bool) or not isinstance(particles, (int, np.integer)) \
                or particles < 1:
            raise InputError(f'particles must be a positive integer, got {particles!r}')
        self.particles = int(particles)
        if resampling not in ('optimal', 'systematic'):
            raise InputError(f"resampling must be 'optimal' or 'systematic', "
                             f'got {resampling!r}')
        self.resampling = resampling
        if weights not in ('fresh', 'sequential'):
            raise InputError(f"weights must be 'fresh' or 'sequential', got {weights!r}")
        self.weights = weights
        self.prune = positive_real('prune', prune, finite=False)
        self.temperature = positive_real('temperature', temperature)
        self.max_scored = 3 * self.particles if max_scored is None else \
            whole('max_scored', max_scored)
        self._seed = seed
        self._rng = make_rng(seed)
        _check_sigma_c(sigma_c)             # now, not at the first update
        self._user = dict(psi=psi, sigma_l=sigma_l, sigma_c=sigma_c, walk_weight=walk_weight,
                          edge_cost=edge_cost, gram_weight=gram_weight)
        _, self.gram_n, self.gram_scale = _check_gram(None, gram_n, gram_scale)
        self._distance_fn = distance
        self.track_consistency = bool(track_consistency)
        self.refine_starts = 3
        self.refine_iters = REFINE_ITERS
        self.deep_search = True
        self._gamma_input = gamma_env
        if initial_map is not None and not isinstance(initial_map, nx.Graph):
            raise InputError(f'initial_map must be a networkx.Graph, got {type(initial_map)}')
        if initial_map is not None:
            check_undirected(initial_map)
        self._initial_map = initial_map
        if prior_history is not None and gamma_env is not None:
            raise InputError('prior_history is for online mode; in replay mode gamma_env '
                             'holds the grams')
        if prior_assignment is not None:
            if prior_history is None or initial_map is None:
                raise InputError('prior_assignment needs prior_history and initial_map')
            prior_assignment = list(prior_assignment)
            if len(prior_assignment) != len(prior_history):
                raise InputError(f'prior_assignment has {len(prior_assignment)} entries, '
                                 f'prior_history {len(prior_history)} observations')
            missing = [v for v in prior_assignment if v not in initial_map]
            if missing:
                raise InputError(f'prior_assignment names vertex {missing[0]!r}, which '
                                 f'initial_map does not have')
        self._prior_input = prior_history
        self._prior_assignment = prior_assignment
        self.space: Any = None          # any object with the space's methods, once known
        if space is not None:
            self._set_space(space)
        elif initial_map is not None and initial_map.number_of_nodes():
            lab = next(iter(initial_map.nodes(data='label')))[1]
            if lab is None:
                raise InputError('initial map vertices need a label')
            self._set_space(default_space(np.asarray(lab).size))
        elif gamma_env is not None or prior_history is not None:
            what = 'gamma_env' if gamma_env is not None else 'prior_history'
            given = gamma_env if gamma_env is not None else prior_history
            assert given is not None            # one of them (the elif)
            shape = np.shape(given)
            if len(shape) not in ((2, 3) if gamma_env is not None else (2,)):
                raise InputError(f'{what} must be (G, n, D) grams or a (T, D) history, '
                                 f'got shape {shape}' if gamma_env is not None else
                                 f'prior_history must be a (T, D) history, got shape {shape}')
            self._set_space(default_space(shape[-1]))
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
        if self._user['sigma_c'] is None:
            p['sigma_c'] = defaults.get('sigma_c')
        psi, sl, sc, ww = p['psi'], p['sigma_l'], p['sigma_c'], p['walk_weight']
        psi, sl, ww, self.edge_cost = _check_target(psi, sl, ww, p.get('edge_cost'))
        self.gram_weight = _check_gram(p.get('gram_weight'), self.gram_n, self.gram_scale)[0]
        self.psi, self.sigma_l, self.walk_weight = psi, sl, ww
        self.sigma_c = _check_sigma_c(sc)
        self._dist = self._distance_fn or space.distance
        self._phi = label_features(space)
        from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
        # these spaces' validate bounds the values (MAX_MAGNITUDE, the kinds' ranges);
        # observations of any other space are checked in update
        self._check_values = not isinstance(space, (VectorSpace, DiscreteSpace,
                                                    FingerprintSpace))

    @property
    def psi(self) -> float:
        """Prior of a new vertex (Eq. 9); may be changed between updates.

        Setting a value outside ``(0, 1]`` raises :class:`.InputError`.
        """
        return self._psi

    @psi.setter
    def psi(self, value: float) -> None:
        value = float(value)
        if not (0 < value <= 1):
            raise InputError(f'psi must be in (0, 1], got {value}')
        self._psi = value
        self._log_psi = math.log(value)

    @property
    def sigma_l(self) -> float:
        """Relative label sigma (Eq. 10); may be changed between updates.

        Setting a value outside [:data:`.MIN_SIGMA`, :data:`.MAX_SIGMA`] raises
        :class:`.InputError`.
        """
        return self._sigma_l

    @sigma_l.setter
    def sigma_l(self, value: float) -> None:
        value = float(value)
        if not (MIN_SIGMA <= value <= MAX_SIGMA):
            raise InputError(f'sigma_l must be in [{MIN_SIGMA:g}, {MAX_SIGMA:g}], got {value}')
        self._sigma_l = value
        self._inv_var = 1.0 / value ** 2

    @property
    def params(self) -> dict[str, Any]:
        """The parameters in use."""
        return dict(n=self.n, particles=self.particles, psi=getattr(self, '_psi', None),
                    sigma_l=getattr(self, '_sigma_l', None),
                    sigma_c=getattr(self, 'sigma_c', None),
                    walk_weight=getattr(self, 'walk_weight', None),
                    edge_cost=getattr(self, 'edge_cost', None),
                    gram_weight=getattr(self, 'gram_weight', None), gram_n=self.gram_n,
                    gram_scale=self.gram_scale,
                    resampling=self.resampling, weights=self.weights, prune=self.prune,
                    mode=self.mode)

    @property
    def mode(self) -> str:
        """``'online'`` or ``'replay'``."""
        return 'online' if self._gamma_input is None else 'replay'

    @property
    def history(self) -> np.ndarray:
        """Observations so far, (T, D) float64 (T may be 0; without ``prior_history``)."""
        dim = self.dim if self.space is not None else 0
        return self._own().copy() if self._t else np.empty((0, dim))

    @property
    def observations(self) -> np.ndarray:
        """``prior_history`` followed by the observations so far, (T0 + T, D) float64.

        A read-only view of the filter's own array, not a copy: a caller that keeps the
        whole history (as the mapper node does) need not hold a second one. Its rows
        never change (an update writes past them, a reset starts a new array).
        """
        view = self._hist[:self._t0 + self._t]
        view.flags.writeable = False
        return view

    @property
    def t(self) -> int:
        """Number of observations so far (given to :meth:`update`)."""
        return self._t

    @property
    def gamma_size(self) -> int:
        """Number of n-grams in Gamma so far (0: no distance to measure the map by).

        Replay mode: those of ``gamma_env``; online: the windows of ``prior_history``
        followed by the observations.
        """
        return self._ngram

    def _own(self) -> np.ndarray:
        """This filter's observations (a view; ``_hist`` starts with the prior ones)."""
        return self._hist[self._t0:self._t0 + self._t]

    @property
    def uses_consistency(self) -> bool:
        """Whether the Hausdorff term enters the weights (``sigma_c`` set)."""
        return self.sigma_c is not None

    @property
    def final_particles(self) -> list[list[int]]:
        """Assignments (internal vertex indices) of the current particles."""
        return [list(p.assign) for p in self._particles]

    # ------------------------------------------------------------------------ reset

    def reset(self) -> None:
        """Forget the history and start again (from ``initial_map`` and
        ``prior_history`` if given).

        The generator is re-created from the seed unless the seed was a
        ``numpy.random.Generator`` (that one continues). With an integer seed a reset
        filter therefore repeats its run on the same observations; with ``None`` it
        draws fresh OS entropy and need not.

        Raises
        ------
        InputError
            If ``gamma_env`` or ``initial_map`` is invalid for the space.
        """
        if not isinstance(self._seed, np.random.Generator):
            self._rng = make_rng(self._seed)
        self._t = 0
        self._t0 = 0                 # prior observations at the start of _hist
        self._hist = np.empty((0, self.dim if self.space is not None else 0))
        # Gamma's grams, when given as such or as gamma_env
        self._gamma: np.ndarray | None = None
        # the sequence whose windows Gamma is, if known
        self._gamma_steps: np.ndarray | None = None
        self._ngram = 0
        self._gram_cap = 0           # columns of the gram tables' rows
        self._particles: list[_Particle] = []
        self._ids: list[int] = []
        self._has_initial = False
        if self.space is not None:
            self._init_state()

    def _init_state(self) -> None:
        d = self.dim
        self._hist = np.empty((64, d))
        self._gamma_steps = None
        if self._gamma_input is not None:
            g = np.asarray(self._gamma_input, dtype=np.float64)
            if g.ndim == 2:
                g = self.space.validate(g)
                if len(g) < self.n:
                    raise InputError(f'gamma_env history of length {len(g)} is shorter '
                                     f'than n={self.n}')
                self._gamma_steps = g
                g = np.ascontiguousarray(history_windows(g, self.n))
            elif g.ndim == 3:
                if g.shape[1] != self.n or g.shape[2] != d or g.shape[0] == 0:
                    raise InputError(f'gamma_env must be (G, n={self.n}, D={d}) grams, '
                                     f'got shape {g.shape}')
                if not np.all(np.isfinite(g)):
                    raise InputError('gamma_env holds NaN or infinity')
                _check_magnitude(g, 'gamma_env', self._phi)
            else:
                raise InputError(f'gamma_env must be (G, n, D) grams or a (T, D) history, '
                                 f'got shape {g.shape}')
            self._gamma = g
            self._ngram = self._gram_cap = len(g)
        else:
            # online: gram j is _hist[j:j + n], read there (a copy of the windows would
            # hold n times the history)
            self._gamma = None
            self._ngram, self._gram_cap = 0, 64
            if self._prior_input is not None:
                self._load_prior()
        p = _empty_particle(16, d)
        self._ids = []
        self._has_initial = False
        if self._initial_map is not None and self._initial_map.number_of_nodes():
            p = self._load_initial()
            if self._prior_assignment is not None:
                self._continue_prior_walk(p)
        if self.uses_consistency or self.track_consistency:
            p.dg = self._table_rows(self._means(p)) if p.k else []
        self._particles = [p]

    def _continue_prior_walk(self, p: _Particle) -> None:
        """Particle ``p`` (the initial map) as if it had made the prior walk itself.

        Its vertices count as visited; their departures (walk term), the observations'
        spread about the labels (label term) and the new vertices (prior) are those of
        the prior walk, and the walk goes on from its last vertex, so the continued
        filter scores the whole history as one run would.
        """
        assert self._initial_map is not None and self._prior_assignment is not None
        index = {v: i for i, v in enumerate(self._initial_map.nodes)}
        idx = np.array([index[v] for v in self._prior_assignment], dtype=np.intp)
        if not len(idx):
            return
        k = p.k
        p.visited[idx] = True
        p.dep[:k] += np.bincount(idx[:-1], minlength=k)
        means = p.s1[:k] / p.c[:k, None]
        diff = self._phi(self._hist[:self._t0]) - means[idx]
        p.ss[:k] += np.bincount(idx, weights=np.einsum('ij,ij->i', diff, diff), minlength=k)
        p.nnew = int(len(np.unique(idx)))
        p.cur = int(idx[-1])

    def _load_prior(self) -> None:
        """Online Gamma starts with the n-grams of ``prior_history`` (in ``_hist``)."""
        prior = np.asarray(self._prior_input, dtype=np.float64)
        if prior.ndim != 2 or prior.shape[1] != self.dim:
            raise InputError(f'prior_history must be (T, D={self.dim}), got shape '
                             f'{prior.shape}')
        if len(prior):
            prior = self.space.validate(prior)
            if self._check_values:
                _check_magnitude(prior, 'prior_history', self._phi)
        t0, n = len(prior), self.n
        self._hist = np.empty((max(64, 2 * t0), self.dim))
        self._hist[:t0] = prior
        self._t0 = t0
        if t0 >= n:
            self._ngram = t0 - n + 1
            self._gram_cap = max(64, 2 * self._ngram)

    def _load_initial(self) -> _Particle:
        G = self._initial_map
        assert G is not None
        nodes = list(G.nodes)
        k = len(nodes)
        p = _empty_particle(max(16, 2 * k), self.dim)
        index = {v: i for i, v in enumerate(nodes)}
        for v, data in G.nodes(data=True):
            if 'label' not in data:
                raise InputError(f'initial map vertex {v!r} has no label')
            raw = data['label']
            if isinstance(raw, (str, bytes)) or (isinstance(raw, (list, tuple)) and any(
                    isinstance(x, (str, bytes)) for x in raw)):
                # a ground truth or an induce --grams map: say so, not numpy's dtype
                raise InputError(f'initial map vertex {v!r} has the discrete label {raw!r}, '
                                 f'not a fingerprint: start from a map of fingerprints (one '
                                 f'the mapper saved, or topomap induce --method pf)')
            lab = self.space.validate(raw)
            if lab.ndim != 1:
                raise InputError(f'initial map vertex {v!r}: label must be one fingerprint')
            c = data.get('count', 1)
            try:
                c = max(int(c), 1)
            except (TypeError, ValueError, OverflowError):    # OverflowError: inf
                raise InputError(f'initial map vertex {v!r}: bad count {c!r}') from None
            if c > _MAX_COUNT:        # would not fit the int64 counts (1e300 in a file)
                raise InputError(f'initial map vertex {v!r}: count {data["count"]!r} is '
                                 f'larger than {_MAX_COUNT}')
            i = index[v]
            p.s1[i] = self._phi(lab) * c
            p.raw[i] = lab * c
            p.c[i] = c
        for a, b in G.edges:
            if a != b:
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
        return p

    # ---------------------------------------------------------------------- scoring

    def _means(self, p: _Particle, rows: Any = None) -> np.ndarray:
        """Labels (means, original units) of vertices ``rows`` (default all)."""
        if rows is None:
            rows = slice(0, p.k)
        c = p.c[rows]
        return p.raw[rows] / np.maximum(c, 1)[..., None]

    def _dg_rows(self, labels: np.ndarray, grams: np.ndarray) -> np.ndarray:
        """(k, G, n) distances of k labels to every position of G grams."""
        return np.asarray(self._dist(labels[:, None, None, :], grams[None, :, :, :]),
                          dtype=float)

    def _gram_table(self) -> Callable[[np.ndarray], np.ndarray]:
        """:meth:`_dg_rows` of the first ``self._ngram`` grams of Gamma, as a call on
        arrays the filter never writes again.

        Gamma grown from the history (online), or given as a history (replay), holds
        its windows, so each label is compared with each observation once (instead of
        n times) and the windows are read off those distances: the same values, as a
        (k, G, n) read-only view.
        """
        ngram, n = self._ngram, self.n
        seq = self._hist if self._gamma_input is None else self._gamma_steps
        if seq is None:                             # Gamma given as grams
            assert self._gamma is not None
            grams, dg_rows = self._gamma[:ngram], self._dg_rows
            return lambda labels: dg_rows(labels, grams)
        steps, dist = seq[:ngram + n - 1] if ngram else seq[:0], self._dist

        def table(labels: np.ndarray) -> np.ndarray:
            return _windows(np.asarray(dist(labels[:, None, :], steps[None, :, :]),
                                       dtype=float), n, ngram)
        return table

    def _table_rows(self, labels: np.ndarray) -> list[np.ndarray]:
        """One new table row (G capacity, n) per label, filled for the grams so far."""
        rows = np.zeros((len(labels), self._gram_cap, self.n))
        if self._ngram:
            rows[:, :self._ngram] = self._gram_table()(labels)
        return list(rows)

    def _add_gram_column(self, j: int) -> None:
        """Every particle's table gets gram j, once per row however many share it."""
        done: dict[int, tuple[np.ndarray, np.ndarray]] = {}   # id -> (row, its update)
        for p in self._particles:
            if not p.k:
                continue
            rows = p.dg
            assert rows is not None             # called when the tables are tracked
            todo = [v for v in range(p.k) if id(rows[v]) not in done]
            if todo:
                vals = self._dg_rows(self._means(p, todo),
                                     self._hist[None, j:j + self.n])[:, 0]
                for v, val in zip(todo, vals):
                    row = new = rows[v]
                    if len(row) <= j:
                        new = _grow(row, self._gram_cap, (0,))
                    new[j] = val
                    done[id(row)] = (row, new)      # the old row kept: its id stays unique
            for v in range(p.k):
                rows[v] = done[id(rows[v])][1]

    def _walk_term(self, p: _Particle) -> float:
        if self.walk_weight == 0:
            return 0.0
        k = p.k
        deg = p.deg[:k]
        return -self.walk_weight * float((p.dep[:k] * _log_deg(k + 1)[deg]).sum())

    def _log_pi_static(self, p: _Particle) -> float:
        # kept per particle (a particle is not changed once made; the filter scores
        # each several times per step) for the parameters it was computed with
        key = (self._inv_var, self._log_psi, self.walk_weight, self.edge_cost)
        if p.static_key != key:
            p.static = -float(p.ss[:p.k].sum()) * self._inv_var + p.nnew * self._log_psi \
                + self._walk_term(p) - self.edge_cost * 0.5 * float(p.deg[:p.k].sum())
            p.static_key = key
        return p.static

    def _ext_id(self, i: int) -> int:
        while len(self._ids) <= i:
            self._ids.append(max(self._ids, default=-1) + 1)
        return self._ids[i]

    # ----------------------------------------------------------------------- update

    def update(self, fingerprint: np.ndarray, *, use_consistency: bool = True) -> PFStep:
        """Process one observation: expand, weight, resample.

        If it raises, the filter is as it was before the call (history, Gamma,
        particles and random generator), so the same observation may be given again.

        Parameters
        ----------
        fingerprint : ndarray (D,)
            One observation (the first one fixes the space when none was given).
        use_consistency : bool
            With ``sigma_c`` set: weight this step's children with the consistency term
            (default). False weights them without it (their term 0, their distance
            NaN), e.g. after this call raised :class:`.TooManyWalks`; Gamma still grows
            by the observation's n-gram. Ignored without ``sigma_c``.

        Returns
        -------
        PFStep
            About the best particle: its current place (map vertex id), its number of
            vertices, its Hausdorff consistency (NaN when not tracked), weight.

        Raises
        ------
        InputError
            NaN/inf, non-numeric, wrong length, empty, or not one fingerprint, or a
            value beyond :data:`MAX_MAGNITUDE` (also in label space); for the first
            observation also what :class:`ParticleFilter` checks once the space is
            known.
        TooManyWalks
            With ``sigma_c`` set (and ``use_consistency``), if a child's map has too
            many walks of ``n`` vertices for its distance; without ``sigma_c``, if
            ``track_consistency`` and ``too_many_walks='raise'`` and the best map has.
        """
        if self.space is None:
            try:
                arr = np.asarray(fingerprint, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise InputError(f'fingerprint is not numeric: {exc}') from None
            if arr.ndim != 1 or arr.size == 0:
                raise InputError(f'one fingerprint (D,) expected, got shape {arr.shape}')
            self._set_space(default_space(arr.size))
            self._init_state()
        x = self.space.validate(fingerprint)
        if x.ndim != 1:
            raise InputError(f'one fingerprint (D,) expected, got shape {x.shape}')
        if self._check_values:
            _check_magnitude(x, 'fingerprint', self._phi)
        t, ngram = self._t, self._ngram
        rng_state = self._rng.bit_generator.state
        try:
            best = self._step(x, use_consistency)
        except BaseException:
            # Rows past _t / _ngram (history, Gamma, the tables' new column) are unread
            # until written again; the particles are only replaced on success.
            self._t, self._ngram = t, ngram
            self._rng.bit_generator.state = rng_state
            raise
        tracked = self.uses_consistency or self.track_consistency
        init_k = self._initial_map.number_of_nodes() \
            if self._has_initial and self._initial_map is not None else 0
        return PFStep(t=t, current_place=self._ext_id(best.cur), n_vertices=best.k,
                      consistency=best.dh if tracked else float('nan'),
                      weight=float(math.exp(best.logw)),
                      log_score=self._log_pi_static(best) + best.cons,
                      new_vertex=bool(best.c[best.cur] == 1 and best.cur >= init_k))

    def _step(self, x: np.ndarray, use_consistency: bool) -> _Particle:
        """:meth:`update`'s work on a checked observation; returns the best particle."""
        t0, t = self._t0, self._t
        if t0 + t >= len(self._hist):
            self._hist = _grow(self._hist, 2 * len(self._hist), (0,))
        self._hist[t0 + t] = x
        self._t = t + 1
        end = t0 + self._t
        tracked = self.uses_consistency or self.track_consistency
        if self._gamma_input is None and end >= self.n:
            j = self._ngram                        # the window _hist[end - n:end]
            if j >= self._gram_cap:
                self._gram_cap *= 2
            self._ngram = j + 1
            if tracked:
                self._add_gram_column(j)
        xs = self._phi(x)
        children = self._expand(xs)
        particles = self._select(children, x, xs, use_consistency)
        best = particles[self._best_index(particles)]
        if self.track_consistency and not self.uses_consistency:
            best.dh = self._hausdorff(best)
        self._particles = particles
        return best

    def _expand(self, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                               np.ndarray, np.ndarray]:
        """All children: upper-bound log-weights, parent, target, static delta, label delta."""
        ubs, deltas, labs, sizes = [], [], [], []
        lw = self.walk_weight
        for p in self._particles:
            k, u = p.k, p.cur
            # child logw = base + delta + child cons; 'fresh': the child's log target,
            # 'sequential': parent weight x pi_t(child) / pi_{t-1}(parent)
            base = (self._log_pi_static(p) if self.weights == 'fresh'
                    else p.logw - p.cons)
            lab = np.zeros(k + 1)
            if k:
                c = p.c[:k].astype(float)
                diff = xs[None, :] - p.s1[:k] / c[:, None]
                lab[:k] = -(c / (c + 1.0)) * np.einsum('ij,ij->i', diff, diff) * self._inv_var
            delta = lab.copy()
            delta[k] += self._log_psi
            if u >= 0 and (lw or self.edge_cost):
                has = np.zeros(k + 1, dtype=bool)
                has[:k] = p.adj[u, :k]
            if u >= 0 and lw:
                logd = _log_deg(k + 2)
                du, deg_u = int(p.dep[u]), int(p.deg[u])
                cur_u = float(du * logd[deg_u])
                same = -(float((du + 1) * logd[deg_u]) - cur_u)
                grow_u = -(float((du + 1) * logd[deg_u + 1]) - cur_u)
                dv = np.zeros(k + 1)
                if k:
                    dd, deg = p.dep[:k], p.deg[:k]
                    dv[:k] = -(dd * logd[deg + 1] - dd * logd[deg])
                delta += lw * np.where(has, same, grow_u + dv)
            if u >= 0 and self.edge_cost:
                delta -= self.edge_cost * ~has
            ub = base + delta
            if u >= 0:
                ub[u] = -np.inf  # no self-loops
            ubs.append(ub)
            deltas.append(delta)
            labs.append(lab)
            sizes.append(k + 1)
        parents = np.repeat(np.arange(len(sizes)), sizes)
        starts = np.cumsum(sizes) - sizes
        targets = np.arange(len(parents)) - np.repeat(starts, sizes)
        return (np.concatenate(ubs), parents, targets, np.concatenate(deltas),
                np.concatenate(labs))

    def _child_state(self, p: _Particle, v: int, x: np.ndarray, xs: np.ndarray,
                     lab: float) -> _Particle:
        c = p.copy()
        cap = c.s1.shape[0]
        if v == c.k:
            if v >= cap:
                ncap = 2 * cap
                c.s1 = _grow(c.s1, ncap, (0,))
                c.raw = _grow(c.raw, ncap, (0,))
                c.c = _grow(c.c, ncap, (0,))
                c.ss = _grow(c.ss, ncap, (0,))
                c.adj = _grow(c.adj, ncap, (0, 1))
                c.deg = _grow(c.deg, ncap, (0,))
                c.dep = _grow(c.dep, ncap, (0,))
                c.visited = _grow(c.visited, ncap, (0,))
            c.k += 1
            c.nnew += 1
        c.ss[v] -= lab / self._inv_var  # lab = -c/(c+1) ||x - mean||^2 / sigma^2
        c.s1[v] += xs
        c.raw[v] += x
        c.c[v] += 1
        u = c.cur
        if u >= 0:
            if not c.adj[u, v]:
                c.adj[u, v] = c.adj[v, u] = True
                c.deg[u] += 1
                c.deg[v] += 1
            c.dep[u] += 1
        c.visited[v] = True
        c.assign.append(v)
        c.cur = v
        if c.dg is not None:
            row = self._table_rows(self._means(c, [v]))[0]
            if v < len(c.dg):
                c.dg[v] = row
            else:
                c.dg.append(row)
        return c

    def _hausdorff(self, p: _Particle) -> float:
        return self.hausdorff_task(p)()

    def hausdorff_task(self, p: _Particle) -> Callable[[], float]:
        """Particle ``p``'s Hausdorff distance as a call that needs neither ``p`` nor
        the filter again.

        The call works on copies of ``p``'s labels and adjacency and on the history's
        grams so far (rows the filter never writes again), so the filter may go on
        updating, in another thread, while it runs.

        Parameters
        ----------
        p : particle
            One of the filter's own particles (the mapper node passes the best one).

        Returns
        -------
        callable
            A call without arguments that returns the Hausdorff distance (Eqs. 11-12)
            of ``p``'s map to the history's grams so far (0 before any gram), or NaN
            when the map has too many walks and ``too_many_walks`` is ``'nan'``
            (without ``sigma_c``).

        Raises
        ------
        TooManyWalks
            From the call, when the map has more than
            :data:`~topomap_ros.core.grams.MAX_WALKS` walks of ``n`` vertices and NaN
            is not asked for.
        """
        if not self._ngram or p.k == 0:
            return lambda: 0.0
        k, n = p.k, self.n
        # untracked: distances for this call only; a cached table would not grow with
        # the history's grams (only tracked particles' tables do)
        dg = None if p.dg is None else p.table(self._ngram)
        means = self._means(p) if dg is None else None          # a new array
        table = self._gram_table()
        adj = p.adj[:k, :k].copy()
        visited = p.visited[:k].copy() if self._has_initial else None
        nan_ok = self.too_many_walks == 'nan' and not self.uses_consistency

        def run() -> float:
            try:
                check_walk_count(adj, n)             # before the table is computed
            except TooManyWalks:
                if nan_ok:
                    return math.nan
                raise
            if dg is None:
                assert means is not None            # made above when there is no table
                return hausdorff_of_adjacency(table(means), adj, n, visited)
            return hausdorff_of_adjacency(dg, adj, n, visited)
        return run

    def _select(self, children: tuple, x: np.ndarray, xs: np.ndarray,
                use_consistency: bool = True) -> list[_Particle]:
        ub, parents, targets, deltas, labs = children
        states: dict[int, _Particle] = {}
        unweighted = self.uses_consistency and not use_consistency
        if not self.uses_consistency or unweighted:
            logw = ub
        else:
            assert self.sigma_c is not None     # uses_consistency
            order = np.argsort(-ub, kind='stable')
            logw = np.full(len(ub), -np.inf)
            best = -np.inf
            for rank, i in enumerate(order.tolist()):
                if not ub[i] > best - self.prune or rank >= self.max_scored:
                    break
                parent = self._particles[parents[i]]
                c = self._child_state(parent, int(targets[i]), x, xs, float(labs[i]))
                c.dh = self._hausdorff(c)
                c.cons = -(c.dh / self.sigma_c) ** 2 if math.isfinite(c.dh) else -np.inf
                logw[i] = ub[i] + c.cons
                states[i] = c
                best = max(best, logw[i])
            if states and not np.isfinite(logw).any():
                # every scored child is infinitely inconsistent (no walk of n vertices
                # yet): the other terms decide among them; unscored ones stay out
                scored = list(states)
                logw[scored] = ub[scored]
        untempered = logw
        if self.temperature != 1.0:
            logw = logw / self.temperature
        if self.resampling == 'optimal':
            idx, new_lw = optimal_resample(logw, self.particles, self._rng)
        else:
            idx = systematic_resample(logw, self.particles, self._rng)
            new_lw = np.full(len(idx), -math.log(len(idx)))
        if self.weights == 'sequential' and self.temperature != 1.0:
            # children were drawn by w ** (1 / T): the importance weight they carry is
            # corrected by w ** (1 - 1 / T), so the tempering does not compound
            v = new_lw + (1.0 - 1.0 / self.temperature) * untempered[idx]
            if np.isfinite(v).all():
                new_lw = v - np.logaddexp.reduce(v)
        out = []
        used: set[int] = set()
        for i, lw in zip(idx.tolist(), new_lw.tolist()):
            scored_c = states.get(i)
            if scored_c is not None and i not in used:
                c = scored_c
            else:
                parent = self._particles[parents[i]]
                c = self._child_state(parent, int(targets[i]), x, xs, float(labs[i]))
                if unweighted:
                    c.dh, c.cons = math.nan, 0.0
                elif self.uses_consistency:
                    c.dh = states[i].dh
                    c.cons = states[i].cons
            used.add(i)
            c.logw = lw
            out.append(c)
        return out

    def _best_particle(self) -> _Particle:
        return self._particles[self._best_index(self._particles)]

    def _best_index(self, particles: Sequence[_Particle]) -> int:
        scores = [self._log_pi_static(p) + p.cons for p in particles]
        return int(np.argmax(scores))

    # ------------------------------------------------------------------------- best

    def best(self, *, refine: bool = False) -> PFResult:
        """The particle with the highest log target density, as a map.

        Parameters
        ----------
        refine : bool
            Improve the final particles with :func:`refine_assignment` first (the
            assignment may then differ from every particle). Ignored with an
            ``initial_map`` or ``prior_history`` or before the second observation.

        Returns
        -------
        PFResult

        Raises
        ------
        InputError
            Before the first observation (without an initial map).
        """
        if self.space is None or not self._particles or (self._t == 0 and not self._has_initial):
            raise InputError('no observation yet: nothing to return')
        p = self._best_particle()
        if refine and not self._has_initial and not self._t0 and self._t >= 2:
            return self._refined()
        # before the first update the (initial) particle's distance was never computed
        tracked = (self.uses_consistency or self.track_consistency) and self._t
        dh = p.dh if tracked else self._hausdorff(p)
        return self._result(p, dh)

    def _refined(self, extra_starts: Sequence[Sequence[int]] = (),
                 whiten_rounds: int = 0) -> PFResult:
        X = self._own()
        starts = []
        seen = set()
        for q in sorted(self._particles, key=lambda q: -(self._log_pi_static(q) + q.cons)):
            key = tuple(q.assign)
            if key not in seen:
                seen.add(key)
                starts.append(q.assign)
        starts = starts[:self.refine_starts] + [list(a) for a in extra_starts]
        xs = self._phi(X)
        best_a = self._search(xs, starts)
        if best_a is None:
            # no start scores finitely (cannot happen for inputs within MAX_MAGNITUDE):
            # the filter's best particle, unrefined
            _log.warning('refinement: no start has a finite score; returning the '
                         "filter's best particle unrefined")
            p = self._best_particle()
            return self._result(p, p.dh if (self.uses_consistency or self.track_consistency)
                                else self._hausdorff(p))
        for _ in range(whiten_rounds):
            # hard EM on the label metric: whitened by the within-vertex covariance of
            # the current assignment, fixed during the search (so no log-determinant)
            best_a = self._search(whitened_labels(xs, best_a), [best_a]) or best_a
        gram = self._gram_term(xs)          # the result is scored on the usual features
        q = self._replay_assignment(best_a)
        self._refined_particle = q
        best_w = float(math.exp(self._best_particle().logw))
        return self._result(q, self._hausdorff(q), weight=best_w,
                            gram=self._gram_of(q, gram) if gram is not None else 0.0)

    def _search(self, xs: np.ndarray, starts: Sequence[Sequence[int]]) -> list[int] | None:
        """The refinement's best assignment on label features xs (None: no finite score).

        Local search from every start, the iterated local search, then the local search
        with the unseen-gram term from every start and from the best so far, and the
        look-ahead search.
        """
        best_a, best_s = None, -np.inf
        for a in starts:
            part = _Partition(xs, np.asarray(a), self._inv_var, self._log_psi,
                              self.walk_weight, self.edge_cost)
            part.local_search()
            sc = part.total()
            if sc > best_s + 1e-9:
                best_s, best_a = sc, part.compact_assignment()
        if best_a is None:
            return None
        if self.refine_iters > 0:
            rng = (self._seed if isinstance(self._seed, np.random.Generator)
                   else make_rng(self._seed))
            part = _Partition(xs, np.asarray(best_a), self._inv_var,
                              self._log_psi, self.walk_weight, self.edge_cost)
            sc = part.iterated_search(rng, self.refine_iters)
            if sc > best_s + 1e-9:
                best_s, best_a = sc, part.compact_assignment()
        gram = self._gram_term(xs)
        if gram is not None:
            # the same local search with the unseen-gram term, from every start and from
            # the best map without it; the best of these under the full score wins
            best_s, best_gram_a = -np.inf, best_a   # kept if none scores finitely
            for a in list(starts) + [best_a]:
                _, inv = np.unique(np.asarray(a), return_inverse=True)
                part = _Partition(xs, inv, self._inv_var, self._log_psi,
                                  self.walk_weight, self.edge_cost, gram)
                sc = part.local_search()
                if sc > best_s + 1e-9:
                    best_s, best_gram_a = sc, part.compact_assignment()
            best_a = best_gram_a
            if self.deep_search:
                part = _Partition(xs, np.unique(best_a, return_inverse=True)[1],
                                  self._inv_var, self._log_psi, self.walk_weight,
                                  self.edge_cost, gram)
                part.deep_search(part.local_search())
                best_a = part.compact_assignment()
        return best_a

    def _gram_term(self, xs: np.ndarray | None = None) -> _GramTerm | None:
        """The unseen-gram term over the whole history (None when its weight is 0), on
        label features ``xs`` (default: the history's)."""
        if self.gram_weight == 0 or self._t < self.gram_n:
            return None
        return _GramTerm(self._phi(self._own()) if xs is None else xs, self.gram_n,
                         self.gram_weight, self.gram_scale, self._inv_var)

    def _gram_of(self, p: _Particle, gram: _GramTerm | None = None) -> float:
        """The unseen-gram term of particle p's map (``gram``: one already built)."""
        gram = gram or self._gram_term()
        if gram is None or p.k == 0:
            return 0.0
        mu = p.s1[:p.k] / np.maximum(p.c[:p.k], 1)[:, None]
        return gram.value(mu, p.adj[:p.k, :p.k])

    def _replay_assignment(self, assignment: Sequence[int]) -> _Particle:
        """A particle that followed ``assignment`` (indices in order of first use)."""
        X = self._own()
        p = _empty_particle(16, self.dim)   # no gram table while replaying: built once
        for t, v in enumerate(assignment):
            x = X[t]
            xs = self._phi(x)
            lab = 0.0
            if v < p.k:
                cnt = float(p.c[v])
                diff = xs - p.s1[v] / cnt
                lab = -(cnt / (cnt + 1.0)) * float(diff @ diff) * self._inv_var
            elif v != p.k:
                raise InputError('assignment must number vertices in order of first use')
            p = self._child_state(p, int(v), x, xs, lab)
        if self.uses_consistency or self.track_consistency:
            p.dg = self._table_rows(self._means(p)) if p.k else []
            p.dh = self._hausdorff(p)
        else:
            p.dh = 0.0
        p.cons = -(p.dh / self.sigma_c) ** 2 if self.sigma_c is not None else 0.0
        return p

    def _result(self, p: _Particle, dh: float, weight: float | None = None,
                gram: float = 0.0) -> PFResult:
        G: nx.Graph = nx.Graph()
        discrete = isinstance(self.space, DiscreteSpace)
        means = self._means(p)
        for i in range(p.k):
            mu = means[i]
            if discrete:
                G.add_node(self._ext_id(i), label=self.space.decode(mu), label_vector=mu,
                           count=int(p.c[i]))
            else:
                G.add_node(self._ext_id(i), label=mu, count=int(p.c[i]))
        rows, cols = np.nonzero(np.triu(p.adj[:p.k, :p.k]))
        G.add_edges_from((self._ext_id(int(a)), self._ext_id(int(b)))
                         for a, b in zip(rows, cols))
        cons = -(dh / self.sigma_c) ** 2 if self.sigma_c is not None and math.isfinite(dh) \
            else p.cons
        # every id is made above (p.assign < p.k): a lookup, not a call, per step
        return PFResult(graph=G, assignment=list(map(self._ids.__getitem__, p.assign)),
                        consistency=float(dh),
                        weight=float(math.exp(p.logw)) if weight is None else weight,
                        current_place=self._ext_id(p.cur) if p.cur >= 0 else -1,
                        log_score=self._log_pi_static(p) + cons + gram, n=self.n,
                        params=self.params)
