"""Full-reference image-quality metrics: PSNR and SSIM (Islam 2021, Appendix "Image-quality Analysis").

Everything here works on 8-bit-scaled images: ``uint8`` arrays (or float arrays already in
0..255) of shape ``(H, W)`` or ``(H, W, 3)``. The peak value / data range is always 255.

* :func:`psnr` -- Eq. (psnr) of the dissertation. The dissertation prints
  ``PSNR = 20 log10(255 / MSE)``; that is a typo for the standard
  ``20 log10(255 / sqrt(MSE)) = 10 log10(255^2 / MSE)``, which is what is implemented here (and what
  the authors' ``imqual_utils.getPSNR`` computes).
* :func:`ssim` -- Eq. (ssm), Wang et al. 2004: per-pixel
  ``((2 mu_x mu_y + c1) / (mu_x^2 + mu_y^2 + c1)) * ((2 sigma_xy + c2) / (sigma_x^2 + sigma_y^2 + c2))``
  with ``c1 = (0.01*255)^2``, ``c2 = (0.03*255)^2``, local statistics under an 11x11 Gaussian
  window with sigma 1.5 (population, not sample, moments), averaged over all window positions that
  lie fully inside the image ("valid" region); for colour images it is computed per RGB channel and
  the channel scores are averaged. This equals ``skimage.metrics.structural_similarity(...,
  gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=255, channel_axis=-1)``.
  (The authors' ``imqual_utils.getSSIM`` differs slightly: ``scipy.ndimage.gaussian_filter`` with its
  default truncation (13x13 support), reflect padding over the whole image, and a 25/24 "unbiased"
  variance factor; on the 11 EUVP dev pairs our SSIM is higher by 0.003 on average, 0.009 at most.)
* :func:`paired_quality` -- the authors' benchmark convention (FUnIE-GAN repository,
  ``Evaluation/measure_ssim_psnr.py``): both images are resized to 256x256, SSIM is computed on the
  RGB channels and PSNR on the luminance ("L") channel, ITU-R 601 ``L = 0.299 R + 0.587 G + 0.114 B``
  rounded to 8 bits exactly like PIL's ``ImageOps.grayscale``.

Identical images give ``psnr == inf`` (the authors' script returns 100 instead) and ``ssim == 1``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["mse", "psnr", "ssim", "rgb_to_luma", "resize_image", "paired_quality"]

_K1 = 0.01
_K2 = 0.03
_DATA_RANGE = 255.0
_SSIM_SIGMA = 1.5
_SSIM_WIN = 11


def _as_image(a: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.number):
        raise TypeError(f"{name} must be a numeric image array (uint8 or float in 0..255), got dtype {arr.dtype}")
    if arr.ndim == 3 and arr.shape[-1] == 1:
        arr = arr[..., 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[-1] != 3):
        raise ValueError(f"{name} must have shape (H, W) or (H, W, 3), got {arr.shape}")
    return arr


def _check_pair(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = _as_image(x, "x")
    y = _as_image(y, "y")
    if x.shape != y.shape:
        raise ValueError(f"images must have the same shape, got {x.shape} and {y.shape}")
    return x, y


def mse(x: np.ndarray, y: np.ndarray) -> float:
    """Mean squared error, Eq. (psnr) first line: ``1/(mn) sum |x_ij - y_ij|^2``.

    x, y: same-shape arrays ``(H, W)`` or ``(H, W, 3)``, uint8 or float on the 0..255 scale.
    For colour images the mean runs over all pixels and channels. Returns a float >= 0.
    """
    x, y = _check_pair(x, y)
    d = x.astype(np.float64) - y.astype(np.float64)
    return float(np.mean(d * d))


def psnr(x: np.ndarray, y: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB, Eq. (psnr) of the dissertation's appendix.

    ``PSNR = 20 log10(255 / sqrt(MSE(x, y)))``. The dissertation prints ``20 log10(255/MSE)``,
    which is a typo; the standard definition (also used by the authors' ``getPSNR``) is implemented.

    x, y: same-shape ``(H, W)`` or ``(H, W, 3)`` arrays, uint8 or float on the 0..255 scale (peak 255).
    Returns a float in dB; ``float('inf')`` for identical images. Example: a constant offset of 10
    gives MSE 100 and PSNR 28.13 dB.
    """
    m = mse(x, y)
    if m == 0.0:
        return float("inf")
    return float(20.0 * math.log10(_DATA_RANGE / math.sqrt(m)))


def _gaussian_kernel(size: int = _SSIM_WIN, sigma: float = _SSIM_SIGMA) -> np.ndarray:
    r = (size - 1) // 2
    t = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-0.5 * (t / sigma) ** 2)
    return g / g.sum()


def _filter_valid(img: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Separable 2-D correlation with kernel ``g`` (symmetric), 'valid' region only."""
    n = g.size
    tmp = np.lib.stride_tricks.sliding_window_view(img, n, axis=0) @ g  # (H-n+1, W)
    return np.lib.stride_tricks.sliding_window_view(tmp, n, axis=1) @ g  # (H-n+1, W-n+1)


def _ssim_channel(x: np.ndarray, y: np.ndarray, g: np.ndarray) -> float:
    c1 = (_K1 * _DATA_RANGE) ** 2
    c2 = (_K2 * _DATA_RANGE) ** 2
    mx = _filter_valid(x, g)
    my = _filter_valid(y, g)
    vx = _filter_valid(x * x, g) - mx * mx
    vy = _filter_valid(y * y, g) - my * my
    vxy = _filter_valid(x * y, g) - mx * my
    num = (2.0 * mx * my + c1) * (2.0 * vxy + c2)
    den = (mx * mx + my * my + c1) * (vx + vy + c2)
    return float(np.mean(num / den))


def ssim(x: np.ndarray, y: np.ndarray) -> float:
    """Mean structural similarity (Wang et al. 2004), Eq. (ssm) of the dissertation's appendix.

    Local means, variances and covariance are taken under an 11x11 Gaussian window (sigma 1.5,
    population moments), ``c1 = (0.01*255)^2``, ``c2 = (0.03*255)^2``; the SSIM map is averaged over
    the valid region (windows fully inside the image). Colour images: computed per RGB channel and
    the three channel means are averaged (as in the FUnIE-GAN authors' ``getSSIM``).

    x, y: same-shape ``(H, W)`` or ``(H, W, 3)`` arrays, uint8 or float on the 0..255 scale, with
    H, W >= 11. Returns a float in [-1, 1]; exactly 1.0 for identical images.
    """
    x, y = _check_pair(x, y)
    if x.shape[0] < _SSIM_WIN or x.shape[1] < _SSIM_WIN:
        raise ValueError(f"ssim needs images of at least {_SSIM_WIN}x{_SSIM_WIN}, got {x.shape[:2]}")
    if np.array_equal(x, y):
        return 1.0
    xf = x.astype(np.float64)
    yf = y.astype(np.float64)
    g = _gaussian_kernel()
    if xf.ndim == 2:
        return _ssim_channel(xf, yf, g)
    return float(np.mean([_ssim_channel(xf[..., c], yf[..., c], g) for c in range(xf.shape[-1])]))


def rgb_to_luma(img: np.ndarray) -> np.ndarray:
    """ITU-R 601 luminance ("L" channel) of an RGB image, as PIL's ``convert("L")`` computes it.

    ``L = 0.299 R + 0.587 G + 0.114 B`` in PIL's fixed-point form
    ``(R*19595 + G*38470 + B*7471 + 0x8000) >> 16``.

    img: ``(H, W, 3)`` RGB, uint8 (float input is rounded and clipped to 0..255 first), or an
    ``(H, W)`` image which is returned as uint8 unchanged. Returns ``(H, W)`` uint8.
    """
    a = _as_image(img, "img")
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a.astype(np.float64)), 0, 255).astype(np.uint8)
    if a.ndim == 2:
        return a
    a = a.astype(np.uint32)
    lum = (a[..., 0] * 19595 + a[..., 1] * 38470 + a[..., 2] * 7471 + 0x8000) >> 16
    return lum.astype(np.uint8)


def resize_image(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize to ``size = (width, height)`` (PIL/OpenCV order); no-op when already that size.

    Downscaling uses area interpolation, upscaling bicubic (the authors use PIL ``Image.resize``,
    whose default filter in current Pillow is bicubic with antialiasing; area averaging is the
    closest OpenCV equivalent when shrinking). Output keeps the input dtype (uint8 stays uint8).
    """
    a = np.asarray(img)
    w, h = int(size[0]), int(size[1])
    if w <= 0 or h <= 0:
        raise ValueError(f"size must be positive (width, height), got {size}")
    if a.shape[0] == h and a.shape[1] == w:
        return a
    import cv2  # local import: the metric functions themselves are pure numpy

    shrink = w <= a.shape[1] and h <= a.shape[0]
    interp = cv2.INTER_AREA if shrink else cv2.INTER_CUBIC
    src = a if a.dtype == np.uint8 else a.astype(np.float32)
    out = cv2.resize(src, (w, h), interpolation=interp)
    if a.ndim == 3 and out.ndim == 2:
        out = out[..., None]
    return out if a.dtype == np.uint8 else out.astype(a.dtype)


def paired_quality(pred: np.ndarray, ref: np.ndarray, size: tuple[int, int] | None = (256, 256)) -> dict:
    """PSNR/SSIM of an enhanced image against its reference, the authors' benchmark convention.

    Follows the FUnIE-GAN repository's ``Evaluation/measure_ssim_psnr.py``: both images are resized
    to ``size`` (default 256x256; ``None`` keeps them as they are, then shapes must match), SSIM
    (:func:`ssim`) is computed on the RGB channels and PSNR (:func:`psnr`) on the 8-bit luminance
    "L" channel (:func:`rgb_to_luma`, ITU-R 601 0.299/0.587/0.114).

    pred, ref: RGB ``(H, W, 3)`` (or grayscale ``(H, W)``) uint8 arrays, any sizes when resizing.
    Returns ``{"psnr": float dB (inf when the L channels are identical), "ssim": float}``.
    """
    p = _as_image(pred, "pred")
    r = _as_image(ref, "ref")
    if size is not None:
        p = resize_image(p, size)
        r = resize_image(r, size)
    if p.shape != r.shape:
        raise ValueError(f"pred and ref shapes differ ({p.shape} vs {r.shape}); pass size=(w, h) to resize")
    return {"psnr": psnr(rgb_to_luma(p), rgb_to_luma(r)), "ssim": ssim(p, r)}
