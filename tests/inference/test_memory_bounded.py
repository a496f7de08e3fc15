"""Steady-state memory of any-size models: bounded per request, flat over repeated requests.

Each case runs in a fresh subprocess (`memory_probe.py`) so RSS is this model's alone. The bound
comes from fixed input tiles (`onnx_model.bounded_tile`) and onnxruntime sessions without a growing
arena for dynamic shapes (`backends.ort.OrtRunner`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.inference.registry import SHIPPED_MODELS_DIR

PROBE = Path(__file__).with_name("memory_probe.py")
ROOT = Path(__file__).resolve().parents[2]


def sr_net(path: Path, scale: int = 2) -> Path:
    """A cheap SR graph with dynamic H, W: 1×1 conv 3→32, ReLU, 1×1 conv 32→3·s², DepthToSpace(s).
    Un-tiled, a 1920×1080 frame needs ≈ 0.27 GB per 32-channel activation."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(0)
    c = 3 * scale * scale
    inits = [
        numpy_helper.from_array(rng.normal(0, 0.3, (32, 3, 1, 1)).astype(np.float32), "w1"),
        numpy_helper.from_array(np.zeros(32, np.float32), "b1"),
        numpy_helper.from_array(rng.normal(0, 0.05, (c, 32, 1, 1)).astype(np.float32), "w2"),
        numpy_helper.from_array(np.full(c, 0.5, np.float32), "b2"),
    ]
    nodes = [
        helper.make_node("Conv", ["image", "w1", "b1"], ["c1"], kernel_shape=[1, 1]),
        helper.make_node("Relu", ["c1"], ["r1"]),
        helper.make_node("Conv", ["r1", "w2", "b2"], ["c2"], kernel_shape=[1, 1]),
        helper.make_node("DepthToSpace", ["c2"], ["sr"], blocksize=scale, mode="DCR"),
    ]
    graph = helper.make_graph(
        nodes,
        "sr",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "h", "w"])],
        [helper.make_tensor_value_info("sr", TensorProto.FLOAT, [1, 3, "H", "W"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path


def probe(target: str, w: int, h: int, n: int, timeout: float = 600) -> dict:
    out = subprocess.run(
        [sys.executable, str(PROBE), target, str(w), str(h), str(n)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_sr_on_1080p_is_bounded_and_flat_over_twenty_requests(tmp_path):
    res = probe(str(sr_net(tmp_path / "sr2.onnx")), 1920, 1080, 21)
    assert res["shape"] == [2160, 3840, 3]
    first, rest = res["after_mb"][0], res["after_mb"][1:]
    assert res["peak_mb"] - res["base_mb"] <= 1500, res
    assert max(rest) - first <= 200, res  # twenty more requests do not grow it


@pytest.mark.skipif(not (SHIPPED_MODELS_DIR / "srdrm-2x").is_dir(), reason="srdrm-2x not shipped")
def test_shipped_sr_model_memory_is_bounded():
    res = probe("srdrm-2x", 640, 480, 2)
    assert res["shape"] == [960, 1280, 3]
    assert res["peak_mb"] - res["base_mb"] <= 1500, res
    assert max(res["after_mb"][1:]) - res["after_mb"][0] <= 200, res


#: the shipped SR / SESR models, largest scale of each family first (issue 19 acceptance)
SR_MODELS = (
    "srdrm-4x",
    "srdrm-8x",
    "srdrm-gan-4x",
    "deep-sesr-4x",
    "srdrm-2x",
    "srdrm-gan-2x",
    "deep-sesr-2x",
    "deep-sesr-3x",
)
#: requests per model on the 1080p frame (the issue says twenty; 1 + 2 show any growth)
REQUESTS_1080P = int(os.environ.get("SEASCOPE_MEMORY_REQUESTS", "3"))


@pytest.mark.skipif(
    os.environ.get("SEASCOPE_MEMORY_1080P", "") in ("", "0"),
    reason="minutes per model on 2 cores: SEASCOPE_MEMORY_1080P=1 runs it (the suite enforces the "
    "bound with the any-size SR graph on 1080p above and srdrm-2x on 640x480)",
)
@pytest.mark.parametrize("model", SR_MODELS)
def test_shipped_sr_models_on_a_1080p_frame_are_bounded_and_flat(model):
    """Issue 19 acceptance, on the shipped weights: a 1920×1080 frame raises RSS by ≤ 1.5 GB at peak
    (session build and first run included) and repeated requests do not grow it (± 200 MB). Opt-in:
    srdrm-2x, the cheapest, took 7 min 15 s for two requests on 2 loaded cores (peak +224 MB, +7 MB
    over the second request); srdrm-4x did not finish three in 10 min."""
    if not (SHIPPED_MODELS_DIR / model).is_dir():
        pytest.skip(f"{model} not shipped")
    scale = int(json.loads((SHIPPED_MODELS_DIR / model / "card.json").read_text())["scale"])
    res = probe(model, 1920, 1080, max(2, REQUESTS_1080P), timeout=3600)
    out = "sesr" if model.startswith("deep-sesr") else "sr"
    assert res["shapes"][out] == [1080 * scale, 1920 * scale, 3], res
    assert res["peak_mb"] - res["base_mb"] <= 1500, res
    assert max(res["after_mb"][1:]) - res["after_mb"][0] <= 200, res


def test_tiled_sr_matches_a_whole_frame_run(tmp_path):
    """The bounded tiles (cut in the middle of each overlap) reproduce the whole-frame output."""
    from app.inference import preprocess as pp
    from app.inference.card import ModelCard
    from app.inference.onnx_model import OnnxModel, bounded_tile

    card = ModelCard(
        id="sr4",
        name="sr4",
        task="superres",
        kind="onnx",
        scale=4,
        inputs=[{"value_range": (0, 1), "resize": "none"}],
        outputs=[{"name": "sr", "kind": "image", "value_range": (0, 1)}],
    )
    assert bounded_tile(card) == 192
    from app.inference.selection import Selector

    m = OnnxModel(
        card,
        sr_net(tmp_path / "sr4.onnx", 4),
        1,
        selector=Selector(data_dir=tmp_path / "e", backend="onnxruntime:fp32"),
    )
    img = (np.random.default_rng(1).random((250, 410, 3)) * 255).astype(np.uint8)
    tiled = m.predict(img)["sr"]
    whole = pp.from_tensor(m.run_tensor(pp.to_tensor(img))[0][0], (0, 1))
    assert tiled.shape == (1000, 1640, 3)
    assert np.array_equal(tiled, whole)
