"""The dashboard's attention analysis, GUI-free (Ch. 8 'How Does Visual Attention Modeling Help?',
'Is Class-aware Saliency Estimation Feasible?', 'How to Enable On-demand Image Enhancement?').

`AttentionEngine` plugs into the player loop through two hooks: `gate` (before the pipeline runs:
'enhance only when needed', the on-demand-enhance hysteresis of `app.systems.saliency.on_demand`)
and `overlay` (before the frame is composed: saliency, SUIM masks, class-aware saliency, mean-shift
RoI boxes, drawn by `app.render.attention`). `app.views.attention_view` is its viser panel.

Models are picked at run time from what is registered: saliency SVAM-Net Light / SVAM-Net /
spectral residual (guided.SALIENCY_ORDER), quality E-Light → UIQM (guided.QUALITY_ORDER), SUIM
SUIM-Net RSB / VGG.
"""

from __future__ import annotations

import threading
from typing import Literal

import cv2
import numpy as np
from pydantic import BaseModel, Field

from app.metrics.segmentation import SUIM_CODES
from app.render import attention as A
from app.systems.saliency.guided import ENHANCER_ORDER, QUALITY_ORDER, SALIENCY_ORDER
from app.systems.saliency.on_demand import hysteresis, quality_band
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


def label(mid: str) -> str:
    """A model id as the panel names it (`svam-net-light` → 'SVAM-Net Light')."""
    return LABELS.get(mid, mid)


def roi_summary(last: dict) -> str:
    """The panel's RoI line for the engine's `last` frame: the error (no SUIM model), else the RoIs."""
    rois = last.get("rois") or []
    return last.get("error") or (
        f"{len(rois)} RoI(s): " + ", ".join(f"**{i + 1}** {w}×{h} @ ({x},{y})" for i, (x, y, w, h) in enumerate(rois))
        if rois
        else ""
    )


def quality_summary(quality_model: str | None, last: dict) -> str:
    """The quality line under the gauge: score, threshold and whether the enhancer runs."""
    q, t = last["quality"], last["threshold"]
    state = "**ON** (quality below threshold)" if last["enhancing"] else "off (quality ok)"
    return f"{label(str(quality_model))} **{q:.3f}** · threshold {t:.2f} · enhancer {state}"


def default_classes(previous: str, mode: str) -> tuple[str, ...] | None:
    """The SUIM classes to check when the overlay mode changes into or out of 'class-aware' (the
    dissertation's configuration HD = RO = FV = WR = 1 going in, every class going out); None: keep."""
    if mode == previous or "class-aware" not in (mode, previous):
        return None
    return CLASS_AWARE if mode == "class-aware" else tuple(SUIM_CODES)
