"""Every model shipped in app/models/ runs through the registry on an odd-sized image (no torch)."""

import json
from pathlib import Path

import numpy as np
import pytest

MODELS = Path(__file__).resolve().parents[1] / "app" / "models"
CARDS = sorted(MODELS.glob("*/card.json"))


def test_shipped_cards_are_well_formed():
    for p in CARDS:
        card = json.loads(p.read_text())
        assert card["id"] == p.parent.name
        assert card["license"] in ("MIT", "Apache-2.0")
        if card["license"] != "MIT":  # a model derived from third-party weights ships their licence text
            assert (p.parent / "LICENSE").is_file()
        assert card["weights"]["sha256"] and (p.parent / card["weights"]["file"]).is_file()
        assert (p.parent / card["weights"]["file"]).stat().st_size <= 31 * 2**20


@pytest.mark.parametrize("card_path", CARDS, ids=[p.parent.name for p in CARDS])
def test_shipped_model_runs_on_odd_size(card_path):
    from app.inference.registry import Registry

    card = json.loads(card_path.read_text())
    reg = Registry(intra_op_threads=1)
    model = reg.get(card["id"])
    img = np.random.default_rng(0).integers(0, 256, (73, 97, 3), dtype=np.uint8)
    out = model.predict(img)
    names = {o["name"] for o in card["outputs"]}
    assert set(out) == names
    scale = int(card.get("scale", 1) or 1)
    expected = {
        "enhance": {"enhanced": (73, 97, 3)},
        "superres": {"sr": (73 * scale, 97 * scale, 3)},
        "sesr": {"enhanced_lr": (73, 97, 3), "sesr": (73 * scale, 97 * scale, 3), "saliency": (73, 97)},
        "saliency": {"saliency": (73, 97)},
        "segment": {"mask": (73, 97, 3)},
        "quality": {},
        "detect": {},
    }
    if card["task"] == "quality":
        assert 0.0 <= float(out["quality"]) <= 1.0
    if card["task"] == "detect":  # decoded boxes in the REST / CLI format, inside the image
        assert isinstance(out["boxes"], list)
        for b in model.predict(img, score_threshold=0.0)["boxes"]:
            x, y, w, h = b["box"]
            assert set(b) == {"label", "score", "box"} and w > 0 and h > 0 and x + w <= 98 and y + h <= 74
    if card["task"] == "segment":
        assert out["mask"].dtype == np.uint8 and sum(c["share"] for c in out["classes"]) == pytest.approx(1, abs=1e-4)
    for name, shape in expected[card["task"]].items():
        assert out[name].shape == shape, name
    for name in names & {"enhanced", "sr", "sesr", "enhanced_lr"} | (
        {"saliency"} if card["task"] == "saliency" else set()
    ):
        assert out[name].dtype == np.uint8


# the model ids of the restoration issue's contract: each must be installed with its output names
RESTORATION_CONTRACT = {
    "funie-gan": ("enhance", {"enhanced"}),
    "funie-gan-up": ("enhance", {"enhanced"}),
    "deep-sesr-2x": ("sesr", {"enhanced_lr", "sesr", "saliency"}),
    "deep-sesr-3x": ("sesr", {"enhanced_lr", "sesr", "saliency"}),
    "deep-sesr-4x": ("sesr", {"enhanced_lr", "sesr", "saliency"}),
    "srdrm-2x": ("superres", {"sr"}),
    "srdrm-4x": ("superres", {"sr"}),
    "srdrm-8x": ("superres", {"sr"}),
    "srdrm-gan-2x": ("superres", {"sr"}),
    "srdrm-gan-4x": ("superres", {"sr"}),
}


@pytest.mark.parametrize("model_id", sorted(RESTORATION_CONTRACT))
def test_restoration_contract_ids_are_shipped_with_their_outputs(model_id):
    card = json.loads((MODELS / model_id / "card.json").read_text())
    task, names = RESTORATION_CONTRACT[model_id]
    assert card["task"] == task
    assert {o["name"] for o in card["outputs"]} == names
    if task != "enhance":
        assert card["scale"] == int(model_id.rsplit("-", 1)[1][:-1])
    m = card["metrics"]["ours"]  # measured on the real-dev evaluation split, recorded in the card
    assert m["n"] > 0 and m["psnr"] > 0 and 0 < m["ssim"] <= 1
