"""Pre/post-processing shared by every network: value ranges, resize, letterbox, overlap tiling.

All functions are pure. Images are `(H, W, C) uint8`; tensors are `(1, C, H, W) float32`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np


def to_tensor(image: np.ndarray, value_range: tuple[float, float] = (0.0, 1.0)) -> np.ndarray:
    """`(H, W, C) uint8` → `(1, C, H, W) float32` scaled linearly from [0, 255] to `value_range`."""
    lo, hi = value_range
    x = image.astype(np.float32) * ((hi - lo) / 255.0) + lo
    if x.ndim == 2:
        x = x[..., None]
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None])


def from_tensor(t: np.ndarray, value_range: tuple[float, float] = (0.0, 1.0)) -> np.ndarray:
    """`(1, C, H, W)` or `(C, H, W)` float → `(H, W, C) uint8` (C=1 squeezed to `(H, W)`)."""
    if t.ndim == 4:
        t = t[0]
    lo, hi = value_range
    x = (t.transpose(1, 2, 0) - lo) * (255.0 / (hi - lo))
    x = np.clip(np.rint(x), 0, 255).astype(np.uint8)
    return x[..., 0] if x.shape[2] == 1 else x


def resize(image: np.ndarray, size: tuple[int, int], interpolation: int | None = None) -> np.ndarray:
    """Resize to `size = (width, height)`; area filter when shrinking, bicubic when growing."""
    w, h = size
    if image.shape[1] == w and image.shape[0] == h:
        return image
    if interpolation is None:
        interpolation = cv2.INTER_AREA if w * h < image.shape[0] * image.shape[1] else cv2.INTER_CUBIC
    return cv2.resize(image, (w, h), interpolation=interpolation)


@dataclass(frozen=True)
class Letterbox:
    scale: float
    pad_x: int
    pad_y: int
    src_size: tuple[int, int]  # (width, height) of the original image


def letterbox(image: np.ndarray, size: tuple[int, int], fill: int = 0) -> tuple[np.ndarray, Letterbox]:
    """Fit `image` into `size = (W, H)` keeping aspect ratio, padding with `fill`."""
    W, H = size
    h, w = image.shape[:2]
    s = min(W / w, H / h)
    nw, nh = max(1, round(w * s)), max(1, round(h * s))
    scaled = resize(image, (nw, nh))
    px, py = (W - nw) // 2, (H - nh) // 2
    out = np.full((H, W) + image.shape[2:], fill, dtype=image.dtype)
    out[py : py + nh, px : px + nw] = scaled
    return out, Letterbox(s, px, py, (w, h))


def unletterbox(image: np.ndarray, box: Letterbox, scale: float = 1.0) -> np.ndarray:
    """Undo `letterbox` on a network output that is `scale` × the network input size."""
    w, h = box.src_size
    nw, nh = max(1, round(w * box.scale)), max(1, round(h * box.scale))
    px, py = round(box.pad_x * scale), round(box.pad_y * scale)
    crop = image[py : py + round(nh * scale), px : px + round(nw * scale)]
    return resize(crop, (round(w * scale), round(h * scale)))


def _ramp(n: int, overlap: int) -> np.ndarray:
    """1-D blending weight: linear ramps of length `overlap` at both ends, 1 in the middle."""
    w = np.ones(n, np.float32)
    if overlap > 0:
        r = (np.arange(overlap, dtype=np.float32) + 0.5) / overlap
        w[:overlap] = np.minimum(w[:overlap], r)
        w[-overlap:] = np.minimum(w[-overlap:], r[::-1])
    return w


def tile_starts(length: int, tile: int, overlap: int) -> list[int]:
    """Start offsets of tiles of size `tile` covering `[0, length)` with at least `overlap` overlap."""
    if length <= tile:
        return [0]
    stride = max(1, tile - overlap)
    starts = list(range(0, length - tile + 1, stride))
    if starts[-1] != length - tile:
        starts.append(length - tile)
    return starts


def _weights(n: int, ov: int, first: bool, last: bool) -> np.ndarray:
    """Ramp weights for one tile axis that fade only where the tile overlaps a neighbour."""
    w = _ramp(n, ov)
    if first and ov:
        w[:ov] = 1.0
    if last and ov:
        w[-ov:] = 1.0
    return w


def tiled_multi(
    image: np.ndarray,
    tile: tuple[int, int],
    fn: Callable[[np.ndarray], list[np.ndarray]],
    overlap: int = 32,
) -> list[np.ndarray]:
    """Run `fn` over overlapping tiles of `tile = (W, H)` and blend each output with linear ramps.

    `fn` maps a `(th, tw, C)` tile to a list of `(th*s_k, tw*s_k, C_k)` arrays; each output's
    integer scale `s_k` is read from its shape (super-resolution heads). Inputs smaller than a
    tile are padded by reflection and cropped back, so a fixed-size network accepts any size.
    Returns float32 `(H*s_k, W*s_k, C_k)` arrays.
    """
    tw, th = tile
    h, w = image.shape[:2]
    pad_h, pad_w = max(0, th - h), max(0, tw - w)
    if pad_h or pad_w:
        pads = ((0, pad_h), (0, pad_w)) + ((0, 0),) * (image.ndim - 2)
        image = np.pad(image, pads, mode="reflect" if min(h, w) > 1 else "edge")
    H, W = image.shape[:2]
    ov = min(overlap, tw // 2, th // 2)
    ys, xs = tile_starts(H, th, ov), tile_starts(W, tw, ov)
    accs: list[np.ndarray] = []
    wsum: list[np.ndarray] = []
    scales: list[int] = []
    for y in ys:
        for x in xs:
            outs = [np.asarray(o, np.float32) for o in fn(image[y : y + th, x : x + tw])]
            for k, out in enumerate(outs):
                if out.ndim == 2:
                    out = out[..., None]
                if len(accs) <= k:
                    s = max(1, round(out.shape[0] / th))
                    scales.append(s)
                    accs.append(np.zeros((H * s, W * s, out.shape[2]), np.float32))
                    wsum.append(np.zeros((H * s, W * s), np.float32))
                s = scales[k]
                wy = _weights(th * s, ov * s, y == ys[0], y == ys[-1])
                wx = _weights(tw * s, ov * s, x == xs[0], x == xs[-1])
                wgt = np.outer(wy, wx)
                accs[k][y * s : (y + th) * s, x * s : (x + tw) * s] += out * wgt[..., None]
                wsum[k][y * s : (y + th) * s, x * s : (x + tw) * s] += wgt
    return [(acc / np.maximum(ws, 1e-8)[..., None])[: h * s, : w * s] for acc, ws, s in zip(accs, wsum, scales)]


def tiled(
    image: np.ndarray,
    tile: tuple[int, int],
    fn: Callable[[np.ndarray], np.ndarray],
    overlap: int = 32,
) -> np.ndarray:
    """Single-output form of `tiled_multi`."""
    return tiled_multi(image, tile, lambda t: [fn(t)], overlap)[0]
