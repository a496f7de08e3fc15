"""SOD metrics: MAE, PR curve, F-beta, S-measure (Fan et al. 2017), dataset aggregation."""

import numpy as np
import pytest

from app.metrics.saliency import (
    binarize_gt,
    evaluate_saliency_maps,
    fbeta_curve,
    fbeta_max,
    mae,
    pr_curve,
    s_measure,
)


def _small_case():
    gt = np.zeros((4, 4), np.uint8)
    gt[:2, :2] = 255  # 4 foreground pixels
    pred = np.zeros((4, 4), np.uint8)
    pred[0, 0], pred[0, 1], pred[1, 0], pred[1, 1] = 200, 200, 100, 0
    pred[3, 3] = 150  # one false positive
    return pred, gt


def test_binarize_gt_thresholds():
    assert binarize_gt(np.array([[127, 128]], np.uint8)).tolist() == [[False, True]]
    assert binarize_gt(np.array([[0.49, 0.5]])).tolist() == [[False, True]]


def test_pr_curve_by_hand():
    pred, gt = _small_case()
    p, r = pr_curve(pred, gt)
    assert p.shape == r.shape == (256,)
    assert (p[0], r[0]) == pytest.approx((4 / 16, 1.0))  # everything positive
    assert (p[1], r[1]) == pytest.approx((3 / 4, 3 / 4))  # 200, 200, 100, 150
    assert (p[101], r[101]) == pytest.approx((2 / 3, 2 / 4))  # 200, 200, 150
    assert (p[151], r[151]) == pytest.approx((1.0, 0.5))  # 200, 200
    assert (p[201], r[201]) == (0.0, 0.0)  # nothing predicted


def test_fbeta_by_hand():
    pred, gt = _small_case()
    f = fbeta_curve(pred, gt)
    f_at = lambda P, R: 1.3 * P * R / (0.3 * P + R)  # noqa: E731
    assert f[0] == pytest.approx(f_at(0.25, 1.0))
    assert f[50] == pytest.approx(f_at(0.75, 0.75))
    assert f[120] == pytest.approx(f_at(2 / 3, 0.5))
    assert f[160] == pytest.approx(0.8125)
    assert f[255] == 0.0
    assert fbeta_max(pred, gt) == pytest.approx(0.8125)
    assert fbeta_max(pred, gt, return_threshold=True) == (pytest.approx(0.8125), 151)


def test_fbeta_float_prediction_equivalent():
    pred, gt = _small_case()
    assert fbeta_max(pred / 255.0, gt) == pytest.approx(fbeta_max(pred, gt))


def test_mae_by_hand():
    gt = np.zeros((4, 4), np.uint8)
    gt[:, :2] = 255
    pred = np.full((4, 4), 51, np.uint8)  # 0.2 everywhere
    assert mae(pred, gt) == pytest.approx(0.5 * 0.8 + 0.5 * 0.2)
    assert mae(gt, gt) == 0.0
    assert mae(255 - gt, gt) == 1.0


def test_s_measure_perfect_and_inverted():
    gt = np.zeros((32, 40), np.uint8)
    gt[8:20, 10:30] = 255
    assert s_measure(gt, gt) == pytest.approx(1.0, abs=1e-9)
    assert s_measure(gt.astype(bool), gt) == pytest.approx(1.0, abs=1e-9)
    assert s_measure(255 - gt, gt) < 0.1


def test_s_measure_by_hand():
    # gt: left two columns of a 4x4 map; centroid (MATLAB, 1-based) X = 2, Y = round(2.5) = 3.
    # Every quadrant is uniform in both maps -> block scores 1 -> S_r = 1.
    # S_o = 0.5 * 2*0.8/(0.8^2 + 1) + 0.5 * 1.
    gt = np.zeros((4, 4))
    gt[:, :2] = 1.0
    pred = 0.8 * gt
    s_o = 0.5 * 1.6 / 1.64 + 0.5
    assert s_measure(pred, gt) == pytest.approx(0.5 * s_o + 0.5, abs=1e-9)
    assert s_measure(pred, gt, alpha=1.0) == pytest.approx(s_o, abs=1e-9)


def test_s_measure_special_cases():
    pred = np.full((10, 10), 0.2)
    assert s_measure(pred, np.zeros((10, 10))) == pytest.approx(0.8)
    assert s_measure(pred, np.ones((10, 10))) == pytest.approx(0.2)


def test_s_measure_range_on_noise():
    rng = np.random.default_rng(0)
    gt = np.zeros((50, 60), np.uint8)
    gt[10:35, 20:50] = 255
    noisy = np.clip(gt.astype(float) / 255 + rng.normal(0, 0.3, gt.shape), 0, 1)
    s = s_measure(noisy, gt)
    assert 0.0 <= s < s_measure(gt, gt)


def test_dataset_aggregation_mean_curve():
    pred1, gt1 = _small_case()
    gt2 = np.zeros((6, 6), np.uint8)
    gt2[2:5, 1:4] = 255
    pred2 = (gt2 * 0.6).astype(np.uint8)
    res = evaluate_saliency_maps([pred1, pred2], [gt1, gt2])
    p1, r1 = pr_curve(pred1, gt1)
    p2, r2 = pr_curve(pred2, gt2)
    np.testing.assert_allclose(res["precision"], (p1 + p2) / 2)
    np.testing.assert_allclose(res["recall"], (r1 + r2) / 2)
    mp, mr = (p1 + p2) / 2, (r1 + r2) / 2
    f = np.where(0.3 * mp + mr > 0, 1.3 * mp * mr / np.maximum(0.3 * mp + mr, 1e-300), 0)
    assert res["fbeta_max"] == pytest.approx(f.max())
    assert res["fbeta_threshold"] == int(np.argmax(f))
    assert res["mae"] == pytest.approx((mae(pred1, gt1) + mae(pred2, gt2)) / 2)
    assert res["s_measure"] == pytest.approx((s_measure(pred1, gt1) + s_measure(pred2, gt2)) / 2)
    assert res["n"] == 2
    with pytest.raises(ValueError):
        evaluate_saliency_maps([], [])


def test_shape_mismatch_and_bad_float_range():
    with pytest.raises(ValueError):
        mae(np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(ValueError):
        mae(np.full((3, 3), 2.0), np.zeros((3, 3)))
