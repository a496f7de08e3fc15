"""Label spaces of the annotation tasks.

Masks are stored as ``(H, W) uint8``: for SUIM tasks the value is the SUIM class index (== 3-bit RGB
code ``4R + 2G + B``, see :data:`app.metrics.segmentation.SUIM_CLASSES`) — also for the 5-class subset,
so exports stay SUIM-compatible; for saliency it is the saliency level 0..255 (binary task: 0 / 255).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.metrics.segmentation import SUIM_CLASSES

#: SUIM-Net's 5-class subset: HD, WR, RO, RI, FV; PF and SR fold into the background.
SUIM5_CODES = ("BW", "HD", "WR", "RO", "RI", "FV")

TASKS = {
    "saliency": "binary saliency (0 / 255)",
    "saliency-soft": "soft saliency (0..255)",
    "suim": "SUIM semantic segmentation, 8 classes",
    "suim5": "SUIM semantic segmentation, 5 classes + background",
}


def task_classes(task: str) -> list[dict]:
    """Legend of a task: ``[{value, code, name, rgb, key}]`` (``key`` = keyboard shortcut)."""
    if task in ("saliency", "saliency-soft"):
        return [
            {"value": 0, "code": "BG", "name": "Background", "rgb": [0, 0, 0], "key": "1"},
            {"value": 255, "code": "SAL", "name": "Salient", "rgb": [255, 255, 255], "key": "2"},
        ]
    if task in ("suim", "suim5"):
        keep = SUIM5_CODES if task == "suim5" else [c.code for c in SUIM_CLASSES]
        out: list[dict[str, Any]] = []
        for i, c in enumerate(SUIM_CLASSES):
            if c.code in keep:
                out.append({"value": i, "code": c.code, "name": c.name, "rgb": list(c.rgb), "key": str(len(out) + 1)})
        return out
    raise ValueError(f"unknown task {task!r}; choose one of {sorted(TASKS)}")


def conform(task: str, mask: np.ndarray) -> np.ndarray:
    """Clamp a mask into the task's label space (binary saliency → 0/255 at 128; suim5 folds PF/SR to BW)."""
    m = np.asarray(mask, dtype=np.uint8)
    if task == "saliency":
        return np.where(m >= 128, 255, 0).astype(np.uint8)
    if task == "suim5":
        allowed = np.zeros(256, bool)
        allowed[[c["value"] for c in task_classes(task)]] = True
        return np.where(allowed[m], m, 0).astype(np.uint8)
    if task == "suim" and m.size and m.max() > 7:
        raise ValueError("SUIM masks hold class indices 0..7")
    return m
