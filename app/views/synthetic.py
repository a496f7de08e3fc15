"""Dashboard "Synthetic" tab: preview a synthetic sample with its ground-truth layers and the water
parameters as sliders. ``synth`` is imported lazily inside :func:`build` (``app`` must not import
the data engine at module import time)."""

from __future__ import annotations

import logging
import threading

log = logging.getLogger(__name__)


def build(client, gui) -> None:
    """Add the panel to ``gui`` (usually ``client.gui`` inside a tab); renders via ``gui.add_image``."""
    from synth.preview import LAYERS, layer_image
    from synth.samples import MODES, SampleGenerator
    from synth.water import WATER_TYPES

    lock = threading.Lock()
    modes = [m for m in MODES if m not in ("video", "stereo", "multiview")]
    with gui.add_folder("Scene"):
        gui_mode = gui.add_dropdown("Scene type", modes, initial_value="divers")
        gui_seed = gui.add_slider("Seed", 0, 999, 1, 0)
        gui_layer = gui.add_dropdown("Layer", list(LAYERS), initial_value="degraded")
    with gui.add_folder("Water"):
        gui_type = gui.add_dropdown("Jerlov type", WATER_TYPES, initial_value="IB")
        gui_depth = gui.add_slider("Surface above seabed (m)", 2.0, 40.0, 0.5, 10.0)
        gui_turb = gui.add_slider("Turbidity (c / Kd)", 1.0, 3.0, 0.05, 1.3)
        gui_veil = gui.add_slider("Veiling light", 0.2, 3.0, 0.05, 1.0)
        gui_fs = gui.add_slider("Forward scatter", 0.0, 1.0, 0.05, 0.5)
        gui_snow = gui.add_slider("Marine snow", 0.0, 1.0, 0.05, 0.3)
        gui_spot = gui.add_slider("Spot lights", 0.0, 4.0, 0.1, 0.0)
        gui_low = gui.add_slider("Low light", 0.0, 1.0, 0.05, 0.0)
    gui_render = gui.add_button("Render", icon="refresh")
    gui_status = gui.add_markdown("")
    gui_img = gui.add_image(__import__("numpy").zeros((240, 320, 3), "uint8"), label="sample")
    state: dict = {"sample": None}

    def water() -> dict:
        return {
            "jerlov": gui_type.value,
            "surface_z": float(gui_depth.value),
            "attenuation_scale": float(gui_turb.value),
            "veil": float(gui_veil.value),
            "forward_scatter": float(gui_fs.value),
            "snow": float(gui_snow.value),
            "spot_power": float(gui_spot.value),
            "low_light": float(gui_low.value),
            "jpeg_quality": 0,
        }

    def draw_layer() -> None:
        s = state["sample"]
        if s is not None:
            gui_img.image = layer_image(s, gui_layer.value)

    def rerender() -> None:
        if not lock.acquire(blocking=False):
            return
        try:
            gui_status.content = "rendering…"
            gen = SampleGenerator(gui_mode.value, (320, 240), int(gui_seed.value), water())
            s = gen.sample(0)
            state["sample"] = s
            draw_layer()
            o = s.meta["optics"]
            gui_status.content = (
                f"Jerlov {s.water.jerlov} · camera depth {o['camera_depth_m']:.1f} m · "
                f"β_D(1 m) {o['beta_D_1m']} · β_B {o['beta_B_5m']} · "
                f"{len(s.boxes)} boxes · {int(s.keypoints_visible.sum())} visible joints"
            )
        except Exception as exc:  # keep the tab alive
            log.exception("synthetic preview failed")
            gui_status.content = f"render failed: {exc}"
        finally:
            lock.release()

    @gui_layer.on_update
    def _(_e) -> None:
        draw_layer()

    @gui_render.on_click
    def _(_e) -> None:
        threading.Thread(target=rerender, daemon=True).start()

    for h in (gui_mode, gui_seed, gui_type, gui_depth, gui_turb, gui_veil, gui_fs, gui_snow, gui_spot, gui_low):
        h.on_update(lambda _e: threading.Thread(target=rerender, daemon=True).start())
    threading.Thread(target=rerender, daemon=True).start()
