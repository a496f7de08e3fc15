"""DDD: IoU / NMS, proposals, the registry entry and (when its ONNX file is present) the output schema."""

import numpy as np
import pytest

from app.core.values import nms_indices, xywh_to_xyxy
from app.metrics.detection import iou_matrix as iou_xywh
from app.systems.diver_following.ddd import ONNX_PATH, preprocess, propose


def nms(boxes, scores, iou=0.45):
    return nms_indices(xywh_to_xyxy(boxes), scores, iou).tolist()


def test_iou_xywh():
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[0, 0, 10, 10], [5, 0, 10, 10], [20, 20, 5, 5], [0, 0, 5, 5]])
    np.testing.assert_allclose(iou_xywh(a, b)[0], [1.0, 50 / 150, 0.0, 0.25])
    assert iou_xywh(np.zeros((0, 4)), b).shape == (0, 4)


def test_nms_keeps_best_of_overlapping():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 10, 10], [50, 50, 10, 10], [2, 0, 10, 10]])
    scores = np.array([0.6, 0.9, 0.5, 0.3])
    assert nms(boxes, scores, 0.45) == [1, 2]
    assert nms(boxes, scores, 0.99) == [1, 0, 2, 3]
    assert nms(np.zeros((0, 4)), np.zeros(0)) == []


def test_preprocess_shape_and_range():
    img = np.random.default_rng(0).integers(0, 256, (73, 97, 3), dtype=np.uint8)
    x = preprocess(img)
    assert x.shape == (3, 224, 224) and x.dtype == np.float32 and 0 <= x.min() and x.max() <= 1
    assert preprocess(img, (10, 10, 20, 30)).shape == (3, 224, 224)


def test_proposals_cover_an_object():
    img = np.full((240, 320, 3), (20, 90, 120), np.uint8)
    img[100:160, 60:110] = (200, 190, 40)
    props = propose(img)
    assert len(props) >= 3 and props.shape[1] == 4
    assert iou_xywh(np.array([[60, 100, 50, 60]]), props).max() > 0.5
    assert np.all(props[:, 0] >= 0) and np.all(props[:, 0] + props[:, 2] <= 320 + 1e-6)


def test_ddd_registered_with_card():
    from app.inference.registry import Registry

    reg = Registry(intra_op_threads=1)
    card = reg.card("ddd")
    assert card.task == "detect" and card.license == "MIT" and card.outputs[0].name == "boxes"
    assert card.inputs[0].network_size == (224, 224)
    assert {"mode", "score_threshold"} <= set(card.params)


@pytest.mark.skipif(not ONNX_PATH.is_file(), reason="ddd weights not built (training/ddd)")
@pytest.mark.parametrize("mode", ["single", "multi"])
def test_ddd_output_schema(mode):
    from app.inference.registry import Registry

    model = Registry(intra_op_threads=1).get("ddd")
    img = np.random.default_rng(0).integers(0, 256, (97, 131, 3), dtype=np.uint8)
    out = model.predict(img, mode=mode, score_threshold=0.0)
    assert set(out) == {"boxes"} and isinstance(out["boxes"], list) and out["boxes"]
    for b in out["boxes"]:
        assert set(b) == {"label", "score", "box"} and b["label"] in ("diver", "robot")
        assert 0.0 <= b["score"] <= 1.0 and len(b["box"]) == 4
        x, y, w, h = b["box"]
        assert -1 <= x and -1 <= y and w > 0 and h > 0 and x + w <= 132 and y + h <= 98
    scores = [b["score"] for b in out["boxes"]]
    assert scores == sorted(scores, reverse=True)
