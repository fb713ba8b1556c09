"""Tests of fingerprint kinds, distances and image processing (topomap_ros.core.fingerprints)."""

import numpy as np
import pytest

from topomap_ros.core.errors import InputError
from topomap_ros.core.fingerprints import (
    FingerprintSpace, channel_histogram, exposure_compensation, rgb_histogram_3d,
)


# --------------------------------------------------------------------- spaces

def test_sonar_space():
    s = FingerprintSpace('sonar_radius')
    assert s.kind == 'sonar_radius' and s.dim == 1 and s.parts == ('sonar_radius',)
    assert 0.05 <= s.scale <= 0.2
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
