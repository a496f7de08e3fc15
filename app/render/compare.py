"""Original-vs-processed compositions for the player: side by side and split slider.

Pure functions on `(H, W, 3) uint8 RGB` images; the processed image is resized to the original's
size first (SR outputs are larger), so both halves show the same scene region.
"""

from __future__ import annotations

import cv2
import numpy as np


def as_rgb(img: np.ndarray) -> np.ndarray:
    """Masks `(H, W)` and score maps become 3-channel for display."""
    if img.dtype != np.uint8:
        img = np.clip(np.rint(img.astype(np.float32) * 255.0), 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    return img


def _match(processed: np.ndarray, like: np.ndarray) -> np.ndarray:
    processed = as_rgb(processed)
    h, w = like.shape[:2]
    if processed.shape[:2] != (h, w):
        processed = cv2.resize(processed, (w, h), interpolation=cv2.INTER_AREA)
    return processed


def side_by_side(original: np.ndarray, processed: np.ndarray, gap: int = 4) -> np.ndarray:
    """`[original | processed]` with a dark gap; output `(H, 2W + gap, 3)`."""
    p = _match(processed, original)
    h = original.shape[0]
    sep = np.full((h, gap, 3), 20, np.uint8)
    return np.concatenate([original, sep, p], axis=1)


def split_view(original: np.ndarray, processed: np.ndarray, position: float, line: int = 2) -> np.ndarray:
    """Left of `position·W` the original, right of it the processed image, with a white divider."""
    p = _match(processed, original)
    w = original.shape[1]
    x = int(round(np.clip(position, 0.0, 1.0) * w))
    out = p.copy()
    out[:, :x] = original[:, :x]
    if line > 0:
        x0, x1 = max(0, x - line // 2), min(w, x + (line + 1) // 2)
        out[:, x0:x1] = 255
    return out


def label(img: np.ndarray, text: str, org: tuple[int, int] = (8, 22), scale: float = 0.55) -> np.ndarray:
    """Burn a small white label with a dark outline into a copy of `img`."""
    out = img.copy()
    cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def fit_to_aspect(img: np.ndarray, aspect: float, fill: int = 12) -> tuple[np.ndarray, tuple[int, int]]:
    """Pad `img` to width/height = `aspect` (centred, dark fill) so a viewport that stretches its
    background keeps the picture undistorted. Returns the padded image and the (x, y) offset of the
    original inside it (to map viewport clicks back to image pixels)."""
    h, w = img.shape[:2]
    if not np.isfinite(aspect) or aspect <= 0:
        return img, (0, 0)
    if w / h < aspect:  # viewport wider: pad left/right
        W = int(round(h * aspect))
        x0 = (W - w) // 2
        out = np.full((h, W, 3), fill, np.uint8)
        out[:, x0 : x0 + w] = img
        return out, (x0, 0)
    H = int(round(w / aspect))
    y0 = (H - h) // 2
    out = np.full((H, w, 3), fill, np.uint8)
    out[y0 : y0 + h] = img
    return out, (0, y0)
