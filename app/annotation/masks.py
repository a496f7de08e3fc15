"""Mask encodings on the wire and on disk: lossless PNG, run-length deltas, image decoding.

All masks are ``(H, W) uint8`` (see :mod:`app.annotation.labels`).
"""

from __future__ import annotations

import base64
import struct
import zlib

import cv2
import numpy as np


class MaskError(ValueError):
    """A mask payload that cannot be decoded or does not fit the item (→ 422)."""


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


def encode_png(mask: np.ndarray, level: int = 1) -> bytes:
    """``(H, W) uint8`` → 8-bit grayscale PNG (filter 0, zlib ``level``).

    Masks are long runs, so unfiltered rows + fast deflate are as small as libpng's adaptive
    filters and ~6× faster (a 1920×1080 mask: ~8 ms instead of ~60 ms with cv2 here)."""
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    if m.ndim != 2:
        raise MaskError(f"mask must be (H, W), got {m.shape}")
    h, w = m.shape
    raw = np.zeros((h, w + 1), np.uint8)
    raw[:, 1:] = m
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
        + _chunk(b"IDAT", zlib.compress(raw.tobytes(), level))
        + _chunk(b"IEND", b"")
    )


def decode_png(data: bytes) -> np.ndarray:
    """PNG bytes → ``(H, W) uint8``. Gray PNGs are taken as-is; RGB(A) ones (a browser canvas) carry the
    label in the red channel."""
    arr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if arr is None:
        raise MaskError("mask is not a decodable PNG")
    if arr.dtype != np.uint8:
        raise MaskError(f"mask PNG must be 8-bit, got {arr.dtype}")
    if arr.ndim == 3:
        arr = arr[..., 2]  # BGR(A) → R
    return np.ascontiguousarray(arr)


def rle_decode(runs: list, w: int, h: int) -> np.ndarray:
    """``[value, count, value, count, …]`` row-major over a ``w × h`` rect → ``(h, w) uint8``."""
    r = np.asarray(runs, dtype=np.int64).reshape(-1, 2) if len(runs) else np.zeros((0, 2), np.int64)
    if r.size and (r[:, 0].min() < 0 or r[:, 0].max() > 255 or r[:, 1].min() < 0):
        raise MaskError("RLE values must be 0..255 with non-negative counts")
    if int(r[:, 1].sum()) != w * h:
        raise MaskError(f"RLE covers {int(r[:, 1].sum())} pixels, rect has {w * h}")
    return np.repeat(r[:, 0].astype(np.uint8), r[:, 1]).reshape(h, w)


def rle_encode(mask: np.ndarray) -> list[int]:
    flat = np.asarray(mask, np.uint8).ravel()
    if flat.size == 0:
        return []
    idx = np.flatnonzero(np.diff(flat)) + 1
    starts = np.concatenate([[0], idx])
    counts = np.diff(np.concatenate([starts, [flat.size]]))
    return np.stack([flat[starts], counts], 1).ravel().astype(int).tolist()


def apply_patch(base: np.ndarray, patch: np.ndarray, x: int, y: int) -> np.ndarray:
    h, w = patch.shape
    H, W = base.shape
    if x < 0 or y < 0 or x + w > W or y + h > H:
        raise MaskError(f"delta rect {x},{y},{w}x{h} lies outside the {W}x{H} mask")
    out = base.copy()
    out[y : y + h, x : x + w] = patch
    return out


def decode_payload(payload: dict, base: np.ndarray) -> np.ndarray:
    """A JSON save body → the full new mask.

    ``{"png": b64}`` (full mask), ``{"rect": [x, y, w, h], "png": b64}`` or ``{"rect": …, "rle": […]}``
    (a delta applied to the base version), or ``{"patches": [{rect, rle|png}, …]}``.
    """
    patches = payload.get("patches")
    if patches is None:
        patches = [payload]
    out = base
    for p in patches:
        if "rle" in p:
            if "rect" not in p:
                raise MaskError("an RLE delta needs a rect")
            x, y, w, h = (int(v) for v in p["rect"])
            patch = rle_decode(p["rle"], w, h)
        elif "png" in p:
            try:
                patch = decode_png(base64.b64decode(p["png"]))
            except (ValueError, TypeError) as exc:
                raise MaskError(f"bad base64 PNG: {exc}") from None
            x, y = (int(v) for v in p.get("rect", (0, 0))[:2])
        else:
            raise MaskError("a save body needs 'png' or 'rle'")
        if "rect" not in p and patch.shape != base.shape:
            raise MaskError(f"full mask is {patch.shape[1]}x{patch.shape[0]}, item is {base.shape[1]}x{base.shape[0]}")
        out = apply_patch(out, patch, x, y)
    return out


def read_image_rgb(path) -> np.ndarray:
    arr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if arr is None:
        raise MaskError(f"cannot read image {path}")
    return cv2.cvtColor(arr, cv2.COLOR_BGR2RGB)
