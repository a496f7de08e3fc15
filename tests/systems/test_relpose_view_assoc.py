"""Pose view: association drawn on every view's image in the leader person's colour."""

import numpy as np

from app.systems.relative_pose.pipeline import FollowerEstimate, RelativePoseResult
from app.systems.relative_pose.reid import Match
from app.views.pose_view import UNMATCHED, annotate_view, association_ids, person_color


def _kp(x0):
    kp = np.full((18, 2), -1.0, np.float32)
    kp[1] = [x0, 20]  # neck
    kp[8] = [x0, 80]  # right hip: bone 1-8 is vertical
    return kp


def test_annotate_view_colours_bones_by_leader_id():
    img = np.zeros((100, 120, 3), np.uint8)
    out = annotate_view(img, np.stack([_kp(20), _kp(80)]), [2, None], thickness=3)
    assert img.max() == 0  # input untouched
    assert tuple(out[50, 20]) == person_color(2)
    assert tuple(out[50, 80]) == UNMATCHED
    assert tuple(out[50, 50]) == (0, 0, 0)


def test_association_ids_per_view():
    kl = np.stack([_kp(10), _kp(50)])
    res = RelativePoseResult(
        kl,
        kl[::-1].copy(),
        [Match(0, 1, 0.9), Match(1, 0, 0.8)],
        np.full((2, 18, 3), np.nan),
        [FollowerEstimate(0, True, matches=[Match(0, None, None), Match(1, 0, 0.5)])],
        {},
        [np.stack([_kp(30), _kp(60)])],
    )
    ids = association_ids(res)
    assert ids == {"leader_left": [0, 1], "leader_right": [1, 0], "followers": [[None, 0]]}
