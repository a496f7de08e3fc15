"""Diver-following panel (viser): detector boxes, the MDPM spectrum with the 1–2 Hz band and δ,
servo-command gauges and a plot over time, and a 3D view of the MDPM trajectory as a surface in
the spatio-temporal volume (the dissertation's MDPM surface-plot figure).

`build(client, services, player)` adds the panel to the current GUI container and returns a
`FollowPanel`; register `panel.update` on the player's `on_result` callbacks — it reads
`boxes`, `spectrum` / `trajectory` / `detected` (pipelines `mdpm`, `follow-mdpm`) and `yaw` /
`pitch` / `surge` / `state` (pipelines `follow`, `follow-mdpm`) when present. The boxes on the
frame itself are drawn by the generic overlay (`app/render/overlay.py`). The `detector` output of
the `follow` pipelines (`{"id", "chosen"}`: the best-scored card's detector, or a pinned one such as
`ddd`) is shown above the box table (`describe_detector`).

The 3D scene lives under the node `/follow` (toggle "Show 3D trajectory"): x, y = image position
(image width ↦ 4 units, y up), z = time (frames × 0.05). Each detection adds its flipper window
as a rectangle at its frame's time; consecutive rectangles are joined into a tube surface; the
current winning trajectory (T windows) is drawn as line segments.

Drawing is done by the pure functions of `app.render.follow` (`draw_spectrum`, `draw_gauges`,
`draw_command_plot`, `trajectory_surface`, `describe_boxes`, `describe_detector`, re-exported here);
`FollowTrace` there turns the stream of outputs into what the panel shows, so `update` only copies
it onto the named handles.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

from app.render.follow import (  # noqa: F401 - re-exported: they lived here
    BG,
    NO_DETECTOR,
    NO_DETECTOR_ID,
    Z_STEP,
    FollowTrace,
    FollowUpdate,
    describe_boxes,
    describe_detector,
    draw_command_plot,
    draw_gauges,
    draw_spectrum,
    to_scene,
    trajectory_segments,
    trajectory_surface,
)


class FollowPanel:
    """The 'Diver following' folder and the `/follow` scene node: named handles, a `FollowTrace`."""

    def __init__(self, client, services=None, player=None, history: int = 150) -> None:
        self.client, self.svc, self.player = client, services, player
        self._lock = threading.Lock()
        self.trace = FollowTrace(history=deque(maxlen=history))
        gui = client.gui
        with gui.add_folder("Diver following", expand_by_default=True):
            self.gui_detector = gui.add_markdown(NO_DETECTOR_ID)
            self.gui_boxes = gui.add_markdown(describe_boxes(None))
            self.gui_spectrum = gui.add_image(draw_spectrum(None), label="MDPM spectrum")
            self.gui_gauges = gui.add_image(draw_gauges(None), label="servo")
            self.gui_plot = gui.add_image(draw_command_plot([]), label="commands")
            self.gui_show3d = gui.add_checkbox("Show 3D trajectory", initial_value=True)
            self.gui_clear = gui.add_button("Clear trajectory", icon="trash")
        self.root = client.scene.add_frame("/follow", show_axes=False, visible=True)
        self.gui_show3d.on_update(lambda _e: setattr(self.root, "visible", bool(self.gui_show3d.value)))
        self.gui_clear.on_click(lambda _e: self.clear())

    def update(self, outputs: dict[str, Any]) -> None:
        """Feed one processed frame's outputs (keys it does not know are ignored)."""
        with self._lock:
            up = self.trace.feed(outputs)
            self.gui_boxes.content, self.gui_detector.content = up.boxes, up.detector
            for handle, image in (
                (self.gui_spectrum, up.spectrum),
                (self.gui_gauges, up.gauges),
                (self.gui_plot, up.plot),
            ):
                if image is not None:
                    handle.image = image
            if up.trajectory is not None:
                self._draw_3d(up.trajectory)

    def _draw_3d(self, traj: list[dict[str, Any]]) -> None:
        scene = self.client.scene
        v, f = trajectory_surface(list(self.trace.track), self.trace.size)
        if len(f):
            scene.add_mesh_simple("/follow/surface", v, f, color=(90, 200, 255), opacity=0.6, side="double")
        seg = trajectory_segments(traj, self.trace.size)
        if len(seg):
            scene.add_line_segments("/follow/winner", seg, (255, 160, 0), thickness=0.02)

    def reset(self) -> None:
        """The player's pipeline or source changed: drop every result shown for the previous one."""
        with self._lock:
            self.gui_boxes.content = NO_DETECTOR
            self.gui_detector.content = NO_DETECTOR_ID
            self.gui_spectrum.image = draw_spectrum(None)
            self.gui_gauges.image = draw_gauges(None)
            self.gui_plot.image = draw_command_plot([])
        self.clear()

    def clear(self) -> None:
        with self._lock:
            self.trace.clear()
            for name in ("/follow/surface", "/follow/winner"):
                try:
                    self.client.scene.remove_by_name(name)
                except Exception:  # noqa: BLE001 — node may not exist yet
                    pass


def build(client, services, player) -> FollowPanel:
    """Add the diver-following panel to `client`'s GUI (inside whatever tab/folder is current)."""
    return FollowPanel(client, services, player)
