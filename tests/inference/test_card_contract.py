"""The card is the contract: declared keys only (extra="forbid"), every shipped card validates, and a
card serialises as written (unset optional keys are left out)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pydantic import ValidationError

from app.inference.card import ModelCard, OutputSpec, TensorSpec
from app.inference.registry import SHIPPED_MODELS_DIR, Registry

CARDS = sorted(SHIPPED_MODELS_DIR.glob("*/card.json"))


def test_every_model_folder_has_a_card():
    folders = sorted(p for p in SHIPPED_MODELS_DIR.iterdir() if p.is_dir() and (p / "model.onnx").is_file())
    # a card that runs another model's weights file (weights_from) has no file of its own
    sharing = [p.parent for p in CARDS if json.loads(p.read_text(encoding="utf-8")).get("weights_from")]
    assert folders and [p.parent for p in CARDS] == sorted(folders + sharing)
    assert not set(sharing) & set(folders)


@pytest.mark.parametrize("path", CARDS, ids=lambda p: p.parent.name)
def test_shipped_card_validates_and_round_trips(path: Path):
    raw = json.loads(path.read_text(encoding="utf-8"))
    card = ModelCard.model_validate({**raw, "kind": raw.get("kind", "onnx")})
    dumped = card.model_dump(mode="json")
    assert set(raw) <= set(dumped)  # nothing the file says is lost
    for key in set(dumped) - set(raw):  # what the dump adds are the schema's defaults, never None optionals
        assert key in ModelCard.model_fields and key not in ModelCard.OMIT_IF_NONE
    for spec_raw, spec in zip(raw["outputs"], dumped["outputs"]):
        assert set(spec) - set(spec_raw) <= set(OutputSpec.model_fields) - OutputSpec.OMIT_IF_NONE


def test_the_registry_loads_every_shipped_card():
    reg = Registry(intra_op_threads=1)
    assert reg.problems == []
    assert {p.parent.name for p in CARDS} <= set(reg.ids())


@pytest.mark.parametrize(
    "schema,payload",
    [
        (ModelCard, {"id": "x", "name": "x", "task": "enhance", "outputs": [], "scael": 2}),
        (OutputSpec, {"name": "y", "kind": "image", "onnx_ouput": 1}),
        (TensorSpec, {"network_sise": [32, 32]}),
    ],
)
def test_unknown_keys_are_refused(schema, payload):
    with pytest.raises(ValidationError, match="Extra inputs are not permitted"):
        schema.model_validate(payload)


def test_behaviour_keys_are_typed():
    card = ModelCard(
        id="x",
        name="x",
        task="superres",
        outputs=[OutputSpec(name="sr", kind="image", onnx_output=1)],
        scale=4,
        tile_overlap=8,
        operating_threshold={"youden_j_real_dev_euvp": 0.3},
    )
    assert card.scale == 4 and card.outputs[0].onnx_index(0) == 1
    assert OutputSpec(name="m", kind="mask").onnx_index(2) == 2
    with pytest.raises(ValidationError):
        ModelCard(id="x", name="x", task="superres", outputs=[], scale=0)
    with pytest.raises(ValidationError):
        OutputSpec(name="m", kind="mask", post="softmax")


def test_a_misspelt_user_card_is_reported_not_silently_accepted(tmp_path):
    from onnx_fixtures import invert_upsample_model, write_card

    folder = tmp_path / "m"
    folder.mkdir()
    invert_upsample_model(folder / "model.onnx")
    card = json.loads(write_card(folder, "typo-model", "model.onnx").read_text())
    (folder / "card.json").write_text(json.dumps({**card, "tile_overlp": 8}))
    reg = Registry(intra_op_threads=1, user_dir=tmp_path, builtin=False)
    assert "typo-model" not in reg and any("tile_overlp" in p for p in reg.problems)
