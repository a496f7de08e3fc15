"""Salient object detection (SOD) metrics, Islam 2021 Appendix "SOD Performance Evaluation".

Inputs
    ``pred``: saliency map ``(H, W)``; ``uint8`` 0..255, float in [0, 1], or bool.
    ``gt``: ground-truth mask ``(H, W)``, binarised here: uint8 ``>= 128``, float ``>= 0.5``,
    bool as is (the authors' tool: ``gt/255 > 0.5``). Shapes must match.

Metrics
    * :func:`mae` -- Eq. (mae): ``mean |s - s_hat|`` with the prediction scaled to [0, 1]
      (uint8 / 255) against the binary gt.
    * :func:`pr_curve` -- the uint8 prediction (floats are mapped with ``round(255*p)``) is
      binarised at every threshold ``t = 0..255`` as ``pred >= t``; ``precision[t] = TP/(TP+FP)``
      (0 when nothing is predicted), ``recall[t] = TP/(TP+FN)`` (0 when gt has no foreground).
      Index = threshold, so ``precision[0]`` is the foreground ratio and ``recall[0] == 1``.
    * :func:`fbeta_curve` / :func:`fbeta_max` -- ``F_beta = (1+b2) P R / (b2 P + R)``, ``b2 = 0.3``;
      0 where ``P = R = 0``; the maximum over the 256 thresholds (and its threshold).
    * :func:`s_measure` -- structure measure of Fan et al. ICCV 2017,
      ``S = alpha*S_o + (1-alpha)*S_r`` (alpha 0.5), following the reference implementation
      (DengPingFan/S-measure, MATLAB): object-aware ``S_o = mu*O_FG + (1-mu)*O_BG`` with
      ``O = 2*x/(x^2 + 1 + sigma_x)`` (``x``, ``sigma_x``: mean and sample std of the prediction on
      the gt foreground, resp. of ``1-pred`` on the background) and ``mu`` the gt foreground ratio;
      region-aware ``S_r``: split at the gt centroid (rounded, 1-based as in MATLAB) into 4 blocks,
      SSIM-like score per block ``4 mu_x mu_y sigma_xy / ((mu_x^2+mu_y^2)(sigma_x^2+sigma_y^2))``
      weighted by block area. Special cases: gt all background -> ``1 - mean(pred)``, gt all
      foreground -> ``mean(pred)``; negative scores are clipped to 0. The prediction is used as a
      continuous map in [0, 1]. (The authors' SOD-Evaluation-Tool-Python binarises the prediction at
      0.5 before MAE and S-measure and has ``4*mu_x*mu_x*sigma_xy`` in its block SSIM; we follow
      Fan et al. Pass a binarised prediction to reproduce the former.)
    * :func:`evaluate_saliency_maps` -- dataset level: mean MAE and S-measure over images,
      the mean PR curve (precision and recall averaged per threshold over images) and the
      ``F_beta^max`` of that mean curve; it also reports ``mean_fbeta_curve_max``, the maximum of
      the per-threshold mean of per-image F curves (what the authors' ``get_SOD_scores.py`` prints).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

__all__ = [
    "binarize_gt",
    "to_unit",
    "to_uint8",
    "mae",
    "pr_curve",
    "fbeta_from_pr",
    "fbeta_curve",
    "fbeta_max",
    "s_measure",
    "evaluate_saliency_maps",
]

_EPS = np.finfo(np.float64).eps


def binarize_gt(gt: np.ndarray) -> np.ndarray:
    """Binary gt mask ``(H, W)`` bool: uint8/int ``>= 128``, float ``>= 0.5``, bool unchanged."""
    g = np.asarray(gt)
    if g.ndim == 3 and g.shape[-1] in (1, 3):
        g = g[..., 0]
    if g.ndim != 2:
        raise ValueError(f"gt must be a 2-D mask (H, W), got {g.shape}")
    if g.dtype == bool:
        return g
    if np.issubdtype(g.dtype, np.integer):
        return g >= 128
    return g >= 0.5


def to_unit(pred: np.ndarray) -> np.ndarray:
    """Saliency map scaled to [0, 1] float64: uint8 (or any integer) / 255, bool -> 0/1, float as is.

    Float input must already lie in [0, 1] (``ValueError`` otherwise).
    """
    p = np.asarray(pred)
    if p.ndim != 2:
        raise ValueError(f"pred must be a 2-D map (H, W), got {p.shape}")
    if p.dtype == bool:
        return p.astype(np.float64)
    if np.issubdtype(p.dtype, np.integer):
        return p.astype(np.float64) / 255.0
    p = p.astype(np.float64)
    if p.size and (np.nanmin(p) < 0.0 or np.nanmax(p) > 1.0):
        raise ValueError("float saliency maps must lie in [0, 1] (scale uint8 maps are accepted as is)")
    return p


def to_uint8(pred: np.ndarray) -> np.ndarray:
    """Saliency map as uint8 0..255: uint8 unchanged, bool -> 0/255, float [0,1] -> round(255*p)."""
    p = np.asarray(pred)
    if p.dtype == np.uint8:
        if p.ndim != 2:
            raise ValueError(f"pred must be a 2-D map (H, W), got {p.shape}")
        return p
    return np.clip(np.rint(to_unit(p) * 255.0), 0, 255).astype(np.uint8)


def _pair(pred, gt) -> tuple[np.ndarray, np.ndarray]:
    g = binarize_gt(gt)
    p = np.asarray(pred)
    if p.shape != g.shape:
        raise ValueError(f"pred and gt shapes differ: {p.shape} vs {g.shape}")
    return p, g


def mae(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean absolute error, Eq. (mae): ``1/(mn) sum |s_ij - s_hat_ij|``.

    pred: ``(H, W)`` map (uint8 -> /255, float in [0,1], bool); gt: ``(H, W)`` mask (binarised).
    Returns a float in [0, 1].
    """
    p, g = _pair(pred, gt)
    return float(np.mean(np.abs(to_unit(p) - g.astype(np.float64))))


def pr_curve(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Precision and recall at the 256 thresholds ``t = 0..255`` (positive: ``pred_uint8 >= t``).

    pred: ``(H, W)`` map (uint8, or float [0,1] mapped to round(255*p)); gt: ``(H, W)`` mask.
    Returns ``(precision, recall)``, each float64 ``(256,)`` indexed by threshold. Precision is 0
    where nothing is predicted positive; recall is 0 when gt has no foreground.
    """
    p, g = _pair(pred, gt)
    p8 = to_uint8(p)
    fg_hist = np.bincount(p8[g].ravel(), minlength=256).astype(np.float64)
    bg_hist = np.bincount(p8[~g].ravel(), minlength=256).astype(np.float64)
    # counts with value >= t, for t = 0..255
    tp = np.cumsum(fg_hist[::-1])[::-1]
    fp = np.cumsum(bg_hist[::-1])[::-1]
    n_fg = float(g.sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        precision = np.where(tp + fp > 0, tp / (tp + fp), 0.0)
        recall = tp / n_fg if n_fg > 0 else np.zeros(256)
    return precision, recall


def fbeta_from_pr(precision: np.ndarray, recall: np.ndarray, beta2: float = 0.3) -> np.ndarray:
    """``F_beta = (1+beta2) P R / (beta2 P + R)`` elementwise; 0 where ``beta2 P + R == 0``."""
    p = np.asarray(precision, dtype=np.float64)
    r = np.asarray(recall, dtype=np.float64)
    den = beta2 * p + r
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, (1.0 + beta2) * p * r / den, 0.0)


def fbeta_curve(pred: np.ndarray, gt: np.ndarray, beta2: float = 0.3) -> np.ndarray:
    """F_beta (beta^2 = 0.3) at each threshold 0..255; float64 ``(256,)`` indexed by threshold.

    The best threshold is ``int(np.argmax(fbeta_curve(pred, gt)))``.
    """
    return fbeta_from_pr(*pr_curve(pred, gt), beta2=beta2)


def fbeta_max(pred: np.ndarray, gt: np.ndarray, beta2: float = 0.3, return_threshold: bool = False):
    """Maximum F_beta over the 256 thresholds (``F_beta^max``), beta^2 = 0.3 by default.

    Returns a float in [0, 1], or ``(fmax, threshold)`` with ``return_threshold=True`` (the
    smallest threshold reaching the maximum).
    """
    f = fbeta_curve(pred, gt, beta2)
    t = int(np.argmax(f))
    return (float(f[t]), t) if return_threshold else float(f[t])


# --------------------------------------------------------------------------- S-measure
def _object_score(x: np.ndarray) -> float:
    if x.size == 0:
        return 0.0
    mu = float(np.mean(x))
    sigma = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
    return 2.0 * mu / (mu * mu + 1.0 + sigma + _EPS)


def _s_object(p: np.ndarray, g: np.ndarray) -> float:
    u = float(np.mean(g))
    o_fg = _object_score(p[g])
    o_bg = _object_score(1.0 - p[~g])
    return u * o_fg + (1.0 - u) * o_bg


def _centroid(g: np.ndarray) -> tuple[int, int]:
    """MATLAB-style rounded 1-based centroid (X = column count of the left part, Y = rows on top)."""
    rows, cols = g.shape
    total = float(g.sum())
    if total == 0:
        return int(np.floor(cols / 2 + 0.5)), int(np.floor(rows / 2 + 0.5))
    i = np.arange(1, cols + 1, dtype=np.float64)
    j = np.arange(1, rows + 1, dtype=np.float64)
    x = np.floor(np.sum(g.sum(axis=0) * i) / total + 0.5)
    y = np.floor(np.sum(g.sum(axis=1) * j) / total + 0.5)
    return int(x), int(y)


def _block_ssim(p: np.ndarray, g: np.ndarray) -> float:
    n = p.size
    if n == 0:
        return 0.0
    gf = g.astype(np.float64)
    # exact means for constant blocks, so that their variance is exactly 0 (no float noise deciding
    # between the "alpha == beta == 0 -> 1" and "-> 0" branches)
    x = float(p.flat[0]) if p.min() == p.max() else float(np.mean(p))
    y = float(gf.flat[0]) if gf.min() == gf.max() else float(np.mean(gf))
    sx2 = float(np.sum((p - x) ** 2)) / (n - 1 + _EPS)
    sy2 = float(np.sum((gf - y) ** 2)) / (n - 1 + _EPS)
    sxy = float(np.sum((p - x) * (gf - y))) / (n - 1 + _EPS)
    alpha = 4.0 * x * y * sxy
    beta = (x * x + y * y) * (sx2 + sy2)
    if alpha != 0:
        return alpha / (beta + _EPS)
    return 1.0 if beta == 0 else 0.0


def _s_region(p: np.ndarray, g: np.ndarray) -> float:
    rows, cols = g.shape
    x, y = _centroid(g)
    area = float(rows * cols)
    w1 = x * y / area
    w2 = (cols - x) * y / area
    w3 = x * (rows - y) / area
    w4 = 1.0 - w1 - w2 - w3
    q1 = _block_ssim(p[:y, :x], g[:y, :x])
    q2 = _block_ssim(p[:y, x:], g[:y, x:])
    q3 = _block_ssim(p[y:, :x], g[y:, :x])
    q4 = _block_ssim(p[y:, x:], g[y:, x:])
    return w1 * q1 + w2 * q2 + w3 * q3 + w4 * q4


def s_measure(pred: np.ndarray, gt: np.ndarray, alpha: float = 0.5) -> float:
    """Structure measure ``S_m = alpha*S_o + (1-alpha)*S_r`` (Fan et al., ICCV 2017).

    pred: ``(H, W)`` map (uint8 -> /255, float in [0,1], bool); gt: ``(H, W)`` mask (binarised).
    gt all background -> ``1 - mean(pred)``; gt all foreground -> ``mean(pred)``. Returns a float in
    [0, 1] (1 for a perfect prediction; negative values are clipped to 0).
    """
    p, g = _pair(pred, gt)
    pu = to_unit(p)
    y = float(np.mean(g))
    if y == 0.0:
        q = 1.0 - float(np.mean(pu))
    elif y == 1.0:
        q = float(np.mean(pu))
    else:
        q = alpha * _s_object(pu, g) + (1.0 - alpha) * _s_region(pu, g)
    return float(max(q, 0.0))


def evaluate_saliency_maps(
    preds: Iterable[np.ndarray], gts: Iterable[np.ndarray], beta2: float = 0.3, alpha: float = 0.5
) -> dict:
    """Dataset-level SOD scores over paired ``(pred, gt)`` maps (each pair same shape).

    Returns a dict: ``n``; ``mae`` and ``s_measure`` (means over images); ``precision`` and
    ``recall`` (float64 ``(256,)``, per-threshold means over images -- the standard mean PR
    curve); ``fbeta_curve`` (F_beta of the mean curve), ``fbeta_max`` and ``fbeta_threshold`` (its
    maximum and argmax); ``mean_fbeta_curve_max`` (max of the mean of per-image F curves, the
    authors' tool's number); ``per_image``: list of ``{"mae", "s_measure", "fbeta_max"}``.
    Raises ``ValueError`` when no pairs are given.
    """
    ps, rs, fs, per = [], [], [], []
    for pred, gt in zip(preds, gts, strict=True):
        p, r = pr_curve(pred, gt)
        f = fbeta_from_pr(p, r, beta2)
        ps.append(p)
        rs.append(r)
        fs.append(f)
        per.append({"mae": mae(pred, gt), "s_measure": s_measure(pred, gt, alpha), "fbeta_max": float(f.max())})
    if not per:
        raise ValueError("evaluate_saliency_maps: no (pred, gt) pairs given")
    mp = np.mean(ps, axis=0)
    mr = np.mean(rs, axis=0)
    fc = fbeta_from_pr(mp, mr, beta2)
    t = int(np.argmax(fc))
    return {
        "n": len(per),
        "mae": float(np.mean([d["mae"] for d in per])),
        "s_measure": float(np.mean([d["s_measure"] for d in per])),
        "precision": mp,
        "recall": mr,
        "fbeta_curve": fc,
        "fbeta_max": float(fc[t]),
        "fbeta_threshold": t,
        "mean_fbeta_curve_max": float(np.max(np.mean(fs, axis=0))),
        "per_image": per,
    }
