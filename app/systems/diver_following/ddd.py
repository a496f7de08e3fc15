"""Deep diver detection (DDD): the dissertation's CNN (Ch. 2 'CNN-based Model for Single Diver
Detection') as an ONNX model behind a `FunctionModel`, plus the multi-object mode.

ONNX contract (written by `training/ddd/export.py`): input `image` `(B, 3, 224, 224) float32` RGB
in [0, 1] (the whole frame or a region, squashed to 224×224, bilinear / area); outputs `scores`
`(B, 2)` per-class presence probabilities (diver, robot) and `boxes` `(B, 2, 4)` the box of each
class, normalised (x1, y1, x2, y2) of the input.

Modes (param `mode`):
- `single` (the published model): one pass over the frame; each class whose score ≥
  `score_threshold` yields its regressed box.
- `multi` (the published multi-object variant with a different region selector): class-agnostic
  proposals — **graph-based segmentation (Felzenszwalb–Huttenlocher, skimage) of a down-scaled frame
  at three scales, each segment's box and the boxes of adjacent-segment merges, plus a coarse
  3-scale sliding-window grid**, ranked by an objectness proxy (colour contrast of the region to
  its surround) — Edge Boxes needs a structured-edge model file we do not have; each proposal is
  classified by the CNN (batched), the regressor refines its box inside the proposal, then
  per-class non-maximum suppression (IoU `nms_iou`). The whole frame is always one proposal.
Output `boxes`: `[{"label", "score", "box": [x, y, w, h]}]` in input pixels, best first.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import cv2
import numpy as np

CLASSES = ("diver", "robot")
NET = 224
MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / "ddd"
ONNX_PATH = MODEL_DIR / "model.onnx"
META_PATH = MODEL_DIR / "ddd.json"


# -- geometry --------------------------------------------------------------------------------------


def iou_xywh(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of `(n, 4)` and `(m, 4)` [x, y, w, h] boxes → `(n, m)`."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    ax2, ay2 = a[:, 0] + a[:, 2], a[:, 1] + a[:, 3]
    bx2, by2 = b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    iw = np.clip(np.minimum(ax2[:, None], bx2[None]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(ay2[:, None], by2[None]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = iw * ih
    union = (a[:, 2] * a[:, 3])[:, None] + (b[:, 2] * b[:, 3])[None] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def nms(boxes: np.ndarray, scores: np.ndarray, iou: float = 0.45) -> list[int]:
    """Greedy non-maximum suppression over `(n, 4)` [x, y, w, h]; returns kept indices, best first."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    order = list(np.argsort(-np.asarray(scores, np.float64), kind="stable"))
    keep: list[int] = []
    while order:
        i = order.pop(0)
        keep.append(int(i))
        if order:
            ov = iou_xywh(boxes[i : i + 1], boxes[order])[0]
            order = [j for j, o in zip(order, ov) if o <= iou]
    return keep


# -- proposals -------------------------------------------------------------------------------------


def _contrast(lab: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> float:
    """Objectness proxy: Lab colour distance between a region and a ring around it."""
    H, W = lab.shape[:2]
    w, h = x1 - x0, y1 - y0
    X0, Y0 = max(0, x0 - w // 2), max(0, y0 - h // 2)
    X1, Y1 = min(W, x1 + w // 2), min(H, y1 + h // 2)
    inner = lab[y0:y1, x0:x1].reshape(-1, 3)
    outer = lab[Y0:Y1, X0:X1].reshape(-1, 3)
    n_in, n_out = len(inner), len(outer) - len(inner)
    if n_in == 0 or n_out <= 0:
        return 0.0
    ring_mean = (outer.sum(0) - inner.sum(0)) / n_out
    return float(np.linalg.norm(inner.mean(0) - ring_mean) + inner.std(0).mean() * 0.5)


def propose(image: np.ndarray, max_proposals: int = 24, work: int = 160) -> np.ndarray:
    """Class-agnostic region proposals `(n, 4)` [x, y, w, h] in input pixels (see module docstring)."""
    from skimage.segmentation import felzenszwalb

    H, W = image.shape[:2]
    s = work / max(H, W)
    small = cv2.resize(image, (max(8, int(W * s)), max(8, int(H * s))), interpolation=cv2.INTER_AREA)
    h, w = small.shape[:2]
    lab = cv2.cvtColor(small, cv2.COLOR_RGB2LAB).astype(np.float32)
    cands: list[tuple[int, int, int, int]] = []
    for scale in (100, 300, 800):
        seg = felzenszwalb(small, scale=scale, sigma=0.8, min_size=int(0.002 * h * w) + 10)
        n = int(seg.max()) + 1
        ys, xs = np.indices(seg.shape)
        x0 = np.full(n, w)
        y0 = np.full(n, h)
        x1 = np.zeros(n, int)
        y1 = np.zeros(n, int)
        np.minimum.at(x0, seg.ravel(), xs.ravel())
        np.minimum.at(y0, seg.ravel(), ys.ravel())
        np.maximum.at(x1, seg.ravel(), xs.ravel() + 1)
        np.maximum.at(y1, seg.ravel(), ys.ravel() + 1)
        for i in range(n):
            cands.append((int(x0[i]), int(y0[i]), int(x1[i]), int(y1[i])))
        # adjacent-segment merges (one hierarchical step)
        pairs = set()
        a, b = seg[:, :-1].ravel(), seg[:, 1:].ravel()
        m = a != b
        pairs.update(zip(np.minimum(a[m], b[m]).tolist(), np.maximum(a[m], b[m]).tolist()))
        a, b = seg[:-1].ravel(), seg[1:].ravel()
        m = a != b
        pairs.update(zip(np.minimum(a[m], b[m]).tolist(), np.maximum(a[m], b[m]).tolist()))
        for i, j in pairs:
            cands.append((min(x0[i], x0[j]), min(y0[i], y0[j]), max(x1[i], x1[j]), max(y1[i], y1[j])))
    for frac in (0.3, 0.5, 0.7):
        bw, bh = int(w * frac), int(h * frac)
        for yy in np.linspace(0, h - bh, 3).astype(int):
            for xx in np.linspace(0, w - bw, 3).astype(int):
                cands.append((xx, yy, xx + bw, yy + bh))
    boxes, scores = [], []
    seen = set()
    for x0_, y0_, x1_, y1_ in cands:
        bw, bh = x1_ - x0_, y1_ - y0_
        if bw < 4 or bh < 4 or bw * bh < 0.003 * w * h or bw * bh > 0.9 * w * h or max(bw / bh, bh / bw) > 5:
            continue
        key = (x0_ // 2, y0_ // 2, x1_ // 2, y1_ // 2)
        if key in seen:
            continue
        seen.add(key)
        # context margin: the classifier was trained on regions ~1–3× the object
        mx, my = int(0.15 * bw) + 1, int(0.15 * bh) + 1
        X0, Y0, X1, Y1 = max(0, x0_ - mx), max(0, y0_ - my), min(w, x1_ + mx), min(h, y1_ + my)
        boxes.append([X0, Y0, X1 - X0, Y1 - Y0])
        scores.append(_contrast(lab, x0_, y0_, x1_, y1_))
    if not boxes:
        return np.array([[0, 0, W, H]], np.float64)
    boxes_a = np.asarray(boxes, np.float64)
    keep = nms(boxes_a, np.asarray(scores), 0.7)[:max_proposals]
    out = boxes_a[keep] / s
    out[:, 2] = np.minimum(out[:, 2], W - out[:, 0])
    out[:, 3] = np.minimum(out[:, 3], H - out[:, 1])
    return out


# -- the model -------------------------------------------------------------------------------------


def preprocess(image: np.ndarray, region: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """`(H, W, 3) uint8 RGB` (+ optional [x, y, w, h] region) → `(3, 224, 224) float32` in [0, 1]."""
    if region is not None:
        x, y, w, h = (int(round(v)) for v in region)
        image = image[max(0, y) : y + max(1, h), max(0, x) : x + max(1, w)]
    h, w = image.shape[:2]
    interp = cv2.INTER_AREA if w > NET or h > NET else cv2.INTER_LINEAR
    x = cv2.resize(image, (NET, NET), interpolation=interp).astype(np.float32) / 255.0
    return np.ascontiguousarray(x.transpose(2, 0, 1))


class DDDetector:
    """onnxruntime session (created lazily, thread-safe) + pre/post-processing."""

    def __init__(self, path: Path = ONNX_PATH, threads: int = 1) -> None:
        self.path = Path(path)
        self.threads = threads
        self._sess = None
        self._lock = threading.Lock()

    def session(self):
        if self._sess is None:
            with self._lock:
                if self._sess is None:
                    try:
                        import onnxruntime as ort
                    except ImportError as exc:  # pragma: no cover
                        raise RuntimeError("the ddd model needs onnxruntime (pip install onnxruntime)") from exc
                    if not self.path.is_file():
                        raise RuntimeError(f"ddd weights {self.path} are missing (train with training/ddd)")
                    so = ort.SessionOptions()
                    so.intra_op_num_threads = self.threads
                    so.inter_op_num_threads = 1
                    self._sess = ort.InferenceSession(str(self.path), so, providers=["CPUExecutionProvider"])
        return self._sess

    def run(self, batch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`(B, 3, 224, 224)` → `(scores (B, 2), boxes (B, 2, 4))`."""
        scores, boxes = self.session().run(["scores", "boxes"], {"image": batch.astype(np.float32)})
        return scores, boxes

    def detect(self, image: np.ndarray, mode: str = "single", score_threshold: float = 0.5,
               nms_iou: float = 0.45, max_proposals: int = 24, batch: int = 16) -> list[dict[str, Any]]:
        H, W = image.shape[:2]
        if mode == "single":
            regions = np.array([[0, 0, W, H]], np.float64)
        elif mode == "multi":
            regions = np.vstack([[[0, 0, W, H]], propose(image, max_proposals)])
        else:
            raise ValueError("mode must be 'single' or 'multi'")
        S, B = [], []
        for k in range(0, len(regions), batch):
            x = np.stack([preprocess(image, r) for r in regions[k : k + batch]])
            s, b = self.run(x)
            S.append(s)
            B.append(b)
        scores, boxes = np.concatenate(S), np.concatenate(B)
        out: list[dict[str, Any]] = []
        for c, label in enumerate(CLASSES):
            sel = np.nonzero(scores[:, c] >= score_threshold)[0]
            if not len(sel):
                continue
            r = regions[sel]
            nb = boxes[sel, c]
            x1 = r[:, 0] + np.clip(nb[:, 0], 0, 1) * r[:, 2]
            y1 = r[:, 1] + np.clip(nb[:, 1], 0, 1) * r[:, 3]
            x2 = r[:, 0] + np.clip(nb[:, 2], 0, 1) * r[:, 2]
            y2 = r[:, 1] + np.clip(nb[:, 3], 0, 1) * r[:, 3]
            xywh = np.stack([x1, y1, np.maximum(x2 - x1, 1), np.maximum(y2 - y1, 1)], 1)
            sc = scores[sel, c]
            for i in nms(xywh, sc, nms_iou) if mode == "multi" else [int(np.argmax(sc))]:
                out.append({"label": label, "score": round(float(sc[i]), 4),
                            "box": [round(float(v), 1) for v in xywh[i]]})
        out.sort(key=lambda d: -d["score"])
        return out


def read_meta() -> dict[str, Any]:
    """The card fields written by training/ddd (architecture, training, metrics); {} when absent."""
    try:
        return json.loads(META_PATH.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
