"""Key-point refinement recovers a known sub-pixel shift on a textured image."""

import cv2
import numpy as np

from app.systems.relative_pose.refine import refine_keypoints


def _textured(seed=0, shape=(200, 260)):
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (*shape, 3)).astype(np.float32), (0, 0), 2.0)
    return (base - base.min()) / (base.max() - base.min()) * 255


def test_recovers_subpixel_shift():
    base = _textured()
    d = np.array([1.3, -0.7])
    shifted = cv2.warpAffine(
        base,
        np.float32([[1, 0, d[0]], [0, 1, d[1]]]),
        base.shape[1::-1],
        flags=cv2.INTER_CUBIC,
        borderMode=cv2.BORDER_REFLECT,
    )
    L, F = np.clip(base, 0, 255).astype(np.uint8), np.clip(shifted, 0, 255).astype(np.uint8)
    rng = np.random.default_rng(1)
    pl = np.c_[rng.uniform(50, 210, 12), rng.uniform(50, 150, 12)]
    r = refine_keypoints(L, pl, F, pl.copy())
    assert np.abs(r.points - (pl + d)).max() < 0.1
    assert (r.loss_after < r.loss_before).all()
    assert r.iterations <= 100


def test_respects_the_infinity_norm_bound():
    base = _textured(2)
    L = np.clip(base, 0, 255).astype(np.uint8)
    pl = np.array([[130.0, 100.0]])
    r = refine_keypoints(L, pl, L, pl + [3.0, 0.0], radius=1.0)
    assert np.abs(r.points - (pl + [3.0, 0.0])).max() < 1.0
    assert r.points[0, 0] < pl[0, 0] + 3.0  # moved towards the true position
