"""Model-level saliency evaluation (Islam 2021, Ch. 7 "Experimental Evaluation", Table svam_tab_quan_uw):
run registered models on a folder of images, score their `saliency` output against masks
(Fβ^max with β² = 0.3, S-measure α = 0.5, MAE; :mod:`app.metrics.saliency`) and draw the PR curves
of all models on one plot (cv2; matplotlib is not a dependency).

Default data: real-dev UFO-120 (`lrd` images, `mask` ground truth, masks thresholded at 128).
Predictions are scored at the mask's size (the map is resized when a model returns another size).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from pydantic import BaseModel, Field

from .folders import list_images, read_gray, read_rgb
from .saliency import evaluate_saliency_maps, to_uint8

#: The models the SVAM-Net chapter compares here (absent ones are reported, not failed).
DEFAULT_MODELS = ("svam-net", "svam-net-light", "spectral-residual", "deep-sesr-2x")


def default_real_dev() -> Path:
    repo = Path(__file__).resolve().parents[2]
    return Path(os.environ.get("SEASCOPE_REAL_DEV", repo.parent / "shared" / "data" / "real-dev"))


class ModelScores(BaseModel):
    """One model's scores on one folder (status "ok", or why it was skipped)."""

    model: str
    status: str = "ok"
    n: int = 0
    fbeta_max: float | None = None
    fbeta_threshold: int | None = None
    mean_fbeta_curve_max: float | None = None
    s_measure: float | None = None
    mae: float | None = None
    ms_per_image: float | None = None
    precision: list[float] = Field(default_factory=list)
    recall: list[float] = Field(default_factory=list)


class SaliencyReport(BaseModel):
    images: str
    masks: str
    threshold: int
    names: list[str]
    models: list[ModelScores]


def pair_images_masks(images: Path, masks: Path) -> list[tuple[str, Path, Path]]:
    """(stem, image, mask) for every image whose stem has a mask; ValueError when none pair."""
    mask_by_stem = {p.stem: p for p in list_images(masks)}
    pairs = [(p.stem, p, mask_by_stem[p.stem]) for p in list_images(images) if p.stem in mask_by_stem]
    if not pairs:
        raise ValueError(f"no image in {images} has a mask (same file stem) in {masks}")
    return pairs


def saliency_map(out: dict[str, Any], size: tuple[int, int]) -> np.ndarray:
    """A model's `saliency` output as uint8 `(h, w)` at `size = (w, h)` (float maps in [0,1] → ×255)."""
    if "saliency" not in out:
        raise KeyError(f"model output has no 'saliency' (outputs: {sorted(out)})")
    s = np.asarray(out["saliency"])
    if s.ndim == 3:
        s = s[..., 0]
    s = to_uint8(np.clip(s, 0.0, 1.0) if s.dtype.kind == "f" else s)
    if (s.shape[1], s.shape[0]) != size:
        s = cv2.resize(s, size, interpolation=cv2.INTER_LINEAR)
    return s


def score_model(predict, pairs: list[tuple[str, Path, Path]], threshold: int = 128, name: str = "") -> ModelScores:
    """Run `predict(image) -> outputs` on every pair and score the saliency maps."""
    preds, gts, ts = [], [], []
    for _, ip, mp in pairs:
        gt = read_gray(mp) >= threshold
        img = read_rgb(ip)
        t0 = time.perf_counter()
        out = predict(img)
        ts.append((time.perf_counter() - t0) * 1000)
        preds.append(saliency_map(out, (gt.shape[1], gt.shape[0])))
        gts.append(gt)
    r = evaluate_saliency_maps(preds, gts)
    return ModelScores(
        model=name,
        n=r["n"],
        fbeta_max=round(r["fbeta_max"], 4),
        fbeta_threshold=r["fbeta_threshold"],
        mean_fbeta_curve_max=round(r["mean_fbeta_curve_max"], 4),
        s_measure=round(r["s_measure"], 4),
        mae=round(r["mae"], 4),
        ms_per_image=round(float(np.median(ts)), 2),
        precision=[round(float(v), 5) for v in r["precision"]],
        recall=[round(float(v), 5) for v in r["recall"]],
    )


def evaluate_models(registry, model_ids: list[str], images: Path, masks: Path, threshold: int = 128) -> SaliencyReport:
    """Score each registered model's `saliency` output; unknown / saliency-less models get a status."""
    pairs = pair_images_masks(Path(images), Path(masks))
    rows = []
    for mid in model_ids:
        if mid not in registry:
            rows.append(ModelScores(model=mid, status="not registered"))
            continue
        card = registry.card(mid)
        if "saliency" not in {o.name for o in card.outputs}:
            rows.append(ModelScores(model=mid, status="no 'saliency' output"))
            continue
        model = registry.get(mid)
        rows.append(score_model(model.predict, pairs, threshold, mid))
    return SaliencyReport(
        images=str(images), masks=str(masks), threshold=threshold, names=[s for s, _, _ in pairs], models=rows
    )


COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75)]


def pr_plot(
    path: str | Path,
    curves: dict[str, tuple[list[float], list[float]]],
    title: str = "PR curves",
    size: tuple[int, int] = (640, 520),
) -> Path:
    """Precision (y) vs recall (x), both [0, 1], one line per `{name: (precision, recall)}`; PNG."""
    w, h = size
    left, right, top, bottom = 60, 20, 30, 45
    img = np.full((h, w, 3), 255, np.uint8)

    def px(r: float, p: float) -> tuple[int, int]:
        return (int(left + r * (w - left - right)), int(h - bottom - p * (h - top - bottom)))

    cv2.rectangle(img, px(0, 0), px(1, 1), (0, 0, 0), 1)
    for t in np.linspace(0, 1, 6):
        cv2.line(img, px(0, t), px(1, t), (225, 225, 225), 1)
        cv2.line(img, px(t, 0), px(t, 1), (225, 225, 225), 1)
        cv2.putText(img, f"{t:.1f}", (8, px(0, t)[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(
            img,
            f"{t:.1f}",
            (px(t, 0)[0] - 10, h - bottom + 16),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
    for i, (name, (prec, rec)) in enumerate(curves.items()):
        col = COLOURS[i % len(COLOURS)][::-1]
        pts = np.array([px(r, p) for p, r in zip(prec, rec) if not (p == 0 and r == 0)], np.int32)
        if len(pts) > 1:
            cv2.polylines(img, [pts], False, col, 2, cv2.LINE_AA)
        y_leg = h - bottom - 10 - 18 * (len(curves) - 1 - i)  # bottom-left: PR curves rarely go there
        cv2.putText(img, name, (left + 10, y_leg), cv2.FONT_HERSHEY_SIMPLEX, 0.5, col, 1, cv2.LINE_AA)
    cv2.putText(img, title, (left, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "recall", (w // 2 - 20, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "precision", (4, top - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    return path


def report_plot(report: SaliencyReport, path: str | Path) -> Path:
    curves = {m.model: (m.precision, m.recall) for m in report.models if m.status == "ok"}
    return pr_plot(path, curves, title=f"PR curves, {Path(report.images).parent.name} (n={len(report.names)})")
