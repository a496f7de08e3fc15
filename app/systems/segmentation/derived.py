"""Saliency and diver/robot boxes derived from a SUIM segmenter's 8-class softmax (Islam 2021 Ch. 8):
the `suim_saliency` and `suim_boxes` decoders.

A card with one of these decoders runs the same SUIM ONNX network as the `suim` decoder (contract in
:mod:`app.systems.segmentation.decode`: outputs `probs5`, `probs8`); it names the segmenter's weights
file through ``weights_from`` (:class:`app.inference.card.ModelCard`), so no weights are duplicated.
With a card field ``tta`` (and param ``tta`` on) the softmax these decoders read is the mean over the
test-time views (`app.inference.tta`, run by `OnnxModel` before the decoder); live per-frame runs
(streams, the dashboard player, diver following) turn it off.

- `suim_saliency` — the SUIM-derived saliency of the dissertation (HD = RO = FV = WR = 1, the
  targets SVAM-Net's SUIM training uses): ``s = p(HD) + p(RO) + p(FV) + p(WR)`` of the softmax head,
  plus ``reefs × p(RI)`` (param, default 0: reefs are not salient in the SUIM rule, but the UFO-120
  masks often mark a reef that fills the frame). Divided by ``max(peak, norm_floor)`` (the per-image
  max normalisation of SVAM-Net's inference; the floor keeps an image without objects dark).
  Output ``saliency`` ``(H, W) uint8`` at the input size (bilinear).
- `suim_boxes` — the ground-truth box rule of the SUIM tasks (connected HD / RO components,
  :func:`app.metrics.detect_eval.boxes_from_labels`) applied to the arg-max labels at network size:
  8-connected components of at least ``min_area`` × the frame, ``score`` = mean class probability
  over the component, kept when ≥ ``score_threshold``. Output ``boxes`` in the REST / CLI format
  (``label`` diver | robot, ``score``, ``box`` = [x, y, w, h] input pixels), best first.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from app.core.values import Boxes
from app.frames import check_rgb
from app.inference.base import ParamError
from app.inference.card import ModelCard
from app.inference.decoders import DecodeInput, Decoder
from app.metrics.segmentation import SUIM_CODES

SALIENT = tuple(SUIM_CODES.index(c) for c in ("HD", "RO", "FV", "WR"))  #: softmax channels summed
REEF = SUIM_CODES.index("RI")
BOX_CLASSES = ((SUIM_CODES.index("HD"), "diver"), (SUIM_CODES.index("RO"), "robot"))


def _network_input(image: np.ndarray, card: ModelCard) -> np.ndarray:
    """`(H, W, 3) uint8 RGB` → `(1, 3, h, w)` float32 in [0, 1] at the card's network size (area resize)."""
    check_rgb(image)
    w, h = card.inputs[0].network_size or image.shape[1::-1]
    x = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None])


def _probs8(raw: list[np.ndarray]) -> np.ndarray:
    """The softmax head `(8, h, w)` float32 of the first batch row."""
    p = np.asarray(raw[1][0], np.float32)
    if p.ndim != 3 or p.shape[0] != 8:
        raise ValueError(f"expected the SUIM 8-class head (1, 8, h, w), got {np.asarray(raw[1]).shape}")
    return p


# -- saliency -------------------------------------------------------------------------------------


def saliency_from_probs8(probs8: np.ndarray, reefs: float = 0.0, norm_floor: float = 0.25) -> np.ndarray:
    """`(8, h, w)` softmax → `(h, w)` float32 saliency in [0, 1] (see the module docstring)."""
    p = np.asarray(probs8, np.float32)
    s = p[list(SALIENT)].sum(axis=0)
    if reefs:
        s = s + float(reefs) * p[REEF]
    s = np.clip(s, 0.0, 1.0)
    return s / max(float(s.max()), float(norm_floor))


def prepare_saliency(image: np.ndarray, card: ModelCard, params: dict[str, Any]) -> tuple[np.ndarray, dict]:
    if not 0.0 <= float(params["reefs"]) <= 1.0:
        raise ParamError("reefs must be in [0, 1]")
    if not 0.0 < float(params["norm_floor"]) <= 1.0:
        raise ParamError("norm_floor must be in (0, 1] (1 = no per-image normalisation)")
    return _network_input(image, card), {}


def decode_saliency(raw: list[np.ndarray], card: ModelCard, inp: DecodeInput) -> dict[str, Any]:
    s = saliency_from_probs8(_probs8(raw), float(inp.params["reefs"]), float(inp.params["norm_floor"]))
    H, W = inp.image.shape[:2]
    s = cv2.resize(s, (W, H), interpolation=cv2.INTER_LINEAR)
    return {"saliency": np.clip(np.rint(s * 255.0), 0, 255).astype(np.uint8)}


# -- boxes ----------------------------------------------------------------------------------------


def boxes_from_probs8(
    probs8: np.ndarray, size: tuple[int, int], min_area: float = 0.005, score_threshold: float = 0.5
) -> Boxes:
    """`(8, h, w)` softmax → diver / robot `Boxes` in pixels of an input of ``size = (W, H)``."""
    p = np.asarray(probs8, np.float32)
    labels = np.argmax(p, axis=0)
    h, w = labels.shape
    sx, sy = size[0] / w, size[1] / h
    xywh, scores, names = [], [], []
    for idx, name in BOX_CLASSES:
        n, cc, stats, _ = cv2.connectedComponentsWithStats((labels == idx).astype(np.uint8), connectivity=8)
        for i in range(1, n):
            if stats[i, cv2.CC_STAT_AREA] < min_area * h * w:
                continue
            score = float(p[idx][cc == i].mean())
            if score < score_threshold:
                continue
            x, y, bw, bh = (int(v) for v in stats[i, :4])
            xywh.append([x * sx, y * sy, bw * sx, bh * sy])
            scores.append(score)
            names.append(name)
    if not xywh:
        return Boxes.empty()
    return Boxes.from_xywh(np.asarray(xywh, np.float64), scores, labels=names)


def prepare_boxes(image: np.ndarray, card: ModelCard, params: dict[str, Any]) -> tuple[np.ndarray, dict]:
    if not 0.0 <= float(params["min_area"]) < 1.0:
        raise ParamError("min_area (a fraction of the frame) must be in [0, 1)")
    if not 0.0 <= float(params["score_threshold"]) <= 1.0:
        raise ParamError("score_threshold must be in [0, 1]")
    return _network_input(image, card), {}


def decode_boxes(raw: list[np.ndarray], card: ModelCard, inp: DecodeInput) -> dict[str, Any]:
    H, W = inp.image.shape[:2]
    boxes = boxes_from_probs8(
        _probs8(raw), (W, H), float(inp.params["min_area"]), float(inp.params["score_threshold"])
    ).sorted_by_confidence(decimals=4)
    return {"boxes": boxes.to_json(box_decimals=1, score_decimals=4)}


SALIENCY_DECODER = Decoder("suim_saliency", decode_saliency, prepare_saliency)
BOXES_DECODER = Decoder("suim_boxes", decode_boxes, prepare_boxes)
