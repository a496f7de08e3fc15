"""Person ReId: part boxes (10 % margin, 600 px² floor), mutual parts only, δmin threshold."""

import numpy as np
import pytest

from app.systems.relative_pose.reid import assign, match_persons, part_boxes, person_similarity


def _person(x0, y0, scale=1.0):
    """A standing OpenPose-18 skeleton with its top-left near (x0, y0)."""
    pts = np.array(
        [
            [20, 5],
            [20, 20],
            [10, 20],
            [5, 40],
            [3, 60],
            [30, 20],
            [35, 40],
            [37, 60],
            [13, 60],
            [12, 90],
            [12, 120],
            [27, 60],
            [28, 90],
            [28, 120],
            [17, 3],
            [23, 3],
            [14, 5],
            [26, 5],
        ],
        float,
    )
    return (pts * scale + [x0, y0]).astype(np.float32)


def _scene(kps, seed):
    rng = np.random.default_rng(seed)
    img = np.full((200, 320, 3), 90, np.uint8)
    for kp in kps:  # each person gets its own texture
        x0, y0 = np.floor(kp.min(0)).astype(int)
        x1, y1 = np.ceil(kp.max(0)).astype(int)
        img[y0 : y1 + 1, x0 : x1 + 1] = rng.integers(0, 256, (y1 - y0 + 1, x1 - x0 + 1, 3))
    return img


def test_part_boxes_margin_and_area_floor():
    kp = _person(50, 40)
    boxes = part_boxes(kp, (320, 200))
    assert "face" not in boxes  # 12×2 px face box is under 600 px²
    x0, y0, x1, y1 = boxes["full_body"]
    # full body spans x 53..87, y 43..160; 10 % more length = 5 % on each side (1.7 px, 5.85 px)
    assert (x0, y0) == (51, 37)
    assert (x1, y1) == (90, 167)  # exclusive ends: ceil(87 + 1.7 + 1), ceil(160 + 5.85 + 1)
    missing = kp.copy()
    missing[[2, 3, 4]] = -1  # right arm not detected
    assert "right_arm" not in part_boxes(missing, (320, 200))


def test_same_person_scores_one_and_parts_are_mutual_only():
    kp = _person(50, 20, scale=1.4)
    img = _scene([kp], 0)
    s, parts = person_similarity(img, kp, img, kp)
    assert s == pytest.approx(1.0)
    occluded = kp.copy()
    occluded[[8, 9, 10, 11, 12, 13]] = -1  # legs hidden in the follower view
    s, parts = person_similarity(img, occluded, img, kp)
    assert "lower_body" not in parts and "left_arm" in parts and "right_arm" in parts


def test_match_each_follower_person_and_threshold():
    a, b = _person(40, 30), _person(200, 40)
    leader = _scene([a, b], 1)
    follower = leader.copy()
    kf = np.stack([b, a])  # same people, different order
    ms = match_persons(follower, kf, leader, np.stack([a, b]))
    assert [(m.follower, m.leader) for m in ms] == [(0, 1), (1, 0)]
    assert all(m.score == pytest.approx(1.0) for m in ms)
    # an unrelated person: best score well below δmin = 0.4 → rejected
    stranger = _scene([a], 99)
    ms = match_persons(stranger, np.stack([a]), leader, np.stack([a, b]))
    assert ms[0].leader is None and ms[0].score < 0.4


def test_assign_threshold_and_exclusivity():
    sim = np.array([[0.41, 0.2], [0.39, np.nan], [0.8, 0.5]])
    assert assign(sim, 0.4, exclusive=False) == [(0, 0.41), (None, 0.39), (0, 0.8)]
    out = assign(sim, 0.4, exclusive=True)
    assert out[2] == (0, 0.8) and out[0] == (None, 0.41) and out[1] == (None, 0.39)
    assert assign(sim, 0.81)[2] == (None, 0.8)
