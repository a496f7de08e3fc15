"""Box IoU and VOC all-point AP / mAP."""

import numpy as np
import pytest

from app.metrics.detection import ap_from_pr, average_precision, iou_matrix, iou_xywh, mean_average_precision


def test_iou_hand_cases():
    assert iou_xywh([0, 0, 2, 2], [0, 0, 2, 2]) == 1.0
    assert iou_xywh([0, 0, 2, 2], [1, 1, 2, 2]) == pytest.approx(1 / 7)
    assert iou_xywh([0, 0, 2, 2], [2, 0, 2, 2]) == 0.0  # touching edges
    assert iou_xywh([0, 0, 4, 4], [1, 1, 2, 2]) == pytest.approx(4 / 16)
    assert iou_xywh([0, 0, 0, 0], [0, 0, 0, 0]) == 0.0


def test_iou_matrix_pairwise():
    a = np.array([[0, 0, 2, 2], [1, 1, 2, 2], [10, 10, 1, 1]])
    b = np.array([[0, 0, 2, 2], [1, 0, 2, 2]])
    m = iou_matrix(a, b)
    assert m.shape == (3, 2)
    for i in range(3):
        for j in range(2):
            assert m[i, j] == pytest.approx(iou_xywh(a[i], b[j]))
    assert iou_matrix(np.zeros((0, 4)), b).shape == (0, 2)


def _img(boxes, labels, scores=None):
    d = {"boxes": np.asarray(boxes, float).reshape(-1, 4), "labels": np.asarray(labels, int)}
    if scores is not None:
        d["scores"] = np.asarray(scores, float)
    return d


def test_ap_perfect_detector_is_one():
    gts = [_img([[0, 0, 10, 10], [20, 20, 5, 5]], [0, 1]), _img([[5, 5, 10, 10]], [0])]
    dets = [_img(g["boxes"], g["labels"], [0.9] * len(g["labels"])) for g in gts]
    aps = average_precision(dets, gts)
    assert aps == {0: 1.0, 1: 1.0}
    assert mean_average_precision(dets, gts) == 1.0


def test_ap_known_pr_case():
    # 2 gts; detections by score: TP, FP, TP -> (R, P) = (.5, 1), (.5, .5), (1, 2/3)
    # all-point AP = 0.5 * 1 + 0.5 * 2/3
    gts = [_img([[0, 0, 10, 10], [50, 50, 10, 10]], [0, 0])]
    dets = [_img([[0, 0, 10, 10], [100, 100, 5, 5], [51, 50, 10, 10]], [0, 0, 0], [0.9, 0.8, 0.7])]
    assert average_precision(dets, gts)[0] == pytest.approx(0.5 + 0.5 * 2 / 3)


def test_ap_duplicates_threshold_and_missing_class():
    gts = [_img([[0, 0, 10, 10]], [0]), _img([[0, 0, 10, 10]], [1])]
    dets = [
        _img([[0, 0, 10, 10], [0, 0, 10, 10]], [0, 0], [0.9, 0.8]),  # second is a duplicate -> FP
        _img([[0, 0, 10, 4]], [1], [0.9]),  # IoU 0.4 < 0.5 -> FP
    ]
    aps = average_precision(dets, gts)
    assert aps[0] == pytest.approx(1.0)  # FP after full recall does not lower all-point AP
    assert aps[1] == 0.0
    assert average_precision(dets, gts, iou_thr=0.4)[1] == pytest.approx(1.0)
    assert mean_average_precision(dets, gts) == pytest.approx(0.5)


def test_ap_difficult_ignored():
    gts = [{"boxes": [[0, 0, 10, 10], [30, 30, 10, 10]], "labels": [0, 0], "difficult": [False, True]}]
    dets = [_img([[30, 30, 10, 10], [0, 0, 10, 10]], [0, 0], [0.95, 0.9])]
    assert average_precision(dets, gts)[0] == pytest.approx(1.0)


def test_ap_from_pr_direct():
    assert ap_from_pr(np.array([0.5, 0.5, 1.0]), np.array([1.0, 0.5, 2 / 3])) == pytest.approx(5 / 6)
    assert ap_from_pr(np.array([]), np.array([])) == 0.0
