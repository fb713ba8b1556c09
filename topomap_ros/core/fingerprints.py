"""Fingerprints of places: sonar free-disc radius, colour histograms, their distances.

A *fingerprint* is a 1-D float64 vector that a robot records at a place. The kind of a
fingerprint is named by a short string (the names are fixed; the ROS nodes put them in
``layout.dim[0].label`` of the ``place_fingerprint`` message):

``'sonar_radius'`` (D = 1)
    Radius [m] of the largest obstacle-free disc around the locus point of a
    Generalised-Voronoi-Graph meet point (section 5.2.2 of the paper).
    Distance: ``|r_a - r_b|`` in metres.
``'rgb_hist_{N}x{N}x{N}'`` (D = N**3; the paper uses ``'rgb_hist_5x5x5'``)
    3-D RGB colour histogram of a panoramic image with N equal bins per channel
    (section 5.2.3), normalised to sum 1. Distance: total variation
    ``0.5 * sum|h_a - h_b|``, which lies in [0, 1] (1 for histograms with disjoint
    support), so "the maximum distance of two histograms is 1" as in Fig. 9.
``'rgb_channels_3x{N}'`` (D = 3 N; ``'rgb_channels_3x256'`` is the paper's comparison)
    The usual concatenation of three per-channel histograms; each channel is
    normalised to sum 1/3, so the whole vector sums to 1 and the total variation
    distance (the mean of the per-channel total variations) again lies in [0, 1].
``'rgb_chroma_{N}x{N}x{N}'`` (D = N**3; our addition, ``'rgb_chroma_5x5x5'``)
    3-D histogram of the chromaticities ``(R, G, B) / (R + G + B)`` of a panorama
    (:func:`chromaticity_histogram`), N equal bins of [0, 1] each, normalised to sum 1.
    Not moved by the camera's exposure, blind to brightness. Distance: total
    variation, as for ``rgb_hist``; its own, six times smaller, scale.
Fused kinds ``'a+b'`` (e.g. ``'sonar_radius+rgb_hist_5x5x5'``, D = 126)
    The concatenation of the parts, in the order named (``'sonar_radius+rgb_chroma_5x5x5'``
    likewise). The paper uses sonar and
    colour separately; fusing them is our addition. The fused distance is a weighted
    sum of the part distances, each divided by the part's :attr:`~FingerprintSpace.scale`
    (a typical within-place spread)::

        d(a, b) = sum_k w_k * d_k(a_k, b_k) / scale_k,   default w_k = 1 / K

    so both parts matter equally by default and a fused distance of about 1 is a
    typical difference between two recordings of the same place.

Before an RGB histogram is taken the image is enhanced by :func:`exposure_compensation`,
a spatially modulated tone mapping after Vonikakis & Andreadis (2007) that lightens
under-exposed regions and darkens over-exposed ones (chromaticity histograms take the
image as it is).

This module imports numpy and OpenCV only (no ROS).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from topomap_ros.core._args import fingerprint_array, positive_real, real, refuse_non_numbers
from topomap_ros.core.errors import InputError

__all__ = [
    'SONAR_KIND', 'COLOUR_KIND', 'CHANNELS_KIND', 'FUSED_KIND', 'CHROMA_KIND',
    'FUSED_CHROMA_KIND', 'exposure_compensation', 'rgb_histogram_3d', 'channel_histogram',
    'chromaticity_histogram', 'histogram_kind', 'channels_kind', 'chroma_kind',
    'is_3d_histogram_kind', 'KIND_ALIASES', 'FingerprintSpace', 'MAX_RADIUS',
    'HIST_SUM_TOLERANCE',
]

#: The sonar free-disc radius (D = 1).
SONAR_KIND = 'sonar_radius'
#: The paper's 3-D RGB histogram, 5 bins per channel (D = 125).
COLOUR_KIND = 'rgb_hist_5x5x5'
#: The paper's comparison: three per-channel histograms of 256 bins (D = 768).
CHANNELS_KIND = 'rgb_channels_3x256'
#: Sonar radius, then colour histogram (D = 126).
FUSED_KIND = SONAR_KIND + '+' + COLOUR_KIND
#: The 3-D chromaticity histogram, 5 bins per channel (D = 125).
CHROMA_KIND = 'rgb_chroma_5x5x5'
#: Sonar radius, then chromaticity histogram (D = 126).
FUSED_CHROMA_KIND = SONAR_KIND + '+' + CHROMA_KIND
#: Short names the nodes and the command line accept for a kind.
KIND_ALIASES = {'sonar': SONAR_KIND, 'colour': COLOUR_KIND, 'color': COLOUR_KIND,
                'both': FUSED_KIND}

# Typical within-place spreads (the ``scale`` of each kind), measured on the embedded
# Wean Hall database (topomap_ros.core.wean_hall): for sonar the pooled within-place
# standard deviation of Table 2 (sqrt of the recording-weighted mean variance, 0.100 m);
# for the
# histograms the mean within-place distance of the compensated panoramas (5 and 256
# bins per channel; used for every N), for the chromaticity histograms the same mean
# of the uncompensated panoramas' chromaticities (5 bins: 0.022). They set
# the units of fused distances and are sensible defaults for sigma_l.
_SONAR_SCALE = 0.10
_HIST_SCALE = 0.13
_CHANNELS_SCALE = 0.20
_CHROMA_SCALE = 0.022

# at most 4 digits each: a label of thousands of digits is no kind (and int() refuses it)
#: rgb_hist_NxNxN (RGB) and rgb_chroma_NxNxN (chromaticity): the 3-D histogram kinds
_CUBE_RE = re.compile(r'^rgb_(hist|chroma)_(\d{1,4})x(\d{1,4})x(\d{1,4})$')
_CHANNELS_RE = re.compile(r'^rgb_channels_3x(\d{1,4})$')


def _shown(kind: str) -> str:
    """A kind for an error message (a bad message's label can be any length)."""
    return repr(kind) if len(kind) <= 60 else repr(kind[:60]) + '...'


def histogram_kind(bins: int = 5) -> str:
    """Kind name of the 3-D RGB histogram with ``bins`` bins per channel.

    Parameters
    ----------
    bins : int
        Bins per channel (not checked here; :class:`FingerprintSpace` accepts 1..64).

    Returns
    -------
    str
        ``'rgb_hist_{bins}x{bins}x{bins}'``.
    """
    return f'rgb_hist_{bins}x{bins}x{bins}'


def channels_kind(bins: int = 256) -> str:
    """Kind name ``'rgb_channels_3x{bins}'`` of the per-channel RGB histogram.

    Parameters
    ----------
    bins : int
        Bins per channel; like :func:`histogram_kind` it does not check them
        (:class:`FingerprintSpace` accepts 1..256).

    Returns
    -------
    str
    """
    return f'rgb_channels_3x{bins}'


def chroma_kind(bins: int = 5) -> str:
    """Kind name of the 3-D chromaticity histogram with ``bins`` bins per channel.

    Parameters
    ----------
    bins : int
        Bins per channel; like :func:`histogram_kind` it does not check them
        (:class:`FingerprintSpace` accepts 1..64).

    Returns
    -------
    str
        ``'rgb_chroma_{bins}x{bins}x{bins}'``.
    """
    return f'rgb_chroma_{bins}x{bins}x{bins}'


def is_3d_histogram_kind(kind: str) -> bool:
    """Whether ``kind`` names a 3-D histogram: ``'rgb_hist_NxNxN'`` or ``'rgb_chroma_NxNxN'``.

    Parameters
    ----------
    kind : str
        One kind, not a fused one (a part of :attr:`FingerprintSpace.parts`).

    Returns
    -------
    bool
        Whether the name has that form; its bins are not checked here
        (:class:`FingerprintSpace` accepts N equal on all three axes, 1..64).

    Raises
    ------
    InputError
        If ``kind`` is not a string.
    """
    if not isinstance(kind, str):
        raise InputError(f'a fingerprint kind is a string, got {type(kind).__name__}')
    return _CUBE_RE.match(kind) is not None


# --------------------------------------------------------------------------- images

def _check_image(image_rgb: np.ndarray) -> np.ndarray:
    if not isinstance(image_rgb, np.ndarray):
        raise InputError(f'image must be a numpy array, got {type(image_rgb).__name__}')
    if image_rgb.dtype != np.uint8:
        raise InputError(f'image must have dtype uint8, got {image_rgb.dtype}')
    if image_rgb.ndim != 3 or image_rgb.shape[2] != 3:
        raise InputError(f'image must have shape (H, W, 3), got {image_rgb.shape}')
    if image_rgb.shape[0] == 0 or image_rgb.shape[1] == 0:
        raise InputError(f'image is empty: shape {image_rgb.shape}')
    return image_rgb


def _check_bins(bins: int, upper: int = 256) -> int:
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)):
        raise InputError(f'bins must be an integer, got {bins!r}')
    if not 1 <= bins <= upper:
        raise InputError(f'bins must be in 1..{upper}, got {bins}')
    return int(bins)


def exposure_compensation(image_rgb: np.ndarray, *, sigma: float | None = None,
                          strength: float = 1.0, dark: float = 0.4, bright: float = 0.6,
                          wrap: bool = False) -> np.ndarray:
    """Lighten under-exposed and darken over-exposed regions of an RGB image.

    A spatially modulated tone mapping in the spirit of Vonikakis & Andreadis (2007) [1]_ [2]_:
    every pixel gets its own transfer curve, chosen by the brightness of its
    *surround* (a Gaussian blur of the luminance), as the centre-surround
    adaptation of the human visual system does. With the surround luminance
    ``s`` in [0, 1]:

    * ``s < dark`` (a shadow): the brightening curve ``f(x) = x (1 + a) / (x + a)``
      (a Naka-Rushton-type response, ``a = 0.25``) is blended in with strength
      ``k = (dark - s) / dark``;
    * ``s > bright`` (near a strong light): the mirrored darkening curve
      ``g(x) = 1 - f(1 - x)`` is blended in with strength ``k = (s - bright) / (1 - bright)``;
    * ``dark <= s <= bright`` (well exposed): the pixel is left alone.

    ``out = x + strength * k * (curve(x) - x)``, applied to each channel with the same
    per-pixel ``k``; both curves are monotone and keep 0 and 1 fixed, so no clipping
    or colour inversion occurs. This is our own numpy/OpenCV formulation of the idea,
    not a port of the authors' code.

    Parameters
    ----------
    image_rgb : np.ndarray
        uint8 image of shape (H, W, 3).
    sigma : float, optional
        Standard deviation [px] of the surround blur; default ``max(2, min(H, W) / 8)``.
        Values above ``4 max(H, W)`` are taken as that: the surround is then about
        the image's mean luminance already. Above 16 px the blur runs on a copy
        shrunk by ``sigma // 8`` (it is smooth at that scale), so large panoramas
        cost milliseconds.
    strength : float
        0 (no change) .. 1 (full correction).
    dark, bright : float
        Surround luminance thresholds (fractions of full scale) of the identity band.
    wrap : bool
        Blur with wrap-around horizontally (for 360-degree panoramas).

    Returns
    -------
    np.ndarray
        uint8 image of the same shape.

    Raises
    ------
    InputError
        If the image is not a non-empty uint8 (H, W, 3) array or a parameter is out of range.

    References
    ----------
    .. [1] V. Vonikakis and I. Andreadis, "Fast automatic compensation of under/over-
       exposured image regions", Advances in Image and Video Technology (PSIVT 2007),
       LNCS 4872, pp. 510-521, 2007.
    .. [2] V. Vonikakis, I. Andreadis and A. Gasteratos, "Fast centre-surround contrast
       modification", IET Image Processing 2(1), pp. 19-34, 2008.

    Examples
    --------
    >>> img = np.full((8, 8, 3), 20, np.uint8)
    >>> int(exposure_compensation(img)[4, 4, 0]) > 20
    True
    """
    _check_image(image_rgb)
    strength = real('strength', strength)
    if not 0.0 <= strength <= 1.0:
        raise InputError(f'strength must be in [0, 1], got {strength}')
    dark, bright = real('dark', dark), real('bright', bright)
    if not 0.0 < dark <= bright < 1.0:
        raise InputError(f'need 0 < dark <= bright < 1, got dark={dark}, bright={bright}')
    h, w = image_rgb.shape[:2]
    if sigma is None:
        sigma = max(2.0, min(h, w) / 8.0)
    sigma = min(positive_real('sigma', sigma), 4.0 * max(h, w))
    # Bands of rows, so that the float temporaries stay in the cache: the same
    # per-pixel arithmetic, twice as fast on large panoramas.
    rows = max(1, _BAND_PIXELS // w)
    bands = [slice(r, r + rows) for r in range(0, h, rows)]
    scale = np.float32(1.0 / 255.0)
    weights = np.array([0.299, 0.587, 0.114], np.float32)
    lum = np.empty((h, w), np.float32)
    for band in bands:
        lum[band] = (image_rgb[band].astype(np.float32) * scale) @ weights
    surround = _surround(lum, float(sigma), wrap)
    a, k = np.float32(0.25), np.float32(strength)
    out = np.empty(image_rgb.shape, np.uint8)   # C order whatever the view's: cv2 draws in it
    for band in bands:
        x = image_rgb[band].astype(np.float32) * scale
        s = surround[band]
        k_dark = np.clip((dark - s) / dark, 0.0, 1.0)[..., None] * k
        k_bright = np.clip((s - bright) / (1.0 - bright), 0.0, 1.0)[..., None] * k
        up = x * (1 + a) / (x + a)
        inv = 1 - x
        down = 1 - inv * (1 + a) / (inv + a)
        mapped = x + k_dark * (up - x) + k_bright * (down - x)
        out[band] = np.clip(np.rint(mapped * 255.0), 0, 255).astype(np.uint8)
    return out


#: Pixels per band of rows of the tone mapping (its float temporaries fit the cache).
_BAND_PIXELS = 1 << 16
#: Surround blurs wider than this (px) run on a luminance shrunk by ``sigma // 8``.
_SHRINK_ABOVE_SIGMA = 16.0


def _surround(lum: np.ndarray, sigma: float, wrap: bool) -> np.ndarray:
    """Gaussian surround of a luminance image; wide blurs on a shrunk copy.

    The surround is smooth at the scale ``sigma``, so for a wide blur the luminance is
    first averaged over ``f x f`` blocks (``f = sigma // 8``, the blur then still spans
    8 px or more) and the blurred result scaled back up: a camera-sized panorama costs
    milliseconds instead of seconds, and images with ``sigma <= 16`` are blurred as they
    are.
    """
    h, w = lum.shape
    f = int(sigma // 8) if sigma > _SHRINK_ABOVE_SIGMA else 1
    small = lum if f == 1 else cv2.resize(lum, (max(1, -(-w // f)), max(1, -(-h // f))),
                                          interpolation=cv2.INTER_AREA)
    s_sigma = sigma * small.shape[1] / w
    sw = small.shape[1]
    if wrap:
        pad = min(sw, int(np.ceil(3 * s_sigma)))
        padded = np.concatenate([small[:, sw - pad:], small, small[:, :pad]], axis=1)
        blurred = cv2.GaussianBlur(padded, (0, 0), s_sigma, borderType=cv2.BORDER_REFLECT)
        blurred = blurred[:, pad:pad + sw]
    else:
        blurred = cv2.GaussianBlur(small, (0, 0), s_sigma, borderType=cv2.BORDER_REFLECT)
    if f == 1:
        return blurred
    return cv2.resize(blurred, (w, h), interpolation=cv2.INTER_LINEAR)


def _chromaticity_counts(image_rgb: np.ndarray, bins: int) -> np.ndarray:
    """Counts of ``(r, g, b) / (r + g + b)`` in ``bins**3`` equal bins of [0, 1]^3."""
    h, w = image_rgb.shape[:2]
    rows = max(1, _BAND_PIXELS // w)           # bands of rows: the temporaries stay cached
    hist = np.zeros(bins ** 3, np.float64)
    for r in range(0, h, rows):
        x = image_rgb[r:r + rows].reshape(-1, 3).astype(np.float32)
        total = cv2.transform(x[:, None, :], np.ones((1, 3), np.float32)).reshape(-1, 1)
        black = total[:, 0] == 0
        x[black] = 1.0              # no chromaticity: counts as grey, bin bins // 3
        total[black] = 3.0
        # bins * c is exact in float32 and the quotient of two exact integers rounds to
        # the right side of every bin edge (it is >= 1 / 765 from one): floor-exact
        q = x * np.float32(bins)
        q /= total
        np.minimum(q, np.float32(bins - 0.5), out=q)    # a pure primary: the last bin
        hist += cv2.calcHist([q[:, None, :]], [0, 1, 2], None, [bins] * 3,
                             [0, bins, 0, bins, 0, bins]).astype(np.float64).ravel()
    return hist


def rgb_histogram_3d(image_rgb: np.ndarray, bins: int = 5, compensate: bool = True
                     ) -> np.ndarray:
    """3-D RGB colour histogram with ``bins**3`` equal bins, normalised to sum 1.

    Parameters
    ----------
    image_rgb : np.ndarray
        uint8 image (H, W, 3), channels in R, G, B order.
    bins : int
        Bins per channel (the paper's N; 5 gives 125 bins).
    compensate : bool
        Apply :func:`exposure_compensation` (with horizontal wrap, for panoramas) first.

    Returns
    -------
    np.ndarray
        float64 vector of length ``bins**3``, index ``(r * bins + g) * bins + b``.

    Raises
    ------
    InputError
        On a bad image or bad ``bins``.
    """
    _check_image(image_rgb)
    bins = _check_bins(bins, 64)
    img = exposure_compensation(image_rgb, wrap=True) if compensate else image_rgb
    hist = cv2.calcHist([np.ascontiguousarray(img)], [0, 1, 2], None, [bins] * 3,
                        [0, 256, 0, 256, 0, 256])
    hist = hist.astype(np.float64).ravel()
    return hist / hist.sum()


def chromaticity_histogram(image_rgb: np.ndarray, bins: int = 5) -> np.ndarray:
    """3-D histogram of the chromaticities ``(R, G, B) / (R + G + B)``, normalised to sum 1.

    The fingerprint of kind ``'rgb_chroma_{bins}x{bins}x{bins}'`` (:func:`chroma_kind`):
    ``bins`` equal bins of [0, 1] per channel, of the image as it is (no exposure
    compensation; black pixels count as grey, a pure primary falls in the last bin).
    A camera's exposure scales all three channels alike, so it leaves the histogram
    unchanged but for clipping and rounding: on the Wean Hall panoramas one stop moves
    it by 0.007 on average (total variation; 0.22-0.24 for the compensated RGB
    histogram) while recordings of one place are 0.022 apart and places 0.240
    (tools/probe_exposure.py). It discards brightness, so places that differ only in
    it look alike, and a change of white balance moves it as any colour change does.

    Parameters
    ----------
    image_rgb : np.ndarray
        uint8 image (H, W, 3), channels in R, G, B order.
    bins : int
        Bins per channel (5 gives 125 bins, of which the chromaticities, summing to 1,
        reach only a part).

    Returns
    -------
    np.ndarray
        float64 vector of length ``bins**3``, index ``(r * bins + g) * bins + b``.

    Raises
    ------
    InputError
        On a bad image or bad ``bins``.

    Examples
    --------
    >>> img = np.full((4, 4, 3), (200, 100, 100), np.uint8)
    >>> darker = (img // 2).astype(np.uint8)
    >>> bool(np.array_equal(chromaticity_histogram(img), chromaticity_histogram(darker)))
    True
    """
    _check_image(image_rgb)
    bins = _check_bins(bins, 64)
    hist = _chromaticity_counts(image_rgb, bins)
    return hist / hist.sum()


def channel_histogram(image_rgb: np.ndarray, bins: int = 256, compensate: bool = True
                      ) -> np.ndarray:
    """Concatenated per-channel R, G, B histograms, each normalised to sum 1/3.

    Parameters
    ----------
    image_rgb : np.ndarray
        uint8 image (H, W, 3).
    bins : int
        Bins per channel (256 in the paper's comparison).
    compensate : bool
        Apply :func:`exposure_compensation` (with horizontal wrap) first.

    Returns
    -------
    np.ndarray
        float64 vector of length ``3 * bins`` summing to 1.

    Raises
    ------
    InputError
        On a bad image or bad ``bins``.
    """
    _check_image(image_rgb)
    bins = _check_bins(bins, 256)
    img = np.ascontiguousarray(exposure_compensation(image_rgb, wrap=True)
                               if compensate else image_rgb)
    parts = [cv2.calcHist([img], [c], None, [bins], [0, 256]).astype(np.float64).ravel()
             for c in range(3)]
    return np.concatenate([p / (3.0 * p.sum()) for p in parts])


# --------------------------------------------------------------------------- spaces

#: Largest free-disc radius a sonar fingerprint may have, m (sonar ranges are metres; a
#: value far beyond is a corrupt message, and its square swamps every other distance).
MAX_RADIUS = 100.0
#: How far a histogram's bins may sum from 1 (float32 messages round at ~1e-7 per bin).
HIST_SUM_TOLERANCE = 1e-3


def _numeric(what: str, x: object) -> np.ndarray:
    """``x`` as float64 for a distance; InputError where numpy would read text or bools
    as numbers or raise its own ValueError (ragged rows)."""
    refuse_non_numbers(f'an argument of {what}', x)
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f'{what} needs numeric arrays: {err}') from None


@dataclass(frozen=True)
class _Part:
    kind: str
    dim: int
    metric: str          # 'abs' | 'tv'
    scale: float
    start: int


def _parse_part(kind: str, start: int) -> _Part:
    if kind == SONAR_KIND:
        return _Part(kind, 1, 'abs', _SONAR_SCALE, start)
    m = _CUBE_RE.match(kind)
    if m:
        cube = m.group(1)
        n1, n2, n3 = (int(g) for g in m.groups()[1:])
        if not (n1 == n2 == n3) or not 1 <= n1 <= 64:
            what = 'histogram' if cube == 'hist' else 'chromaticity-histogram'
            raise InputError(f'bad {what} kind {_shown(kind)}: need rgb_{cube}_NxNxN, '
                             f'1 <= N <= 64')
        # one spelling per kind (rgb_hist_05x05x05 is rgb_hist_5x5x5), so kinds compare
        return _Part(f'rgb_{cube}_{n1}x{n1}x{n1}', n1 ** 3, 'tv',
                     _HIST_SCALE if cube == 'hist' else _CHROMA_SCALE, start)
    m = _CHANNELS_RE.match(kind)
    if m:
        n = int(m.group(1))
        if not 1 <= n <= 256:
            raise InputError(f'bad channel-histogram kind {_shown(kind)}: need 1 <= N <= 256')
        return _Part(f'rgb_channels_3x{n}', 3 * n, 'tv', _CHANNELS_SCALE, start)
    raise InputError(f'unknown fingerprint kind {_shown(kind)}; known: {SONAR_KIND!r}, '
                     f"'rgb_hist_NxNxN', 'rgb_channels_3xN', 'rgb_chroma_NxNxN', or parts "
                     f"joined by '+'")


class FingerprintSpace:
    """A kind of fingerprint: its length, validation and distance.

    Parameters
    ----------
    kind : str
        ``'sonar_radius'``, ``'rgb_hist_NxNxN'``, ``'rgb_channels_3xN'``,
        ``'rgb_chroma_NxNxN'`` or several of them joined by ``'+'`` (a fused
        fingerprint, the concatenation of the parts).
    weights : dict, optional
        Fused kinds only matter: weight per part name (non-negative, not all zero);
        missing parts get weight 0 when a dict is given. Default ``1 / K`` each.
        For a single kind the distance stays in the kind's own units and the weight
        is only checked.

    Attributes
    ----------
    kind : str
        The normalised kind name (parts stripped, joined by ``'+'``).
    dim : int
        Length D of one fingerprint.
    parts : tuple of str
        Part kinds in order.
    weights : dict
        Weight of every part (``1 / K`` each by default).
    scale : float
        Typical distance between two recordings of the same place (metres for sonar,
        total variation for histograms, 1.0 for fused kinds, whose distance is in
        units of the parts' scales). A sensible default for the particle filter's
        sigma_l.

    Raises
    ------
    InputError
        Empty, unknown or malformed kind (empty or repeated part), or bad
        weights (not a dict, unknown part names, a weight that is not a number,
        negative, non-finite or all zero).

    Examples
    --------
    >>> s = FingerprintSpace('sonar_radius')
    >>> float(s.distance(np.array([1.25]), np.array([1.5])))
    0.25
    >>> FingerprintSpace.from_kind_label('sonar_radius+rgb_hist_5x5x5').dim
    126
    """

    def __init__(self, kind: str, weights: Mapping[str, float] | None = None) -> None:
        if not isinstance(kind, str) or not kind.strip():
            raise InputError(f'fingerprint kind must be a non-empty string, got {kind!r}')
        given = [p.strip() for p in kind.strip().split('+')]
        if any(not p for p in given):
            raise InputError(f'bad fused kind {_shown(kind)}: empty part')
        parts, start = [], 0
        for name in given:
            part = _parse_part(name, start)
            parts.append(part)
            start += part.dim
        names = [p.kind for p in parts]
        if len(set(names)) != len(names):
            raise InputError(f'bad fused kind {_shown(kind)}: repeated part')
        self._parts = tuple(parts)
        self.kind = '+'.join(names)
        self.dim = start
        self.parts = tuple(names)
        if weights is None:
            w = np.full(len(parts), 1.0 / len(parts))
        else:
            if not isinstance(weights, Mapping):
                raise InputError(f'weights must be a dict of part -> weight, '
                                 f'got {type(weights).__name__}')
            unknown = set(weights) - set(names)
            if unknown:
                raise InputError(f'weights name parts not in {self.kind!r}: '
                                 f'{sorted(unknown, key=repr)}')
            w = np.array([real(f'the weight of {n}', weights.get(n, 0.0)) for n in names])
            if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
                raise InputError(f'weights must be finite, >= 0 and not all 0, got {weights}')
        self.weights = dict(zip(names, w.tolist()))
        self._coef = w / np.array([p.scale for p in parts])
        self.scale = parts[0].scale if len(parts) == 1 else 1.0
        self._single = len(parts) == 1

    @classmethod
    def from_kind_label(cls, label: str, weights: Mapping[str, float] | None = None
                        ) -> FingerprintSpace:
        """Space named by a message's kind label (``layout.dim[0].label``).

        Parameters
        ----------
        label : str
            The kind name, e.g. ``'sonar_radius+rgb_hist_5x5x5'``.
        weights : mapping, optional
            As for the constructor.

        Returns
        -------
        FingerprintSpace

        Raises
        ------
        InputError
            As the constructor.
        """
        return cls(label, weights)

    def __repr__(self) -> str:
        return f'FingerprintSpace({self.kind!r}, dim={self.dim})'

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, FingerprintSpace) and other.kind == self.kind
                and other.weights == self.weights)

    def __hash__(self) -> int:
        return hash((self.kind, tuple(self.weights.values())))

    def slices(self) -> dict[str, slice]:
        """Where each part lies in a fingerprint vector.

        Returns
        -------
        dict
            Part kind -> ``slice`` of the fingerprint components, in order.
        """
        return {p.kind: slice(p.start, p.start + p.dim) for p in self._parts}

    def validate(self, x: object) -> np.ndarray:
        """Check one fingerprint (D,) or a history (T, D); return it as float64.

        Parameters
        ----------
        x : array_like
            One fingerprint or a history of them.

        Returns
        -------
        numpy.ndarray
            ``x`` as a float64 array of the same shape.

        Raises
        ------
        InputError
            If ``x`` is not numeric, empty, not 1-D/2-D, has the wrong length D,
            holds NaN or infinity, or a value its kind cannot have: a sonar radius
            outside (0, :data:`MAX_RADIUS`] m, a histogram with a negative bin or bins
            that do not sum to 1 (within :data:`HIST_SUM_TOLERANCE`).
        """
        arr = fingerprint_array(x, self.dim, self.kind)
        for part in self._parts:
            seg = arr[..., part.start:part.start + part.dim]
            if part.metric == 'abs':
                bad = (seg <= 0) | (seg > MAX_RADIUS)
                if bad.any():
                    raise InputError(f'{part.kind}: a free-disc radius must be in '
                                     f'(0, {MAX_RADIUS:g}] m, got {float(seg[bad][0]):g}')
            elif (seg < 0).any():
                raise InputError(f'{part.kind}: a histogram bin is negative')
            else:
                total = seg.sum(axis=-1)
                off = np.abs(total - 1.0) > HIST_SUM_TOLERANCE
                if np.any(off):
                    raise InputError(f'{part.kind}: the bins sum to '
                                     f'{float(np.atleast_1d(total)[np.atleast_1d(off)][0]):g}'
                                     f', not 1 (a normalised histogram)')
        return arr

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Distance of fingerprints, broadcast over leading axes: (..., D), (..., D) -> (...).

        Sonar: ``|r_a - r_b|`` [m]; histograms: total variation in [0, 1];
        fused: ``sum_k w_k d_k / scale_k`` (see the module docstring).

        Parameters
        ----------
        a, b : numpy.ndarray, shape (..., D)
            Fingerprints; the leading axes broadcast.

        Returns
        -------
        numpy.ndarray
            Distances, shape of the broadcast leading axes.

        Raises
        ------
        InputError
            If ``a`` or ``b`` is not numeric (ragged rows, text such as ``'1.5'``,
            bools), its last axis is not D, or the leading axes do not broadcast.
        """
        a, b = _numeric('distance', a), _numeric('distance', b)
        if a.ndim == 0 or b.ndim == 0 or a.shape[-1] != self.dim or b.shape[-1] != self.dim:
            raise InputError(f'distance needs (..., {self.dim}) arrays for kind '
                             f'{self.kind!r}, got {a.shape} and {b.shape}')
        try:
            np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
        except ValueError:
            raise InputError(f'distance: leading axes of {a.shape} and {b.shape} do not '
                             f'broadcast') from None
        if self._single:
            return self._part_distance(self._parts[0], a, b)
        total = None
        for part, c in zip(self._parts, self._coef):
            if c == 0:
                continue
            d = c * self._part_distance(part, a, b)
            total = d if total is None else total + d
        assert total is not None        # the weights are not all 0 (__init__)
        return total

    def pairwise(self, A: np.ndarray, B: np.ndarray | None = None) -> np.ndarray:
        """Distance matrix (m, k) between the rows of A (m, D) and B (k, D) (default A).

        Parameters
        ----------
        A : numpy.ndarray, shape (m, D)
        B : numpy.ndarray, shape (k, D), optional
            Default ``A``.

        Returns
        -------
        numpy.ndarray, shape (m, k)
            ``out[i, j] = distance(A[i], B[j])``.

        Raises
        ------
        InputError
            If ``A`` or ``B`` is not numeric (ragged rows, text, bools), not 2-D, or
            their rows are not of length D.
        """
        A = _numeric('pairwise', A)
        B = A if B is None else _numeric('pairwise', B)
        if A.ndim != 2 or B.ndim != 2:
            raise InputError(f'pairwise needs 2-D arrays, got {A.shape} and {B.shape}')
        return self.distance(A[:, None, :], B[None, :, :])

    @staticmethod
    def _part_distance(part: _Part, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        if part.metric == 'abs':
            return np.abs(a[..., part.start] - b[..., part.start])
        sl = slice(part.start, part.start + part.dim)
        return 0.5 * np.abs(a[..., sl] - b[..., sl]).sum(axis=-1)
