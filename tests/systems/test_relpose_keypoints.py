"""BlazePose → OpenPose-18 mapping, KP(I) layout and (when mediapipe is importable) the detector."""

import numpy as np
import pytest

from app.systems.relative_pose.keypoints import (
    BLAZEPOSE_TO_OPENPOSE,
    OPENPOSE_18,
    blazepose_to_openpose,
    sort_left_to_right,
)


def test_mapping_indices():
    expected = {
        "nose": 0,
        "r_shoulder": 12,
        "r_elbow": 14,
        "r_wrist": 16,
        "l_shoulder": 11,
        "l_elbow": 13,
        "l_wrist": 15,
        "r_hip": 24,
        "r_knee": 26,
        "r_ankle": 28,
        "l_hip": 23,
        "l_knee": 25,
        "l_ankle": 27,
        "r_eye": 5,
        "l_eye": 2,
        "r_ear": 8,
        "l_ear": 7,
    }
    assert len(OPENPOSE_18) == len(BLAZEPOSE_TO_OPENPOSE) == 18
    for name, src in zip(OPENPOSE_18, BLAZEPOSE_TO_OPENPOSE):
        assert src == ((11, 12) if name == "neck" else expected[name])


def test_conversion_neck_visibility_and_bounds():
    lm = np.stack([np.arange(33) * 10.0, np.arange(33) * 5.0], 1)
    kp = blazepose_to_openpose(lm)
    assert kp[0].tolist() == [0, 0]
    assert kp[1].tolist() == [115.0, 57.5]  # mid-point of landmarks 11 and 12
    assert kp[2].tolist() == [120.0, 60.0]  # right shoulder = BlazePose 12
    vis = np.ones(33)
    vis[12] = 0.1
    kp = blazepose_to_openpose(lm, vis)
    assert kp[2].tolist() == [-1, -1] and kp[1].tolist() == [-1, -1]  # shoulder hidden → neck missing too
    kp = blazepose_to_openpose(lm, width=200, height=1000)
    assert (kp[valid := kp[:, 0] >= 0][:, 0] <= 199).all() and kp[10].tolist() == [-1, -1]  # ankle x = 280
    assert valid.sum() < 18


def test_rows_sorted_left_most_first():
    a = np.full((18, 2), -1.0)
    a[:3] = [[300, 10], [310, 20], [305, 30]]
    b = np.full((18, 2), -1.0)
    b[5:8] = [[50, 10], [60, 20], [40, 30]]
    empty = np.full((18, 2), -1.0)
    kp, order = sort_left_to_right(np.stack([a, empty, b]), return_order=True)
    assert order.tolist() == [2, 0, 1]
    assert kp.shape == (3, 18, 2) and kp.dtype == np.float32


def test_blazepose_detector_on_an_empty_scene():
    pytest.importorskip("mediapipe")
    from app.systems.relative_pose.keypoints import BlazePoseDetector, MediapipeMissing

    try:
        det = BlazePoseDetector(max_people=2)
    except MediapipeMissing as exc:
        pytest.skip(str(exc))
    kp = det(np.full((240, 320, 3), 60, np.uint8))
    assert kp.shape == (0, 18, 2)
