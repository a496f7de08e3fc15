"""The timeline's lanes drawn as an image (pure; tested): a name column, coloured categorical
segments, numeric sparklines, a frame axis and the playhead. viser has no timeline widget and image
panels take no clicks, so `app.views.timeline` shows this image and seeks through GUI controls; the
lane model itself is `app.pipeline.lanes`."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import cv2
import numpy as np

from app.pipeline.lanes import Lane


def color_for(label: str) -> tuple[int, int, int]:
    h = int(hashlib.md5(label.encode()).hexdigest()[:6], 16)
    hsv = np.array([[[h % 180, 160 + (h >> 8) % 80, 200 + (h >> 16) % 55]]], np.uint8)
    r, g, b = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0]
    return int(r), int(g), int(b)


def render_lanes(
    lanes: Sequence[Lane],
    n_frames: int,
    playhead: int | None = None,
    width: int = 640,
    lane_h: int = 22,
    label_w: int = 110,
) -> np.ndarray:
    """Draw lanes as an RGB image: name column, coloured segments / sparklines, playhead line."""
    n = max(1, n_frames)
    H = max(1, len(lanes)) * lane_h + 14
    img = np.full((H, width, 3), 24, np.uint8)
    plot_w = width - label_w - 6

    def x_of(i: float) -> int:
        return label_w + int(round(i / max(1, n - 1) * (plot_w - 1))) if n > 1 else label_w

    for row, lane in enumerate(lanes):
        y0 = row * lane_h
        cv2.rectangle(img, (label_w, y0 + 2), (label_w + plot_w, y0 + lane_h - 2), (40, 44, 50), -1)
        cv2.putText(
            img, lane.name[:16], (4, y0 + lane_h - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (220, 220, 220), 1, cv2.LINE_AA
        )
        if lane.values:
            vals = np.array(list(lane.values.values()), np.float64)
            lo, hi = float(np.nanmin(vals)), float(np.nanmax(vals))
            span = hi - lo or 1.0
            pts = [
                (x_of(i), y0 + lane_h - 4 - int((v - lo) / span * (lane_h - 8)))
                for i, v in sorted(lane.values.items())
                if np.isfinite(v)
            ]
            if len(pts) > 1:
                cv2.polylines(img, [np.array(pts, np.int32)], False, (90, 200, 255), 1, cv2.LINE_AA)
        for seg in lane.segments:
            xa, xb = x_of(seg.start), max(x_of(seg.end), x_of(seg.start) + 2)
            c = color_for(seg.label)
            cv2.rectangle(img, (xa, y0 + 4), (xb, y0 + lane_h - 4), c, -1)
            if xb - xa > 8 * len(seg.label) * 0.6:
                cv2.putText(
                    img, seg.label, (xa + 2, y0 + lane_h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.34, (0, 0, 0), 1, cv2.LINE_AA
                )
    # frame axis
    for k in range(0, 5):
        i = round(k * (n - 1) / 4)
        cv2.putText(img, str(i), (x_of(i) - 6, H - 2), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (160, 160, 160), 1, cv2.LINE_AA)
    if playhead is not None:
        x = x_of(min(max(0, playhead), n - 1))
        cv2.line(img, (x, 0), (x, H - 14), (255, 80, 80), 2)
    return img
