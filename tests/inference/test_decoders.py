"""Named decoders: a model folder (card.json naming a decoder) + one decoder function is a new model,
run by OnnxModel (no session of its own); unknown decoder names are reported, not served."""

from __future__ import annotations

import json

import numpy as np
import pytest
from onnx_fixtures import invert_upsample_model, write_card

from app.core.values import Boxes
from app.inference.decoders import Decoder, UnknownDecoder, decoders, get_decoder, register_decoder, unregister_decoder
from app.inference.onnx_model import OnnxModel
from app.inference.registry import Registry


def _dark_boxes(raw, card, inp):
    """Test decoder: the box around the network's dark output pixels (= the bright input pixels)."""
    out = raw[0][0].mean(axis=0)  # (2h, 2w): 1 - x, upsampled 2×
    ys, xs = np.nonzero(out < inp.params["threshold"])
    if not len(xs):
        return {"boxes": []}
    sx, sy = inp.image.shape[1] / out.shape[1], inp.image.shape[0] / out.shape[0]
    box = [xs.min() * sx, ys.min() * sy, (xs.max() + 1) * sx, (ys.max() + 1) * sy]
    return {"boxes": Boxes(np.array([box]), [1.0], labels=["bright"]).to_json()}


@pytest.fixture
def dark_boxes_decoder():
    register_decoder(Decoder("test-dark-boxes", _dark_boxes))
    yield
    unregister_decoder("test-dark-boxes")


def _folder(tmp_path, decoder: str):
    folder = tmp_path / "models" / "bright"
    invert_upsample_model(folder / "model.onnx", size=32, scale=2)
    card = json.loads(write_card(folder, "bright-boxes", "model.onnx", size=32, resize="resize").read_text())
    card.update(
        {
            "task": "detect",
            "decoder": decoder,
            "params": {"threshold": 0.5},
            "outputs": [{"name": "boxes", "kind": "boxes", "dtype": "json"}],
        }
    )
    card.pop("scale"), card.pop("tile_overlap")
    (folder / "card.json").write_text(json.dumps(card))
    return tmp_path / "models"


def test_a_folder_and_a_decoder_make_a_model(tmp_path, dark_boxes_decoder):
    reg = Registry(builtin=False, user_dir=_folder(tmp_path, "test-dark-boxes"))
    assert reg.problems == [] and reg.ids() == ["bright-boxes"]
    img = np.zeros((64, 64, 3), np.uint8)
    img[16:32, 8:40] = 255
    model = reg.get("bright-boxes")
    assert isinstance(model, OnnxModel)
    assert model.predict(img)["boxes"] == [{"label": "bright", "score": 1.0, "box": [8.0, 16.0, 32.0, 16.0]}]
    assert model.predict(img, threshold=0.0) == {"boxes": []}  # params reach the decoder
    assert model.selection is not None  # it ran through backend selection, like every ONNX model


def test_an_unknown_decoder_is_reported(tmp_path):
    reg = Registry(builtin=False, user_dir=_folder(tmp_path, "no-such-decoder"))
    assert reg.ids() == [] and any("unknown decoder 'no-such-decoder'" in p for p in reg.problems)
    with pytest.raises(UnknownDecoder, match="suim"):
        get_decoder("no-such-decoder")


def test_the_systems_register_their_decoders():
    assert {"suim", "ddd"} <= set(decoders())
    with pytest.raises(ValueError, match="twice"):
        register_decoder(Decoder("suim", _dark_boxes))
    reg = Registry(intra_op_threads=1)
    assert reg.card("ddd").decoder == "ddd"
    assert {c.decoder for c in reg.cards("segment") if c.kind == "onnx"} == {"suim"}
