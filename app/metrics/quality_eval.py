"""`seascope eval quality`: how well a quality score separates distorted from good images (Islam
2021, Ch. 8 'How to Enable On-demand Image Enhancement?', Figs. 'UICM/UIQM distributions' and
'E-light … much better separation').

Default data: real-dev EUVP — ``distorted`` (label 0) vs ``reference`` (label 1). Scores: E-Light
(``quality`` output, [0, 1]), UIQM and UICM (:mod:`app.metrics.uiqm`, the authors' constants, at
the image's own size). Per score:

- ROC AUC = P(score(good) > score(distorted)) + ½ P(tie) (Mann–Whitney U, average ranks);
- the operating threshold maximising Youden's J = TPR − FPR ("good" when score ≥ threshold),
  chosen among midpoints between consecutive distinct scores;
- histograms of both classes, drawn side by side per score into one PNG (cv2; no matplotlib).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from pydantic import BaseModel, Field

from app.metrics import folders
from app.metrics.folders import read_rgb
from app.metrics.suim_eval import default_real_dev

#: Dissertation: E-Light threshold range suggested for the on-demand enhancement gate.
DISSERTATION_THRESHOLD = (0.40, 0.55)


def auc(scores, labels) -> float:
    """ROC AUC of `scores` for binary `labels` (1 = positive/good), ties counted ½."""
    s = np.asarray(scores, np.float64).ravel()
    y = np.asarray(labels).astype(bool).ravel()
    if s.shape != y.shape:
        raise ValueError("scores and labels differ in length")
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        raise ValueError("AUC needs both positive and negative samples")
    order = np.argsort(s, kind="mergesort")
    ranks = np.empty(len(s), np.float64)
    sorted_s = s[order]
    i = 0
    while i < len(s):  # average ranks over ties
        j = i
        while j + 1 < len(s) and sorted_s[j + 1] == sorted_s[i]:
            j += 1
        ranks[order[i : j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    u = ranks[y].sum() - n_pos * (n_pos + 1) / 2.0
    return float(u / (n_pos * n_neg))


def youden_threshold(scores, labels) -> dict:
    """Threshold maximising J = TPR − FPR for the rule "good if score ≥ t" → {threshold, j, tpr, fpr}."""
    s = np.asarray(scores, np.float64).ravel()
    y = np.asarray(labels).astype(bool).ravel()
    u = np.unique(s)
    cands = np.concatenate([[u[0] - 1e-9], (u[1:] + u[:-1]) / 2.0, [u[-1] + 1e-9]]) if len(u) > 1 else u
    best = {"threshold": float(cands[0]), "j": -np.inf, "tpr": 0.0, "fpr": 0.0}
    for t in cands:
        pred = s >= t
        tpr = float((pred & y).sum() / max(1, y.sum()))
        fpr = float((pred & ~y).sum() / max(1, (~y).sum()))
        if tpr - fpr > best["j"] + 1e-12:
            best = {"threshold": float(t), "j": tpr - fpr, "tpr": tpr, "fpr": fpr}
    return best


class ScoreReport(BaseModel):
    name: str
    status: str = "ok"
    auc: float | None = None
    threshold: float | None = Field(default=None, description="Youden-J threshold (good if score >= threshold)")
    youden_j: float | None = None
    tpr: float | None = None
    fpr: float | None = None
    distorted: list[float] = Field(default_factory=list)
    good: list[float] = Field(default_factory=list)


class QualityReport(BaseModel):
    distorted_dir: str
    good_dir: str
    n_distorted: int
    n_good: int
    scores: list[ScoreReport]
    dissertation_threshold: tuple[float, float] = DISSERTATION_THRESHOLD


def list_images(folder: Path) -> list[Path]:
    """`app.metrics.folders.list_images`, and a ValueError when the folder holds no image."""
    out = folders.list_images(folder)
    if not out:
        raise ValueError(f"no images in {folder}")
    return out


def score_report(name: str, bad: list[float], good: list[float]) -> ScoreReport:
    s, y = np.array(bad + good), np.array([0] * len(bad) + [1] * len(good))
    t = youden_threshold(s, y)
    return ScoreReport(
        name=name,
        auc=auc(s, y),
        threshold=t["threshold"],
        youden_j=t["j"],
        tpr=t["tpr"],
        fpr=t["fpr"],
        distorted=[float(v) for v in bad],
        good=[float(v) for v in good],
    )


def evaluate_scorers(scorers: dict[str, Callable[[np.ndarray], float]], distorted: Path, good: Path) -> QualityReport:
    """Score every image of both folders with each scorer; a scorer that raises is reported as such."""
    bad_imgs = [read_rgb(p) for p in list_images(distorted)]
    good_imgs = [read_rgb(p) for p in list_images(good)]
    reps = []
    for name, fn in scorers.items():
        try:
            reps.append(score_report(name, [float(fn(i)) for i in bad_imgs], [float(fn(i)) for i in good_imgs]))
        except Exception as exc:  # noqa: BLE001 - reported per scorer
            reps.append(ScoreReport(name=name, status=f"error: {exc}"))
    return QualityReport(
        distorted_dir=str(distorted), good_dir=str(good), n_distorted=len(bad_imgs), n_good=len(good_imgs), scores=reps
    )


def default_scorers(registry, model: str = "e-light") -> dict[str, Callable[[np.ndarray], float]]:
    """E-Light (when registered) + UIQM + UICM."""
    from app.metrics.uiqm import uicm, uiqm

    out: dict[str, Callable[[np.ndarray], float]] = {}
    if registry is not None and model in registry:
        m = registry.get(model)
        out[model] = lambda img: float(m.predict(img)["quality"])
    out["uiqm"] = lambda img: float(uiqm(img)["uiqm"])
    out["uicm"] = lambda img: float(uicm(img))
    return out


def default_dirs() -> tuple[Path, Path]:
    rd = default_real_dev() / "euvp"
    return rd / "distorted", rd / "reference"


# -- plot ------------------------------------------------------------------------------------------

BAD_BGR, GOOD_BGR = (40, 40, 214), (180, 119, 31)  # red-ish distorted, blue good


def _panel(rep: ScoreReport, size: tuple[int, int], bins: int = 12) -> np.ndarray:
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    left, right, top, bottom = 40, 12, 44, 36
    vals = np.array(rep.distorted + rep.good, np.float64)
    if not len(vals):
        cv2.putText(img, f"{rep.name}: {rep.status}", (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
        return img
    lo, hi = float(vals.min()), float(vals.max())
    if hi - lo < 1e-9:
        lo, hi = lo - 0.5, hi + 0.5
    pad = 0.05 * (hi - lo)
    edges = np.linspace(lo - pad, hi + pad, bins + 1)
    hb = np.histogram(rep.distorted, edges)[0] / max(1, len(rep.distorted))
    hg = np.histogram(rep.good, edges)[0] / max(1, len(rep.good))
    ymax = max(hb.max(), hg.max(), 1e-6)
    pw, ph = w - left - right, h - top - bottom
    cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
    bw = pw / bins
    for hist, col, off in ((hb, BAD_BGR, 0.08), (hg, GOOD_BGR, 0.52)):
        for i, v in enumerate(hist):
            x0 = int(left + (i + off) * bw)
            x1 = int(left + (i + off + 0.4) * bw)
            y0 = int(h - bottom - v / ymax * ph)
            cv2.rectangle(img, (x0, y0), (x1, h - bottom), col, -1)
    if rep.threshold is not None and edges[0] <= rep.threshold <= edges[-1]:
        tx = int(left + (rep.threshold - edges[0]) / (edges[-1] - edges[0]) * pw)
        cv2.line(img, (tx, top), (tx, h - bottom), (0, 0, 0), 1, cv2.LINE_AA)
    for t in np.linspace(edges[0], edges[-1], 5):
        x = int(left + (t - edges[0]) / (edges[-1] - edges[0]) * pw)
        cv2.putText(
            img, f"{t:.2f}", (x - 14, h - bottom + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1, cv2.LINE_AA
        )
    title = f"{rep.name}  AUC {rep.auc:.3f}  thr {rep.threshold:.3f}" if rep.auc is not None else rep.name
    cv2.putText(img, title, (left, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "distorted", (left + 4, 36), cv2.FONT_HERSHEY_SIMPLEX, 0.4, BAD_BGR, 1, cv2.LINE_AA)
    cv2.putText(img, "good", (left + 90, 36), cv2.FONT_HERSHEY_SIMPLEX, 0.4, GOOD_BGR, 1, cv2.LINE_AA)
    cv2.putText(img, "score", (w // 2 - 15, h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def distribution_plot(report: QualityReport, path: Path, panel: tuple[int, int] = (360, 280)) -> Path:
    """Side-by-side histograms (distorted vs good, fraction of images per bin) of every score."""
    panels = [_panel(r, panel) for r in report.scores]
    img = np.concatenate(panels, axis=1) if panels else np.full((panel[1], panel[0], 3), 255, np.uint8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    return path
