"""`seascope bench restoration [--json] [--repeats N]`: our ONNX path vs the official Keras graph.

Same machine, same input tensor: FUnIE-GAN generator at 256×256, Deep SESR 2× FENet-1d at 320×240.
- **ONNX (ours):** the shipped model (`funie-gan`, `deep-sesr-2x` from the registry) when present,
  else the official graph converted by `app.importers` with random weights (same topology, same
  FLOPs). Timed on onnxruntime fp32 (the portable reference) and on OpenVINO bf16 when installed
  (what the engine selects on AMX CPUs); `best` is the faster.
- **Keras (official):** the released JSON graph built with `tf_keras`, random weights, run in TF
  graph mode (`tf.function`, not `predict()`). In-process when tensorflow + tf_keras import, else
  in a subprocess of a TF interpreter: `--tf-python`, `$SEASCOPE_TF_PYTHON`, `.venv-tf/bin/python`
  (what `.ci/keras_check.sh` builds) or `/tmp/venv-tf/bin/python`. The same input is handed over as
  a `.npy` file (NHWC for Keras, NCHW for ONNX).
- ms/frame = median of ≥ `--repeats` runs after warm-up; GFLOP/frame = 2 × conv MACs counted from
  the ONNX graph; peak fp32 FLOP/s = best of a numpy and an onnxruntime 2048³ GEMM on the same
  threads; share of peak = achieved FLOP/s ÷ that peak. The machine's load average and busiest
  other processes are recorded: background work (training) inflates every number.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer

ROOT = Path(__file__).resolve().parents[2]
MODELS: dict[str, dict[str, Any]] = {
    "funie-gan": {"arch": "funie-gan-paired", "size": (256, 256), "json": "funie_gan_generator_paired.keras.json"},
    "deep-sesr-2x": {"arch": "deep-sesr-2x-1d", "size": (240, 320), "json": "deep_sesr_2x_fenet1d.keras.json"},
}  # size = (H, W)
REF_DIR = ROOT.parent / "shared" / "reference" / "architectures"

# Runs in the TF interpreter: needs only tensorflow, tf_keras, numpy. argv: json, npy, repeats, threads
TF_WORKER = r"""
import json, os, statistics, sys, time
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
import numpy as np
import tensorflow as tf
import tf_keras
graph, npy, repeats, threads, warmup = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
if threads > 0:
    tf.config.threading.set_intra_op_parallelism_threads(threads)
    tf.config.threading.set_inter_op_parallelism_threads(1)
model = tf_keras.models.model_from_json(open(graph).read())
x = tf.constant(np.load(npy))
fn = tf.function(lambda t: model(t, training=False))
def once():
    out = fn(x)
    return [o.numpy() for o in (out if isinstance(out, (list, tuple)) else [out])]
for _ in range(warmup):
    once()
ts = []
for _ in range(repeats):
    t0 = time.perf_counter(); once(); ts.append((time.perf_counter() - t0) * 1000)
print(json.dumps({"status": "ok", "ms": statistics.median(ts), "min_ms": min(ts), "repeats": repeats,
                  "tensorflow": tf.__version__, "tf_keras": tf_keras.__version__,
                  "parameters": int(model.count_params()), "threads": threads}))
"""


# -- FLOPs and peak ----------------------------------------------------------------------------
def _run_shapes(m, names: list[str], x: np.ndarray) -> dict[str, list[int]]:
    """Shapes of intermediate tensors `names`, by running the graph once with them as outputs."""
    import onnx
    import onnxruntime as ort

    m = onnx.ModelProto.FromString(m.SerializeToString())
    have = {o.name for o in m.graph.output}
    for n in names:
        if n not in have:
            m.graph.output.append(onnx.helper.make_empty_tensor_value_info(n))
    so = ort.SessionOptions()
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    sess = ort.InferenceSession(m.SerializeToString(), so, providers=["CPUExecutionProvider"])
    outs = sess.run(names, {sess.get_inputs()[0].name: x})
    return {n: list(o.shape) for n, o in zip(names, outs)}


def conv_gflop(model_path: Path, x: np.ndarray | None = None) -> float:
    """2 × multiply-accumulates of every Conv / ConvTranspose. Shapes from ONNX shape inference; where
    it cannot resolve them (e.g. Keras-'same' pads computed in the graph, dynamic sizes), from one run
    on `x`."""
    import onnx
    from onnx import shape_inference

    m = shape_inference.infer_shapes(onnx.load(str(model_path)))
    shapes: dict[str, list[int]] = {}
    for vi in list(m.graph.value_info) + list(m.graph.input) + list(m.graph.output):
        dims = vi.type.tensor_type.shape.dim
        if dims and all(d.HasField("dim_value") for d in dims):
            shapes[vi.name] = [d.dim_value for d in dims]
    if x is not None:
        need = [
            n.output[0] if n.op_type == "Conv" else n.input[0]
            for n in m.graph.node
            if n.op_type in ("Conv", "ConvTranspose")
        ]
        need = [t for t in need if t not in shapes]
        if need:
            shapes.update(_run_shapes(m, need, x))
    inits = {t.name: list(t.dims) for t in m.graph.initializer}
    macs = 0
    for n in m.graph.node:
        if n.op_type not in ("Conv", "ConvTranspose"):
            continue
        w = inits.get(n.input[1])
        if w is None:
            continue
        if n.op_type == "Conv":
            out = shapes.get(n.output[0])
            if not out:
                continue
            macs += int(np.prod(out)) * w[1] * w[2] * w[3]  # weight (Cout, Cin/group, kh, kw)
        else:
            inp = shapes.get(n.input[0])
            if not inp:
                continue
            macs += int(np.prod(inp)) * w[1] * w[2] * w[3]  # weight (Cin, Cout/group, kh, kw)
    return 2.0 * macs / 1e9


def peak_gflops(threads: int, n: int = 2048, repeats: int = 5) -> dict[str, Any]:
    """Best fp32 GEMM rate of numpy (BLAS) and onnxruntime MatMul with `threads` threads."""
    import onnxruntime as ort
    from onnx import TensorProto, helper

    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, n), dtype=np.float32)
    b = rng.standard_normal((n, n), dtype=np.float32)
    flop = 2.0 * n**3
    res: dict[str, Any] = {"gemm": f"{n}x{n}x{n} fp32", "threads": threads}
    ts = []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        a @ b
        ts.append(time.perf_counter() - t0)
    res["numpy_gflops"] = round(flop / min(ts[1:]) / 1e9, 1)
    g = helper.make_graph(
        [helper.make_node("MatMul", ["A", "B"], ["C"])],
        "gemm",
        [
            helper.make_tensor_value_info("A", TensorProto.FLOAT, [n, n]),
            helper.make_tensor_value_info("B", TensorProto.FLOAT, [n, n]),
        ],
        [helper.make_tensor_value_info("C", TensorProto.FLOAT, [n, n])],
    )
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    sess = ort.InferenceSession(m.SerializeToString(), so, providers=["CPUExecutionProvider"])
    ts = []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        sess.run(None, {"A": a, "B": b})
        ts.append(time.perf_counter() - t0)
    res["onnxruntime_gflops"] = round(flop / min(ts[1:]) / 1e9, 1)
    res["peak_gflops"] = max(res["numpy_gflops"], res["onnxruntime_gflops"])
    return res


def machine_load() -> dict[str, Any]:
    out: dict[str, Any] = {"cpus": os.cpu_count()}
    try:
        out["loadavg_1m"] = round(os.getloadavg()[0], 2)
    except OSError:  # pragma: no cover
        pass
    try:
        ps = subprocess.run(["ps", "-eo", "pcpu,args", "--sort=-pcpu"], capture_output=True, text=True, timeout=5)
        me = str(os.getpid())
        busy = []
        for line in ps.stdout.splitlines()[1:8]:
            pcpu, _, args = line.strip().partition(" ")
            if float(pcpu or 0) >= 20 and me not in args:
                busy.append(f"{pcpu}% {args.strip()[:90]}")
        out["busy_processes"] = busy
    except (OSError, ValueError, subprocess.SubprocessError):  # pragma: no cover
        pass
    return out


# -- ONNX side ---------------------------------------------------------------------------------
def onnx_model_for(model_id: str, tmp: Path) -> tuple[Path, str]:
    """The shipped model's ONNX file, else the official graph converted with random weights."""
    try:
        from app.inference.registry import Registry

        reg = Registry(builtin=True)
        if model_id in reg:
            card = reg.card(model_id)
            origin = Path(reg._entries[model_id].origin)  # the card file of a scanned model
            if card.kind == "onnx" and card.weights and origin.is_file():
                path = origin.parent / card.weights.file
                if path.is_file():
                    return path, f"shipped model {model_id!r} ({card.architecture or card.name})"
    except Exception as exc:  # noqa: BLE001 - fall back to the reference graph
        print(f"bench restoration: registry lookup failed ({exc}); using the official graph", file=sys.stderr)
    return official_onnx(model_id, tmp)


def official_onnx(model_id: str, tmp: Path) -> tuple[Path, str]:
    """The official Keras graph converted to ONNX by our importer, with random weights."""
    from app.importers import keras_graph, official

    arch = MODELS[model_id]["arch"]
    cfg = official.GRAPHS[arch]()
    plan = keras_graph.analyse(keras_graph.parse(cfg))
    rng = np.random.default_rng(0)
    weights = {}
    for name, (_cls, exp) in plan.expected.items():
        ws = {}
        for k, shape in exp.items():
            if k == "kernel":
                ws[k] = rng.normal(0, 1 / np.sqrt(np.prod(shape[:-1])), shape).astype(np.float32)
            elif k in ("gamma", "moving_variance"):
                ws[k] = rng.uniform(0.8, 1.2, shape).astype(np.float32)
            else:
                ws[k] = rng.normal(0, 0.05, shape).astype(np.float32)
        weights[name] = ws
    conv = keras_graph.convert(cfg, weights)
    path = tmp / f"{model_id}-official-random.onnx"
    path.write_bytes(conv.model.SerializeToString())
    return path, f"official {arch} graph converted by app.importers, random weights (shipped {model_id!r} absent)"


def _time(run, x: np.ndarray, repeats: int, warmup: int = 3) -> dict[str, Any]:
    for _ in range(warmup):
        run(x)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(x)
        ts.append((time.perf_counter() - t0) * 1000)
    return {"ms": statistics.median(ts), "min_ms": min(ts), "repeats": repeats}


def onnx_timings(path: Path, x: np.ndarray, repeats: int, threads: int, warmup: int = 3) -> dict[str, Any]:
    from app.inference import backends as bk

    rows: dict[str, Any] = {}
    ov = [("openvino", "bf16")]
    try:
        if not bk.make("openvino", "bf16").available():  # no AMX/AVX-512-BF16 here: OpenVINO fp32 instead
            ov = [("openvino", "bf16"), ("openvino", "fp32")]
    except Exception:  # noqa: BLE001 - no OpenVINO: the fp32 row is simply absent  # pragma: no cover
        pass
    for name, prec in (("onnxruntime", "fp32"), *ov):
        try:
            backend = bk.make(name, prec)
            if not backend.available():
                rows[f"{name}:{prec}"] = {"status": "not available here"}
                continue
            runner = backend.compile(path, threads)
            rows[f"{name}:{prec}"] = {"status": "ok", **_time(runner.run, x, repeats, warmup)}
        except Exception as exc:  # noqa: BLE001 - one backend failing must not hide the others
            rows[f"{name}:{prec}"] = {"status": f"failed: {type(exc).__name__}: {exc}"[:300]}
    return rows


# -- Keras side --------------------------------------------------------------------------------
def tf_python(explicit: Optional[str]) -> Optional[str]:
    for cand in (
        explicit,
        os.environ.get("SEASCOPE_TF_PYTHON"),
        str(ROOT / ".venv-tf" / "bin" / "python"),
        "/tmp/venv-tf/bin/python",
    ):
        if cand and Path(cand).is_file():
            return cand
    return None


def keras_timing(
    model_id: str,
    x_nhwc: np.ndarray,
    repeats: int,
    threads: int,
    tmp: Path,
    explicit_python: Optional[str],
    warmup: int = 3,
) -> dict[str, Any]:
    graph = REF_DIR / MODELS[model_id]["json"]
    if not graph.is_file():
        return {"status": f"{graph} not found (../shared absent)"}
    npy = tmp / f"{model_id}-input.npy"
    np.save(npy, x_nhwc)
    try:
        import tensorflow  # noqa: F401 - only probes that this interpreter can run Keras
        import tf_keras  # noqa: F401 - (as above)

        py = sys.executable
    except ImportError:
        found = tf_python(explicit_python)
        if found is None:
            return {
                "status": "tensorflow not importable here and no TF interpreter found (set --tf-python or "
                "$SEASCOPE_TF_PYTHON; .ci/keras_check.sh builds .venv-tf)"
            }
        py = found
    env = {**os.environ, "TF_CPP_MIN_LOG_LEVEL": "2", "CUDA_VISIBLE_DEVICES": ""}
    try:
        proc = subprocess.run(
            [py, "-c", TF_WORKER, str(graph), str(npy), str(repeats), str(threads), str(warmup)],
            capture_output=True,
            text=True,
            env=env,
            timeout=3600,
        )
    except subprocess.TimeoutExpired:
        return {"status": "TF worker timed out"}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        return {"status": f"TF worker failed (rc {proc.returncode}): {proc.stderr.strip()[-400:]}"}
    res = json.loads(lines[-1])
    res["python"] = py
    return res


# -- the bench ---------------------------------------------------------------------------------
def run_bench(
    repeats: int = 20,
    sesr_repeats: int | None = None,
    threads: int | None = None,
    models: list[str] | None = None,
    tf_python_path: Optional[str] = None,
    keras: bool = True,
) -> dict[str, Any]:
    threads = threads or min(os.cpu_count() or 1, 2)
    load_before = machine_load()
    peak = peak_gflops(threads)
    out: dict[str, Any] = {
        "bench": "restoration",
        "threads": threads,
        "machine_before": load_before,
        "peak_fp32": peak,
        "models": [],
    }
    with tempfile.TemporaryDirectory(prefix="seascope-bench-restoration-") as td:
        tmp = Path(td)
        for model_id in models or list(MODELS):
            h, w = MODELS[model_id]["size"]
            reps = repeats if model_id == "funie-gan" or sesr_repeats is None else sesr_repeats
            warmup = 3 if reps >= 5 else 1  # a Deep SESR frame is ~450 GFLOP: few, long runs
            path, source = onnx_model_for(model_id, tmp)
            x_nhwc = np.random.default_rng(0).uniform(-1, 1, (1, h, w, 3)).astype(np.float32)
            x = np.ascontiguousarray(x_nhwc.transpose(0, 3, 1, 2))
            gflop = conv_gflop(path, x)
            row: dict[str, Any] = {
                "model": model_id,
                "input_nchw": [1, 3, h, w],
                "onnx_source": source,
                "gflop_per_frame": round(gflop, 2),
                "repeats": reps,
                "warmup": warmup,
            }
            row["onnx"] = onnx_timings(path, x, reps, threads, warmup)
            ok = {k: v for k, v in row["onnx"].items() if v.get("status") == "ok"}
            for v in ok.values():
                v["gflops_achieved"] = round(gflop / (v["ms"] / 1000), 1)
                v["share_of_fp32_peak"] = round(v["gflops_achieved"] / peak["peak_gflops"], 3)
                v["ms"], v["min_ms"] = round(v["ms"], 2), round(v["min_ms"], 2)
            best = min(ok, key=lambda k: ok[k]["ms"]) if ok else None
            row["onnx_best"] = best
            if "random weights" not in source:  # also the identical official graph: runtime vs runtime
                opath, osrc = official_onnx(model_id, tmp)
                og = conv_gflop(opath, x)
                ot = onnx_timings(opath, x, reps, threads, warmup).get("onnxruntime:fp32", {})
                if ot.get("status") == "ok":
                    ot["gflops_achieved"] = round(og / (ot["ms"] / 1000), 1)
                    ot["share_of_fp32_peak"] = round(ot["gflops_achieved"] / peak["peak_gflops"], 3)
                    ot["ms"], ot["min_ms"] = round(ot["ms"], 2), round(ot["min_ms"], 2)
                row["onnx_official_graph"] = {"source": osrc, "gflop_per_frame": round(og, 2), "onnxruntime:fp32": ot}
            if keras:
                kr = keras_timing(model_id, x_nhwc, reps, threads, tmp, tf_python_path, warmup)
                # the Keras graph's own FLOPs are the official graph's; count them from our conversion of it
                if kr.get("status") == "ok":
                    if "random weights" in source:
                        kflop = gflop
                    else:
                        from app.importers import keras_graph, official

                        plan = keras_graph.analyse(keras_graph.parse(official.GRAPHS[MODELS[model_id]["arch"]]()))
                        kflop = 2e-9 * sum(
                            int(np.prod(plan.shapes[n])) * int(np.prod(e["kernel"][:3]))
                            for n, (c, e) in plan.expected.items()
                            if c == "Conv2D"
                        )
                    kr["gflop_per_frame"] = round(kflop, 2)
                    kr["gflops_achieved"] = round(kflop / (kr["ms"] / 1000), 1)
                    kr["share_of_fp32_peak"] = round(kr["gflops_achieved"] / peak["peak_gflops"], 3)
                    kr["ms"], kr["min_ms"] = round(kr["ms"], 2), round(kr["min_ms"], 2)
                    if best:
                        row["ratio_keras_over_onnx_best"] = round(kr["ms"] / ok[best]["ms"], 2)
                    if "onnxruntime:fp32" in ok:
                        row["ratio_keras_over_onnxruntime_fp32"] = round(kr["ms"] / ok["onnxruntime:fp32"]["ms"], 2)
                    if model_id == "funie-gan" and best:
                        row["goal_3x_faster_met"] = row["ratio_keras_over_onnx_best"] >= 3.0
                    og = row.get("onnx_official_graph", {}).get("onnxruntime:fp32", {})
                    if og.get("status") == "ok":
                        row["ratio_keras_over_onnx_same_graph"] = round(kr["ms"] / og["ms"], 2)
                row["keras_tf_graph_mode"] = kr
            out["models"].append(row)
    out["machine_after"] = machine_load()
    return out


def _text(res: dict[str, Any]) -> str:
    lines = [
        f"peak fp32 GEMM: {res['peak_fp32']['peak_gflops']} GFLOP/s ({res['threads']} threads; numpy "
        f"{res['peak_fp32']['numpy_gflops']}, onnxruntime {res['peak_fp32']['onnxruntime_gflops']}); "
        f"load {res['machine_before'].get('loadavg_1m')}"
    ]
    for row in res["models"]:
        lines.append(
            f"{row['model']} {row['input_nchw'][3]}×{row['input_nchw'][2]}: {row['gflop_per_frame']} GFLOP; "
            f"{row['onnx_source']}"
        )
        for k, v in row["onnx"].items():
            if v.get("status") == "ok":
                lines.append(f"  {k:18s} {v['ms']:9.1f} ms  {v['share_of_fp32_peak']:.0%} of fp32 peak")
            else:
                lines.append(f"  {k:18s} {v['status']}")
        kr = row.get("keras_tf_graph_mode", {})
        if kr.get("status") == "ok":
            lines.append(
                f"  {'keras tf.function':18s} {kr['ms']:9.1f} ms  {kr['share_of_fp32_peak']:.0%} of fp32 peak; "
                f"ratio {row.get('ratio_keras_over_onnx_best')}× vs {row['onnx_best']}"
            )
        elif kr:
            lines.append(f"  keras: {kr.get('status')}")
    return "\n".join(lines)


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("restoration")
    def restoration(
        as_json: bool = typer.Option(False, "--json", help="print JSON"),
        repeats: int = typer.Option(20, "--repeats", min=1, help="timed runs per model (median reported)"),
        sesr_repeats: Optional[int] = typer.Option(
            None, "--sesr-repeats", min=1, help="timed runs for Deep SESR (default: --repeats)"
        ),
        threads: Optional[int] = typer.Option(None, "--threads", min=1, help="threads for every runtime (default 2)"),
        model: Optional[list[str]] = typer.Option(None, "--model", help="funie-gan and/or deep-sesr-2x (default both)"),
        tf_python_path: Optional[str] = typer.Option(
            None,
            "--tf-python",
            help="python of a venv with tensorflow + tf_keras (used when TF is not importable here)",
        ),
        no_keras: bool = typer.Option(False, "--no-keras", help="skip the Keras side"),
    ) -> None:
        """Our ONNX path vs the official Keras graph (TF graph mode): ms/frame, ratio, GFLOP, share of peak."""
        for m in model or []:
            if m not in MODELS:
                raise typer.BadParameter(f"unknown model {m!r}; choose from {', '.join(MODELS)}")
        res = run_bench(repeats, sesr_repeats, threads, model, tf_python_path, keras=not no_keras)
        typer.echo(json.dumps(res, indent=2) if as_json else _text(res))
