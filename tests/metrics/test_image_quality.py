"""PSNR / SSIM / paired_quality against hand values and scikit-image."""

import math

import numpy as np
import pytest
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from app.metrics.image_quality import mse, paired_quality, psnr, resize_image, rgb_to_luma, ssim


def _textured(h=64, w=80, seed=0, color=True):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    base = 128 + 60 * np.sin(xx / 5.0) * np.cos(yy / 7.0)
    shape = (h, w, 3) if color else (h, w)
    noise = rng.normal(0, 15, size=shape)
    img = (base[..., None] if color else base) + noise
    return np.clip(img, 0, 255).astype(np.uint8)


def _sk_ssim(a, b):
    kw = dict(gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=255)
    if a.ndim == 3:
        kw["channel_axis"] = -1
    return structural_similarity(a, b, **kw)


def test_psnr_constant_offset_10_is_28_13_db():
    x = np.full((32, 32, 3), 100, np.uint8)
    y = x + 10
    assert mse(x, y) == pytest.approx(100.0)
    assert psnr(x, y) == pytest.approx(20 * math.log10(255 / 10), abs=1e-12)
    assert psnr(x, y) == pytest.approx(28.1308, abs=1e-4)


def test_psnr_matches_skimage_and_identical_is_inf():
    a, b = _textured(seed=1), _textured(seed=2)
    assert psnr(a, b) == pytest.approx(peak_signal_noise_ratio(a, b, data_range=255), rel=1e-12)
    assert psnr(a, a) == float("inf")


def test_psnr_shape_mismatch_raises():
    with pytest.raises(ValueError):
        psnr(np.zeros((4, 4), np.uint8), np.zeros((4, 5), np.uint8))


@pytest.mark.parametrize("color", [True, False])
def test_ssim_matches_skimage_gaussian(color):
    a = _textured(seed=3, color=color)
    b = np.clip(a.astype(int) + np.random.default_rng(4).normal(0, 20, a.shape), 0, 255).astype(np.uint8)
    assert ssim(a, b) == pytest.approx(_sk_ssim(a, b), abs=1e-3)
    assert ssim(a, b) == pytest.approx(_sk_ssim(a, b), abs=1e-9)  # same definition, exact


def test_ssim_is_mean_of_channel_scores():
    a, b = _textured(seed=5), _textured(seed=6)
    per = [ssim(a[..., c], b[..., c]) for c in range(3)]
    assert ssim(a, b) == pytest.approx(np.mean(per), abs=1e-12)


def test_ssim_identical_is_one_and_range():
    a = _textured(seed=7)
    assert ssim(a, a) == 1.0
    assert -1.0 <= ssim(a, 255 - a) < 0.5


def test_ssim_too_small_raises():
    with pytest.raises(ValueError):
        ssim(np.zeros((8, 8), np.uint8), np.zeros((8, 8), np.uint8))


def test_rgb_to_luma_itu601():
    img = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 200, 30]]], np.uint8)
    lum = rgb_to_luma(img)
    expected = np.array([[0.299 * 255, 0.587 * 255, 0.114 * 255, 0.299 * 10 + 0.587 * 200 + 0.114 * 30]])
    assert lum.dtype == np.uint8 and lum.shape == (1, 4)
    assert np.all(np.abs(lum.astype(float) - expected) <= 0.5 + 1e-9)


def test_rgb_to_luma_equals_pil_grayscale():
    Image = pytest.importorskip("PIL.Image")
    img = _textured(seed=8)
    ref = np.asarray(Image.fromarray(img).convert("L"))
    np.testing.assert_array_equal(rgb_to_luma(img), ref)


def test_paired_quality_psnr_on_luma_ssim_on_rgb():
    ref = _textured(seed=9)
    # a pure chroma change with the same luminance would give inf PSNR on L; use a luma offset of 10
    pred = np.clip(ref.astype(int) + 10, 0, 255).astype(np.uint8)
    q = paired_quality(pred, ref, size=None)
    assert q["psnr"] == pytest.approx(psnr(rgb_to_luma(pred), rgb_to_luma(ref)))
    assert q["ssim"] == pytest.approx(ssim(pred, ref))


def test_paired_quality_resizes_to_256():
    ref = _textured(300, 400, seed=10)
    pred = _textured(300, 400, seed=11)
    q = paired_quality(pred, ref)
    p2, r2 = resize_image(pred, (256, 256)), resize_image(ref, (256, 256))
    assert p2.shape == (256, 256, 3) and p2.dtype == np.uint8
    assert q["ssim"] == pytest.approx(ssim(p2, r2))
    assert q["psnr"] == pytest.approx(psnr(rgb_to_luma(p2), rgb_to_luma(r2)))


def test_paired_quality_identical():
    a = _textured(seed=12)
    q = paired_quality(a, a.copy())
    assert q == {"psnr": float("inf"), "ssim": 1.0}


def test_paired_quality_shape_mismatch_without_resize():
    with pytest.raises(ValueError):
        paired_quality(_textured(32, 32), _textured(32, 40), size=None)
