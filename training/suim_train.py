"""`seascope train-suim`: train SUIM-Net (RSB or VGG) on the data engine's SUIM set (CPU, resumable).

Recipe (dissertation Ch. 8 SUIM-Net training; architectures.md §5.4) and our deviations:

- loss: binary cross-entropy on the 5 per-class sigmoid maps (RO, FV, HD, RI, WR — as in the
  authors' code) **plus** cross-entropy on the 8-class softmax head, summed (both heads share the
  trunk; the dissertation trains one 5-class or 1-channel model per run); ours: frequency-balanced
  weights (:func:`class_weights`) because the synthetic set is ~70 % sea-floor;
- data: ``synth.datasets.SyntheticDataset("suim", ...)`` renders (degraded image, 8-class map),
  rendered once at 320×256 and cached down-sampled to 160×128 (area / nearest) — real-dev/suim is
  the evaluation set and is never read here; augmentation: horizontal flip, zoom-in crops (objects
  in the renders are smaller than in real close-ups) and colour jitter (the authors used Keras
  rotation/shift/shear/zoom/flip);
- optimiser: Adam, β1 0.9 (code), lr 1e-3 cosine-decayed to 1e-5 — raised from the authors' 1e-4
  because the CPU budget allows only ~10³ steps instead of 50 × 5,000; batch 8 as in the code;
- input: RGB / 255; the network is fully convolutional and trained at half the published size
  (RSB 120×160, VGG 128×160); it is exported and evaluated at 240×320 / 256×320;
- width multiplier (default 0.25) for the CPU budget; VGG encoder randomly initialised (no
  ImageNet weights are available offline; the published model starts from ImageNet VGG-16).

The run directory holds ``ckpt.pt`` (model, optimiser, step, RNG, elapsed time; ``--resume``),
``config.json``, ``log.csv``, ``loss.png`` and ``final.pt``.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Optional

import cv2
import numpy as np
import typer

CACHE_SIZE = (320, 256)  # render size (W, H); cached at half of it
TRAIN_HW = {"rsb": (120, 160), "vgg": (128, 160), "mnv2": (192, 256)}
#: serving size (H, W) of the pretrained-encoder segmenter (SUIM-Net's are training.models.suim_net.INPUT_HW)
MNV2_HW = (240, 320)
MNV2_PRETRAINED = (
    Path(__file__).resolve().parents[1].parent
    / "shared"
    / "reference"
    / "pretrained"
    / "mobilenet_v2_imagenet_int8.tflite"
)


def serve_hw(arch: str) -> tuple[int, int]:
    from .models.suim_net import INPUT_HW

    return MNV2_HW if arch == "mnv2" else INPUT_HW[arch]


def build_net(arch: str, width: float, pretrained: Path | None = None):
    """SUIM-Net (rsb | vgg, at ``width``) or the MobileNetV2 + Lite R-ASPP segmenter (mnv2; its encoder
    read from the tflite file ``pretrained`` when given). All return {"c5", "c8"} logits."""
    if arch == "mnv2":
        from .models.mnv2_seg import MobileNetV2Seg, load_tflite_mobilenet_v2

        net = MobileNetV2Seg()
        if pretrained is not None:
            load_tflite_mobilenet_v2(net.encoder, pretrained)
        return net
    from .models.suim_net import SuimNet

    return SuimNet(arch, width, heads=("c5", "c8"))


def build_cache(path: Path, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Render `n` SUIM samples once and store them at half resolution: images (n,128,160,3) uint8,
    labels (n,128,160) uint8 in 0..7."""
    if path.exists():
        z = np.load(path)
        if len(z["images"]) >= n:
            return z["images"][:n], z["labels"][:n]
    from synth.datasets import SyntheticDataset

    ds = SyntheticDataset("suim", n=n, size=CACHE_SIZE, seed=seed)
    w, h = CACHE_SIZE[0] // 2, CACHE_SIZE[1] // 2
    imgs = np.zeros((n, h, w, 3), np.uint8)
    labs = np.zeros((n, h, w), np.uint8)
    for i in range(n):
        img, lab = ds[i]
        imgs[i] = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        labs[i] = cv2.resize(lab, (w, h), interpolation=cv2.INTER_NEAREST)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, images=imgs, labels=labs)
    return imgs, labs


def sample_batch(
    imgs: np.ndarray,
    labs: np.ndarray,
    batch: int,
    hw: tuple[int, int],
    rng: np.random.Generator,
    zoom: float = 2.5,
    jitter: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Random augmented batch: x (B,3,h,w) float32 in [0,1], labels (B,h,w) int64.

    Augmentation: horizontal flip; with p 0.7 a zoom-in crop (scale 1..`zoom`, image bilinear,
    labels nearest) so that objects appear at the larger sizes of real close-ups; with p 0.8 a
    colour jitter (per-channel gain 0.7–1.3, contrast 0.7–1.2) against the renderer's colours."""
    h, w = hw
    idx = rng.integers(0, len(imgs), batch)
    xs, ys = [], []
    for i in idx:
        s = float(rng.uniform(1.0, zoom)) if zoom > 1 and rng.random() < 0.7 else 1.0
        ch_, cw = min(imgs.shape[1], max(8, int(round(h / s)))), min(imgs.shape[2], max(8, int(round(w / s))))
        y0 = int(rng.integers(0, imgs.shape[1] - ch_ + 1))
        x0 = int(rng.integers(0, imgs.shape[2] - cw + 1))
        im, lb = imgs[i, y0 : y0 + ch_, x0 : x0 + cw], labs[i, y0 : y0 + ch_, x0 : x0 + cw]
        if (ch_, cw) != (h, w):
            im = cv2.resize(im, (w, h), interpolation=cv2.INTER_LINEAR)
            lb = cv2.resize(lb, (w, h), interpolation=cv2.INTER_NEAREST)
        if rng.random() < 0.5:
            im, lb = im[:, ::-1], lb[:, ::-1]
        x = im.astype(np.float32) / 255.0
        if jitter and rng.random() < 0.8:
            m = x.mean()
            x = (x - m) * float(rng.uniform(0.7, 1.2)) + m
            x = np.clip(x * rng.uniform(0.7, 1.3, 3).astype(np.float32), 0.0, 1.0)
        xs.append(x.transpose(2, 0, 1))
        ys.append(lb)
    return np.ascontiguousarray(np.stack(xs), np.float32), np.stack(ys).astype(np.int64)


def class_weights(labels: np.ndarray, cap: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Frequency-balancing weights from the training labels (ours; the synthetic set is ~70 % sea-floor):
    CE weights ∝ 1/√f normalised to a pixel-weighted mean of 1, and BCE positive weights √((1−f)/f) for
    the 5 channels, both capped at `cap`."""
    from .models.suim_net import FIVE_INDEX

    f = np.bincount(np.asarray(labels).ravel(), minlength=8)[:8].astype(np.float64)
    f = np.maximum(f / max(1.0, f.sum()), 1e-4)
    ce = 1.0 / np.sqrt(f)
    ce = np.minimum(ce / float((ce * f).sum()), cap)
    f5 = f[list(FIVE_INDEX)]
    pos = np.minimum(np.sqrt((1 - f5) / f5), cap)
    return ce.astype(np.float32), pos.astype(np.float32)


def suim_loss(out: dict, labels, five, ce_weight=None, pos_weight=None):
    """BCE on the 5 sigmoid maps + CE on the 8-class logits (optionally class-weighted); returns (total, terms)."""
    import torch.nn.functional as F

    pw = pos_weight.view(1, -1, 1, 1) if pos_weight is not None else None
    bce = F.binary_cross_entropy_with_logits(out["c5"], five, pos_weight=pw)
    ce = F.cross_entropy(out["c8"], labels, weight=ce_weight)
    return bce + ce, {"bce5": float(bce.detach()), "ce8": float(ce.detach())}


def train_suim(
    arch: str = typer.Argument(..., help="rsb | vgg"),
    width: float = typer.Option(0.25, help="channel width multiplier (1.0 = published)"),
    steps: int = typer.Option(1500, help="optimisation steps (the budget usually stops earlier)"),
    batch: int = typer.Option(8),
    lr: float = typer.Option(1e-3, help="Adam learning rate (cosine decay to 1 % of it)"),
    n_cache: int = typer.Option(640, help="synthetic SUIM samples rendered once and cached"),
    out: Path = typer.Option(Path("runs/suim"), help="run directory"),
    cache: Path = typer.Option(Path("runs/.cache/suim_320x256.npz"), help="cached synthetic set"),
    seed: int = typer.Option(0),
    max_minutes: float = typer.Option(18.0, help="wall-clock budget; stops checkpointed (0 = none)"),
    resume: bool = typer.Option(False, help="continue from OUT/ckpt.pt"),
    threads: int = typer.Option(1, help="torch intra-op threads"),
    ckpt_every: int = typer.Option(50),
    balance: bool = typer.Option(True, help="frequency-balanced class weights (CE) and positive weights (BCE)"),
    zoom: float = typer.Option(2.5, help="max zoom-in of the crop augmentation (1 = none)"),
    data: str = typer.Option(
        "synth",
        help="synth (data-engine renders) | real (../shared/data/train/suim, "
        "the 90 % train split; validation = training.suim_real)",
    ),
    train_size: str = typer.Option(
        "", help="training crop H,W (default: half the published size for synth, the published size for real)"
    ),
    init: Optional[Path] = typer.Option(None, help="start from a final.pt / ckpt.pt of the same arch and width"),
    pretrained: Path = typer.Option(MNV2_PRETRAINED, help="mnv2: the ImageNet MobileNetV2 tflite file for the encoder"),
    encoder_lr_scale: float = typer.Option(0.1, help="mnv2: encoder learning rate = lr × this (pretrained layers)"),
) -> None:
    """Train SUIM-Net_RSB / _VGG (5-class sigmoid + 8-class softmax heads) on synthetic or real SUIM data."""
    import torch

    from .models.suim_net import five_class_target
    from .plot import line_plot
    from .runlog import budget_fraction, open_csv_log
    from .schedule import cosine, set_lr

    if arch not in TRAIN_HW:
        raise typer.BadParameter("arch must be rsb, vgg or mnv2")
    if arch == "mnv2" and not Path(pretrained).is_file():
        raise typer.BadParameter(f"--pretrained {pretrained} not found (the ImageNet MobileNetV2 tflite file)")
    if data not in ("synth", "real"):
        raise typer.BadParameter("--data must be synth or real")
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    t_cache = time.time()
    if data == "real":
        from .suim_real import load_split

        h_pub, w_pub = serve_hw(arch)
        imgs, labs, _ = load_split("train", (w_pub, h_pub))
        hw = (h_pub, w_pub)
        data_desc = (
            f"real SUIM train split ({len(imgs)} images of ../shared/data/train/suim, md5(stem) % 10 != 0), "
            f"resized to {w_pub}x{h_pub}"
        )
    else:
        imgs, labs = build_cache(cache, n_cache, seed)
        hw = TRAIN_HW[arch]
        data_desc = (
            f"synth.datasets.SyntheticDataset('suim', n={n_cache}, size={CACHE_SIZE}, seed={seed}) cached at 160x128"
        )
    if train_size:
        try:
            hw = tuple(int(v) for v in train_size.split(","))  # type: ignore[assignment]
            assert len(hw) == 2
        except (ValueError, AssertionError):
            raise typer.BadParameter("--train-size must be H,W") from None
    typer.echo(f"data: {len(imgs)} samples ({time.time() - t_cache:.0f} s), crops {hw}", err=True)
    net = build_net(arch, width, pretrained if arch == "mnv2" and init is None else None)
    if init is not None:
        ck0 = torch.load(init, map_location="cpu", weights_only=False)
        net.load_state_dict(ck0["model"])
    if arch == "mnv2":  # the pretrained encoder moves slower than the new decoder
        groups = [
            {"params": list(net.encoder.parameters()), "lr_scale": encoder_lr_scale},
            {"params": list(net.decoder.parameters()), "lr_scale": 1.0},
        ]
    else:
        groups = [{"params": list(net.parameters()), "lr_scale": 1.0}]
    opt = torch.optim.Adam(groups, lr=lr, betas=(0.9, 0.999))
    rng = np.random.default_rng(seed)
    ce_w, pos_w = class_weights(labs)
    w_ce = torch.from_numpy(ce_w) if balance else None
    w_pos = torch.from_numpy(pos_w) if balance else None
    cfg = {
        "arch": arch,
        "width": width,
        "steps": steps,
        "batch": batch,
        "lr": lr,
        "n_cache": n_cache,
        "train_hw": list(hw),
        "seed": seed,
        "max_minutes": max_minutes,
        "threads": threads,
        "data": data_desc,
        "data_kind": data,
        "init": str(init) if init else None,
        "pretrained": (f"{Path(pretrained).name} (ImageNet-1k MobileNetV2, Apache-2.0)" if arch == "mnv2" else None),
        "encoder_lr_scale": encoder_lr_scale if arch == "mnv2" else None,
        "loss": "BCE(5 sigmoid maps) + CE(8-class softmax)" + (" class-balanced" if balance else ""),
        "ce_weights": [round(float(v), 3) for v in ce_w] if balance else None,
        "bce_pos_weights": [round(float(v), 3) for v in pos_w] if balance else None,
        "augmentation": f"flip, zoom-in crop 1..{zoom} (p 0.7), colour jitter (p 0.8)",
        "torch": torch.__version__,
    }
    ckpt_path, start, prior = out / "ckpt.pt", 0, 0.0
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        start, prior = int(ck["step"]), float(ck["train_seconds"])
        rng.bit_generator.state = ck["np_rng"]
        torch.set_rng_state(ck["torch_rng"])
        typer.echo(f"resumed at step {start}", err=True)
    else:
        (out / "log.csv").unlink(missing_ok=True)
    (out / "config.json").write_text(json.dumps(cfg, indent=2))
    t0 = time.time()

    def elapsed() -> float:
        return time.time() - t0 + prior

    def save(step: int) -> None:
        tmp = ckpt_path.with_suffix(".tmp")
        torch.save(
            {
                "model": net.state_dict(),
                "opt": opt.state_dict(),
                "step": step,
                "train_seconds": elapsed(),
                "np_rng": rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                "config": cfg,
            },
            tmp,
        )
        tmp.replace(ckpt_path)

    log_f, log_w = open_csv_log(out / "log.csv", ["step", "time_s", "lr", "total", "bce5", "ce8"])
    net.train()
    step = start
    while step < steps:
        frac = budget_fraction(step, steps, elapsed(), max_minutes)
        if frac is None:
            break
        lr_now = cosine(lr, frac)
        set_lr([opt], lr_now)
        for group in opt.param_groups:
            group["lr"] = lr_now * group.get("lr_scale", 1.0)
        x, y = sample_batch(imgs, labs, batch, hw, rng, zoom)
        xt, yt = torch.from_numpy(x), torch.from_numpy(y)
        loss, terms = suim_loss(net(xt), yt, torch.from_numpy(five_class_target(y)), w_ce, w_pos)
        if not torch.isfinite(loss):
            raise RuntimeError(f"non-finite loss at step {step}")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        log_w.writerow(
            {
                "step": step,
                "time_s": round(elapsed(), 1),
                "lr": f"{lr_now:.3g}",
                "total": round(float(loss.detach()), 5),
                **{k: round(v, 5) for k, v in terms.items()},
            }
        )
        if step % 10 == 0:
            log_f.flush()
            typer.echo(f"step {step} loss {float(loss):.4f} {elapsed():.0f}s", err=True)
        if step % ckpt_every == 0:
            save(step)
    log_f.close()
    save(step)
    cfg.update(steps_done=step, train_seconds_total=round(elapsed(), 1))
    torch.save({"model": net.state_dict(), "config": cfg, "step": step}, out / "final.pt")
    with open(out / "log.csv") as f:
        rows = list(csv.DictReader(f))
    if rows:
        st = [float(r["step"]) for r in rows]
        line_plot(
            out / "loss.png",
            {k: (st, [float(r[k]) for r in rows]) for k in ("total", "bce5", "ce8")},
            title=f"SUIM-Net {arch} x{width} training loss (smoothed)",
            log_y=True,
            smooth=25,
        )
    typer.echo(json.dumps(cfg))


# -- export ----------------------------------------------------------------------------------------

REFERENCES = [
    "Islam, Edge, Xiao, Luo, Mehtaz, Morse, Enan, Sattar: Semantic segmentation of underwater imagery: "
    "dataset and benchmark, IROS 2020"
]
MODEL_IDS = {"rsb": "suim-net-rsb", "vgg": "suim-net-vgg", "mnv2": "suim-mobilenetv2"}
DEVIATIONS = [
    "width multiplier {width} (every channel count x{width}) so that training fits a 1-thread CPU budget of "
    "<= 20 min; the published nets are width 1.0",
    "trained only on synthetic SUIM renders of the project's data engine (synth.datasets 'suim'), not on the "
    "SUIM train set (1,525 real images), and for {steps} steps of batch 8 instead of 50 x 5,000",
    "two heads on one trunk: the published 5-class sigmoid head (BCE, as the authors' code) and an 8-class softmax "
    "head (cross-entropy; ours) - trained jointly with the summed loss",
    "trained at half the published input size (fully convolutional), exported and served at the published size",
    "Adam lr 1e-3 with cosine decay (authors 1e-4) for the short schedule",
    "frequency-balanced class weights (CE) and BCE positive weights, zoom-in crops and colour jitter (ours) against "
    "the synthetic set's class imbalance (~70 % sea-floor) and small objects",
]


def ship(arch: str, weights: Path, models_dir: Path | None = None) -> Path:
    """Export a trained SUIM-Net (final.pt) to ``app/models/<id>/model.onnx`` (opset 17, fp32, fixed
    published input size) and write ``card.json`` (decoder ``suim``); returns the model folder."""
    import onnxruntime as ort
    import torch

    from training.export import to_fp16_storage

    from .models.suim_net import SuimExport

    ck = torch.load(weights, map_location="cpu", weights_only=False)
    cfg = ck["config"]
    net = build_net(arch, float(cfg["width"]))
    net.load_state_dict(ck["model"])
    net.eval()
    mid = MODEL_IDS[arch]
    folder = (models_dir or Path(__file__).resolve().parents[1] / "app" / "models") / mid
    folder.mkdir(parents=True, exist_ok=True)
    h, w = serve_hw(arch)
    path = folder / "model.onnx"
    wrapper = SuimExport(net).eval()  # export restores the wrapper's mode: it must be eval, not train
    with torch.no_grad():
        torch.onnx.export(
            wrapper,
            (torch.zeros(1, 3, h, w),),
            str(path),
            input_names=["input"],
            output_names=["probs5", "probs8"],
            opset_version=17,
            dynamo=False,
            do_constant_folding=True,
        )
    # fidelity of fp16 storage (recorded; fp32 is shipped: it is small enough)
    rng = np.random.default_rng(0)
    x = rng.random((1, 3, h, w), dtype=np.float32)
    fp16 = Path("/tmp") / f"{mid}-fp16.onnx"
    to_fp16_storage(path, fp16)
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    s32 = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    s16 = ort.InferenceSession(str(fp16), so, providers=["CPUExecutionProvider"])
    o32, o16 = s32.run(None, {"input": x}), s16.run(None, {"input": x})
    with torch.no_grad():
        ref = wrapper(torch.from_numpy(x))
    t0 = time.time()
    for _ in range(3):
        s32.run(None, {"input": x})
    ms = (time.time() - t0) / 3 * 1000
    from app.inference.card import ModelCard
    from app.store.files import sha256_file

    desc = describe(arch, net, cfg)
    pretrained = desc.pop("pretrained", None)
    licence = desc.pop("licence_note", None)
    card_path = folder / "card.json"
    old = json.loads(card_path.read_text()) if card_path.exists() else {}
    card = {
        "id": mid,
        "name": desc.pop("name"),
        "task": "segment",
        "version": "0.2.0" if cfg.get("data_kind") == "real" else "0.1.0",
        "kind": "onnx",
        "decoder": "suim",
        **desc,
        "inputs": [{"name": "image", "value_range": [0.0, 1.0], "network_size": [w, h], "resize": "resize"}],
        "outputs": [
            {
                "name": "mask",
                "kind": "mask",
                "shape": "(H, W, 3)",
                "dtype": "uint8",
                "value_range": [0.0, 255.0],
                "description": "SUIM RGB codes (BW 000, HD 001, PF 010, WR 011, RO 100, RI 101, FV 110, SR 111) "
                "at the input size",
            },
            {
                "name": "classes",
                "kind": "json",
                "dtype": "json",
                "description": "[{code, name, rgb, share}] pixel share of each class the head outputs",
            },
        ],
        "params": {"classes": 8, "threshold": 0.5},
        "weights": {
            "file": "model.onnx",
            "sha256": sha256_file(path),
            "bytes": path.stat().st_size,
            "precision": "fp32",
            "format": "onnx",
        },
        "training": {**cfg, "weights": str(weights), **({"pretrained": pretrained} if pretrained else {})},
        "metrics": {k: v for k, v in old.get("metrics", {}).items() if k != "validation"},
        "license": licence
        or "MIT (code and weights; trained on the SUIM dataset, whose authors' research terms apply)",
        "references": REFERENCES,
        "dissertation": "Chapter 8, 'Semantic Segmentation of Underwater Imagery' (SUIM-Net and the segmenters it is "
        "benchmarked against)",
        "notes": (
            "Metrics: `metrics.validation` is the held-out 10 % of the real SUIM training set "
            "(training.suim_real; `python -m training.validation segment ID`), `real_dev_*` the 4 real-dev SUIM "
            "test images (`seascope eval suim`)."
        ),
        "onnx": {
            "opset": 17,
            "input": f"input (1, 3, {h}, {w}) float32 RGB in [0, 1]",
            "outputs": ["probs5 (1, 5, H, W) sigmoid RO, FV, HD, RI, WR", "probs8 (1, 8, H, W) softmax SUIM order"],
            "max_abs_diff_vs_torch": float(max(np.abs(o - r.numpy()).max() for o, r in zip(o32, ref))),
            "fp16_storage_max_abs_diff": float(max(np.abs(a - b).max() for a, b in zip(o32, o16))),
            "fp16_bytes": fp16.stat().st_size,
            "fp32_bytes": path.stat().st_size,
            "ms_per_frame_cpu_1_thread": round(ms, 1),
        },
    }
    ModelCard.model_validate(card)  # the card is the contract: fail here, not when the app loads it
    if arch == "mnv2":  # the derived weights carry the pretrained file's licence text
        import shutil

        shutil.copyfile(MNV2_PRETRAINED.parent / "licences" / "mobilenet_v2_imagenet_int8.LICENSE", folder / "LICENSE")
    tmp = card_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n")
    tmp.replace(card_path)
    fp16.unlink(missing_ok=True)
    return folder


REAL_DEVIATIONS = [
    "trained on the real SUIM train/val images of ../shared/data/train/suim (1,493, minus a held-out 10 % "
    "validation split, training.suim_real) for {steps} steps of batch {batch} at {crop} crops, not 50 x 5,000",
    "two heads on one trunk: the published 5-class sigmoid head (BCE, as the authors' code) and an 8-class softmax "
    "head (cross-entropy; ours) - trained jointly with the summed loss",
    "Adam lr {lr} with cosine decay (authors 1e-4) for the short schedule; frequency-balanced class weights (ours)",
]


def describe(arch: str, net, cfg: dict) -> dict:
    """Name, architecture, parameter counts and deviations of a trained segmenter for its card."""
    from .models.common import count_params
    from .models.suim_net import param_count

    h, w = serve_hw(arch)
    real = cfg.get("data_kind") == "real"
    fmt = {
        "width": cfg.get("width"),
        "steps": cfg.get("steps_done"),
        "batch": cfg.get("batch"),
        "crop": "x".join(str(v) for v in cfg.get("train_hw", [])),
        "lr": cfg.get("lr"),
    }
    if arch == "mnv2":
        return {
            "name": "SUIM MobileNetV2 + Lite R-ASPP",
            "architecture": (
                "ImageNet MobileNetV2 1.0 encoder (BN folded, conv+bias+ReLU6; blocks 1-17, stride 8/16/32 "
                "taps) + Lite R-ASPP decoder (MobileNetV3 paper 6.3) with the SUIM-Net 5-class sigmoid and "
                f"8-class softmax heads; input {w}x{h} RGB/255, ImageNet normalisation inside the graph"
            ),
            "parameters": count_params(net),
            "pretrained": {
                "file": "mobilenet_v2_imagenet_int8.tflite",
                "sha256_16": "2778683128d56fe4",
                "what": "torchvision MobileNetV2 1.0, ImageNet-1k, int8 per-channel, BN folded",
                "source": "tensorflow/tflite-micro (third_party/xtensa/examples/pytorch_to_tflite)",
                "licence": "Apache-2.0",
                "dequantised": "(q - zero_point) x scale per output channel",
            },
            "deviations": [
                "not a dissertation model: a pretrained-encoder segmenter of the kind Ch. 8 benchmarks SUIM-Net "
                "against (DeepLabV3 / PSPNet / FCN with ImageNet encoders), here MobileNetV2 + Lite R-ASPP for the CPU",
                "encoder weights come from an int8 post-training-quantised file (dequantised; BN folded), fine-tuned "
                "in fp32 at lr x{scale} of the decoder's".format(scale=cfg.get("encoder_lr_scale")),
            ]
            + [d.format(**fmt) for d in REAL_DEVIATIONS[:1] + REAL_DEVIATIONS[1:]],
            "licence_note": "Apache-2.0",  # derived from the Apache-2.0 MobileNetV2 weights: LICENSE goes in the folder
        }
    w_ = float(cfg["width"])
    deviations = (
        [d.format(**fmt) for d in REAL_DEVIATIONS]
        if real
        else [d.format(width=w_, steps=cfg.get("steps_done")) for d in DEVIATIONS]
    )
    deviations.insert(0, DEVIATIONS[0].format(width=w_))
    if real and len(deviations) > 1 and deviations[1].startswith("width"):
        deviations.pop(1)
    if arch == "vgg":
        deviations.append(
            "VGG-16 encoder: no ImageNet VGG-16 offline"
            + (f"; initialised from {cfg['init_note']}" if cfg.get("init_note") else "; randomly initialised")
        )
    return {
        "name": f"SUIM-Net {arch.upper()}",
        "architecture": (
            f"SUIM-Net_{arch.upper()} (architectures.md §5.{2 if arch == 'rsb' else 3}), width x{w_}, "
            "shared trunk + 5-class sigmoid head (RO, FV, HD, RI, WR) + 8-class softmax head; "
            f"input {w}x{h} RGB/255"
        ),
        "parameters": count_params(net),
        "parameters_single_head": {
            "5": param_count(arch, 5, w_),
            "8": param_count(arch, 8, w_),
            "1": param_count(arch, 1, w_),
        },
        "parameters_published": {
            "5": param_count(arch, 5),
            "8": param_count(arch, 8),
            "1": param_count(arch, 1),
            "dissertation": "3.864 M" if arch == "rsb" else "12.219 M",
        },
        "deviations": deviations,
    }


def record_metrics(model_id: str, key: str, result: dict, models_dir: Path | None = None) -> None:
    """Store one `eval suim` result (a SuimEvalResult dump) under ``metrics[key]`` of the card."""
    p = (models_dir or Path(__file__).resolve().parents[1] / "app" / "models") / model_id / "card.json"
    meta = json.loads(p.read_text())
    meta.setdefault("metrics", {})[key] = result
    p.write_text(json.dumps(meta, indent=2))


def install_fp16_if_faithful(model_id: str, floor: float = 0.002, models_dir: Path | None = None) -> dict:
    """Ship a segmenter as fp16 storage (half the file) when that keeps its validation score: both files are
    scored on the held-out real SUIM split (training.validation), and fp16 is installed only if its 5-class mean
    F is within ``floor`` of fp32's. The comparison goes into the card's ``precision_comparison``."""
    import shutil
    import tempfile

    from app.store.files import sha256_file
    from training.export import to_fp16_storage

    from .validation import measure

    folder = (models_dir or Path(__file__).resolve().parents[1] / "app" / "models") / model_id
    card_path = folder / "card.json"
    fp32 = folder / "model.onnx"
    with tempfile.TemporaryDirectory(prefix="fp16-") as tmp:
        fp16 = to_fp16_storage(fp32, Path(tmp) / "model.onnx")
        keep = Path(tmp) / "fp32.onnx"
        shutil.copy2(fp32, keep)
        s32 = measure("segment", [model_id], Path(tmp) / "val")[model_id]
        card = json.loads(card_path.read_text())

        def set_weights(path: Path, precision: str) -> None:
            card["weights"].update(sha256=sha256_file(path), bytes=path.stat().st_size, precision=precision)
            card_path.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n")

        shutil.copy2(fp16, fp32)
        set_weights(fp32, "fp16")
        s16 = measure("segment", [model_id], Path(tmp) / "val")[model_id]
        ok = s32["score"] - s16["score"] <= floor
        comparison = {
            "split": s32["split"],
            "floor_mean_f5": floor,
            "fp32": {k: s32[k] for k in ("score", "miou5", "mean_f8", "miou8")},
            "fp16_storage": {k: s16[k] for k in ("score", "miou5", "mean_f8", "miou8")},
            "fp32_bytes": keep.stat().st_size,
            "fp16_bytes": fp16.stat().st_size,
            "shipped": "fp16" if ok else "fp32",
        }
        if not ok:
            shutil.copy2(keep, fp32)
            set_weights(fp32, "fp32")
        card = json.loads(card_path.read_text())
        card["precision_comparison"] = comparison
        card["precision_choice"] = (
            f"fp16 storage: validation 5-class mean F {s16['score']} vs fp32 {s32['score']} (floor {floor})"
            if ok
            else "fp32: fp16 storage fell below the floor"
        )
        card_path.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n")
    return comparison
