"""Key-point refinement (§3.3.3): the analytic position gradient against finite differences of
the loss, and the coarse-to-fine start."""

import cv2
import numpy as np
import pytest

from app.systems.relative_pose.refine import PATCH, _loss_grad, refine_keypoints, sample_patches
from app.systems.relative_pose.ssim import FixedSSIM


def _smooth(seed, shape=(160, 200)):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, (*shape, 3)).astype(np.float32), (0, 0), 3.0)
    return (img - img.min()) / (img.max() - img.min()) * 255


def _setup(seed=0):
    L = _smooth(seed)
    F = cv2.warpAffine(
        L, np.float32([[1, 0, 1.7], [0, 1, -1.2]]), L.shape[1::-1], flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT
    )
    f = F.astype(np.float64)
    gy, gx = np.gradient(f, axis=(0, 1))
    stack = [np.ascontiguousarray(a, np.float32) for a in (f, gx, gy)]
    pts = np.array([[60.0, 50.0], [120.5, 90.25], [100.0, 70.0]])
    ref = FixedSSIM(sample_patches(L.astype(np.float64), pts, PATCH))
    return ref, stack, pts


def test_analytic_gradient_matches_finite_differences():
    ref, stack, pts = _setup()
    idx = np.arange(len(pts))
    _, dp = _loss_grad(ref, idx, stack, 3, pts, PATCH, 8)
    n_win = (PATCH - 8 + 1) ** 2
    h = 0.25
    fd = np.zeros_like(pts)
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        lp, _ = _loss_grad(ref, idx, stack, 3, pts + e, PATCH, 8)
        lm, _ = _loss_grad(ref, idx, stack, 3, pts - e, PATCH, 8)
        fd[:, k] = (lp - lm) / (2 * h) * n_win  # dp is d(n_win · loss)/dp (summed SSIM map)
    assert np.abs(fd).max() > 1.0  # a real slope, not a flat spot
    assert dp == pytest.approx(fd, rel=0.08, abs=0.05 * np.abs(fd).max())


def test_coarse_to_fine_recovers_a_large_shift():
    rng = np.random.default_rng(3)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (200, 260, 3)).astype(np.float32), (0, 0), 2.0)
    base = (base - base.min()) / (base.max() - base.min()) * 255
    d = np.array([6.0, -5.0])
    shifted = cv2.warpAffine(
        base,
        np.float32([[1, 0, d[0]], [0, 1, d[1]]]),
        base.shape[1::-1],
        flags=cv2.INTER_CUBIC,
        borderMode=cv2.BORDER_REFLECT,
    )
    L, F = base.astype(np.uint8), shifted.astype(np.uint8)
    pl = np.c_[rng.uniform(60, 200, 8), rng.uniform(60, 140, 8)]
    plain = refine_keypoints(L, pl, F, pl.copy(), max_iters=30)
    c2f = refine_keypoints(L, pl, F, pl.copy(), max_iters=30, coarse_radius=8.0, coarse_step=2.0)
    err_c2f = np.abs(c2f.points - (pl + d)).max(axis=1)
    assert np.all(err_c2f < 0.3)
    assert (c2f.loss_after <= plain.loss_after + 1e-9).all()
