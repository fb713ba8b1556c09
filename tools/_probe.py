"""What the probe scripts share: their flags, and the filter's wrong maps on traversals.

Each probe runs the particle filter (10 particles, n = 5, the kind's defaults) on random
Wean Hall traversals (by default 100 tuning traversals of 100 steps, seed 1) and looks
at the ones whose map is not isomorphic to the visited part of the graph.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import networkx as nx
import numpy as np
from joblib import Parallel, delayed

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: E402
from topomap_ros.core.isomorphism import structure_isomorphic  # noqa: E402
from topomap_ros.core.particle_filter import PFResult, induce_pf  # noqa: E402
from topomap_ros.experiments import _pf_common as C  # noqa: E402


class Failure(NamedTuple):
    """A traversal whose filter map is wrong."""

    seed: int
    walk: list[int]
    X: np.ndarray
    space: FingerprintSpace
    result: PFResult
    truth: nx.Graph


def arguments(doc: str, more: Callable[[argparse.ArgumentParser], Any] | None = None
              ) -> argparse.Namespace:
    """The probes' flags: --kind, --traversals, --length, --seed (and those ``more``
    adds to the parser)."""
    ap = argparse.ArgumentParser(description=doc.split('\n\n')[0])
    if more is not None:
        more(ap)
    ap.add_argument('--kind', default='sonar_radius+rgb_hist_5x5x5')
    ap.add_argument('--traversals', type=int, default=100)
    ap.add_argument('--length', type=int, default=100)
    ap.add_argument('--seed', type=int, default=1)
    return ap.parse_args()


def failure(kind: str, seed: int, length: int) -> Failure | None:
    """The filter's run on traversal ``seed``, None if its map is right."""
    walk, X = C.traversal(kind, length, seed)
    space = FingerprintSpace(kind)
    # without the label metric: the failures results/README.md describes were measured so
    res = induce_pf(X, 5, particles=10, seed=seed, space=space, whiten_labels=0)
    truth = C.visited_subgraph(wean_hall.wean_graph(), walk)
    if structure_isomorphic(res.graph, truth):
        return None
    return Failure(seed, walk, X, space, res, truth)


def over_failures(measure: Callable[[Failure], Any], args: argparse.Namespace) -> list[Any]:
    """``measure`` of every wrong map of the traversals ``args`` name, two at a time."""
    out = Parallel(n_jobs=2)(delayed(_measured)(measure, args.kind, s, args.length)
                             for s in C.seeds(args.seed, args.traversals))
    return [o for o in out if o is not None]


def _measured(measure: Callable[[Failure], Any], kind: str, seed: int, length: int) -> Any:
    f = failure(kind, seed, length)
    return None if f is None else measure(f)
