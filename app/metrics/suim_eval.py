"""`seascope eval suim`: per-class F score (Dice) and IoU, mIoU of SUIM segmentation models
(Islam 2021, Ch. 8 Table 'Quantitative performance comparison … on the SUIM dataset'; metric
definitions in the Appendix, implemented in :mod:`app.metrics.segmentation`).

Protocol: every image's prediction is made at the image's size and compared with its RGB mask
(3-bit colours, channels thresholded at 128); pixel confusion matrices are summed over the set
(dataset-level scores, not a mean of per-image scores).

- ``classes=5`` (the dissertation's configuration): ground truth PF and SR become BW; scores for
  HD, WR, RO, RI, FV; "combined" = mean over those classes that occur (in gt or prediction);
  the saliency configuration (HD = RO = FV = WR = 1) is scored as a binary map too.
- ``classes=8``: scores for all 8 classes; combined = mean over the classes that occur.
Scores are fractions in [0, 1] (the dissertation prints percentages).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from pydantic import BaseModel, Field

from app.metrics.folders import list_images, read_rgb
from app.metrics.segmentation import SUIM_CODES, confusion_matrix, rgb_to_suim, scores_from_confusion

FIVE_ORDER = ("HD", "WR", "RO", "RI", "FV")  #: the dissertation's table order
SALIENT = (1, 3, 4, 6)  #: HD, WR, RO, FV
#: Dissertation Table (full SUIM test set, percent): F and mIoU per class, then combined and saliency.
DISSERTATION = {
    "suim-net-rsb": {
        "f": {"HD": 89.04, "WR": 65.37, "RO": 74.18, "RI": 71.92, "FV": 84.36, "combined": 78.86, "saliency": 81.36},
        "miou": {"HD": 81.12, "WR": 80.68, "RO": 65.79, "RI": 84.90, "FV": 76.81, "combined": 77.77, "saliency": 80.86},
    },
    "suim-net-vgg": {
        "f": {"HD": 93.56, "WR": 86.02, "RO": 78.06, "RI": 83.49, "FV": 93.73, "combined": 86.97, "saliency": 91.91},
        "miou": {"HD": 85.09, "WR": 89.90, "RO": 72.49, "RI": 89.51, "FV": 83.78, "combined": 84.14, "saliency": 87.67},
    },
}


def default_real_dev() -> Path:
    repo = Path(__file__).resolve().parents[2]
    return Path(os.environ.get("SEASCOPE_REAL_DEV", repo.parent / "shared" / "data" / "real-dev"))


class ClassScore(BaseModel):
    code: str
    f_score: float | None = Field(description="Dice / F; None where the class occurs in neither gt nor prediction")
    iou: float | None
    support: int = Field(description="ground-truth pixels")


class SuimEvalResult(BaseModel):
    model: str
    classes: int
    n: int
    per_class: list[ClassScore]
    mean_f: float | None
    miou: float | None
    pixel_accuracy: float
    saliency_f: float | None = None
    saliency_iou: float | None = None
    images: list[str] = Field(default_factory=list)
    confusion: list[list[int]] | None = Field(
        default=None,
        description="8×8 pixel counts, rows = ground truth, "
        "columns = prediction, SUIM order (5-class runs: PF/SR folded into BW)",
    )
    dissertation: dict | None = Field(default=None, description="published full-test-set numbers (percent), 5-class")


def pair_folder(images: Path, masks: Path) -> list[tuple[str, Path, Path]]:
    """(stem, image, mask) paired by file stem; raises when nothing pairs."""
    images, masks = Path(images), Path(masks)
    for d in (images, masks):
        if not d.is_dir():
            raise FileNotFoundError(f"folder not found: {d}")
    by_stem = {p.stem: p for p in list_images(masks)}
    pairs = [(p.stem, p, by_stem[p.stem]) for p in list_images(images) if p.stem in by_stem]
    if not pairs:
        raise ValueError(f"no image in {images} has a mask of the same stem in {masks}")
    return pairs


def _nan_none(v: float) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


def score_label_maps(preds: list[np.ndarray], gts: list[np.ndarray], classes: int = 8) -> dict:
    """Dataset-level scores of predicted vs ground-truth SUIM label maps (0..7)."""
    if classes not in (5, 8):
        raise ValueError("classes must be 5 or 8")
    if len(preds) != len(gts) or not preds:
        raise ValueError("need the same, non-zero number of predictions and ground truths")
    cm = np.zeros((8, 8), np.int64)
    sal = np.zeros((2, 2), np.int64)
    for p, g in zip(preds, gts):
        p, g = np.asarray(p).astype(np.uint8), np.asarray(g).astype(np.uint8)
        if classes == 5:
            p, g = p.copy(), g.copy()
            for lab in (p, g):
                lab[(lab == 2) | (lab == 7)] = 0
        cm += confusion_matrix(p, g, 8)
        sal += confusion_matrix(np.isin(p, SALIENT).astype(np.uint8), np.isin(g, SALIENT).astype(np.uint8), 2)
    s = scores_from_confusion(cm)
    keep = [SUIM_CODES.index(c) for c in FIVE_ORDER] if classes == 5 else list(range(8))
    per = [
        ClassScore(
            code=SUIM_CODES[i],
            f_score=_nan_none(s["f_score"][i]),
            iou=_nan_none(s["iou"][i]),
            support=int(s["support"][i]),
        )
        for i in keep
    ]
    fs = [c.f_score for c in per if c.f_score is not None]
    ious = [c.iou for c in per if c.iou is not None]
    ss = scores_from_confusion(sal)
    return {
        "per_class": per,
        "mean_f": float(np.mean(fs)) if fs else None,
        "miou": float(np.mean(ious)) if ious else None,
        "pixel_accuracy": float(np.trace(cm) / max(1, cm.sum())),
        "saliency_f": _nan_none(ss["f_score"][1]),
        "saliency_iou": _nan_none(ss["iou"][1]),
        "confusion": cm.astype(int).tolist(),
    }


def confusion_plot(results: list[SuimEvalResult], path: Path) -> Path:
    """Row-normalised confusion matrices (recall per ground-truth class) of each model, one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(results))
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 4.2), dpi=110, squeeze=False)
    for ax, r in zip(axes[0], results):
        cm = np.asarray(r.confusion or np.zeros((8, 8)), np.float64)
        keep = [i for i in range(8) if cm[i].sum() > 0 or cm[:, i].sum() > 0]
        m = cm[np.ix_(keep, keep)]
        m = m / np.maximum(m.sum(1, keepdims=True), 1)
        ax.imshow(m, vmin=0, vmax=1, cmap="Blues")
        codes = [SUIM_CODES[i] for i in keep]
        ax.set_xticks(range(len(keep)), codes, fontsize=7)
        ax.set_yticks(range(len(keep)), codes, fontsize=7)
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, f"{100 * v:.0f}", ha="center", va="center", fontsize=6, color="white" if v > 0.5 else "black")
        ax.set(xlabel="predicted", ylabel="ground truth", title=f"{r.model} ({r.classes}-class, n={r.n})")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def evaluate_predictor(
    predict: Callable[[np.ndarray], np.ndarray],
    pairs: list[tuple[str, Path, Path]],
    classes: int = 8,
    model: str = "model",
) -> SuimEvalResult:
    """Run `predict(image) → RGB mask` on every pair and score it (the mask is resized to the gt
    mask's size with nearest neighbour when they differ)."""
    preds, gts = [], []
    for _stem, ip, mp in pairs:
        gt = rgb_to_suim(read_rgb(mp))
        m = np.asarray(predict(read_rgb(ip)))
        if m.shape[:2] != gt.shape:
            m = cv2.resize(m, (gt.shape[1], gt.shape[0]), interpolation=cv2.INTER_NEAREST)
        preds.append(rgb_to_suim(m))
        gts.append(gt)
    r = score_label_maps(preds, gts, classes)
    return SuimEvalResult(
        model=model,
        classes=classes,
        n=len(pairs),
        images=[s for s, _, _ in pairs],
        dissertation=DISSERTATION.get(model),
        **r,
    )


def evaluate_models(
    registry, model_ids: list[str], images: Path, masks: Path, classes: int = 8
) -> list[SuimEvalResult]:
    """Adapter: registry models' ``mask`` output (``classes`` param) over a folder pair."""
    pairs = pair_folder(images, masks)
    out = []

    def masks_of(m: Any) -> Callable[[np.ndarray], np.ndarray]:  # the model as `image -> mask`
        return lambda img: m.predict(img, classes=classes)["mask"]

    for mid in model_ids:
        out.append(evaluate_predictor(masks_of(registry.get(mid)), pairs, classes, mid))
    return out


def format_table(results: list[SuimEvalResult]) -> str:
    """Plain-text table: one row per model × metric, one column per class (percent)."""
    if not results:
        return ""
    codes = [c.code for c in results[0].per_class]
    head = f"{'model':14s} {'metric':6s} " + " ".join(f"{c:>6s}" for c in codes) + f" {'mean':>6s} {'sal.':>6s}"
    lines = [head, "-" * len(head)]

    def pct(v: float | None) -> str:
        return "   n/a" if v is None else f"{100 * v:6.2f}"

    for r in results:
        lines.append(
            f"{r.model:14s} {'F':6s} "
            + " ".join(pct(c.f_score) for c in r.per_class)
            + f" {pct(r.mean_f)} {pct(r.saliency_f)}"
        )
        lines.append(
            f"{'':14s} {'IoU':6s} "
            + " ".join(pct(c.iou) for c in r.per_class)
            + f" {pct(r.miou)} {pct(r.saliency_iou)}"
        )
    return "\n".join(lines)
