"""What the player's viewport shows (pure; tested): the view modes (original / processed /
side-by-side / split) with their labels, the zoomed RoI outline, and `ViewGeometry`, the map from
viewport positions (pointer events) back to frame pixels."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from app.render.compare import as_rgb, label, side_by_side, split_view

VIEWS = ("split", "side-by-side", "processed", "original")


def compose(
    original: np.ndarray,
    processed: np.ndarray | None,
    view: str,
    split: float,
    names: tuple[str, str] = ("original", "processed"),
) -> np.ndarray:
    """What the viewport shows for a view mode (pure; tested). Labels sit in the bottom corners,
    clear of the control panel and notifications."""
    h = original.shape[0]
    bottom = h - 10
    if processed is None or view == "original":
        return label(original, names[0], org=(8, bottom))
    if view == "processed":
        p = as_rgb(processed)
        return label(p, names[1], org=(8, p.shape[0] - 10))
    if view == "side-by-side":
        sbs = label(side_by_side(original, processed), names[0], org=(8, bottom))
        return label(sbs, names[1], org=(original.shape[1] + 12, bottom))
    out = label(split_view(original, processed, split), names[0], org=(8, bottom))
    return label(out, names[1], org=(max(8, out.shape[1] - 11 * len(names[1]) - 8), bottom))


def draw_roi(shown: np.ndarray, box: tuple[int, int, int, int], view: str, frame_w: int, gap: int = 4) -> np.ndarray:
    """Outline the zoomed RoI (frame pixels) on the shown image; both halves in side-by-side."""
    out = shown.copy()
    x, y, w, h = box
    offsets = [0, frame_w + gap] if view == "side-by-side" else [0]
    for dx in offsets:
        cv2.rectangle(out, (x + dx, y), (x + dx + w, y + h), (255, 220, 0), 2)
    return out


@dataclass(frozen=True)
class ViewGeometry:
    """How the shown frame maps onto the viewport (for pointer → frame-pixel mapping)."""

    framed_w: int
    framed_h: int
    x0: int
    y0: int
    view: str
    frame_w: int
    frame_h: int
    gap: int = 4

    def to_frame(self, u: float, v: float) -> tuple[float, float]:
        """Viewport position (0..1, OpenCV convention) → frame pixel (x, y), clipped to the frame."""
        x = u * self.framed_w - self.x0
        y = v * self.framed_h - self.y0
        if self.view == "side-by-side" and x >= self.frame_w + self.gap:
            x -= self.frame_w + self.gap  # the right half shows the same pixels, processed
        return float(np.clip(x, 0, self.frame_w)), float(np.clip(y, 0, self.frame_h))

    def box(self, a: tuple[float, float], b: tuple[float, float]) -> tuple[int, int, int, int]:
        """Viewport rectangle corners → `(x, y, w, h)` in frame pixels."""
        (x0, y0), (x1, y1) = self.to_frame(*a), self.to_frame(*b)
        xa, xb = sorted((x0, x1))
        ya, yb = sorted((y0, y1))
        return int(round(xa)), int(round(ya)), max(1, int(round(xb - xa))), max(1, int(round(yb - ya)))
