"""Backends and per-model selection: fallback without OpenVINO, cache invalidation by sha256, fidelity
floors enforced, cross-backend agreement, pins, the shared thread budget, `/v1/models` runtime."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from conftest import underwater_image
from onnx_fixtures import save_graph

from app.inference import backends as bk
from app.inference import selection as sl
from app.inference.backends import openvino as ovb
from app.inference.backends.base import BudgetedRunner, MissingBackend, ThreadBudget, UnknownBackend
from app.inference.card import ModelCard
from app.inference.onnx_model import OnnxModel

HAVE_OV = ovb.installed() and bool(ovb.capabilities())
SIZE = 32


def conv_net(path, seed: int = 0, size: int = SIZE):
    """conv3x3(3→8) → relu → conv3x3(8→3) → sigmoid: a small image-to-image net, fixed input size."""
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(seed)
    w1 = rng.normal(0, 0.3, (8, 3, 3, 3)).astype(np.float32)
    w2 = rng.normal(0, 0.3, (3, 8, 3, 3)).astype(np.float32)
    inits = [
        numpy_helper.from_array(w1, "w1"),
        numpy_helper.from_array(np.zeros(8, np.float32), "b1"),
        numpy_helper.from_array(w2, "w2"),
        numpy_helper.from_array(np.zeros(3, np.float32), "b2"),
    ]
    nodes = [
        helper.make_node("Conv", ["image", "w1", "b1"], ["c1"], kernel_shape=[3, 3], pads=[1, 1, 1, 1]),
        helper.make_node("Relu", ["c1"], ["r1"]),
        helper.make_node("Conv", ["r1", "w2", "b2"], ["c2"], kernel_shape=[3, 3], pads=[1, 1, 1, 1]),
        helper.make_node("Sigmoid", ["c2"], ["out"]),
    ]
    graph = helper.make_graph(
        nodes,
        "tiny_conv",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 3, size, size])],
        inits,
    )
    return save_graph(graph, path)


def card(model_id: str = "tiny", **extra) -> ModelCard:
    return ModelCard(
        id=model_id,
        name="tiny conv",
        task="enhance",
        kind="onnx",
        inputs=[{"value_range": (0, 1), "network_size": (SIZE, SIZE), "resize": "tile"}],
        outputs=[{"name": "enhanced", "kind": "image", "value_range": (0, 1)}],
        **extra,
    )


def selector(tmp_path, **kw) -> sl.Selector:
    kw.setdefault("repeats", 3)
    return sl.Selector(data_dir=tmp_path / "engine", n_calib=4, n_eval=2, warmup=1, **kw)


class NoisyBackend:
    """A fake "int8" backend: the fp32 result plus noise of a given size (a corrupted quantisation)."""

    def __init__(self, sigma: float, name: str = "fake", precision: str = "int8") -> None:
        self.sigma, self.name, self.precision = sigma, name, precision

    def available(self) -> bool:
        return True

    def version(self) -> str:
        return f"noise{self.sigma}"

    def compile(self, path, threads, calibration=None, cache_dir=None, tag=""):
        inner = bk.make("onnxruntime", "fp32").compile(path, threads)
        rng = np.random.default_rng(1)
        sigma = self.sigma

        class Runner:
            def run(self, x):
                return [o + rng.normal(0, sigma, o.shape).astype(np.float32) for o in inner.run(x)]

        return Runner()


@pytest.fixture()
def model_path(tmp_path):
    return conv_net(tmp_path / "m" / "tiny.onnx")


@pytest.fixture()
def no_openvino(monkeypatch):
    monkeypatch.setattr(ovb, "installed", lambda: False)
    monkeypatch.setattr(ovb.OpenVinoBackend, "available", lambda self: False)


# -- fallback / pins ---------------------------------------------------------------------------
def test_selection_falls_back_without_openvino(tmp_path, model_path, no_openvino):
    assert all(b.name != "openvino" for b in bk.candidates())
    sel = selector(tmp_path).select(card(), model_path, threads=1)
    assert sel.backend == "onnxruntime" and sel.selected_by == "auto"
    assert {r["backend"] for r in sel.table} == {"onnxruntime"}
    model = OnnxModel(card(), model_path, 1, selector=selector(tmp_path))
    out = model.predict(underwater_image(40, 30))["enhanced"]
    assert out.shape == (30, 40, 3) and model.backend == "onnxruntime"


def test_pinned_openvino_missing_names_the_extra(tmp_path, model_path, no_openvino):
    s = selector(tmp_path, pins={"tiny": "openvino:bf16"})
    with pytest.raises(MissingBackend, match=r"seascope\[openvino\]"):
        s.resolve(card(), model_path, 1)
    with pytest.raises(MissingBackend, match=r"seascope\[openvino\]"):
        selector(tmp_path, backend="openvino").select(card(), model_path, 1)


def test_unknown_pinned_backend_is_a_clear_error(tmp_path, model_path):
    with pytest.raises(UnknownBackend, match="unknown backend 'tensorflow'.*onnxruntime.*openvino"):
        selector(tmp_path, pins={"tiny": "tensorflow"}).select(card(), model_path, 1)
    with pytest.raises(UnknownBackend, match="no precision 'bf16'"):
        selector(tmp_path, pins={"tiny": "onnxruntime:bf16"}).select(card(), model_path, 1)
    with pytest.raises(UnknownBackend):
        sl.Selector(data_dir=tmp_path, backend="tflite")


def test_pin_with_precision_is_used_without_measuring(tmp_path, model_path):
    s = selector(tmp_path, pins={"tiny": "onnxruntime:int8"})
    model = OnnxModel(card(), model_path, 1, selector=s)
    assert model.runtime() is None and not model.loaded
    model.predict(underwater_image(32, 32))
    assert (model.backend, model.precision) == ("onnxruntime", "int8")
    rt = model.runtime()
    assert rt["selected_by"] == "pin" and rt["backend"] == "onnxruntime" and rt["precision"] == "int8"
    assert not s.cache_path.exists()  # a full pin measures nothing


def test_global_backend_restricts_the_choice(tmp_path, model_path):
    sel = selector(tmp_path, backend="onnxruntime").select(card(), model_path, 1)
    assert sel.selected_by == "pin" and {r["backend"] for r in sel.table} <= {"onnxruntime"}


# -- cache -------------------------------------------------------------------------------------
def test_cached_choice_invalidated_when_model_sha_changes(tmp_path, model_path):
    s = selector(tmp_path)
    first = s.select(card(), model_path, 1)
    assert not first.cached and s.cache_path.is_file()
    stored = json.loads(s.cache_path.read_text())["models"]["tiny"]
    assert stored["sha256"] == sl.file_sha256(model_path)
    again = s.select(card(), model_path, 1)
    assert again.cached and again.spec == first.spec
    conv_net(model_path, seed=7)  # new weights, same path
    third = s.select(card(), model_path, 1)
    assert not third.cached and third.sha256 != first.sha256
    assert json.loads(s.cache_path.read_text())["models"]["tiny"]["sha256"] == third.sha256
    assert s.select(card(), model_path, 1).cached
    # a different thread count (or CPU / backend versions) is a different key as well
    assert not s.select(card(), model_path, 2).cached


# -- fidelity floors ---------------------------------------------------------------------------
def test_noisy_int8_is_rejected_and_small_noise_accepted(tmp_path, model_path):
    bad, good = NoisyBackend(0.05, "fake-bad"), NoisyBackend(1e-5, "fake-good", "fp32")
    s = selector(tmp_path, extra_backends=[bad, good])
    sel = s.select(card(), model_path, 1)
    rows = {r["backend"]: r for r in sel.table}
    assert rows["fake-bad"]["ok"] is False
    assert rows["fake-bad"]["fidelity"]["outputs"]["enhanced"]["psnr_db"] < 45
    assert rows["fake-good"]["ok"] is True
    assert sel.backend != "fake-bad"
    # a stricter floor on the card rejects even the small noise
    strict = selector(tmp_path / "strict", extra_backends=[good]).select(card(fidelity_floor_db=200), model_path, 1)
    assert {r["backend"]: r["ok"] for r in strict.table}["fake-good"] is False


def test_choose_prefers_fastest_passing_row():
    rows = [
        {"backend": "onnxruntime", "precision": "fp32", "ms": 10.0, "ok": True},
        {"backend": "openvino", "precision": "int8", "ms": 2.0, "ok": False},
        {"backend": "openvino", "precision": "bf16", "ms": 4.0, "ok": True},
        {"backend": "x", "precision": "int8", "ms": 3.9, "ok": True},
    ]
    assert sl.Selector.choose(rows)["precision"] == "bf16"  # int8 within 5 %: higher precision wins
    rows[3]["ms"] = 3.0
    assert sl.Selector.choose(rows)["backend"] == "x"
    assert sl.Selector.choose([{"backend": "a", "precision": "fp32", "ok": False, "ms": 1}]) is None


def test_fidelity_maps_and_masks():
    c = ModelCard(
        id="m",
        name="m",
        task="saliency",
        kind="onnx",
        outputs=[{"name": "sal", "kind": "score_map"}, {"name": "seg", "kind": "mask", "post": "argmax"}],
    )
    rng = np.random.default_rng(0)
    sal = rng.random((1, 1, 8, 8)).astype(np.float32)
    seg = rng.normal(size=(1, 4, 8, 8)).astype(np.float32)
    ok = sl.fidelity(c, [[sal, seg]], [[sal + 0.01, seg]])
    assert ok["ok"] and ok["outputs"]["sal"]["max_abs_diff"] == pytest.approx(0.01, abs=1e-4)
    flipped = seg.copy()
    flipped[0, :, 0, 0] = -flipped[0, :, 0, 0]
    bad = sl.fidelity(c, [[sal, seg]], [[sal + 0.05, flipped]])
    assert not bad["outputs"]["sal"]["ok"] and not bad["outputs"]["seg"]["ok"]


def test_calibration_images_have_model_size():
    imgs = sl.calibration_images((48, 40), 6)
    assert len(imgs) == 6 and all(i.shape == (40, 48, 3) and i.dtype == np.uint8 for i in imgs)
    assert len({i.tobytes() for i in imgs}) == 6


# -- cross-backend agreement -------------------------------------------------------------------
@pytest.mark.skipif(not HAVE_OV, reason="openvino not installed")
def test_backends_agree_within_floor(tmp_path, model_path):
    tensors = sl.to_tensors(card(), sl.calibration_images((SIZE, SIZE), 4))
    ref = bk.make("onnxruntime", "fp32").compile(model_path, 1)
    refs = [ref.run(x) for x in tensors]
    checked = []
    for b in bk.candidates():
        if b.precision == "int8":
            continue
        runner = b.compile(model_path, 1)
        fid = sl.fidelity(card(), refs, [runner.run(x) for x in tensors])
        assert fid["ok"], (bk.spec(b), fid)
        checked.append(bk.spec(b))
    assert "openvino:fp32" in checked
    img = underwater_image(50, 40)
    outs = {}
    for pin in ("onnxruntime:fp32", "openvino:fp32"):
        m = OnnxModel(card(), model_path, 1, selector=selector(tmp_path / pin.replace(":", "_"), pins={"tiny": pin}))
        outs[pin] = m.predict(img)["enhanced"].astype(int)
        assert f"{m.backend}:{m.precision}" == pin
    assert np.abs(outs["onnxruntime:fp32"] - outs["openvino:fp32"]).max() <= 1


@pytest.mark.skipif(not HAVE_OV, reason="openvino not installed")
@pytest.mark.parametrize("via", ["nncf", "onnxruntime-qdq"])
def test_openvino_int8_runs(tmp_path, model_path, monkeypatch, via):
    if via == "nncf" and not ovb.nncf_available():
        pytest.skip("nncf not installed")
    if via == "onnxruntime-qdq":
        monkeypatch.setattr(ovb, "nncf_available", lambda: False)
    assert bk.make("openvino", "int8").int8_via == via
    tensors = sl.to_tensors(card(), sl.calibration_images((SIZE, SIZE), 4))
    runner = bk.make("openvino", "int8").compile(model_path, 1, calibration=lambda: tensors, cache_dir=tmp_path)
    out = runner.run(tensors[0])
    assert out[0].shape == (1, 3, SIZE, SIZE) and np.isfinite(out[0]).all()


# -- thread budget -----------------------------------------------------------------------------
def test_thread_budget_serialises_runs_when_threads_equal_cores():
    budget = ThreadBudget(cores=2, threads_per_run=2)
    assert budget.slots == 1 and ThreadBudget(4, 1).slots == 4
    active, peak, lock = [0], [0], threading.Lock()

    class Slow:
        def run(self, x):
            with lock:
                active[0] += 1
                peak[0] = max(peak[0], active[0])
            time.sleep(0.01)
            with lock:
                active[0] -= 1
            return [x]

    runners = [BudgetedRunner(Slow(), budget) for _ in range(3)]
    threads = [threading.Thread(target=lambda r=r: [r.run(1) for _ in range(5)]) for r in runners]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert peak[0] == 1


# -- API ---------------------------------------------------------------------------------------
def test_models_endpoint_shows_runtime(tmp_path, settings, client):
    folder = settings.user_models_dir / "tiny"
    conv_net(folder / "tiny.onnx")
    (folder / "card.json").write_text(json.dumps(card().model_dump(mode="json", exclude={"source", "weights"})))
    svc = client.app.state.services
    svc.registry.scan(settings.user_models_dir)
    svc.registry.selector = selector(tmp_path, backend="onnxruntime")  # the services' selector (from settings)
    try:
        before = client.get("/v1/models/tiny").json()
        assert before["loaded"] is False and before["runtime"] is None
        svc.registry.get("tiny").predict(underwater_image(32, 32))
        after = client.get("/v1/models/tiny").json()
        assert after["loaded"] is True
        assert after["runtime"]["backend"] == "onnxruntime" and after["runtime"]["selected_by"] == "pin"
        listed = {m["id"]: m for m in client.get("/v1/models").json()}
        assert listed["tiny"]["runtime"]["precision"] in ("fp32", "int8")
        assert listed["rghs"]["runtime"] is None
    finally:
        sl.set_default_selector(None)


def test_spinning_follows_the_core_count_and_the_override(tmp_path, model_path, monkeypatch):
    """Idle onnxruntime pool threads do not spin on ≤ 4 physical cores (live stages run beside a
    network there); SEASCOPE_ORT_SPINNING overrides both ways and reaches the session options."""
    from app.core import config
    from app.inference.backends import ort as ortb

    monkeypatch.delenv("SEASCOPE_ORT_SPINNING", raising=False)
    monkeypatch.setattr(config, "physical_cores", lambda: 2)
    assert bk.make("onnxruntime", "fp32").spinning is False
    monkeypatch.setattr(config, "physical_cores", lambda: 16)
    assert bk.make("onnxruntime", "fp32").spinning is True
    monkeypatch.setenv("SEASCOPE_ORT_SPINNING", "0")
    runner = bk.make("onnxruntime", "fp32").compile(model_path, 1)
    assert runner.session.get_session_options().get_session_config_entry("session.intra_op.allow_spinning") == "0"
    monkeypatch.setenv("SEASCOPE_ORT_SPINNING", "1")
    assert ortb.default_spinning() is True and bk.make("onnxruntime", "fp32").spinning is True
