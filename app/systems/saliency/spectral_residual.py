"""Spectral-residual saliency (Hou & Zhang, CVPR 2007): the classical baseline of the saliency
comparisons (SVAM-Net chapter) and the saliency stage until learned models are installed.

Steps: gray image down-sampled to 64 px on its longer side; log-amplitude spectrum L and phase P;
spectral residual R = L − (3×3 mean filter of L); saliency = |IFFT(exp(R + iP))|², Gaussian
smoothing (σ = 8 px at 64 px, the paper's), up-sampled to the input size, min–max normalised.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel


def spectral_residual(image: np.ndarray, size: int = 64, sigma: float = 8.0) -> np.ndarray:
    """`(H, W, 3) uint8 RGB` → `(H, W) float32` saliency in [0, 1]."""
    if size < 8:
        raise ValueError("size must be >= 8")
    if sigma <= 0:
        raise ValueError("sigma must be > 0")
    h, w = image.shape[:2]
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
    s = size / max(h, w)
    small = cv2.resize(gray, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    f = np.fft.fft2(small)
    log_amp = np.log(np.abs(f) + 1e-8)
    phase = np.angle(f)
    residual = log_amp - cv2.blur(log_amp, (3, 3), borderType=cv2.BORDER_REPLICATE)
    sal = np.abs(np.fft.ifft2(np.exp(residual + 1j * phase))) ** 2
    sal = cv2.GaussianBlur(sal.astype(np.float32), (0, 0), sigma * small.shape[1] / 64.0)
    sal = cv2.resize(sal, (w, h), interpolation=cv2.INTER_LINEAR)
    lo, hi = float(sal.min()), float(sal.max())
    return np.zeros((h, w), np.float32) if hi - lo < 1e-12 else ((sal - lo) / (hi - lo)).astype(np.float32)


def models():
    card = ModelCard(
        id="spectral-residual",
        name="Spectral-residual saliency",
        task="saliency",
        kind="classical",
        architecture="log-amplitude spectral residual + phase, inverse FFT, Gaussian smoothing (64 px scale)",
        outputs=[
            OutputSpec(
                name="saliency",
                kind="score_map",
                shape="(H, W)",
                dtype="float32",
                value_range=(0, 1),
                description="saliency map at the input size (8-bit when written as PNG)",
            )
        ],
        params={"size": 64, "sigma": 8.0},
        training={"data": "none (non-learned)"},
        references=["Hou & Zhang, Saliency detection: a spectral residual approach, CVPR 2007"],
        dissertation="Ch. 7 (SVAM-Net) — classical saliency baseline",
    )
    yield (
        card,
        (lambda: FunctionModel(card, lambda img, size, sigma: {"saliency": spectral_residual(img, size, sigma)})),
    )
