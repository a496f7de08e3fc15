"""Low-resolution versions of images, as the dissertation prepares UFO-120 / USR-248 (Ch. 6):
Gaussian blur (GB) with a 7x7 kernel and bicubic down-sampling (BD) by 2x/3x/4x/8x, in the Set-U
(GB then BD), Set-F (order swapped with probability 0.5) or Set-O (BD then GB) orders. LR size is
``(W // f, H // f)`` exactly. A leaf module (OpenCV + NumPy only): `synth.samples` and
`synth.datasets` both import it, so neither imports the other back.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["make_lr", "lr_size", "GB_KERNEL", "GB_SIGMA"]

GB_KERNEL = (7, 7)
GB_SIGMA = 1.5  #: sigma of the 7x7 Gaussian (the paper's "noise level 20%" is unspecified further)


def lr_size(width: int, height: int, factor: int) -> tuple[int, int]:
    return width // factor, height // factor


def make_lr(
    img: np.ndarray, factor: int, order: str = "U", rng: np.random.Generator | None = None, sigma: float = GB_SIGMA
) -> np.ndarray:
    """Low-resolution version of ``img`` (``(H, W, C)`` or ``(H, W)``, any dtype) by 7x7 Gaussian
    blur + bicubic down-sampling. ``order``: ``"U"`` blur then down-sample, ``"O"`` down-sample
    then blur, ``"F"`` one of them at random (p = 0.5, from ``rng``)."""
    if factor < 1:
        raise ValueError("factor must be >= 1")
    order = order.upper()
    if order == "F":
        rng = rng or np.random.default_rng()
        order = "U" if rng.random() < 0.5 else "O"
    if order not in ("U", "O"):
        raise ValueError(f"order must be U, F or O, got {order!r}")
    h, w = img.shape[:2]
    size = lr_size(w, h, factor)
    x = img
    if order == "U":
        x = cv2.GaussianBlur(x, GB_KERNEL, sigma)
    x = cv2.resize(x, size, interpolation=cv2.INTER_CUBIC)
    if order == "O":
        x = cv2.GaussianBlur(x, GB_KERNEL, sigma)
    return x
