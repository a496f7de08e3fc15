"""The dashboard's 'Attention' panel (Ch. 8 'How Does Visual Attention Modeling Help?', 'Is
Class-aware Saliency Estimation Feasible?', 'How to Enable On-demand Image Enhancement?').

Overlays on the player's frame: saliency (green intensity + red object contours), SUIM masks with
a legend (per-class visibility and pixel share), class-aware saliency, mean-shift RoI boxes (click
one to zoom into it with the zoom panel), and a quality gauge with an 'enhance only when needed'
switch that gates the player's pipeline per frame with the on-demand-enhance hysteresis.

`build(client, services, player, zoom, results)` adds the panel and returns an `AttentionView`:
its named handles (`gui_mode`, `gui_sal`, …, `gui_quality`) and short callbacks. The work is
GUI-free, in `app.pipeline.attention.AttentionEngine` (analysis, rendering, the player's `gates` /
`overlays` hooks) and `app.systems.saliency.on_demand` (the hysteresis and quality bands); the
names below are re-exported from there.
"""

from __future__ import annotations

import threading
from contextlib import nullcontext
from typing import Any, Literal, cast

import numpy as np

from app.metrics.segmentation import SUIM_CLASSES, SUIM_CODES
from app.pipeline.attention import (  # noqa: F401 - re-exported: the engine lived here
    CLASS_AWARE,
    FIVE_CLASS,
    GAUGE_RANGE,
    LABELS,
    MODES,
    NO_SUIM,
    ROI_POINTS,
    SUIM_ORDER,
    AttentionEngine,
    AttentionModels,
    AttentionSettings,
    available_models,
    default_classes,
    label,
    quality_summary,
    roi_summary,
)
from app.render import attention as A
from app.systems.saliency.on_demand import QUALITY_DEFAULTS, hysteresis, quality_band  # noqa: F401 - re-exported


class AttentionView:
    """The 'Attention (where to look)' folder of one client's Player tab: named handles, the engine."""

    def __init__(self, client, services, player, zoom=None, results=None) -> None:
        self.client, self.svc, self.player, self.zoom = client, services, player, zoom
        self.results = results  # the results dock: the SUIM legend sits next to the frame
        self.engine = AttentionEngine(services.registry)
        m = self.engine.models
        self._sal = {label(x): x for x in m.saliency}
        self._suim = {label(x): x for x in m.suim}
        self._shown: dict[tuple[int, str], object] = {}
        self._mode = "none"
        self._add_handles(client.gui)
        self._wire()
        player.gates.append(self.engine.gate)
        player.overlays.append(self.overlay)
        self.apply()

    # -- handles -----------------------------------------------------------------------------
    def _add_handles(self, gui) -> None:
        eng = self.engine
        modes = [x for x in MODES if eng.models.suim or x in ("none", "saliency")]
        qm = eng.quality_model or "uiqm"
        t, _, _ = quality_band(qm, None, self.svc.registry)
        lo, hi = self._range = GAUGE_RANGE.get(qm, (0.0, 1.0))
        with gui.add_folder("Attention (where to look)"):
            self.gui_mode = gui.add_dropdown(
                "Overlay",
                modes,
                initial_value="none",
                hint="saliency: green intensity + red object contours (SVAM-Net figures)",
            )
            self.gui_sal = gui.add_dropdown(
                "Saliency model", list(self._sal) or ["(none)"], initial_value=next(iter(self._sal), "(none)")
            )
            self.gui_opacity = gui.add_slider("Opacity", 0.0, 1.0, 0.05, eng.settings.opacity)
            self.gui_thr = gui.add_slider(
                "Contour level",
                0.05,
                0.95,
                0.05,
                eng.settings.threshold,
                hint="saliency level of the red object contours and of the RoIs",
            )
            self.gui_rois = gui.add_checkbox(
                "RoI boxes (click one to zoom)", True, hint="mean-shift RoIs of the saliency map (Ch. 6)"
            )
            self.gui_info = gui.add_markdown("")
            self._add_suim(gui)
            with gui.add_folder("Quality / on-demand enhancement"):
                self.gui_gauge = gui.add_image(A.quality_gauge(float("nan"), lo, hi, t), label=label(qm), format="png")
                self.gui_quality = gui.add_markdown("_quality appears when 'enhance only when needed' is on._")
                self.gui_ondemand = gui.add_checkbox(
                    "Enhance only when needed", False, hint="run the pipeline only while quality is low (hysteresis)"
                )
                self.gui_qthr = gui.add_slider("Quality threshold", lo, hi, 0.01 if hi <= 1 else 0.05, t)

    def _add_suim(self, gui) -> None:
        """The SUIM legend: model, head (8 | 5 classes), swatches + pixel shares, per-class checkboxes
        (None / {} when no SUIM model is installed)."""
        self.gui_suim: Any = None
        self.gui_head: Any = None
        self.gui_legend: Any = None
        self.gui_suim_folder: Any = None
        self.gui_classes: dict[str, Any] = {}
        if not self._suim:
            gui.add_markdown(f"_{NO_SUIM} (SUIM overlays hidden)._")
            return
        with gui.add_folder("SUIM classes") as self.gui_suim_folder:
            self.gui_suim = gui.add_dropdown("SUIM model", list(self._suim), initial_value=next(iter(self._suim)))
            self.gui_head = gui.add_dropdown(
                "Classes",
                ("8", "5"),
                initial_value="8",
                hint="SUIM-Net head: 8 classes, or the 5-class (HD RO FV WR RI) one",
            )
            with self.results.container() if self.results is not None else nullcontext():
                self.gui_legend = gui.add_html(A.legend_html({}, SUIM_CODES))
            self.gui_classes = {c.code: gui.add_checkbox(c.code, True, hint=f"show {c.name}") for c in SUIM_CLASSES}

    def _wire(self) -> None:
        for h in (
            self.gui_sal,
            self.gui_opacity,
            self.gui_thr,
            self.gui_rois,
            self.gui_qthr,
            *([self.gui_suim, self.gui_head] if self.gui_suim else []),
            *self.gui_classes.values(),
        ):
            h.on_update(lambda _e: self.apply())
        self.gui_mode.on_update(lambda _e: self.set_mode(self.gui_mode.value))
        self.gui_ondemand.on_update(lambda _e: self.set_on_demand())
        if self.zoom is not None:
            self.client.scene.on_click()(lambda event: self.click(event.screen_pos))

    # -- callbacks ---------------------------------------------------------------------------
    def settings(self) -> AttentionSettings:
        """The engine settings the handles' values say."""
        visible = [c for c, h in self.gui_classes.items() if h.value] if self.gui_classes else list(SUIM_CODES)
        return AttentionSettings(
            mode=self.gui_mode.value,
            saliency_model=self._sal.get(self.gui_sal.value),
            suim_model=self._suim.get(self.gui_suim.value) if self.gui_suim else None,
            opacity=float(self.gui_opacity.value),
            threshold=float(self.gui_thr.value),
            rois=bool(self.gui_rois.value),
            visible=visible,
            suim_classes=cast(Literal[5, 8], int(self.gui_head.value)) if self.gui_head else 8,
            on_demand=bool(self.gui_ondemand.value),
            quality_threshold=float(self.gui_qthr.value),
        )

    def apply(self) -> None:
        """GUI values → engine settings; show the controls of the mode; re-render a paused frame."""
        st = self.engine.settings = self.settings()
        self.gui_sal.visible = self.gui_thr.visible = self.gui_rois.visible = st.mode in ("saliency", "class-aware")
        if self.gui_suim_folder is not None:
            self.gui_suim_folder.visible = st.mode in ("SUIM", "class-aware")
            if self.results is not None:  # the legend lives in the dock: shown with the SUIM modes only
                self.gui_legend.visible = self.gui_suim_folder.visible
                if self.gui_legend.visible:
                    self.results.show()
        self.player.state.dirty = True

    def set_mode(self, mode: str) -> None:
        """The overlay mode changed: into / out of class-aware resets the class toggles."""
        keep = default_classes(self._mode, mode)
        if keep is not None:
            for code, h in self.gui_classes.items():
                h.value = code in keep
        self._mode = mode
        self.apply()

    def set_on_demand(self) -> None:
        """'Enhance only when needed' switched: with no pipeline, pick an enhancer to gate."""
        if self.gui_ondemand.value and self.player.state.pipeline == "(none)" and self.engine.models.enhancer:
            self.player.gui_pipeline.value = self.engine.models.enhancer
        self.apply()

    def overlay(self, idx: int, image, processed, pname):
        """The player's overlay hook: the engine draws, the panel follows."""
        out = self.engine.overlay(idx, image, processed, pname, self.player.state.view)
        self.update_panel()
        return out

    def update_panel(self) -> None:
        """Legend shares, RoI list, gauge: sent only when they change."""
        last, st = self.engine.last, self.engine.settings
        if self.gui_legend is not None and last.get("shares") is not None:
            classes = None if st.suim_classes == 8 else FIVE_CLASS
            self._set(self.gui_legend, "content", A.legend_html(last["shares"], st.visible, classes))
        self._set(self.gui_info, "content", roi_summary(last))
        if st.on_demand and last.get("quality") is not None:
            q, t = last["quality"], last["threshold"]
            self._set(self.gui_gauge, "image", A.quality_gauge(q, *self._range, t), key=(round(q, 3), round(t, 3)))
            self._set(self.gui_quality, "content", quality_summary(self.engine.quality_model, last))

    def _set(self, handle, attr: str, value, key=None) -> None:
        k = (id(handle), attr)
        token = value if key is None else key
        if isinstance(token, np.ndarray) or self._shown.get(k) != token:
            self._shown[k] = token
            setattr(handle, attr, value)

    def click(self, screen_pos) -> dict | None:
        """A click on the frame: zoom into the RoI under the pointer (smallest one that contains it)."""
        geo, rois = self.player.geometry, self.engine.last.get("rois") or []
        if geo is None or not rois or self.zoom is None:
            return None
        i = A.roi_at(rois, *geo.to_frame(*screen_pos))
        if i is None:
            return None
        threading.Thread(target=self.zoom.zoom, args=(tuple(rois[i]),), daemon=True).start()
        return {"roi": i, "box": tuple(rois[i])}


def build(client, services, player, zoom=None, results=None) -> AttentionView:
    """Add the Attention folder to `client`'s GUI (inside the current tab) and hook it into `player`."""
    return AttentionView(client, services, player, zoom, results)
