"""A reusable timeline for the player: lanes of per-frame results, events as labelled spans, a
playhead, and seeking (event marks on the frame slider + a jump-to-event list).

Lanes come from per-frame result records (`{"frame_index", "timestamp", "outputs": {...}}`, the
format of job results and recording sidecars) through `LANE_BUILDERS`; other systems append a
builder (gesture tokens, servo commands, …). viser has no timeline widget and image panels take no
clicks, so the lanes are drawn as an image (pure `render_lanes`) and seeking goes through GUI
controls.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np


@dataclass(frozen=True)
class Segment:
    start: int  # first frame index (inclusive)
    end: int  # last frame index (inclusive)
    label: str


@dataclass
class Lane:
    name: str
    segments: list[Segment] = field(default_factory=list)  # categorical lane
    values: dict[int, float] | None = None  # numeric lane: frame index → value (sparkline)
    is_events: bool = False  # events lane: labelled spans offered in the jump-to list


LaneBuilder = Callable[[Sequence[dict[str, Any]]], list[Lane]]


def runs(labels: Sequence[tuple[int, str | None]]) -> list[Segment]:
    """Run-length segments of consecutive equal labels (None = gap)."""
    segs: list[Segment] = []
    cur: tuple[int, int, str] | None = None
    for idx, lab in labels:
        if lab is not None and cur is not None and lab == cur[2] and idx == cur[1] + 1:
            cur = (cur[0], idx, lab)
            continue
        if cur is not None:
            segs.append(Segment(*cur))
        cur = (idx, idx, lab) if lab is not None else None
    if cur is not None:
        segs.append(Segment(*cur))
    return segs


def scalar_lanes(records: Sequence[dict[str, Any]]) -> list[Lane]:
    """Default builder: numeric outputs → sparklines; short string outputs → categorical lanes."""
    numeric: dict[str, dict[int, float]] = {}
    cats: dict[str, list[tuple[int, str | None]]] = {}
    for r in records:
        i = int(r["frame_index"])
        outs = dict(r.get("outputs", {}))
        if "latency_ms" in r:
            outs["latency_ms"] = r["latency_ms"]
        for k, v in outs.items():
            if isinstance(v, bool):
                cats.setdefault(k, []).append((i, str(v)))
            elif isinstance(v, (int, float)):
                numeric.setdefault(k, {})[i] = float(v)
            elif isinstance(v, str) and len(v) <= 24:
                cats.setdefault(k, []).append((i, v))
    lanes = [Lane(k, values=v) for k, v in numeric.items()]
    lanes += [Lane(k, segments=runs(v)) for k, v in cats.items()]
    return lanes


def gesture_lanes(records: Sequence[dict[str, Any]]) -> list[Lane]:
    """RoboChatGest lanes: left/right hand tokens, FSM state, decoded instructions as events."""
    if not any("fsm_state" in r.get("outputs", {}) or "tokens" in r.get("outputs", {}) for r in records):
        return []
    from app.systems.gestures.timeline import timeline_lanes

    lanes = timeline_lanes(list(records))

    def segs(items):
        return [Segment(int(d["start"]), int(d["end"]), str(d["label"])) for d in items if d.get("label")]

    return [Lane("left hand", segs(lanes["left"])), Lane("right hand", segs(lanes["right"])),
            Lane("FSM", segs(lanes["fsm"])), Lane("instructions", segs(lanes["instructions"]), is_events=True)]


#: Builders that turn per-frame records into lanes; systems append theirs.
LANE_BUILDERS: list[LaneBuilder] = [scalar_lanes, gesture_lanes]


def build_lanes(records: Sequence[dict[str, Any]], builders: Sequence[LaneBuilder] | None = None) -> list[Lane]:
    lanes: list[Lane] = []
    for b in builders or LANE_BUILDERS:
        lanes.extend(b(records))
    return lanes


def color_for(label: str) -> tuple[int, int, int]:
    h = int(hashlib.md5(label.encode()).hexdigest()[:6], 16)
    hsv = np.uint8([[[h % 180, 160 + (h >> 8) % 80, 200 + (h >> 16) % 55]]])
    r, g, b = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0]
    return int(r), int(g), int(b)


def render_lanes(lanes: Sequence[Lane], n_frames: int, playhead: int | None = None, width: int = 640,
                 lane_h: int = 22, label_w: int = 110) -> np.ndarray:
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
        cv2.putText(img, lane.name[:16], (4, y0 + lane_h - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (220, 220, 220), 1,
                    cv2.LINE_AA)
        if lane.values:
            vals = np.array(list(lane.values.values()), np.float64)
            lo, hi = float(np.nanmin(vals)), float(np.nanmax(vals))
            span = hi - lo or 1.0
            pts = [(x_of(i), y0 + lane_h - 4 - int((v - lo) / span * (lane_h - 8)))
                   for i, v in sorted(lane.values.items()) if np.isfinite(v)]
            if len(pts) > 1:
                cv2.polylines(img, [np.array(pts, np.int32)], False, (90, 200, 255), 1, cv2.LINE_AA)
        for seg in lane.segments:
            xa, xb = x_of(seg.start), max(x_of(seg.end), x_of(seg.start) + 2)
            c = color_for(seg.label)
            cv2.rectangle(img, (xa, y0 + 4), (xb, y0 + lane_h - 4), c, -1)
            if xb - xa > 8 * len(seg.label) * 0.6:
                cv2.putText(img, seg.label, (xa + 2, y0 + lane_h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.34, (0, 0, 0), 1,
                            cv2.LINE_AA)
    # frame axis
    for k in range(0, 5):
        i = round(k * (n - 1) / 4)
        cv2.putText(img, str(i), (x_of(i) - 6, H - 2), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (160, 160, 160), 1, cv2.LINE_AA)
    if playhead is not None:
        x = x_of(min(max(0, playhead), n - 1))
        cv2.line(img, (x, 0), (x, H - 14), (255, 80, 80), 2)
    return img


def events(lanes: Sequence[Lane]) -> list[tuple[str, int]]:
    """Jump targets: (text, frame) for every segment of an events lane (or of any categorical lane
    when no lane is marked as events)."""
    chosen = [ln for ln in lanes if ln.is_events] or [ln for ln in lanes if ln.segments]
    out = []
    for ln in chosen:
        for s in ln.segments:
            out.append((f"{s.start:>5} · {ln.name}: {s.label}", s.start))
    return sorted(out, key=lambda e: e[1])[:200]


class Timeline:
    """Timeline panel bound to a player: call `set_records(...)` on new data, `set_playhead(i)` per frame."""

    def __init__(self, gui, on_seek: Callable[[int], None]) -> None:
        self.on_seek = on_seek
        self.lanes: list[Lane] = []
        self.n_frames = 1
        self._events: dict[str, int] = {}
        self._last_drawn = -1
        with gui.add_folder("Timeline", expand_by_default=True):
            self.gui_source = gui.add_markdown("_No per-frame results for this media yet (run a job or record a stream)._")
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
        self.gui_source.content = (f"Results: {source} · {len(records)} frames · {len(self.lanes)} lanes"
                                   if records else "_No per-frame results for this media yet (run a job or record a stream)._")
        self._last_drawn = -1
        self.set_playhead(0)
        return ev

    def set_playhead(self, index: int) -> None:
        if not self.lanes or index == self._last_drawn:
            return
        self._last_drawn = index
        self.gui_image.image = render_lanes(self.lanes, self.n_frames, index)


try:  # diver following: servo state / command / MDPM detection lanes
    from app.systems.diver_following.timeline import follow_lanes

    LANE_BUILDERS.append(follow_lanes)
except ImportError:  # pragma: no cover
    pass
