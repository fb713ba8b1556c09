#!/usr/bin/env python3
"""Probe: would a calibrated within-place covariance separate the look-alike places?

The filter's label term measures distances isotropically, in units of the typical
within-place spread. A Mahalanobis distance with the pooled within-place covariance of a
labelled database (shrunk towards the isotropic one by ``lam``) would be the natural
calibrated sensor model. This probe measures, for every look-alike pair of the colour
database (in the Hellinger embedding the label term uses), the distance of the two place
means in units of the pair's own within-place spread:

* *in sample*: the covariance estimated from all 11 places, the pair included;
* *held out*: estimated from the other 9 places only, as a robot meeting new places
  would have it; ``held/cal`` is the pair's own mean squared within-place distance in
  that metric over the one the calibration places show (1 if the metric transfers).

Usage: ``.venv/bin/python tools/probe_label_metric.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core import wean_hall  # noqa: E402

PAIRS = [(5, 7), (1, 4), (0, 8), (3, 9)]   # the closest pairs of place means


def metric(X: dict, means: dict, places: list, lam: float) -> tuple[np.ndarray, float]:
    """Inverse shrunk pooled covariance of ``places`` and their mean squared distance in it."""
    R = np.concatenate([X[p] - means[p] for p in places])
    C = R.T @ R / (len(R) - len(places))
    Cs = (1 - lam) * C + lam * np.eye(len(C)) * np.trace(C) / len(C)
    Ci = np.linalg.inv(Cs)
    return Ci, float(np.einsum('ij,jk,ik->i', R, Ci, R).mean())


def separation(X: dict, means: dict, a: int, b: int, Ci: np.ndarray) -> tuple[float, float]:
    """(distance of the means in pair-spread units, the pair's mean squared spread)."""
    R = np.concatenate([X[a] - means[a], X[b] - means[b]])
    spread = float(np.einsum('ij,jk,ik->i', R, Ci, R).mean()) * len(R) / (len(R) - 2)
    d = means[a] - means[b]
    return float(np.sqrt(d @ Ci @ d / spread)), spread


def main() -> int:
    db = wean_hall.database('rgb_hist_5x5x5')
    X = {p: np.sqrt(np.maximum(v, 0.0)) for p, v in db.items()}
    means = {p: x.mean(axis=0) for p, x in X.items()}
    places = sorted(X)
    print(f'{"lam":>5} {"pair":>6} {"in sample":>10} {"held out":>9} {"held/cal":>9}')
    for lam in (0.1, 0.3, 1.0):
        Ci_all, _ = metric(X, means, places, lam)
        for a, b in PAIRS:
            inside, _ = separation(X, means, a, b, Ci_all)
            Ci, cal = metric(X, means, [p for p in places if p not in (a, b)], lam)
            held, spread = separation(X, means, a, b, Ci)
            print(f'{lam:>5} {a:>3}/{b:<2} {inside:>10.2f} {held:>9.2f} {spread / cal:>9.1f}')
    print('lam 1.0 is the isotropic distance of the label term')
    return 0


if __name__ == '__main__':
    sys.exit(main())
