"""The dashboard's 'Attention' panel (Ch. 8 'How Does Visual Attention Modeling Help?', 'Is
Class-aware Saliency Estimation Feasible?', 'How to Enable On-demand Image Enhancement?').

Overlays on the player's frame: saliency (green intensity + red object contours), SUIM masks with
a legend (per-class visibility and pixel share), class-aware saliency, mean-shift RoI boxes (click
one to zoom into it with the zoom panel), and a quality gauge with an 'enhance only when needed'
switch that gates the player's pipeline per frame with the on-demand-enhance hysteresis.

Models are picked at run time from what is registered: saliency SVAM-Net Light / SVAM-Net /
spectral residual (guided.SALIENCY_ORDER), quality E-Light → UIQM (guided.QUALITY_ORDER), SUIM
SUIM-Net RSB / VGG (the SUIM controls are hidden when none is installed).

`AttentionEngine` is the GUI-free part (tested directly); `AttentionView` is the viser glue; it
plugs into the player through `player.gates` (before the pipeline runs) and `player.overlays`
(before the frame is composed).
"""

from __future__ import annotations

import threading
from contextlib import nullcontext
from typing import Any, Literal, cast

import cv2
import numpy as np
from pydantic import BaseModel, Field

from app.metrics.segmentation import SUIM_CLASSES, SUIM_CODES
from app.render import attention as A
from app.systems.saliency.guided import ENHANCER_ORDER, QUALITY_ORDER, SALIENCY_ORDER, OnDemandEnhance, card_threshold
from app.systems.saliency.roi import meanshift_rois

Mode = Literal["none", "saliency", "SUIM", "class-aware"]
MODES: tuple[str, ...] = ("none", "saliency", "SUIM", "class-aware")
SUIM_ORDER = ("suim-net-rsb", "suim-net-vgg")
LABELS = {
    "svam-net": "SVAM-Net",
    "svam-net-light": "SVAM-Net Light",
    "spectral-residual": "spectral residual",
    "suim-net-rsb": "SUIM-Net RSB",
    "suim-net-vgg": "SUIM-Net VGG",
    "suim-mobilenetv2": "SUIM MobileNetV2",
    "e-light": "E-Light",
    "uiqm": "UIQM",
}
NO_SUIM = "no SUIM model installed"
#: salient pixels sampled for the display RoIs (guided uses 4000; 1500 gives the same boxes on the
#: sample footage at under half the cost, which matters at display rate)
ROI_POINTS = 1500
#: Ch. 8 class-aware saliency configuration: HD = RO = FV = WR = 1, RI = PF = SR = BW = 0
CLASS_AWARE = ("HD", "RO", "FV", "WR")
#: the 5-class head's object classes (authors' SUIM-Net), plus the background they leave
FIVE_CLASS = ("BW", "HD", "WR", "RO", "RI", "FV")
#: gauge range per quality model: E-Light is a probability, UIQM has its own scale
GAUGE_RANGE = {"e-light": (0.0, 1.0), "uiqm": (0.0, 5.0)}
_D: dict[str, Any] = OnDemandEnhance.defaults
#: (threshold, hysteresis half-band): E-Light the dissertation's 0.45–0.55 unless its card carries a
#: measured operating threshold (then ± 0.05, as on-demand-enhance does); UIQM the stage's defaults
QUALITY_DEFAULTS = {
    "e-light": (0.5, 0.05),
    "uiqm": ((_D["uiqm_low"] + _D["uiqm_high"]) / 2, (_D["uiqm_high"] - _D["uiqm_low"]) / 2),
}


class AttentionModels(BaseModel):
    """Which attention models are registered, in preference order."""

    saliency: list[str]
    suim: list[str]
    quality: list[str]
    enhancer: str | None = None


class AttentionSettings(BaseModel):
    mode: Mode = "none"
    saliency_model: str | None = None
    suim_model: str | None = None
    opacity: float = Field(0.6, ge=0.0, le=1.0)
    threshold: float = Field(0.5, gt=0.0, lt=1.0, description="saliency level of the red object contours")
    rois: bool = True
    max_rois: int = 3
    visible: list[str] = Field(default_factory=lambda: list(SUIM_CODES))
    suim_classes: Literal[5, 8] = 8
    on_demand: bool = False
    quality_threshold: float | None = None


def available_models(registry) -> AttentionModels:
    """Registered models per role: the known ids first (in the guided pipelines' order), then any
    other card of that task (a user model)."""

    def order(known: tuple[str, ...], task: str, output: str) -> list[str]:
        ids = [m for m in known if m in registry]
        extra = [c.id for c in registry.cards(task) if c.id not in ids and any(o.name == output for o in c.outputs)]
        return ids + extra

    enh = next((m for m in ENHANCER_ORDER if m in registry), None)
    suim = order(SUIM_ORDER, "segment", "mask")
    best = registry.best("segment", "mask")  # the best measured segmenter is offered first
    if best is not None and best.id in suim:
        suim.remove(best.id)
        suim.insert(0, best.id)
    return AttentionModels(
        saliency=order(SALIENCY_ORDER, "saliency", "saliency"),
        suim=suim,
        quality=[m for m in QUALITY_ORDER if m in registry],
        enhancer=enh,
    )


def hysteresis(on: bool, q: float, low: float, high: float) -> bool:
    """The on-demand-enhance gate (guided.OnDemandEnhance): switch on below `low`, off above `high`,
    otherwise keep the previous state."""
    if q < low:
        return True
    if q > high:
        return False
    return on


def quality_band(model_id: str, threshold: float | None, registry=None) -> tuple[float, float, float]:
    """`(threshold, low, high)` for a quality model; `threshold=None` uses the card's measured
    operating threshold (when `registry` is given and the card has one), else the defaults."""
    centre, half = QUALITY_DEFAULTS.get(model_id, QUALITY_DEFAULTS["e-light"])
    if threshold is None and registry is not None and model_id != "uiqm":
        centre = card_threshold(registry, model_id) or centre
    t = centre if threshold is None else float(threshold)
    return t, t - half, t + half


def _key(model_id: str, idx: int, image: np.ndarray) -> tuple:
    return model_id, idx, image.shape, hash(np.ascontiguousarray(image[::29, ::31]).tobytes())


class AttentionEngine:
    """Per-frame analysis and rendering, GUI-free. `settings` may be replaced at any time."""

    def __init__(self, registry, settings: AttentionSettings | None = None, size: int = 256) -> None:
        self.registry = registry
        self.models = available_models(registry)
        m = self.models
        self.settings = settings or AttentionSettings(
            saliency_model=m.saliency[0] if m.saliency else None, suim_model=m.suim[0] if m.suim else None
        )
        self.size = size  # analysis size (longer side), as guided's `saliency_size`
        self.quality_model = m.quality[0] if m.quality else None
        self.enhancing = True
        self.last: dict = {}
        self._cache: dict[tuple, object] = {}
        self._lock = threading.Lock()

    # -- model outputs (cached per frame) ----------------------------------------------------
    def _cached(self, model_id: str, idx: int, image: np.ndarray, fn):
        key = _key(model_id, idx, image)
        with self._lock:
            if key in self._cache:
                return self._cache[key]
        value = fn()
        with self._lock:
            if len(self._cache) > 16:
                self._cache.clear()
            self._cache[key] = value
        return value

    def _small(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        h, w = image.shape[:2]
        s = min(1.0, self.size / max(h, w))
        if s == 1.0:
            return image, 1.0
        return cv2.resize(image, (max(8, round(w * s)), max(8, round(h * s))), interpolation=cv2.INTER_AREA), s

    def saliency(self, idx: int, image: np.ndarray) -> tuple[np.ndarray, float] | None:
        """`(map at analysis size in [0, 1], scale)` from the selected saliency model."""
        mid = self.settings.saliency_model
        if mid is None:
            return None
        small, s = self._small(image)
        sal = self._cached(mid, idx, image, lambda: self.registry.get(mid).predict(small)["saliency"])
        return A.saliency_map(sal, small.shape[:2]), s

    def mask(self, idx: int, image: np.ndarray) -> np.ndarray | None:
        """SUIM RGB mask at the frame size (computed at the analysis size, nearest-upsampled)."""
        mid = self.settings.suim_model
        if mid is None:
            return None
        small, _ = self._small(image)
        params = {"classes": self.settings.suim_classes} if "classes" in self.registry.card(mid).params else {}
        m = self._cached(
            f"{mid}/{params}", idx, image, lambda: np.asarray(self.registry.get(mid).predict(small, **params)["mask"])
        )
        h, w = image.shape[:2]
        return m if m.shape[:2] == (h, w) else cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST)

    def quality(self, idx: int, image: np.ndarray) -> float | None:
        mid = self.quality_model
        if mid is None:
            return None
        out = self._cached(mid, idx, image, lambda: self.registry.get(mid).predict(image))
        return float(out.get("quality", out.get("uiqm")))

    # -- the two player hooks ----------------------------------------------------------------
    def gate(self, idx: int, image: np.ndarray) -> bool:
        """Whether the player's pipeline runs on this frame ('enhance only when needed')."""
        st = self.settings
        if not st.on_demand or self.quality_model is None:
            self.enhancing = True
            return True
        q = self.quality(idx, image)
        assert q is not None  # (a quality model is set)
        t, low, high = quality_band(self.quality_model, st.quality_threshold, self.registry)
        self.enhancing = hysteresis(self.enhancing, q, low, high)
        self.last.update(quality=q, threshold=t, enhancing=self.enhancing)
        return self.enhancing

    def analyse(self, idx: int, image: np.ndarray) -> dict:
        """The overlay inputs for the current mode: `map` (frame-size saliency-like map in [0, 1]),
        `mask`, `shares`, `rois` (frame pixels)."""
        st = self.settings
        out: dict = {"mode": st.mode, "rois": []}
        h, w = image.shape[:2]
        sal = self.saliency(idx, image) if st.mode in ("saliency", "class-aware") else None
        if st.mode in ("SUIM", "class-aware"):
            mask = self.mask(idx, image)
            if mask is None:
                out["error"] = NO_SUIM
                return out
            out["mask"], out["shares"] = mask, A.class_shares(mask)
        if sal is not None:
            small, s = sal
            if st.mode == "class-aware":
                mh, mw = small.shape
                small = A.class_aware_saliency(
                    cv2.resize(out["mask"], (mw, mh), interpolation=cv2.INTER_NEAREST), st.visible, small
                )
            out["map"] = A.saliency_map(small, (h, w))
            if st.rois:
                boxes = meanshift_rois(
                    small, thr=st.threshold, max_rois=st.max_rois, min_area=16, max_points=ROI_POINTS
                )
                out["rois"] = A.scale_boxes(boxes, s)
        return out

    def render(self, image: np.ndarray, info: dict) -> np.ndarray:
        st = self.settings
        out = image
        if "map" in info:
            out = A.saliency_overlay(out, info["map"], st.opacity, st.threshold)
        elif "mask" in info:
            out = A.suim_overlay(out, info["mask"], st.visible, st.opacity)
        if info.get("rois"):
            out = A.draw_rois(out, info["rois"])
        return out

    def overlay(self, idx: int, image: np.ndarray, processed, pname, view: str = "split"):
        """`player.overlays` hook: draw on the original (on the processed image instead when the
        view shows only that and it has the frame's size); an off gate shows the original as the
        processed view."""
        if self.settings.on_demand and not self.enhancing:
            processed, pname = image, "enhancer off (quality ok)"
        if self.settings.mode == "none":
            self.last.update(rois=[], shares=None, error=None)
            return image, processed, pname
        info = self.analyse(idx, image)
        self.last.update(rois=info["rois"], shares=info.get("shares"), error=info.get("error"))
        same = (
            isinstance(processed, np.ndarray)
            and processed.ndim == 3
            and processed.dtype == np.uint8
            and processed.shape[:2] == image.shape[:2]
        )
        if same and view == "processed":
            return image, self.render(processed, info), pname
        if same and info["rois"]:  # RoI boxes continue across the split / both halves
            processed = A.draw_rois(processed, info["rois"], numbers=False)
        return self.render(image, info), processed, pname


def _label(mid: str) -> str:
    return LABELS.get(mid, mid)


class AttentionView:
    """The 'Attention (where to look)' folder of one client's Player tab."""

    def __init__(self, client, services, player, zoom=None, results=None) -> None:
        self.client, self.svc, self.player, self.zoom = client, services, player, zoom
        self.results = results  # the results dock: the SUIM legend sits next to the frame
        self.engine = eng = AttentionEngine(services.registry)
        m = eng.models
        gui = client.gui
        self._sal = {_label(x): x for x in m.saliency}
        self._suim = {_label(x): x for x in m.suim}
        modes = [x for x in MODES if m.suim or x in ("none", "saliency")]
        self._shown: dict[tuple[int, str], object] = {}
        qm = eng.quality_model or "uiqm"
        t, _, _ = quality_band(qm, None, services.registry)
        lo, hi = GAUGE_RANGE.get(qm, (0.0, 1.0))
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
            self._build_suim(gui)
            with gui.add_folder("Quality / on-demand enhancement"):
                self.gui_gauge = gui.add_image(A.quality_gauge(float("nan"), lo, hi, t), label=_label(qm), format="png")
                self.gui_quality = gui.add_markdown("_quality appears when 'enhance only when needed' is on._")
                self.gui_ondemand = gui.add_checkbox(
                    "Enhance only when needed", False, hint="run the pipeline only while quality is low (hysteresis)"
                )
                self.gui_qthr = gui.add_slider("Quality threshold", lo, hi, 0.01 if hi <= 1 else 0.05, t)
        self._range = (lo, hi)
        self._mode = "none"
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

        @self.gui_mode.on_update
        def _(_e) -> None:
            mode = self.gui_mode.value
            if self.gui_classes and mode != self._mode and "class-aware" in (mode, self._mode):
                keep = CLASS_AWARE if mode == "class-aware" else SUIM_CODES  # the dissertation's defaults
                for code, h in self.gui_classes.items():
                    h.value = code in keep
            self._mode = mode
            self.apply()

        @self.gui_ondemand.on_update
        def _(_e) -> None:
            if self.gui_ondemand.value and player.state.pipeline == "(none)" and m.enhancer:
                player.gui_pipeline.value = m.enhancer  # something to switch on and off
            self.apply()

        if zoom is not None:

            @client.scene.on_click()
            def _(event) -> None:
                self.click(event.screen_pos)

        player.gates.append(eng.gate)
        player.overlays.append(self.overlay)
        self.apply()

    def _build_suim(self, gui) -> None:
        """The SUIM legend: model, head (8 | 5 classes), swatches + pixel shares, per-class checkboxes."""
        # the SUIM handles (viser GUI handles), or None / {} when no SUIM model is installed
        self.gui_suim: Any
        self.gui_head: Any
        self.gui_legend: Any
        self.gui_classes: dict[str, Any]
        self.gui_suim_folder: Any
        if not self._suim:
            self.gui_suim, self.gui_head, self.gui_legend, self.gui_classes = None, None, None, {}
            self.gui_suim_folder = None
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

    def apply(self) -> None:
        """GUI values → engine settings; re-render a paused frame."""
        eng = self.engine
        visible = [c for c, h in self.gui_classes.items() if h.value] if self.gui_classes else list(SUIM_CODES)
        eng.settings = AttentionSettings(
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
        self.gui_sal.visible = eng.settings.mode in ("saliency", "class-aware")
        self.gui_thr.visible = self.gui_rois.visible = self.gui_sal.visible
        if self.gui_suim_folder is not None:
            self.gui_suim_folder.visible = eng.settings.mode in ("SUIM", "class-aware")
            if self.results is not None:  # the legend lives in the dock: shown with the SUIM modes only
                self.gui_legend.visible = self.gui_suim_folder.visible
                if self.gui_legend.visible:
                    self.results.show()
        self.player.state.dirty = True

    def overlay(self, idx: int, image, processed, pname):
        out = self.engine.overlay(idx, image, processed, pname, self.player.state.view)
        self.update_panel()
        return out

    def update_panel(self) -> None:
        """Legend shares, RoI list, gauge: sent only when they change."""
        last, st = self.engine.last, self.engine.settings
        if self.gui_legend is not None and last.get("shares") is not None:
            classes = None if st.suim_classes == 8 else FIVE_CLASS
            self._set(self.gui_legend, "content", A.legend_html(last["shares"], st.visible, classes))
        rois = last.get("rois") or []
        info = last.get("error") or (
            f"{len(rois)} RoI(s): "
            + ", ".join(f"**{i + 1}** {w}×{h} @ ({x},{y})" for i, (x, y, w, h) in enumerate(rois))
            if rois
            else ""
        )
        self._set(self.gui_info, "content", info)
        if st.on_demand and last.get("quality") is not None:
            q, t = last["quality"], last["threshold"]
            lo, hi = self._range
            self._set(self.gui_gauge, "image", A.quality_gauge(q, lo, hi, t), key=(round(q, 3), round(t, 3)))
            state = "**ON** (quality below threshold)" if last["enhancing"] else "off (quality ok)"
            self._set(
                self.gui_quality,
                "content",
                f"{_label(str(self.engine.quality_model))} **{q:.3f}** · threshold {t:.2f} · enhancer {state}",
            )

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
        x, y = geo.to_frame(*screen_pos)
        i = A.roi_at(rois, x, y)
        if i is None:
            return None
        threading.Thread(target=self.zoom.zoom, args=(tuple(rois[i]),), daemon=True).start()
        return {"roi": i, "box": tuple(rois[i])}
