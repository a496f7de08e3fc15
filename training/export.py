"""Export trained models to ONNX, compare fp32 / fp16 / static-int8, ship the best with its card.

* ONNX: ``torch.onnx.export(..., dynamo=False, opset_version=17)`` → one self-contained file.
  Fully-convolutional nets (Deep SESR, SRDRM) get dynamic H/W; FUnIE-GAN is exported at its
  256×256 network size and served with overlapping tiles (card ``resize: "tile"``).
* fp16: weights stored as float16 initializers, each followed by a ``Cast`` to float32 (half
  the file; computation stays fp32, so onnxruntime CPU speed is that of fp32).
* int8: ``onnxruntime.quantization.quantize_static`` (QDQ, per-channel int8 weights, int8
  activations) calibrated on frames from ``sample_media/``.
* Each variant is timed with onnxruntime (2 intra-op threads) and compared with the fp32 output
  (PSNR of the uint8 images); see :func:`choose` for which one ships.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .data import REPO, list_images, read_rgb, resize
from .zoo import build, inference_module, output_names, spec

MODELS_DIR = REPO / "app" / "models"
FIDELITY_DB = 40.0


class _Named:
    pass


def load_trained(model_id: str, weights: Path):
    import torch

    ck = torch.load(weights, map_location="cpu", weights_only=False)
    cfg = ck.get("config", {})
    net = build(model_id, float(cfg.get("width", 1.0)), bool(cfg.get("residual", False)))
    net.load_state_dict(ck["model"])
    net.eval()
    return inference_module(model_id, net), cfg


def export_onnx(net, model_id: str, path: Path, sample_hw: tuple[int, int] | None = None) -> Path:
    import torch

    sp = spec(model_id)
    names = output_names(model_id)
    if sp.family in ("funie", "funie-up"):
        dummy = torch.zeros(1, 3, 256, 256)
        dyn = None
    else:
        h, w = sample_hw or (48, 64)
        dummy = torch.zeros(1, 3, h, w)
        dyn = {"input": {2: "height", 3: "width"}}
        for n in names:
            dyn[n] = {2: "out_height", 3: "out_width"}
    path.parent.mkdir(parents=True, exist_ok=True)
    with torch.no_grad():
        torch.onnx.export(
            net,
            (dummy,),
            str(path),
            input_names=["input"],
            output_names=names,
            opset_version=17,
            dynamic_axes=dyn,
            dynamo=False,
            do_constant_folding=True,
        )
    return path


def to_fp16_storage(src: Path, dst: Path) -> Path:
    """float32 initializers → float16 + Cast(to=float) nodes; graph I/O and compute stay fp32."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    m = onnx.load(str(src))
    g = m.graph
    casts = []
    new_inits = []
    for init in g.initializer:
        if init.data_type == TensorProto.FLOAT and np.prod(init.dims) > 16:
            arr = numpy_helper.to_array(init).astype(np.float16)
            name16 = init.name + "__fp16"
            new_inits.append(numpy_helper.from_array(arr, name16))
            casts.append(
                helper.make_node("Cast", [name16], [init.name], to=TensorProto.FLOAT, name=init.name + "__cast")
            )
        else:
            new_inits.append(init)
    del g.initializer[:]
    g.initializer.extend(new_inits)
    nodes = casts + list(g.node)
    del g.node[:]
    g.node.extend(nodes)
    onnx.checker.check_model(m)
    onnx.save(m, str(dst))
    return dst


def calibration_frames(model_id: str, n: int = 8) -> list[np.ndarray]:
    """Network-input tensors (1×3×H×W, [-1, 1]) cut from `sample_media/` stills and clip."""
    sp = spec(model_id)
    imgs = [read_rgb(p) for p in list_images(REPO / "sample_media" / "stills" / "degraded")]
    imgs += [read_rgb(p) for p in list_images(REPO / "sample_media" / "stills" / "clean")]
    if not imgs:
        rng = np.random.default_rng(0)
        imgs = [rng.integers(0, 255, (480, 640, 3), dtype=np.uint8) for _ in range(4)]
    out = []
    rng = np.random.default_rng(1)
    for k in range(n):
        img = imgs[k % len(imgs)]
        if sp.family in ("funie", "funie-up"):
            size = 256
        else:
            size = 96 if sp.scale <= 2 else 64
        h, w = img.shape[:2]
        f = float(rng.uniform(0.4, 1.0))
        img = resize(img, (max(size, int(w * f)), max(size, int(h * f))))
        y = int(rng.integers(0, img.shape[0] - size + 1))
        x = int(rng.integers(0, img.shape[1] - size + 1))
        crop = img[y : y + size, x : x + size]
        out.append(np.ascontiguousarray((crop.astype(np.float32) / 127.5 - 1.0).transpose(2, 0, 1)[None]))
    return out


def to_int8(src: Path, dst: Path, frames: list[np.ndarray]) -> Path:
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self.it = iter(frames)

        def get_next(self):
            x = next(self.it, None)
            return None if x is None else {"input": x}

    quantize_static(
        str(src),
        str(dst),
        Reader(),
        quant_format=QuantFormat.QDQ,
        per_channel=True,
        activation_type=QuantType.QInt8,
        weight_type=QuantType.QInt8,
    )
    return dst


def _session(path: Path, threads: int = 2):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def _u8(t: np.ndarray, lo: float = -1.0, hi: float = 1.0) -> np.ndarray:
    return np.clip(np.rint((t - lo) * 255.0 / (hi - lo)), 0, 255)


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a - b) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def bench_input(model_id: str) -> np.ndarray:
    sp = spec(model_id)
    rng = np.random.default_rng(0)
    if sp.family in ("funie", "funie-up"):
        shape = (1, 3, 256, 256)
    else:
        shape = (1, 3, 120, 160)  # LR 160×120
    return rng.uniform(-1, 1, shape).astype(np.float32)


def compare_variants(model_id: str, variants: dict[str, Path], eval_frames: list[np.ndarray], repeats: int = 5) -> dict:
    """ms/frame (median) and fidelity vs fp32 (min PSNR over frames and outputs) per variant."""
    sess = {k: _session(p) for k, p in variants.items()}
    ref = {k: None for k in variants}
    ref_out = [sess["fp32"].run(None, {"input": x}) for x in eval_frames]
    x_b = bench_input(model_id)
    res = {}
    for k, s in sess.items():
        s.run(None, {"input": x_b})
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            s.run(None, {"input": x_b})
            ts.append((time.perf_counter() - t) * 1000)
        fid = []
        mad = 0.0
        for x, r in zip(eval_frames, ref_out):
            o = s.run(None, {"input": x})
            for a, b in zip(o, r):
                lo = 0.0 if a.shape[1] == 1 else -1.0
                fid.append(_psnr(_u8(a, lo), _u8(b, lo)))
                mad = max(mad, float(np.abs(a - b).max()))
        res[k] = {
            "ms_per_frame": round(float(np.median(ts)), 2),
            "psnr_vs_fp32_db": round(min(float(min(fid)), 200.0), 2),
            "max_abs_diff_vs_fp32": round(mad, 5),
            "bytes": variants[k].stat().st_size,
            "bench_input": list(x_b.shape),
        }
    del ref
    return res


def choose(results: dict, max_bytes: int = 30 * 2**20) -> str:
    """fp32 unless a variant is clearly better: int8 when ≥ 1.3× faster and ≥ 40 dB vs fp32;
    fp16 storage only when the fp32 file exceeds `max_bytes` (it computes in fp32, so it is never
    faster on CPU). fp32 is also the best source for the engine's own runtime selection
    (app.inference.selection quantises / compiles per backend and measures)."""
    fp32 = results["fp32"]
    i8 = results.get("int8")
    if i8 and i8["psnr_vs_fp32_db"] >= FIDELITY_DB and i8["ms_per_frame"] * 1.3 <= fp32["ms_per_frame"]:
        return "int8"
    f16 = results.get("fp16")
    if fp32["bytes"] > max_bytes and f16 and f16["psnr_vs_fp32_db"] >= FIDELITY_DB:
        return "fp16"
    return "fp32"


def export_all_variants(model_id: str, weights: Path, work: Path) -> tuple[dict, str, dict[str, Path], dict]:
    """Export fp32/fp16/int8 into `work`, measure, return (results, chosen, {precision: path}, cfg)."""
    net, cfg = load_trained(model_id, weights)
    work.mkdir(parents=True, exist_ok=True)
    fp32 = export_onnx(net, model_id, work / f"{model_id}.fp32.onnx")
    variants = {"fp32": fp32, "fp16": to_fp16_storage(fp32, work / f"{model_id}.fp16.onnx")}
    frames = calibration_frames(model_id, 8)
    try:
        variants["int8"] = to_int8(fp32, work / f"{model_id}.int8.onnx", frames)
    except Exception as exc:  # noqa: BLE001 - report and go on with fp32/fp16
        print(f"int8 quantisation failed for {model_id}: {exc}")
    evalf = calibration_frames(model_id, 12)[8:]  # frames not used for calibration
    res = compare_variants(model_id, variants, evalf)
    return res, choose(res), variants, cfg


def card_for(model_id: str, cfg: dict, params: int, precision: str, variants: dict, extra: dict) -> dict:
    sp = spec(model_id)
    width = float(cfg.get("width", 1.0))
    wtxt = "" if width == 1.0 else f" — narrowed CPU-trainable variant, width ×{width} (all channel counts ×{width})"
    if cfg.get("residual"):
        skip = {
            "funie": "output = clip(input + correction) instead of tanh; output conv zero-initialised so training "
            "starts at the identity",
            "funie-up": "output = clip(input + correction) instead of tanh, identity start",
            "sesr": "enhanced_lr = clip(input + Δ), sesr = clip(bicubic↑(input) + Δ) instead of tanh; both output "
            "convs zero-initialised",
            "srdrm": "output = clip(bicubic↑(input) + detail) instead of tanh (VDSR-style global residual); output "
            "conv zero-initialised so training starts at bicubic",
        }[sp.family]
        wtxt += (
            "; deviation (global skip): " + skip + " — with 11–50 real training images and a 2-core CPU budget "
            "the published tanh head started far below the raw input / bicubic and did not reach it in time"
        )
    common = {
        "id": model_id,
        "version": "0.1.0",
        "kind": "onnx",
        "license": "MIT",
        "parameters": params,
        "source": "builtin",
        "training": {
            k: cfg.get(k)
            for k in (
                "steps_done",
                "steps",
                "batch",
                "patch",
                "data",
                "data_desc",
                "seed",
                "lr",
                "adv_weight",
                "content",
                "width",
                "bf16",
                "train_seconds_total",
                "init",
                "torch",
                "residual",
                "content_weight",
                "warmup",
                "ema",
            )
        },
        "precision_comparison": variants,
        "fidelity_floor_db": FIDELITY_DB,
        "notes": "Our own weights (MIT), trained on CPU in this repository with `seascope train`; "
        "not the authors' released weights (use `seascope import-weights` for those).",
        "references": [
            "Islam, M. J. (2021). Robot-to-Robot and Human-to-Robot Interaction in Underwater Robotics "
            "(PhD dissertation, University of Minnesota)."
        ],
    }
    if sp.family in ("funie", "funie-up"):
        card = {
            "name": "FUnIE-GAN" + (" (unpaired)" if sp.family == "funie-up" else ""),
            "task": "enhance",
            "architecture": "FUnIE-GAN generator, the released Keras graph topology (5 stride-2 conv encoder, "
            "4 Up2+conv decoder with skips, Keras-'same' padding, BN eps 1e-3)" + wtxt,
            "dissertation": "Chapter 5 (FUnIE-GAN, EUVP)",
            "inputs": [{"name": "image", "value_range": [-1, 1], "network_size": [256, 256], "resize": "tile"}],
            "outputs": [
                {
                    "name": "enhanced",
                    "kind": "image",
                    "shape": "(H, W, 3)",
                    "value_range": [-1, 1],
                    "onnx_output": 0,
                    "description": "enhanced image, same size as the input",
                }
            ],
            "tile_overlap": 32,
        }
    elif sp.family == "sesr":
        card = {
            "name": f"Deep SESR {sp.scale}×",
            "task": "sesr",
            "scale": sp.scale,
            "architecture": f"Deep SESR with FENet-{sp.fenet} (RDBs, global fusion, AAN saliency head, LR-enhanced "
            f"head, {sp.scale}× SESR head)"
            + wtxt
            + (
                ""
                if sp.scale == 2
                else f"; deviation: the {sp.scale}× head uses nearest ×{sp.scale} "
                "up-sampling in place of ×2 (layer details not released)"
            ),
            "dissertation": "Chapter 6 (Deep SESR, UFO-120)",
            "inputs": [{"name": "image", "value_range": [-1, 1], "resize": "none"}],
            "outputs": [
                {
                    "name": "enhanced_lr",
                    "kind": "image",
                    "shape": "(H, W, 3)",
                    "value_range": [-1, 1],
                    "onnx_output": 0,
                    "description": "enhanced image at input resolution",
                },
                {
                    "name": "sesr",
                    "kind": "image",
                    "shape": f"({sp.scale}H, {sp.scale}W, 3)",
                    "value_range": [-1, 1],
                    "onnx_output": 1,
                    "description": f"enhanced and {sp.scale}× super-resolved image",
                },
                {
                    "name": "saliency",
                    "kind": "score_map",
                    "shape": "(H, W)",
                    "value_range": [0, 1],
                    "dtype": "float32",
                    "onnx_output": 2,
                    "description": "saliency map (AAN head), input resolution",
                },
            ],
        }
    else:
        card = {
            "name": ("SRDRM-GAN" if sp.gan else "SRDRM") + f" {sp.scale}×",
            "task": "superres",
            "scale": sp.scale,
            "architecture": f"{'SRDRM-GAN generator' if sp.gan else 'SRDRM'}: {int(np.log2(sp.scale))} deep residual "
            f"multiplier block(s) (8 residual blocks each, nearest ×2 + conv), "
            f"{9 if sp.gan else 5}×{9 if sp.gan else 5} output conv" + ("" if cfg.get("residual") else ", tanh") + wtxt,
            "dissertation": "Chapter 8, 'Is a Standalone Super-resolution Module Useful?' (SRDRM, USR-248)",
            "inputs": [{"name": "image", "value_range": [-1, 1], "resize": "none"}],
            "outputs": [
                {
                    "name": "sr",
                    "kind": "image",
                    "shape": f"({sp.scale}H, {sp.scale}W, 3)",
                    "value_range": [-1, 1],
                    "onnx_output": 0,
                    "description": f"{sp.scale}× super-resolved image",
                }
            ],
        }
    card.update(common)
    card.update(extra)
    return card


def install(
    model_id: str, weights: Path, cfg: dict, results: dict, precision: str, path: Path, metrics: dict | None = None
) -> Path:
    """Copy one exported variant to app/models/<id>/model.onnx and write its card."""
    import shutil

    from app.store.files import sha256_file

    from .models.common import count_params

    dst_dir = MODELS_DIR / model_id
    dst_dir.mkdir(parents=True, exist_ok=True)
    dst = dst_dir / "model.onnx"
    shutil.copyfile(path, dst)
    net, _ = load_trained(model_id, weights)
    card = card_for(model_id, cfg, count_params(net), precision, results, {"metrics": metrics or {}})
    card["weights"] = {
        "file": "model.onnx",
        "sha256": sha256_file(dst),
        "bytes": dst.stat().st_size,
        "precision": precision,
        "format": "onnx",
    }
    card["precision_choice"] = (
        f"{precision}: int8 ships only when ≥ 1.3× faster than fp32 with ≥ {FIDELITY_DB:.0f} dB "
        "vs the fp32 output, fp16 (weights stored fp16, computed fp32) only when fp32 "
        "exceeds 30 MiB; timings: onnxruntime CPU, 2 threads, on a shared 2-core machine"
    )
    (dst_dir / "card.json").write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return dst_dir


def ship(model_id: str, weights: Path, work: Path = Path("/tmp/seascope-export"), metrics: dict | None = None) -> Path:
    """Export, compare precisions, install the chosen file with its card."""
    res, best, variants, cfg = export_all_variants(model_id, weights, work / model_id)
    return install(model_id, weights, cfg, res, best, variants[best], metrics)


def update_card(model_id: str, **fields) -> None:
    p = MODELS_DIR / model_id / "card.json"
    card = json.loads(p.read_text(encoding="utf-8"))
    for k, v in fields.items():
        if isinstance(v, dict) and isinstance(card.get(k), dict):
            card[k].update(v)
        else:
            card[k] = v
    p.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")


def main() -> None:  # python -m training.export MODEL WEIGHTS
    import sys

    d = ship(sys.argv[1], Path(sys.argv[2]))
    print(json.dumps(json.loads((d / "card.json").read_text())["precision_comparison"], indent=2))


if __name__ == "__main__":
    main()
