"""The shipped SVAM-Net / SVAM-Net Light ONNX models through the registry, and `bench attention`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

MODELS = Path(__file__).resolve().parents[2] / "app" / "models"
IDS = ("svam-net", "svam-net-light")


def _need(mid: str) -> None:
    if not (MODELS / mid / "card.json").is_file():
        pytest.skip(f"{mid} is not shipped")


@pytest.fixture(scope="module")
def reg(tmp_path_factory):
    """onnxruntime fp32 pinned: the engine's backend measurement is not what these tests check."""
    from app.inference.registry import Registry
    from app.inference.selection import Selector

    pins = {m: "onnxruntime:fp32" for m in (*IDS, "funie-gan")}
    return Registry(intra_op_threads=1, selector=Selector(tmp_path_factory.mktemp("engine"), pins=pins))


@pytest.mark.parametrize("mid", IDS)
def test_saliency_is_8bit_at_input_size(reg, mid):
    _need(mid)
    card = json.loads((MODELS / mid / "card.json").read_text())
    assert card["task"] == "saliency" and card["license"] == "MIT"
    assert card["outputs"][0]["name"] == "saliency" and card["inputs"][0]["resize"] == "resize"
    assert (MODELS / mid / card["weights"]["file"]).stat().st_size <= 10 * 2**20
    m = reg.get(mid)
    rng = np.random.default_rng(0)
    for h, w in ((73, 97), (240, 320)):
        s = m.predict(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))["saliency"]
        assert s.shape == (h, w) and s.dtype == np.uint8


def test_network_tensor_contract(reg):
    """The bare graph: 1×3×S×S in [-1, 1] → 1×1×S×S in [0, 1]."""
    _need("svam-net-light")
    card = reg.card("svam-net-light")
    size = card.inputs[0].network_size
    m = reg.get("svam-net-light")
    x = np.random.default_rng(1).uniform(-1, 1, (1, 3, size[1], size[0])).astype(np.float32)
    a = m.run_tensor(x)[0]
    assert a.shape == (1, 1, size[1], size[0]) and float(a.min()) >= 0.0
    # normalised by the per-image maximum (authors' inference), or all zero when nothing reaches 0.2
    assert float(a.max()) == pytest.approx(1.0, abs=1e-5) or float(a.max()) == 0.0


def test_bench_attention_runs_quickly(reg):
    for mid in ("svam-net-light", "funie-gan"):
        _need(mid)
    from app.bench.attention import roi_psnr, run_bench

    res = run_bench(frames=1, repeats=1, sizes=((640, 480),), include_real=False, registry=reg)
    assert res["status"] == "ok"
    s = res["summary"]["640x480"]
    assert s["n"] >= 1 and s["full_ms"] > 0 and s["roi_ms"] > 0
    assert res["svam_speed"]["svam-net-light"]["status"] == "ok"
    a = np.zeros((10, 10, 3), np.uint8)
    assert roi_psnr(a, a, [[0, 0, 5, 5]]) == 99.0 and roi_psnr(a, a, []) is None
