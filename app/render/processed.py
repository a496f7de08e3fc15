"""What the 'processed' side of a frame shows for one frame's results (pure; tested): the chosen
image output with the frame's other results drawn on it, a mask / score map as a layer over the
frame, or the frame with the results of pipelines that make no image — all through
`app.render.overlay`."""

from __future__ import annotations

from collections.abc import Collection
from types import SimpleNamespace
from typing import Any

import numpy as np

from app.pipeline.outputs import IMAGE_KINDS
from app.render.compare import as_rgb
from app.render.overlay import annotate_results


def processed_view(
    frame: np.ndarray,
    outputs: dict[str, Any],
    specs: dict[str, Any],
    choice: str | None = None,
    hidden: Collection[str] = (),
) -> tuple[np.ndarray | None, str | None, bool]:
    """What the 'processed' side shows for one frame's results (pure; tested).

    Returns `(image, name, is_image_output)`: an image output (the chosen one, else the first) with
    boxes / tokens / servo vectors drawn on it when it has the frame's size; a mask or score map
    as a layer over the frame (with its legend) unless explicitly chosen as the output; for
    pipelines without image outputs (detectors, followers, gestures) the frame with their results.
    `is_image_output` says whether the image is a picture the pipeline made (UIQM applies).
    `hidden`: mask class codes left undrawn (the player's per-class toggles)."""
    kinds = {n: getattr(specs.get(n), "kind", None) for n in outputs}
    for n, v in outputs.items():  # a one-channel 'image' (a saliency map) is a map, not a picture
        if kinds[n] == "image" and isinstance(v, np.ndarray) and v.ndim == 2:
            kinds[n] = "score_map"
    specs = {**specs, **{n: SimpleNamespace(kind=k) for n, k in kinds.items() if k is not None}}
    images = {
        n: v for n, v in outputs.items() if kinds[n] in IMAGE_KINDS and isinstance(v, np.ndarray) and v.ndim in (2, 3)
    }
    others = {n: v for n, v in outputs.items() if n not in images}
    name = choice if choice in images else next((n for n in images if kinds[n] == "image"), next(iter(images), None))
    if name is None:
        out, drawn = annotate_results(frame, others, specs, layers=False)
        return (out, "results", False) if drawn else (None, None, False)
    value = images[name]
    same = value.shape[:2] == frame.shape[:2]
    if kinds[name] == "image" or choice == name:
        img = as_rgb(value)
        if same:
            img, _ = annotate_results(img, others, specs, layers=False)
        return img, name, kinds[name] == "image"
    layer = {name: value, **others}
    out, _ = annotate_results(frame, layer, specs, layers=True, hidden=hidden)
    return out, f"{name} overlay", False
