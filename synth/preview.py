"""Preview images of a sample's ground-truth layers (pure image producers for the dashboard)."""

from __future__ import annotations

import cv2
import numpy as np

from synth.samples import Sample
from synth.scene.diver import OPENPOSE_PAIRS

__all__ = ["LAYERS", "layer_image", "draw_annotations"]

LAYERS = ("degraded", "clean", "depth", "classes", "saliency", "instances", "key-points & boxes")
_BOX_COLORS = {1: (60, 120, 255), 4: (255, 60, 60), 6: (255, 230, 0)}


def _depth_rgb(depth: np.ndarray) -> np.ndarray:
    d = depth.copy()
    valid = d > 0
    if valid.any():
        lo, hi = np.percentile(d[valid], [1, 99])
        d = np.clip((d - lo) / max(hi - lo, 1e-6), 0, 1)
    img = cv2.applyColorMap((255 - d * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1].copy()
    img[~valid] = 0
    return img


def draw_annotations(img: np.ndarray, s: Sample) -> np.ndarray:
    """Boxes (divers blue, robots red, fish yellow) and OpenPose-18 skeletons of visible joints."""
    out = img.copy()
    for b, c in zip(s.boxes.astype(int), s.box_classes):
        cv2.rectangle(out, (b[0], b[1]), (b[2] - 1, b[3] - 1), _BOX_COLORS.get(int(c), (255, 255, 255)), 1)
    for kp, vis in zip(s.keypoints, s.keypoints_visible):
        for a, b in OPENPOSE_PAIRS:
            if vis[a] and vis[b]:
                cv2.line(out, tuple(np.round(kp[a]).astype(int)), tuple(np.round(kp[b]).astype(int)), (0, 255, 120), 1)
        for p, v in zip(kp, vis):
            if v:
                cv2.circle(out, tuple(np.round(p).astype(int)), 2, (255, 0, 200), -1)
    return out


def layer_image(s: Sample, layer: str) -> np.ndarray:
    """``(H, W, 3) uint8`` RGB picture of one layer (see :data:`LAYERS`)."""
    if layer == "degraded":
        return s.degraded
    if layer == "clean":
        return s.clean
    if layer == "depth":
        return _depth_rgb(s.depth)
    if layer == "classes":
        return s.class_rgb
    if layer == "saliency":
        return (s.degraded * (0.35 + 0.65 * s.saliency[..., None])).astype(np.uint8)
    if layer == "instances":
        rng = np.random.default_rng(3)
        lut = rng.integers(40, 255, (int(s.instances.max()) + 1, 3)).astype(np.uint8)
        lut[0] = 0
        return lut[s.instances]
    return draw_annotations(s.degraded, s)
