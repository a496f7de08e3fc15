"""A reusable timeline for the player: lanes of per-frame results, events as labelled spans, a
playhead, and seeking (event marks on the frame slider + a jump-to-event list).

The lane model (records → lanes, events) lives in `app.pipeline.lanes`, the drawing (`render_lanes`)
in `app.render.lanes`; both are re-exported here. This module binds the panel to the player: viser has
no timeline widget and image panels take no clicks, so the lanes are shown as an image and seeking
goes through GUI controls (event marks on the frame slider + a jump-to-event list).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from app.pipeline.lanes import LANE_BUILDERS, Lane, LaneBuilder, Segment, build_lanes, events, runs, scalar_lanes  # noqa: F401 - re-exported from the model's old home
from app.render.lanes import color_for, render_lanes  # noqa: F401 - re-exported: they lived here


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


def build(gui, on_seek: Callable[[int], None]) -> Timeline:
    """Add the Timeline folder to `gui` (inside the current container); `on_seek(frame)` on a jump."""
    return Timeline(gui, on_seek)
