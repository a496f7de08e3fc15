"""A reusable timeline for the player: lanes of per-frame results, events as labelled spans, a
playhead, and seeking (event marks on the frame slider + a jump-to-event list).

The lane model (records → lanes, events) lives in `app.pipeline.lanes` and is re-exported here;
this module draws lanes and binds the panel to the player. viser has no timeline widget and image panels take no
clicks, so the lanes are drawn as an image (pure `render_lanes`) and seeking goes through GUI
controls.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from typing import Any

import cv2
import numpy as np

from app.pipeline.lanes import LANE_BUILDERS, Lane, LaneBuilder, Segment, build_lanes, events, runs, scalar_lanes  # noqa: F401 - re-exported from the model's old home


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


class Timeline:
    """Timeline panel bound to a player: call `set_records(...)` on new data, `set_playhead(i)` per frame."""

    def __init__(self, gui, on_seek: Callable[[int], None]) -> None:
        self.on_seek = on_seek
        self.lanes: list[Lane] = []
        self.n_frames = 1
        self._events: dict[str, int] = {}
        self._last_drawn = -1
        with gui.add_folder("Timeline", expand_by_default=True):
            self.gui_source = gui.add_markdown(
                "_No per-frame results for this media yet (run a job or record a stream)._"
            )
            self.gui_image = gui.add_image(render_lanes([], 1), label=None, visible=False)
            self.gui_jump = gui.add_dropdown("Jump to event", ["(none)"], initial_value="(none)", visible=False)

        @self.gui_jump.on_update
        def _(_e) -> None:
            if self.gui_jump.value in self._events:
                self.on_seek(self._events[self.gui_jump.value])

    def set_records(self, records: Sequence[dict[str, Any]], n_frames: int, source: str) -> list[tuple[str, int]]:
        self.lanes = build_lanes(records) if records else []
        self.n_frames = max(1, n_frames)
        ev = events(self.lanes)
        self._events = {t: f for t, f in ev}
        self.gui_jump.options = ["(none)"] + [t for t, _ in ev]
        self.gui_jump.visible = bool(ev)
        self.gui_image.visible = bool(self.lanes)
        self.gui_source.content = (
            f"Results: {source} · {len(records)} frames · {len(self.lanes)} lanes"
            if records
            else "_No per-frame results for this media yet (run a job or record a stream)._"
        )
        self._last_drawn = -1
        self.set_playhead(0)
        return ev

    def set_playhead(self, index: int) -> None:
        if not self.lanes or index == self._last_drawn:
            return
        self._last_drawn = index
        self.gui_image.image = render_lanes(self.lanes, self.n_frames, index)
