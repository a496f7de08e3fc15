"""Per-class F (Dice), IoU, mIoU and SUIM colour codes."""

import math

import numpy as np
import pytest

from app.metrics.segmentation import (
    SUIM_CLASSES,
    confusion_matrix,
    mean_iou,
    per_class_f_score,
    per_class_iou,
    rgb_to_suim,
    scores_from_confusion,
    segmentation_scores,
    suim_to_rgb,
)


def test_suim_classes_order_and_colours():
    assert [c.code for c in SUIM_CLASSES] == ["BW", "HD", "PF", "WR", "RO", "RI", "FV", "SR"]
    expected = [
        (0, 0, 0),
        (0, 0, 255),
        (0, 255, 0),
        (0, 255, 255),
        (255, 0, 0),
        (255, 0, 255),
        (255, 255, 0),
        (255, 255, 255),
    ]
    assert [c.rgb for c in SUIM_CLASSES] == expected
    for idx, (code, name, rgb) in enumerate(SUIM_CLASSES):
        bits = tuple(int(v > 0) for v in rgb)
        assert bits[0] * 4 + bits[1] * 2 + bits[2] == idx
        assert isinstance(code, str) and isinstance(name, str)


def test_suim_round_trip():
    labels = np.random.default_rng(0).integers(0, 8, (17, 23)).astype(np.uint8)
    rgb = suim_to_rgb(labels)
    assert rgb.shape == (17, 23, 3) and rgb.dtype == np.uint8
    back = rgb_to_suim(rgb)
    assert back.dtype == np.uint8
    np.testing.assert_array_equal(back, labels)


def test_rgb_to_suim_thresholds_at_128():
    m = np.array([[[127, 128, 0], [200, 30, 220], [250, 250, 10], [128, 128, 128]]], np.uint8)
    assert rgb_to_suim(m).tolist() == [[2, 5, 6, 7]]  # PF, RI, FV, SR


def test_per_class_f_and_iou_by_hand():
    gt = np.array([[0, 0, 1, 1], [0, 0, 1, 1]])
    pred = np.array([[0, 1, 1, 1], [0, 0, 1, 2]])
    # class 0: TP 3, FP 0, FN 1 ; class 1: TP 3, FP 1, FN 1 ; class 2: TP 0, FP 1, FN 0 ; class 3 absent
    f = per_class_f_score(pred, gt, 4)
    iou = per_class_iou(pred, gt, 4)
    assert f[:3] == pytest.approx([6 / 7, 6 / 8, 0.0])
    assert iou[:3] == pytest.approx([3 / 4, 3 / 5, 0.0])
    assert math.isnan(f[3]) and math.isnan(iou[3])
    assert mean_iou(pred, gt, 4) == pytest.approx((3 / 4 + 3 / 5 + 0) / 3)
    s = segmentation_scores(pred, gt, 4)
    # F = 2PR/(P+R) for class 1: P = 3/4, R = 3/4
    assert s["f_score"][1] == pytest.approx(2 * 0.75 * 0.75 / 1.5)
    assert s["mean_f"] == pytest.approx((6 / 7 + 6 / 8 + 0) / 3)
    assert s["pixel_accuracy"] == pytest.approx(6 / 8)
    assert s["support"].tolist() == [4, 4, 0, 0]


def test_confusion_matrix_and_dataset_accumulation():
    gt = np.array([[0, 1], [1, 1]])
    pred = np.array([[0, 1], [0, 1]])
    cm = confusion_matrix(pred, gt, 2)
    assert cm.tolist() == [[1, 0], [1, 2]]  # rows gt, cols pred
    total = cm + confusion_matrix(gt, gt, 2)
    assert scores_from_confusion(total)["iou"] == pytest.approx([2 / 3, 5 / 6])


def test_perfect_and_ignore_index():
    gt = np.array([[0, 1, 255]])
    pred = np.array([[0, 1, 1]])
    s = segmentation_scores(pred, gt, 2, ignore_index=255)
    assert s["miou"] == 1.0 and s["mean_f"] == 1.0
    with pytest.raises(ValueError):
        confusion_matrix(pred, gt, 2)  # 255 out of range without ignore_index
