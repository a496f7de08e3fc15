"""Saliency-guided processing (Ch. 8 'How Does Visual Attention Modeling Help?' and 'How to Enable
On-demand Image Enhancement?'): spend the expensive models only where and when they matter.

Stage types (`STAGES`, registered by `app.systems`) and their pipelines:
- `roi-enhance`: saliency → salient RoIs (mean-shift) → each RoI resized into a network-sized patch
  → enhanced → resized back and feather-blended over the cheaply corrected frame (gray-world).
- `roi-sesr`: saliency → the most salient RoI → super-resolved with the scale picked from its size.
- `on-demand-enhance`: a quality score gates the enhancer per frame with hysteresis (enhance when
  the score falls below `low`, stop when it rises above `high`); stateful.

Models are chosen at run time from what is registered (`auto`): SVAM-Net Light → SVAM-Net →
spectral residual for saliency; FUnIE-GAN → gw-clahe for enhancement; E-Light → UIQM for quality.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from app.core.values import normalize_saliency
from app.frames import Frame
from app.inference.base import ParamError
from app.inference.card import OutputSpec
from app.pipeline.core import PipelineSpec, StageSpec
from app.systems.saliency.on_demand import (
    BAND_HALF,
    ELIGHT_HIGH,
    ELIGHT_LOW,
    UIQM_HIGH,
    UIQM_LOW,
    card_threshold,
    hysteresis,
)
from app.systems.saliency.roi import meanshift_rois
from app.systems.superres.roi import pick_zoom_model

SALIENCY_ORDER = ("svam-net-light", "svam-net", "spectral-residual")
ENHANCER_ORDER = ("funie-gan", "gw-clahe")
QUALITY_ORDER = ("e-light", "uiqm")


def _pick(registry, requested: str, order: tuple[str, ...], what: str) -> str:
    if requested != "auto":
        if requested not in registry:
            raise ParamError(f"{what} model {requested!r} is not registered")
        return requested
    for mid in order:
        if mid in registry:
            return mid
    raise ParamError(f"no {what} model registered (tried {', '.join(order)})")


def gray_world(img: np.ndarray) -> np.ndarray:
    """The cheap global correction under the enhanced RoIs."""
    f = img.astype(np.float32)
    means = f.reshape(-1, 3).mean(0) + 1e-6
    return np.clip(f * (means.mean() / means), 0, 255).astype(np.uint8)


def feather(h: int, w: int, margin: int) -> np.ndarray:
    """`(h, w)` blending weight: 1 inside, linear ramp over `margin` px at the borders."""
    m = max(1, min(margin, h // 2, w // 2))
    wy = np.minimum(np.minimum(np.arange(h) + 1, np.arange(h)[::-1] + 1) / m, 1.0)
    wx = np.minimum(np.minimum(np.arange(w) + 1, np.arange(w)[::-1] + 1) / m, 1.0)
    return np.outer(wy, wx).astype(np.float32)


def expand(box: Sequence[int], pad: float, W: int, H: int) -> tuple[int, int, int, int]:
    x, y, w, h = box
    dx, dy = int(w * pad), int(h * pad)
    x0, y0 = max(0, x - dx), max(0, y - dy)
    x1, y1 = min(W, x + w + dx), min(H, y + h + dy)
    return x0, y0, x1 - x0, y1 - y0


class _Base:
    outputs: dict[str, OutputSpec] = {}
    defaults: dict[str, Any]  # each stage's parameters and their defaults

    def __init__(self, spec: StageSpec, registry) -> None:
        self.spec, self.registry = spec, registry
        self.name = spec.name or spec.model
        self.params = {**self.defaults, **spec.params}
        unknown = set(spec.params) - set(self.defaults)
        if unknown:
            raise ParamError(
                f"stage {self.name!r} has no parameter(s) {sorted(unknown)}; known: {sorted(self.defaults)}"
            )

    def output_specs(self) -> dict[str, OutputSpec]:
        return dict(self.outputs)

    def reset(self) -> None:
        pass

    def _run(self, model_id: str, image: np.ndarray, **params: Any) -> dict[str, Any]:
        return self.registry.get(model_id).predict(image, **params)

    def _saliency_small(self, img: np.ndarray) -> tuple[np.ndarray, float]:
        """Saliency computed on a copy whose longer side is `saliency_size`; returns (map in [0,1], scale)."""
        H, W = img.shape[:2]
        sal_id = _pick(self.registry, self.params["saliency"], SALIENCY_ORDER, "saliency")
        s = self.params["saliency_size"] / max(H, W)
        small = cv2.resize(img, (max(8, round(W * s)), max(8, round(H * s))), interpolation=cv2.INTER_AREA)
        return normalize_saliency(self._run(sal_id, small)["saliency"]), s


class RoiEnhance(_Base):
    defaults = {
        "saliency": "auto",
        "enhancer": "auto",
        "max_rois": 3,
        "threshold": 0.5,
        "pad": 0.15,
        "patch": 256,
        "saliency_size": 256,
    }
    outputs = {
        "enhanced": OutputSpec(
            name="enhanced", kind="image", value_range=(0, 255), description="RoIs enhanced over a gray-world frame"
        ),
        "saliency": OutputSpec(name="saliency", kind="score_map", value_range=(0, 1)),
        "rois": OutputSpec(name="rois", kind="boxes", description="[{'label','score','box'}] enhanced RoIs"),
        "enhanced_share": OutputSpec(
            name="enhanced_share", kind="scalar", description="fraction of pixels sent to the enhancer"
        ),
    }

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        p = self.params
        img = frame.image
        H, W = img.shape[:2]
        enh_id = _pick(self.registry, p["enhancer"], ENHANCER_ORDER, "enhancement")
        sal_small, s = self._saliency_small(img)
        sal = cv2.resize(sal_small, (W, H), interpolation=cv2.INTER_LINEAR)
        rois = meanshift_rois(sal_small, thr=p["threshold"], max_rois=p["max_rois"])
        out = gray_world(img).astype(np.float32)
        boxes, area = [], 0
        for bx in rois:
            x, y, w, h = expand(tuple(int(round(v / s)) for v in bx), p["pad"], W, H)
            if w < 8 or h < 8:
                continue
            crop = img[y : y + h, x : x + w]
            patch = cv2.resize(crop, (p["patch"], p["patch"]), interpolation=cv2.INTER_AREA)
            enh = self._run(enh_id, np.ascontiguousarray(patch))["enhanced"]
            enh = cv2.resize(enh, (w, h), interpolation=cv2.INTER_CUBIC).astype(np.float32)
            a = feather(h, w, max(4, min(w, h) // 8))[..., None]
            out[y : y + h, x : x + w] = a * enh + (1 - a) * out[y : y + h, x : x + w]
            area += w * h
            boxes.append({"label": "salient", "score": float(sal[y : y + h, x : x + w].mean()), "box": [x, y, w, h]})
        return {
            "enhanced": np.clip(out, 0, 255).astype(np.uint8),
            "saliency": sal,
            "rois": boxes,
            "enhanced_share": min(1.0, area / float(H * W)),
        }


class RoiSesr(_Base):
    defaults = {"saliency": "auto", "threshold": 0.5, "pad": 0.1, "target": 256, "saliency_size": 256}
    outputs = {
        "sesr": OutputSpec(
            name="sesr", kind="image", value_range=(0, 255), description="the super-resolved salient RoI"
        ),
        "saliency": OutputSpec(name="saliency", kind="score_map", value_range=(0, 1)),
        "roi": OutputSpec(name="roi", kind="json", description="{'box': [x,y,w,h], 'model', 'scale'}"),
    }

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        p = self.params
        img = frame.image
        H, W = img.shape[:2]
        sal_small, s = self._saliency_small(img)
        rois = meanshift_rois(sal_small, thr=p["threshold"], max_rois=1)
        box = expand(tuple(int(round(v / s)) for v in rois[0]), p["pad"], W, H) if rois else (0, 0, W, H)
        x, y, w, h = box
        model_id, scale = pick_zoom_model(self.registry.ids(), w, h, p["target"])
        res = self._run(model_id, np.ascontiguousarray(img[y : y + h, x : x + w]))
        return {
            "sesr": res.get("sesr", res.get("sr")),
            "saliency": cv2.resize(sal_small, (W, H)),
            "roi": {"box": [x, y, w, h], "model": model_id, "scale": scale},
        }


class OnDemandEnhance(_Base):
    """Hysteresis gate: `low`/`high` thresholds on the quality score (E-Light in [0, 1]; UIQM's own
    scale when E-Light is not installed — set the thresholds accordingly).

    `low`/`high` < 0 (the default) means: the quality model card's measured operating threshold
    t (``operating_threshold.youden_j``) ± 0.05, else the dissertation's 0.45 / 0.55
    (Ch. 8 reports E-Light thresholds of 0.40–0.55)."""

    defaults = {
        "quality": "auto",
        "enhancer": "auto",
        "low": -1.0,
        "high": -1.0,
        "uiqm_low": UIQM_LOW,
        "uiqm_high": UIQM_HIGH,
    }
    outputs = {
        "enhanced": OutputSpec(name="enhanced", kind="image", value_range=(0, 255)),
        "quality": OutputSpec(name="quality", kind="scalar"),
        "enhancing": OutputSpec(name="enhancing", kind="scalar", description="1 while the enhancer is on"),
    }

    def __init__(self, spec: StageSpec, registry) -> None:
        super().__init__(spec, registry)
        self.on = False

    def reset(self) -> None:
        self.on = False

    def _thresholds(self, q_id: str) -> tuple[float, float]:
        p = self.params
        if p["low"] >= 0 and p["high"] >= 0:
            return float(p["low"]), float(p["high"])
        t = card_threshold(self.registry, q_id)
        lo, hi = (t - BAND_HALF, t + BAND_HALF) if t is not None else (ELIGHT_LOW, ELIGHT_HIGH)
        return (float(p["low"]) if p["low"] >= 0 else lo), (float(p["high"]) if p["high"] >= 0 else hi)

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        p = self.params
        q_id = _pick(self.registry, p["quality"], QUALITY_ORDER, "quality")
        q_out = self._run(q_id, frame.image)
        raw_q: Any = q_out.get("quality", q_out.get("uiqm"))
        q = float(raw_q)
        low, high = self._thresholds(q_id) if q_id != "uiqm" else (p["uiqm_low"], p["uiqm_high"])
        self.on = hysteresis(self.on, q, low, high)
        img = (
            self._run(_pick(self.registry, p["enhancer"], ENHANCER_ORDER, "enhancement"), frame.image)["enhanced"]
            if self.on
            else frame.image
        )
        return {"enhanced": img, "quality": q, "enhancing": int(self.on)}


#: Stage types of this system (registered by `app.systems.stage_types`).
STAGES = {"roi-enhance": RoiEnhance, "roi-sesr": RoiSesr, "on-demand-enhance": OnDemandEnhance}

PIPELINES = [
    PipelineSpec(
        id="roi-enhance",
        name="Salient-RoI enhancement",
        description="saliency → mean-shift RoIs → enhance only the RoIs over a gray-world frame",
        stages=[StageSpec(model="roi-enhance")],
    ),
    PipelineSpec(
        id="roi-sesr",
        name="Salient-RoI super-resolution",
        description="saliency → most salient RoI → SR/SESR with the scale chosen from the RoI size",
        stages=[StageSpec(model="roi-sesr")],
    ),
    PipelineSpec(
        id="on-demand-enhance",
        name="On-demand enhancement",
        description="quality score gates the enhancer per frame with hysteresis",
        stateful=True,
        stages=[StageSpec(model="on-demand-enhance")],
    ),
]
