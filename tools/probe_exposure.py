#!/usr/bin/env python3
"""Probe: does a normalisation before the colour histogram make it see past exposure?

Exploratory measurement behind README's "Known limitations" entry on exposure. Each of
the 45 shipped Wean Hall panoramas is re-exposed by +-1/3, +-2/3 and +-1 stop and the
5x5x5 histogram of every variant below is taken of the original and of the re-exposed
image. Two models of the re-exposure: ``gamma`` (the image decoded with gamma 2.2, its
linear intensity scaled by ``2 ** stops``, clipped, re-encoded, rounded to uint8: a
camera's sensor gain) and ``linear`` (the uint8 values themselves scaled, clipped and
rounded, as the database's own per-recording exposure was made; README's older
figures for the compensation are this model's). Per variant it prints the histogram's
shift (total variation) per exposure step, mean/max over the 45 panoramas, and the
database's mean within-place and between-place distance and nearest-neighbour accuracy
(the definitions of ``topomap experiment fig9``, its ``separation``).

Variants (standard methods; ``comp`` is the package's exposure compensation):

* ``comp``, ``raw``: the shipped histogram with and without the compensation;
* ``grey``: grey world, every channel scaled so its mean is mid-grey (128);
* ``intensity``: all channels scaled so the mean luminance is 128;
* ``equalise``: the luminance (Y of YCrCb) histogram-equalised;
* ``chroma``: the histogram of the chromaticities r, g, b divided by r + g + b
  (``chromaticity_histogram``, kind ``rgb_chroma_5x5x5``, black counts as grey);
* ``comp>X``: X after the compensation; ``X>comp``: X before it.

The decision rule: a variant qualifies when one stop moves a histogram (mean over the
panoramas, either sign) by less than that variant's own mean within-place distance and
its nearest-neighbour accuracy stays >= 0.80.

Usage: ``.venv/bin/python tools/probe_exposure.py [--model gamma|linear|both] [--bins 5]``
(deterministic, about 20 s for both models)
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.fingerprints import (  # noqa: E402
    FingerprintSpace, chromaticity_histogram, exposure_compensation,
)
from topomap_ros.experiments.fig9 import separation  # noqa: E402

STOPS = (-1.0, -2 / 3, -1 / 3, 1 / 3, 2 / 3, 1.0)
BINS = 5
GAMMA = 2.2
_Y = np.array([0.299, 0.587, 0.114])


def expose(img: np.ndarray, stops: float, model: str = 'gamma') -> np.ndarray:
    """``img`` as a camera ``stops`` brighter would record it."""
    if model == 'linear':
        return np.clip(np.rint(img.astype(np.float64) * 2.0 ** stops), 0, 255).astype(np.uint8)
    lin = (img.astype(np.float64) / 255.0) ** GAMMA * 2.0 ** stops
    return np.rint(np.clip(lin, 0.0, 1.0) ** (1 / GAMMA) * 255.0).astype(np.uint8)


def _scaled(img: np.ndarray, gain: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(img.astype(np.float64) * gain), 0, 255).astype(np.uint8)


def grey_world(img: np.ndarray) -> np.ndarray:
    """Every channel scaled so that its mean is 128."""
    means = img.reshape(-1, 3).mean(axis=0)
    return _scaled(img, 128.0 / np.maximum(means, 1e-6))


def intensity(img: np.ndarray) -> np.ndarray:
    """All channels scaled by one gain, so that the mean luminance is 128."""
    return _scaled(img, 128.0 / max(float(img.reshape(-1, 3).mean(axis=0) @ _Y), 1e-6))


def equalise(img: np.ndarray) -> np.ndarray:
    """The luminance (Y of YCrCb) histogram-equalised, chroma kept."""
    ycc = cv2.cvtColor(img, cv2.COLOR_RGB2YCrCb)
    ycc[..., 0] = cv2.equalizeHist(np.ascontiguousarray(ycc[..., 0]))
    return cv2.cvtColor(ycc, cv2.COLOR_YCrCb2RGB)


def comp(img: np.ndarray) -> np.ndarray:
    return exposure_compensation(img, wrap=True)


def histogram(img: np.ndarray) -> np.ndarray:
    """The 5x5x5 RGB histogram of an image (no enhancement), sum 1."""
    h = cv2.calcHist([np.ascontiguousarray(img)], [0, 1, 2], None, [BINS] * 3,
                     [0, 256, 0, 256, 0, 256]).astype(np.float64).ravel()
    return h / h.sum()


def chroma_histogram(img: np.ndarray) -> np.ndarray:
    """The package's chromaticity histogram (kind ``rgb_chroma_5x5x5``)."""
    return chromaticity_histogram(img, BINS)


def _then(*steps: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    def run(img: np.ndarray) -> np.ndarray:
        for step in steps:
            img = step(img)
        return img
    return run


def _ident(img: np.ndarray) -> np.ndarray:
    return img


def variants() -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """Name -> image -> histogram."""
    out: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        'comp': _then(comp, histogram), 'raw': histogram}
    for name, f in (('grey', grey_world), ('intensity', intensity), ('equalise', equalise)):
        out[name] = _then(f, histogram)
        out[f'comp>{name}'] = _then(comp, f, histogram)
        out[f'{name}>comp'] = _then(f, comp, histogram)
    out['chroma'] = chroma_histogram
    out['comp>chroma'] = _then(comp, chroma_histogram)
    return out


def measure(hist: Callable[[np.ndarray], np.ndarray], images: list[np.ndarray],
            places: np.ndarray, model: str = 'gamma') -> dict[str, float]:
    """Shift per step (mean, max) and the database's separation for one variant."""
    space = FingerprintSpace(f'rgb_hist_{BINS}x{BINS}x{BINS}')
    base = np.stack([hist(img) for img in images])
    row = separation(space.pairwise(base), places)
    for s in STOPS:
        moved = np.stack([hist(expose(img, s, model)) for img in images])
        d = 0.5 * np.abs(moved - base).sum(axis=1)
        row[f'mean{s:+.2f}'], row[f'max{s:+.2f}'] = float(d.mean()), float(d.max())
    return row


def table(model: str, images: list[np.ndarray], places: np.ndarray) -> None:
    """Print one model's table."""
    steps = ' '.join(f'{s:+.2f} stop'.rjust(11) for s in STOPS)
    print(f'{model} model: histogram shift per exposure step (mean/max over {len(images)} '
          f'panoramas), database separation, {BINS}x{BINS}x{BINS} bins')
    print(f'{"variant":15} {steps}  within between nn_acc  qualifies')
    for name, hist in variants().items():
        r = measure(hist, images, places, model)
        cells = ' '.join(f'{r[f"mean{s:+.2f}"]:.3f}/{r[f"max{s:+.2f}"]:.3f}'
                         for s in STOPS)
        ok = (max(r['mean-1.00'], r['mean+1.00']) < r['mean_within']
              and r['nn_accuracy'] >= 0.80)
        print(f'{name:15} {cells}  {r["mean_within"]:6.3f} {r["mean_between"]:7.3f} '
              f'{r["nn_accuracy"]:6.3f}  {"yes" if ok else "no"}')


def main(argv: list[str] | None = None) -> int:
    global BINS
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--model', choices=('gamma', 'linear', 'both'), default='both')
    ap.add_argument('--bins', type=int, default=5, choices=range(2, 17), metavar='2..16')
    args = ap.parse_args(argv)
    BINS = args.bins
    pans = wean_hall.panoramas()
    images = [img for p in wean_hall.PLACES for img in pans[p]]
    places = np.array([p for p in wean_hall.PLACES for _ in pans[p]])
    for i, model in enumerate(('gamma', 'linear') if args.model == 'both' else (args.model,)):
        if i:
            print()
        table(model, images, places)
    return 0


if __name__ == '__main__':
    sys.exit(main())
