"""Zoom-in on a RoI of a frame, GUI-free (tested): which super-resolution model and scale a zoom
uses (`app.systems.superres.roi` picks by RoI size under 'auto'; a chosen model brings its card's
scale) and the super-resolution run itself, timed as inference only (a first-use model is prepared
before, through `app.pipeline.model_prep`). The dashboard's zoom panel is `app.views.zoom`."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from app.frames import Frame
from app.systems.superres.roi import pick_zoom_model, zoom_models

AUTO = "auto (by RoI size)"
MIN_SIDE = 4


def zoom_choices(registry) -> list[str]:
    """The zoom panel's model options: `AUTO`, then the best registered SR model per scale."""
    return [AUTO] + sorted(set(zoom_models(registry.ids()).values()))


def zoom_model(registry, choice: str, w: int, h: int, target: int = 256) -> tuple[str, int]:
    """`(model id, scale)` for a `w × h` RoI: by size under `AUTO`, else the chosen model and its card's scale."""
    if choice == AUTO:
        return pick_zoom_model(registry.ids(), w, h, target)
    return choice, int(getattr(registry.card(choice), "scale", 2) or 2)


@dataclass(frozen=True)
class Zoomed:
    """A super-resolved RoI: the image, its model, scale and inference time."""

    image: np.ndarray
    model: str
    scale: int
    ms: float


def crop(frame: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """`box = (x, y, w, h)` of `frame` (contiguous, for the models)."""
    x, y, w, h = box
    return np.ascontiguousarray(frame[y : y + h, x : x + w])


def super_resolve(pipelines, image: np.ndarray, idx: int, model_id: str, scale: int) -> Zoomed:
    """Run SR / SESR model `model_id` on `image` (its `sesr` output, else `sr`)."""
    t0 = time.perf_counter()
    res = pipelines.build(model_id).process(Frame(image, idx))
    ms = (time.perf_counter() - t0) * 1000
    return Zoomed(res.outputs.get("sesr", res.outputs.get("sr")), model_id, scale, ms)
