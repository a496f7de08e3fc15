"""Annotators for the value types of `app.core.values`, and `annotate_value`, which picks one by type.

Style goes to each annotator's `__init__`, data to `annotate(scene, value)`; every call takes a
`(H, W, 3) uint8 RGB` scene and returns an annotated copy (supervision's annotator contract).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from app.core.values import Boxes, Keypoints, Mask, SaliencyMap
from app.render.overlay import PALETTE, BoxAnnotator


class BoxesAnnotator:
    """`Boxes` as labelled rectangles (the same drawing as `BoxAnnotator` over the JSON format)."""

    def __init__(self, thickness: int = 2, scale: float = 0.45) -> None:
        self._inner = BoxAnnotator(thickness, scale)

    def annotate(self, scene: np.ndarray, boxes: Boxes) -> np.ndarray:
        return self._inner.annotate(scene, boxes.to_json())


class MaskAnnotator:
    """`Mask` blended over the scene: `out = (1 − opacity)·scene + opacity·palette[class]`."""

    def __init__(self, opacity: float = 0.5) -> None:
        if not 0.0 <= opacity <= 1.0:
            raise ValueError(f"opacity must be in [0, 1], got {opacity}")
        self.opacity = opacity

    def annotate(self, scene: np.ndarray, mask: Mask) -> np.ndarray:
        rgb = mask.to_rgb()
        if rgb.shape[:2] != scene.shape[:2]:
            rgb = cv2.resize(rgb, (scene.shape[1], scene.shape[0]), interpolation=cv2.INTER_NEAREST)
        out = scene.astype(np.float32) * (1.0 - self.opacity) + rgb.astype(np.float32) * self.opacity
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)


class HeatMapAnnotator:
    """`SaliencyMap` as the dissertation's green layer with red object contours (`saliency_overlay`)."""

    def __init__(self, opacity: float = 0.6, threshold: float = 0.5, contours: bool = True) -> None:
        self.opacity, self.threshold, self.contours = opacity, threshold, contours

    def annotate(self, scene: np.ndarray, saliency: SaliencyMap) -> np.ndarray:
        from app.render.attention import saliency_overlay

        return saliency_overlay(scene, saliency.map, self.opacity, self.threshold, self.contours)


class KeypointsAnnotator:
    """`Keypoints` as filled dots (visible joints only), one palette colour per instance."""

    def __init__(self, radius: int = 3) -> None:
        self.radius = radius

    def annotate(self, scene: np.ndarray, keypoints: Keypoints) -> np.ndarray:
        out = scene.copy()
        for i in range(len(keypoints)):
            color = PALETTE[i % len(PALETTE)]
            for (x, y), v in zip(keypoints.xy[i], keypoints.visible[i]):
                if v:
                    cv2.circle(out, (int(round(x)), int(round(y))), self.radius, color, -1, cv2.LINE_AA)
        return out


ANNOTATORS: dict[type, type] = {
    Boxes: BoxesAnnotator,
    Mask: MaskAnnotator,
    SaliencyMap: HeatMapAnnotator,
    Keypoints: KeypointsAnnotator,
}


def is_value(value: Any) -> bool:
    return type(value) in ANNOTATORS


def annotate_value(scene: np.ndarray, value: Any) -> np.ndarray:
    """Draw any value type with its default annotator; `TypeError` names the supported types."""
    cls = ANNOTATORS.get(type(value))
    if cls is None:
        raise TypeError(f"no annotator for {type(value).__name__}; supported: {[t.__name__ for t in ANNOTATORS]}")
    return cls().annotate(scene, value)
