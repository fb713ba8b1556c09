"""Label spaces of the particle filter, and the label term's view of them.

A space validates fingerprints and measures their distances (:class:`VectorSpace`,
:class:`DiscreteSpace`, and the fingerprint kinds'
:class:`~topomap_ros.core.fingerprints.FingerprintSpace`); :func:`label_features` maps
fingerprints into the Euclidean space of the label term (Eq. 10), in units of the kind's
within-place spread (:data:`LABEL_SCALES`), and :data:`DEFAULTS` holds the target's
parameters per kind. The rest of the package builds on this module.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Sequence
from typing import Any

import numpy as np

from topomap_ros.core._args import fingerprint_array, no_nan_labels, positive_real, whole
from topomap_ros.core.errors import InputError


#: Default parameters per fingerprint kind. ``sigma_l`` is relative to the kind's
#: typical within-place spread (:func:`label_scales`), so 1.0 means "one typical
#: within-place RMS distance"; kinds not listed use the ``'*'`` row.
DEFAULTS: dict[str, dict[str, float | None]] = {
    '*': dict(psi=0.05, sigma_l=1.0, sigma_c=None, walk_weight=1.0, gram_weight=0.0),
    'sonar_radius': dict(psi=0.05, sigma_l=1.0, sigma_c=None, walk_weight=1.0,
                         gram_weight=0.0),
    'rgb_hist_5x5x5': dict(psi=0.01, sigma_l=1.0, sigma_c=None, walk_weight=1.0,
                           gram_weight=1.0),
    'sonar_radius+rgb_hist_5x5x5': dict(psi=0.01, sigma_l=1.0, sigma_c=None,
                                        walk_weight=1.0, gram_weight=1.0),
    # copies of the two rows above, not tuned for chromaticity histograms
    'rgb_chroma_5x5x5': dict(psi=0.01, sigma_l=1.0, sigma_c=None, walk_weight=1.0,
                             gram_weight=1.0),
    'sonar_radius+rgb_chroma_5x5x5': dict(psi=0.01, sigma_l=1.0, sigma_c=None,
                                          walk_weight=1.0, gram_weight=1.0),
    'discrete': dict(psi=0.2, sigma_l=0.5, sigma_c=None, walk_weight=1.0, gram_weight=0.0),
}

# gram_weight per kind: 1 where it raised the isomorphic count on 40 tuning traversals
# (seed 1: colour 0 -> 4, fused 9 -> 12), 0 where no weight in 0.3-3 did (sonar, discrete).
# psi per kind: the value at which a greedy local search started at the ground truth
# most often stays at an isomorphic map (pf-tradeoff, 40 traversals each; colour
# 0.01: 28/40, 0.05: 19/40; discrete 0.2: 28/40, 0.05: 24/40; sonar: 0/40 for every psi).

#: Default rounds of the hard-EM label metric (``whiten_labels`` of :func:`induce_pf`)
#: per kind; kinds not listed get 0 (off). On for the colour and fused kinds: on the
#: seed-0 Wean Hall traversals colour 47 -> 64/200 and fused 100 -> 109/200 maps right
#: at 100 steps, fused 32 -> 36/40 at 1000; with a new recording every visit, as a
#: camera gives (``tools/probe_fresh_recordings.py``, 100 tuning traversals), fused
#: 30 -> 46/100 at 100 steps and 30 -> 37/40 at 300. A one-dimensional label (sonar) has
#: no metric to estimate.
WHITEN_LABELS: dict[str, int] = {'rgb_hist_5x5x5': 1, 'sonar_radius+rgb_hist_5x5x5': 1,
                                 'rgb_chroma_5x5x5': 1, 'sonar_radius+rgb_chroma_5x5x5': 1}

#: Typical within-place spread (RMS Euclidean distance of a recording to its place's
#: mean) per single kind, measured on the embedded Wean Hall database
#: (topomap_ros.core.wean_hall): sonar 0.095 m, 3-D RGB histograms (5 bins) 0.072
#: (raw) and 0.127 (in the Hellinger embedding sqrt(h) that the label term uses),
#: chromaticity histograms (5 bins) 0.019 and 0.039.
LABEL_SCALES: dict[str, float] = {'sonar_radius': 0.095, 'rgb_hist_5x5x5': 0.072,
                                  'rgb_chroma_5x5x5': 0.019}
#: The colour histograms' spread in the Hellinger embedding (see :data:`LABEL_SCALES`).
HELLINGER_SCALES: dict[str, float] = {'rgb_hist_5x5x5': 0.127, 'rgb_chroma_5x5x5': 0.039}

#: Largest magnitude of a fingerprint value, and of its label-space value (in units of
#: the kind's spread, :func:`label_features`), that the filter accepts. The label term
#: sums squared distances over the history and divides them by ``sigma_l^2`` (down to
#: :data:`.MIN_SIGMA`), the consistency term squares distances divided by ``sigma_c``:
#: with values up to 1e100 a term is at most 4e212 D per observation, far from the
#: float64 overflow at 1.8e308, while a value of 1e155 already overflows its square.
MAX_MAGNITUDE = 1e100


def label_features(space: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The map x -> label-space vector of the label term (Eq. 10), rows (..., D).

    Scaled by :func:`label_scales`, except that histogram parts
    (``rgb_hist_*``, ``rgb_channels_*``, ``rgb_chroma_*``) enter as ``sqrt(h)`` (the
    Hellinger embedding, the variance-stabilising transform of counts: it makes the
    look-alike places of
    the Wean Hall database about twice as separable relative to the within-place
    spread, 0.98 instead of 0.53 typical spreads for the closest pair of place means),
    divided by their spread in that embedding. A deviation from the raw norm of Eq. 10.

    Parameters
    ----------
    space : FingerprintSpace, DiscreteSpace or VectorSpace
        Needs ``.dim``; ``.slices()`` and ``.scale`` are used when present.

    Returns
    -------
    callable
        ``phi(x)`` mapping fingerprints (..., D) to label-space vectors (..., D).

    Raises
    ------
    InputError
        As :func:`label_scales`.
    """
    scales = label_scales(space)
    slices = space.slices() if hasattr(space, 'slices') else None
    sqrt_parts = []
    if slices:
        for part, sl in slices.items():
            if part.startswith(('rgb_hist_', 'rgb_channels_', 'rgb_chroma_')):
                sc = HELLINGER_SCALES.get(part)
                if sc is None:
                    sc = 1.77 * float(scales[sl][0]) / math.sqrt(len(slices))
                scales[sl] = sc * math.sqrt(len(slices))
                sqrt_parts.append(sl)
    if not sqrt_parts:
        return lambda x: np.asarray(x, float) / scales

    def phi(x: np.ndarray) -> np.ndarray:
        y = np.array(x, dtype=float, copy=True)
        for sl in sqrt_parts:
            y[..., sl] = np.sqrt(np.maximum(y[..., sl], 0.0))
        return y / scales
    return phi


def label_scales(space: Any) -> np.ndarray:
    """Per-component divisor (D,) that puts a fingerprint in units of typical spread.

    The label term of Eq. 10 is the Euclidean norm of the difference of such scaled
    fingerprints, so the expected squared distance of two recordings' scaled difference
    to their place mean is about 1. Fused kinds of K parts scale every part by its own
    spread times sqrt(K), so each part counts equally and the total stays about 1;
    unknown parts use ``FingerprintSpace(part).scale``; spaces without
    parts use ``space.scale`` (1 for a :class:`DiscreteSpace`).

    Parameters
    ----------
    space : fingerprint space
        As for :func:`label_features`.

    Returns
    -------
    ndarray (D,)
        A fresh array; the caller may modify it.

    Raises
    ------
    InputError
        If ``space`` is no fingerprint space (has no ``dim``).
    """
    if not hasattr(space, 'dim'):
        raise InputError(f'space must be a fingerprint space (DiscreteSpace, VectorSpace, '
                         f'FingerprintSpace, ...), got {type(space).__name__}')
    dim = int(space.dim)
    out = np.full(dim, float(getattr(space, 'scale', 1.0) or 1.0))
    slices = space.slices() if hasattr(space, 'slices') else None
    if slices:
        from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
        for part, sl in slices.items():
            sc = LABEL_SCALES.get(part)
            if sc is None:
                sc = float(FingerprintSpace(part).scale)
            # K parts: each part's expected within-place squared distance is 1 / K
            out[sl] = sc * math.sqrt(len(slices))
    elif isinstance(space, DiscreteSpace):
        out[:] = 1.0
    return out


def default_params(space: Any) -> dict[str, float | None]:
    """Default psi, sigma_l (relative), sigma_c, walk_weight and gram_weight of a space.

    Parameters
    ----------
    space : object
        A fingerprint space; its ``.kind`` selects the row of :data:`DEFAULTS`
        (kinds not listed, or no ``.kind``, get the ``'*'`` row).

    Returns
    -------
    dict
        A copy of that row.
    """
    return dict(DEFAULTS.get(getattr(space, 'kind', '*'), DEFAULTS['*']))


def default_whiten_labels(space: Any) -> int:
    """Default rounds of the hard-EM label metric of a space (:data:`WHITEN_LABELS`).

    Parameters
    ----------
    space : object
        A fingerprint space; its ``.kind`` selects the entry (kinds not listed, or no
        ``.kind``: 0).

    Returns
    -------
    int
        Rounds, 0 = off.

    Examples
    --------
    >>> from topomap_ros.core.fingerprints import FingerprintSpace
    >>> default_whiten_labels(FingerprintSpace('sonar_radius+rgb_hist_5x5x5'))
    1
    >>> default_whiten_labels(FingerprintSpace('sonar_radius'))
    0
    """
    return WHITEN_LABELS.get(getattr(space, 'kind', '*'), 0)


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

    Attributes
    ----------
    kind : str
        ``'vector_{dim}'``.

    Raises
    ------
    InputError
        If ``dim < 1`` or ``scale`` is not positive and finite.
    """

    def __init__(self, dim: int, scale: float = 1.0) -> None:
        self.dim = whole('fingerprint length', dim)
        self.scale = positive_real('scale', scale)
        self.kind = f'vector_{self.dim}'

    def __repr__(self) -> str:
        return f'VectorSpace(dim={self.dim}, scale={self.scale:g})'

    def validate(self, x: object) -> np.ndarray:
        """One fingerprint (D,) or a history (T, D) as float64, checked.

        The checks are those of
        :meth:`~topomap_ros.core.fingerprints.FingerprintSpace.validate`.

        Parameters
        ----------
        x : array_like
            Fingerprint(s) of length D.

        Returns
        -------
        ndarray

        Raises
        ------
        InputError
            Not numeric, empty, not 1-D/2-D, wrong length, NaN or infinity, or a value
            whose magnitude, or its magnitude divided by ``scale``, exceeds
            :data:`MAX_MAGNITUDE` (its squared distances would overflow).
        """
        return _validate_array(x, self.dim, self.kind, self.scale)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``max |a - b|`` over the last axis; leading axes broadcast.

        Parameters
        ----------
        a, b : ndarray (..., D)
            Fingerprints.

        Returns
        -------
        ndarray (...)
        """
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

    Attributes
    ----------
    labels : list
        The alphabet without duplicates.
    index : dict
        Label -> one-hot position.

    Raises
    ------
    InputError
        If ``labels`` is not iterable (None), is empty or holds an unhashable label.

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
        if not isinstance(labels, Iterable):
            raise InputError(f'discrete labels must be a sequence of labels, '
                             f'got {type(labels).__name__}')
        for lab in labels:
            try:
                seen.setdefault(lab, len(seen))
            except TypeError:
                raise InputError(f'discrete labels must be hashable, got {lab!r}') from None
        if not seen:
            raise InputError('discrete space needs at least one label')
        no_nan_labels('discrete space', seen)
        self.labels = list(seen)
        self.index = seen
        self.dim = len(self.labels)
        self.scale = 1.0

    def __repr__(self) -> str:
        return f'DiscreteSpace({self.labels!r})'

    def encode(self, history: Sequence[Hashable]) -> np.ndarray:
        """One-hot rows (T, L) of a label history.

        Parameters
        ----------
        history : sequence of hashable
            Labels of the alphabet.

        Returns
        -------
        ndarray (T, L)
            float64 one-hot rows.

        Raises
        ------
        InputError
            If a label is not in the alphabet or is unhashable.
        """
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
        """The most frequent label of a (mean) one-hot vector.

        Parameters
        ----------
        vec : ndarray (L,)
            Label frequencies.

        Returns
        -------
        hashable
            The label of the largest entry (the first one on ties).
        """
        return self.labels[int(np.argmax(vec))]

    def validate(self, x: object) -> np.ndarray:
        """As :meth:`VectorSpace.validate`, with D = L, the size of the alphabet.

        Parameters
        ----------
        x : array_like
            One-hot or frequency row(s).

        Returns
        -------
        ndarray
            float64, the shape of ``x``.

        Raises
        ------
        InputError
            As :meth:`VectorSpace.validate` (scale 1).
        """
        return _validate_array(x, self.dim, self.kind, 1.0)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Total variation ``0.5 * sum |a - b|`` over the last axis.

        Parameters
        ----------
        a, b : ndarray (..., L)
            One-hot or frequency rows; leading axes broadcast.

        Returns
        -------
        ndarray (...)
            In [0, 1].
        """
        return 0.5 * np.abs(np.asarray(a, float) - np.asarray(b, float)).sum(axis=-1)


def _validate_array(x: object, dim: int, kind: str, scale: float) -> np.ndarray:
    arr = fingerprint_array(x, dim, kind)
    _check_magnitude(arr, 'fingerprint', (lambda a: a / scale) if scale < 1.0 else None)
    return arr


def _check_magnitude(arr: np.ndarray, what: str,
                     phi: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
    """InputError if a value of ``arr``, or of ``phi(arr)``, exceeds :data:`MAX_MAGNITUDE`.

    ``arr`` is finite; ``phi`` maps it to label-space values (:func:`label_features`);
    a value that overflows there counts as too large.
    """
    top = float(np.max(np.abs(arr))) if arr.size else 0.0
    unit = ''
    if top <= MAX_MAGNITUDE and phi is not None and arr.size:
        with np.errstate(over='ignore', invalid='ignore'):
            top = float(np.max(np.abs(phi(arr))))
        unit = ' in units of its spread'
    if not top <= MAX_MAGNITUDE:
        size = f'{top:.3g}' if math.isfinite(top) else 'beyond float64'
        raise InputError(
            f'{what} value of magnitude {size}{unit} is too large: at most '
            f'{MAX_MAGNITUDE:g} (squared distances of the label and consistency terms '
            f'would overflow float64); rescale the fingerprints')


def default_space(dim: int) -> Any:
    """The fingerprint space a history of D-long fingerprints most likely comes from.

    D = 1: ``'sonar_radius'``; D = 125: ``'rgb_hist_5x5x5'``; D = 126: the fused kind;
    otherwise a :class:`VectorSpace` (max-abs distance, scale 1).

    Parameters
    ----------
    dim : int
        Fingerprint length D.

    Returns
    -------
    FingerprintSpace or VectorSpace

    Raises
    ------
    InputError
        If ``dim < 1``.
    """
    from topomap_ros.core.fingerprints import FingerprintSpace  # noqa: PLC0415
    known = {1: 'sonar_radius', 125: 'rgb_hist_5x5x5', 126: 'sonar_radius+rgb_hist_5x5x5'}
    if dim in known:
        return FingerprintSpace(known[dim])
    return VectorSpace(dim)
