"""Zoom-in RoI: drag a box on the frame → the RoI of the *current raw frame* is super-resolved
(Deep SESR / SRDRM when installed, bicubic otherwise; scale from the RoI size) and pinned in a panel.

Drags arrive as viser rect-select events in viewport coordinates; `ViewGeometry` maps them to frame
pixels (the frame is letterboxed into the viewport, side-by-side maps both halves to the same
pixels).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from app.frames import Frame
from app.systems.superres.roi import pick_zoom_model, zoom_models

AUTO = "auto (by RoI size)"


class RoiZoom:
    def __init__(self, client, services, player, target: int = 256) -> None:
        self.client, self.svc, self.player, self.target = client, services, player, target
        self._lock = threading.Lock()
        self.last: dict | None = None
        gui = client.gui
        with gui.add_folder("Zoom-in RoI (drag a box on the frame)"):
            options = [AUTO] + sorted(set(zoom_models(self.svc.registry.ids()).values()))
            self.gui_model = gui.add_dropdown("SR model", options, initial_value=AUTO)
            self.gui_info = gui.add_markdown("_Drag a rectangle on the frame to zoom in._")
            self.gui_image = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="zoomed RoI", visible=False)

        @client.scene.on_rect_select()
        def _(event) -> None:
            geo = self.player.geometry
            if geo is None:
                return
            box = geo.box(event.screen_min, event.screen_max)
            threading.Thread(target=self.zoom, args=(box,), daemon=True).start()

    def zoom(self, box: tuple[int, int, int, int]) -> dict | None:
        """Super-resolve `box = (x, y, w, h)` of the player's current raw frame and pin it."""
        cur = self.player.current
        if cur is None:
            return None
        idx, frame = cur
        x, y, w, h = box
        if w < 4 or h < 4:
            self.gui_info.content = "⚠️ box too small (min 4×4 px)"
            return None
        crop = np.ascontiguousarray(frame[y : y + h, x : x + w])
        with self._lock:
            if self.gui_model.value == AUTO:
                model_id, scale = pick_zoom_model(self.svc.registry.ids(), w, h, self.target)
            else:
                model_id = self.gui_model.value
                scale = int(getattr(self.svc.registry.card(model_id), "scale", 2) or 2)
            t0 = time.perf_counter()
            run = self.svc.pipelines.build(model_id)
            res = run.process(Frame(crop, idx))
            ms = (time.perf_counter() - t0) * 1000
            out = res.outputs.get("sesr", res.outputs.get("sr"))
            self.gui_image.image = out
            self.gui_image.visible = True
            self.gui_info.content = (f"frame {idx} · RoI x={x} y={y} {w}×{h} → **{model_id}** "
                                     f"{out.shape[1]}×{out.shape[0]} in {ms:.0f} ms")
            self.player.roi_box = box
            self.player.state.dirty = True
            self.last = {"frame": idx, "box": box, "model": model_id, "scale": scale, "ms": ms,
                         "shape": out.shape}
        return self.last
