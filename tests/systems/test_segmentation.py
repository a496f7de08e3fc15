"""SUIM post-processing (probs → labels → SUIM RGB codes) and the shipped SUIM-Net ONNX models."""

from __future__ import annotations

import numpy as np
import pytest

from app.inference.base import ParamError
from app.inference.registry import SHIPPED_MODELS_DIR as MODELS_DIR
from app.inference.registry import Registry
from app.metrics.segmentation import SUIM_CLASSES, rgb_to_suim, suim_to_rgb
from app.systems.segmentation import suim

PALETTE = {c.rgb for c in SUIM_CLASSES}


def _one_hot8(labels: np.ndarray) -> np.ndarray:
    return np.stack([labels == i for i in range(8)]).astype(np.float32)


def test_probs8_round_trip_through_rgb():
    labels = np.random.default_rng(0).integers(0, 8, (9, 11)).astype(np.uint8)
    rgb = suim.probs_to_rgb(0.1 + 0.8 * _one_hot8(labels))
    assert rgb.shape == (9, 11, 3) and rgb.dtype == np.uint8
    assert np.array_equal(rgb_to_suim(rgb), labels)
    assert np.array_equal(rgb, suim_to_rgb(labels))


def test_probs5_threshold_and_argmax():
    labels = np.array([[0, 1, 2, 3], [4, 5, 6, 7]], np.uint8)
    p5 = suim.one_hot5(labels) * 0.9
    out = suim.labels_from_probs5(p5)
    assert out.tolist() == [[0, 1, 0, 3], [4, 5, 6, 0]]  # PF, SR → BW in the 5-class configuration
    assert np.array_equal(out, suim.to_five_labels(labels))
    assert np.array_equal(rgb_to_suim(suim.probs_to_rgb(p5)), out)
    # two channels above threshold: the more probable wins; none above: background
    p = np.zeros((5, 1, 2), np.float32)
    p[:, 0, 0] = [0.6, 0.9, 0.0, 0.0, 0.7]  # RO 0.6, FV 0.9, WR 0.7 → FV
    p[:, 0, 1] = [0.4, 0.3, 0.2, 0.49, 0.1]
    assert suim.labels_from_probs5(p).tolist() == [[6, 0]]
    assert suim.labels_from_probs5(p, threshold=0.3).tolist() == [[6, 5]]


def test_five_class_channel_order_matches_training():
    pytest.importorskip("torch")  # the training package (optional `train` extra) imports torch
    from training.models.suim_net import FIVE, FIVE_INDEX

    assert tuple(suim.FIVE) == FIVE and tuple(suim.FIVE_INDEX) == FIVE_INDEX


def test_bad_shapes_and_saliency():
    with pytest.raises(ValueError):
        suim.labels_from_probs(np.zeros((3, 2, 2)))
    with pytest.raises(ValueError):
        suim.labels_from_probs5(np.zeros((8, 2, 2)))
    p5 = np.zeros((5, 1, 5), np.float32)
    p5[[0, 1, 2, 3, 4], 0, [0, 1, 2, 3, 4]] = 1.0  # RO, FV, HD, RI, WR
    assert suim.saliency_from_probs5(p5).tolist() == [[1, 1, 1, 0, 1]]  # RI is not salient


def test_class_shares():
    labels = np.array([[0, 0, 1, 7]], np.uint8)
    s8 = {d["code"]: d["share"] for d in suim.class_shares(labels, 8)}
    assert s8 == {"BW": 0.5, "HD": 0.25, "PF": 0.0, "WR": 0.0, "RO": 0.0, "RI": 0.0, "FV": 0.0, "SR": 0.25}
    assert [d["code"] for d in suim.class_shares(labels, 5)] == ["BW", "HD", "WR", "RO", "RI", "FV"]


SHIPPED = [m for m in ("suim-net-rsb", "suim-net-vgg") if (MODELS_DIR / m / "model.onnx").is_file()]


@pytest.mark.skipif(not SHIPPED, reason="no shipped SUIM-Net ONNX model")
@pytest.mark.parametrize("model_id", SHIPPED)
def test_shipped_model_mask_size_and_colours(model_id):
    pred = Registry(intra_op_threads=1).get(model_id)  # OnnxModel + the `suim` decoder
    img = (np.random.default_rng(1).random((97, 131, 3)) * 255).astype(np.uint8)
    for classes in (5, 8):
        out = pred.predict(img, classes=classes)
        m = out["mask"]
        assert m.shape == img.shape and m.dtype == np.uint8
        assert {tuple(c) for c in np.unique(m.reshape(-1, 3), axis=0)} <= PALETTE
        shares = out["classes"]
        assert len(shares) == (6 if classes == 5 else 8)
        assert sum(d["share"] for d in shares) == pytest.approx(1.0, abs=1e-4)
        if classes == 5:
            assert not np.isin(rgb_to_suim(m), (2, 7)).any()
    with pytest.raises(ParamError):
        pred.predict(img, classes=3)
    with pytest.raises(ParamError):
        pred.predict(img, threshold=1.5)


@pytest.mark.skipif(not SHIPPED, reason="no shipped SUIM-Net ONNX model")
def test_card_folders_register_shipped_ids():
    reg = Registry()
    assert set(SHIPPED) <= {c.id for c in reg.cards("segment")}
    assert not [p for p in reg.problems if "suim" in p]
    for mid in SHIPPED:
        card = reg.card(mid)
        assert card.task == "segment" and card.params == {"classes": 8, "threshold": 0.5}
        assert [o.name for o in card.outputs] == ["mask", "classes"]
        assert card.parameters > 0 and card.weights is not None and card.decoder == "suim"


@pytest.mark.skipif(not SHIPPED, reason="no shipped SUIM-Net ONNX model")
def test_a_new_suim_model_is_one_card_json_folder(tmp_path):
    """What a new SUIM-Net variant needs: its ONNX file and this minimal card.json (no code)."""
    import json
    import shutil

    folder = tmp_path / "suim-net-new"
    folder.mkdir()
    shutil.copy(MODELS_DIR / SHIPPED[0] / "model.onnx", folder / "model.onnx")
    size = Registry(intra_op_threads=1).card(SHIPPED[0]).inputs[0].network_size
    (folder / "card.json").write_text(
        json.dumps(
            {
                "id": "suim-net-new",
                "name": "SUIM-Net (new)",
                "task": "segment",
                "kind": "onnx",
                "decoder": "suim",
                "inputs": [{"name": "image", "value_range": [0, 1], "network_size": list(size), "resize": "resize"}],
                "outputs": [
                    {"name": "mask", "kind": "mask", "shape": "(H, W, 3)", "value_range": [0, 255]},
                    {"name": "classes", "kind": "json", "dtype": "json"},
                ],
                "params": {"classes": 8, "threshold": 0.5},
                "weights": {"file": "model.onnx", "sha256": "", "bytes": 0},
            }
        )
    )
    reg = Registry(intra_op_threads=1, user_dir=tmp_path, builtin=False)
    assert reg.problems == [] and reg.ids() == ["suim-net-new"]
    img = (np.random.default_rng(1).random((50, 70, 3)) * 255).astype(np.uint8)
    ref = Registry(intra_op_threads=1).get(SHIPPED[0]).predict(img, classes=5)
    out = reg.get("suim-net-new").predict(img, classes=5)
    assert np.array_equal(out["mask"], ref["mask"]) and out["classes"] == ref["classes"]
