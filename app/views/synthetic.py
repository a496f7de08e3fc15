"""Dashboard "Synthetic" tab: preview a synthetic sample with its ground-truth layers and the water
parameters as sliders. ``synth`` is imported lazily inside :func:`build` (``app`` must not import
the data engine at module import time).

`build(client, gui)` returns a `SyntheticPanel`: the named handles and `render()` / `draw_layer()`;
the sample itself comes from `synth.samples.SampleGenerator` with `water_params(...)` of the sliders.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


def water_params(
    jerlov: str,
    surface_z: float,
    turbidity: float,
    veil: float,
    forward_scatter: float,
    snow: float,
    spot_power: float,
    low_light: float,
) -> dict[str, Any]:
    """The water / imaging parameters of `SampleGenerator` for the sliders' values (no JPEG)."""
    return {
        "jerlov": jerlov,
        "surface_z": float(surface_z),
        "attenuation_scale": float(turbidity),
        "veil": float(veil),
        "forward_scatter": float(forward_scatter),
        "snow": float(snow),
        "spot_power": float(spot_power),
        "low_light": float(low_light),
        "jpeg_quality": 0,
    }


def sample_status(s) -> str:
    """One line on a rendered sample: water type, camera depth, attenuation, boxes, visible joints."""
    o = s.meta["optics"]
    return (
        f"Jerlov {s.water.jerlov} · camera depth {o['camera_depth_m']:.1f} m · "
        f"β_D(1 m) {o['beta_D_1m']} · β_B {o['beta_B_5m']} · "
        f"{len(s.boxes)} boxes · {int(s.keypoints_visible.sum())} visible joints"
    )


@dataclass
class SyntheticPanel:
    """The tab's named handles and the last rendered sample."""

    mode: Any
    seed: Any
    layer: Any
    jerlov: Any
    depth: Any
    turbidity: Any
    veil: Any
    forward_scatter: Any
    snow: Any
    spot: Any
    low_light: Any
    render_button: Any
    status: Any
    image: Any
    sample: Any = None
    lock: threading.Lock = field(default_factory=threading.Lock)

    def water(self) -> dict[str, Any]:
        return water_params(
            self.jerlov.value,
            self.depth.value,
            self.turbidity.value,
            self.veil.value,
            self.forward_scatter.value,
            self.snow.value,
            self.spot.value,
            self.low_light.value,
        )

    def draw_layer(self) -> None:
        """Show the selected ground-truth layer of the last sample."""
        from synth.preview import layer_image

        if self.sample is not None:
            self.image.image = layer_image(self.sample, self.layer.value)

    def render(self) -> None:
        """Render a sample with the current settings (skipped while one is rendering)."""
        from synth.samples import SampleGenerator

        if not self.lock.acquire(blocking=False):
            return
        try:
            self.status.content = "rendering…"
            self.sample = SampleGenerator(self.mode.value, (320, 240), int(self.seed.value), self.water()).sample(0)
            self.draw_layer()
            self.status.content = sample_status(self.sample)
        except Exception as exc:  # keep the tab alive
            log.exception("synthetic preview failed")
            self.status.content = f"render failed: {exc}"
        finally:
            self.lock.release()

    def render_soon(self) -> None:
        threading.Thread(target=self.render, daemon=True).start()


def build(client, gui) -> SyntheticPanel:
    """Add the panel to ``gui`` (usually ``client.gui`` inside a tab); renders via ``gui.add_image``."""
    from synth.preview import LAYERS
    from synth.samples import MODES
    from synth.water import WATER_TYPES

    modes = [m for m in MODES if m not in ("video", "stereo", "multiview")]
    with gui.add_folder("Scene"):
        mode = gui.add_dropdown("Scene type", modes, initial_value="divers")
        seed = gui.add_slider("Seed", 0, 999, 1, 0)
        layer = gui.add_dropdown("Layer", list(LAYERS), initial_value="degraded")
    with gui.add_folder("Water"):
        water = dict(
            jerlov=gui.add_dropdown("Jerlov type", WATER_TYPES, initial_value="IB"),
            depth=gui.add_slider("Surface above seabed (m)", 2.0, 40.0, 0.5, 10.0),
            turbidity=gui.add_slider("Turbidity (c / Kd)", 1.0, 3.0, 0.05, 1.3),
            veil=gui.add_slider("Veiling light", 0.2, 3.0, 0.05, 1.0),
            forward_scatter=gui.add_slider("Forward scatter", 0.0, 1.0, 0.05, 0.5),
            snow=gui.add_slider("Marine snow", 0.0, 1.0, 0.05, 0.3),
            spot=gui.add_slider("Spot lights", 0.0, 4.0, 0.1, 0.0),
            low_light=gui.add_slider("Low light", 0.0, 1.0, 0.05, 0.0),
        )
    panel = SyntheticPanel(
        mode=mode,
        seed=seed,
        layer=layer,
        **water,
        render_button=gui.add_button("Render", icon="refresh"),
        status=gui.add_markdown(""),
        image=gui.add_image(np.zeros((240, 320, 3), "uint8"), label="sample"),
    )
    panel.layer.on_update(lambda _e: panel.draw_layer())
    panel.render_button.on_click(lambda _e: panel.render_soon())
    for h in (mode, seed, *water.values()):
        h.on_update(lambda _e: panel.render_soon())
    panel.render_soon()
    return panel
