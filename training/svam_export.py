"""Export the two SVAM-Net inference branches (Islam 2021, Ch. 7 "SVAM-Net Inference") to ONNX and ship them.

* `svam-net`: e1:5 → SAM^td → RRM (Y_tdr); `svam-net-light`: e1:5 → SAM^bu (σ(S_bu)).
* Both graphs end with the authors' post-processing (values < 0.2 → 0, ÷ per-image max) and
  take a fixed `1×3×S×S` tensor in [−1, 1] (S = the training size); the card says `resize:
  "resize"`, so `OnnxModel` squashes any input to S×S and resizes the map back to the input size;
  the `saliency` output is declared `kind: image, value_range [0, 1]` → an 8-bit `(H, W)` map.
* fp32 / fp16-storage / static int8 are compared as in `training/export.py` (`choose`).

Usage: `python -m training.svam_export RUN/final.pt [--size 128]`.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np

from .data import REPO, list_images, read_rgb
from .export import FIDELITY_DB, _session, choose, to_fp16_storage, to_int8

MODELS_DIR = REPO / "app" / "models"
IDS = ("svam-net", "svam-net-light")


def load_net(weights: Path):
    import torch

    from .models.svam_net import SvamNet

    ck = torch.load(weights, map_location="cpu", weights_only=False)
    cfg = ck.get("config", {})
    net = SvamNet(float(cfg.get("width", 1.0)))
    net.load_state_dict(ck["model"])
    return net.eval(), cfg


def branch(net, model_id: str, post: bool = True):
    from .models.svam_net import SvamLight, SvamTopDown

    return (SvamTopDown if model_id == "svam-net" else SvamLight)(net, post=post).eval()


def export_onnx(module, path: Path, size: int) -> Path:
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    with torch.no_grad():
        torch.onnx.export(
            module,
            (torch.zeros(1, 3, size, size),),
            str(path),
            input_names=["input"],
            output_names=["saliency"],
            opset_version=17,
            dynamo=False,
            do_constant_folding=True,
        )
    return path


def frames(size: int, n: int, seed: int) -> list[np.ndarray]:
    """Network inputs from the project's own sample_media stills (random-noise fallback)."""
    import cv2

    imgs = [read_rgb(p) for d in ("degraded", "clean") for p in list_images(REPO / "sample_media" / "stills" / d)]
    rng = np.random.default_rng(seed)
    if not imgs:
        imgs = [rng.integers(0, 255, (240, 320, 3), dtype=np.uint8) for _ in range(4)]
    out = []
    for k in range(n):
        img = imgs[(k + seed) % len(imgs)]
        h, w = img.shape[:2]
        f = float(rng.uniform(0.5, 1.0))
        ch, cw = int(h * f), int(w * f)
        y, x = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
        crop = cv2.resize(img[y : y + ch, x : x + cw], (size, size), interpolation=cv2.INTER_AREA)
        out.append(np.ascontiguousarray((crop.astype(np.float32) / 127.5 - 1.0).transpose(2, 0, 1)[None]))
    return out


def compare(variants: dict[str, Path], evalf: list[np.ndarray], repeats: int = 10) -> dict:
    """ms/frame (median, onnxruntime 2 threads) and min PSNR of the 8-bit map vs fp32."""
    sess = {k: _session(p) for k, p in variants.items()}
    ref = [sess["fp32"].run(None, {"input": x})[0] for x in evalf]
    res = {}
    for k, s in sess.items():
        s.run(None, {"input": evalf[0]})
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            s.run(None, {"input": evalf[0]})
            ts.append((time.perf_counter() - t0) * 1000)
        ps, mad = [], 0.0
        for x, r in zip(evalf, ref):
            o = s.run(None, {"input": x})[0]
            a, b = np.rint(np.clip(o, 0, 1) * 255), np.rint(np.clip(r, 0, 1) * 255)
            mse = float(np.mean((a - b) ** 2))
            ps.append(200.0 if mse == 0 else 10 * np.log10(255.0**2 / mse))
            mad = max(mad, float(np.abs(o - r).max()))
        res[k] = {
            "ms_per_frame": round(float(np.median(ts)), 2),
            "psnr_vs_fp32_db": round(min(min(ps), 200.0), 2),
            "max_abs_diff_vs_fp32": round(mad, 5),
            "bytes": variants[k].stat().st_size,
            "bench_input": list(evalf[0].shape),
        }
    return res


def card_for(model_id: str, cfg: dict, params: int, size: int) -> dict:
    light = model_id == "svam-net-light"
    width = float(cfg.get("width", 1.0))
    arch = (
        "SVAM-Net Light: VGG-16 e1–e5 (to conv5_3) → SAM^bu (add(pool4, conv5_3), bilinear ×4, 2 conv 256 "
        "ReLU, bilinear ×4, conv 1, sigmoid)"
        if light
        else "SVAM-Net (top-down inference): VGG-16 e1–e5 → SAM^td (d5→d2 with asymmetric skips e4~d5 … e1~d2, "
        "Up2, conv 128) → RRM (2 residual conv–BN–ReLU blocks + conv, added to r1) → conv 1, sigmoid"
    )
    arch += f"; narrowed CPU-trainable variant, width ×{width} (all channel counts ×{width})" if width != 1.0 else ""
    full_params = {"svam-net": 24973121, "svam-net-light": 16486977}[model_id]
    return {
        "id": model_id,
        "name": "SVAM-Net Light" if light else "SVAM-Net",
        "task": "saliency",
        "version": "0.1.0",
        "kind": "onnx",
        "license": "MIT",
        "source": "builtin",
        "architecture": arch,
        "parameters": params,
        "parameters_published_architecture": full_params,
        "dissertation": "Chapter 7 (SVAM-Net, saliency-guided visual attention modeling; USOD)",
        "inputs": [{"name": "image", "value_range": [-1, 1], "network_size": [size, size], "resize": "resize"}],
        "outputs": [
            {
                "name": "saliency",
                "kind": "image",
                "shape": "(H, W)",
                "dtype": "uint8",
                "value_range": [0, 1],
                "onnx_output": 0,
                "description": "saliency map, 8-bit, input size (values < 0.2 zeroed, "
                "normalised by the per-image maximum, as the authors' inference)",
            }
        ],
        "training": {
            k: cfg.get(k)
            for k in (
                "stage",
                "data",
                "width",
                "size",
                "batch",
                "lr",
                "optimizer",
                "steps_done",
                "train_seconds_total",
                "seed",
                "real_share",
                "zoom_share",
                "edge",
                "init",
                "threads",
                "torch",
            )
        },
        "deviations": [
            f"width ×{width}: every channel count scaled (CPU training budget); the width-1.0 graph reproduces the "
            f"published {full_params:,} parameters (tests/training/test_svam_net.py)",
            f"network input {size}×{size} instead of 256×256 (CPU budget); inputs are squashed to it and the map is "
            "resized back to the input size",
            "no ImageNet-initialised VGG-16 (none available offline): He-normal initialisation, trained from scratch",
            "step 1 (backbone + SAM_td pre-training, BCE on Y_td) on the data engine's synthetic saliency renders "
            "instead of DUTS-TR + SUIM + UFO-120 (13,578 images), with Adam(1e-3) instead of SGD(1e-2, 0.9, ×0.5 "
            "every 8 epochs) for a minutes-long from-scratch run; far fewer steps than 90 epochs",
            "step 2 (end-to-end, L_E2E with the dissertation's λ's, Adam 3e-4 β1 0.5, batch 4) on the 4 real-dev "
            "SUIM images (saliency = HD|RO|FV|WR, augmented) mixed with object-centred crops of the synthetic set, "
            "instead of SUIM + UFO-120 train (3,025 images) for 50 epochs",
            "BLE edge maps use |tanh(Laplacian ∗ Y)| as the text writes (the authors' code uses ReLU(tanh(·)))",
            "the text's standalone 'DeConv' after d2 is nearest ×2 up-sampling, as in the released graph",
            "the authors' inference post-processing (< 0.2 → 0, ÷ per-image max) is part of the ONNX graph",
        ],
        "notes": "Our own weights (MIT), trained on CPU in this repository with `seascope train-saliency` (two "
        "runs: --stage pretrain, then --stage e2e --init); not the authors' released weights. Trained "
        "for minutes, not GPU-days: expect far lower scores than the dissertation's.",
        "references": [
            "Islam, M. J. (2021). Robot-to-Robot and Human-to-Robot Interaction in Underwater Robotics "
            "(PhD dissertation, University of Minnesota), Ch. 7.",
            "Islam, Wang, Sattar: SVAM: Saliency-guided Visual Attention Modeling by Autonomous Underwater "
            "Robots (arXiv 2011.06252).",
        ],
    }


def ship(
    weights: Path, work: Path = Path("/tmp/svam/export"), size: int | None = None, extra: dict | None = None
) -> list[Path]:
    """Export both branches, compare precisions, copy the chosen file + card into app/models/<id>/."""
    from app.store.files import sha256_file

    from .models.common import count_params

    net, cfg = load_net(weights)
    size = size or int(cfg.get("size", 256))
    calib, evalf = frames(size, 8, 0), frames(size, 4, 100)
    dirs = []
    for mid in IDS:
        mod = branch(net, mid)
        fp32 = export_onnx(mod, work / f"{mid}.fp32.onnx", size)
        variants = {"fp32": fp32, "fp16": to_fp16_storage(fp32, work / f"{mid}.fp16.onnx")}
        try:
            variants["int8"] = to_int8(fp32, work / f"{mid}.int8.onnx", calib)
        except Exception as exc:  # noqa: BLE001 - report and ship fp32/fp16
            print(f"int8 quantisation failed for {mid}: {exc}")
        res = compare(variants, evalf)
        best = choose(res)
        d = MODELS_DIR / mid
        d.mkdir(parents=True, exist_ok=True)
        dst = d / "model.onnx"
        shutil.copyfile(variants[best], dst)
        card = card_for(mid, cfg, count_params(mod), size)
        card["precision_comparison"] = res
        card["fidelity_floor_db"] = FIDELITY_DB
        card["precision_choice"] = (
            f"{best}: int8 ships only when ≥ 1.3× faster than fp32 with ≥ {FIDELITY_DB:.0f} dB "
            "vs the fp32 map, fp16 storage only when fp32 exceeds 30 MiB (training/export.choose)"
        )
        card["weights"] = {
            "file": "model.onnx",
            "sha256": sha256_file(dst),
            "bytes": dst.stat().st_size,
            "precision": best,
            "format": "onnx",
        }
        if cfg.get("init") and Path(cfg["init"]).is_file():
            import torch

            pre = torch.load(cfg["init"], map_location="cpu", weights_only=False).get("config", {})
            card["training"]["pretrain"] = {
                k: pre.get(k)
                for k in (
                    "stage",
                    "data",
                    "lr",
                    "optimizer",
                    "batch",
                    "size",
                    "steps_done",
                    "train_seconds_total",
                    "seed",
                )
            }
        card.update((extra or {}).get(mid, {}))
        (d / "card.json").write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
        dirs.append(d)
    return dirs


def update_card(model_id: str, **fields) -> None:
    p = MODELS_DIR / model_id / "card.json"
    card = json.loads(p.read_text(encoding="utf-8"))
    card.update(fields)
    p.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")


#: Ch. 7, Table svam_tab_quan_uw (a), UFO-120 test set (120 images).
DISSERTATION_UFO120 = {
    "table": "Ch. 7, Table svam_tab_quan_uw (a), UFO-120 test set",
    "SVAM-Net": {"fbeta_max": 0.8919, "s_measure": 0.8808, "mae": 0.0475},
    "SVAM-Net Light": {"fbeta_max": 0.8428, "s_measure": 0.8613, "mae": 0.0663},
    "Deep SESR": {"fbeta_max": 0.4631, "s_measure": 0.5146, "mae": 0.3437},
}


def record_metrics(
    models: tuple[str, ...] = ("svam-net", "svam-net-light", "spectral-residual", "deep-sesr-2x"),
) -> dict:
    """Score the shipped models (and baselines) on real-dev UFO-120 and write the numbers into both cards."""
    from app.inference.registry import Registry
    from app.metrics.saliency_eval import default_real_dev, evaluate_models

    rd = default_real_dev() / "ufo120"
    rep = evaluate_models(Registry(intra_op_threads=2), list(models), rd / "lrd", rd / "mask")
    table = {
        m.model: (
            {k: getattr(m, k) for k in ("n", "fbeta_max", "s_measure", "mae", "mean_fbeta_curve_max", "ms_per_image")}
            if m.status == "ok"
            else {"status": m.status}
        )
        for m in rep.models
    }
    for mid in IDS:
        update_card(
            mid,
            metrics={
                "eval_set": "real-dev UFO-120 (11 lrd 320×240 images + saliency masks thresholded at 128), never trained on",
                "protocol": "seascope eval saliency --model …: Fβmax (β²=0.3, max of the mean PR curve over 256 "
                "thresholds), S-measure (α=0.5, Fan et al.), MAE; maps scored at the mask size",
                "ours": table.get(mid),
                "same_set": table,
                "dissertation": DISSERTATION_UFO120,
            },
        )
    return table


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", type=Path)
    ap.add_argument("--size", type=int, default=None)
    ap.add_argument("--no-metrics", action="store_true", help="skip the real-dev UFO-120 evaluation")
    a = ap.parse_args()
    for d in ship(a.weights, size=a.size):
        print(d, json.dumps(json.loads((d / "card.json").read_text())["precision_comparison"]))
    if not a.no_metrics:
        print(json.dumps(record_metrics(), indent=2))


if __name__ == "__main__":
    main()
