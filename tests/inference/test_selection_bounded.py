"""Backend selection never blocks and never explodes: bounded memory, candidates released, measured
at the network size, and run in the background while onnxruntime fp32 answers."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from app.inference import backends as bk
from app.inference import selection as sl
from app.inference.card import ModelCard
from app.inference.onnx_model import OnnxModel
from app.inference.registry import SHIPPED_MODELS_DIR

sys.path.insert(0, str(Path(__file__).parent))
from test_backends import card, conv_net

ROOT = Path(__file__).resolve().parents[2]
PROBE = Path(__file__).with_name("selection_probe.py")


@pytest.mark.skipif(not (SHIPPED_MODELS_DIR / "funie-gan").is_dir(), reason="funie-gan not shipped")
def test_selection_of_a_shipped_model_is_bounded_and_frees_its_sessions():
    out = subprocess.run(
        [sys.executable, str(PROBE), "funie-gan"], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["peak_mb"] <= 1500, res
    # the reference and at least one candidate, unless a loaded machine made the deadline skip the candidates
    assert res["sessions_created"] >= 2 or any(r["skipped"] for r in res["rows"]), res
    assert res["sessions_alive"] == 0, res  # every candidate session released once measured
    assert res["size"] == [256, 256]
    ref = next(r for r in res["rows"] if (r["backend"], r["precision"]) == ("onnxruntime", "fp32"))
    assert ref["ok"] and ref["ms"] > 0


def test_any_size_models_are_measured_on_a_small_tile_not_a_frame():
    sr8 = ModelCard(
        id="sr8",
        name="sr8",
        task="superres",
        kind="onnx",
        scale=8,
        inputs=[{"value_range": (0, 1), "resize": "none"}],
        outputs=[{"name": "sr", "kind": "image", "value_range": (0, 1)}],
    )
    assert sl.model_size(sr8) == (48, 48)  # a 384² output
    scored = ModelCard(
        id="q",
        name="q",
        task="quality",
        kind="onnx",
        inputs=[{"resize": "none"}],
        outputs=[{"name": "score", "kind": "scalar"}],
    )
    assert sl.model_size(scored) == sl.DEFAULT_SIZE


class SlowBackend:
    """A candidate that takes `delay` s to compile (stands in for a long quantisation)."""

    name, precision = "slow", "fp32"

    def __init__(self, delay: float, gate: threading.Event) -> None:
        self.delay, self.gate = delay, gate

    def available(self) -> bool:
        return True

    def version(self) -> str:
        return "1"

    def compile(self, path, threads, calibration=None, cache_dir=None, tag=""):
        self.gate.wait(self.delay)
        return bk.make("onnxruntime", "fp32").compile(path, threads)


def test_first_request_does_not_wait_for_the_selection(tmp_path):
    path = conv_net(tmp_path / "m" / "tiny.onnx")
    gate = threading.Event()
    selector = sl.Selector(
        data_dir=tmp_path / "engine",
        n_calib=2,
        n_eval=1,
        warmup=1,
        repeats=2,
        background=True,
        extra_backends=[SlowBackend(30.0, gate)],
    )
    model = OnnxModel(card(), path, 1, selector=selector)
    assert selector.selection_state("tiny") is None
    img = (np.random.default_rng(0).random((32, 32, 3)) * 255).astype(np.uint8)
    out = model.predict(img)["enhanced"]  # answered by the interim onnxruntime fp32 runner
    assert out.shape == (32, 32, 3)
    assert model.runtime()["selected_by"] == "interim"
    assert selector.selection_state("tiny") in ("pending", "measuring")
    gate.set()  # let the slow candidate finish
    assert selector.wait("tiny", 60) == "done"
    rt = model.runtime()
    assert rt["selected_by"] in ("auto", "default") and rt["backend"] in ("onnxruntime", "slow")
    assert {r["backend"] for r in selector.cached("tiny")["table"]} >= {"onnxruntime", "slow"}
    # a second model object finds the cached choice at once
    again = OnnxModel(card(), path, 1, selector=selector)
    again.predict(img)
    assert again.runtime()["selected_by"] in ("auto", "default")


def test_registry_reports_selection_state(tmp_path):
    from app.inference.registry import Registry, UnknownModel

    path = conv_net(tmp_path / "user" / "tiny" / "tiny.onnx")
    (path.parent / "card.json").write_text(json.dumps(card().model_dump(mode="json", exclude={"weights"})))
    selector = sl.Selector(data_dir=tmp_path / "engine", n_calib=2, n_eval=1, warmup=1, repeats=2, background=True)
    reg = Registry(1, tmp_path / "user", builtin=False, selector=selector)
    assert reg.selection_state("tiny") is None
    assert reg.prepare(["tiny"]) == ["tiny"]
    assert reg.selection_state("tiny") in ("pending", "measuring", "done")
    assert selector.wait("tiny", 60) == "done"
    with pytest.raises(UnknownModel):
        reg.selection_state("nope")


def test_least_recently_used_sessions_are_closed_over_the_budget(tmp_path):
    from app.inference.registry import Registry

    user = tmp_path / "user"
    for name in ("a", "b"):
        p = conv_net(user / name / f"{name}.onnx", seed=1)
        (p.parent / "card.json").write_text(json.dumps(card(name).model_dump(mode="json", exclude={"weights"})))
    selector = sl.Selector(data_dir=tmp_path / "engine", backend="onnxruntime:fp32")
    reg = Registry(1, user, builtin=False, selector=selector, memory_budget_mb=0.001)
    img = (np.random.default_rng(0).random((32, 32, 3)) * 255).astype(np.uint8)
    a = reg.get("a")
    first = a.predict(img)["enhanced"]
    assert a.loaded
    reg.get("b").predict(img)
    assert not a.loaded and reg.get("b").loaded and reg.evictions >= 1  # a was least recently used
    assert np.array_equal(reg.get("a").predict(img)["enhanced"], first)  # reloads on next use


def test_pending_selections_can_be_cancelled_while_one_measures(tmp_path):
    gate = threading.Event()
    selector = sl.Selector(
        data_dir=tmp_path / "engine",
        n_calib=2,
        n_eval=1,
        warmup=1,
        repeats=2,
        background=True,
        extra_backends=[SlowBackend(30.0, gate)],
    )
    a = OnnxModel(card("a"), conv_net(tmp_path / "a.onnx", seed=1), 1, selector=selector)
    b = OnnxModel(card("b"), conv_net(tmp_path / "b.onnx", seed=2), 1, selector=selector)
    a.runner()
    t_end = time.monotonic() + 30
    while selector.selection_state("a") != "measuring" and time.monotonic() < t_end:
        time.sleep(0.02)
    b.runner()
    assert (selector.selection_state("a"), selector.selection_state("b")) == ("measuring", "pending")
    assert selector.cancel_pending() == ["b"]
    assert selector.selection_state("b") is None  # never measured: asked again on its next first use
    gate.set()
    assert selector.wait("a", 60) == "done"  # the one measuring finishes and is handed over
    assert a.runtime()["selected_by"] in ("auto", "default")
    assert b.runtime()["selected_by"] == "interim" and selector.cached("b") is None
    img = (np.random.default_rng(0).random((32, 32, 3)) * 255).astype(np.uint8)
    assert b.predict(img)["enhanced"].shape == (32, 32, 3)  # still answers on onnxruntime fp32
