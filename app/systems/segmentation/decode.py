"""The `suim` decoder: SUIM-Net ONNX outputs → SUIM mask + class shares (Ch. 8 SUIM-Net).

Any `app/models/<id>/card.json` with `"decoder": "suim"` is served by `OnnxModel` through this
decoder (backend selection and the thread budget included); no code names the model ids.

ONNX contract (written by `training.suim_train.ship`): one input `(1, 3, h, w)` float32 RGB in
[0, 1] at the card's `inputs[0].network_size = (w, h)`; outputs, in this order, `probs5`
`(1, 5, h, w)` sigmoid (RO, FV, HD, RI, WR) and `probs8` `(1, 8, h, w)` softmax (SUIM index order).
Outputs: `mask` — SUIM RGB codes `(H, W, 3) uint8` at the input size; `classes` — per-class pixel
shares. Params: `classes` 5 | 8 (the head), `threshold` for the 5-class sigmoid maps; `tta` where the
card declares test-time augmentation (card field `tta`): `OnnxModel` then hands `decode` the mean of
both heads' probabilities over the views (`app.inference.tta`) instead of one run's — the decoders
here (and in `derived`) are the same either way.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from app.core.values import Mask
from app.frames import check_rgb
from app.inference.base import ParamError
from app.inference.card import ModelCard
from app.inference.decoders import DecodeInput, Decoder
from app.metrics.segmentation import SUIM_CLASSES, SUIM_CODES
from app.systems.segmentation import suim

SUIM_PALETTE = np.array([c.rgb for c in SUIM_CLASSES], np.uint8)


def prepare(image: np.ndarray, card: ModelCard, params: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
    """Check the params; `(H, W, 3) uint8 RGB` → `(1, 3, h, w)` float32 in [0, 1] (area resize)."""
    check_rgb(image)
    if params["classes"] not in suim.CLASS_COUNTS:
        raise ParamError(f"classes must be 5 or 8, got {params['classes']}")
    if not 0.0 < params["threshold"] < 1.0:
        raise ParamError("threshold must be in (0, 1)")
    w, h = card.inputs[0].network_size or image.shape[1::-1]
    x = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None]), {}


def probabilities(raw: list[np.ndarray], classes: int, shape: tuple[int, int]) -> np.ndarray:
    """The chosen head's `(C, H, W)` float32 probabilities, resized (bilinear) to `shape = (H, W)`."""
    p5, p8 = raw[0], raw[1]
    p = (p5 if classes == 5 else p8)[0].transpose(1, 2, 0)
    H, W = shape
    p = cv2.resize(np.ascontiguousarray(p), (W, H), interpolation=cv2.INTER_LINEAR)
    return p.reshape(H, W, -1).transpose(2, 0, 1)


def mask_from_probs(probs: np.ndarray, threshold: float = 0.5) -> Mask:
    """Head probabilities → the SUIM label `Mask` (palette = the dataset's 3-bit RGB colours)."""
    return Mask(suim.labels_from_probs(probs, threshold), SUIM_PALETTE, tuple(SUIM_CODES))


def decode(raw: list[np.ndarray], card: ModelCard, inp: DecodeInput) -> dict[str, Any]:
    classes = inp.params["classes"]
    mask = mask_from_probs(probabilities(raw, classes, inp.image.shape[:2]), inp.params["threshold"])
    return {"mask": mask.to_rgb(), "classes": suim.class_shares(mask.class_id, classes)}


DECODER = Decoder("suim", decode, prepare)
