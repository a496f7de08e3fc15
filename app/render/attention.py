"""'Where to look' overlays: saliency, SUIM masks, class-aware saliency, RoI boxes, quality gauge.

Pure functions on `(H, W, 3) uint8 RGB` scenes (inputs are never modified).

- Saliency is rendered as in the dissertation's SVAM-Net figures (Ch. 1 Fig. 'SVAM-Net', Ch. 7
  'Qualitative evaluation'): saliency as *green intensity* plus *red contours* of the salient
  objects (external contours of the map thresholded at `threshold`, cv2.findContours).
- SUIM masks use the official 3-bit colours (Ch. 8 'Is Class-aware Saliency Estimation
  Feasible?', app.metrics.segmentation.SUIM_CLASSES); each class can be hidden.
- Class-aware saliency (same section) is the saliency restricted to the chosen SUIM classes; with
  no saliency map, the indicator of those classes is the class-aware saliency (segmentation as
  saliency, as in the dissertation's comparison figure).
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence

import cv2
import numpy as np

from app.core.values import normalize_saliency
from app.metrics.segmentation import SUIM_CLASSES, SUIM_CODES, rgb_to_suim

Box = tuple[int, int, int, int]  #: (x, y, w, h) in pixels
RED = (255, 0, 0)
ROI_COLOR = (255, 220, 0)


def saliency_map(sal: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Any saliency output (float [0, 1] or 8-bit, any size) → `(H, W) float32` in [0, 1] at `shape`."""
    s = normalize_saliency(sal)
    h, w = shape
    if s.shape != (h, w):
        s = cv2.resize(s, (w, h), interpolation=cv2.INTER_LINEAR)
    return np.clip(s, 0.0, 1.0)


def object_contours(sal: np.ndarray, threshold: float = 0.5) -> list[np.ndarray]:
    """External contours of `sal >= threshold` (the salient objects)."""
    binary = (np.asarray(sal) >= threshold).astype(np.uint8)
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return list(contours)


def saliency_overlay(
    image: np.ndarray,
    sal: np.ndarray,
    opacity: float = 0.6,
    threshold: float = 0.5,
    contours: bool = True,
    thickness: int = 2,
) -> np.ndarray:
    """Blend the green saliency layer `(0, 255·s, 0)` over `image` with `opacity`, then draw the red
    object contours: `out = (1 − opacity)·image + opacity·(0, 255·s, 0)`.

    `opacity` 0 gives the image, 1 the pure green map (the dissertation's rendering).
    """
    if not 0.0 <= opacity <= 1.0:
        raise ValueError(f"opacity must be in [0, 1], got {opacity}")
    s = saliency_map(sal, image.shape[:2])
    out = image.astype(np.float32) * (1.0 - opacity)
    out[..., 1] += opacity * 255.0 * s
    out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    if contours:
        cv2.drawContours(out, object_contours(s, threshold), -1, RED, thickness)
    return out


def suim_labels(mask: np.ndarray) -> np.ndarray:
    """SUIM mask (RGB codes, or already class indices `(H, W)`) → `(H, W) uint8` indices 0..7."""
    m = np.asarray(mask)
    return m.astype(np.uint8) if m.ndim == 2 else rgb_to_suim(m)


def class_shares(mask: np.ndarray) -> dict[str, float]:
    """Fraction of pixels per SUIM class code (all 8 codes, summing to 1)."""
    labels = suim_labels(mask)
    counts = np.bincount(labels.ravel(), minlength=len(SUIM_CLASSES))[: len(SUIM_CLASSES)]
    total = max(1, int(counts.sum()))
    return {code: float(c) / total for code, c in zip(SUIM_CODES, counts)}


def _indices(classes: Iterable[str | int]) -> list[int]:
    out = []
    for c in classes:
        if isinstance(c, str):
            if c not in SUIM_CODES:
                raise ValueError(f"unknown SUIM class {c!r}; classes: {', '.join(SUIM_CODES)}")
            out.append(SUIM_CODES.index(c))
        else:
            out.append(int(c))
    return out


def suim_overlay(
    image: np.ndarray, mask: np.ndarray, visible: Iterable[str | int] | None = None, opacity: float = 0.5
) -> np.ndarray:
    """Blend the official SUIM colour of each *visible* class over its pixels; hidden classes keep
    the image's pixels. `visible=None` shows all classes."""
    if not 0.0 <= opacity <= 1.0:
        raise ValueError(f"opacity must be in [0, 1], got {opacity}")
    labels = suim_labels(mask)
    h, w = image.shape[:2]
    if labels.shape != (h, w):
        labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
    show = np.zeros(len(SUIM_CLASSES), bool)
    show[_indices(range(len(SUIM_CLASSES)) if visible is None else visible)] = True
    palette = np.array([c.rgb for c in SUIM_CLASSES], np.float32)
    sel = show[labels]
    out = image.astype(np.float32)
    out[sel] = (1.0 - opacity) * out[sel] + opacity * palette[labels[sel]]
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def class_aware_saliency(mask: np.ndarray, classes: Iterable[str | int], sal: np.ndarray | None = None) -> np.ndarray:
    """`(H, W) float32` in [0, 1]: `sal` kept only on pixels of the chosen classes (0 elsewhere);
    without `sal`, the indicator of those classes."""
    labels = suim_labels(mask)
    keep = np.isin(labels, _indices(classes)).astype(np.float32)
    if sal is None:
        return keep
    return saliency_map(sal, labels.shape) * keep


def draw_rois(
    image: np.ndarray,
    boxes: Sequence[Box],
    color: tuple[int, int, int] = ROI_COLOR,
    thickness: int = 2,
    numbers: bool = True,
) -> np.ndarray:
    """Outline each RoI `(x, y, w, h)` and number it (1 = most salient) at its top-left corner."""
    out = image.copy()
    for i, (x, y, w, h) in enumerate(boxes):
        cv2.rectangle(out, (int(x), int(y)), (int(x + w - 1), int(y + h - 1)), color, thickness)
        if numbers:
            org = (int(x) + 4, int(y) + 16)
            cv2.putText(out, str(i + 1), org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(out, str(i + 1), org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1, cv2.LINE_AA)
    return out


def scale_boxes(boxes: Iterable[Sequence[float]], s: float) -> list[Box]:
    """Boxes found on a map scaled by `s` → boxes in the frame (divide by `s`)."""
    return [tuple(int(round(v / s)) for v in b) for b in boxes]  # type: ignore[misc]


def roi_at(boxes: Sequence[Box], x: float, y: float) -> int | None:
    """Index of the smallest box containing the point `(x, y)`, or None (what a click selects)."""
    hits = [(w * h, i) for i, (bx, by, w, h) in enumerate(boxes) if bx <= x < bx + w and by <= y < by + h]
    return min(hits)[1] if hits else None


def quality_gauge(
    value: float, vmin: float, vmax: float, threshold: float | None = None, size: tuple[int, int] = (240, 28)
) -> np.ndarray:
    """A horizontal gauge `(h, w, 3)`: dark track, bar filled to `value` (red below `threshold`,
    green at or above it), white marker at `threshold`. Values outside the range are clipped."""
    if vmax <= vmin:
        raise ValueError("vmax must be > vmin")
    w, h = size
    out = np.full((h, w, 3), 40, np.uint8)

    def col(v: float) -> int:
        return int(round((np.clip(v, vmin, vmax) - vmin) / (vmax - vmin) * (w - 1)))

    if np.isfinite(value):
        good = threshold is None or value >= threshold
        out[3 : h - 3, : col(value) + 1] = (60, 200, 90) if good else (220, 60, 50)
    if threshold is not None:
        x = col(threshold)
        out[:, max(0, x - 1) : x + 2] = 255
    return out


def legend_html(shares: dict[str, float], visible: Iterable[str], classes: Iterable[str] | None = None) -> str:
    """The SUIM legend as HTML rows: colour swatch, code, name, pixel share %; hidden classes dimmed."""
    vis = set(visible)
    rows = []
    for c in SUIM_CLASSES:
        if classes is not None and c.code not in set(classes):
            continue
        r, g, b = c.rgb
        style = "" if c.code in vis else "opacity:0.35;text-decoration:line-through;"
        rows.append(
            f'<div style="display:flex;align-items:center;gap:6px;font-size:12px;{style}">'
            f'<span style="display:inline-block;width:14px;height:14px;border:1px solid #888;'
            f'background:rgb({r},{g},{b})"></span>'
            f"<b>{c.code}</b> {html.escape(c.name)}"
            f'<span style="margin-left:auto">{100.0 * shares.get(c.code, 0.0):.1f}%</span></div>'
        )
    return "\n".join(rows)
