"""Overlays burned into images and videos (supervision-style: style in __init__, data in annotate).

Every annotator takes a `(H, W, 3) uint8 RGB` scene and returns an annotated copy.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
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


def frame_hud_lines(
    index: int, timestamp: float, data: Mapping[str, Any], timings_ms: Mapping[str, float]
) -> list[str]:
    """HUD lines for a processed frame: index/time, scalar outputs, total latency."""
    lines = [f"frame {index}  t={timestamp:.2f}s"]
    for k, v in data.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            lines.append(f"{k}: {v:.3f}")
    if timings_ms:
        lines.append(f"{sum(timings_ms.values()):.0f} ms")
    return lines


def burn(
    scene: np.ndarray, index: int, timestamp: float, data: Mapping[str, Any], timings_ms: Mapping[str, float]
) -> np.ndarray:
    """The default overlay for saved videos: boxes outputs (any list of box dicts), value types
    (`app.core.values`: drawn by their annotator, `app.render.values`) + a HUD."""
    from app.render.values import annotate_value, is_value

    out = scene
    for v in data.values():
        if isinstance(v, list) and v and isinstance(v[0], Mapping) and "box" in v[0]:
            out = BoxAnnotator().annotate(out, v)
        elif is_value(v):
            out = annotate_value(out, v)
    return HudAnnotator().annotate(out, frame_hud_lines(index, timestamp, data, timings_ms))


# -- every result type, for the player (and anything else that shows a processed frame) ---------

#: the servo command scalars of the diver-following controller (Ch. 4 'autonomous diver following')
SERVO_KEYS = ("yaw", "pitch", "surge")
STATE_COLORS = {"tracking": (90, 220, 120), "uncertain": (240, 200, 60), "lost": (240, 80, 80), "idle": (170, 170, 170)}


def _u8_rgb(img: np.ndarray) -> np.ndarray:
    if img.dtype != np.uint8:
        img = np.clip(np.rint(img.astype(np.float32) * 255.0), 0, 255).astype(np.uint8)
    return np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img


def _fit(layer: np.ndarray, like: np.ndarray, interpolation: int) -> np.ndarray:
    h, w = like.shape[:2]
    return layer if layer.shape[:2] == (h, w) else cv2.resize(layer, (w, h), interpolation=interpolation)


def class_colours(classes: Sequence[Mapping[str, Any]] | None, codes: Collection[str]) -> list[tuple[int, int, int]]:
    """The mask colours of the class `codes`: from `classes` (`{"code", "rgb"}` rows) where they
    are listed, else the official SUIM palette (`app.metrics.segmentation.SUIM_CLASSES`)."""
    from app.metrics.segmentation import SUIM_CLASSES

    known: dict[str, Any] = {str(c.get("code")): c.get("rgb") for c in classes or [] if c.get("rgb") is not None}
    known = {**{c.code: c.rgb for c in SUIM_CLASSES if c.code not in known}, **known}
    return [tuple(int(v) for v in known[c]) for c in codes if c in known]  # type: ignore[misc]


class MaskAnnotator:
    """A class mask (RGB colour codes, e.g. SUIM) blended over the scene, with a legend of the
    classes present (`classes`: `[{"code", "name", "rgb", "share"}]` as the SUIM models give).
    Classes in `hidden` (codes) are neither drawn nor listed: the scene shows through."""

    def __init__(self, opacity: float = 0.55, scale: float = 0.45) -> None:
        self.opacity, self.scale = opacity, scale

    def annotate(
        self,
        scene: np.ndarray,
        mask: np.ndarray,
        classes: Sequence[Mapping[str, Any]] | None = None,
        hidden: Collection[str] = (),
    ) -> np.ndarray:
        m = _fit(_u8_rgb(np.asarray(mask)), scene, cv2.INTER_NEAREST)
        coloured = m.any(axis=2, keepdims=True)  # black = background / no class: the scene shows through
        for rgb in class_colours(classes, hidden):
            coloured &= ~(m == np.array(rgb, np.uint8)).all(axis=2, keepdims=True)
        out = np.where(coloured, (1 - self.opacity) * scene + self.opacity * m, scene)
        out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
        return self.legend(out, [c for c in classes or [] if str(c.get("code")) not in set(hidden)])

    def legend(self, scene: np.ndarray, classes: Sequence[Mapping[str, Any]]) -> np.ndarray:
        """Swatch + code + share per class with a share ≥ 0.5 %, in the top-right corner."""
        rows = [c for c in classes if float(c.get("share", 1.0)) >= 0.005]
        if not rows:
            return scene
        out = scene.copy()
        step = int(20 * self.scale / 0.45)
        w = int(120 * self.scale / 0.45)
        x0 = max(0, out.shape[1] - w - 6)
        cv2.rectangle(out, (x0 - 4, 4), (out.shape[1] - 2, 10 + step * len(rows)), (20, 20, 20), -1)
        for i, c in enumerate(rows):
            y = 8 + i * step
            rgb = tuple(int(v) for v in c.get("rgb", (255, 255, 255)))
            cv2.rectangle(out, (x0, y), (x0 + step - 6, y + step - 6), rgb, -1)
            cv2.rectangle(out, (x0, y), (x0 + step - 6, y + step - 6), (200, 200, 200), 1)
            share = f" {100 * float(c['share']):.0f}%" if "share" in c else ""
            _text(out, f"{c.get('code', '?')}{share}", (x0 + step, y + step - 8), self.scale)
        return out


class HeatAnnotator:
    """A score map in [0, 1] (saliency) as a JET heat layer over the scene."""

    def __init__(self, opacity: float = 0.5) -> None:
        self.opacity = opacity

    def annotate(self, scene: np.ndarray, score: np.ndarray) -> np.ndarray:
        s = np.asarray(score)
        s = s[..., 0] if s.ndim == 3 else s
        u8 = s if s.dtype == np.uint8 else np.clip(np.rint(s.astype(np.float32) * 255.0), 0, 255).astype(np.uint8)
        heat = cv2.cvtColor(cv2.applyColorMap(_fit(u8, scene, cv2.INTER_LINEAR), cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)
        return cv2.addWeighted(scene, 1 - self.opacity, heat, self.opacity, 0)


class TokenAnnotator:
    """Gesture tokens (RoboChatGest): each hand's box `[x0, y0, x1, y1]` with its token and
    confidence, and a bottom line with the left / right tokens and the decoder's state."""

    def __init__(self, scale: float = 0.5) -> None:
        self.scale = scale

    def annotate(
        self, scene: np.ndarray, tokens: Mapping[str, Any], fsm: Mapping[str, Any] | None = None
    ) -> np.ndarray:
        out = scene.copy()
        for hand in tokens.get("hands") or []:
            color = (64, 200, 255) if hand.get("handedness") == "Left" else (255, 160, 60)
            if "box" in hand:
                x0, y0, x1, y1 = (int(round(v)) for v in hand["box"])
                cv2.rectangle(out, (x0, y0), (x1, y1), color, 2)
                _text(
                    out,
                    f"{hand.get('token', '?')} {float(hand.get('confidence', 0)):.2f}",
                    (x0 + 2, max(14, y0 - 5)),
                    self.scale,
                    color,
                )
        side = [
            f"{s['token']} {float(s['confidence']):.2f}" if s else "-"
            for s in (tokens.get("left"), tokens.get("right"))
        ]
        line = f"L {side[0]} | R {side[1]}"
        if fsm:
            line += f" | {fsm.get('state', '?')}" + (f" '{fsm['partial']}'" if fsm.get("partial") else "")
        # right-aligned: the right half is the one a split view shows processed
        (tw, th), _ = cv2.getTextSize(line, cv2.FONT_HERSHEY_SIMPLEX, self.scale, 1)
        _text(out, line, (max(4, out.shape[1] - tw - 8), out.shape[0] - 12 - 2 * th), self.scale)
        return out


class VectorAnnotator:
    """Servo commands as an on-screen vector from the image centre: yaw → right, pitch → up
    (both in [−1, 1], a quarter of the frame at full scale), surge as a bar under it, the
    controller state in its colour."""

    def __init__(self, scale: float = 0.5) -> None:
        self.scale = scale

    def annotate(
        self, scene: np.ndarray, yaw: float, pitch: float, surge: float, state: str | None = None
    ) -> np.ndarray:
        out = scene.copy()
        h, w = out.shape[:2]
        cx, cy = w // 2, h // 2
        color = STATE_COLORS.get(str(state), (255, 255, 255))
        yaw, pitch, surge = (float(np.clip(v, -1, 1)) for v in (yaw, pitch, surge))
        tip = (int(round(cx + yaw * w / 4)), int(round(cy - pitch * h / 4)))
        cv2.circle(out, (cx, cy), 6, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.circle(out, (cx, cy), 6, color, 1, cv2.LINE_AA)
        if tip != (cx, cy):
            cv2.arrowedLine(out, (cx, cy), tip, (0, 0, 0), 5, cv2.LINE_AA, tipLength=0.25)
            cv2.arrowedLine(out, (cx, cy), tip, color, 2, cv2.LINE_AA, tipLength=0.25)
        bw, by = w // 8, cy + h // 6
        cv2.rectangle(out, (cx - bw, by), (cx + bw, by + 8), (40, 40, 40), -1)
        x = int(round(cx + surge * bw))
        cv2.rectangle(out, (min(cx, x), by), (max(cx, x), by + 8), color, -1)
        step = int(22 * self.scale / 0.5)
        _text(out, f"yaw {yaw:+.2f} pitch {pitch:+.2f}", (cx + 4, by + 8 + step), self.scale, color)
        _text(
            out,
            f"surge {surge:+.2f}" + (f" [{state}]" if state else ""),
            (cx + 4, by + 8 + 2 * step),
            self.scale,
            color,
        )
        return out


def _is_boxes(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and isinstance(v[0], Mapping) and "box" in v[0]


def annotate_results(
    scene: np.ndarray,
    outputs: Mapping[str, Any],
    specs: Mapping[str, Any] | None = None,
    layers: bool = True,
    hidden: Collection[str] = (),
) -> tuple[np.ndarray, list[str]]:
    """Draw every result of one processed frame on `scene` (`(H, W, 3) uint8` at the frame's size):
    masks with a legend and score maps (when `layers`), boxes with labels and scores, gesture tokens
    and servo commands. Returns the annotated copy and the names of the outputs drawn.

    `specs` (output name → OutputSpec) gives the kinds; without it, kinds are guessed from values.
    `hidden`: mask class codes not drawn (the player's per-class toggles)."""
    specs = specs or {}
    kind = {k: getattr(specs.get(k), "kind", None) for k in outputs}
    out, drawn = scene, []
    if layers:
        for k, v in outputs.items():
            if kind[k] == "mask" and isinstance(v, np.ndarray):
                out = MaskAnnotator().annotate(
                    out, v, outputs.get("classes") if isinstance(outputs.get("classes"), list) else None, hidden=hidden
                )
                drawn.append(k)
            elif kind[k] == "score_map" and isinstance(v, np.ndarray):
                out = HeatAnnotator().annotate(out, v)
                drawn.append(k)
    size = min(scene.shape[:2])  # line width and text grow with the frame: readable once scaled down
    boxes = BoxAnnotator(thickness=max(2, round(size / 200)), scale=max(0.45, size / 800))
    for k, v in outputs.items():
        if (kind[k] == "boxes" or kind[k] is None) and _is_boxes(v):
            out = boxes.annotate(out, v)
            drawn.append(k)
    text_scale = max(0.5, size / 1000)
    tokens = outputs.get("tokens")
    if isinstance(tokens, Mapping):
        fsm = outputs.get("fsm_state")
        out = TokenAnnotator(text_scale).annotate(out, tokens, fsm if isinstance(fsm, Mapping) else None)
        drawn.append("tokens")
    if all(isinstance(outputs.get(k), (int, float)) and not isinstance(outputs.get(k), bool) for k in SERVO_KEYS):
        state = outputs.get("state")
        yaw, pitch, surge = (float(outputs[k]) for k in SERVO_KEYS)
        out = VectorAnnotator(text_scale).annotate(
            out, yaw, pitch, surge, state=state if isinstance(state, str) else None
        )
        drawn += list(SERVO_KEYS)
    return (out if drawn else scene.copy()), drawn
