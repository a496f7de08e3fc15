"""`seascope bench engine --json`: every backend × precision on every shipped ONNX model, or — with
`--reference`, and by default while no ONNX model ships — on reference graphs built here.

Reference graphs (random weights, the released topologies of `architectures.md` §2.1 and §3.2, built
with `onnx.helper` in a temp dir; Keras "same" padding reproduced with asymmetric ONNX pads):
- FUnIE-GAN generator (paired), 256×256, 4,215,843 parameters;
- Deep SESR 2× FENet-1d, 320×240, 2,457,479 parameters (`--deep-sesr`; ≈ 450 GFLOP a frame, so
  it has its own, smaller `--sesr-repeats`).
Weights are Glorot-uniform; BatchNorm statistics are set from the calibration images layer by
layer (data-dependent init) so activations have trained-network scale — fidelity numbers on
saturated random nets would mean nothing.

Each row: median ms/frame over `--repeats` runs after warm-up and fidelity against onnxruntime fp32
on held-out calibration images; `auto` is what the selection picks. The original Keras graph runs in
TF graph mode (`tf.function`) for the ratio when tensorflow + tf_keras are importable. The thread
budget is measured with two models in two threads, with and without the budget.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer

from app.inference.card import ModelCard, OutputSpec, TensorSpec

KERAS_JSON = {
    "funie-gan-reference": "funie_gan_generator_paired.keras.json",
    "deep-sesr-2x-reference": "deep_sesr_2x_fenet1d.keras.json",
}


# -- graph building (onnx.helper) ------------------------------------------------------------
class _Graph:
    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.nodes: list = []
        self.inits: dict[str, np.ndarray] = {}
        self.bn: list[tuple[str, str]] = []  # (bn input tensor, bn prefix) in graph order
        self.n = 0
        self.params = 0

    def _name(self, kind: str) -> str:
        self.n += 1
        return f"{kind}_{self.n}"

    def _init(self, name: str, arr: np.ndarray, count: bool = True) -> str:
        self.inits[name] = np.asarray(arr, np.float32)
        if count:
            self.params += int(self.inits[name].size)
        return name

    def conv(
        self,
        x: str,
        cin: int,
        cout: int,
        k: int,
        s: int = 1,
        pads: tuple[int, int, int, int] | None = None,
        act: str | None = None,
    ) -> str:
        """Conv with bias; `pads` = (top, left, bottom, right) as Keras "same" computes them."""
        from onnx import helper

        name = self._name("conv")
        lim = np.sqrt(6.0 / (cin * k * k + cout * k * k))
        w = self._init(f"{name}.w", self.rng.uniform(-lim, lim, (cout, cin, k, k)))
        b = self._init(f"{name}.b", self.rng.normal(0, 0.01, cout))
        if pads is None:
            p = (k - 1) // 2
            pads = (p, p, k - 1 - p, k - 1 - p)
        out = f"{name}.out"
        self.nodes.append(
            helper.make_node("Conv", [x, w, b], [out], kernel_shape=[k, k], strides=[s, s], pads=list(pads))
        )
        return self.act(out, act) if act else out

    def act(self, x: str, kind: str) -> str:
        from onnx import helper

        out = self._name(kind) + ".out"
        if kind == "lrelu":
            self.nodes.append(helper.make_node("LeakyRelu", [x], [out], alpha=0.2))
        else:
            self.nodes.append(
                helper.make_node({"relu": "Relu", "tanh": "Tanh", "sigmoid": "Sigmoid"}[kind], [x], [out])
            )
        return out

    def bnorm(self, x: str, c: int) -> str:
        from onnx import helper

        name = self._name("bn")
        g = self._init(f"{name}.gamma", self.rng.uniform(0.6, 1.4, c))
        b = self._init(f"{name}.beta", self.rng.normal(0, 0.1, c))
        m = self._init(f"{name}.mean", np.zeros(c), count=True)
        v = self._init(f"{name}.var", np.ones(c), count=True)
        out = f"{name}.out"
        self.nodes.append(helper.make_node("BatchNormalization", [x, g, b, m, v], [out], epsilon=1e-3))
        self.bn.append((x, name))
        return out

    def up2(self, x: str) -> str:
        from onnx import helper

        if "up.scales" not in self.inits:
            self._init("up.scales", np.array([1, 1, 2, 2], np.float32), count=False)
        out = self._name("up") + ".out"
        self.nodes.append(helper.make_node("Resize", [x, "", "up.scales"], [out], mode="nearest"))
        return out

    def cat(self, *xs: str) -> str:
        from onnx import helper

        out = self._name("cat") + ".out"
        self.nodes.append(helper.make_node("Concat", list(xs), [out], axis=1))
        return out

    def add(self, a: str, b: str) -> str:
        from onnx import helper

        out = self._name("add") + ".out"
        self.nodes.append(helper.make_node("Add", [a, b], [out]))
        return out

    def model(self, inp: tuple[str, list[int]], outs: list[tuple[str, list[int]]], extra_outputs=()):
        import onnx
        from onnx import TensorProto, helper, numpy_helper

        x = helper.make_tensor_value_info(inp[0], TensorProto.FLOAT, inp[1])
        # with `extra_outputs` only those are outputs, so onnxruntime prunes everything downstream
        ys = (
            [helper.make_empty_tensor_value_info(n) for n in extra_outputs]
            if extra_outputs
            else [helper.make_tensor_value_info(n, TensorProto.FLOAT, s) for n, s in outs]
        )
        inits = [numpy_helper.from_array(a, n) for n, a in self.inits.items()]
        graph = helper.make_graph(self.nodes, "reference", [x], ys, initializer=inits)
        m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="seascope-bench")
        m.ir_version = 8
        if not extra_outputs:
            onnx.checker.check_model(m)
        return m

    def save(self, path: Path, inp, outs, calib: list[np.ndarray]) -> Path:
        """Data-dependent BN init (one BN at a time, in graph order), then save."""
        import onnx
        import onnxruntime as ort

        for x, name in self.bn:
            m = self.model(inp, outs, extra_outputs=[x])
            sess = ort.InferenceSession(m.SerializeToString(), providers=["CPUExecutionProvider"])
            acts = [sess.run([x], {inp[0]: t})[0] for t in calib]
            a = np.concatenate([v.transpose(1, 0, 2, 3).reshape(v.shape[1], -1) for v in acts], axis=1)
            self.inits[f"{name}.mean"] = a.mean(1).astype(np.float32)
            self.inits[f"{name}.var"] = np.maximum(a.var(1), 1e-6).astype(np.float32)
        path.parent.mkdir(parents=True, exist_ok=True)
        onnx.save(self.model(inp, outs), str(path))
        return path


def funie_gan(path: Path, calib: list[np.ndarray], seed: int = 0) -> tuple[Path, int]:
    """FUnIE-GAN generator (released paired graph, §2.1) at 256×256, NCHW, input/output in [-1, 1]."""
    g = _Graph(seed)
    e1 = g.conv("image", 3, 32, 5, 2, (1, 1, 2, 2), "lrelu")
    e2 = g.bnorm(g.conv(e1, 32, 128, 4, 2, (1, 1, 1, 1), "lrelu"), 128)
    e3 = g.bnorm(g.conv(e2, 128, 256, 4, 2, (1, 1, 1, 1), "lrelu"), 256)
    e4 = g.bnorm(g.conv(e3, 256, 256, 3, 2, (0, 0, 1, 1), "lrelu"), 256)
    e5 = g.bnorm(g.conv(e4, 256, 256, 3, 2, (0, 0, 1, 1), "lrelu"), 256)
    d = e5
    for skip, cin, cout, _cskip in ((e4, 256, 256, 256), (e3, 512, 256, 256), (e2, 512, 128, 128), (e1, 256, 32, 32)):
        d = g.cat(g.bnorm(g.conv(g.up2(d), cin, cout, 3, 1, (1, 1, 1, 1), "relu"), cout), skip)
    out = g.conv(g.up2(d), 64, 3, 4, 1, (1, 1, 2, 2), "tanh")
    g.nodes[-1].output[0] = "enhanced"
    g.save(path, ("image", [1, 3, 256, 256]), [("enhanced", [1, 3, 256, 256])], calib)
    del out
    return path, g.params


def deep_sesr(path: Path, calib: list[np.ndarray], seed: int = 0) -> tuple[Path, int]:
    """Deep SESR 2× with FENet-1d (§3.2) at 320×240: outputs enhanced, SESR (640×480), saliency."""
    g = _Graph(seed)
    c1 = g.conv("image", 3, 64, 3)
    x = g.conv(c1, 64, 64, 3)
    adds = []
    for _ in range(9):
        cat = x
        ch = 64
        for _ in range(3):
            a = g.act(g.bnorm(g.conv(cat, ch, 64, 3), 64), "relu")
            cat = g.cat(cat, a)
            ch += 64
        x = g.add(g.conv(cat, 256, 64, 1), x)
        adds.append(x)
    f = g.conv(g.conv(g.cat(*adds), 576, 64, 1), 64, 64, 1)
    t = g.conv(g.add(f, c1), 64, 128, 1)
    g.conv(t, 128, 3, 3, act="tanh")
    g.nodes[-1].output[0] = "enhanced"
    s = g.act(g.conv(g.up2(g.conv(t, 128, 64, 1)), 64, 256, 3), "relu")
    g.conv(s, 256, 3, 3, act="tanh")
    g.nodes[-1].output[0] = "sesr"
    g.conv(g.conv(g.conv(adds[-1], 64, 64, 3), 64, 32, 3), 32, 1, 3, act="sigmoid")
    g.nodes[-1].output[0] = "saliency"
    g.save(
        path,
        ("image", [1, 3, 240, 320]),
        [("enhanced", [1, 3, 240, 320]), ("sesr", [1, 3, 480, 640]), ("saliency", [1, 1, 240, 320])],
        calib,
    )
    return path, g.params


def reference_cards() -> dict[str, ModelCard]:
    common: dict[str, Any] = {
        "version": "0.0.0",
        "kind": "onnx",
        "license": "MIT",
        "notes": "random weights, benchmark only",
    }
    return {
        "funie-gan-reference": ModelCard(
            id="funie-gan-reference",
            name="FUnIE-GAN generator (reference graph, random weights)",
            task="enhance",
            architecture="FUnIE-GAN generator (paired, released Keras topology)",
            inputs=[TensorSpec(value_range=(-1, 1), network_size=(256, 256), resize="resize")],
            outputs=[OutputSpec(name="enhanced", kind="image", value_range=(-1, 1))],
            **common,
        ),
        "deep-sesr-2x-reference": ModelCard(
            id="deep-sesr-2x-reference",
            name="Deep SESR 2× FENet-1d (reference graph, random weights)",
            task="sesr",
            architecture="Deep SESR 2x FENet-1d (released Keras topology)",
            inputs=[TensorSpec(value_range=(-1, 1), network_size=(320, 240), resize="resize")],
            outputs=[
                OutputSpec(name="enhanced", kind="image", value_range=(-1, 1)),
                OutputSpec(name="sesr", kind="image", value_range=(-1, 1)),
                OutputSpec(name="saliency", kind="score_map", value_range=(0, 1)),
            ],
            **common,
        ),
    }


# -- TF graph mode (optional) ------------------------------------------------------------------
def tf_graph_ms(model_id: str, size: tuple[int, int], repeats: int) -> dict[str, Any]:
    try:
        import tensorflow as tf
        import tf_keras
    except ImportError:
        return {"status": "tensorflow not installed (pip install tensorflow-cpu tf-keras)"}
    from app.inference.selection import ROOT

    ref = ROOT.parent / "shared" / "reference" / "architectures" / KERAS_JSON[model_id]
    if not ref.is_file():
        return {"status": f"{ref} not found"}
    model = tf_keras.models.model_from_json(ref.read_text())
    w, h = size
    x = tf.constant(np.random.default_rng(0).uniform(-1, 1, (1, h, w, 3)).astype(np.float32))
    fn = tf.function(lambda t: model(t, training=False))
    for _ in range(3):
        fn(x)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(x)
        _ = [o.numpy() for o in (out if isinstance(out, (list, tuple)) else [out])]
        ts.append((time.perf_counter() - t0) * 1000)
    return {
        "status": "ok",
        "ms": round(statistics.median(ts), 2),
        "tensorflow": tf.__version__,
        "parameters": int(model.count_params()),
    }


# -- thread budget -----------------------------------------------------------------------------
def budget_measurement(runners: list, x: np.ndarray, frames: int, threads: int) -> dict[str, Any]:
    """Two models, each in its own thread, `frames` frames each: with and without the shared budget."""
    from app.core.config import physical_cores
    from app.inference.backends import BudgetedRunner, ThreadBudget

    def go(enabled: bool) -> dict[str, Any]:
        budget = ThreadBudget(physical_cores(), threads)
        budget.enabled = enabled
        wrapped = [BudgetedRunner(r, budget) for r in runners]
        lat: list[list[float]] = [[] for _ in wrapped]

        def work(i: int) -> None:
            for _ in range(frames):
                t0 = time.perf_counter()
                wrapped[i].run(x)
                lat[i].append((time.perf_counter() - t0) * 1000)

        for r in wrapped:
            r.run(x)
        t0 = time.perf_counter()
        th = [threading.Thread(target=work, args=(i,)) for i in range(len(wrapped))]
        for t in th:
            t.start()
        for t in th:
            t.join()
        wall = time.perf_counter() - t0
        total = frames * len(wrapped)
        return {
            "wall_s": round(wall, 3),
            "frames": total,
            "ms_per_frame_throughput": round(wall * 1000 / total, 2),
            "median_call_ms": round(statistics.median([v for li in lat for v in li]), 2),
            "slots": budget.slots,
        }

    seq_t0 = time.perf_counter()
    for r in runners:
        for _ in range(frames):
            r.run(x)
    seq = time.perf_counter() - seq_t0
    return {
        "threads_per_model": threads,
        "models": len(runners),
        "frames_per_model": frames,
        "sequential_wall_s": round(seq, 3),
        "with_budget": go(True),
        "without_budget": go(False),
    }


# -- the command -------------------------------------------------------------------------------
def _slim(row: dict[str, Any]) -> dict[str, Any]:
    out = {
        k: row.get(k)
        for k in ("backend", "precision", "ms", "ms_min", "repeats", "compile_s", "ok", "int8_via", "error", "skipped")
        if row.get(k) is not None
    }
    fid = row.get("fidelity") or {}
    out["fidelity"] = {n: {k: v for k, v in o.items() if k != "floor"} for n, o in (fid.get("outputs") or {}).items()}
    return out


def bench_model(
    selector, card: ModelCard, path: Path, threads: int, repeats: int, source: str, tf_repeats: int
) -> dict[str, Any]:
    from app.inference import backends as bk
    from app.inference.selection import file_sha256, floors, model_size

    sha = file_sha256(path)
    cands = selector.candidates(None)
    rows = selector.measure(card, path, threads, cands, sha, repeats=repeats)
    best = selector.choose(rows)
    ref = next((r for r in rows if r["backend"] == "onnxruntime" and r["precision"] == "fp32"), None)
    res: dict[str, Any] = {
        "id": card.id,
        "source": source,
        "input_size": list(model_size(card)),
        "parameters": card.parameters or None,
        "floors": floors(card),
        "rows": [_slim(r) for r in rows],
        "auto": (
            {
                "backend": best["backend"],
                "precision": best["precision"],
                "ms": best["ms"],
                "speedup_vs_onnxruntime_fp32": round(ref["ms"] / best["ms"], 2) if ref and ref.get("ms") else None,
            }
            if best
            else None
        ),
        "unavailable": sorted(
            f"{n}:{p}" for n, ps in bk.FAMILIES.items() for p in ps if f"{n}:{p}" not in {bk.spec(c) for c in cands}
        ),
    }
    if card.id in KERAS_JSON:
        tf_res = tf_graph_ms(card.id, model_size(card), tf_repeats)
        if tf_res.get("ms") and best:
            tf_res["ratio_tf_over_auto"] = round(tf_res["ms"] / best["ms"], 2)
        res["tf_graph_mode"] = tf_res
    return res


def run_bench(
    models: list[str] | None = None,
    repeats: int = 20,
    reference: bool | None = None,
    deep_sesr_ref: bool = False,
    sesr_repeats: int = 5,
    budget_frames: int = 10,
    threads: int | None = None,
    deadline_s: float = 15.0,
) -> dict[str, Any]:
    """`deadline_s` bounds each model's measurement (the selection's own bound, `Selector.deadline_s`):
    candidates that would not fit are reported as skipped, so the whole run stays within minutes."""
    from app.core.config import get_settings, physical_cores
    from app.inference import backends as bk
    from app.inference.registry import SHIPPED_MODELS_DIR, Registry
    from app.inference.selection import Selector, calibration_images, to_tensors

    threads = threads or get_settings().intra_op_threads
    tmp = Path(tempfile.mkdtemp(prefix="seascope-bench-"))
    selector = Selector(data_dir=tmp / "engine", repeats=repeats, time_budget_s=None, deadline_s=deadline_s)
    t_bench = time.perf_counter()
    out: dict[str, Any] = {
        "machine": {**bk.cpu_info(), "physical_cores": physical_cores(), "intra_op_threads": threads},
        "versions": bk.versions(),
        "repeats": repeats,
        "warmup": selector.warmup,
        "deadline_s_per_model": deadline_s,
        "models": [],
    }
    try:
        import nncf

        out["versions"]["nncf"] = nncf.__version__
    except ImportError:
        out["versions"]["nncf"] = None
    reg = Registry(builtin=False)
    reg.scan(SHIPPED_MODELS_DIR, source="builtin")
    shipped = [c for c in reg.cards() if c.kind == "onnx" and (not models or c.id in models)]
    for card in shipped:
        path = (SHIPPED_MODELS_DIR / card.id / card.weights.file) if card.weights else None
        if path is None or not path.is_file():
            path = next(SHIPPED_MODELS_DIR.glob(f"*/{card.weights.file}"), None) if card.weights else None
        if path is None:
            continue
        out["models"].append(bench_model(selector, card, path, threads, repeats, "shipped", repeats))
    if reference is None:
        reference = not shipped
    funie_ref: tuple[Path, ModelCard] | None = None
    if reference:
        cards = reference_cards()
        todo = [("funie-gan-reference", funie_gan, repeats)]
        if deep_sesr_ref:
            todo.append(("deep-sesr-2x-reference", deep_sesr, sesr_repeats))
        for mid, build, reps in todo:
            if models and mid not in models:
                continue
            card = cards[mid]
            n_init = 4 if mid == "funie-gan-reference" else 1  # Deep SESR: ≈ 450 GFLOP a frame
            size = card.inputs[0].network_size
            assert size is not None  # the reference cards fix their input size
            calib = to_tensors(card, calibration_images(size, n_init))
            t0 = time.perf_counter()
            path, params = build(tmp / f"{mid}.onnx", calib)
            card = card.model_copy(update={"parameters": params})
            res = bench_model(selector, card, path, threads, reps, "reference (random weights)", reps)
            res["build_s"] = round(time.perf_counter() - t0, 2)
            out["models"].append(res)
            if mid == "funie-gan-reference":
                funie_ref = (path, card)
    if budget_frames > 0 and funie_ref:
        path, card = funie_ref
        x = to_tensors(card, calibration_images((256, 256), 1))[0]
        ort32 = bk.make("onnxruntime", "fp32")
        out["thread_budget"] = {
            "model": "2 × funie-gan-reference, onnxruntime fp32, separate sessions",
            **budget_measurement(
                [ort32.compile(path, threads), ort32.compile(path, threads)], x, budget_frames, threads
            ),
        }
    elif budget_frames > 0:
        out["thread_budget"] = {"status": "measured on the reference FUnIE-GAN graph (--reference)"}
    out["total_s"] = round(time.perf_counter() - t_bench, 1)
    import os

    out["load_average"] = [round(v, 2) for v in os.getloadavg()]
    return out


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("engine")
    def engine(
        json_out: bool = typer.Option(False, "--json", help="print JSON"),
        models: Optional[list[str]] = typer.Option(None, "--models", help="only these model ids"),
        repeats: int = typer.Option(20, "--repeats", min=1, help="timed runs per backend (median)"),
        reference: Optional[bool] = typer.Option(
            None, "--reference/--no-reference", help="bench the reference graphs (default: when no ONNX model ships)"
        ),
        deep_sesr_ref: bool = typer.Option(False, "--deep-sesr", help="also the Deep SESR 2× reference (slow)"),
        sesr_repeats: int = typer.Option(5, "--sesr-repeats", min=1),
        budget_frames: int = typer.Option(10, "--budget-frames", min=0, help="frames per model for the budget test"),
        threads: Optional[int] = typer.Option(None, "--threads", min=1),
        deadline: float = typer.Option(15.0, "--deadline", min=1.0, help="seconds per model (bounded selection)"),
    ) -> None:
        """ms/frame and fidelity of every backend × precision, the automatic choice, the thread budget."""
        res = run_bench(models, repeats, reference, deep_sesr_ref, sesr_repeats, budget_frames, threads, deadline)
        if json_out:
            typer.echo(json.dumps(res, indent=2))
            return
        for m in res["models"]:
            typer.echo(f"{m['id']} {m['input_size']} ({m['source']})")
            for r in m["rows"]:
                fid = ", ".join(
                    f"{n}: " + ", ".join(f"{k}={v}" for k, v in o.items() if k != "ok")
                    for n, o in r.get("fidelity", {}).items()
                )
                typer.echo(
                    f"  {r['backend']:>22}:{r['precision']:<5} {r.get('ms', float('nan')):>9.2f} ms  "
                    f"{'ok ' if r.get('ok') else 'REJ'} {fid} {r.get('error', '')}"
                )
            typer.echo(f"  auto: {m['auto']}")
            if "tf_graph_mode" in m:
                typer.echo(f"  TF graph mode: {m['tf_graph_mode']}")
        if "thread_budget" in res:
            typer.echo(f"thread budget: {json.dumps(res['thread_budget'])}")
