"""Turning typed outputs into files and JSON (one place, shared by REST, CLI and jobs)."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from app.inference.card import OutputSpec

IMAGE_KINDS = ("image", "mask", "score_map")


def is_image_output(spec: OutputSpec | None, value: Any) -> bool:
    return spec is not None and spec.kind in IMAGE_KINDS and isinstance(value, np.ndarray) and value.ndim in (2, 3)


def to_uint8(value: np.ndarray, kind: str) -> np.ndarray:
    """Image-like output → uint8 `(H, W)` or `(H, W, 3)` RGB; score maps in [0, 1] become 0..255."""
    if value.dtype == np.uint8:
        return value
    if kind == "score_map" or value.dtype.kind == "f":
        return np.clip(np.rint(value.astype(np.float32) * 255.0), 0, 255).astype(np.uint8)
    return np.clip(value, 0, 255).astype(np.uint8)


def encode(value: np.ndarray, kind: str, fmt: str = "png", quality: int = 90) -> bytes:
    img = to_uint8(value, kind)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    if fmt == "png":
        ok, buf = cv2.imencode(".png", img)
    elif fmt in ("jpg", "jpeg"):
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    else:
        raise ValueError(f"unsupported output format {fmt!r} (png, jpeg)")
    if not ok:  # pragma: no cover
        raise RuntimeError("image encoding failed")
    return buf.tobytes()


def jsonable(value: Any) -> Any:
    """numpy scalars/arrays, tuples and nested containers → JSON-safe Python (NaN/inf → None)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def split_outputs(
    outputs: dict[str, Any], specs: dict[str, OutputSpec]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Separate image-like outputs (written as PNG) from the rest (written as JSON)."""
    images: dict[str, np.ndarray] = {}
    data: dict[str, Any] = {}
    for name, value in outputs.items():
        if is_image_output(specs.get(name), value):
            images[name] = value
        else:
            data[name] = jsonable(value)
    return images, data
