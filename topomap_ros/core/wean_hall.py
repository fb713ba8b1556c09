"""The embedded Wean Hall database: ground-truth graph, sonar and colour recordings.

Section 5.2 of the paper evaluates the particle filter on 11 places of Wean Hall,
floor 6, Carnegie Mellon University: 105 sonar fingerprints (Table 2) and 45 panoramic
images. The paper's raw recordings are not public, so this package ships
**synthesised stand-ins**, generated once with fixed seeds by
``tools/generate_wean_data.py`` (kept in the source repository):

* ``data/sonar.json``: 105 free-disc radii [m]. For every place the number of
  recordings, the mean and the variance equal Table 2 exactly. The paper does not
  say which variance it reports; we use the **sample variance (ddof = 1)**, the
  default of MATLAB's ``var`` that such tables were usually made with (with only
  7-13 recordings per place the two differ by 8-17 %).
* ``data/panoramas/placePP_recR.png``: 45 panoramic corridor scenes, 64 x 512 RGB,
  4 per place (5 for place 2): ceiling, walls, doors, floor, one dark corridor
  opening per graph edge, ceiling lights or wall lights (saturated blobs, over-exposed
  halos and dim shadow areas), a random exposure per recording, a random horizontal
  rotation (the robot's heading) and pixel noise. Look-alike places share a palette,
  so colour alone cannot separate them but their neighbourhoods can:

  ====================  ===========================================
  places                why they look alike
  ====================  ===========================================
  0 and 8               dead ends of two spurs (beige, ceiling lights)
  5 and 7               corridor bends (green, wall lights)
  3 and 9               south T-junctions (grey, ceiling lights)
  1 and 4               north junctions (brick, wall lights)
  2 and 6               same per-channel colour values in swapped RGB
                        combinations: alike in 3 x 256 channel histograms,
                        apart in 3-D histograms
  10                    unique (white)
  ====================  ===========================================

* The ground-truth graph :data:`EDGES` is a **reconstruction**: the paper's Fig. 6
  (the floor plan with the embedded graph) is not available as text. We use a north
  corridor 0-1-2-4-7, a south corridor 5-3-6-9, four cross corridors (1-5, 2-3, 4-6,
  7-9) and two spurs (2-8, 9-10): 11 vertices, 13 edges.

Colour histograms are computed from the PNGs when first asked for and cached.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from importlib import resources
from typing import TYPE_CHECKING, cast

import cv2
import networkx as nx
import numpy as np

from topomap_ros.core._args import whole
from topomap_ros.core.errors import InputError
from topomap_ros.core.fingerprints import (
    FingerprintSpace, channel_histogram, chromaticity_histogram, rgb_histogram_3d,
)
from topomap_ros.core.recorded import RecordedEnvironment

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

__all__ = [
    'PLACES', 'TABLE2', 'EDGES', 'POSITIONS', 'LOOKALIKE_GROUPS', 'wean_graph',
    'sonar_recordings', 'panoramas', 'colour_fingerprints', 'channel_fingerprints',
    'chroma_fingerprints',
    'database', 'sample_fingerprints', 'LOOKALIKE_LABELS', 'NAME', 'environment',
]

#: The place ids, 0 to 10.
PLACES = range(11)

#: Table 2 of the paper: place id -> (number of recordings, mean [m], variance [m^2]).
TABLE2: dict[int, tuple[int, float, float]] = {
    0: (13, 1.1713, 0.0121),
    1: (11, 1.3600, 0.0069),
    2: (11, 2.1641, 0.0179),
    3: (9, 2.1624, 0.0077),
    4: (9, 1.3350, 0.0107),
    5: (7, 1.2695, 0.0255),
    6: (8, 1.3104, 0.0008),
    7: (7, 1.4983, 0.0024),
    8: (10, 1.6768, 0.0134),
    9: (10, 1.3537, 0.0009),
    10: (10, 1.1606, 0.0110),
}

#: Ground-truth edges (a reconstruction of Fig. 6, see the module docstring).
EDGES: list[tuple[int, int]] = [
    (0, 1), (1, 2), (2, 4), (4, 7),          # north corridor
    (5, 3), (3, 6), (6, 9),                  # south corridor
    (1, 5), (2, 3), (4, 6), (7, 9),          # cross corridors
    (2, 8), (9, 10),                         # spurs
]

#: A plausible floor-plan position [m] of every place, for drawing only.
POSITIONS: dict[int, tuple[float, float]] = {
    0: (0.0, 20.0), 1: (15.0, 20.0), 2: (32.0, 20.0), 4: (50.0, 20.0), 7: (66.0, 20.0),
    5: (15.0, 0.0), 3: (32.0, 0.0), 6: (50.0, 0.0), 9: (66.0, 0.0),
    8: (32.0, 34.0), 10: (80.0, 0.0),
}

#: Groups of places whose panoramas share a palette (colour look-alikes).
LOOKALIKE_GROUPS: tuple[tuple[int, ...], ...] = ((0, 8), (5, 7), (3, 9), (1, 4), (2, 6))

#: Discrete labels of the label-noise-free sanity run: the colour look-alike groups
#: 0/8, 5/7, 3/9, 1/4 share a label, the others are unique (2 and 6 differ in 3-D
#: histograms).
LOOKALIKE_LABELS: dict[int, str] = {0: 'a', 8: 'a', 5: 'b', 7: 'b', 3: 'c', 9: 'c',
                                    1: 'd', 4: 'd', 2: 'e', 6: 'f', 10: 'g'}

#: The name experiment outputs give the embedded environment.
NAME = 'Wean Hall'

_SONAR_FILE = 'sonar.json'
_PANORAMA_DIR = 'panoramas'


def _data_dir() -> Traversable:
    # data/ is package data of topomap_ros.core (not a package of its own)
    return resources.files('topomap_ros.core').joinpath('data')


def wean_graph() -> nx.Graph:
    """Ground-truth graph of the 11 places (a reconstruction of the paper's Fig. 6).

    Returns
    -------
    nx.Graph
        Nodes 0..10 with attributes ``label`` (``str(place)``, for discrete runs) and
        ``pos`` (x, y) [m] (a plausible layout, for drawing).
    """
    G: nx.Graph = nx.Graph(name='Wean Hall floor 6 (reconstruction)')
    for p in PLACES:
        G.add_node(p, label=str(p), pos=POSITIONS[p])
    G.add_edges_from(EDGES)
    return G


# ----------------------------------------------------------------------------- sonar

@functools.lru_cache(maxsize=1)
def _sonar() -> dict[int, np.ndarray]:
    text = _data_dir().joinpath(_SONAR_FILE).read_text()
    doc = json.loads(text)
    out = {}
    for key, values in doc['recordings'].items():
        arr = np.array(values, dtype=np.float64)
        arr.setflags(write=False)
        out[int(key)] = arr
    return out


def sonar_recordings() -> dict[int, np.ndarray]:
    """The 105 shipped sonar radii [m]: ``{place: array (count,)}`` (synthesised, Table 2).

    Returns
    -------
    dict
        Place id (0..10, in order) -> float64 array of its radii; fresh copies, the
        caller may modify them.
    """
    return {p: v.copy() for p, v in sorted(_sonar().items())}


# ------------------------------------------------------------------------- panoramas

@functools.lru_cache(maxsize=1)
def _panoramas() -> dict[int, tuple[np.ndarray, ...]]:
    folder = _data_dir().joinpath(_PANORAMA_DIR)
    found: dict[int, list[tuple[int, np.ndarray]]] = {p: [] for p in PLACES}
    for entry in folder.iterdir():
        name = entry.name
        if not (name.startswith('place') and name.endswith('.png')):
            continue
        place_s, rec_s = name[len('place'):-len('.png')].split('_rec')
        buf = np.frombuffer(entry.read_bytes(), np.uint8)
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(f'cannot decode shipped panorama {name}')
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        rgb.setflags(write=False)
        found[int(place_s)].append((int(rec_s), rgb))
    return {p: tuple(img for _, img in sorted(v)) for p, v in found.items()}


def panoramas() -> dict[int, list[np.ndarray]]:
    """The 45 shipped panoramas: ``{place: [uint8 RGB image (64, 512, 3), ...]}``.

    Returns
    -------
    dict
        Place id -> list of images, ordered by recording number; fresh copies.

    Raises
    ------
    InputError
        If a shipped PNG cannot be decoded (a broken installation).
    """
    return {p: [img.copy() for img in imgs] for p, imgs in _panoramas().items()}


@functools.lru_cache(maxsize=16)
def _colour(bins: int, compensate: bool) -> dict[int, np.ndarray]:
    return {p: np.stack([rgb_histogram_3d(img, bins, compensate) for img in imgs])
            for p, imgs in _panoramas().items()}


@functools.lru_cache(maxsize=16)
def _channels(bins: int, compensate: bool) -> dict[int, np.ndarray]:
    return {p: np.stack([channel_histogram(img, bins, compensate) for img in imgs])
            for p, imgs in _panoramas().items()}


@functools.lru_cache(maxsize=16)
def _chroma(bins: int) -> dict[int, np.ndarray]:
    return {p: np.stack([chromaticity_histogram(img, bins) for img in imgs])
            for p, imgs in _panoramas().items()}


def colour_fingerprints(bins: int = 5, compensate: bool = True) -> dict[int, np.ndarray]:
    """3-D RGB histograms of the panoramas: ``{place: array (k, bins**3)}``.

    Parameters
    ----------
    bins : int
        Bins per channel (N; the paper uses 5).
    compensate : bool
        Apply the exposure compensation first (the paper does).

    Returns
    -------
    dict
        Place id -> float64 array (k, bins**3), one row per panorama; fresh copies.

    Raises
    ------
    InputError
        If ``bins`` is not in 1..64.
    """
    return {p: h.copy() for p, h in _colour(whole('bins', bins, lo=None), bool(compensate)).items()}


def channel_fingerprints(bins: int = 256, compensate: bool = True) -> dict[int, np.ndarray]:
    """Per-channel RGB histograms of the panoramas: ``{place: array (k, 3 * bins)}``.

    Parameters
    ----------
    bins : int
        Bins per channel (256 in the paper's comparison).
    compensate : bool
        Apply the exposure compensation first.

    Returns
    -------
    dict
        Place id -> float64 array (k, 3 * bins), one row per panorama; fresh copies.

    Raises
    ------
    InputError
        If ``bins`` is not in 1..256.
    """
    return {p: h.copy() for p, h in _channels(whole('bins', bins, lo=None), bool(compensate)).items()}


def chroma_fingerprints(bins: int = 5) -> dict[int, np.ndarray]:
    """Chromaticity histograms of the panoramas: ``{place: array (k, bins**3)}``.

    Kind ``'rgb_chroma_{bins}x{bins}x{bins}'``, of the panoramas as they are (see
    :func:`~topomap_ros.core.fingerprints.chromaticity_histogram`).

    Parameters
    ----------
    bins : int
        Bins per channel.

    Returns
    -------
    dict
        Place id -> float64 array (k, bins**3), one row per panorama; fresh copies.

    Raises
    ------
    InputError
        If ``bins`` is not in 1..64.
    """
    return {p: h.copy() for p, h in _chroma(whole('bins', bins, lo=None)).items()}


# -------------------------------------------------------------------------- sampling

def _part_database(kind: str) -> dict[int, np.ndarray]:
    """Recordings of one single (not fused) kind: ``{place: (k, D)}``."""
    space = FingerprintSpace(kind)
    if space.kind == 'sonar_radius':
        return {p: v[:, None].copy() for p, v in _sonar().items()}
    name = space.kind
    if name.startswith('rgb_hist_'):
        return colour_fingerprints(round(space.dim ** (1 / 3)), True)
    if name.startswith('rgb_channels_3x'):
        return channel_fingerprints(space.dim // 3, True)
    if name.startswith('rgb_chroma_'):
        return chroma_fingerprints(round(space.dim ** (1 / 3)))
    raise InputError(f'no Wean Hall recordings for kind {kind!r}')  # pragma: no cover


def database(kind: str) -> dict[int, np.ndarray]:
    """All database fingerprints of a kind: ``{place: array (k, D)}``.

    RGB colour kinds use the exposure-compensated panoramas, chromaticity kinds
    (``rgb_chroma_NxNxN``) the panoramas as they are. For a fused kind the rows are
    every combination of one recording of each part at that place (e.g. 13 sonar x 4
    panoramas = 52 rows for place 0), parts in the order of the kind name.

    Parameters
    ----------
    kind : str
        Fingerprint kind, e.g. ``'sonar_radius'`` or ``'sonar_radius+rgb_hist_5x5x5'``.

    Returns
    -------
    dict
        Place id (0..10) -> float64 array (k, D).

    Raises
    ------
    InputError
        For an unknown kind.
    """
    return cast(dict[int, np.ndarray], environment(kind).database())   # its places are ints


def environment(kind: str) -> RecordedEnvironment:
    """The embedded database as a recorded environment of one fingerprint kind.

    The experiments read every environment, this one or an environment file
    (:func:`topomap_ros.core.recorded.read_environment`), through this type. A fused
    kind has one part per sensor: a visit draws a sonar reading and a panorama
    independently, as :func:`sample_fingerprints`.

    Parameters
    ----------
    kind : str
        Fingerprint kind, as for :func:`database`.

    Returns
    -------
    RecordedEnvironment
        Named :data:`NAME`, graph :func:`wean_graph`, discrete labels
        :data:`LOOKALIKE_LABELS`.

    Raises
    ------
    InputError
        For an unknown kind.
    """
    space = FingerprintSpace(kind)
    parts = tuple(_part_database(k) for k in space.parts)
    return RecordedEnvironment(NAME, wean_graph(), space, parts, dict(LOOKALIKE_LABELS))


def sample_fingerprints(walk: Sequence[int], kind: str, *,
                        seed: int | np.random.Generator | None = None) -> np.ndarray:
    """Fingerprint history of a walk: a random database recording per visit.

    This is the paper's simulation of traversals (section 5.2.2): "according to the
    vertex the robot occupies, a random observation from the database is sampled".
    For a fused kind every part is drawn independently from that place's recordings
    (a random sonar reading paired with a random panorama of the same place).

    Parameters
    ----------
    walk : sequence of int
        Place ids 0..10 in visiting order (e.g. from ``random_traversal(wean_graph(), T)``).
    kind : str
        Fingerprint kind, e.g. ``'sonar_radius'``, ``'rgb_hist_5x5x5'``,
        ``'sonar_radius+rgb_hist_5x5x5'``.
    seed : int, np.random.Generator or None
        Randomness.

    Returns
    -------
    np.ndarray
        float64 array (T, D).

    Raises
    ------
    InputError
        Empty walk, a place that is not 0..10, or an unknown kind.

    Examples
    --------
    >>> sample_fingerprints([0, 1, 2], 'sonar_radius', seed=1).shape
    (3, 1)
    """
    space = FingerprintSpace(kind)
    try:
        places = np.asarray(list(walk))
    except TypeError:
        raise InputError(f'walk must be a sequence of place ids, got {walk!r}') from None
    if places.size == 0:
        raise InputError('walk is empty')
    if places.ndim != 1 or not (np.issubdtype(places.dtype, np.integer)
                                or np.issubdtype(places.dtype, np.floating)
                                and np.all(places == np.round(places))):
        raise InputError(f'walk must be a 1-D sequence of integer place ids, got {walk!r}')
    places = places.astype(np.int64)
    bad = places[(places < 0) | (places >= len(PLACES))]
    if bad.size:
        raise InputError(f'walk visits unknown places {sorted(set(bad.tolist()))}; '
                         f'Wean Hall places are 0..{len(PLACES) - 1}')
    return environment(space.kind).sample(places.tolist(), seed=seed)
