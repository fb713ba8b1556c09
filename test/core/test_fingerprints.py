"""Tests of fingerprint kinds, distances and image processing (topomap_ros.core.fingerprints)."""

import math
import re

import numpy as np
import pytest

from topomap_ros.core.errors import InputError
from topomap_ros.core import fingerprints
from topomap_ros.core import wean_hall as wh
from topomap_ros.core.fingerprints import (
    HIST_SUM_TOLERANCE, FingerprintSpace, channel_histogram, chroma_kind,
    chromaticity_histogram, exposure_compensation, histogram_kind, is_3d_histogram_kind,
    rgb_histogram_3d,
)


# --------------------------------------------------------------------- spaces

def test_sonar_space():
    s = FingerprintSpace('sonar_radius')
    assert s.kind == 'sonar_radius' and s.dim == 1 and s.parts == ('sonar_radius',)
    # the pooled within-place standard deviation of Table 2 (weighted by recordings)
    counts, _, var = zip(*wh.TABLE2.values())
    assert s.scale == pytest.approx(np.sqrt(np.average(var, weights=counts)), abs=5e-4)
    assert s.distance(np.array([1.25]), np.array([1.5])) == pytest.approx(0.25)


def test_distance_broadcasts():
    s = FingerprintSpace('sonar_radius')
    a = np.arange(6.0).reshape(2, 3, 1)
    b = np.array([[1.0]])
    d = s.distance(a, b)
    assert d.shape == (2, 3)
    assert np.allclose(d, np.abs(a[..., 0] - 1.0))
    m = s.pairwise(np.array([[0.0], [1.0], [3.0]]))
    assert m.shape == (3, 3) and np.allclose(m, [[0, 1, 3], [1, 0, 2], [3, 2, 0]])


@pytest.mark.parametrize('kind', ['sonar_radius', 'rgb_hist_5x5x5', 'sonar_radius+rgb_hist_5x5x5'])
def test_distance_of_unbroadcastable_or_non_numeric_input_is_an_input_error(kind):
    s = FingerprintSpace(kind)
    with pytest.raises(InputError, match='broadcast'):
        s.distance(np.zeros((3, s.dim)), np.zeros((4, s.dim)))
    with pytest.raises(InputError, match='numeric'):
        s.distance([['a'] * s.dim], np.zeros(s.dim))


@pytest.mark.parametrize('bad', [[['1.5']], [[True]], [[1.0], [2.0, 3.0]],
                                 # an object array of text, a bool among floats
                                 np.array([['1.5']], dtype=object), [[1.0], [True]]])
def test_pairwise_and_distance_refuse_what_is_no_array_of_numbers(bad):
    # text was read as numbers and bools as 0/1; pairwise raised numpy's ValueError
    s = FingerprintSpace('sonar_radius')
    with pytest.raises(InputError, match='numeric'):
        s.pairwise(bad)
    with pytest.raises(InputError, match='numeric'):
        s.pairwise(np.zeros((1, 1)), bad)
    with pytest.raises(InputError, match='numeric'):
        s.distance(bad, np.zeros(1))


def test_histogram_distance_is_total_variation():
    s = FingerprintSpace('rgb_hist_5x5x5')
    assert s.dim == 125
    a = np.zeros(125)
    a[0] = 1
    b = np.zeros(125)
    b[7] = 1
    c = np.zeros(125)
    c[[0, 7]] = 0.5
    assert s.distance(a, b) == pytest.approx(1.0)       # disjoint support: the maximum
    assert s.distance(a, c) == pytest.approx(0.5)
    assert s.distance(a, a) == 0.0
    rng = np.random.default_rng(0)
    h = rng.dirichlet(np.ones(125), size=(4, 5))
    d = s.distance(h[:, :, None], h[:, None, :])
    assert d.shape == (4, 5, 5)
    assert np.all((d >= 0) & (d <= 1)) and np.allclose(d, d.transpose(0, 2, 1))


def test_kind_labels():
    assert FingerprintSpace.from_kind_label('rgb_hist_3x3x3').dim == 27
    assert FingerprintSpace.from_kind_label('rgb_channels_3x256').dim == 768
    f = FingerprintSpace.from_kind_label('sonar_radius+rgb_hist_5x5x5')
    assert f.dim == 126 and f.parts == ('sonar_radius', 'rgb_hist_5x5x5')
    assert f.slices() == {'sonar_radius': slice(0, 1), 'rgb_hist_5x5x5': slice(1, 126)}
    assert f == FingerprintSpace('sonar_radius+rgb_hist_5x5x5')
    for bad in ['', 'laser', 'rgb_hist_5x4x5', 'sonar_radius+', 'sonar_radius+sonar_radius',
                'rgb_hist_0x0x0', 'rgb_channels_3x300', None]:
        with pytest.raises(InputError):
            FingerprintSpace.from_kind_label(bad)


def test_fused_distance_weighs_both_parts():
    f = FingerprintSpace('sonar_radius+rgb_hist_5x5x5')
    s = FingerprintSpace('sonar_radius')
    c = FingerprintSpace('rgb_hist_5x5x5')
    h1 = np.zeros(125)
    h1[0] = 1
    h2 = np.zeros(125)
    h2[[0, 1]] = 0.5
    a = np.concatenate([[1.0], h1])
    b = np.concatenate([[1.3], h1])      # sonar differs only
    e = np.concatenate([[1.0], h2])      # colour differs only
    assert f.distance(a, b) == pytest.approx(0.5 * 0.3 / s.scale)
    assert f.distance(a, e) == pytest.approx(0.5 * 0.5 / c.scale)
    assert f.distance(np.stack([a, a]), np.stack([b, e])).shape == (2,)
    g = FingerprintSpace('sonar_radius+rgb_hist_5x5x5', weights={'sonar_radius': 1.0})
    assert g.distance(a, e) == 0.0 and g.distance(a, b) == pytest.approx(0.3 / s.scale)
    with pytest.raises(InputError):
        FingerprintSpace('sonar_radius+rgb_hist_5x5x5', weights={'laser': 1.0})
    with pytest.raises(InputError):
        FingerprintSpace('sonar_radius', weights={'sonar_radius': -1.0})


def test_validate():
    s = FingerprintSpace('sonar_radius')
    out = s.validate([1])
    assert out.dtype == np.float64 and out.shape == (1,)
    assert s.validate([[1.0], [2.0]]).shape == (2, 1)
    assert s.validate(np.float32([1.5])).dtype == np.float64
    c = FingerprintSpace('rgb_hist_5x5x5')
    for bad in [[], [np.nan], [np.inf], [[[1.0]]], 'x', np.zeros((0, 1)), 1.0, [1.0, 2.0]]:
        with pytest.raises(InputError):
            s.validate(bad)
    with pytest.raises(InputError):
        c.validate(np.zeros(124))
    with pytest.raises(InputError):
        s.distance(np.zeros(2), np.zeros(1))


# --------------------------------------------------------------------- images

def _bands(dark=25, mid=128, bright=225, width=100, height=40):
    img = np.empty((height, 3 * width, 3), np.uint8)
    img[:, :width] = dark
    img[:, width:2 * width] = mid
    img[:, 2 * width:] = bright
    return img


def test_exposure_compensation_lightens_shadows_darkens_highlights():
    img = _bands()
    out = exposure_compensation(img)
    assert out.dtype == np.uint8 and out.shape == img.shape
    core = slice(10, 30)
    dark, mid, bright = (out[core, 20:80], out[core, 120:180], out[core, 220:280])
    assert dark.min() > 25 + 20           # under-exposed: brighter
    assert bright.max() < 225 - 10        # over-exposed: darker
    assert np.abs(mid.astype(int) - 128).max() <= 2   # well exposed: left alone
    # order of grey levels is kept (monotone curves)
    assert dark.max() < mid.min() <= mid.max() < bright.min()


def _compensation_unbanded(img, strength, wrap):
    # the tone mapping over the whole image at once, as it was before the bands
    from topomap_ros.core.fingerprints import _surround
    h, w = img.shape[:2]
    x = img.astype(np.float32) * np.float32(1.0 / 255.0)
    lum = x @ np.array([0.299, 0.587, 0.114], np.float32)
    s = _surround(lum, max(2.0, min(h, w) / 8.0), wrap)
    k_dark = np.clip((0.4 - s) / 0.4, 0.0, 1.0)[..., None] * np.float32(strength)
    k_bright = np.clip((s - 0.6) / 0.4, 0.0, 1.0)[..., None] * np.float32(strength)
    a = np.float32(0.25)
    up = x * (1 + a) / (x + a)
    down = 1 - (1 - x) * (1 + a) / ((1 - x) + a)
    out = x + k_dark * (up - x) + k_bright * (down - x)
    return np.clip(np.rint(out * 255.0), 0, 255).astype(np.uint8)


@pytest.mark.parametrize('shape, strength, wrap', [
    ((64, 512), 1.0, False), ((300, 700), 0.6, True), ((1, 70000), 1.0, False),
    ((257, 1031), 1.0, True)])
def test_exposure_compensation_in_bands_is_the_whole_image_mapping(shape, strength, wrap):
    # bands of rows (for speed on large panoramas) must not change a single pixel
    rng = np.random.default_rng(3)
    ramp = np.linspace(0, 255, shape[1])[None, :, None] * np.ones((shape[0], 1, 3))
    img = np.clip(ramp + rng.normal(0, 30, (*shape, 3)), 0, 255).astype(np.uint8)
    got = exposure_compensation(img, strength=strength, wrap=wrap)
    assert np.array_equal(got, _compensation_unbanded(img, strength, wrap))


def test_exposure_compensation_of_a_view_is_a_plain_contiguous_image():
    # a transposed or sliced view came back in the view's memory order, which OpenCV
    # cannot draw into ("Layout of the output array img is incompatible with cv::Mat")
    import cv2
    img = np.random.default_rng(5).integers(0, 256, (40, 30, 3), dtype=np.uint8)
    for view in (img.transpose(1, 0, 2), img[:, ::-1], np.asfortranarray(img)):
        out = exposure_compensation(view)
        assert type(out) is np.ndarray and out.dtype == np.uint8
        assert out.flags['C_CONTIGUOUS'] and out.shape == view.shape
        assert np.array_equal(out, exposure_compensation(np.ascontiguousarray(view)))
        cv2.rectangle(out, (1, 1), (5, 5), (255, 0, 0), 1)


def test_exposure_compensation_extremes_and_strength():
    img = _bands(dark=0, bright=255)
    out = exposure_compensation(img)
    assert out[20, 50, 0] == 0 and out[20, 250, 0] == 255     # curves keep 0 and 1 fixed
    img = _bands()
    assert np.array_equal(exposure_compensation(img, strength=0.0), img)
    half = exposure_compensation(img, strength=0.5)[20, 50, 0]
    assert 25 < half < exposure_compensation(img)[20, 50, 0]


def test_exposure_compensation_takes_a_huge_sigma_at_the_cost_of_a_wide_one():
    img = np.random.default_rng(0).integers(0, 256, (8, 8, 3), dtype=np.uint8)
    wide = exposure_compensation(img, sigma=32.0)          # 4 max(H, W): the cap
    for sigma in (1e4, 1e300):                             # 1e4 took 0.9 s, 1e5 minutes
        assert np.array_equal(exposure_compensation(img, sigma=sigma), wide)


@pytest.mark.parametrize('wrap', [False, True])
def test_a_wide_surround_on_a_shrunk_image_matches_the_full_resolution_blur(wrap,
                                                                           monkeypatch):
    # a camera-sized panorama (sigma 40 px): dark and bright bands plus texture
    rng = np.random.default_rng(3)
    img = np.repeat(_bands(width=64, height=320), 7, axis=1)      # 320 x 1344
    img = np.clip(img.astype(int) + rng.integers(-30, 31, img.shape), 0, 255)
    img = img.astype(np.uint8)
    fast = exposure_compensation(img, wrap=wrap)
    monkeypatch.setattr(fingerprints, '_SHRINK_ABOVE_SIGMA', math.inf)
    full = exposure_compensation(img, wrap=wrap)
    diff = np.abs(fast.astype(int) - full.astype(int))
    assert diff.max() <= 2 and (diff > 0).mean() < 0.05
    assert not np.array_equal(full, img)       # the compensation did something


def test_exposure_compensation_wrap_is_rotation_equivariant():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(16, 64, 3), dtype=np.uint8)
    a = np.roll(exposure_compensation(img, wrap=True), 10, axis=1)
    b = exposure_compensation(np.roll(img, 10, axis=1), wrap=True)
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 1


@pytest.mark.parametrize('bad', [
    np.zeros((4, 4, 3), np.float32), np.zeros((4, 4), np.uint8), np.zeros((4, 4, 4), np.uint8),
    np.zeros((0, 4, 3), np.uint8), np.zeros((4, 0, 3), np.uint8), [[[0, 0, 0]]],
])
def test_image_functions_reject_bad_input(bad):
    for func in (exposure_compensation, rgb_histogram_3d, channel_histogram):
        with pytest.raises(InputError):
            func(bad)


def test_bad_parameters():
    img = _bands()
    with pytest.raises(InputError):
        exposure_compensation(img, strength=2.0)
    with pytest.raises(InputError):
        exposure_compensation(img, sigma=-1.0)
    with pytest.raises(InputError):
        rgb_histogram_3d(img, bins=0)
    with pytest.raises(InputError):
        channel_histogram(img, bins=1000)


def test_rgb_histogram_3d():
    img = np.zeros((10, 20, 3), np.uint8)
    img[:, :10] = (255, 0, 0)
    img[:, 10:] = (0, 0, 100)
    h = rgb_histogram_3d(img, bins=5, compensate=False)
    assert h.shape == (125,) and h.dtype == np.float64
    assert h.sum() == pytest.approx(1.0)
    assert h[(4 * 5 + 0) * 5 + 0] == pytest.approx(0.5)       # red: bin (4, 0, 0)
    assert h[(0 * 5 + 0) * 5 + 1] == pytest.approx(0.5)       # dark blue: bin (0, 0, 1)
    assert rgb_histogram_3d(img, bins=3, compensate=False).shape == (27,)
    rng = np.random.default_rng(0)
    pano = rng.integers(0, 256, size=(16, 64, 3), dtype=np.uint8)
    assert np.allclose(rgb_histogram_3d(pano, compensate=False),
                       rgb_histogram_3d(np.roll(pano, 17, axis=1), compensate=False))


def _gamma_exposure(img, stops):
    """``img`` as a camera ``stops`` brighter records it: gamma 2.2, clipped, uint8."""
    lin = (img.astype(np.float64) / 255.0) ** 2.2 * 2.0 ** stops
    return np.rint(np.clip(lin, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)


@pytest.mark.parametrize('stops', [-1.0, -1 / 3, 1 / 3, 1.0])
def test_chromaticity_histogram_sees_past_an_exposure_change(stops):
    # a shipped panorama a third of a stop to a stop darker or brighter: the RGB
    # histogram moves (by more than two recordings of a place differ), the
    # chromaticity one by far less than that
    img = wh.panoramas()[3][0]
    moved = _gamma_exposure(img, stops)
    rgb = 0.5 * np.abs(rgb_histogram_3d(img) - rgb_histogram_3d(moved)).sum()
    a = chromaticity_histogram(img)
    b = chromaticity_histogram(moved)
    chroma = 0.5 * np.abs(a - b).sum()
    assert rgb > 0.04 and chroma < 0.02 and chroma < rgb / 10


def test_chromaticity_histogram_bins_r_g_b_over_their_sum():
    img = np.zeros((2, 4, 3), np.uint8)
    img[0] = [(255, 0, 0), (10, 0, 0), (40, 40, 20), (0, 0, 0)]   # red, red, (.4,.4,.2), black
    img[1] = [(1, 2, 2), (100, 100, 100), (0, 51, 204), (200, 100, 100)]
    h = chromaticity_histogram(img, bins=5)
    assert h.shape == (125,) and h.sum() == pytest.approx(1.0)

    def at(r, g, b):
        return h[(r * 5 + g) * 5 + b]
    assert at(4, 0, 0) == pytest.approx(2 / 8)                  # a pure primary: last bin
    assert at(2, 2, 1) == pytest.approx(1 / 8)                  # 0.4 exactly: bin 2
    assert at(1, 1, 1) == pytest.approx(2 / 8)                  # black counts as grey
    assert at(1, 2, 2) == pytest.approx(1 / 8)                  # (.2, .4, .4)
    assert at(0, 1, 4) == pytest.approx(1 / 8)                  # (0, .2, .8)
    assert at(2, 1, 1) == pytest.approx(1 / 8)                  # (.5, .25, .25)
    # brightness is gone: an image and the same at twice its values bin alike
    half = img // 2
    assert np.array_equal(chromaticity_histogram(half),
                          chromaticity_histogram(half * 2))
    # a view bins as its contiguous copy does
    big = np.tile(img, (300, 200, 1))                            # several bands of rows
    view = big[:, ::3]
    assert np.array_equal(chromaticity_histogram(view),
                          chromaticity_histogram(np.ascontiguousarray(view)))


def test_chromaticity_histogram_is_not_the_rgb_histogram_and_checks_its_input():
    img = wh.panoramas()[0][0]
    assert not np.allclose(rgb_histogram_3d(img), chromaticity_histogram(img))
    assert chromaticity_histogram(img, 3).shape == (27,)
    for bins in (0, 65, 2.0, True):
        with pytest.raises(InputError, match='bins must be'):
            chromaticity_histogram(img, bins)
    with pytest.raises(InputError, match='dtype uint8'):
        chromaticity_histogram(img.astype(np.float32))


def test_chroma_kind_is_its_own_kind():
    s = FingerprintSpace('rgb_chroma_5x5x5')
    assert chroma_kind(5) == s.kind == 'rgb_chroma_5x5x5' and chroma_kind(3) == 'rgb_chroma_3x3x3'
    assert s.dim == 125 and s.parts == ('rgb_chroma_5x5x5',)
    assert FingerprintSpace('rgb_chroma_05x05x05').kind == 'rgb_chroma_5x5x5'
    assert FingerprintSpace('rgb_chroma_3x3x3').dim == 27
    # same length as the RGB histogram, another kind and another scale
    c = FingerprintSpace(histogram_kind(5))
    assert s != c and s.scale == pytest.approx(0.022) and s.scale < c.scale / 5
    for bad in ('rgb_chroma_5x4x5', 'rgb_chroma_0x0x0', 'rgb_chroma_65x65x65',
                'rgb_chroma_5', 'rgb_chroma_5x5x5+rgb_chroma_05x5x5'):
        with pytest.raises(InputError):
            FingerprintSpace(bad)
    with pytest.raises(InputError, match='need rgb_chroma_NxNxN'):
        FingerprintSpace('rgb_chroma_5x5x4')
    with pytest.raises(InputError, match="'rgb_chroma_NxNxN'"):
        FingerprintSpace('laser')


def test_chroma_distance_is_total_variation_and_validates_as_a_histogram():
    s = FingerprintSpace('rgb_chroma_5x5x5')
    h1, h2 = np.zeros(125), np.zeros(125)
    h1[0] = 1
    h2[[0, 7]] = 0.5
    assert s.distance(h1, h2) == pytest.approx(0.5)
    assert s.distance(h1, h1) == 0.0
    with pytest.raises(InputError, match='the bins sum to 2'):
        s.validate(2 * h1)


def test_fused_chroma_kind():
    f = FingerprintSpace.from_kind_label('sonar_radius+rgb_chroma_5x5x5')
    assert f.dim == 126 and f.parts == ('sonar_radius', 'rgb_chroma_5x5x5')
    assert f.slices() == {'sonar_radius': slice(0, 1), 'rgb_chroma_5x5x5': slice(1, 126)}
    assert f.kind == fingerprints.FUSED_CHROMA_KIND and f.scale == 1.0
    assert f != FingerprintSpace('sonar_radius+rgb_hist_5x5x5')
    h1, h2 = np.zeros(125), np.zeros(125)
    h1[0] = 1
    h2[[0, 1]] = 0.5
    a, e = np.concatenate([[1.0], h1]), np.concatenate([[1.0], h2])
    # the colour part in units of the chromaticity histogram's own spread
    assert f.distance(a, e) == pytest.approx(0.5 * 0.5 / 0.022)


@pytest.mark.parametrize('kind', ['rgb_hist_5x5x5', 'rgb_chroma_5x5x5'])
def test_histogram_scale_is_the_mean_within_place_distance_of_the_database(kind):
    # the module's comment: the mean distance of two recordings of one place (the mean
    # over the places of their pairs' mean), rounded
    space = FingerprintSpace(kind)
    means = []
    for rows in wh.database(kind).values():
        d = space.pairwise(rows)
        means.append(d[np.triu_indices(len(rows), 1)].mean())
    assert np.mean(means) == pytest.approx(space.scale, abs=0.0015)


def test_channel_histogram():
    img = np.zeros((10, 20, 3), np.uint8)
    img[..., 0] = 200
    h = channel_histogram(img, compensate=False)
    assert h.shape == (768,) and h.sum() == pytest.approx(1.0)
    assert h[200] == pytest.approx(1 / 3) and h[256] == pytest.approx(1 / 3)
    assert h[512] == pytest.approx(1 / 3)
    # 3D histograms see the RGB combinations; per-channel histograms do not
    a = np.zeros((2, 2, 3), np.uint8)
    a[0] = (200, 200, 0)
    a[1] = (0, 0, 200)
    b = np.zeros((2, 2, 3), np.uint8)
    b[0] = (200, 0, 200)
    b[1] = (0, 200, 0)
    c3 = FingerprintSpace('rgb_hist_5x5x5')
    c1 = FingerprintSpace('rgb_channels_3x256')
    assert c1.distance(channel_histogram(a, compensate=False),
                       channel_histogram(b, compensate=False)) == 0.0      # same marginals
    assert c3.distance(rgb_histogram_3d(a, compensate=False),
                       rgb_histogram_3d(b, compensate=False)) == pytest.approx(1.0)


def test_kinds_have_one_spelling_and_absurd_labels_are_input_errors():
    assert FingerprintSpace(' sonar_radius').kind == 'sonar_radius'
    assert FingerprintSpace('rgb_hist_05x05x05').kind == 'rgb_hist_5x5x5'
    assert FingerprintSpace('sonar_radius + rgb_channels_3x0256').kind == \
        'sonar_radius+rgb_channels_3x256'
    with pytest.raises(InputError, match='repeated part'):
        FingerprintSpace('rgb_hist_5x5x5+rgb_hist_05x5x5')
    huge = 'rgb_hist_' + 'x'.join(['9' * 5000] * 3)      # int() refuses 5000 digits
    with pytest.raises(InputError, match='unknown fingerprint kind') as err:
        FingerprintSpace(huge)
    assert len(str(err.value)) < 300                       # the label is shortened


@pytest.mark.parametrize('kind, x, words', [
    ('sonar_radius', [-3.0], 'a free-disc radius must be in (0, 100] m, got -3'),
    ('sonar_radius', [0.0], 'got 0'),
    ('sonar_radius', [3e38], 'got 3e+38'),
    ('rgb_hist_5x5x5', [100 / 125] * 125, 'the bins sum to 100'),
    ('rgb_hist_5x5x5', [-1.0] + [2 / 124] * 124, 'a histogram bin is negative'),
    ('sonar_radius+rgb_hist_5x5x5', [1.2] + [0.0] * 125, 'the bins sum to 0'),
])
def test_validate_refuses_values_a_kind_cannot_have(kind, x, words):
    space = FingerprintSpace(kind)
    with pytest.raises(InputError, match=re.escape(words)):
        space.validate(x)
    with pytest.raises(InputError):             # in a history too
        space.validate([x, x])


@pytest.mark.parametrize('total, ok', [(1 + 5e-4, True), (1 - 5e-4, True),
                                        (1.01, False), (0.99, False)])
def test_validate_takes_histograms_summing_to_1_within_the_tolerance(total, ok):
    assert HIST_SUM_TOLERANCE == 1e-3
    h = np.full(125, total / 125)
    space = FingerprintSpace('rgb_hist_5x5x5')
    if ok:
        assert np.array_equal(space.validate(h), h)
    else:
        with pytest.raises(InputError, match='the bins sum to'):
            space.validate(h)


def test_validate_accepts_float32_rounded_histograms():
    h = np.random.default_rng(0).dirichlet(np.ones(125)).astype(np.float32)
    out = FingerprintSpace('rgb_hist_5x5x5').validate(h)
    assert out.dtype == np.float64 and np.array_equal(out, h.astype(np.float64))


@pytest.mark.parametrize('kw, words', [
    ({'strength': '1'}, 'strength must be a number'),   # were TypeErrors
    ({'sigma': '1'}, 'sigma must be a number'),
    ({'dark': None}, 'dark must be a number'),
    ({'bright': '0.6'}, 'bright must be a number'),
])
def test_exposure_compensation_parameters_must_be_numbers(kw, words):
    with pytest.raises(InputError, match=words):
        exposure_compensation(np.zeros((8, 8, 3), np.uint8), **kw)
    img = np.full((8, 8, 3), 20, np.uint8)   # numpy numbers are numbers
    assert np.array_equal(exposure_compensation(img, strength=np.float32(0.5), sigma=np.int64(2)),
                          exposure_compensation(img, strength=0.5, sigma=2.0))


@pytest.mark.parametrize('weights, words', [
    ({'sonar_radius': 'a'}, 'weight of sonar_radius must be a number'),   # ValueError
    ({'sonar_radius': None, 'rgb_hist_5x5x5': 1}, 'weight of sonar_radius'),   # TypeError
    (['sonar_radius'], 'weights must be a dict'),                        # AttributeError
    ({1: 1.0, 'x': 1.0}, 'weights name parts not in'),                    # TypeError of sorted
])
def test_bad_weights_are_input_errors(weights, words):
    with pytest.raises(InputError, match=words):
        FingerprintSpace('sonar_radius+rgb_hist_5x5x5', weights)


# --------------------------------------------------------------------- found by mutation testing

def test_exposure_compensation_of_a_uniform_grey_follows_the_curves_by_hand():
    # uniform image: the surround is the grey level s itself; with a = 0.25 the
    # brightening curve is f(x) = 1.25 x / (x + 0.25), blended in with k = (0.4 - s) / 0.4,
    # the darkening curve 1 - f(1 - x) with k = (s - 0.6) / 0.4
    def expected(s):
        if s < 0.4:
            k, curve = (0.4 - s) / 0.4, 1.25 * s / (s + 0.25)
        elif s > 0.6:
            k, curve = (s - 0.6) / 0.4, 1 - 1.25 * (1 - s) / (1 - s + 0.25)
        else:
            k, curve = 0.0, s
        return round(255 * (s + k * (curve - s)))
    for level in (51, 102, 128, 153, 204):          # s = 0.2, 0.4, ~0.5, 0.6, 0.8
        img = np.full((8, 8, 3), level, np.uint8)
        out = exposure_compensation(img)
        assert abs(int(out[4, 4, 0]) - expected(level / 255)) <= 1, level
    assert int(exposure_compensation(np.full((8, 8, 3), 51, np.uint8))[4, 4, 0]) == 96
    assert int(exposure_compensation(np.full((8, 8, 3), 204, np.uint8))[4, 4, 0]) == 159


def test_exposure_compensation_wrap_joins_the_two_ends_of_a_panorama():
    # dark, grey and bright bands: with wrap-around the dark left edge sees the bright
    # right edge as its surround, so rolling the panorama commutes with the compensation
    img = _bands(width=32, height=16)
    for shift in (5, 40, 70):
        a = np.roll(exposure_compensation(img, wrap=True), shift, axis=1)
        b = exposure_compensation(np.roll(img, shift, axis=1), wrap=True)
        assert np.abs(a.astype(int) - b.astype(int)).max() <= 1


def test_a_fused_kind_has_scale_one_and_a_single_kind_its_own():
    assert FingerprintSpace('sonar_radius+rgb_hist_5x5x5').scale == 1.0
    assert FingerprintSpace('rgb_hist_5x5x5+rgb_channels_3x256').scale == 1.0
    s, c = FingerprintSpace('sonar_radius'), FingerprintSpace('rgb_hist_5x5x5')
    assert 0 < s.scale < 1 and 0 < c.scale < 1 and s.scale != c.scale


def test_spaces_with_different_weights_are_not_equal():
    kind = 'sonar_radius+rgb_hist_5x5x5'
    a = FingerprintSpace(kind)
    b = FingerprintSpace(kind, weights={'sonar_radius': 0.9, 'rgb_hist_5x5x5': 0.1})
    assert a != b and a == FingerprintSpace(kind) and b == FingerprintSpace(kind, b.weights)


def test_a_histogram_kind_needs_three_equal_bin_counts():
    for bad in ('rgb_hist_5x5x4', 'rgb_hist_4x5x5', 'rgb_hist_5x4x5'):
        with pytest.raises(InputError, match='need rgb_hist_NxNxN'):
            FingerprintSpace(bad)


def test_the_3d_histogram_kinds_are_the_rgb_and_chromaticity_cubes():
    assert [is_3d_histogram_kind(p) for p in FingerprintSpace(
        'sonar_radius+rgb_chroma_4x4x4').parts] == [False, True]
    for kind in (histogram_kind(1), histogram_kind(64), chroma_kind(5), 'rgb_hist_05x05x05'):
        assert is_3d_histogram_kind(kind), kind
    for kind in ('sonar_radius', 'rgb_channels_3x256', 'rgb_hist_5x5', 'rgb_hist_',
                 'rgb_chroma_5x5x5+', 'x_rgb_hist_5x5x5', 'sonar_radius+rgb_hist_5x5x5'):
        assert not is_3d_histogram_kind(kind), kind


def test_exposure_compensation_takes_dark_equal_to_bright():
    img = _bands()
    out = exposure_compensation(img, dark=0.5, bright=0.5)     # 0 < dark <= bright < 1
    assert out.shape == img.shape
    with pytest.raises(InputError, match='need 0 < dark <= bright < 1'):
        exposure_compensation(img, dark=0.6, bright=0.5)


def test_a_negative_part_weight_is_refused_even_beside_a_positive_one():
    with pytest.raises(InputError, match='weights must be finite, >= 0'):
        FingerprintSpace('sonar_radius+rgb_hist_5x5x5',
                         weights={'sonar_radius': -1.0, 'rgb_hist_5x5x5': 1.0})
