"""Agreement between annotators and model-vs-annotator evaluation over a dataset.

SUIM tasks: confusion over all items → per-class F and IoU, mIoU, pixel accuracy
(:mod:`app.metrics.segmentation`). Saliency tasks: mean IoU and F (binary, β² = 0.3), max Fβ and
MAE (:mod:`app.metrics.saliency`).
"""

from __future__ import annotations

from typing import cast

import numpy as np

from app.annotation.service import AnnotationService
from app.metrics import saliency as sal
from app.metrics import segmentation as seg


def _pairs_score(task: str, pairs: list[tuple[np.ndarray, np.ndarray]], classes: list[dict]) -> dict:
    if not pairs:
        return {"items": 0}
    if task in ("suim", "suim5"):
        cm = cast(np.ndarray, sum(seg.confusion_matrix(p, g, 8) for p, g in pairs))  # pairs is not empty
        s = seg.scores_from_confusion(cm)
        codes = [c.code for c in seg.SUIM_CLASSES]
        keep = {c["value"] for c in classes}
        return {
            "items": len(pairs),
            "miou": s["miou"],
            "mean_f": s["mean_f"],
            "pixel_accuracy": float(np.trace(cm) / cm.sum()) if cm.sum() else float("nan"),
            "per_class": {codes[i]: {"f": _f(s["f_score"][i]), "iou": _f(s["iou"][i])} for i in range(8) if i in keep},
        }
    ious, fs, fmax, maes = [], [], [], []
    for p, g in pairs:
        pb, gb = p >= 128, sal.binarize_gt(g)
        inter, union = np.logical_and(pb, gb).sum(), np.logical_or(pb, gb).sum()
        ious.append(inter / union if union else 1.0)
        tp = inter
        prec = tp / pb.sum() if pb.sum() else (1.0 if not gb.any() else 0.0)
        rec = tp / gb.sum() if gb.sum() else 1.0
        fs.append((1.3 * prec * rec) / (0.3 * prec + rec) if prec + rec else 0.0)
        maes.append(sal.mae(p, g))
        if gb.any():
            fmax.append(float(sal.fbeta_max(p, g)))
    return {
        "items": len(pairs),
        "iou": float(np.mean(ious)),
        "f_beta": float(np.mean(fs)),
        "max_f_beta": float(np.mean(fmax)) if fmax else float("nan"),
        "mae": float(np.mean(maes)),
    }


def _f(x) -> float | None:
    return None if np.isnan(x) else float(x)


def annotator_agreement(svc: AnnotationService, dataset_id: str, a: str, b: str) -> dict:
    """Each annotator's latest version per item, compared on items both have labelled (b = reference)."""
    ds = svc.dataset(dataset_id)
    pairs = []
    for it in svc.items(dataset_id):
        latest = svc.latest_by_author(it.id)
        if a in latest and b in latest:
            pairs.append((svc.mask(it.id, latest[a].number), svc.mask(it.id, latest[b].number)))
    return {"dataset": dataset_id, "a": a, "b": b, **_pairs_score(ds.task, pairs, ds.classes)}


def model_vs_annotations(svc: AnnotationService, dataset_id: str, model_id: str, threshold: float = 0.5) -> dict:
    """A model's pre-labels against the head masks (items with a saved version only)."""
    from app.annotation.assist import prelabel

    ds = svc.dataset(dataset_id)
    pairs = []
    for it in svc.items(dataset_id):
        if it.head_version:
            pairs.append((prelabel(svc, it.id, model_id, threshold), svc.mask(it.id)))
    return {"dataset": dataset_id, "model": model_id, **_pairs_score(ds.task, pairs, ds.classes)}
