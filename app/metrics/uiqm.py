"""Underwater Image Quality Measure (UIQM), Islam 2021 Appendix Eq. (uiqm); Panetta et al. 2016.

``UIQM = 0.0282 * UICM + 0.2953 * UISM + 3.5753 * UIConM``

Public implementations of the three components disagree. This module follows, constant for
constant, the FUnIE-GAN authors' ``Evaluation/uqim_utils.py`` (``getUIQM``), because the
dissertation's UIQM numbers were produced with it. The image is an RGB array on the 0..255 scale,
processed as float at its own size unless ``resize`` is given (the authors' ``measure_uiqm.py``
resizes every image to 256x256 with PIL first; :func:`uiqm` exposes that as ``resize=(256, 256)``).

UICM (colourfulness)
    ``RG = R - G``, ``YB = (R + G)/2 - B`` over all pixels;
    ``UICM = -0.0268 * sqrt(mu_RG^2 + mu_YB^2) + 0.1586 * sqrt(s2_RG + s2_YB)`` where ``mu`` is the
    asymmetric alpha-trimmed mean with ``alpha_L = alpha_R = 0.1`` and ``s2`` is the mean squared
    deviation of *all* K values from that trimmed mean. Trimmed mean exactly as the authors' code:
    sort, ``T_L = ceil(alpha_L*K)``, ``T_R = floor(alpha_R*K)``, sum the sorted values with 0-based
    indices ``T_L+1 .. K-T_R-1`` and divide by ``K - T_L - T_R``. (Panetta's formula sums indices
    ``T_L .. K-T_R-1``; the authors' code drops one more low value but keeps the divisor. The
    difference is negligible for real images; we keep the authors' version for comparability.)
UISM (sharpness)
    Per channel: Sobel gradient magnitude ``hypot(d/drow, d/dcol)`` (``scipy.ndimage.sobel``
    semantics, reflect borders), rescaled so its maximum is 255 (``mag *= 255/max(mag)``; a flat
    channel, where the authors' code divides 0 by 0 and returns NaN, gives an all-zero map here),
    multiplied by the channel itself ("edge map"); then
    ``EME = 2/(k1*k2) * sum_blocks ln(max/min)`` over non-overlapping **10x10** blocks
    (``k1 = W//10``, ``k2 = H//10``, the remainder rows/columns are cut off; blocks whose min or max
    is 0 contribute 0). ``UISM = 0.299*EME_R + 0.587*EME_G + 0.144*EME_B`` -- note **0.144**, not
    the ITU 0.114: that is what the authors' code (and hence the dissertation's numbers) uses.
UIConM (contrast)
    logAMEE-style measure over non-overlapping **10x10** blocks taken on all three channels together
    (block max/min over the 10x10x3 values, not on an intensity image):
    ``UIConM = -1/(k1*k2) * sum_blocks (t * ln t)`` with ``t = (max-min)/(max+min)``; blocks with
    ``max-min == 0`` or ``max+min == 0`` contribute 0. The authors' file defines the PLIP operators
    with ``lambda = gamma = mu = k = 1026, beta = 1`` but the PLIP multiplication is commented out,
    so ordinary arithmetic is used -- as here. Note ``-t ln t`` peaks at ``t = 1/e``: lowering the
    contrast of an already low-contrast image lowers UIConM, but the measure is not monotone for
    very high block contrasts.

Where other public code differs: some use 8x8 blocks or ``20*log`` EME, the PLIP-based logAMEE with
``gamma = 1026`` actually applied, the intensity image instead of RGB for UIConM, 0.114 for the blue
UISM weight, no Sobel rescaling, or resize images before measuring; values are not comparable across
those variants. Precision: computations run in float64 (the authors cast to float32), which changes
results only in the last digits.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "UIQM_COEFFS",
    "UISM_CHANNEL_WEIGHTS",
    "alpha_trimmed_mean",
    "uicm",
    "uism",
    "uiconm",
    "uiqm",
    "sobel_magnitude",
    "eme",
]

#: (c_c, c_s, c_m) of Eq. (uiqm).
UIQM_COEFFS = (0.0282, 0.2953, 3.5753)
#: Channel weights of UISM as used in the authors' uqim_utils.py (blue is 0.144 there).
UISM_CHANNEL_WEIGHTS = (0.299, 0.587, 0.144)
UISM_WINDOW = 10
UICONM_WINDOW = 10


def _as_rgb_float(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"UIQM needs an RGB image of shape (H, W, 3), got {a.shape}")
    if not np.issubdtype(a.dtype, np.number) or a.dtype == bool:
        raise TypeError(f"image must be numeric (uint8 or float in 0..255), got {a.dtype}")
    return a.astype(np.float64)


def alpha_trimmed_mean(x: np.ndarray, alpha_l: float = 0.1, alpha_r: float = 0.1) -> float:
    """Asymmetric alpha-trimmed mean exactly as ``uqim_utils.mu_a`` computes it.

    x: any array (flattened), K values. Sorted ascending; ``T_L = ceil(alpha_l*K)``,
    ``T_R = floor(alpha_r*K)``; returns ``sum(sorted[T_L+1 : K-T_R]) / (K - T_L - T_R)``.
    Example: x = 1..10 -> T_L = T_R = 1 -> (3+...+9)/8 = 5.25.
    """
    v = np.sort(np.asarray(x, dtype=np.float64).ravel())
    k = v.size
    t_l = math.ceil(alpha_l * k)
    t_r = math.floor(alpha_r * k)
    if k - t_l - t_r <= 0:
        raise ValueError(f"alpha-trimming removes all {k} values (alpha_l={alpha_l}, alpha_r={alpha_r})")
    return float(v[t_l + 1 : k - t_r].sum() / (k - t_l - t_r))


def uicm(img: np.ndarray) -> float:
    """Underwater image colourfulness measure (see module docstring).

    img: ``(H, W, 3)`` RGB, uint8 or float on the 0..255 scale. Returns a float; 0 for any gray
    image (R == G == B), larger for more chroma spread (variance term), smaller for a stronger
    uniform colour cast (mean term).
    """
    a = _as_rgb_float(img)
    r, g, b = a[..., 0].ravel(), a[..., 1].ravel(), a[..., 2].ravel()
    rg = r - g
    yb = (r + g) / 2.0 - b
    mu_rg = alpha_trimmed_mean(rg)
    mu_yb = alpha_trimmed_mean(yb)
    s_rg = float(np.mean((rg - mu_rg) ** 2))
    s_yb = float(np.mean((yb - mu_yb) ** 2))
    return float(-0.0268 * math.sqrt(mu_rg**2 + mu_yb**2) + 0.1586 * math.sqrt(s_rg + s_yb))


def sobel_magnitude(ch: np.ndarray) -> np.ndarray:
    """Sobel gradient magnitude of a 2-D channel, rescaled to max 255 (authors' ``sobel``).

    Same as ``hypot(scipy.ndimage.sobel(ch, 0), scipy.ndimage.sobel(ch, 1))`` (reflect borders),
    then ``*= 255/max``; an all-zero magnitude (flat channel) is returned as zeros. ch: ``(H, W)``
    float. Returns ``(H, W)`` float64 in 0..255.
    """
    p = np.pad(np.asarray(ch, dtype=np.float64), 1, mode="symmetric")
    # smoothing [1, 2, 1] and derivative [-1, 0, 1]
    sm_c = p[:, :-2] + 2.0 * p[:, 1:-1] + p[:, 2:]  # smooth along columns -> (H+2, W)
    d_row = sm_c[2:, :] - sm_c[:-2, :]
    sm_r = p[:-2, :] + 2.0 * p[1:-1, :] + p[2:, :]  # smooth along rows -> (H, W+2)
    d_col = sm_r[:, 2:] - sm_r[:, :-2]
    mag = np.hypot(d_row, d_col)
    m = mag.max() if mag.size else 0.0
    if m > 0:
        mag *= 255.0 / m
    return mag


def _blocks(x: np.ndarray, window: int) -> tuple[np.ndarray, int]:
    """Non-overlapping window x window blocks (remainder cut off) -> (k2, k1, window, window, ...)."""
    h, w = x.shape[:2]
    k1, k2 = w // window, h // window
    if k1 == 0 or k2 == 0:
        raise ValueError(f"image {h}x{w} is smaller than one {window}x{window} block")
    x = x[: k2 * window, : k1 * window]
    b = x.reshape(k2, window, k1, window, *x.shape[2:]).swapaxes(1, 2)
    return b.reshape(k2, k1, -1), k1 * k2


def eme(x: np.ndarray, window: int = UISM_WINDOW) -> float:
    """Enhancement measure estimation ``2/(k1*k2) * sum_blocks ln(max/min)`` (authors' ``eme``).

    x: ``(H, W)`` non-negative float map; blocks of ``window x window`` (remainder cut off);
    blocks with min == 0 or max == 0 contribute 0. Returns a float >= 0.
    """
    b, n = _blocks(np.asarray(x, dtype=np.float64), window)
    mx = b.max(axis=-1)
    mn = b.min(axis=-1)
    ok = (mn != 0) & (mx != 0)
    val = np.log(mx[ok] / mn[ok]).sum()
    return float(2.0 / n * val)


def uism(img: np.ndarray, weights: tuple[float, float, float] = UISM_CHANNEL_WEIGHTS) -> float:
    """Underwater image sharpness measure (see module docstring).

    img: ``(H, W, 3)`` RGB on the 0..255 scale, H, W >= 10. Per channel: EME (10x10 blocks) of
    ``sobel_magnitude(channel) * channel``, combined with ``weights`` (default 0.299, 0.587, 0.144
    as in the authors' code). Returns a float >= 0; 0 for a constant image.
    """
    a = _as_rgb_float(img)
    total = 0.0
    for c in range(3):
        ch = a[..., c]
        total += weights[c] * eme(sobel_magnitude(ch) * ch, UISM_WINDOW)
    return float(total)


def uiconm(img: np.ndarray, window: int = UICONM_WINDOW) -> float:
    """Underwater image contrast measure (see module docstring).

    img: ``(H, W, 3)`` RGB on the 0..255 scale. ``-1/(k1*k2) * sum_blocks t*ln(t)``,
    ``t = (max-min)/(max+min)`` over each ``window x window x 3`` block (default 10). Returns a float
    in [0, 1/e]; 0 for a constant image.
    """
    a = _as_rgb_float(img)
    b, n = _blocks(a, window)
    mx = b.max(axis=-1)
    mn = b.min(axis=-1)
    top = mx - mn
    bot = mx + mn
    ok = (top != 0) & (bot != 0)
    t = top[ok] / bot[ok]
    return float(-1.0 / n * np.sum(t * np.log(t)))


def uiqm(img: np.ndarray, resize: tuple[int, int] | None = None) -> dict:
    """UIQM and its components, Eq. (uiqm): ``0.0282*UICM + 0.2953*UISM + 3.5753*UIConM``.

    img: ``(H, W, 3)`` RGB, uint8 or float on the 0..255 scale (at least 10x10).
    resize: optional ``(width, height)``; the authors' evaluation uses ``(256, 256)``. ``None``
    measures the image at its own size.
    Returns ``{"uiqm", "uicm", "uism", "uiconm"}`` as floats (finite for any finite input).
    """
    a = np.asarray(img)
    if resize is not None:
        from .image_quality import resize_image

        a = resize_image(a, resize)
    c_c, c_s, c_m = UIQM_COEFFS
    cm = uicm(a)
    sm = uism(a)
    co = uiconm(a)
    return {"uiqm": float(c_c * cm + c_s * sm + c_m * co), "uicm": cm, "uism": sm, "uiconm": co}
