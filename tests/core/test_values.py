"""Value types (app.core.values): one IoU, NMS, xywh↔xyxy, the JSON box format, Mask, SaliencyMap, Keypoints."""

import json

import numpy as np
import pytest

from app.core.values import (
    Boxes,
    Keypoints,
    Mask,
    SaliencyMap,
    box_iou,
    nms_indices,
    normalize_saliency,
    xywh_to_xyxy,
    xyxy_to_xywh,
)


def test_box_iou_known_values():
    a = [[0, 0, 10, 10]]
    b = [[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 25, 25], [0, 0, 5, 5], [10, 0, 20, 10]]
    np.testing.assert_allclose(box_iou(a, b)[0], [1.0, 50 / 150, 0.0, 0.25, 0.0])  # last: touching edges
    assert box_iou(np.zeros((0, 4)), b).shape == (0, 5)
    # degenerate (x2 < x1) boxes have zero area and never overlap anything
    assert box_iou([[5, 5, 0, 0]], [[0, 0, 10, 10]])[0, 0] == 0.0
    assert box_iou([[1, 1, 1, 1]], [[1, 1, 1, 1]])[0, 0] == 0.0


def test_metrics_and_ddd_use_the_one_iou():
    from app.metrics.detection import iou_matrix, iou_xywh

    assert iou_xywh([0, 0, 2, 2], [1, 1, 2, 2]) == pytest.approx(1 / 7)
    assert iou_xywh([0, 0, -3, 2], [0, 0, 2, 2]) == 0.0  # negative width = empty box
    a = np.array([[0, 0, 4, 4], [2, 2, 4, 4]], float)
    np.testing.assert_allclose(iou_matrix(a, a), box_iou(xywh_to_xyxy(a), xywh_to_xyxy(a)))
    assert iou_matrix(a, a)[0, 1] == pytest.approx(4 / 28)


def test_xywh_xyxy_round_trip():
    xywh = np.array([[1.5, 2.0, 10.0, 4.25], [0, 0, 0, 0]])
    xyxy = xywh_to_xyxy(xywh)
    np.testing.assert_array_equal(xyxy, [[1.5, 2.0, 11.5, 6.25], [0, 0, 0, 0]])
    np.testing.assert_array_equal(xyxy_to_xywh(xyxy), xywh)
    assert xywh_to_xyxy([1, 2, 3, 4]).shape == (1, 4)
    with pytest.raises(ValueError, match=r"\(n, 4\)"):
        xywh_to_xyxy([[1, 2, 3]])


def test_nms_keeps_best_of_overlapping_in_score_order():
    xywh = np.array([[0, 0, 10, 10], [1, 1, 10, 10], [50, 50, 10, 10], [2, 0, 10, 10]])
    scores = np.array([0.6, 0.9, 0.5, 0.3])
    assert nms_indices(xywh_to_xyxy(xywh), scores, 0.45).tolist() == [1, 2]
    assert nms_indices(xywh_to_xyxy(xywh), scores, 0.99).tolist() == [1, 0, 2, 3]
    assert nms_indices(np.zeros((0, 4)), np.zeros(0)).tolist() == []


def test_boxes_nms_is_per_class_and_returns_new_boxes():
    b = Boxes.from_xywh(
        [[0, 0, 10, 10], [1, 1, 10, 10], [0, 0, 10, 10]], [0.6, 0.9, 0.8], [0, 0, 1], ["diver", "diver", "robot"]
    )
    kept = b.with_nms(0.45)
    assert len(b) == 3 and len(kept) == 2  # the original is untouched
    assert kept.labels.tolist() == ["diver", "robot"] and kept.confidence.tolist() == [0.9, 0.8]
    assert len(b.with_nms(0.45, class_agnostic=True)) == 1


def test_boxes_slicing_and_validation():
    b = Boxes.from_xywh([[0, 0, 1, 1], [5, 5, 2, 2], [9, 9, 3, 3]], [0.1, 0.7, 0.4], data={"track": [3, 4, 5]})
    top = b[b.confidence > 0.3]
    assert top.data["track"].tolist() == [4, 5] and top.xywh.tolist() == [[5, 5, 2, 2], [9, 9, 3, 3]]
    assert b[1].xyxy.tolist() == [[5, 5, 7, 7]] and len(b[:2]) == 2
    assert len(b[[]]) == 0 and b[[]].to_json() == [] and Boxes.empty().sorted_by_confidence(4).to_json() == []
    assert len(b.with_nms(0.5)[np.array([], int)]) == 0
    assert b.area.tolist() == [1, 4, 9]
    with pytest.raises(ValueError, match="expected length 3"):
        Boxes(np.zeros((3, 4)), confidence=np.zeros(2))
    with pytest.raises(ValueError, match=r"\(n, 4\)"):
        Boxes(np.zeros((3, 5)))


def test_boxes_json_format_is_unchanged():
    items = [
        {"label": "diver", "score": 0.9312, "box": [10.5, 20.0, 30.2, 40.0]},
        {"label": "robot", "score": 0.5, "box": [0.0, 1.0, 2.0, 3.0]},
    ]
    b = Boxes.from_json(items, class_names=("diver", "robot"))
    assert b.class_id.tolist() == [0, 1]
    out = b.to_json(box_decimals=1, score_decimals=4)
    assert json.dumps(out) == json.dumps(items)  # same keys, order and numbers
    assert Boxes.empty().to_json() == [] and Boxes.merge([]).to_json() == []


def test_boxes_from_ddd_single_and_multi():
    regions = np.array([[0, 0, 100, 50], [200, 0, 50, 50], [202, 0, 50, 50]], float)
    scores = np.array([[0.9, 0.1], [0.8, 0.7], [0.6, 0.2]])
    boxes = np.zeros((3, 2, 4))
    boxes[:, :, 2:] = 1.0  # every box = its whole region
    single = Boxes.from_ddd(regions[:1], scores[:1], boxes[:1], ("diver", "robot"), 0.5, None)
    assert single.to_json() == [{"label": "diver", "score": 0.9, "box": [0.0, 0.0, 100.0, 50.0]}]
    multi = Boxes.from_ddd(regions, scores, boxes, ("diver", "robot"), 0.5, 0.45)
    # diver: regions 1 and 2 overlap (IoU 2400/2600 > 0.45) → the better (0.8) survives; robot: region 1
    assert multi.labels.tolist() == ["diver", "diver", "robot"]
    assert multi.xywh.tolist() == [[0, 0, 100, 50], [200, 0, 50, 50], [200, 0, 50, 50]]
    assert multi.sorted_by_confidence().confidence.tolist() == [0.9, 0.8, 0.7]


def test_detection_metrics_accept_boxes():
    from app.metrics.detection import mean_average_precision

    gt = Boxes.from_xywh([[0, 0, 10, 10]], class_id=[0])
    det = Boxes.from_xywh([[0, 0, 10, 10], [50, 50, 5, 5]], [0.9, 0.8], [0, 0])
    as_dicts = mean_average_precision(
        [{"boxes": det.xywh, "scores": det.confidence, "labels": det.class_id}],
        [{"boxes": gt.xywh, "labels": gt.class_id}],
    )
    assert mean_average_precision([det], [gt]) == as_dicts == pytest.approx(1.0)


def test_mask_palette_and_shares():
    m = Mask(np.array([[0, 1], [1, 2]], np.uint8), [(0, 0, 0), (255, 0, 0), (0, 0, 255)], ("bg", "a", "b"))
    assert m.to_rgb()[1, 1].tolist() == [0, 0, 255] and m.to_rgb().dtype == np.uint8
    assert m.shares().tolist() == [0.25, 0.5, 0.25]
    with pytest.raises(ValueError, match=r"0\.\.2"):
        Mask(np.array([[3]], np.uint8), np.zeros((3, 3)))


def test_saliency_normalisation_is_one_rule():
    assert normalize_saliency(np.array([[0, 255]], np.uint8)).tolist() == [[0.0, 1.0]]
    assert normalize_saliency(np.array([[0.0, 0.5]], np.float32)).tolist() == [[0.0, 0.5]]
    assert normalize_saliency(np.array([[0.0, 127.5]], np.float32)).tolist() == [[0.0, 0.5]]  # 8-bit as float
    assert normalize_saliency(np.array([[0, 1]], np.uint8))[0, 1] == np.float32(1 / 255)  # dtype decides, not max
    assert normalize_saliency(np.array([[True, False]])).tolist() == [[1.0, 0.0]]
    assert normalize_saliency(np.zeros((2, 3, 3), np.uint8)).shape == (2, 3)
    s = SaliencyMap.from_array(np.array([[0, 51], [102, 255]], np.uint8))
    assert s.map.dtype == np.float32 and s.to_uint8().tolist() == [[0, 51], [102, 255]]
    assert s.resized((4, 4)).shape == (4, 4)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        SaliencyMap(np.full((2, 2), 2.0, np.float32))


def test_render_and_attention_share_the_rule():
    from app.render.attention import saliency_map

    raw = np.array([[0, 128], [255, 64]], np.uint8)
    np.testing.assert_array_equal(saliency_map(raw, (2, 2)), normalize_saliency(raw))


def test_keypoints_openpose_visibility_and_json():
    kp = Keypoints.from_openpose([[[1, 2], [-1, -1], [3.25, 4]]])
    assert kp.visible.tolist() == [[True, False, True]]
    assert kp.to_json(decimals=1) == [{"keypoints": [[1.0, 2.0], None, [3.2, 4.0]]}]
    assert len(kp[0]) == 1
    with pytest.raises(ValueError, match=r"\(n, k, 2\)"):
        Keypoints(np.zeros((2, 3)))


def test_annotate_value_dispatches_on_type():
    from app.render.values import annotate_value

    scene = np.zeros((20, 20, 3), np.uint8)
    boxed = annotate_value(scene, Boxes.from_xywh([[2, 2, 10, 10]], [0.9], labels=["diver"]))
    assert boxed[2, 6].any() and not scene.any()  # drew on a copy
    masked = annotate_value(scene, Mask(np.ones((20, 20), np.uint8), [(0, 0, 0), (200, 0, 0)]))
    assert masked[0, 0].tolist() == [100, 0, 0]
    dots = annotate_value(scene, Keypoints(np.array([[[10.0, 10.0]]])))
    assert dots[10, 10].any()
    with pytest.raises(TypeError, match="supported"):
        annotate_value(scene, [1, 2])


def test_servo_target_picks_from_boxes_or_json():
    from app.systems.diver_following.servo import pick_target

    items = [
        {"label": "robot", "score": 0.99, "box": [0.0, 0.0, 5.0, 5.0]},
        {"label": "diver", "score": 0.7, "box": [10.0, 20.0, 30.0, 40.0]},
        {"label": "diver", "score": 0.9, "box": [1.0, 2.0, 3.0, 4.0]},
    ]
    assert pick_target(items, "diver") == items[2] == pick_target(Boxes.from_json(items), "diver")
    assert pick_target(Boxes.empty(), "diver") is None and pick_target(items, "")["label"] == "robot"
