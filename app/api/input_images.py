"""Uploaded images for the detection routes: decoded (pixel limit included) and at least a few pixels
a side, since the detectors' letterboxing breaks on degenerate frames (a 1×1 image made DDD's multi
mode raise inside OpenCV, and a 1-px-wide one left the mediapipe hand graph failing for good)."""

from __future__ import annotations

import numpy as np

from app.inference.base import ParamError
from app.media import decode_image

MIN_SIDE = 16


def decode_for_detection(data: bytes, task: str) -> np.ndarray:
    """RGB image from upload bytes; 422 when a side is under `MIN_SIDE` px (415 / 413 from decoding)."""
    image = decode_image(data)
    h, w = image.shape[:2]
    if min(h, w) < MIN_SIDE:
        raise ParamError(f"image of {w}x{h} is too small for {task} (at least {MIN_SIDE} px a side)")
    return image
