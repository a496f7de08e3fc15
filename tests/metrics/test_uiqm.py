"""UIQM components: hand-computed cases, invariants, and a regression value of the authors' definition."""

import math

import numpy as np
import pytest
from scipy import ndimage

from app.metrics.uiqm import (
    UIQM_COEFFS,
    alpha_trimmed_mean,
    eme,
    sobel_magnitude,
    uicm,
    uiconm,
    uiqm,
    uism,
)


def _synth(seed=0, h=64, w=72):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    r = 60 + 40 * np.sin(xx / 6.0) + rng.normal(0, 12, (h, w))
    g = 120 + 50 * np.cos(yy / 5.0) + rng.normal(0, 12, (h, w))
    b = 150 + 30 * np.sin((xx + yy) / 9.0) + rng.normal(0, 12, (h, w))
    return np.clip(np.stack([r, g, b], -1), 0, 255).astype(np.uint8)


def test_alpha_trimmed_mean_by_hand():
    # K = 10: T_L = ceil(1.0) = 1, T_R = floor(1.0) = 1; authors' indexing sums sorted[2:9] / 8
    x = np.array([7, 3, 10, 1, 5, 9, 2, 8, 6, 4], float)
    assert alpha_trimmed_mean(x) == pytest.approx((3 + 4 + 5 + 6 + 7 + 8 + 9) / 8)
    assert alpha_trimmed_mean(x) == pytest.approx(5.25)
    # no trimming -> sum of sorted[1:] / K (the authors' off-by-one on the low side)
    assert alpha_trimmed_mean(x, 0.0, 0.0) == pytest.approx(54 / 10)


def test_uicm_by_hand_on_tiny_image():
    d = np.arange(1, 11, dtype=float)  # RG = d, YB = 0
    g = np.full(10, 100.0)
    r = g + d
    b = (r + g) / 2
    img = np.stack([r, g, b], -1)[None]  # (1, 10, 3)
    mu = 5.25
    var = np.mean((d - mu) ** 2)
    assert uicm(img) == pytest.approx(-0.0268 * mu + 0.1586 * math.sqrt(var), abs=1e-12)


def test_uicm_gray_image_is_zero():
    gray = np.random.default_rng(1).integers(0, 256, (40, 40), dtype=np.uint8)
    assert uicm(np.repeat(gray[..., None], 3, -1)) == pytest.approx(0.0, abs=1e-12)


def test_uicm_more_colour_variance_is_higher_and_uniform_cast_is_lower():
    rng = np.random.default_rng(2)
    base = np.full((40, 40, 3), 128.0)
    mild = base + rng.normal(0, 5, base.shape)
    strong = base + rng.normal(0, 25, base.shape)
    assert uicm(strong) > uicm(mild)
    cast = mild + np.array([0.0, 30.0, 60.0])  # uniform blue-green cast: mean chroma term only
    assert uicm(cast) < uicm(mild)


def test_sobel_matches_scipy():
    x = np.random.default_rng(3).random((23, 31)) * 255
    ref = np.hypot(ndimage.sobel(x, 0), ndimage.sobel(x, 1))
    ref *= 255.0 / ref.max()
    np.testing.assert_allclose(sobel_magnitude(x), ref, atol=1e-9)
    assert np.all(sobel_magnitude(np.full((12, 12), 7.0)) == 0)  # flat: no 0/0


def test_eme_by_hand():
    block = np.ones((10, 10))
    block[0, 0] = math.e**2  # one block, ln(max/min) = 2, weight 2/1
    assert eme(block) == pytest.approx(4.0)
    two = np.hstack([block, np.zeros((10, 10))])  # second block has min 0 -> contributes 0
    assert eme(two) == pytest.approx(2.0)
    # remainder rows/columns (here 5) are cut off
    assert eme(np.pad(block, ((0, 5), (0, 5)), constant_values=1000.0)) == pytest.approx(4.0)


def test_uiconm_by_hand_single_block():
    img = np.full((10, 10, 3), 100.0)
    img[0, 0, 0] = 50.0
    img[9, 9, 2] = 150.0  # max/min taken over all three channels of the block
    t = (150 - 50) / (150 + 50)
    assert uiconm(img) == pytest.approx(-t * math.log(t))


def test_uism_blurred_is_lower():
    img = _synth(4, 80, 80)
    blurred = np.stack([ndimage.gaussian_filter(img[..., c].astype(float), 2.0) for c in range(3)], -1)
    assert uism(blurred) < uism(img)


def test_uiconm_reduced_contrast_is_lower():
    rng = np.random.default_rng(5)
    noise = rng.uniform(-1, 1, (60, 60, 3))
    hi = 128 + 30 * noise
    lo = 128 + 10 * noise
    assert uiconm(lo) < uiconm(hi)


def test_constant_image_is_finite():
    for value in ([128, 128, 128], [200, 100, 50], [0, 0, 0]):
        img = np.zeros((32, 32, 3), np.uint8) + np.array(value, np.uint8)
        out = uiqm(img)
        assert all(math.isfinite(v) for v in out.values())
        assert out["uism"] == 0.0
    # a flat gray image has no contrast; a flat coloured one has the cross-channel block contrast
    assert uiconm(np.full((32, 32, 3), 128.0)) == 0.0
    t = (200 - 50) / (200 + 50)
    assert uiconm(np.zeros((32, 32, 3)) + [200.0, 100.0, 50.0]) == pytest.approx(-t * math.log(t))


def test_uiqm_is_weighted_sum():
    out = uiqm(_synth(6))
    c_c, c_s, c_m = UIQM_COEFFS
    assert (c_c, c_s, c_m) == (0.0282, 0.2953, 3.5753)
    assert out["uiqm"] == pytest.approx(c_c * out["uicm"] + c_s * out["uism"] + c_m * out["uiconm"])


def test_uiqm_regression_authors_definition():
    # values computed with the FUnIE-GAN authors' uqim_utils.getUIQM (float64 input) on this image
    out = uiqm(_synth(0))
    assert out["uicm"] == pytest.approx(7.218155546727956, rel=1e-9)
    assert out["uism"] == pytest.approx(5.955771935862753, rel=1e-9)
    assert out["uiconm"] == pytest.approx(0.1573854432164193, rel=1e-9)
    assert out["uiqm"] == pytest.approx(2.5249916142096636, rel=1e-9)


def test_uiqm_resize_option():
    img = _synth(7, 200, 300)
    out = uiqm(img, resize=(256, 256))
    assert math.isfinite(out["uiqm"])
    assert out != uiqm(img)


def test_uiqm_rejects_non_rgb():
    with pytest.raises(ValueError):
        uiqm(np.zeros((20, 20), np.uint8))
