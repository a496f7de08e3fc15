"""`seascope eval detect`: a detector's ``boxes`` output over a folder against ground-truth boxes.

Ground truth per image stem, either ``<stem>.json`` holding ``{"boxes": [{"label", "box": [x, y, w, h]}]}``
(the REST/CLI box format; a bare list works too) or a SUIM RGB mask ``<stem>.png|.bmp`` from which
divers (HD) and robots (RO) are the connected components of their class (Islam 2021 Ch. 8 classes;
components under ``min_area`` pixels dropped).

Reported per label: recall and precision at one operating point (IoU ≥ ``iou_thr``, score ≥
``score_thr``; greedy one-to-one matching by descending score), VOC all-point AP at ``iou_thr``
(:mod:`app.metrics.detection`), and the PR curve.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import cv2
import numpy as np
from pydantic import BaseModel, Field

from app.metrics.detection import ap_from_pr, class_pr, iou_matrix
from app.metrics.folders import list_images, read_rgb

LABELS = ("diver", "robot")


class LabelScore(BaseModel):
    label: str
    n_gt: int
    n_det: int = Field(description="detections at score ≥ score_thr")
    tp: int
    recall: float | None
    precision: float | None
    ap: float | None
    pr_recall: list[float] = Field(default_factory=list)
    pr_precision: list[float] = Field(default_factory=list)


class DetectEvalResult(BaseModel):
    model: str
    n: int
    iou_thr: float
    score_thr: float
    labels: list[LabelScore]
    images: list[str] = Field(default_factory=list)


def boxes_from_labels(labels: np.ndarray, min_area: int = 64) -> list[dict]:
    """Diver (HD) / robot (RO) boxes from SUIM class ids ``(H, W)``: connected components of each
    class (8-connected), ``{"label", "box": [x, y, w, h]}``; components under ``min_area`` px dropped."""
    from app.metrics.segmentation import SUIM_CODES

    out = []
    for code, name in (("HD", "diver"), ("RO", "robot")):
        m = (np.asarray(labels) == SUIM_CODES.index(code)).astype(np.uint8)
        n, _, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        for s in stats[1:n]:
            if int(s[cv2.CC_STAT_AREA]) >= min_area:
                out.append({"label": name, "box": [int(s[0]), int(s[1]), int(s[2]), int(s[3])]})
    return out


def boxes_from_suim_mask(mask_rgb: np.ndarray, min_area: int = 64) -> list[dict]:
    """Diver / robot boxes from a SUIM RGB mask (:func:`boxes_from_labels` of its class ids)."""
    from app.metrics.segmentation import rgb_to_suim

    return boxes_from_labels(rgb_to_suim(mask_rgb), min_area)


def read_gt(folder: Path, stem: str) -> list[dict] | None:
    """Ground-truth boxes of one stem (JSON first, then a SUIM mask); None when there is none."""
    j = folder / f"{stem}.json"
    if j.is_file():
        data = json.loads(j.read_text(encoding="utf-8"))
        return list(data["boxes"] if isinstance(data, dict) else data)
    for ext in (".png", ".bmp"):
        m = folder / f"{stem}{ext}"
        if m.is_file():
            return boxes_from_suim_mask(read_rgb(m))
    return None


def pair_gt(images: Path, gt: Path) -> list[tuple[str, Path, list[dict]]]:
    for d in (images, gt):
        if not Path(d).is_dir():
            raise FileNotFoundError(f"folder not found: {d}")
    out = []
    for p in list_images(images):
        boxes = read_gt(Path(gt), p.stem)
        if boxes is not None:
            out.append((p.stem, p, boxes))
    if not out:
        raise ValueError(f"no image in {images} has ground truth of the same stem in {gt} (.json or SUIM mask)")
    return out


def operating_point(
    dets: list[list[dict]], gts: list[list[dict]], label: str, iou_thr: float, score_thr: float
) -> tuple[int, int, int]:
    """(true positives, detections kept, gt boxes) of one label: detections at score ≥ ``score_thr``
    matched one-to-one to gt boxes at IoU ≥ ``iou_thr``, highest score first."""
    tp = n_det = n_gt = 0
    for d, g in zip(dets, gts):
        gb = np.array([b["box"] for b in g if b["label"] == label], dtype=np.float64).reshape(-1, 4)
        ds = sorted(
            (b for b in d if b["label"] == label and float(b.get("score", 1.0)) >= score_thr),
            key=lambda b: -float(b.get("score", 1.0)),
        )
        n_gt += len(gb)
        n_det += len(ds)
        if not len(gb) or not ds:
            continue
        ious = iou_matrix(np.array([b["box"] for b in ds], dtype=np.float64), gb)
        taken = np.zeros(len(gb), bool)
        for row in ious:
            row = np.where(taken, -1.0, row)
            j = int(np.argmax(row))
            if row[j] >= iou_thr:
                taken[j] = True
                tp += 1
    return tp, n_det, n_gt


def evaluate_detections(
    dets: list[list[dict]],
    gts: list[list[dict]],
    model: str,
    names: list[str],
    iou_thr: float = 0.3,
    score_thr: float = 0.5,
) -> DetectEvalResult:
    """Score per-image detections against per-image gt (both lists of ``{"label", "box", "score"}``)."""
    labels = [lb for lb in LABELS if any(b["label"] == lb for g in gts for b in g)]
    ids = {lb: i for i, lb in enumerate(LABELS)}

    def rec(boxes: list[dict], with_score: bool) -> dict:
        known = [b for b in boxes if b["label"] in ids]
        r = {
            "boxes": np.array([b["box"] for b in known], dtype=np.float64).reshape(-1, 4),
            "labels": np.array([ids[b["label"]] for b in known], dtype=np.int64),
        }
        if with_score:
            r["scores"] = np.array([float(b.get("score", 1.0)) for b in known], dtype=np.float64)
        return r

    drec, grec = [rec(d, True) for d in dets], [rec(g, False) for g in gts]
    scores = []
    for lb in labels:
        r, p, n_pos = class_pr(drec, grec, ids[lb], iou_thr)
        tp, n_det, n_gt = operating_point(dets, gts, lb, iou_thr, score_thr)
        scores.append(
            LabelScore(
                label=lb,
                n_gt=n_gt,
                n_det=n_det,
                tp=tp,
                recall=tp / n_gt if n_gt else None,
                precision=tp / n_det if n_det else None,
                ap=ap_from_pr(r, p) if n_pos else None,
                pr_recall=[round(float(v), 4) for v in r],
                pr_precision=[round(float(v), 4) for v in p],
            )
        )
    return DetectEvalResult(model=model, n=len(dets), iou_thr=iou_thr, score_thr=score_thr, labels=scores, images=names)


def evaluate_model(
    predict: Callable[[np.ndarray], list[dict]],
    pairs: list[tuple[str, Path, list[dict]]],
    model: str,
    iou_thr: float = 0.3,
    score_thr: float = 0.5,
) -> DetectEvalResult:
    dets = [list(predict(read_rgb(p))) for _, p, _ in pairs]
    return evaluate_detections(dets, [g for _, _, g in pairs], model, [s for s, _, _ in pairs], iou_thr, score_thr)


def pr_plot(results: list[DetectEvalResult], path: Path) -> Path:
    """PR curves of every model and label in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=110)
    for r in results:
        for s in r.labels:
            if s.pr_recall:
                ax.plot(s.pr_recall, s.pr_precision, label=f"{r.model} {s.label} (AP {s.ap or 0:.2f})")
            if s.recall is not None and s.precision is not None:
                ax.plot([s.recall], [s.precision], "o", color=ax.lines[-1].get_color() if ax.lines else None)
    ax.set(
        xlabel="recall",
        ylabel="precision",
        xlim=(0, 1),
        ylim=(0, 1.02),
        title=f"PR at IoU ≥ {results[0].iou_thr if results else 0.3} (dot: score ≥ "
        f"{results[0].score_thr if results else 0.5})",
    )
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
