"""Deep diver detection (DDD): the dissertation's CNN (Ch. 2 'CNN-based Model for Single Diver
Detection') and its multi-object mode, as the `ddd` decoder: `app/models/ddd/card.json` names it
(`"decoder": "ddd"`) and `OnnxModel` runs the network (`prepare` → network → `decode`).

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

import threading
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.core.values import Boxes, nms_indices, xywh_to_xyxy
from app.inference.base import ParamError
from app.inference.card import ModelCard
from app.inference.decoders import DecodeInput, Decoder

CLASSES = ("diver", "robot")
NET = 224
MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / "ddd"
ONNX_PATH = MODEL_DIR / "model.onnx"
CARD_PATH = MODEL_DIR / "card.json"
META_PATH = CARD_PATH  #: where `seascope bench follow --write-card` stores the measured metrics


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
        pairs: set[tuple[int, int]] = set()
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
    keep = nms_indices(xywh_to_xyxy(boxes_a), np.asarray(scores), 0.7)[:max_proposals]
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
    net_in = cv2.resize(image, (NET, NET), interpolation=interp).astype(np.float32) / 255.0
    return np.ascontiguousarray(net_in.transpose(2, 0, 1))


def _check_params(params: dict[str, Any]) -> None:
    if params["mode"] not in ("single", "multi"):
        raise ParamError("mode must be 'single' or 'multi'")
    if not 0.0 <= params["score_threshold"] <= 1.0 or not 0.0 < params["nms_iou"] <= 1.0:
        raise ParamError("score_threshold in [0, 1] and nms_iou in (0, 1] required")


def regions_for(image: np.ndarray, mode: str, max_proposals: int = 24) -> np.ndarray:
    """`(B, 4)` [x, y, w, h] regions the CNN looks at: the whole frame, plus the proposals in `multi` mode."""
    H, W = image.shape[:2]
    if mode == "single":
        return np.array([[0, 0, W, H]], np.float64)
    if mode == "multi":
        return np.vstack([[[0, 0, W, H]], propose(image, max_proposals)])
    raise ValueError("mode must be 'single' or 'multi'")


def prepare(image: np.ndarray, card: ModelCard, params: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
    """Decoder input: every region squashed to 224² → `(B, 3, 224, 224)` float32 in [0, 1]."""
    _check_params(params)
    regions = regions_for(image, params["mode"], max(1, int(params["max_proposals"])))
    return np.stack([preprocess(image, r) for r in regions]), {"regions": regions}


def decode_boxes(raw: list[np.ndarray], card: ModelCard, inp: DecodeInput) -> Boxes:
    """Raw `scores (B, 2)`, `boxes (B, 2, 4)` of the prepared regions → `Boxes` in input pixels."""
    scores, boxes = raw[0], raw[1]
    p = inp.params
    return Boxes.from_ddd(
        inp.context["regions"],
        scores,
        boxes,
        CLASSES,
        p["score_threshold"],
        p["nms_iou"] if p["mode"] == "multi" else None,
    )


def decode(raw: list[np.ndarray], card: ModelCard, inp: DecodeInput) -> dict[str, Any]:
    """The `ddd` decoder: `{"boxes": [{"label", "score", "box": [x, y, w, h]}]}`, best first."""
    boxes = decode_boxes(raw, card, inp).sorted_by_confidence(decimals=4)
    return {"boxes": boxes.to_json(box_decimals=1, score_decimals=4)}


DECODER = Decoder("ddd", decode, prepare)


class DDDetector:
    """The shipped `ddd` model outside a registry (benches): its card's `OnnxModel` (backend
    selection and thread budget like every ONNX model) behind the old `detect` call."""

    def __init__(self, path: Path = ONNX_PATH, threads: int = 1) -> None:
        self.path = Path(path)
        self.threads = threads
        self._model: Any = None  # the OnnxModel, loaded on first use
        self._lock = threading.Lock()

    def model(self):
        with self._lock:
            if self._model is None:
                if not self.path.is_file():
                    raise RuntimeError(f"ddd weights {self.path} are missing (train with training/ddd)")
                from app.inference.onnx_model import OnnxModel

                card = ModelCard.model_validate_json(CARD_PATH.read_text(encoding="utf-8"))
                self._model = OnnxModel(card, self.path, self.threads)
            return self._model

    def detect(
        self,
        image: np.ndarray,
        mode: str = "single",
        score_threshold: float = 0.5,
        nms_iou: float = 0.45,
        max_proposals: int = 24,
    ) -> list[dict[str, Any]]:
        """`[{"label", "score", "box": [x, y, w, h]}]` in input pixels, best first."""
        return self.model().predict(
            image, mode=mode, score_threshold=score_threshold, nms_iou=nms_iou, max_proposals=max_proposals
        )["boxes"]
