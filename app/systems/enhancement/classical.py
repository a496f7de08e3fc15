"""Classical (non-learned) underwater image enhancement baselines.

These are the physics/prior-based comparison baselines used in the FUnIE-GAN /
Deep SESR chapters of Islam (2021): RGHS, UCM, MS-Fusion and MS-Retinex, plus a
simple gray-world + CLAHE baseline.

Conventions shared by every function in this module:

* input ``img``: ``np.ndarray`` of shape ``(H, W, 3)``, dtype ``uint8``, **RGB**
  channel order, any size (odd sizes and tiny images such as 7x5 included);
* output: ``(H, W, 3)`` ``uint8`` RGB image of the same size;
* keyword parameters carry the papers' defaults; every parameter is validated and
  a bad value raises ``ValueError`` with a readable message;
* all functions are deterministic and fully vectorised (numpy / OpenCV).

The :data:`CLASSICAL` table at the bottom of the module describes each method
(id, parameters with defaults, step list, references and deviations).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import cv2
import numpy as np

__all__ = [
    "gray_world_clahe",
    "rghs",
    "ucm",
    "ms_fusion",
    "ms_retinex",
    "ClassicalSpec",
    "CLASSICAL",
]

_EPS = 1e-6

# ---------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------


def _check_img(img: Any) -> np.ndarray:
    if not isinstance(img, np.ndarray):
        raise ValueError(f"img must be a numpy array, got {type(img).__name__}")
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"img must have shape (H, W, 3), got {img.shape}")
    if img.dtype != np.uint8:
        raise ValueError(f"img must have dtype uint8, got {img.dtype}")
    if img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"img must be non-empty, got shape {img.shape}")
    return np.ascontiguousarray(img)


def _real(
    name: str,
    value: Any,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Validate a real-valued parameter (bools rejected) and return it as float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(f"{name} must be {'<' if hi_open else '<='} {hi}, got {value!r}")
    return v


def _int(name: str, value: Any, *, lo: int | None = None, hi: int | None = None) -> int:
    """Validate an integer parameter; integral floats (e.g. 8.0 from JSON) are accepted."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, numbers.Integral):
        v = int(value)
    else:
        fv = float(value)
        if not math.isfinite(fv) or fv != int(fv):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        v = int(fv)
    if lo is not None and v < lo:
        raise ValueError(f"{name} must be >= {lo}, got {value!r}")
    if hi is not None and v > hi:
        raise ValueError(f"{name} must be <= {hi}, got {value!r}")
    return v


def _bool(name: str, value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{name} must be a boolean, got {value!r}")


def _triple(name: str, value: Any, **kw: Any) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ValueError(f"{name} must be a sequence of 3 numbers (R, G, B), got {value!r}")
    if len(value) != 3:
        raise ValueError(f"{name} must have exactly 3 values (R, G, B), got {len(value)}")
    return tuple(_real(f"{name}[{i}]", v, **kw) for i, v in enumerate(value))  # type: ignore[return-value]


# ---------------------------------------------------------------------------
# shared numeric helpers
# ---------------------------------------------------------------------------


def _to_u8(x: np.ndarray) -> np.ndarray:
    """Float image in 0..255 -> uint8 (NaN-safe, rounded, clipped)."""
    x = np.nan_to_num(x, nan=0.0, posinf=255.0, neginf=0.0)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def _gray_world(img_f: np.ndarray) -> np.ndarray:
    """Gray-world white balance on a float (H, W, 3) 0..255 image (no clipping)."""
    means = img_f.reshape(-1, 3).mean(axis=0)
    target = float(means.mean())
    gains = target / np.maximum(means, _EPS)
    # a channel that is completely black cannot be balanced: leave it unscaled
    gains = np.where(means > _EPS, gains, 1.0)
    return img_f * gains.astype(np.float32)


def _clahe_tiles(tile_grid: int, h: int, w: int) -> tuple[int, int]:
    # OpenCV's tileGridSize is (columns, rows); never ask for more tiles than pixels.
    return (max(1, min(tile_grid, w)), max(1, min(tile_grid, h)))


def _clahe_L_rgb_u8(img_u8: np.ndarray, clip_limit: float, tile_grid: int) -> np.ndarray:
    """CLAHE on the L channel of CIELAB (8-bit OpenCV Lab), RGB uint8 in/out."""
    lab = cv2.cvtColor(img_u8, cv2.COLOR_RGB2LAB)
    h, w = img_u8.shape[:2]
    clahe = cv2.createCLAHE(clipLimit=float(clip_limit), tileGridSize=_clahe_tiles(tile_grid, h, w))
    lab[:, :, 0] = clahe.apply(np.ascontiguousarray(lab[:, :, 0]))
    return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB)


def _rgb_to_lab_f(img_u8_or_f01: np.ndarray) -> np.ndarray:
    """RGB -> CIELab float32 (L in 0..100, a/b roughly -128..127)."""
    x = img_u8_or_f01
    if x.dtype == np.uint8:
        x = x.astype(np.float32) / 255.0
    return cv2.cvtColor(np.ascontiguousarray(x, dtype=np.float32), cv2.COLOR_RGB2Lab)


def _lab_f_to_rgb01(lab: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(lab, dtype=np.float32), cv2.COLOR_Lab2RGB)


def _percentile_bounds(x: np.ndarray, percent: float) -> tuple[float, float]:
    """Values at ``percent`` % from the bottom and top of the distribution of ``x``."""
    if percent <= 0:
        return float(x.min()), float(x.max())
    lo, hi = np.percentile(x, [percent, 100.0 - percent])
    return float(lo), float(hi)


def _linear_stretch(
    x: np.ndarray, in_lo: float, in_hi: float, out_lo: float, out_hi: float, clip_lo: float, clip_hi: float
) -> np.ndarray:
    """Contrast stretching p_out = (p_in - a)(d - c)/(b - a) + c, clipped; identity if b≈a."""
    if in_hi - in_lo < _EPS:
        return np.clip(x, clip_lo, clip_hi)
    scale = (out_hi - out_lo) / (in_hi - in_lo)
    return np.clip((x - in_lo) * scale + out_lo, clip_lo, clip_hi)


# ---------------------------------------------------------------------------
# 1. Gray-world + CLAHE
# ---------------------------------------------------------------------------


def gray_world_clahe(img: np.ndarray, clip_limit: float = 2.0, tile_grid: int = 8) -> np.ndarray:
    """Gray-world white balance followed by CLAHE on CIELAB L (Buchsbaum 1980; Zuiderveld 1994).

    Steps:
      1. gray-world white balance: every channel c is scaled by mean(means)/mean_c so
         that all channel means equal the mean of the channel means (then clipped to 0..255);
      2. convert to CIELAB and apply CLAHE (``clip_limit``, ``tile_grid`` x ``tile_grid``
         tiles) to the L channel only; convert back to RGB.

    Parameters:
      clip_limit: CLAHE contrast clip limit (> 0; OpenCV semantics, default 2.0).
      tile_grid: number of CLAHE tiles per side (>= 1, default 8).

    Deviation: for images smaller than ``tile_grid`` pixels on a side the tile grid is
    reduced to the image size (a tile cannot be smaller than one pixel).
    """
    img = _check_img(img)
    clip_limit = _real("clip_limit", clip_limit, lo=0.0, lo_open=True)
    tile_grid = _int("tile_grid", tile_grid, lo=1, hi=256)
    wb = _to_u8(_gray_world(img.astype(np.float32)))
    return _clahe_L_rgb_u8(wb, clip_limit, tile_grid)


# ---------------------------------------------------------------------------
# 2. RGHS (Huang et al., MMM 2018)
# ---------------------------------------------------------------------------

_RAYLEIGH_STD_OVER_MODE = math.sqrt((4.0 - math.pi) / 2.0)  # 0.655: Rayleigh sigma / mode


def _hist_stats(ch_q: np.ndarray) -> tuple[int, int, int]:
    """Mode and the paper's histogram-based input range of a quantised 0..255 channel.

    I_min / I_max are the intensities at 0.5 % of the pixels on the left / right of the
    histogram mode (i.e. 0.5 % of the part below resp. above the mode is cut).
    """
    hist = np.bincount(ch_q.ravel(), minlength=256)
    n = int(hist.sum())
    mode = int(np.argmax(hist))  # lowest intensity among equally frequent ones
    cum = np.cumsum(hist)
    below = int(cum[mode - 1]) if mode > 0 else 0  # pixels strictly below the mode
    k_lo = int(below * 0.005)
    k_hi = n - 1 - int((n - below) * 0.005)
    i_min = int(np.searchsorted(cum, k_lo, side="right"))
    i_max = int(np.searchsorted(cum, k_hi, side="right"))
    return mode, i_min, min(i_max, 255)


def _rghs_desired_range(
    mode: int, i_min: int, i_max: int, nrer: float, distance: float, k: float
) -> tuple[float, float]:
    """Adaptive desired (output) range [O_min, O_max] of one channel."""
    a = max(float(mode), 1.0)
    # O_min = a - sigma, sigma = 0.655 a: Rayleigh standard deviation around the mode
    o_min = (1.0 - _RAYLEIGH_STD_OVER_MODE) * a
    o_min = min(o_min, float(i_min))  # never darken beyond the current range start
    # O_max: compensation of the wavelength-dependent attenuation t = Nrer^d
    t = nrer**distance
    scale = a / (t * k)
    mu_lo = i_max / scale
    mu_hi = 255.0 / scale
    n = int(math.floor(mu_hi - mu_lo))
    if n >= 1:
        # mean over the admissible coefficients mu = 1.526 + i, i = 1..n
        o_max = (1.526 + (n + 1) / 2.0) * scale
        o_max = float(np.clip(o_max, float(i_max), 255.0))
    else:
        o_max = 255.0
    return o_min, o_max


def rghs(
    img: np.ndarray,
    nrer: Sequence[float] = (0.83, 0.95, 0.97),
    distance: float = 4.0,
    k: Sequence[float] = (0.85, 1.25, 1.25),
    bilateral: bool = True,
    l_percent: float = 1.0,
    ab_phi: float = 1.3,
) -> np.ndarray:
    """Relative Global Histogram Stretching, Huang, Wang, Song, Sequeira & Mavromatis, MMM 2018.

    "Shallow-water image enhancement using relative global histogram stretching based on
    adaptive parameter acquisition".

    Steps:
      1. contrast correction / equalisation (gray-world assumption) of G and B only:
         theta_G = 0.5 / mean(G), theta_B = 0.5 / mean(B) on the [0, 1] scale; R untouched;
      2. relative global histogram stretching of every RGB channel,
         p_out = (p_in - I_min)(O_max - O_min)/(I_max - I_min) + O_min, with adaptive
         parameters: I_min / I_max cut 0.5 % of the histogram on each side of the mode a;
         O_min = a - sigma with the Rayleigh sigma = 0.655 a; O_max from the wavelength
         attenuation t_lambda = Nrer(lambda)^d (normalised residual energy ratio, distance d)
         as the mean of mu * a / (t k) over the admissible mu = 1.526 + i (i = 1..n, n the
         integer width of [I_max t k / a, 255 t k / a]), clipped to [I_max, 255];
      3. bilateral filtering to suppress noise amplified by the stretching;
      4. colour correction in CIELab: L linearly stretched (``l_percent`` % cut on both
         ends) to [0, 100]; a and b corrected with the curve
         p_out = p_in * phi^(1 - |p_in| / 128), phi = 1.3.

    Parameters (RGB order for the per-channel ones):
      nrer: normalised residual energy ratios of R, G, B (0.83, 0.95, 0.97; each in (0, 1]).
      distance: camera-object distance d used in t = Nrer^d (default 4, > 0).
      k: per-channel proportional coefficient of O_max (0.85, 1.25, 1.25; > 0).
      bilateral: apply the bilateral denoising step (d=5, sigmaColor=20, sigmaSpace=3).
      l_percent: percentage cut at each end of L before the linear stretch (0..20, default 1).
      ab_phi: base of the a/b correction curve (>= 1, default 1.3).

    Deviations: the equations whose exact constants are not all printed in the paper
    (the O_max averaging over mu = 1.526 + i, d = 4, k, 0.5 % cuts) follow the authors'
    released implementation; pixels outside [I_min, I_max] use the same linear map and are
    clipped to [0, 255]; a degenerate channel (I_max == I_min, e.g. a constant image) is
    left unchanged by step 2; bilateral filter parameters are not given in the paper and
    were chosen conservatively. Note (paper behaviour, not a deviation): step 1 scales G and
    B to mean 0.5 and leaves R to step 2, so a saturated white/very bright image turns
    reddish.
    """
    img = _check_img(img)
    nrer_t = _triple("nrer", nrer, lo=0.0, hi=1.0, lo_open=True)
    distance = _real("distance", distance, lo=0.0, hi=100.0, lo_open=True)
    k_t = _triple("k", k, lo=0.0, lo_open=True)
    bilateral = _bool("bilateral", bilateral)
    l_percent = _real("l_percent", l_percent, lo=0.0, hi=20.0)
    ab_phi = _real("ab_phi", ab_phi, lo=1.0, hi=10.0)

    x = img.astype(np.float32)
    # 1. equalise G and B to mean 0.5 (=127.5 on the 0..255 scale)
    for c in (1, 2):
        m = float(x[:, :, c].mean())
        if m > _EPS:
            x[:, :, c] *= 127.5 / m
    x = np.clip(x, 0.0, 255.0)

    # 2. relative global histogram stretching per channel
    out = np.empty_like(x)
    for c in range(3):
        ch = x[:, :, c]
        mode, i_min, i_max = _hist_stats(np.rint(ch).astype(np.uint8))
        if i_max - i_min < 1:
            out[:, :, c] = ch
            continue
        o_min, o_max = _rghs_desired_range(mode, i_min, i_max, nrer_t[c], distance, k_t[c])
        out[:, :, c] = _linear_stretch(ch, i_min, i_max, o_min, o_max, 0.0, 255.0)

    u8 = _to_u8(out)
    # 3. bilateral denoising
    if bilateral:
        u8 = cv2.bilateralFilter(u8, 5, 20, 3)

    # 4. CIELab stretching
    lab = _rgb_to_lab_f(u8)
    L = lab[:, :, 0]
    lo, hi = _percentile_bounds(L, l_percent)
    if hi - lo >= _EPS:
        lab[:, :, 0] = _linear_stretch(L, lo, hi, 0.0, 100.0, 0.0, 100.0)
    ab = lab[:, :, 1:]
    lab[:, :, 1:] = ab * np.power(ab_phi, 1.0 - np.abs(ab) / 128.0)
    rgb = _lab_f_to_rgb01(lab)
    return _to_u8(rgb * 255.0)


# ---------------------------------------------------------------------------
# 3. UCM (Iqbal et al. 2010)
# ---------------------------------------------------------------------------


def _hsi_stretch(rgb01: np.ndarray, s_lo: float, s_hi: float, i_lo: float, i_hi: float) -> np.ndarray:
    """Stretch HSI saturation and intensity with hue kept; exact HSI inverse.

    In the HSI model every channel satisfies c = I + S*I*f_c(H) with f_c depending only on
    the hue, hence with new S', I' and the same hue: c' = I' + (S' I')/(S I) (c - I).
    """
    I = rgb01.mean(axis=2)  # noqa: E741 - HSI intensity I, the notation of the equation above
    mn = rgb01.min(axis=2)
    S = np.where(I > _EPS, 1.0 - mn / np.maximum(I, _EPS), 0.0)
    S2 = _linear_stretch(S, s_lo, s_hi, 0.0, 1.0, 0.0, 1.0) if s_hi - s_lo >= _EPS else S
    I2 = _linear_stretch(I, i_lo, i_hi, 0.0, 1.0, 0.0, 1.0) if i_hi - i_lo >= _EPS else I
    SI = S * I
    ratio = np.where(SI > _EPS, (S2 * I2) / np.maximum(SI, _EPS), 0.0)
    out = I2[..., None] + ratio[..., None] * (rgb01 - I[..., None])
    return np.clip(out, 0.0, 1.0)


def ucm(img: np.ndarray, stretch_percent: float = 0.5, hsi_percent: float = 0.5) -> np.ndarray:
    """Unsupervised Colour Correction Method, Iqbal, Odetayo, James, Salam & Talib 2010.

    "Enhancing the low quality images using Unsupervised Colour Correction Method"
    (IEEE SMC 2010).

    Steps:
      1. colour cast equalisation (von Kries hypothesis): the channel with the largest
         mean is the dominant colour; the two lesser channels are multiplied by
         A = mean_max / mean_c so their means are raised to the dominant one's (clipped);
      2. contrast correction of the RGB histograms with
         p_out = (p_in - a)(d - c)/(b - a) + c: the red histogram is stretched toward the
         upper side ([a, b] -> [a, 255]), the blue toward the lower side ([a, b] -> [0, b])
         and the green over the full range ([a, b] -> [0, 255]);
      3. convert to HSI and stretch saturation and intensity to the full range [0, 1]
         (hue unchanged); convert back to RGB.

    Parameters:
      stretch_percent: % of pixels cut at each end when measuring a, b of the RGB
        histograms (0 = the paper's plain min/max; default 0.5).
      hsi_percent: same for the S and I stretching (default 0.5).

    Deviations: the stretching limits are taken at ``stretch_percent`` / ``hsi_percent`` %
    instead of the absolute min/max so that a few outlier pixels cannot cancel the stretch
    (set both to 0 for the paper's exact behaviour); the green channel is stretched in both
    directions (the paper only specifies red-up and blue-down); the HSI inverse is computed
    algebraically (c' = I' + S'I'/(SI) (c - I)), which is exactly the HSI sector formula with
    the hue held fixed.
    """
    img = _check_img(img)
    stretch_percent = _real("stretch_percent", stretch_percent, lo=0.0, hi=20.0)
    hsi_percent = _real("hsi_percent", hsi_percent, lo=0.0, hi=20.0)

    x = img.astype(np.float32)
    # 1. von Kries colour cast equalisation
    means = x.reshape(-1, 3).mean(axis=0)
    dom = float(means.max())
    if dom > _EPS:
        gains = np.where(means > _EPS, dom / np.maximum(means, _EPS), 1.0).astype(np.float32)
        x = np.clip(x * gains, 0.0, 255.0)

    # 2. RGB histogram stretching: R toward upper side, B toward lower side, G both
    out = np.empty_like(x)
    for c in range(3):
        ch = x[:, :, c]
        a, b = _percentile_bounds(ch, stretch_percent)
        if c == 0:
            lo_out, hi_out = a, 255.0
        elif c == 2:
            lo_out, hi_out = 0.0, b
        else:
            lo_out, hi_out = 0.0, 255.0
        out[:, :, c] = _linear_stretch(ch, a, b, lo_out, hi_out, 0.0, 255.0)

    # 3. HSI saturation and intensity stretching
    rgb01 = out / 255.0
    I = rgb01.mean(axis=2)  # noqa: E741 - HSI intensity I (as in _hsi_stretch)
    mn = rgb01.min(axis=2)
    S = np.where(I > _EPS, 1.0 - mn / np.maximum(I, _EPS), 0.0)
    s_lo, s_hi = _percentile_bounds(S, hsi_percent)
    i_lo, i_hi = _percentile_bounds(I, hsi_percent)
    res = _hsi_stretch(rgb01, s_lo, s_hi, i_lo, i_hi)
    return _to_u8(res * 255.0)


# ---------------------------------------------------------------------------
# 4. Multi-scale fusion (Ancuti et al., CVPR 2012)
# ---------------------------------------------------------------------------

_BINOMIAL5 = np.array([1, 4, 6, 4, 1], dtype=np.float32) / 16.0


def _binomial_blur(x: np.ndarray) -> np.ndarray:
    """Separable 5x5 binomial (Gaussian-like) low pass, cut-off ~pi/2.75."""
    return cv2.sepFilter2D(x, -1, _BINOMIAL5, _BINOMIAL5, borderType=cv2.BORDER_REFLECT)


def _fusion_weight(rgb01: np.ndarray, exp_sigma: float) -> np.ndarray:
    lab = _rgb_to_lab_f(rgb01)
    L = lab[:, :, 0] / 100.0
    # Laplacian contrast: |Laplacian(L)|
    w_lap = np.abs(cv2.Laplacian(L, cv2.CV_32F, ksize=1, borderType=cv2.BORDER_REFLECT))
    # local contrast: |L - L_whc| (binomial low pass)
    w_lc = np.abs(L - _binomial_blur(L))
    # saliency (Achanta et al. 2009, frequency tuned): ||I_mu - I_whc|| in Lab
    lab_n = lab / 100.0  # L, a, b on a common ~unit scale
    mu = lab_n.reshape(-1, 3).mean(axis=0)
    w_sal = np.linalg.norm(_binomial_blur(lab_n) - mu, axis=2)
    # exposedness: Gaussian around 0.5 with sigma 0.25
    w_exp = np.exp(-((L - 0.5) ** 2) / (2.0 * exp_sigma**2))
    return (w_lap + w_lc + w_sal + w_exp).astype(np.float32)


def _gaussian_pyr(x: np.ndarray, levels: int) -> list[np.ndarray]:
    pyr = [x]
    for _ in range(levels - 1):
        pyr.append(cv2.pyrDown(pyr[-1]))
    return pyr


def _laplacian_pyr(x: np.ndarray, levels: int) -> list[np.ndarray]:
    g = _gaussian_pyr(x, levels)
    pyr = []
    for i in range(levels - 1):
        h, w = g[i].shape[:2]
        pyr.append(g[i] - cv2.pyrUp(g[i + 1], dstsize=(w, h)))
    pyr.append(g[-1])
    return pyr


def _auto_levels(h: int, w: int) -> int:
    """Pyramid depth from image size: coarsest level keeps >= ~8 px on the short side."""
    return int(max(1, min(8, math.floor(math.log2(max(min(h, w), 1))) - 2)))


def ms_fusion(
    img: np.ndarray,
    clip_limit: float = 2.0,
    tile_grid: int = 8,
    exposedness_sigma: float = 0.25,
    levels: int | None = None,
    denoise: bool = True,
) -> np.ndarray:
    """Multi-scale fusion, Ancuti, Ancuti, Haber & Bekaert, CVPR 2012.

    "Enhancing underwater images and videos by fusion".

    Steps:
      1. input 1: white-balanced image (gray-world);
      2. input 2: input 1 denoised (bilateral filter) and contrast-enhanced with local
         adaptive histogram equalisation (CLAHE on CIELAB L);
      3. four weight maps per input on the luminance L (0..1): Laplacian contrast |ΔL|,
         local contrast |L - L_whc| (5x5 binomial low pass), saliency
         ||I_mu - I_whc|| (Achanta frequency-tuned, Lab), exposedness
         exp(-(L - 0.5)^2 / (2 * 0.25^2)); aggregated by summation;
      4. normalised weights W_k / sum_k W_k;
      5. multi-scale fusion R_l = sum_k G_l{W_k} L_l{I_k} with a Laplacian pyramid of the
         inputs and a Gaussian pyramid of the normalised weights, then pyramid collapse.

    Parameters:
      clip_limit, tile_grid: CLAHE parameters for input 2 (> 0; >= 1).
      exposedness_sigma: sigma of the exposedness weight (> 0, default 0.25).
      levels: pyramid levels; ``None`` = automatic, floor(log2(min(H, W))) - 2 clamped to
        [1, 8] (5 levels at 640x480, a single level — plain per-pixel blending — for tiny
        images). A user value is clamped to what the image size allows.
      denoise: bilateral filtering of input 2 (d=5, sigmaColor=20, sigmaSpace=3).

    Deviations: the paper's white balance is a gray-world variant with an extra
    illuminant-gain parameter; plain gray-world is used. CLAHE stands for the paper's local
    adaptive histogram equalisation. Saliency is computed on Lab scaled by 1/100 so the four
    weights have comparable magnitude before summation.
    """
    img = _check_img(img)
    clip_limit = _real("clip_limit", clip_limit, lo=0.0, lo_open=True)
    tile_grid = _int("tile_grid", tile_grid, lo=1, hi=256)
    exposedness_sigma = _real("exposedness_sigma", exposedness_sigma, lo=0.0, lo_open=True)
    if levels is not None:
        levels = _int("levels", levels, lo=1, hi=16)
    denoise = _bool("denoise", denoise)

    h, w = img.shape[:2]
    max_lv = _auto_levels(h, w)
    n_lv = max_lv if levels is None else max(1, min(levels, int(math.floor(math.log2(max(min(h, w), 1)))) + 1))

    in1_u8 = _to_u8(_gray_world(img.astype(np.float32)))
    src2 = cv2.bilateralFilter(in1_u8, 5, 20, 3) if denoise else in1_u8
    in2_u8 = _clahe_L_rgb_u8(src2, clip_limit, tile_grid)
    inputs = [in1_u8.astype(np.float32) / 255.0, in2_u8.astype(np.float32) / 255.0]

    weights = [_fusion_weight(x, exposedness_sigma) for x in inputs]
    total = weights[0] + weights[1]
    norm = [(wk + _EPS) / (total + 2 * _EPS) for wk in weights]

    fused: list[np.ndarray] | None = None
    for x, wk in zip(inputs, norm):
        lp = _laplacian_pyr(x, n_lv)
        gp = _gaussian_pyr(wk, n_lv)
        terms = [lap * g[..., None] for lap, g in zip(lp, gp)]
        fused = terms if fused is None else [f + t for f, t in zip(fused, terms)]
    assert fused is not None
    res = fused[-1]
    for lvl in range(n_lv - 2, -1, -1):
        hh, ww = fused[lvl].shape[:2]
        res = cv2.pyrUp(res, dstsize=(ww, hh)) + fused[lvl]
    return _to_u8(res * 255.0)


# ---------------------------------------------------------------------------
# 5. MSRCR (Jobson, Rahman & Woodell 1997)
# ---------------------------------------------------------------------------

_SURROUND_TARGET_SIGMA = 10.0  # working sigma after downscaling for big surrounds


def _surround(x: np.ndarray, sigma: float, downscale: bool) -> np.ndarray:
    """Gaussian surround F * I (3 channels at once)."""
    h, w = x.shape[:2]
    f = sigma / _SURROUND_TARGET_SIGMA
    if downscale and f > 2.0 and min(h, w) / f >= 2.0:
        sw, sh = max(1, int(round(w / f))), max(1, int(round(h / f)))
        small = cv2.resize(x, (sw, sh), interpolation=cv2.INTER_AREA)
        # effective sigma in the small image (exact scale of each axis)
        s_small = sigma * 0.5 * (sw / w + sh / h)
        small = cv2.GaussianBlur(small, (0, 0), s_small, borderType=cv2.BORDER_REFLECT)
        return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    return cv2.GaussianBlur(x, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)


def ms_retinex(
    img: np.ndarray,
    sigmas: Sequence[float] = (15, 80, 250),
    alpha: float = 125.0,
    beta: float = 46.0,
    gain: float = 192.0,
    offset: float = -30.0,
    low_clip: float = 1.0,
    high_clip: float = 1.0,
    downscale_surround: bool = True,
) -> np.ndarray:
    """Multi-Scale Retinex with Colour Restoration, Jobson, Rahman & Woodell 1997.

    "A multiscale retinex for bridging the gap between color images and the human
    observation of scenes" (IEEE TIP 6(7)).

    Steps:
      1. I <- I + 1 (avoids log 0);
      2. MSR: R_i = sum_n w_n [log I_i - log(F_n * I_i)], equal weights w_n = 1/N, Gaussian
         surrounds F_n with the ``sigmas`` (15, 80, 250);
      3. colour restoration C_i = beta * (log(alpha * I_i) - log(sum_j I_j)), alpha = 125,
         beta = 46;
      4. MSRCR_i = G * (C_i * R_i + b) with gain G = 192 and offset b = -30;
      5. simplest colour balance per channel: ``low_clip`` % / ``high_clip`` % of the pixels
         saturated at each end and the rest linearly mapped to 0..255.

    Parameters:
      sigmas: surround scales (1 to 5 positive numbers, default 15, 80, 250).
      alpha, beta: colour restoration constants (> 0).
      gain, offset: G and b of the final gain/offset (gain > 0).
      low_clip, high_clip: percentages clipped by the colour balance (0..20 each).
      downscale_surround: compute surrounds with sigma > 20 on a downscaled image
        (blur at sigma ~10, bilinear upsampling) — a large speed-up with visually identical
        smooth surrounds; set False for the exact full-resolution blur.

    Deviations: the downscaled surround (see above); natural logarithms (the base only
    rescales C*R uniformly, which the final colour balance removes); the paper's fixed
    gain/offset are followed by the simplest-colour-balance clip (as in the IPOL MSRCR
    reference) because G and b alone do not map every image into 0..255; a channel that is
    flat after MSRCR (constant input) is returned unchanged. The dissertation
    cites the MS-Retinex baseline as Zhang et al. 2017 (extended MSR); the canonical MSRCR
    of Jobson et al. is implemented here as specified.
    """
    img = _check_img(img)
    if isinstance(sigmas, (str, bytes)) or not isinstance(sigmas, (Sequence, np.ndarray)):
        raise ValueError(f"sigmas must be a sequence of positive numbers, got {sigmas!r}")
    if not 1 <= len(sigmas) <= 5:
        raise ValueError(f"sigmas must contain 1 to 5 values, got {len(sigmas)}")
    sig = [_real(f"sigmas[{i}]", s, lo=0.0, hi=10000.0, lo_open=True) for i, s in enumerate(sigmas)]
    alpha = _real("alpha", alpha, lo=0.0, lo_open=True)
    beta = _real("beta", beta, lo=0.0, lo_open=True)
    gain = _real("gain", gain, lo=0.0, lo_open=True)
    offset = _real("offset", offset)
    low_clip = _real("low_clip", low_clip, lo=0.0, hi=20.0)
    high_clip = _real("high_clip", high_clip, lo=0.0, hi=20.0)
    downscale_surround = _bool("downscale_surround", downscale_surround)

    x = img.astype(np.float32) + 1.0
    log_x = np.log(x)
    msr = np.zeros_like(x)
    for s in sig:
        msr += log_x - np.log(np.maximum(_surround(x, s, downscale_surround), 1e-3))
    msr /= len(sig)
    color = beta * (np.log(alpha * x) - np.log(x.sum(axis=2, keepdims=True)))
    out = gain * (color * msr + offset)

    # simplest colour balance per channel
    res = np.empty_like(out)
    flat = out.reshape(-1, 3)
    lo = np.percentile(flat, low_clip, axis=0) if low_clip > 0 else flat.min(axis=0)
    hi = np.percentile(flat, 100.0 - high_clip, axis=0) if high_clip > 0 else flat.max(axis=0)
    flat_tol = 1e-2 * gain  # C*R varying by < 0.01 is float noise, not image content
    for c in range(3):
        if hi[c] - lo[c] < flat_tol:
            # flat channel (e.g. constant image): nothing to balance, keep the input channel
            res[:, :, c] = img[:, :, c]
        else:
            res[:, :, c] = np.clip((out[:, :, c] - lo[c]) * (255.0 / (hi[c] - lo[c])), 0.0, 255.0)
    return _to_u8(res)


# ---------------------------------------------------------------------------
# registry
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ClassicalSpec:
    id: str  # "gw-clahe", "rghs", "ucm", "ms-fusion", "ms-retinex"
    name: str  # human name
    fn: Callable[..., np.ndarray]
    params: dict[str, Any] = field(default_factory=dict)  # keyword params and defaults (JSON-serialisable)
    architecture: str = ""  # one-line description of the algorithm's steps
    references: list[str] = field(default_factory=list)  # paper citation(s)
    notes: str = ""  # deviations from the paper and why ("" if none)


CLASSICAL: dict[str, ClassicalSpec] = {
    s.id: s
    for s in [
        ClassicalSpec(
            id="gw-clahe",
            name="Gray-World + CLAHE",
            fn=gray_world_clahe,
            params={"clip_limit": 2.0, "tile_grid": 8},
            architecture="gray-world white balance (channel means equalised) -> CLAHE on CIELAB L",
            references=[
                "G. Buchsbaum, 'A spatial processor model for object colour perception', "
                "J. Franklin Institute 310(1), 1980.",
                "K. Zuiderveld, 'Contrast limited adaptive histogram equalization', Graphics Gems IV, 1994.",
            ],
            notes="CLAHE tile grid is reduced to the image size for images smaller than the grid.",
        ),
        ClassicalSpec(
            id="rghs",
            name="Relative Global Histogram Stretching (RGHS)",
            fn=rghs,
            params={
                "nrer": [0.83, 0.95, 0.97],
                "distance": 4.0,
                "k": [0.85, 1.25, 1.25],
                "bilateral": True,
                "l_percent": 1.0,
                "ab_phi": 1.3,
            },
            architecture=(
                "gray-world equalisation of G/B -> per-channel relative global histogram stretching "
                "with adaptive ranges (mode-based I_min/I_max, Rayleigh O_min, Nrer^d-attenuation O_max) "
                "-> bilateral denoising -> CIELab L linear stretch + a/b curve p*1.3^(1-|p|/128)"
            ),
            references=[
                "D. Huang, Y. Wang, W. Song, J. Sequeira, S. Mavromatis, 'Shallow-water image enhancement "
                "using relative global histogram stretching based on adaptive parameter acquisition', "
                "MultiMedia Modeling (MMM), LNCS 10704, pp. 453-465, 2018.",
            ],
            notes=(
                "Constants not fully printed in the paper (O_max averaging over mu = 1.526 + i, d = 4, k, "
                "0.5 % cuts) follow the authors' released implementation; out-of-range pixels use the same "
                "linear map and are clipped; degenerate (constant) channels are left unstretched; bilateral "
                "filter parameters (d=5, sigmaColor=20, sigmaSpace=3) chosen conservatively."
            ),
        ),
        ClassicalSpec(
            id="ucm",
            name="Unsupervised Colour Correction Method (UCM)",
            fn=ucm,
            params={"stretch_percent": 0.5, "hsi_percent": 0.5},
            architecture=(
                "von Kries colour-cast equalisation (lesser channels raised to the dominant mean) -> "
                "RGB contrast stretching (R toward upper side, B toward lower side, G full) -> "
                "HSI saturation and intensity stretching"
            ),
            references=[
                "K. Iqbal, M. Odetayo, A. James, R. A. Salam, A. Z. H. Talib, 'Enhancing the low quality "
                "images using Unsupervised Colour Correction Method', IEEE SMC 2010, pp. 1703-1709.",
            ],
            notes=(
                "Stretch limits measured at 0.5 % percentiles instead of min/max for robustness to outliers "
                "(0 reproduces the paper); green stretched in both directions; HSI inverse computed "
                "algebraically with hue held fixed (equivalent to the sector formulas)."
            ),
        ),
        ClassicalSpec(
            id="ms-fusion",
            name="Multi-Scale Fusion (Ancuti 2012)",
            fn=ms_fusion,
            params={
                "clip_limit": 2.0,
                "tile_grid": 8,
                "exposedness_sigma": 0.25,
                "levels": None,
                "denoise": True,
            },
            architecture=(
                "inputs: gray-world WB and WB+bilateral+CLAHE -> weights: Laplacian contrast, local "
                "contrast, Achanta saliency, exposedness (sigma 0.25) -> normalised -> Laplacian pyramid "
                "of inputs x Gaussian pyramid of weights -> collapse"
            ),
            references=[
                "C. Ancuti, C. O. Ancuti, T. Haber, P. Bekaert, 'Enhancing underwater images and videos by "
                "fusion', IEEE CVPR 2012, pp. 81-88.",
                "R. Achanta, S. Hemami, F. Estrada, S. Susstrunk, 'Frequency-tuned salient region "
                "detection', IEEE CVPR 2009.",
            ],
            notes=(
                "Plain gray-world instead of the paper's gray-world variant with an illuminant gain; CLAHE "
                "as the local adaptive histogram equalisation; saliency on Lab/100 so weights are "
                "comparable; pyramid depth floor(log2(min(H,W)))-2 clamped to [1, 8] (robust for tiny images)."
            ),
        ),
        ClassicalSpec(
            id="ms-retinex",
            name="Multi-Scale Retinex with Colour Restoration (MSRCR)",
            fn=ms_retinex,
            params={
                "sigmas": [15, 80, 250],
                "alpha": 125.0,
                "beta": 46.0,
                "gain": 192.0,
                "offset": -30.0,
                "low_clip": 1.0,
                "high_clip": 1.0,
                "downscale_surround": True,
            },
            architecture=(
                "log-domain MSR, equal weights, Gaussian surrounds sigma 15/80/250 -> colour restoration "
                "C = 46 (log(125 I) - log sum I) -> G (C R + b), G=192, b=-30 -> 1 % simplest colour balance"
            ),
            references=[
                "D. J. Jobson, Z. Rahman, G. A. Woodell, 'A multiscale retinex for bridging the gap between "
                "color images and the human observation of scenes', IEEE TIP 6(7), pp. 965-976, 1997.",
                "S. Zhang, T. Wang, J. Dong, H. Yu, 'Underwater image enhancement via extended multi-scale "
                "Retinex', Neurocomputing 245, pp. 1-9, 2017 (the dissertation's MS-Retinex citation).",
            ],
            notes=(
                "Surrounds with sigma > 20 computed on a downscaled image (speed); natural log; final "
                "simplest colour balance (1 % per end, per channel) after the paper's gain/offset so the "
                "output always spans 0..255. Implements Jobson's MSRCR, not Zhang 2017's extended MSR."
            ),
        ),
    ]
}
