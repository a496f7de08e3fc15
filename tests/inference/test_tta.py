"""Test-time augmentation declared in a card (`tta`) and run by OnnxModel before the decoder: the mean
over the views is what the decoder gets, bad specs are refused, live runs turn it off."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from app.frames import Frame
from app.inference.card import ModelCard
from app.inference.decoders import Decoder, register_decoder, unregister_decoder
from app.inference.registry import SHIPPED_MODELS_DIR, Registry
from app.inference.tta import augmented, runs_per_frame

W, H = 32, 24
RAMP = np.linspace(0.0, 1.0, W, dtype=np.float32)  # r(x) + r(W - 1 - x) == 1


def _ramp_net(x: np.ndarray) -> list[np.ndarray]:
    """A position-dependent 'network': out = x · ramp(column), plus a 1-channel map."""
    r = np.linspace(0.0, 1.0, x.shape[3], dtype=np.float32)
    return [x * r, x[:, :1] + r]


def _image(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).random((1, 3, H, W)).astype(np.float32)


# -- the averaging ------------------------------------------------------------------------------


def test_one_view_is_the_plain_run():
    x = _image()
    out = augmented(_ramp_net, x, flip=False, scales=[1.0])
    for a, b in zip(out, _ramp_net(x)):
        np.testing.assert_array_equal(a, b)


def test_flip_averages_the_run_and_the_mirrored_run_mirrored_back():
    x = _image()
    out = augmented(_ramp_net, x, flip=True, scales=[1.0])
    mirrored = _ramp_net(np.ascontiguousarray(x[..., ::-1]))
    for a, plain, m in zip(out, _ramp_net(x), mirrored):
        np.testing.assert_allclose(a, (plain + m[..., ::-1]) / 2, atol=1e-6)
    np.testing.assert_allclose(out[0], x * 0.5, atol=1e-6)  # (r + mirrored r) / 2 = 1/2 everywhere


def test_flip_tta_is_mirror_equivariant():
    """Whatever the network: TTA of the mirrored input == the mirrored TTA of the input."""
    x = _image(3)
    a = augmented(_ramp_net, np.ascontiguousarray(x[..., ::-1]), flip=True, scales=[1.0, 1.25])
    b = augmented(_ramp_net, x, flip=True, scales=[1.0, 1.25])
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v[..., ::-1], atol=1e-5)


@pytest.mark.parametrize("scales", [[0.75], [1.25], [1.5], [0.75, 1.0, 1.25]])
def test_scaled_views_come_back_aligned_and_cost_what_runs_per_frame_says(scales):
    import cv2

    rng = np.random.default_rng(1)
    smooth = cv2.GaussianBlur(rng.random((240, 320, 3)).astype(np.float32), (0, 0), 6)
    x = smooth.transpose(2, 0, 1)[None]
    calls = []

    def identity(t):
        calls.append(t.shape)
        assert t.shape == (1, 3, 240, 320)  # a fixed-size network only ever sees its size
        return [t.copy()]

    (out,) = augmented(identity, x, flip=True, scales=scales)
    assert out.shape == x.shape
    assert np.abs(out - x).max() < 5e-3  # the views are mapped back onto the base grid
    assert len(calls) == runs_per_frame(True, scales, (320, 240))
    assert runs_per_frame(False, [1.0], (320, 240)) == 1 and runs_per_frame(True, [1.25], (320, 240)) == 8


def test_outputs_that_are_not_dense_maps_are_refused():
    with pytest.raises(ValueError, match="dense outputs"):
        augmented(lambda t: [t.mean(axis=(2, 3))], _image(), flip=True)
    with pytest.raises(ValueError, match="one image"):
        augmented(_ramp_net, np.zeros((2, 3, H, W), np.float32), flip=True)


# -- the card contract --------------------------------------------------------------------------


def _card(**over) -> dict:
    card = {
        "id": "tta-fake",
        "name": "ramp (test)",
        "task": "segment",
        "kind": "onnx",
        "decoder": "test-raw",
        "inputs": [{"name": "image", "value_range": [0, 1], "network_size": [W, H], "resize": "resize"}],
        "outputs": [{"name": "raw", "kind": "json", "dtype": "json"}],
        "params": {"tta": True},
        "tta": {"flip": True, "scales": [1.0]},
    }
    card.update(over)
    return card


def test_the_card_key_is_validated():
    assert ModelCard.model_validate(_card()).tta.flip is True
    assert ModelCard.model_validate(_card()).model_dump()["tta"] == {"flip": True, "scales": [1.0]}
    assert "tta" not in ModelCard.model_validate(_card(tta=None, params={})).model_dump()  # unset: left out
    bad = [
        {"tta": {"flip": True, "scales": [0.1]}},  # out of [0.5, 2]
        {"tta": {"flip": True, "scales": []}},
        {"tta": {"flip": True, "scales": [1.0, 1.0]}},
        {"tta": {"flip": "sometimes"}},
        {"tta": {"flip": True, "scale": [1.0]}},  # typo: unknown key
        {"params": {}},  # no switch
        {"params": {"tta": "yes"}},  # the switch is a bool
        {"tta": None},  # a switch without the spec
        {"decoder": None},  # TTA runs before a decoder
        {"inputs": [{"name": "image", "value_range": [0, 1], "resize": "none"}]},  # needs a network size
    ]
    for over in bad:
        with pytest.raises(ValidationError):
            ModelCard.model_validate(_card(**over))


# -- the runtime path -----------------------------------------------------------------------------


def _ramp_onnx(path: Path) -> Path:
    from onnx import TensorProto, helper
    from onnx_fixtures import save_graph

    x = helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, H, W])
    y = helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 3, H, W])
    ramp = helper.make_tensor("ramp", TensorProto.FLOAT, [1, 1, 1, W], RAMP.tolist())
    graph = helper.make_graph(
        [helper.make_node("Mul", ["image", "ramp"], ["out"])], "ramp", [x], [y], initializer=[ramp]
    )
    return save_graph(graph, path)


@pytest.fixture
def ramp_registry(tmp_path):
    register_decoder(Decoder("test-raw", lambda raw, card, inp: {"raw": np.asarray(raw[0][0])}))
    folder = tmp_path / "models" / "tta-fake"
    _ramp_onnx(folder / "model.onnx")
    (folder / "card.json").write_text(json.dumps(_card()))
    reg = Registry(builtin=False, user_dir=tmp_path / "models", intra_op_threads=1)
    assert reg.problems == []
    yield reg
    unregister_decoder("test-raw")


def test_onnx_model_hands_the_decoder_the_mean_over_the_views(ramp_registry):
    img = (np.random.default_rng(2).random((H, W, 3)) * 255).astype(np.uint8)
    x = img.transpose(2, 0, 1).astype(np.float32) / 255.0
    model = ramp_registry.get("tta-fake")
    np.testing.assert_allclose(model.predict(img)["raw"], x * 0.5, atol=1e-6)  # card default: TTA on
    np.testing.assert_allclose(model.predict(img, tta=False)["raw"], x * RAMP, atol=1e-6)  # one plain run
    np.testing.assert_allclose(model.predict(img, tta="false")["raw"], x * RAMP, atol=1e-6)  # query string


def test_live_pipeline_runs_turn_tta_off_unless_asked(ramp_registry):
    from app.pipeline.registry import Pipelines

    img = (np.random.default_rng(4).random((H, W, 3)) * 255).astype(np.uint8)
    x = img.transpose(2, 0, 1).astype(np.float32) / 255.0
    pipes = Pipelines(ramp_registry)

    def raw(run):
        return run.process(Frame(img, 0)).outputs["raw"]

    np.testing.assert_allclose(raw(pipes.build("tta-fake")), x * 0.5, atol=1e-6)  # batch / REST: the card's TTA
    np.testing.assert_allclose(raw(pipes.build("tta-fake", live=True)), x * RAMP, atol=1e-6)
    np.testing.assert_allclose(raw(pipes.build("tta-fake", {"tta": True}, live=True)), x * 0.5, atol=1e-6)


def test_following_runs_its_detector_without_tta():
    from app.systems.diver_following.detector import detector_params

    card = ModelCard.model_validate(_card(task="detect", params={"tta": True, "score_threshold": 0.5}))
    assert detector_params(card, {"score_threshold": 0.4}, {"score_threshold"}) == {
        "score_threshold": 0.4,
        "tta": False,
    }
    plain = ModelCard.model_validate(_card(task="detect", tta=None, params={"score_threshold": 0.5}))
    assert detector_params(plain, {"score_threshold": 0.4}) == {"score_threshold": 0.4}


# -- the shipped segmenter ------------------------------------------------------------------------

SUIM_ONNX = SHIPPED_MODELS_DIR / "suim-mobilenetv2" / "model.onnx"
REAL_DEV = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real-dev" / "suim" / "images"


@pytest.mark.skipif(not SUIM_ONNX.is_file(), reason="suim-mobilenetv2 not shipped")
def test_shipped_segmenter_flip_tta_on_a_mirrored_frame_is_the_mirrored_result():
    from app.inference.card import TtaSpec
    from app.metrics.folders import list_images, read_rgb

    model = Registry(intra_op_threads=1).get("suim-mobilenetv2")
    files = list_images(REAL_DEV) if REAL_DEV.is_dir() else []
    img = read_rgb(files[0]) if files else (np.random.default_rng(5).random((240, 320, 3)) * 255).astype(np.uint8)
    img = np.ascontiguousarray(img[: img.shape[0] // 8 * 8, : img.shape[1] // 8 * 8])
    card = model.card
    params = {**card.params, "tta": True}
    model.card = card.model_copy(update={"tta": TtaSpec(flip=True, scales=[1.0]), "params": params})
    try:
        x = np.ascontiguousarray(img[:, ::-1])
        a, b = model.predict(x, classes=8)["mask"], model.predict(img, classes=8)["mask"]
        agree = (a == b[:, ::-1]).all(axis=2).mean()
        assert agree > 0.995  # only resize rounding at the borders of the area filter may differ
        plain = model.predict(img, classes=8, tta=False)["mask"]
        assert (plain != b).any()  # the mirrored view did change some pixels' arg-max
    finally:
        model.card = card
