"""Hand detection + 21 landmarks per hand with MediaPipe Hands (0.10.14, lazily imported).

The wheel ships the palm-detection and hand-landmark models, so no weights are downloaded. Two
modes: static images (every frame detected from scratch) and video (MediaPipe tracks hands across
frames; frames must come in order).

Refinement (`refine="halves"`, default): when the full frame yields fewer than `max_hands`
hands, the detector runs again on the left and right 60 % of the frame (the two hands of a diver
are on either side of the body), brightened by a gamma curve when the frame is dark; new hands
are merged with the full-frame ones (duplicates dropped by box overlap). On the real-dev
`menu3_sequence` this recovers the second hand in every frame where the full frame found 0–1.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from app.core.values import box_iou
from app.frames import check_rgb

INSTALL_HINT = (
    "pip install --no-deps mediapipe==0.10.14 && pip install absl-py attrs flatbuffers matplotlib protobuf==4.25.9"
)


class MediapipeMissing(RuntimeError):
    """MediaPipe is not importable (or is a version without the bundled hand models)."""


def import_mediapipe():
    try:
        import mediapipe as mp  # lazy: optional, and slow to import

        _ = mp.solutions.hands
    except (ImportError, AttributeError) as exc:
        raise MediapipeMissing(
            f"the gesture recognizer needs mediapipe 0.10.14 (its wheel ships the hand models): {INSTALL_HINT} "
            f"({type(exc).__name__}: {exc})"
        ) from exc
    return mp


def mediapipe_available() -> bool:
    try:
        import_mediapipe()
    except MediapipeMissing:
        return False
    return True


@dataclass
class DetectedHand:
    """One hand: `landmarks` `(21, 3)` float pixels (x right, y down, z on the x scale),
    `handedness` as MediaPipe reports it (selfie convention), its `score`, the landmark box."""

    landmarks: np.ndarray
    handedness: str
    score: float
    box: tuple[float, float, float, float]  # x0, y0, x1, y1

    @property
    def center(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box
        return (x0 + x1) / 2.0, (y0 + y1) / 2.0


def _box(pts: np.ndarray) -> tuple[float, float, float, float]:
    return float(pts[:, 0].min()), float(pts[:, 1].min()), float(pts[:, 0].max()), float(pts[:, 1].max())


def gamma_lut(gamma: float) -> np.ndarray:
    return np.clip(255.0 * (np.arange(256) / 255.0) ** gamma, 0, 255).astype(np.uint8)


#: the close-up passes, tried in order until one finds a hand (:meth:`HandDetector._close_up`):
#: (image longest side px, canvas side / image side, border fill)
CLOSE_UP_TRIALS = (
    (128, 3.0, "median"),
    (128, 4.0, "median"),
    (128, 5.0, "median"),
    (128, 4.0, "replicate"),
    (96, 5.0, "median"),
)


class HandDetector:
    """MediaPipe Hands behind a lock (one graph is not thread-safe).

    Args:
        static_image_mode: True = detect on every image; False = video mode (track across frames).
        max_hands: hands per frame (RoboChatGest uses both hands: 2).
        min_detection_confidence / min_tracking_confidence: MediaPipe thresholds.
        model_complexity: 0 (lite) or 1 (full) hand-landmark model.
        refine: "halves" (re-detect on the two image halves when hands are missing) or "none".
        dark_gamma: gamma applied to dark frames in the refinement pass (mean luma < 110).
    """

    def __init__(
        self,
        static_image_mode: bool = True,
        max_hands: int = 2,
        min_detection_confidence: float = 0.3,
        min_tracking_confidence: float = 0.5,
        model_complexity: int = 1,
        refine: str = "halves",
        dark_gamma: float = 0.6,
    ) -> None:
        if refine not in ("halves", "none"):
            raise ValueError(f"refine must be 'halves' or 'none', got {refine!r}")
        mp = import_mediapipe()
        kw = dict(
            max_num_hands=int(max_hands),
            min_detection_confidence=float(min_detection_confidence),
            min_tracking_confidence=float(min_tracking_confidence),
            model_complexity=int(model_complexity),
        )
        self._hands = mp.solutions.hands.Hands(static_image_mode=bool(static_image_mode), **kw)
        self._crop_hands: Any = None
        if refine == "halves":
            kw["max_num_hands"] = 1
            self._crop_hands = mp.solutions.hands.Hands(static_image_mode=True, **kw)
        self.max_hands = int(max_hands)
        self.refine = refine
        self._lut = gamma_lut(dark_gamma)
        self._lock = threading.Lock()

    @staticmethod
    def _parse(result, w: int, h: int, x_off: int = 0) -> list[DetectedHand]:
        hands: list[DetectedHand] = []
        if not result.multi_hand_landmarks:
            return hands
        labels = result.multi_handedness or [None] * len(result.multi_hand_landmarks)
        for lm, hd in zip(result.multi_hand_landmarks, labels):
            pts = np.array([[p.x * w + x_off, p.y * h, p.z * w] for p in lm.landmark], dtype=np.float64)
            label, score = ("?", 1.0) if hd is None else (hd.classification[0].label, float(hd.classification[0].score))
            hands.append(DetectedHand(pts, label, score, _box(pts)))
        return hands

    def detect(self, image: np.ndarray) -> list[DetectedHand]:
        """Hands in one `(H, W, 3) uint8 RGB` image, left-most first."""
        check_rgb(image)
        h, w = image.shape[:2]
        img = np.ascontiguousarray(image)
        with self._lock:
            hands = self._parse(self._hands.process(img), w, h)
            if not hands and self._crop_hands is not None:  # nothing at all: maybe a close-up of one hand
                for trial in CLOSE_UP_TRIALS:
                    hands = self._close_up(img, *trial)
                    if hands:
                        break
            if self._crop_hands is not None and len(hands) < self.max_hands:
                src = self._lut[img] if float(img.mean()) < 110.0 else img
                for x0, x1 in ((0, int(w * 0.6)), (int(w * 0.4), w)):
                    crop = np.ascontiguousarray(src[:, x0:x1])
                    for cand in self._parse(self._crop_hands.process(crop), x1 - x0, h, x0):
                        if all(box_iou(cand.box, o.box)[0, 0] < 0.3 for o in hands):
                            hands.append(cand)
        hands.sort(key=lambda d: -d.score)
        hands = hands[: self.max_hands]
        return sorted(hands, key=lambda d: d.center[0])

    def _close_up(self, img: np.ndarray, target: int, pad: float, border: str) -> list[DetectedHand]:
        """A hand that fills the frame (a close-up: no body, no context) is larger than the palm
        detector's anchors cover, so it finds nothing. Shrink the hand back into the detector's range:
        scale the image to ``target`` px on its longest side, place it in the middle of a square canvas
        ``pad`` × that size filled with its border (``median`` colour or ``replicate``d edge pixels),
        detect one hand there and map the landmarks back (ours; RoboChatGest's detector saw hands in
        full frames only; the trial sequence ``CLOSE_UP_TRIALS`` was measured on tight hand crops of
        the real-dev gesture frames)."""
        s = target / max(img.shape[:2])
        small = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_CUBIC if s > 1 else cv2.INTER_AREA)
        h, w = small.shape[:2]
        side = int(round(max(h, w) * pad))
        top, left = (side - h) // 2, (side - w) // 2
        if border == "replicate":
            canvas = cv2.copyMakeBorder(small, top, side - h - top, left, side - w - left, cv2.BORDER_REPLICATE)
        else:
            edge = np.concatenate([small[0], small[-1], small[:, 0], small[:, -1]])
            canvas = np.empty((side, side, 3), np.uint8)
            canvas[:] = np.median(edge, axis=0).astype(np.uint8)
            canvas[top : top + h, left : left + w] = small
        out = []
        for cand in self._parse(self._crop_hands.process(np.ascontiguousarray(canvas)), side, side):
            pts = cand.landmarks.copy()
            pts[:, 0] -= left
            pts[:, 1] -= top
            pts /= s
            out.append(DetectedHand(pts, cand.handedness, cand.score, _box(pts)))
        return out

    def close(self) -> None:
        with self._lock:
            self._hands.close()
            if self._crop_hands is not None:
                self._crop_hands.close()
