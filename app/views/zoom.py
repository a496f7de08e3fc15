"""Zoom-in RoI: drag a box on the frame → the RoI of the *current raw frame* is super-resolved
(Deep SESR / SRDRM when installed, bicubic otherwise; scale from the RoI size) and pinned in a panel.

Drags arrive as viser rect-select events in viewport coordinates; `ViewGeometry` maps them to frame
pixels (the frame is letterboxed into the viewport, side-by-side maps both halves to the same
pixels). The drag is answered at once ('zooming…'); a model's first use shows its preparation
(backend selection) with the elapsed time, and the reported time is the zoom's inference only.
The zoomed crop is pinned in the results dock next to the image when the dashboard has one.
"""

from __future__ import annotations

import threading
import time
from contextlib import nullcontext

import numpy as np

from app.frames import Frame
from app.pipeline import model_prep
from app.systems.superres.roi import pick_zoom_model, zoom_models

AUTO = "auto (by RoI size)"


class RoiZoom:
    def __init__(self, client, services, player, target: int = 256, results=None) -> None:
        self.client, self.svc, self.player, self.target = client, services, player, target
        self.results = results  # the results dock (`app.views.results_dock.ResultsDock`) or None
        self._lock = threading.Lock()
        self.last: dict | None = None
        gui = client.gui
        with gui.add_folder("Zoom-in RoI (drag a box on the frame)"):
            options = [AUTO] + sorted(set(zoom_models(self.svc.registry.ids()).values()))
            self.gui_model = gui.add_dropdown("SR model", options, initial_value=AUTO)
            self.gui_info = gui.add_markdown("_Drag a rectangle on the frame to zoom in._")
            with results.container() if results is not None else nullcontext():
                self.gui_image = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="zoomed RoI", visible=False)

        @client.scene.on_rect_select()
        def _(event) -> None:
            geo = self.player.geometry
            if geo is None:
                return
            box = geo.box(event.screen_min, event.screen_max)
            self.gui_info.content = f"⏳ zooming… RoI {box[2]}×{box[3]} at ({box[0]}, {box[1]})"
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
            self._prepare(model_id)
            t0 = time.perf_counter()
            run = self.svc.pipelines.build(model_id)
            res = run.process(Frame(crop, idx))
            ms = (time.perf_counter() - t0) * 1000
            out = res.outputs.get("sesr", res.outputs.get("sr"))
            self.gui_image.image = out
            self.gui_image.visible = True
            if self.results is not None:
                self.results.show()
            self.gui_info.content = (
                f"frame {idx} · RoI x={x} y={y} {w}×{h} → **{model_id}** {out.shape[1]}×{out.shape[0]} in {ms:.0f} ms"
            )
            self.player.roi_box = box
            self.player.state.dirty = True
            self.last = {"frame": idx, "box": box, "model": model_id, "scale": scale, "ms": ms, "shape": out.shape}
        return self.last

    def _prepare(self, model_id: str) -> None:
        """First use of an ONNX SR model: build its runner here, saying so with the elapsed time."""
        reg = self.svc.registry
        if not model_prep.unprepared(reg, [model_id]):
            return
        done = threading.Event()
        t0 = time.perf_counter()

        def tick() -> None:
            while not done.wait(0.25):
                self.gui_info.content = (
                    f"⏳ zooming… **preparing model** `{model_id}` (measuring backends…) "
                    f"{time.perf_counter() - t0:.1f} s"
                )

        threading.Thread(target=tick, daemon=True).start()
        try:
            model_prep.prepare(reg, model_id)
        finally:
            done.set()
