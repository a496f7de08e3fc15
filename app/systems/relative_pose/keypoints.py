"""Body-pose key-points in the OpenPose-18 layout the method uses (`KP(I)`: `(N, 18, 2)`).

MediaPipe's BlazePose gives 33 landmarks per person; :data:`BLAZEPOSE_TO_OPENPOSE` maps them to
the 18 OpenPose joints (the neck, which BlazePose lacks, is the mid-point of the shoulders).
Missing joints are `(-1, -1)`; rows are sorted left-most person first (by the mean x of the
person's valid joints).

Multiple people: mediapipe 0.10.14's `mp.solutions.pose` tracks one person per image. The
detector here (:class:`BlazePoseDetector`) finds several by *sequential masking*: detect the most
prominent person, paint their landmark box (plus a margin) with the image's mean colour, detect
again, up to `max_people` times or until nothing is found. This is the documented fallback for the
shipped `pose_detection.tflite` multi-person decoder (anchors + letterbox, via ai-edge-litert),
which this module does not implement; it costs one landmark pass per person (≈ 40–60 ms each at
640 × 480 on 2 cores) and misses people that strongly overlap a masked one.

Measured on real divers (model_complexity 1, min_detection_confidence 0.5, min_visibility 0.5;
2026-12-23, loaded 2-core machine): `real-dev/divers/sequence` 3 of 51 frames with a detection
(5.9 %), 15.3 key-points per detected diver; 150 SUIM training images with a diver (HD) blob
≥ 0.5 % of the image: 39 images with a detection (26 %), 41 people for 201 HD blobs (20 %,
detections not checked against the blobs), 15.2 key-points per detection; the data engine's
synthetic divers: 1 of 29 visible divers (`bench_detector`, 16 renders). Hence the benchmark's
noisy ground-truth key-points.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

__all__ = [
    "OPENPOSE_18",
    "OPENPOSE_PAIRS",
    "BLAZEPOSE_TO_OPENPOSE",
    "MISSING",
    "MediapipeMissing",
    "blazepose_to_openpose",
    "sort_left_to_right",
    "valid_mask",
    "empty_keypoints",
    "BlazePoseDetector",
]

OPENPOSE_18 = (
    "nose",
    "neck",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_hip",
    "r_knee",
    "r_ankle",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_eye",
    "l_eye",
    "r_ear",
    "l_ear",
)
#: limb pairs drawn as skeleton bones (indices into OPENPOSE_18)
OPENPOSE_PAIRS = (
    (1, 2),
    (1, 5),
    (2, 3),
    (3, 4),
    (5, 6),
    (6, 7),
    (1, 8),
    (8, 9),
    (9, 10),
    (1, 11),
    (11, 12),
    (12, 13),
    (1, 0),
    (0, 14),
    (14, 16),
    (0, 15),
    (15, 17),
)
#: OpenPose index -> BlazePose landmark index (a tuple = mean of those landmarks)
BLAZEPOSE_TO_OPENPOSE: tuple[int | tuple[int, int], ...] = (
    0,  # nose
    (11, 12),  # neck = mid-shoulders
    12,
    14,
    16,  # right shoulder, elbow, wrist
    11,
    13,
    15,  # left shoulder, elbow, wrist
    24,
    26,
    28,  # right hip, knee, ankle
    23,
    25,
    27,  # left hip, knee, ankle
    5,
    2,  # right eye, left eye
    8,
    7,  # right ear, left ear
)
MISSING = -1.0


class MediapipeMissing(RuntimeError):
    """mediapipe (0.10.x with the bundled BlazePose models) is not importable."""


def empty_keypoints() -> np.ndarray:
    return np.zeros((0, 18, 2), np.float32)


def valid_mask(kp: np.ndarray) -> np.ndarray:
    """`(..., 18)` bool: joints that are not `(-1, -1)` (any negative coordinate counts as missing)."""
    kp = np.asarray(kp)
    return np.all(kp >= 0, axis=-1)


def blazepose_to_openpose(
    landmarks: np.ndarray,
    visibility: np.ndarray | None = None,
    width: int | None = None,
    height: int | None = None,
    min_visibility: float = 0.5,
) -> np.ndarray:
    """One person's 33 BlazePose landmarks → `(18, 2)` OpenPose joints in pixels.

    Args:
        landmarks: `(33, >=2)` pixel coordinates (x, y[, z]).
        visibility: `(33,)` in [0, 1]; landmarks below `min_visibility` are missing.
        width, height: when given, joints outside the image are missing.
    """
    lm = np.asarray(landmarks, np.float64)[:, :2]
    if lm.shape[0] != 33:
        raise ValueError(f"BlazePose gives 33 landmarks, got {lm.shape[0]}")
    vis = np.ones(33, bool) if visibility is None else np.asarray(visibility, float) >= min_visibility
    if width is not None and height is not None:
        vis &= (lm[:, 0] >= 0) & (lm[:, 0] <= width - 1) & (lm[:, 1] >= 0) & (lm[:, 1] <= height - 1)
    out = np.full((18, 2), MISSING, np.float32)
    for j, src in enumerate(BLAZEPOSE_TO_OPENPOSE):
        idx = src if isinstance(src, tuple) else (src,)
        if all(vis[i] for i in idx):
            out[j] = lm[list(idx)].mean(axis=0)
    return out


def sort_left_to_right(kp: np.ndarray, return_order: bool = False):
    """Rows of `(N, 18, 2)` sorted by the mean x of each person's valid joints (left-most first).

    People without any valid joint go last. With `return_order`, also the permutation used.
    """
    kp = np.asarray(kp, np.float32).reshape(-1, 18, 2)
    ok = valid_mask(kp)
    xs = np.where(ok, kp[..., 0], np.nan)
    key = np.array([np.nanmean(r) if np.isfinite(r).any() else np.inf for r in xs])
    order = np.argsort(key, kind="stable")
    return (kp[order], order) if return_order else kp[order]


@dataclass
class PersonPose:
    keypoints: np.ndarray  # (18, 2)
    landmarks: np.ndarray  # (33, 4) pixel x, y, z (relative), visibility
    box: tuple[float, float, float, float]


def import_mediapipe():
    try:
        import mediapipe as mp  # lazy: optional, and slow to import

        _ = mp.solutions.pose
    except (ImportError, AttributeError) as exc:
        raise MediapipeMissing(
            "body-pose detection needs mediapipe 0.10.14 (pip install mediapipe==0.10.14 --no-deps "
            "absl-py attrs flatbuffers matplotlib protobuf==4.25.9)"
        ) from exc
    return mp


class BlazePoseDetector:
    """Multi-person BlazePose (mediapipe legacy solution) by sequential masking → OpenPose-18.

    Args:
        max_people: most people per image (dissertation experiments: up to 9).
        model_complexity: 0, 1 or 2 (2 = pose_landmark_heavy, not shipped in every wheel).
        min_detection_confidence: passed to mediapipe.
        min_visibility: landmark visibility below which a joint is missing.
        min_joints: a detection with fewer valid OpenPose joints is dropped.
        mask_margin: fraction of the landmark box added on each side before masking it out.
    """

    def __init__(
        self,
        max_people: int = 5,
        model_complexity: int = 1,
        min_detection_confidence: float = 0.5,
        min_visibility: float = 0.5,
        min_joints: int = 4,
        mask_margin: float = 0.15,
    ) -> None:
        mp = import_mediapipe()
        self._pose = mp.solutions.pose.Pose(
            static_image_mode=True, model_complexity=model_complexity, min_detection_confidence=min_detection_confidence
        )
        self.max_people, self.min_visibility = int(max_people), float(min_visibility)
        self.min_joints, self.mask_margin = int(min_joints), float(mask_margin)
        self._lock = threading.Lock()

    def people(self, image: np.ndarray) -> list[PersonPose]:
        """Every detected person of an `(H, W, 3) uint8 RGB` image, in detection order."""
        h, w = image.shape[:2]
        work = np.ascontiguousarray(image)
        fill = image.reshape(-1, 3).mean(0).astype(np.uint8)
        found: list[PersonPose] = []
        for _ in range(self.max_people):
            with self._lock:
                res = self._pose.process(work)
            if res.pose_landmarks is None:
                break
            lm = np.array([[p.x * w, p.y * h, p.z * w, p.visibility] for p in res.pose_landmarks.landmark])
            kp = blazepose_to_openpose(lm, lm[:, 3], w, h, self.min_visibility)
            sel = lm[lm[:, 3] >= self.min_visibility] if (lm[:, 3] >= self.min_visibility).sum() >= 2 else lm
            x0, y0 = sel[:, :2].min(0)
            x1, y1 = sel[:, :2].max(0)
            mx, my = (x1 - x0) * self.mask_margin, (y1 - y0) * self.mask_margin
            box = (max(0.0, x0 - mx), max(0.0, y0 - my), min(w - 1.0, x1 + mx), min(h - 1.0, y1 + my))
            if valid_mask(kp).sum() >= self.min_joints:
                found.append(PersonPose(kp, lm, box))
            if work is image:
                work = image.copy()
            bx0, by0, bx1, by1 = (int(round(v)) for v in box)
            if bx1 <= bx0 or by1 <= by0:
                break
            work[by0 : by1 + 1, bx0 : bx1 + 1] = fill
        return found

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """`KP(I)`: `(N, 18, 2)` float32, missing `(-1, -1)`, left-most person first."""
        ppl = self.people(image)
        if not ppl:
            return empty_keypoints()
        return sort_left_to_right(np.stack([p.keypoints for p in ppl]))

    def close(self) -> None:
        self._pose.close()
