"""Overlays burned into images and videos (supervision-style: style in __init__, data in annotate).

Every annotator takes a `(H, W, 3) uint8 RGB` scene and returns an annotated copy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np

PALETTE = [(255, 64, 64), (64, 200, 255), (255, 210, 0), (120, 255, 120), (255, 120, 255), (255, 255, 255)]


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, color=(255, 255, 255)) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)


class HudAnnotator:
    """Lines of text (frame index, time, scalar results, timings) in a corner."""

    def __init__(self, scale: float = 0.45, corner: str = "top-left", max_lines: int = 12) -> None:
        self.scale, self.corner, self.max_lines = scale, corner, max_lines

    def annotate(self, scene: np.ndarray, lines: Sequence[str]) -> np.ndarray:
        out = scene.copy()
        step = int(22 * self.scale / 0.45)
        h = out.shape[0]
        for i, line in enumerate(list(lines)[: self.max_lines]):
            y = 16 + i * step if self.corner.startswith("top") else h - 10 - (len(lines) - 1 - i) * step
            _text(out, line, (8, y), self.scale)
        return out


class BoxAnnotator:
    """Boxes `{"label", "score", "box": [x, y, w, h]}` with a label tag."""

    def __init__(self, thickness: int = 2, scale: float = 0.45) -> None:
        self.thickness, self.scale = thickness, scale

    def annotate(self, scene: np.ndarray, boxes: Sequence[Mapping[str, Any]]) -> np.ndarray:
        out = scene.copy()
        labels: dict[str, int] = {}
        for b in boxes:
            x, y, w, h = (int(round(v)) for v in b["box"])
            lab = str(b.get("label", ""))
            color = PALETTE[labels.setdefault(lab, len(labels)) % len(PALETTE)]
            cv2.rectangle(out, (x, y), (x + w, y + h), color, self.thickness)
            tag = lab + (f" {float(b['score']):.2f}" if "score" in b else "")
            if tag.strip():
                _text(out, tag, (x + 2, max(12, y - 4)), self.scale, color)
        return out


def frame_hud_lines(index: int, timestamp: float, data: Mapping[str, Any], timings_ms: Mapping[str, float]) -> list[str]:
    """HUD lines for a processed frame: index/time, scalar outputs, total latency."""
    lines = [f"frame {index}  t={timestamp:.2f}s"]
    for k, v in data.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            lines.append(f"{k}: {v:.3f}")
    if timings_ms:
        lines.append(f"{sum(timings_ms.values()):.0f} ms")
    return lines


def burn(scene: np.ndarray, index: int, timestamp: float, data: Mapping[str, Any],
         timings_ms: Mapping[str, float]) -> np.ndarray:
    """The default overlay for saved videos: boxes outputs (any list of box dicts) + a HUD."""
    out = scene
    for v in data.values():
        if isinstance(v, list) and v and isinstance(v[0], Mapping) and "box" in v[0]:
            out = BoxAnnotator().annotate(out, v)
    return HudAnnotator().annotate(out, frame_hud_lines(index, timestamp, data, timings_ms))
