"""Key-point refinement (dissertation §3.3.3): move each follower key-point so that the 32 × 32
patch around it is structurally most similar to the leader's patch around its pair.

    p_f* = argmin_p 1 − SSIM(φ_leader(p_l⁰), φ_follower(p))   s.t. ‖p − p_f⁰‖∞ < 32

solved by gradient descent `p ← p − η ∇L` with η = 0.003 and at most 100 iterations, all points
stacked and updated together (one vectorised patch sampling + SSIM gradient per iteration). The
gradient is analytic: dSSIM/dpatch (Avanaki 2009, see `ssim.ssim_and_grad`) chained with the
follower image's gradient sampled at the patch pixels (bilinear sampling, so positions are
sub-pixel).

Scale of the objective: with the SSIM *mean* over a patch the gradient w.r.t. the position is
≈ 0.1–1 / px, so η = 0.003 would move a point ≈ 0.001 px per step — no refinement at all. The loss
here is therefore the SSIM map *summed* over the 25 × 25 windows of a patch (averaged over R, G, B),
for which η = 0.003 gives steps of a fraction of a pixel; steps are additionally clipped to
`max_step` pixels (a trust region against steep texture) and each point keeps the best position it
visited, so the loss never increases; a point stops early once it has converged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.systems.relative_pose.ssim import FixedSSIM

__all__ = ["sample_patches", "refine_keypoints", "RefineResult", "PATCH", "ETA", "MAX_ITERS", "RADIUS"]

PATCH = 32
ETA = 0.003
MAX_ITERS = 100
RADIUS = 32.0


def _as_float(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img, np.float64)
    return img[..., None] if img.ndim == 2 else img


def _bilinear(img: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """`img (H, W, C)` sampled at float coordinates `xs, ys (...)` → `(..., C)` (edges clamped)."""
    h, w = img.shape[:2]
    xs = np.clip(xs, 0, w - 1.000001)
    ys = np.clip(ys, 0, h - 1.000001)
    x0, y0 = np.floor(xs).astype(np.intp), np.floor(ys).astype(np.intp)
    fx, fy = (xs - x0)[..., None], (ys - y0)[..., None]
    a, b = img[y0, x0], img[y0, x0 + 1]
    c, d = img[y0 + 1, x0], img[y0 + 1, x0 + 1]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def _remap(chunks: list[np.ndarray], xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Bilinear sampling of float32 images (each ≤ 4 channels) with cv2.remap → `(K, s, s, ΣC)`."""
    import cv2

    k, a, b = xs.shape
    mx = np.ascontiguousarray(xs.reshape(k * a, b), np.float32)
    my = np.ascontiguousarray(ys.reshape(k * a, b), np.float32)
    parts = [
        cv2.remap(c, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(k, a, b, -1) for c in chunks
    ]
    return np.concatenate(parts, axis=3)


def _grid(points: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    off = np.arange(size, dtype=np.float64) - (size - 1) / 2.0
    xs = points[:, 0, None, None] + off[None, None, :]
    ys = points[:, 1, None, None] + off[None, :, None]
    return np.broadcast_to(xs, (len(points), size, size)), np.broadcast_to(ys, (len(points), size, size))


def sample_patches(img: np.ndarray, points: np.ndarray, size: int = PATCH) -> np.ndarray:
    """`(K, C, size, size)` patches centred (sub-pixel) on `points (K, 2)` of `img (H, W[, C])`."""
    xs, ys = _grid(np.asarray(points, np.float64).reshape(-1, 2), size)
    return np.moveaxis(_bilinear(_as_float(img), xs, ys), -1, 1)


@dataclass
class RefineResult:
    points: np.ndarray  # (K, 2) refined follower points
    loss_before: np.ndarray  # (K,) 1 - SSIM (mean over windows) at the initial points
    loss_after: np.ndarray  # (K,) same at the refined points
    iterations: int


def _loss_grad(
    ref: FixedSSIM, idx: np.ndarray, stack: list[np.ndarray], c: int, p: np.ndarray, size: int, win: int
) -> tuple[np.ndarray, np.ndarray]:
    """Loss (1 − mean SSIM) and dL/dp of points `p (K, 2)`; `stack` = image ‖ d/dx ‖ d/dy channels."""
    xs, ys = _grid(p, size)
    smp = np.moveaxis(_remap(stack, xs, ys), -1, 1).astype(np.float64)  # (K, 3C, s, s)
    yf, gx, gy = smp[:, :c], smp[:, c : 2 * c], smp[:, 2 * c :]
    s_sum, g = ref.sum_and_grad(yf, idx)  # (K, C), (K, C, s, s)
    # L = 1 - mean_c sum_windows SSIM  →  dL/dp = -(1/C) Σ_c Σ_pixels g · ∇I
    dp = -np.stack([(g * gx).sum(axis=(1, 2, 3)), (g * gy).sum(axis=(1, 2, 3))], axis=1) / c
    n_win = (size - win + 1) ** 2
    return 1.0 - s_sum.mean(axis=1) / n_win, dp


def refine_keypoints(
    img_l: np.ndarray,
    pts_l: np.ndarray,
    img_f: np.ndarray,
    pts_f: np.ndarray,
    eta: float = ETA,
    max_iters: int = MAX_ITERS,
    radius: float = RADIUS,
    size: int = PATCH,
    win: int = 8,
    max_step: float = 1.0,
    tol: float = 0.01,
    patience: int = 5,
    min_delta: float = 2e-4,
    directions: np.ndarray | None = None,
    scan: float = 0.0,
    scan_step: float = 0.5,
    coarse_radius: float = 0.0,
    coarse_step: float = 2.0,
) -> RefineResult:
    """Refine follower points `pts_f (K, 2)` against fixed leader points `pts_l (K, 2)`.

    Args:
        img_l, img_f: `(H, W, 3) uint8 RGB` (or `(H, W)`) leader and follower images.
        eta: learning rate; `max_iters`: iteration cap; `radius`: ‖p − p⁰‖∞ bound (strict).
        max_step: per-iteration step cap in pixels.
        tol, patience, min_delta: a point stops once its step is under `tol` px or its best loss
            has not dropped by `min_delta` for `patience` iterations (the others keep going; all
            stop at `max_iters`).
        directions: optional `(K, 2)` unit vectors: each point then moves only along its line
            (the leader's stereo pair: the epipolar line of the left point), the gradient being
            projected onto it; `scan` > 0 first evaluates the loss at offsets in
            `[-scan, scan]` (step `scan_step`) along the line and starts from the best one.
        coarse_radius, coarse_step: coarse-to-fine (free 2D points): the loss is first evaluated on
            a grid of offsets `[-r, r]²` (step `coarse_step`, all points at once per offset) and
            gradient descent starts from each point's best grid position — for displacements beyond
            the basin of the 8 × 8-window SSIM gradient (≈ 2–3 px).
    """
    p0 = np.asarray(pts_f, np.float64).reshape(-1, 2)
    if len(p0) == 0:
        z = np.zeros(0)
        return RefineResult(p0.copy(), z, z, 0)
    f = _as_float(img_f)
    c = f.shape[2]
    gy, gx = np.gradient(f, axis=(0, 1))
    stack = [np.ascontiguousarray(a, np.float32) for a in (f, gx, gy)]
    ref = FixedSSIM(sample_patches(_as_float(img_l), pts_l, size), win=win)
    lim = radius - 1e-6  # strict bound ‖p − p⁰‖∞ < radius
    p = p0.copy()
    active = np.arange(len(p))
    dirs = None
    if directions is not None:
        dirs = np.asarray(directions, np.float64).reshape(-1, 2)
        dirs = dirs / np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-12)
        if scan > 0:
            best_o, best_l = np.zeros(len(p)), np.full(len(p), np.inf)
            for o in np.arange(-scan, scan + 1e-9, scan_step):
                lo, _ = _loss_grad(ref, active, stack, c, p0 + o * dirs, size, win)
                upd = lo < best_l
                best_o[upd], best_l[upd] = o, lo[upd]
            p = p0 + best_o[:, None] * dirs
    elif coarse_radius > 0:
        offs = np.arange(-coarse_radius, coarse_radius + 1e-9, coarse_step)
        best_o, best_l = np.zeros((len(p), 2)), np.full(len(p), np.inf)
        for ox in offs:
            for oy in offs:
                o = np.array([ox, oy])
                if np.abs(o).max() >= lim:
                    continue
                lo, _ = _loss_grad(ref, active, stack, c, p0 + o, size, win)
                upd = lo < best_l
                best_o[upd], best_l[upd] = o, lo[upd]
        p = p0 + best_o
    loss, dp = _loss_grad(ref, active, stack, c, p, size, win)
    moved = (dirs is not None and scan > 0) or coarse_radius > 0
    loss0, _ = _loss_grad(ref, active, stack, c, p0, size, win) if moved else (loss.copy(), None)
    best_p, best_loss = p.copy(), loss.copy()
    stale = np.zeros(len(p), int)
    it = 0
    for it in range(1, max_iters + 1):  # noqa: B007 - `it` is returned: the iterations run
        if dirs is not None:
            da = dirs[active]
            dp = (dp * da).sum(1, keepdims=True) * da
        step = eta * dp
        norm = np.abs(step).max(axis=1, keepdims=True)
        step = np.where(norm > max_step, step * (max_step / np.maximum(norm, 1e-12)), step)
        p[active] = np.clip(p[active] - step, p0[active] - lim, p0[active] + lim)
        loss, dp = _loss_grad(ref, active, stack, c, p[active], size, win)
        better = loss < best_loss[active]
        gain = np.where(better, best_loss[active] - loss, 0.0)
        idx = active[better]
        best_p[idx], best_loss[idx] = p[idx], loss[better]
        stale[active] = np.where(gain >= min_delta, 0, stale[active] + 1)
        keep = (np.abs(step).max(axis=1) >= tol) & (stale[active] < patience)
        active, dp = active[keep], dp[keep]
        if len(active) == 0:
            break
    return RefineResult(best_p.astype(np.float64), loss0, best_loss, it)
