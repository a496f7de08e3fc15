"""Object-detection metrics: IoU and VOC-style (m)AP, Islam 2021 Appendix "Object Detection
Performance" (precision = TP/(TP+FP), recall = TP/(TP+FN), IoU = overlap area / union area).

Boxes are ``[x, y, w, h]`` (top-left corner, width, height) in continuous pixel coordinates
(area = w*h, no "+1" pixel convention); degenerate boxes (w or h <= 0) have zero area.

Input structures for AP (one entry per image, the two lists aligned by index)::

    dets = [{"boxes": (N, 4) xywh, "scores": (N,), "labels": (N,) int}, ...]
    gts  = [{"boxes": (M, 4) xywh, "labels": (M,) int, "difficult": (M,) bool (optional)}, ...]

Either list may also hold :class:`app.core.values.Boxes` (``class_id`` as labels, ``confidence``
as scores, ``data["difficult"]`` for gts).

Matching (PASCAL VOC devkit): for each class, all detections over all images are sorted by score
(descending, stable); each is compared with the gt box of the same image and class with the
highest IoU (taken or not, as in the devkit); it is a TP if that IoU ``>= iou_thr`` (default 0.5;
the devkit uses ``>``) and that gt is not yet taken, otherwise FP (duplicates are FPs). Detections
matched to a "difficult" gt are neither TP nor FP and difficult gts do not count as positives. AP is
the all-point interpolated area under the PR curve (VOC 2010+): precision made monotonically
non-increasing from the right, summed over recall steps.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from app.core.values import Boxes, as_boxes, box_iou, xywh_to_xyxy

__all__ = ["iou_xywh", "iou_matrix", "ap_from_pr", "class_pr", "average_precision", "mean_average_precision"]


def _boxes(a, name: str) -> np.ndarray:
    return as_boxes(a, f"{name} ([x, y, w, h] boxes)")


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of boxes ``a (N, 4)`` and ``b (M, 4)`` in xywh; returns float64 ``(N, M)`` in [0, 1].

    Pairs whose union is 0 (two empty boxes) get IoU 0 (:func:`app.core.values.box_iou` on xyxy).
    """
    return box_iou(xywh_to_xyxy(_boxes(a, "a")), xywh_to_xyxy(_boxes(b, "b")))


def iou_xywh(a: Sequence[float], b: Sequence[float]) -> float:
    """IoU of two boxes ``[x, y, w, h]``: intersection area / union area, a float in [0, 1]."""
    return float(
        iou_matrix(np.asarray(a, dtype=np.float64).reshape(1, 4), np.asarray(b, dtype=np.float64).reshape(1, 4))[0, 0]
    )


def ap_from_pr(recall: np.ndarray, precision: np.ndarray) -> float:
    """All-point interpolated AP (VOC 2010+) from recall/precision arrays ordered by descending score."""
    r = np.concatenate([[0.0], np.asarray(recall, dtype=np.float64), [1.0]])
    p = np.concatenate([[0.0], np.asarray(precision, dtype=np.float64), [0.0]])
    p = np.maximum.accumulate(p[::-1])[::-1]
    idx = np.nonzero(r[1:] != r[:-1])[0]
    return float(np.sum((r[idx + 1] - r[idx]) * p[idx + 1]))


def _as_record(d: Mapping | Boxes) -> Mapping:
    """A :class:`~app.core.values.Boxes` as the per-image dict of the module docstring."""
    if isinstance(d, Boxes):
        if d.class_id is None:
            raise ValueError("detections as Boxes need class_id (the labels AP is computed over)")
        scores = d.confidence if d.confidence is not None else np.ones(len(d))
        return {"boxes": d.xywh, "scores": scores, "labels": d.class_id, **d.data}
    return d


def _get(d: Mapping, key: str, n_default: int | None = None, dtype=None) -> np.ndarray:
    if key in d and d[key] is not None:
        return np.asarray(d[key], dtype=dtype)
    if n_default is None:
        raise KeyError(f"missing key {key!r}")
    return np.zeros(n_default, dtype=dtype)


def class_pr(
    dets: Sequence[Mapping], gts: Sequence[Mapping], label: int, iou_thr: float = 0.5
) -> tuple[np.ndarray, np.ndarray, int]:
    """Cumulative (recall, precision) for one class over all images, and the number of positives.

    Arrays are ordered by descending detection score (length = number of non-ignored detections).
    Recall is NaN-free: with no positives it is all zeros.
    """
    if len(dets) != len(gts):
        raise ValueError(f"dets and gts must list the same images ({len(dets)} vs {len(gts)})")
    records = []  # (score, image index, box)
    gt_boxes, gt_diff, taken = [], [], []
    n_pos = 0
    for i, (d, g) in enumerate(zip(dets, gts)):
        d, g = _as_record(d), _as_record(g)
        gb = _boxes(_get(g, "boxes"), "gt boxes")
        gl = _get(g, "labels").astype(np.int64).reshape(-1)
        gd = _get(g, "difficult", len(gl), bool).reshape(-1)
        sel = gl == label
        gt_boxes.append(gb[sel])
        gt_diff.append(gd[sel])
        taken.append(np.zeros(int(sel.sum()), dtype=bool))
        n_pos += int((~gd[sel]).sum())
        db = _boxes(_get(d, "boxes"), "det boxes")
        ds = _get(d, "scores").astype(np.float64).reshape(-1)
        dl = _get(d, "labels").astype(np.int64).reshape(-1)
        if not (len(db) == len(ds) == len(dl)):
            raise ValueError(f"image {i}: boxes, scores and labels must have the same length")
        for n in np.nonzero(dl == label)[0]:
            records.append((ds[n], i, db[n]))
    order = sorted(range(len(records)), key=lambda k: -records[k][0])  # stable
    tp, fp = [], []
    for k in order:
        _, i, box = records[k]
        gb = gt_boxes[i]
        if len(gb) == 0:
            tp.append(0)
            fp.append(1)
            continue
        ious = iou_matrix(box[None, :], gb)[0]
        j = int(np.argmax(ious))
        if ious[j] >= iou_thr:
            if gt_diff[i][j]:
                continue  # ignored
            if not taken[i][j]:
                taken[i][j] = True
                tp.append(1)
                fp.append(0)
            else:
                tp.append(0)
                fp.append(1)
        else:
            tp.append(0)
            fp.append(1)
    ctp = np.cumsum(np.asarray(tp, dtype=np.float64))
    cfp = np.cumsum(np.asarray(fp, dtype=np.float64))
    recall = ctp / n_pos if n_pos > 0 else np.zeros_like(ctp)
    with np.errstate(divide="ignore", invalid="ignore"):
        precision = np.where(ctp + cfp > 0, ctp / (ctp + cfp), 0.0)
    return recall, precision, n_pos


def average_precision(dets: Sequence[Mapping], gts: Sequence[Mapping], iou_thr: float = 0.5) -> dict[int, float]:
    """VOC all-point AP per class at IoU threshold ``iou_thr``.

    dets/gts: per-image dicts as in the module docstring. Returns ``{label: AP}`` for every label
    that has at least one (non-difficult) gt box; AP in [0, 1] (0 if no detection of that class).
    Classes that only occur in detections are left out (they have no defined recall).
    """
    labels: set[int] = set()
    for g in map(_as_record, gts):
        gl = _get(g, "labels").astype(np.int64).reshape(-1)
        gd = _get(g, "difficult", len(gl), bool).reshape(-1)
        labels.update(int(v) for v in gl[~gd])
    out = {}
    for c in sorted(labels):
        r, p, n_pos = class_pr(dets, gts, c, iou_thr)
        out[c] = ap_from_pr(r, p) if n_pos > 0 else float("nan")
    return out


def mean_average_precision(dets: Sequence[Mapping], gts: Sequence[Mapping], iou_thr: float = 0.5) -> float:
    """mAP: mean of :func:`average_precision` over classes with gt boxes (NaN if there are none)."""
    aps = average_precision(dets, gts, iou_thr)
    return float(np.mean(list(aps.values()))) if aps else float("nan")
