"""Registry entries for the relative-pose system (task `pose`).

- `body-pose-18`: BlazePose (mediapipe 0.10.14, multi-person by sequential masking) → OpenPose-18
  key-points `KP(I)`; output `keypoints`: `{"keypoints": (N, 18, 2) list, missing [-1, -1],
  left-most person first, "joint_names": [...], "persons": N}`.

The relative-pose estimate itself needs several images and a calibration, so it is not a
single-image model: it is `POST /v1/pose/relative` (and `pipeline.RelativePoseEstimator`).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from app.inference.card import ModelCard, OutputSpec, TensorSpec
from app.inference.classical import FunctionModel
from app.systems.relative_pose.keypoints import OPENPOSE_18

REFERENCES = [
    "Islam, Sattar: Robot-to-robot relative pose estimation using humans as markers, Autonomous Robots 2021",
    "Bazarevsky et al.: BlazePose: On-device real-time body pose tracking, CVPR-W 2020",
    "Cao et al.: Realtime multi-person 2D pose estimation using part affinity fields, CVPR 2017 (OpenPose-18 layout)",
]

_detectors: dict[tuple, Any] = {}
_lock = threading.Lock()


def _detector(max_people: int, complexity: int, min_visibility: float):
    from app.systems.relative_pose.keypoints import BlazePoseDetector

    key = (max_people, complexity, round(min_visibility, 3))
    with _lock:
        if key not in _detectors:
            _detectors[key] = BlazePoseDetector(
                max_people=max_people, model_complexity=complexity, min_visibility=min_visibility
            )
        return _detectors[key]


def body_pose_18(
    image: np.ndarray, max_people: int = 5, model_complexity: int = 1, min_visibility: float = 0.5
) -> dict[str, Any]:
    if not 1 <= max_people <= 20:
        raise ValueError("max_people must be in [1, 20]")
    if model_complexity not in (0, 1):
        raise ValueError("model_complexity must be 0 or 1 (the models shipped in mediapipe 0.10.14)")
    if not 0.0 <= min_visibility <= 1.0:
        raise ValueError("min_visibility must be in [0, 1]")
    kp = _detector(max_people, model_complexity, min_visibility)(image)
    return {
        "keypoints": {"keypoints": np.round(kp, 2).tolist(), "joint_names": list(OPENPOSE_18), "persons": int(len(kp))}
    }


def models():
    card = ModelCard(
        id="body-pose-18",
        name="Body-pose key-points, OpenPose-18 layout (MediaPipe BlazePose, multi-person)",
        task="pose",
        version="1.0.0",
        kind="classical",
        architecture="BlazePose detector + pose_landmark_full (mediapipe 0.10.14 legacy solution) → OpenPose-18 map",
        inputs=[TensorSpec(name="image", shape="(H, W, 3)", dtype="uint8", color_order="RGB")],
        outputs=[
            OutputSpec(
                name="keypoints",
                kind="keypoints",
                dtype="json",
                shape="(N, 18, 2)",
                description="pixel (x, y) per OpenPose-18 joint, [-1, -1] = missing; rows sorted "
                "left-most person first; joint order: " + ", ".join(OPENPOSE_18),
            )
        ],
        params={"max_people": 5, "model_complexity": 1, "min_visibility": 0.5},
        references=REFERENCES,
        dissertation="Chapter 3, 'Human Body-Pose Detection' (OpenPose there; BlazePose here)",
        notes="Multiple people by sequential masking of each detected person (mediapipe's legacy pose solution "
        "tracks one person per image). Needs mediapipe 0.10.14.",
        license="Apache-2.0 (MediaPipe models)",
    )

    def load():
        from app.systems.relative_pose.keypoints import import_mediapipe

        import_mediapipe()  # fail at load time with a clear message, not on the first image
        return FunctionModel(card, body_pose_18)

    return [(card, load)]
