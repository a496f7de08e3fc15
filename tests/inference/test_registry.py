"""Registry: built-in cards complete, user models appear from a folder, sha256 checked, tiling exact."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import underwater_image
from onnx_fixtures import invert_upsample_model, reference, write_card

from app.inference.card import TASKS
from app.inference.registry import ModelLoadError, Registry, UnknownModel

REQUIRED = (
    "id",
    "name",
    "task",
    "version",
    "license",
    "outputs",
    "architecture",
    "parameters",
    "inputs",
    "training",
    "metrics",
    "references",
)


def test_builtin_cards_complete():
    reg = Registry(builtin=True)
    cards = reg.cards()
    enhancers = [c for c in cards if c.task == "enhance"]
    assert len(enhancers) >= 5
    for c in cards:
        d = c.model_dump(mode="json")
        for key in REQUIRED:
            assert key in d, (c.id, key)
        assert c.task in TASKS
        assert c.outputs and all(o.name for o in c.outputs)
        assert c.license and c.references, c.id
    assert {"gw-clahe", "rghs", "ucm", "ms-fusion", "ms-retinex"} <= {c.id for c in enhancers}


def test_unknown_model_lists_known():
    reg = Registry()
    with pytest.raises(UnknownModel) as e:
        reg.get("nope")
    assert "rghs" in str(e.value)


def test_user_model_folder_appears_and_runs_tiled(tmp_path):
    folder = tmp_path / "models" / "inv"
    invert_upsample_model(folder / "inv.onnx", size=32, scale=2)
    write_card(folder, "inv-up", "inv.onnx", size=32, scale=2, resize="tile")
    reg = Registry(builtin=False, user_dir=tmp_path / "models")
    assert reg.ids() == ["inv-up"]
    card = reg.card("inv-up")
    assert card.source == "user" and card.weights is not None and len(card.weights.sha256) == 64
    assert not reg.is_loaded("inv-up")
    img = underwater_image(70, 50)  # not a multiple of the 32 px tile: overlap + padding paths
    out = reg.get("inv-up").predict(img)["sr"]
    assert reg.is_loaded("inv-up")
    assert out.shape == (100, 140, 3)  # exactly scale × input
    np.testing.assert_allclose(out.astype(int), reference(img).astype(int), atol=1)


def test_small_input_padded_to_tile(tmp_path):
    folder = tmp_path / "m" / "inv"
    invert_upsample_model(folder / "inv.onnx", size=32)
    write_card(folder, "inv-up", "inv.onnx")
    reg = Registry(builtin=False, user_dir=tmp_path / "m")
    img = underwater_image(9, 7)
    out = reg.get("inv-up").predict(img)["sr"]
    assert out.shape == (14, 18, 3)
    np.testing.assert_allclose(out.astype(int), reference(img).astype(int), atol=1)


@pytest.mark.parametrize("mode", ["resize", "letterbox"])
def test_resize_modes_keep_input_geometry(tmp_path, mode):
    folder = tmp_path / "m" / "inv"
    invert_upsample_model(folder / "inv.onnx", size=32)
    write_card(folder, "inv-up", "inv.onnx", resize=mode)
    reg = Registry(builtin=False, user_dir=tmp_path / "m")
    img = np.full((40, 60, 3), 100, np.uint8)
    out = reg.get("inv-up").predict(img)["sr"]
    assert out.shape == (80, 120, 3)
    assert abs(int(np.median(out)) - 155) <= 1


def test_sha_mismatch_refuses_to_load(tmp_path):
    folder = tmp_path / "m" / "inv"
    invert_upsample_model(folder / "inv.onnx")
    write_card(folder, "inv-up", "inv.onnx", sha256="0" * 64)
    reg = Registry(builtin=False, user_dir=tmp_path / "m")
    with pytest.raises(ModelLoadError, match="sha256"):
        reg.get("inv-up")


def test_broken_card_is_skipped_with_reason(tmp_path):
    bad = tmp_path / "m" / "bad"
    bad.mkdir(parents=True)
    (bad / "card.json").write_text('{"id": "bad", "task": "not-a-task", "name": "x", "outputs": []}')
    reg = Registry(builtin=False, user_dir=tmp_path / "m")
    assert reg.ids() == []
    assert reg.problems and "bad" in reg.problems[0]


def test_user_model_cannot_shadow_builtin(tmp_path):
    folder = tmp_path / "m" / "x"
    invert_upsample_model(folder / "inv.onnx")
    write_card(folder, "rghs", "inv.onnx")
    reg = Registry(builtin=True, user_dir=tmp_path / "m")
    assert reg.card("rghs").kind == "classical"
    assert any("already registered" in p for p in reg.problems)
