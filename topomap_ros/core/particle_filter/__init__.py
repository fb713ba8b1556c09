"""Particle filter over (map, place) for noisy fingerprint histories (paper section 5).

The state of a particle is a topological map (vertices carrying a fingerprint label, the
running mean of the observations assigned to them) and the vertex the robot is at.
Every observation expands each of the N particles into K + 1 children (section 5.1.1):
a move to each of the K existing vertices other than the current one (the edge from the
current vertex is added if it is new) and a move to a new vertex. The children are
weighted (Eq. 10) and resampled back to N.

Target distribution and weights
-------------------------------
Every term is a *fresh* evaluation of the particle's current map and assignment
``a_1..a_t`` (the log target density of the particle)::

    log pi_t(s) = - sum_v SS_v / sigma_l^2                       label term, Eq. 10
                  + (#new vertices) * log psi                    Eq. 9
                  - walk_weight * sum_v dep(v) * log deg(v)      random-walk term
                  - (d_H(Gamma, Grams(G_s, n)) / sigma_c)^2      consistency, Eqs. 10-12

``SS_v`` is the within-vertex sum of squared Euclidean distances (Eq. 10's norm) of
the observations assigned to v to their running mean, in the label space of
:func:`label_features` (fingerprints in units of the kind's typical within-place
spread; histograms in the Hellinger embedding sqrt(h)); adding observation x to a
vertex with c observations and mean l adds ``c / (c + 1) * ||x - l||^2``, i.e. Eq. 10's
label factor ``exp(-(||x - l|| / sigma_l)^2)`` with the shrinkage c / (c + 1) of a mean
estimated from c observations; a new vertex takes the observation as its label.
``dep(v)`` is the number of departures from v and ``deg(v)`` its degree.

Weights: accumulated or recomputed? (``weights``)
-------------------------------------------------
The consistency term is a property of the whole current map, evaluated afresh at every
step (as the paper does), so multiplying Eq. 10 into the previous weight at every step
would count the same inconsistency t times. Two consistent choices remain:

* ``'fresh'`` (default): a child's weight is its log target ``pi_t`` itself, i.e. the
  whole map and assignment are scored afresh at every step (the label and prior terms
  of the past are part of that score, not of the weight history). Resampling then
  keeps the best-scoring hypotheses; this is a search for the most probable map.
* ``'sequential'``: a sequential Monte Carlo sampler over the targets ``pi_t``
  (Del Moral, Doucet & Jasra 2006): weight = parent weight x ``pi_t(child) /
  pi_{t-1}(parent)``; the proposal enumerates all K + 1 children, so no proposal
  density enters. With 10 particles this loses the true hypothesis while keeping far
  worse ones: particles resampled with weight 1/c keep that weight whatever their
  score, e.g. on a well separated 1-D history the ground-truth prefix (log pi -56.6,
  best particle -55.6) was dropped while particles at -77 survived, and the run ended
  with 14 vertices for 9 places; with ``'fresh'`` the same run is exact.

:func:`map_score` evaluates the same ``log pi`` for any given assignment (e.g. the
ground truth), so search failures (the truth scores higher than the filter's map) can
be told from model failures (the filter's wrong map scores higher than the truth).

Deviations from the paper (each switchable; ``experiments/pf_tradeoff.py`` measures them)
-----------------------------------------------------------------------------------------
* **Random-walk term** (``walk_weight``, default 1; 0 gives the paper's Eq. 9): a move
  along the map's edges has the probability of a uniform random walk, 1 / deg (the
  traversal model of the paper's own simulation: "selects an arbitrary adjacent
  vertex"), evaluated with the current degrees. Merging two places raises the degree
  of the merged vertex and every later departure from it pays; so do spurious edges.
* **Consistency term off by default** (``sigma_c=None``): a 100-step traversal shows
  only a small share of the graph's 5-grams, so the max-based Hausdorff distance of the
  *true* map is dominated by walks the traversal never made; pf-tradeoff shows it is
  as large for wrongly merged maps as for the true one (often larger), i.e. it cannot
  separate them and only adds noise to the weights. Set ``sigma_c`` to use it; the
  distance itself is always computed for the returned map and reported.
* **Resampling** (``resampling``): default ``'optimal'``, the stratified optimal
  resampling of Fearnhead & Clifford (2003) for exhaustively enumerated discrete
  children (no child drawn twice; large weights kept deterministically, the rest thinned
  by a systematic low-variance draw); ``'systematic'`` is textbook systematic resampling
  to N equal-weight particles.
* **Refinement** (``refine``, :func:`refine_assignment`; on in :func:`induce_pf` unless
  ``sigma_c`` is set): after the last observation the best three final particles'
  assignments are improved by a greedy local search on the same ``log pi`` without the
  consistency term (single-step reassignments, vertex merges, and splits of a vertex
  whose visits fall into groups with disjoint neighbour sets, also with the links
  through one shared neighbour ignored, and a hard-EM step that
  re-decodes the whole history by Viterbi on the current map). The filter commits to
  merges early, when the evidence against them (later departures over edges the merge
  forces) has not arrived yet; with 10 particles those decisions cannot be undone, the
  refinement undoes some. ``passes=2`` in :func:`induce_pf` also refines from the
  particles of a second filter run on the reversed history; ``search_iters`` adds an
  iterated local search (random 2-means splits and time-window transfers between
  vertices, each followed by the local search, kept only if the score rises).
* **What limits the isomorphic rate is the objective, not the search** (measured before
  the unseen-gram term and the shared-neighbour split below). On 200 colour
  traversals (fig10 seeds) the local search started at the ground truth ends at an
  isomorphic map in 176, but in 138 the filter's (wrong) map scores strictly higher
  than that refined truth; searching harder finds yet higher-scoring wrong maps and
  leaves the isomorphic count about where it was: ``search_iters=30`` raised "map
  scores >= truth" from 147 to 166 of 200 colour traversals and from 122 to 147 of 200
  fused ones, isomorphic 6 -> 4 colour and 42 -> 45 fused, at 5 times the cost
  (``passes=2`` on 40: 1 -> 2 colour, 12 -> 14 fused). Such a map typically merges
  look-alike places and splits places whose recordings fall into two groups: e.g.
  label term -36.5 instead of the truth's -99.1 for 9 nats of prior and 29 of walk
  term (a new vertex costs only ``log psi``; its label is free).
* **Unseen-gram term in the refinement** (``gram_weight``, ``gram_n`` = 3,
  ``gram_scale``; :class:`_GramTerm`): the refinement's local search, from the filter's
  best particles and from the best map without the term, adds
  ``-gram_weight * sum_w min(1, g(w) / gram_scale)`` over the map's walks w of
  ``gram_n`` vertices, with ``g(w)`` the max-norm (Eq. 12) squared label distance of
  w's label sequence to the nearest history n-gram (units of ``sigma_l^2``). The
  paper's consistency idea as a soft count instead of the Hausdorff maximum: a merge of
  look-alike places creates walks that cross between their neighbourhoods, which the
  history never shows. On the 200 fig10 colour traversals it raised the isomorphic
  count from 6 to 25 (fused 42 -> 54); on sonar and on discrete labels it changed
  nothing on 40 tuning traversals (seed 1) for weights 0.3-3, so its default weight is
  1 for colour and fused kinds and 0 otherwise. Only the refinement uses it (the
  filter's weights and :class:`PFStep` scores do not); :attr:`PFResult.log_score` of a
  refined result and :func:`map_score` include it.
* **Look-ahead search with the unseen-gram term** (``deep_search``, on by default;
  :meth:`_Partition.deep_search`): after that local search, every split (the groups
  of the split move, also with the links through any two neighbours ignored) and every
  merge of two non-adjacent vertices with close labels is followed by a local search
  and kept if the result scores higher. Merged look-alike places often come in coupled
  pairs (Wean Hall 1/4 and their neighbours 5/7: the edges 1-5 and 4-7 become one), and
  undoing one merge alone lowers the score; only undoing both raises it. On 200 tuning
  traversals (seed 1) it raised the isomorphic count from 82 to 97 (fused) and from 26
  to 39 (colour), at 1.8 times the refinement's cost. Chains of such pairs (1/4, 5/7,
  3/9) need two adjacent vertices split together: the ``PAIR_SPLITS`` best of those
  (by the score without the gram term) are tried too, which raised the counts to 108
  (fused) and 52 (colour) at 1.6 times the cost again. Without the gram term (sonar,
  discrete labels) the look-ahead changed nothing on 200 tuning traversals (0 -> 0,
  7 -> 6) at 12 times the cost, so it runs only with the term.
* **Hard-EM label metric** (``whiten_labels`` of :func:`induce_pf`, default one round
  for the colour and fused kinds, off for the others, :data:`WHITEN_LABELS`;
  :func:`whitened_labels`): after the refinement, the label features are whitened by
  the pooled within-vertex covariance of the refined assignment (shrunk towards a
  scaled identity by OAS, rescaled to keep that assignment's label term) and the
  refinement runs again on them from that assignment, as many rounds as asked. No
  ground truth is used: directions in which the recordings of a vertex vary count less,
  directions in which none vary count more. The metric is fixed within a search, so
  maps are compared without its log-determinant; the returned map is scored with the
  usual isotropic term. On 100 tuning traversals (seed 1) one round raised the
  isomorphic count from 28 to 41 (colour) and from 55 to 59 (fused), at 1.4 and 1.9
  times the cost (one run each); a second round gave 40 and 59. A 100-step traversal
  of the database replays 4-5 recordings per place (the within-vertex deviations span
  about 25 of the 125 dimensions), which could flatter an in-sample metric; with a new
  recording every visit (``tools/probe_fresh_recordings.py``: deviations of full rank)
  it helps more, fused 30 -> 46 of 100 tuning traversals (results/README.md).
* **Edge prior** (``edge_cost``, default 0 = off): ``- edge_cost * |E|`` in the log
  target. With 3 nats (and psi 0.05) a local search started at the true colour map
  stays isomorphic in 32/40 traversals instead of 28/40 (pf-tradeoff), but end-to-end
  isomorphic rates did not change measurably, so it is off by default.
* **Tempering** (``temperature``, default 1): resampling uses ``weights ** (1 / T)``.
* **Label space** (:func:`label_features`): histogram parts enter the label term as
  sqrt(h) (Hellinger embedding) instead of raw bin values; the Hausdorff distance of
  Eq. 12 still uses the kind's own distance (``space.distance``).
* **Pruning** (``prune``, ``max_scored``): with ``sigma_c`` set, children whose weight,
  bounded from above without the consistency term (which is <= 0), is below
  ``exp(-prune)`` times the best scored child's, and all but the ``max_scored`` (3 N)
  children with the highest bound, are not scored for consistency and get weight 0.
* No self-loops: consecutive observations are distinct place visits (a place detector
  emits one event per visit), so a child never stays at the current vertex.

Modes
-----
*replay* (the paper's): ``gamma_env`` holds the n-grams of the whole history (computed
after the exploration) and the history is then replayed step by step. *online*
(``gamma_env=None``): the grams are those of the history so far; the ROS mapper node
runs this, one :meth:`ParticleFilter.update` per observation. An online filter continued
from a map induced earlier (``initial_map`` with ``prior_history``, as the mapper does
after a re-induction) starts with the grams of that map's history, so Gamma is always
the whole history's; with ``prior_assignment`` it also goes on from that walk's last
place and scores the whole history as one run would.

Speed
-----
Per particle the sufficient statistics of every vertex (sum, count, within sum of
squares), the adjacency, degrees and departures are kept, so a child's label, prior
and walk terms are O(D) updates, vectorised over the K + 1 children. For the
Hausdorff distance the per-vertex distances of the labels to every gram position,
``Dg[v, j, k] = d(l_v, Gamma_j[k])``, are kept per particle; a child changes one row
(online, Gamma holds the history's windows, so the row is read off the label's
distances to the observations). The distance is the min/max of Eqs. 11-12 over
``g[w, j] = max_k Dg[w_k, j, k]`` for the map's walks w, computed without forming all
of ``g`` (:func:`hausdorff_of_adjacency`). Only children that survive the pruning
bound are scored for consistency.
"""

from topomap_ros.core.bounds import MAX_SIGMA, MAX_WEIGHT, MIN_SIGMA
from topomap_ros.core.grams import count_walks, walks_of_adjacency
from topomap_ros.core.particle_filter.spaces import (
    DEFAULTS, DiscreteSpace, HELLINGER_SCALES, LABEL_SCALES, MAX_MAGNITUDE, WHITEN_LABELS,
    VectorSpace, default_params, default_space, default_whiten_labels, label_features,
    label_scales)
from topomap_ros.core.particle_filter.resampling import (
    _cumulative, normalise_log_weights, optimal_resample, systematic_resample)
from topomap_ros.core.particle_filter.hausdorff import (
    _walk_gram_distances, hausdorff_of_adjacency, hausdorff_rows)
from topomap_ros.core.particle_filter.common import _log_deg
from topomap_ros.core.particle_filter.refine import (
    GRAM_N, GRAM_SCALE, REFINE_ITERS, _GramTerm, _Partition, _link_groups, refine_assignment,
    whitened_labels)
from topomap_ros.core.particle_filter.filter import PFResult, PFStep, ParticleFilter
from topomap_ros.core.particle_filter.induce import induce_pf, induce_pf_labels, map_score

__all__ = [
    'PFStep', 'PFResult', 'ParticleFilter', 'induce_pf', 'induce_pf_labels',
    'DiscreteSpace', 'VectorSpace', 'default_space', 'DEFAULTS', 'default_params',
    'WHITEN_LABELS', 'default_whiten_labels',
    'systematic_resample', 'optimal_resample', 'normalise_log_weights',
    'map_score', 'walks_of_adjacency', 'count_walks', 'hausdorff_rows',
    'hausdorff_of_adjacency', 'refine_assignment', 'whitened_labels',
    'label_scales', 'label_features', 'LABEL_SCALES', 'HELLINGER_SCALES', 'REFINE_ITERS',
    'GRAM_N', 'GRAM_SCALE', 'MIN_SIGMA', 'MAX_SIGMA', 'MAX_WEIGHT', 'MAX_MAGNITUDE',
]
