"""SUIM-Net post-processing (Ch. 8 SUIM-Net; architectures.md §5): network probabilities → SUIM
labels → the dataset's 3-bit RGB mask colours, plus per-class pixel shares for legends.

Pure functions only (numpy); the decoder that applies them to the ONNX outputs is
:mod:`app.systems.segmentation.decode` (the `suim` decoder that `OnnxModel` calls).

- 5-class head (the published configuration): independent sigmoid maps in the authors' channel
  order RO, FV, HD, RI, WR; a pixel takes the most probable class among the channels ≥
  `threshold`, or BW (000, background — which also stands for PF and SR) when none is.
- 8-class head (ours): softmax over BW, HD, PF, WR, RO, RI, FV, SR; arg-max.
Label values are SUIM indices 0..7 (== 3-bit colour code 4R + 2G + B), so
:func:`app.metrics.segmentation.suim_to_rgb` / ``rgb_to_suim`` convert both ways.
"""

from __future__ import annotations

import numpy as np

from app.metrics.segmentation import SUIM_CLASSES, suim_to_rgb

FIVE = ("RO", "FV", "HD", "RI", "WR")  #: 5-class channel order (authors' code)
FIVE_INDEX = np.array([4, 6, 1, 5, 3], np.uint8)  #: SUIM index of each 5-class channel
FIVE_LABELS = (0, 1, 3, 4, 5, 6)  #: labels a 5-class prediction can hold (BW + the 5 classes)
CLASS_COUNTS = (5, 8)


def labels_from_probs5(probs: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """``(5, H, W)`` sigmoid maps (RO, FV, HD, RI, WR) → ``(H, W)`` uint8 SUIM labels."""
    p = np.asarray(probs, np.float32)
    if p.ndim != 3 or p.shape[0] != 5:
        raise ValueError(f"expected (5, H, W) probabilities, got {p.shape}")
    best = np.argmax(p, axis=0)
    on = np.take_along_axis(p, best[None], 0)[0] >= threshold
    return np.where(on, FIVE_INDEX[best], 0).astype(np.uint8)


def labels_from_probs8(probs: np.ndarray) -> np.ndarray:
    """``(8, H, W)`` class probabilities (SUIM index order) → ``(H, W)`` uint8 labels (arg-max)."""
    p = np.asarray(probs)
    if p.ndim != 3 or p.shape[0] != 8:
        raise ValueError(f"expected (8, H, W) probabilities, got {p.shape}")
    return np.argmax(p, axis=0).astype(np.uint8)


def labels_from_probs(probs: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Dispatch on the channel count (5 → thresholded multi-label, 8 → arg-max)."""
    n = np.asarray(probs).shape[0]
    if n == 5:
        return labels_from_probs5(probs, threshold)
    if n == 8:
        return labels_from_probs8(probs)
    raise ValueError(f"SUIM heads have 5 or 8 channels, got {n}")


def probs_to_rgb(probs: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Probabilities → SUIM RGB mask ``(H, W, 3)`` uint8."""
    return suim_to_rgb(labels_from_probs(probs, threshold))


def to_five_labels(labels: np.ndarray) -> np.ndarray:
    """8-class labels → the 5-class configuration's labels (PF and SR become BW)."""
    lab = np.asarray(labels).astype(np.uint8).copy()
    lab[(lab == 2) | (lab == 7)] = 0
    return lab


def one_hot5(labels: np.ndarray) -> np.ndarray:
    """8-class labels → ``(5, H, W)`` float32 binary maps in the 5-class channel order."""
    lab = np.asarray(labels)
    return np.stack([lab == i for i in FIVE_INDEX]).astype(np.float32)


def saliency_from_probs5(probs: np.ndarray) -> np.ndarray:
    """Class-aware saliency (the dissertation's saliency configuration HD = RO = FV = WR = 1):
    per-pixel max over the RO, FV, HD, WR channels, ``(H, W)`` float32 in [0, 1]."""
    p = np.asarray(probs, np.float32)
    return p[[0, 1, 2, 4]].max(axis=0)


def class_shares(labels: np.ndarray, classes: int = 8) -> list[dict]:
    """Per-class pixel share of a label map for the legend: ``[{code, name, rgb, share}]`` over the
    classes the configuration can output (5-class: BW + the 5 object classes)."""
    lab = np.asarray(labels)
    counts = np.bincount(lab.ravel().astype(np.int64), minlength=8)[:8]
    total = max(1, int(lab.size))
    keep = FIVE_LABELS if classes == 5 else range(8)
    return [
        {
            "code": SUIM_CLASSES[i].code,
            "name": SUIM_CLASSES[i].name,
            "rgb": list(SUIM_CLASSES[i].rgb),
            "share": round(float(counts[i]) / total, 6),
        }
        for i in keep
    ]
