"""What the diver-following panel draws (pure; tested without a browser): the MDPM spectrum with
the 1–2 Hz band and δ, servo-command gauges and a plot over time, the MDPM trajectory as a tube
surface in the spatio-temporal volume (x, y = image position, image width ↦ 4 units, y up; z = time,
frames × `Z_STEP`), the box table and the detector line; `FollowTrace` accumulates a stream of
per-frame outputs into what the panel shows."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

BG = (24, 26, 30)
NO_DETECTOR = "_No detections (the selected pipeline has no detector)._"
NO_DETECTOR_ID = "**Detector:** —"
Z_STEP = 0.05


def _txt(img, s, org, scale=0.38, color=(220, 220, 220)):
    cv2.putText(img, s, org, cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)


def draw_spectrum(spectrum: dict[str, Any] | None, width: int = 360, height: int = 170) -> np.ndarray:
    """Amplitude spectrum of the MDPM winner: the 1–2 Hz band shaded, δ as a dashed red line."""
    img = np.full((height, width, 3), BG, np.uint8)
    if not spectrum:
        _txt(img, "no MDPM spectrum yet (bootstrapping / no mdpm stage)", (8, height // 2))
        return img
    f = np.asarray(spectrum["freqs"], float)
    a = np.asarray(spectrum["amplitudes"], float)
    delta = float(spectrum.get("delta", 75.0))
    b0, b1 = spectrum.get("band", [1.0, 2.0])
    L, R, T, B = 34, width - 8, 14, height - 22
    fmax = max(float(f.max()), 1e-6)
    amax = max(float(a.max()), delta * 1.3, 1.0)

    def X(v):
        return int(L + v / fmax * (R - L))

    def Y(v):
        return int(B - v / amax * (B - T))

    cv2.rectangle(img, (X(b0), T), (X(b1), B), (40, 70, 50), -1)
    cv2.line(img, (L, B), (R, B), (120, 120, 120), 1)
    cv2.line(img, (L, T), (L, B), (120, 120, 120), 1)
    pts = np.stack([[X(v) for v in f], [Y(v) for v in a]], 1).astype(np.int32)
    cv2.polylines(img, [pts], False, (90, 200, 255), 2, cv2.LINE_AA)
    for x in range(L, R, 8):
        cv2.line(img, (x, Y(delta)), (min(x + 4, R), Y(delta)), (60, 60, 255), 1)
    _txt(img, f"delta {delta:.0f}", (R - 70, max(T + 10, Y(delta) - 4)), color=(120, 120, 255))
    pk, ph = spectrum.get("peak_amplitude"), spectrum.get("peak_hz")
    if pk is not None:
        _txt(img, f"band peak {pk:.0f} @ {ph:.2f} Hz", (L + 4, T + 10))
    for v in np.linspace(0, fmax, 5):
        _txt(img, f"{v:.1f}", (X(v) - 8, height - 6), 0.32, (160, 160, 160))
    _txt(img, "Hz", (R - 16, height - 6), 0.32, (160, 160, 160))
    return img


def draw_gauges(cmd: dict[str, Any] | None, width: int = 360, height: int = 110) -> np.ndarray:
    """Horizontal bar gauges for yaw / pitch / surge in [−1, 1] and the controller state."""
    img = np.full((height, width, 3), BG, np.uint8)
    if not cmd or "yaw" not in cmd:
        _txt(img, "no servo commands (choose the follow pipeline)", (8, height // 2))
        return img
    colors = {"tracking": (90, 220, 120), "uncertain": (240, 200, 60), "lost": (240, 80, 80), "idle": (160, 160, 160)}
    state = str(cmd.get("state", "?"))
    _txt(
        img,
        f"state: {state}" + (f"  search: {cmd['search']}" if cmd.get("search") else ""),
        (8, 16),
        0.45,
        colors.get(state, (220, 220, 220)),
    )
    L, R = 70, width - 12
    mid = (L + R) // 2
    for i, k in enumerate(("yaw", "pitch", "surge")):
        y = 34 + i * 25
        v = float(np.clip(cmd.get(k) or 0.0, -1, 1))
        cv2.rectangle(img, (L, y), (R, y + 14), (50, 54, 60), -1)
        x = int(mid + v * (R - L) / 2)
        cv2.rectangle(img, (min(mid, x), y), (max(mid, x), y + 14), (90, 200, 255), -1)
        cv2.line(img, (mid, y - 2), (mid, y + 16), (200, 200, 200), 1)
        _txt(img, f"{k} {v:+.2f}", (6, y + 11))
    return img


def draw_command_plot(
    history: list[tuple[int, float, float, float, str]], width: int = 360, height: int = 130
) -> np.ndarray:
    """yaw (cyan) / pitch (orange) / surge (green) over the last frames; lost frames shaded red."""
    img = np.full((height, width, 3), BG, np.uint8)
    if len(history) < 2:
        _txt(img, "servo command history", (8, height // 2))
        return img
    L, R, T, B = 8, width - 8, 8, height - 8
    n = len(history)

    def X(i):
        return int(L + i / max(1, n - 1) * (R - L))

    def Y(v):
        return int((T + B) / 2 - np.clip(v, -1, 1) * (B - T) / 2)

    for i, h in enumerate(history):
        if h[4] == "lost":
            cv2.line(img, (X(i), T), (X(i), B), (60, 30, 30), 2)
    cv2.line(img, (L, Y(0)), (R, Y(0)), (90, 90, 90), 1)
    for j, col in ((1, (90, 200, 255)), (2, (255, 160, 60)), (3, (120, 230, 120))):
        pts = np.array([[X(i), Y(h[j])] for i, h in enumerate(history)], np.int32)
        cv2.polylines(img, [pts], False, col, 1, cv2.LINE_AA)
    _txt(img, "yaw", (L + 2, T + 10), 0.34, (90, 200, 255))
    _txt(img, "pitch", (L + 34, T + 10), 0.34, (255, 160, 60))
    _txt(img, "surge", (L + 78, T + 10), 0.34, (120, 230, 120))
    return img


def to_scene(box: list[float], size: tuple[int, int], frame: int) -> np.ndarray:
    """Corners `(4, 3)` of an [x, y, w, h] window in scene coordinates at `frame`'s time."""
    W, H = size
    s = 4.0 / W
    x, y, w, h = box
    xs = np.array([x, x + w, x + w, x]) * s - 2.0
    ys = -(np.array([y, y, y + h, y + h]) - H / 2) * s
    return np.stack([xs, ys, np.full(4, frame * Z_STEP)], 1).astype(np.float32)


def trajectory_surface(track: list[tuple[int, list[float]]], size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Tube surface through the detected flipper windows over time.

    Args:
        track: `[(frame index, [x, y, w, h]), ...]` in time order. size: image (W, H).
    Returns:
        `vertices (4n, 3) float32`, `faces (m, 3) uint32` (the four side walls between each pair of
        consecutive frames; both caps of every gap-free run).
    """
    if not track:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    verts = np.concatenate([to_scene(b, size, f) for f, b in track])
    faces = []
    for k in range(len(track) - 1):
        if track[k + 1][0] - track[k][0] > 3:  # a gap in detections: no wall across it
            continue
        a, b = 4 * k, 4 * (k + 1)
        for e in range(4):
            i0, i1 = a + e, a + (e + 1) % 4
            j0, j1 = b + e, b + (e + 1) % 4
            faces += [[i0, i1, j1], [i0, j1, j0]]
    for k in (0, len(track) - 1):
        a = 4 * k
        faces += [[a, a + 1, a + 2], [a, a + 2, a + 3]]
    return verts, np.asarray(faces, np.uint32).reshape(-1, 3)


def trajectory_segments(traj: list[dict[str, Any]], size: tuple[int, int]) -> np.ndarray:
    """`(T−1, 2, 3)` segments joining the window centres of one winning trajectory."""
    if len(traj) < 2:
        return np.zeros((0, 2, 3), np.float32)
    c = np.array([to_scene(t["box"], size, t["frame"]).mean(0) for t in traj], np.float32)
    return np.stack([c[:-1], c[1:]], 1)


def describe_boxes(boxes: list[dict[str, Any]] | None) -> str:
    if not boxes:
        return "_No boxes on this frame._"
    rows = ["| label | score | x, y, w, h |", "|---|---|---|"]
    for b in boxes[:8]:
        rows.append(
            f"| {b.get('label', '')} | {float(b.get('score', 0)):.2f} | "
            + ", ".join(f"{v:.0f}" for v in b["box"])
            + " |"
        )
    return "\n".join(rows)


def describe_detector(detector: dict[str, Any] | None, mdpm: bool = False) -> str:
    """One markdown line naming the detector that made the boxes (the `detector` output)."""
    if mdpm:
        return "**Detector:** MDPM tracker (flipper periodic motion)"
    if not isinstance(detector, dict) or not detector.get("id"):
        return NO_DETECTOR_ID
    chosen = str(detector.get("chosen") or "")
    return f"**Detector:** `{detector['id']}` — {chosen or 'pinned'}"


@dataclass
class FollowUpdate:
    """What one frame's outputs change on the panel (None: leave it as it is)."""

    boxes: str
    detector: str
    spectrum: np.ndarray | None = None
    trajectory: list[dict[str, Any]] | None = None  # a new winning trajectory: redraw the 3D scene
    gauges: np.ndarray | None = None
    plot: np.ndarray | None = None


@dataclass
class FollowTrace:
    """The follow panel's memory over frames: servo-command history, detected flipper windows (the
    3D track) and the image size the MDPM grid implies."""

    history: deque = field(default_factory=lambda: deque(maxlen=150))
    track: deque = field(default_factory=lambda: deque(maxlen=300))
    size: tuple[int, int] = (640, 480)
    frame: int = 0

    def feed(self, outputs: dict[str, Any]) -> FollowUpdate:
        """One processed frame's outputs (keys it does not know are ignored)."""
        self.frame += 1
        boxes = outputs.get("boxes")
        # a pipeline without a detector must not leave another pipeline's detections in the table
        up = FollowUpdate(
            boxes=describe_boxes(boxes) if isinstance(boxes, list) else NO_DETECTOR,
            detector=describe_detector(outputs.get("detector"), mdpm="spectrum" in outputs),
        )
        if "spectrum" in outputs:
            up.spectrum = draw_spectrum(outputs.get("spectrum"))
            traj = outputs.get("trajectory") or []
            mdpm = outputs.get("mdpm") or {}
            if mdpm.get("grid") and traj:
                rows, cols = mdpm["grid"]
                w, h = traj[0]["box"][2], traj[0]["box"][3]
                self.size = (int(cols * w), int(rows * h))
            if outputs.get("detected") and outputs.get("box") and traj:
                self.track.append((int(traj[-1]["frame"]), list(outputs["box"])))
                up.trajectory = traj
        if "yaw" in outputs and "state" in outputs:
            up.gauges = draw_gauges({**outputs, **(outputs.get("follow") or {})})
            self.history.append(
                (
                    self.frame,
                    float(outputs["yaw"]),
                    float(outputs["pitch"]),
                    float(outputs["surge"]),
                    str(outputs["state"]),
                )
            )
            up.plot = draw_command_plot(list(self.history))
        return up

    def clear(self) -> None:
        self.track.clear()
        self.history.clear()
