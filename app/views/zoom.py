"""Zoom-in RoI: drag a box on the frame → the RoI of the *current raw frame* is super-resolved
(Deep SESR / SRDRM when installed, bicubic otherwise; scale from the RoI size) and pinned in a panel.

Drags arrive as viser rect-select events in viewport coordinates; `ViewGeometry` maps them to frame
pixels (the frame is letterboxed into the viewport, side-by-side maps both halves to the same
pixels). The drag is answered at once ('zooming…'); a model's first use shows its preparation
(backend selection) with the elapsed time, and the reported time is the zoom's inference only.
The zoomed crop is pinned in the results dock next to the image when the dashboard has one.
The model choice and the run are GUI-free in `app.pipeline.zoom`; `build(client, services, player,
results)` adds the panel and returns a `RoiZoom` (named handles `gui_model`, `gui_info`, `gui_image`).
"""

from __future__ import annotations

import threading
import time
from contextlib import nullcontext

import numpy as np

from app.pipeline import model_prep
from app.pipeline.zoom import AUTO, MIN_SIDE, crop, super_resolve, zoom_choices, zoom_model


class RoiZoom:
    def __init__(self, client, services, player, target: int = 256, results=None) -> None:
        self.client, self.svc, self.player, self.target = client, services, player, target
        self.results = results  # the results dock (`app.views.results_dock.ResultsDock`) or None
        self._lock = threading.Lock()
        self.last: dict | None = None
        gui = client.gui
        with gui.add_folder("Zoom-in RoI (drag a box on the frame)"):
            self.gui_model = gui.add_dropdown("SR model", zoom_choices(self.svc.registry), initial_value=AUTO)
            self.gui_info = gui.add_markdown("_Drag a rectangle on the frame to zoom in._")
            with results.container() if results is not None else nullcontext():
                self.gui_image = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="zoomed RoI", visible=False)

        client.scene.on_rect_select()(lambda event: self.drag(event.screen_min, event.screen_max))

    def drag(self, a: tuple[float, float], b: tuple[float, float]) -> None:
        """A box dragged on the frame (viewport corners): say so at once, zoom in the background."""
        geo = self.player.geometry
        if geo is None:
            return
        box = geo.box(a, b)
        self.gui_info.content = f"⏳ zooming… RoI {box[2]}×{box[3]} at ({box[0]}, {box[1]})"
        threading.Thread(target=self.zoom, args=(box,), daemon=True).start()

    def zoom(self, box: tuple[int, int, int, int]) -> dict | None:
        """Super-resolve `box = (x, y, w, h)` of the player's current raw frame and pin it."""
        cur = self.player.current
        if cur is None:
            return None
        idx, frame = cur
        x, y, w, h = box
        if w < MIN_SIDE or h < MIN_SIDE:
            self.gui_info.content = "⚠️ box too small (min 4×4 px)"
            return None
        with self._lock:
            model_id, scale = zoom_model(self.svc.registry, self.gui_model.value, w, h, self.target)
            self._prepare(model_id)
            z = super_resolve(self.svc.pipelines, crop(frame, box), idx, model_id, scale)
            self.gui_image.image = z.image
            self.gui_image.visible = True
            if self.results is not None:
                self.results.show()
            self.gui_info.content = (
                f"frame {idx} · RoI x={x} y={y} {w}×{h} → **{model_id}** "
                f"{z.image.shape[1]}×{z.image.shape[0]} in {z.ms:.0f} ms"
            )
            self.player.roi_box = box
            self.player.state.dirty = True
            self.last = {
                "frame": idx,
                "box": box,
                "model": model_id,
                "scale": scale,
                "ms": z.ms,
                "shape": z.image.shape,
            }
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


def build(client, services, player, results=None) -> RoiZoom:
    """Add the zoom panel to `client`'s GUI (inside the current tab); the crop is pinned in `results`."""
    return RoiZoom(client, services, player, results=results)
