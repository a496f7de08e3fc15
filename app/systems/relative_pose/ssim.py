"""SSIM with uniform (box) windows and its exact gradient with respect to the second image.

`ssim_map` follows Wang et al. (2004) eq. (13) with `C1 = (k1 L)^2`, `C2 = (k2 L)^2` over every
*fully contained* `win × win` window (no padding), which is what `skimage.metrics.
structural_similarity` computes for odd windows (it crops `(win-1)//2` border pixels); even windows
(the dissertation's 8 × 8) are supported here and checked in the tests against a brute-force loop.
Variances use the sample normalisation `N/(N-1)` by default, as skimage does.

The gradient (Avanaki 2009, "Exact global histogram specification optimized for structural
similarity"; Otero & Delbracio 2014) is evaluated with box sums and their adjoint, so it costs a few
cumulative sums per channel.
"""

from __future__ import annotations

import numpy as np

__all__ = ["box_sum", "box_sum_adjoint", "ssim", "ssim_map", "ssim_rgb", "ssim_and_grad"]


def box_sum(a: np.ndarray, win: int) -> np.ndarray:
    """Sums over every `win × win` window fully inside the last two axes of `a`.

    Args:
        a: `(..., H, W)` float array, `H, W >= win`.
    Returns:
        `(..., H - win + 1, W - win + 1)` float64.
    """
    a = np.asarray(a, np.float64)
    h, w = a.shape[-2:]
    c = np.zeros(a.shape[:-2] + (h + 1, w + 1))  # summed-area table with a zero first row / column
    inner = c[..., 1:, 1:]
    np.cumsum(a, axis=-1, out=inner)
    np.cumsum(inner, axis=-2, out=inner)
    return _corners(c, win)


def _corners(c: np.ndarray, win: int) -> np.ndarray:
    return c[..., win:, win:] - c[..., :-win, win:] - c[..., win:, :-win] + c[..., :-win, :-win]


def box_sum_adjoint(m: np.ndarray, win: int) -> np.ndarray:
    """Adjoint of :func:`box_sum`: pixel `j` receives the sum of `m` over the windows containing it
    (the box sum of `m` zero-padded by `win − 1` on every side, in one summed-area table)."""
    m = np.asarray(m, np.float64)
    h, w = m.shape[-2:]
    p = win - 1
    c = np.zeros(m.shape[:-2] + (h + 2 * p + 1, w + 2 * p + 1))
    c[..., 1 + p : 1 + p + h, 1 + p : 1 + p + w] = m
    inner = c[..., 1:, 1:]
    np.cumsum(inner, axis=-1, out=inner)
    np.cumsum(inner, axis=-2, out=inner)
    return _corners(c, win)


def _stats(x: np.ndarray, y: np.ndarray, win: int, sample: bool):
    n = win * win
    cn = n / (n - 1) if sample else 1.0
    mx, my, sxx, syy, sxy = box_sum(np.stack([x, y, x * x, y * y, x * y]), win) / n  # one table for all five
    vx = cn * (sxx - mx * mx)
    vy = cn * (syy - my * my)
    vxy = cn * (sxy - mx * my)
    return mx, my, vx, vy, vxy, cn


def _check(x: np.ndarray, y: np.ndarray, win: int) -> None:
    if x.shape != y.shape:
        raise ValueError(f"SSIM needs equal shapes, got {x.shape} and {y.shape}")
    if x.shape[-1] < win or x.shape[-2] < win:
        raise ValueError(f"SSIM window {win} larger than the patch {x.shape[-2:]}")


def ssim_map(
    x: np.ndarray,
    y: np.ndarray,
    win: int = 8,
    k1: float = 0.01,
    k2: float = 0.03,
    data_range: float = 255.0,
    sample_covariance: bool = True,
) -> np.ndarray:
    """Per-window SSIM of two `(..., H, W)` single-channel arrays → `(..., H-win+1, W-win+1)`."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    _check(x, y, win)
    c1, c2 = (k1 * data_range) ** 2, (k2 * data_range) ** 2
    mx, my, vx, vy, vxy, _ = _stats(x, y, win, sample_covariance)
    return ((2 * mx * my + c1) * (2 * vxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))


def ssim(x: np.ndarray, y: np.ndarray, **kw) -> float:
    """Mean SSIM of two single-channel patches (see :func:`ssim_map` for the keywords)."""
    return float(ssim_map(x, y, **kw).mean())


def ssim_rgb(x: np.ndarray, y: np.ndarray, **kw) -> float:
    """SSIM of two `(H, W, 3)` patches: evaluated per channel (R, G, B) and averaged."""
    x, y = np.asarray(x), np.asarray(y)
    if x.ndim == 2:
        return ssim(x, y, **kw)
    return float(ssim_map(np.moveaxis(x, -1, 0), np.moveaxis(y, -1, 0), **kw).mean())


def ssim_and_grad(
    x: np.ndarray,
    y: np.ndarray,
    win: int = 8,
    k1: float = 0.01,
    k2: float = 0.03,
    data_range: float = 255.0,
    sample_covariance: bool = True,
    reduce: str = "mean",
) -> tuple[np.ndarray, np.ndarray]:
    """SSIM of `x` and `y` over the last two axes and its gradient with respect to `y`.

    Args:
        x, y: `(..., H, W)` float arrays (leading axes are independent patches/channels).
        reduce: `"mean"` (mean SSIM per patch) or `"sum"` (sum of the SSIM map per patch).
    Returns:
        `(score (...,), dscore/dy (..., H, W))`.
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    _check(x, y, win)
    n = win * win
    c1, c2 = (k1 * data_range) ** 2, (k2 * data_range) ** 2
    mx, my, vx, vy, vxy, cn = _stats(x, y, win, sample_covariance)
    a1, b1 = 2 * mx * my + c1, 2 * vxy + c2
    a2, b2 = mx * mx + my * my + c1, vx + vy + c2
    s = (a1 * b1) / (a2 * b2)
    # dS/dmu_y, dS/dvar_y, dS/dcov_xy per window
    d_my = s * (2 * mx / a1 - 2 * my / a2)
    d_vy = -s / b2
    d_vxy = s * 2 / b1
    # chain rule: dmu_y/dy_j = 1/n, dvar_y/dy_j = cn 2 (y_j - mu_y)/n, dcov/dy_j = cn (x_j - mu_x)/n
    const = d_my - 2 * cn * d_vy * my - cn * d_vxy * mx
    a_c, a_vy, a_vxy = box_sum_adjoint(np.stack([const, d_vy, d_vxy]), win)
    g = (a_c + 2 * cn * y * a_vy + cn * x * a_vxy) / n
    m = s.shape[-1] * s.shape[-2]
    if reduce == "mean":
        return s.mean(axis=(-1, -2)), g / m
    if reduce == "sum":
        return s.sum(axis=(-1, -2)), g
    raise ValueError("reduce must be 'mean' or 'sum'")


class FixedSSIM:
    """SSIM against fixed reference patches `x (K, C, H, W)`, with their statistics cached.

    `sum_and_grad(y, idx)` returns, for the reference patches `x[idx]` and moving patches `y`, the
    SSIM map summed per channel `(k, C)` and its gradient w.r.t. `y` — the same values as
    `ssim_and_grad(x[idx], y, reduce="sum")` with two box sums fewer per call.
    """

    def __init__(
        self,
        x: np.ndarray,
        win: int = 8,
        k1: float = 0.01,
        k2: float = 0.03,
        data_range: float = 255.0,
        sample_covariance: bool = True,
    ) -> None:
        self.x = np.asarray(x, np.float64)
        _check(self.x, self.x, win)
        self.win, n = win, win * win
        self.cn = n / (n - 1) if sample_covariance else 1.0
        self.c1, self.c2 = (k1 * data_range) ** 2, (k2 * data_range) ** 2
        self.mx = box_sum(self.x, win) / n
        self.vx = self.cn * (box_sum(self.x * self.x, win) / n - self.mx**2)

    def sum_and_grad(self, y: np.ndarray, idx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        sl = slice(None) if idx is None else idx
        x, mx, vx = self.x[sl], self.mx[sl], self.vx[sl]
        y = np.asarray(y, np.float64)
        win, n, cn = self.win, self.win * self.win, self.cn
        my, syy, sxy = box_sum(np.stack([y, y * y, x * y]), win) / n
        vy = cn * (syy - my * my)
        vxy = cn * (sxy - mx * my)
        a1, b1 = 2 * mx * my + self.c1, 2 * vxy + self.c2
        a2, b2 = mx * mx + my * my + self.c1, vx + vy + self.c2
        s = (a1 * b1) / (a2 * b2)
        d_my = s * (2 * mx / a1 - 2 * my / a2)
        d_vy = -s / b2
        d_vxy = s * 2 / b1
        a_c, a_vy, a_vxy = box_sum_adjoint(np.stack([d_my - 2 * cn * d_vy * my - cn * d_vxy * mx, d_vy, d_vxy]), win)
        g = (a_c + 2 * cn * y * a_vy + cn * x * a_vxy) / n
        return s.sum(axis=(-1, -2)), g
