"""Semantic-segmentation metrics and SUIM mask colours, Islam 2021 Appendix "Object Detection
Performance" (IoU, Dice / F score) and Chapter 8 (SUIM, Table "3-bit binary RGB colours").

Label maps are integer arrays ``(H, W)`` with class indices ``0..num_classes-1``.

Per class ``c`` (``TP``, ``FP``, ``FN`` counted over pixels):

* precision ``P = TP/(TP+FP)``, recall ``R = TP/(TP+FN)``;
* F score / Dice ``F = 2PR/(P+R) = 2TP/(2TP+FP+FN)`` (the second form also covers ``TP = 0``,
  where one of P, R is undefined: the score is then 0);
* ``IoU = TP/(TP+FP+FN)``.

A class absent from both prediction and ground truth (``TP+FP+FN == 0``) gets **NaN** for F and
IoU (and P, R); means (``mean_f``, ``miou``) are ``nanmean`` over the remaining classes, i.e. such
classes are excluded (NaN if every class is absent). Scores can be computed per image, or for a
whole dataset by summing per-image :func:`confusion_matrix` results and calling
:func:`scores_from_confusion`.

SUIM colours: each RGB channel is thresholded at 128 giving bits (R, G, B); the class index equals
the 3-bit code ``4R + 2G + B``: BW 000 black, HD 001 blue, PF 010 green, WR 011 cyan, RO 100 red,
RI 101 magenta, FV 110 yellow, SR 111 white.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "SuimClass",
    "SUIM_CLASSES",
    "SUIM_CODES",
    "rgb_to_suim",
    "suim_to_rgb",
    "confusion_matrix",
    "scores_from_confusion",
    "per_class_f_score",
    "per_class_iou",
    "mean_iou",
    "segmentation_scores",
]


class SuimClass(NamedTuple):
    code: str  #: abbreviation used in the dissertation, e.g. "HD"
    name: str  #: object category
    rgb: tuple[int, int, int]  #: mask colour (R, G, B), channels 0 or 255


#: The 8 SUIM classes in index order; index == 3-bit code 4*R + 2*G + B.
SUIM_CLASSES: list[SuimClass] = [
    SuimClass("BW", "Background (waterbody)", (0, 0, 0)),
    SuimClass("HD", "Human divers", (0, 0, 255)),
    SuimClass("PF", "Plants and sea-grass", (0, 255, 0)),
    SuimClass("WR", "Wrecks and ruins", (0, 255, 255)),
    SuimClass("RO", "Robots and instruments", (255, 0, 0)),
    SuimClass("RI", "Reefs and invertebrates", (255, 0, 255)),
    SuimClass("FV", "Fish and vertebrates", (255, 255, 0)),
    SuimClass("SR", "Sea-floor and rocks", (255, 255, 255)),
]
#: Abbreviations in index order.
SUIM_CODES: list[str] = [c.code for c in SUIM_CLASSES]
_SUIM_PALETTE = np.array([c.rgb for c in SUIM_CLASSES], dtype=np.uint8)


def rgb_to_suim(mask_rgb: np.ndarray) -> np.ndarray:
    """SUIM RGB mask -> class indices.

    mask_rgb: ``(H, W, 3)`` RGB (not BGR; convert cv2 reads first), uint8 0..255 (float masks in
    0..1 are scaled by 255). Each channel is thresholded at 128 (``>= 128`` -> 1).
    Returns ``(H, W)`` uint8 with values 0..7 (index into :data:`SUIM_CLASSES`).
    """
    m = np.asarray(mask_rgb)
    if m.ndim != 3 or m.shape[-1] != 3:
        raise ValueError(f"mask_rgb must have shape (H, W, 3), got {m.shape}")
    if np.issubdtype(m.dtype, np.floating) and m.size and float(np.nanmax(m)) <= 1.0:
        m = m * 255.0
    bits = (m >= 128).astype(np.uint8)
    return (bits[..., 0] * 4 + bits[..., 1] * 2 + bits[..., 2]).astype(np.uint8)


def suim_to_rgb(labels: np.ndarray) -> np.ndarray:
    """Class indices ``(H, W)`` int in 0..7 -> SUIM RGB mask ``(H, W, 3)`` uint8 (0/255 channels)."""
    lab = np.asarray(labels)
    if lab.ndim != 2:
        raise ValueError(f"labels must have shape (H, W), got {lab.shape}")
    if lab.size and (lab.min() < 0 or lab.max() > 7):
        raise ValueError("SUIM labels must be in 0..7")
    return _SUIM_PALETTE[lab.astype(np.intp)]


def confusion_matrix(pred: np.ndarray, gt: np.ndarray, num_classes: int, ignore_index: int | None = None) -> np.ndarray:
    """Pixel confusion matrix ``(C, C)`` int64, rows = ground truth class, columns = predicted.

    pred, gt: same-shape integer label maps ``(H, W)`` with values in ``0..C-1``; pixels whose gt
    equals ``ignore_index`` are skipped. Out-of-range labels raise ``ValueError``.
    """
    p = np.asarray(pred)
    g = np.asarray(gt)
    if p.shape != g.shape:
        raise ValueError(f"pred and gt shapes differ: {p.shape} vs {g.shape}")
    if not (np.issubdtype(p.dtype, np.integer) or p.dtype == bool) or not (
        np.issubdtype(g.dtype, np.integer) or g.dtype == bool
    ):
        raise TypeError("label maps must be integer arrays")
    p = p.astype(np.int64).ravel()
    g = g.astype(np.int64).ravel()
    if ignore_index is not None:
        keep = g != ignore_index
        p, g = p[keep], g[keep]
    for name, a in (("pred", p), ("gt", g)):
        if a.size and (a.min() < 0 or a.max() >= num_classes):
            raise ValueError(f"{name} labels must be in 0..{num_classes - 1}")
    cm = np.bincount(g * num_classes + p, minlength=num_classes * num_classes)
    return cm.reshape(num_classes, num_classes).astype(np.int64)


def scores_from_confusion(cm: np.ndarray) -> dict:
    """Per-class precision, recall, F (Dice) and IoU from a ``(C, C)`` confusion matrix.

    Returns ``{"precision", "recall", "f_score", "iou"}`` (float64 ``(C,)``, NaN where the class is
    absent from both prediction and gt; precision/recall NaN where undefined), ``"mean_f"`` and
    ``"miou"`` (nanmean over classes, NaN if all are absent), and ``"support"`` (gt pixels per class).
    """
    cm = np.asarray(cm, dtype=np.float64)
    tp = np.diag(cm)
    fp = cm.sum(axis=0) - tp
    fn = cm.sum(axis=1) - tp
    with np.errstate(divide="ignore", invalid="ignore"):
        precision = np.where(tp + fp > 0, tp / (tp + fp), np.nan)
        recall = np.where(tp + fn > 0, tp / (tp + fn), np.nan)
        denom = tp + fp + fn
        f = np.where(denom > 0, 2 * tp / (2 * tp + fp + fn), np.nan)
        iou = np.where(denom > 0, tp / denom, np.nan)
    present = ~np.isnan(f)
    return {
        "precision": precision,
        "recall": recall,
        "f_score": f,
        "iou": iou,
        "mean_f": float(np.mean(f[present])) if present.any() else float("nan"),
        "miou": float(np.mean(iou[present])) if present.any() else float("nan"),
        "support": cm.sum(axis=1).astype(np.int64),
    }


def per_class_f_score(pred: np.ndarray, gt: np.ndarray, num_classes: int) -> np.ndarray:
    """F score / Dice ``2PR/(P+R)`` per class, float64 ``(C,)``; NaN for classes absent in both."""
    return scores_from_confusion(confusion_matrix(pred, gt, num_classes))["f_score"]


def per_class_iou(pred: np.ndarray, gt: np.ndarray, num_classes: int) -> np.ndarray:
    """IoU ``TP/(TP+FP+FN)`` per class, float64 ``(C,)``; NaN for classes absent in both."""
    return scores_from_confusion(confusion_matrix(pred, gt, num_classes))["iou"]


def mean_iou(pred: np.ndarray, gt: np.ndarray, num_classes: int) -> float:
    """mIoU: mean of :func:`per_class_iou` over classes present in prediction or gt."""
    return scores_from_confusion(confusion_matrix(pred, gt, num_classes))["miou"]


def segmentation_scores(pred: np.ndarray, gt: np.ndarray, num_classes: int, ignore_index: int | None = None) -> dict:
    """All per-class scores for one pair of label maps (see :func:`scores_from_confusion`),
    plus ``"confusion"`` (the ``(C, C)`` matrix) and ``"pixel_accuracy"``."""
    cm = confusion_matrix(pred, gt, num_classes, ignore_index)
    out = scores_from_confusion(cm)
    total = cm.sum()
    out["confusion"] = cm
    out["pixel_accuracy"] = float(np.trace(cm) / total) if total else float("nan")
    return out
