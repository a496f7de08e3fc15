"""SSIM (uniform window) against skimage and a brute-force reference; exact gradient."""

import numpy as np
import pytest
from skimage.metrics import structural_similarity

from app.systems.relative_pose.ssim import box_sum, box_sum_adjoint, ssim, ssim_and_grad, ssim_rgb


def _brute(x, y, win, k1=0.01, k2=0.03, L=255.0):
    """Textbook SSIM over every full window (sample covariance, as skimage)."""
    c1, c2 = (k1 * L) ** 2, (k2 * L) ** 2
    vals = []
    for i in range(x.shape[0] - win + 1):
        for j in range(x.shape[1] - win + 1):
            a, b = x[i : i + win, j : j + win].ravel(), y[i : i + win, j : j + win].ravel()
            ma, mb = a.mean(), b.mean()
            va, vb = a.var(ddof=1), b.var(ddof=1)
            cov = ((a - ma) * (b - mb)).sum() / (a.size - 1)
            vals.append((2 * ma * mb + c1) * (2 * cov + c2) / ((ma**2 + mb**2 + c1) * (va + vb + c2)))
    return float(np.mean(vals))


@pytest.fixture()
def pair():
    rng = np.random.default_rng(0)
    x = rng.integers(0, 256, (30, 26, 3)).astype(np.float64)
    y = np.clip(0.7 * x + rng.normal(0, 25, x.shape) + 20, 0, 255)
    return x, y


def test_matches_skimage_per_channel_odd_window(pair):
    x, y = pair
    ref = np.mean(
        [structural_similarity(x[..., c], y[..., c], win_size=7, data_range=255, K1=0.01, K2=0.03) for c in range(3)]
    )
    assert ssim_rgb(x, y, win=7) == pytest.approx(ref, abs=1e-10)
    # skimage's own channel handling gives the same channel mean
    assert ssim_rgb(x, y, win=7) == pytest.approx(
        structural_similarity(x, y, win_size=7, data_range=255, channel_axis=2), abs=1e-10
    )


def test_even_8x8_window_matches_brute_force(pair):
    x, y = pair
    with pytest.raises(ValueError):  # skimage refuses even windows: our reference is the loop
        structural_similarity(x[..., 0], y[..., 0], win_size=8, data_range=255)
    for c in range(3):
        assert ssim(x[..., c], y[..., c], win=8) == pytest.approx(_brute(x[..., c], y[..., c], 8), abs=1e-10)
    assert ssim_rgb(x, x, win=8) == pytest.approx(1.0)


def test_box_sum_adjoint_is_the_transpose():
    rng = np.random.default_rng(1)
    a, m = rng.random((12, 10)), rng.random((5, 3))
    assert np.sum(box_sum(a, 8) * m) == pytest.approx(np.sum(a * box_sum_adjoint(m, 8)))


@pytest.mark.parametrize("reduce", ["mean", "sum"])
def test_gradient_matches_finite_differences(pair, reduce):
    x, y = pair[0][:16, :16, 0], pair[1][:16, :16, 0]
    s, g = ssim_and_grad(x, y, win=8, reduce=reduce)
    rng = np.random.default_rng(2)
    for _ in range(5):
        i, j = rng.integers(0, 16, 2)
        e = np.zeros_like(y)
        e[i, j] = 1e-3
        num = (ssim_and_grad(x, y + e, reduce=reduce)[0] - ssim_and_grad(x, y - e, reduce=reduce)[0]) / 2e-3
        assert g[i, j] == pytest.approx(num, rel=1e-5, abs=1e-10)


def test_fixed_reference_ssim_equals_the_general_one(pair):
    from app.systems.relative_pose.ssim import FixedSSIM

    x = np.moveaxis(pair[0][:16, :16], -1, 0)[None].repeat(3, 0)
    y = np.moveaxis(pair[1][:16, :16], -1, 0)[None].repeat(3, 0) + np.arange(3)[:, None, None, None]
    s, g = ssim_and_grad(x, y, reduce="sum")
    s2, g2 = FixedSSIM(x).sum_and_grad(y[[0, 2]], np.array([0, 2]))
    assert np.allclose(s2, s[[0, 2]], rtol=1e-12) and np.allclose(g2, g[[0, 2]], rtol=1e-12)
