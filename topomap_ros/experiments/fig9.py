"""Figure 9: distance matrices of the colour database, 3 x 256 bins vs 5^3 bins.

The 45 panoramas of the embedded Wean Hall database (synthesised, see
:mod:`topomap_ros.core.wean_hall`) are turned into per-channel histograms
(``rgb_channels_3x256``) and 3-D RGB histograms (``rgb_hist_5x5x5``), after the
exposure compensation unless ``--no-compensation``. Both are normalised so the
largest possible distance (total variation) of two histograms is 1.

Outputs in ``--out-dir``:

* ``fig9.png``: the two 45 x 45 matrices, ordered by place, side by side with colour
  bars (blue = small distance, the ``jet`` map as in the paper);
* ``fig9.csv``: the matrices in long format (``i, j, place_i, place_j, rec_i, rec_j,
  dist_3x256, dist_5x5x5``);
* ``fig9_summary.csv``: per binning and compensation setting the mean within-place
  and between-place distance, their ratio, and the share of recordings whose nearest
  other recording shows the same place (nearest-neighbour accuracy);
* on stdout the summary table and, per place, the nearest other place (look-alikes).

The experiment is deterministic (the database is fixed); ``--seed`` is not used.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from topomap_ros._cli_util import integer_arg
from topomap_ros.experiments import _runner

__all__ = ['DESCRIPTION', 'add_arguments', 'run', 'distance_matrix', 'separation']

DESCRIPTION = 'Fig. 9: colour-histogram distance matrices, 3x256 vs 5^3 bins'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``topomap experiment fig9``."""
    _runner.add_common_arguments(parser)
    parser.add_argument('--bins', type=integer_arg, default=5,
                        help='bins per channel of the 3-D histogram (5 -> 125 bins)')
    parser.add_argument('--channel-bins', type=integer_arg, default=256,
                        help='bins per channel of the per-channel histogram (256)')
    parser.add_argument('--no-compensation', action='store_true',
                        help='histogram the raw images (no exposure compensation)')
    parser.add_argument('--cmap', default='jet', help="matplotlib colour map ('jet')")


def distance_matrix(kind: str, compensate: bool = True) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
    """Distances between all database panoramas for a histogram kind, ordered by place.

    Parameters
    ----------
    kind : str
        ``'rgb_hist_NxNxN'`` or ``'rgb_channels_3xN'``.
    compensate : bool
        Exposure compensation before histogramming.

    Returns
    -------
    D : np.ndarray
        (45, 45) distance matrix.
    places, recs : np.ndarray
        Place id and recording number of every row.
    """
    from topomap_ros.core import wean_hall  # noqa: PLC0415
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415

    space = FingerprintSpace(kind)
    if kind.startswith('rgb_hist_'):
        db = wean_hall.colour_fingerprints(round(space.dim ** (1 / 3)), compensate)
    else:
        db = wean_hall.channel_fingerprints(space.dim // 3, compensate)
    X = np.concatenate([db[p] for p in wean_hall.PLACES])
    places = np.concatenate([[p] * len(db[p]) for p in wean_hall.PLACES])
    recs = np.concatenate([np.arange(len(db[p])) for p in wean_hall.PLACES])
    return space.pairwise(X), places, recs


def separation(D: np.ndarray, places: np.ndarray) -> dict[str, float]:
    """Within/between-place statistics of a distance matrix.

    Returns mean within-place distance (pairs of different recordings of one place),
    mean between-place distance, their ratio, and the nearest-neighbour accuracy (share
    of recordings whose nearest other recording is of the same place).
    """
    n = len(places)
    same = places[:, None] == places[None, :]
    off = ~np.eye(n, dtype=bool)
    within = float(D[same & off].mean())
    between = float(D[~same].mean())
    nearest = np.where(off, D, np.inf).argmin(axis=1)
    return {'mean_within': within, 'mean_between': between, 'ratio': between / within,
            'nn_accuracy': float(np.mean(places[nearest] == places))}


def _place_means(D: np.ndarray, places: np.ndarray) -> np.ndarray:
    ids = np.unique(places)
    M = np.zeros((len(ids), len(ids)))
    for a, p in enumerate(ids):
        for b, q in enumerate(ids):
            block = D[np.ix_(places == p, places == q)]
            if p == q:
                block = block[~np.eye(len(block), dtype=bool)]
            M[a, b] = block.mean()
    return M


def _task(kind: str, compensate: bool) -> tuple[str, bool, np.ndarray, np.ndarray, np.ndarray]:
    D, places, recs = distance_matrix(kind, compensate)
    return kind, compensate, D, places, recs


def _short(kind: str) -> str:
    return kind.replace('rgb_channels_', '').replace('rgb_hist_', '')


def plot(mats: list[tuple[str, np.ndarray]], places: np.ndarray, path: Path,
         cmap: str = 'jet', title: str = '') -> Path:
    """Distance matrices side by side, place boundaries marked, with colour bars."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(1, len(mats), figsize=(5.2 * len(mats), 4.6), squeeze=False)
    ids = np.unique(places)
    starts = np.array([np.argmax(places == p) for p in ids])
    centres = starts + np.array([np.sum(places == p) for p in ids]) / 2 - 0.5
    for ax, (label, D) in zip(axes[0], mats):
        im = ax.imshow(D, cmap=cmap, vmin=0.0, vmax=float(D.max()), interpolation='nearest')
        for s in starts[1:]:
            ax.axhline(s - 0.5, color='white', lw=0.4)
            ax.axvline(s - 0.5, color='white', lw=0.4)
        ax.set_xticks(centres, [str(p) for p in ids], fontsize=7)
        ax.set_yticks(centres, [str(p) for p in ids], fontsize=7)
        ax.set_xlabel('place')
        ax.set_ylabel('place')
        ax.set_title(label, fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label='distance (max 1)')
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _runner.save_png(fig, path)
    return path


def run(args: argparse.Namespace) -> int:
    """Run the experiment; write ``fig9.csv``, ``fig9_summary.csv``, ``fig9.png``."""
    from topomap_ros.core.errors import InputError  # noqa: PLC0415
    from topomap_ros.core.fingerprints import channels_kind, histogram_kind  # noqa: PLC0415

    # one bin makes every histogram the same: no distance to compare
    if not 2 <= args.bins <= 64:
        raise InputError('--bins must be in 2..64')
    if not 2 <= args.channel_bins <= 256:
        raise InputError('--channel-bins must be in 2..256')
    import matplotlib  # noqa: PLC0415
    if args.cmap not in matplotlib.colormaps:   # else plot() fails after the work
        raise InputError(f'--cmap {args.cmap!r} is not a matplotlib colour map')
    outputs = ('fig9.csv', 'fig9_summary.csv', 'fig9.png')
    out = _runner.prepare(args, outputs)
    kinds = [channels_kind(args.channel_bins), histogram_kind(args.bins)]
    compensate = not args.no_compensation
    tasks = [(k, c) for c in (True, False) for k in kinds]
    results = _runner.run_parallel(_task, tasks, n_jobs=args.jobs, backend=args.backend,
                                   desc='fig9', progress=not args.no_progress)
    mats = {(k, c): (D, places, recs) for k, c, D, places, recs in results}

    _, places, recs = mats[(kinds[0], compensate)]
    D1, D3 = mats[(kinds[0], compensate)][0], mats[(kinds[1], compensate)][0]
    cols = [f'dist_{_short(k)}' for k in kinds]
    rows: list[dict[str, Any]] = []
    for i in range(len(places)):
        for j in range(len(places)):
            rows.append({'i': i, 'j': j, 'place_i': int(places[i]), 'place_j': int(places[j]),
                         'rec_i': int(recs[i]), 'rec_j': int(recs[j]),
                         cols[0]: float(D1[i, j]), cols[1]: float(D3[i, j])})
    _runner.write_csv(out / 'fig9.csv', rows)

    summary = []
    for (k, c), (D, pl, _) in mats.items():
        summary.append({'kind': k, 'compensation': c, **separation(D, pl)})
    summary.sort(key=lambda s: (not s['compensation'], s['kind'] != kinds[0]))
    _runner.write_csv(out / 'fig9_summary.csv', summary)

    state = 'with' if compensate else 'without'
    plot([(f'(a) {kinds[0]} ({3 * args.channel_bins} bins)', D1),
          (f'(b) {kinds[1]} ({args.bins ** 3} bins)', D3)], places, out / 'fig9.png',
         cmap=args.cmap, title=f'Wean Hall colour database, {state} exposure compensation')

    print(f'{"kind":22} {"compensation":>12} {"within":>8} {"between":>8} {"ratio":>6} '
          f'{"NN acc":>7}')
    for s in summary:
        print(f'{s["kind"]:22} {str(s["compensation"]):>12} {s["mean_within"]:8.3f} '
              f'{s["mean_between"]:8.3f} {s["ratio"]:6.2f} {s["nn_accuracy"]:7.3f}')
    for k in kinds:
        D, pl, _ = mats[(k, compensate)]
        M = _place_means(D, pl)
        ids = np.unique(pl)
        pairs = []
        for a, p in enumerate(ids):
            others = np.where(ids != p)[0]
            b = others[np.argmin(M[a, others])]
            pairs.append(f'{p}->{ids[b]} ({M[a, b] / M[a, a]:.1f}x)')
        print(f'nearest other place, {k} (mean distance / within-place): ' + ', '.join(pairs))
    _runner.print_written(out, outputs)
    return 0
