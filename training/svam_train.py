"""`seascope train-saliency`: SVAM-Net's two-step training on CPU (Islam 2021, Ch. 7, Table svam_tab_train).

Step 1 `--stage pretrain`: {e1:5 → SAM^td} with L_PT = BCE(Y_td). The dissertation pre-trains on
DUTS-TR + SUIM + UFO-120 (13,578 images); here on a cached set of the data engine's saliency task
(`synth.datasets.SyntheticDataset("saliency")`, rendered at 160×120, squashed to the network size
like inference does). Step 2 `--stage e2e` (`--init` = the step-1 weights): the whole SVAM-Net with
L_E2E (training/losses_saliency.py), Adam(3e-4, β1 0.5) as in the dissertation, on real masks
that are *not* the evaluation set — the 4 real-dev SUIM test images with saliency = HD|RO|FV|WR
(the SUIM saliency configuration), heavily augmented — mixed with the synthetic set
(`--real-share`). real-dev UFO-120 (the eval set) is never trained on; it is only *watched*
(val.csv), checkpoints are not selected by it.

Run dir (`--out`): ckpt.pt (model + optimiser + step + RNG, `--resume`), config.json, log.csv,
val.csv, loss.png, final.pt. Wall-clock budget `--max-minutes` stops with a checkpoint.
"""

from __future__ import annotations

import csv
import json
import random
import time
from pathlib import Path
from typing import Optional

import cv2
import numpy as np
import typer

SALIENT_SUIM = ("HD", "RO", "FV", "WR")


# -- data ----------------------------------------------------------------------------------------
def synth_cache(cache_dir: Path, n: int, size: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(X uint8 (n,S,S,3), Y uint8 (n,S,S) 0/1) of the data engine's saliency task, cached as .npz."""
    from synth.datasets import SyntheticDataset

    path = Path(cache_dir) / f"svam_synth_n{n}_s{size}_seed{seed}.npz"
    if path.exists():
        z = np.load(path)
        return z["x"], z["y"]
    ds = SyntheticDataset("saliency", n, (160, 120), seed)
    xs, ys = [], []
    for img, sal in ds:
        xs.append(cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA))
        ys.append(
            (cv2.resize(sal.astype(np.float32), (size, size), interpolation=cv2.INTER_LINEAR) >= 0.5).astype(np.uint8)
        )
    x, y = np.stack(xs), np.stack(ys)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, x=x, y=y)
    return x, y


def suim_saliency(mask_rgb: np.ndarray) -> np.ndarray:
    """SUIM RGB mask → binary saliency (HD, RO, FV, WR = 1), uint8 (H, W)."""
    from app.metrics.segmentation import SUIM_CODES, rgb_to_suim

    lab = rgb_to_suim(mask_rgb)
    return np.isin(lab, [SUIM_CODES.index(c) for c in SALIENT_SUIM]).astype(np.uint8)


def real_suim_items() -> list[tuple[np.ndarray, np.ndarray]]:
    """The real-dev SUIM images with their saliency masks (empty when ../shared is absent)."""
    from .data import REAL_DEV, list_images, read_rgb

    out = []
    for p in list_images(REAL_DEV / "suim" / "images"):
        m = REAL_DEV / "suim" / "masks" / (p.stem + ".bmp")
        if m.exists():
            out.append((read_rgb(p), suim_saliency(read_rgb(m))))
    return out


def ufo_eval_items(size: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, lrd image squashed to size², mask at the image size) — the evaluation set, watched only."""
    from .data import REAL_DEV, list_images, read_mask, read_rgb

    out = []
    for p in list_images(REAL_DEV / "ufo120" / "lrd"):
        img = read_rgb(p)
        m = REAL_DEV / "ufo120" / "mask" / p.name
        if m.exists():
            out.append((p.name, img, read_mask(m, (img.shape[1], img.shape[0]))))
    return out


def augment_pair(
    img: np.ndarray, mask: np.ndarray, size: int, rng: np.random.Generator, min_scale: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Random crop (area share ≥ `min_scale`, aspect 3:4–4:3), flip, brightness/contrast jitter, → size²."""
    h, w = mask.shape
    s = float(rng.uniform(min_scale, 1.0))
    ar = float(np.exp(rng.uniform(np.log(3 / 4), np.log(4 / 3))))
    ch_, cw = min(h, int(round(h * np.sqrt(s / ar)))), min(w, int(round(w * np.sqrt(s * ar))))
    y0, x0 = int(rng.integers(0, h - ch_ + 1)), int(rng.integers(0, w - cw + 1))
    img, mask = img[y0 : y0 + ch_, x0 : x0 + cw], mask[y0 : y0 + ch_, x0 : x0 + cw]
    if rng.random() < 0.5:
        img, mask = img[:, ::-1], mask[:, ::-1]
    img = cv2.resize(np.ascontiguousarray(img), (size, size), interpolation=cv2.INTER_AREA)
    mask = (cv2.resize(np.ascontiguousarray(mask).astype(np.float32), (size, size)) >= 0.5).astype(np.uint8)
    a, b = float(rng.uniform(0.8, 1.2)), float(rng.uniform(-20, 20))
    img = np.clip(img.astype(np.float32) * a + b, 0, 255).astype(np.uint8)
    return img, mask


def object_crop(
    img: np.ndarray, mask: np.ndarray, size: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Square crop (side 35–70 % of the shorter side) centred near a random salient pixel, → size².

    The synthetic renders hold small objects (≈3 % of the pixels) while real underwater SOD masks
    cover ≈10–50 %; zooming on objects brings the synthetic label statistics closer.
    """
    ys, xs = np.nonzero(mask)
    if len(ys) == 0:
        return augment_pair(img, mask, size, rng, 0.7)
    h, w = mask.shape
    side = int(min(h, w) * rng.uniform(0.35, 0.7))
    k = int(rng.integers(len(ys)))
    cy, cx = ys[k] + int(rng.integers(-side // 4, side // 4 + 1)), xs[k] + int(rng.integers(-side // 4, side // 4 + 1))
    y0, x0 = int(np.clip(cy - side // 2, 0, h - side)), int(np.clip(cx - side // 2, 0, w - side))
    return augment_pair(img[y0 : y0 + side, x0 : x0 + side], mask[y0 : y0 + side, x0 : x0 + side], size, rng, 0.9)


def to_input(imgs: np.ndarray) -> np.ndarray:
    """(N,H,W,3) uint8 → (N,3,H,W) float32 in [−1, 1] (x/127.5 − 1, architectures.md §6.4)."""
    return np.ascontiguousarray(imgs.astype(np.float32).transpose(0, 3, 1, 2) / 127.5 - 1.0)


class Batches:
    """Batches mixing the synthetic cache (flip/crop augmented) and real SUIM pairs (share `real_share`)."""

    def __init__(
        self,
        sx: np.ndarray,
        sy: np.ndarray,
        real: list,
        size: int,
        real_share: float,
        seed: int,
        zoom_share: float = 0.0,
    ) -> None:
        self.sx, self.sy, self.real, self.size, self.zoom_share = sx, sy, real, size, zoom_share
        self.real_share = real_share if real else 0.0
        self.rng = np.random.default_rng(seed)

    def __call__(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        xs, ys = [], []
        for _ in range(n):
            if self.rng.random() < self.real_share:
                img, m = self.real[int(self.rng.integers(len(self.real)))]
                img, m = augment_pair(img, m, self.size, self.rng, 0.35)
            else:
                i = int(self.rng.integers(len(self.sx)))
                if self.rng.random() < self.zoom_share:
                    img, m = object_crop(self.sx[i], self.sy[i], self.size, self.rng)
                else:
                    img, m = augment_pair(self.sx[i], self.sy[i], self.size, self.rng, 0.7)
            xs.append(img)
            ys.append(m)
        return to_input(np.stack(xs)), np.stack(ys)[:, None].astype(np.float32)


# -- evaluation while training ---------------------------------------------------------------------
def predict_maps(module, images: list[np.ndarray], size: int) -> list[np.ndarray]:
    """Run an inference module (N,3,S,S → N,1,S,S in [0,1]) per image; maps resized back, uint8."""
    import torch

    out = []
    with torch.no_grad():
        for img in images:
            x = torch.from_numpy(to_input(cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)[None]))
            p = module(x)[0, 0].numpy()
            p = cv2.resize(p, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_LINEAR)
            out.append(np.clip(np.rint(p * 255), 0, 255).astype(np.uint8))
    return out


def watch_scores(net, sets: dict[str, tuple[list, list]], size: int) -> dict[str, float]:
    """Fβmax / S-measure / MAE of both inference branches on each named (images, masks) set."""
    from app.metrics.saliency import evaluate_saliency_maps

    from .models.svam_net import SvamLight, SvamTopDown

    net.eval()
    row: dict[str, float] = {}
    for name, (imgs, masks) in sets.items():
        if not imgs:
            continue
        for tag, mod in (("td", SvamTopDown(net)), ("bu", SvamLight(net))):
            r = evaluate_saliency_maps(predict_maps(mod, imgs, size), masks)
            row.update(
                {
                    f"{name}_{tag}_fbeta": round(r["fbeta_max"], 4),
                    f"{name}_{tag}_smeasure": round(r["s_measure"], 4),
                    f"{name}_{tag}_mae": round(r["mae"], 4),
                }
            )
    net.train()
    return row


# -- the command -----------------------------------------------------------------------------------
def train_saliency(
    stage: str = typer.Option("e2e", help="pretrain (e1:5 → SAM_td, BCE) | e2e (whole SVAM-Net, L_E2E)"),
    out: Path = typer.Option(Path("runs/svam"), help="run directory"),
    init: Optional[Path] = typer.Option(None, help="start from these weights (final.pt/ckpt.pt of the pretrain stage)"),
    steps: int = typer.Option(4000, help="optimisation steps (the wall-clock budget usually ends the run first)"),
    batch: int = typer.Option(4, help="batch size (dissertation: 4)"),
    size: int = typer.Option(128, help="network input size (square; dissertation: 256)"),
    width: float = typer.Option(0.25, help="channel width multiplier (1.0 = the published SVAM-Net)"),
    lr: float = typer.Option(0.0, help="learning rate (0 = stage default: pretrain Adam 1e-3, e2e Adam 3e-4)"),
    n_synth: int = typer.Option(800, help="size of the cached synthetic saliency set"),
    real_share: float = typer.Option(0.5, help="e2e: share of batch items drawn from the real SUIM pairs"),
    zoom_share: float = typer.Option(0.5, help="e2e: share of synthetic items cropped around an object (object_crop)"),
    edge: str = typer.Option("abs", help="BLE edge map: abs (dissertation text) | relu (authors' code)"),
    seed: int = typer.Option(0, help="random seed"),
    threads: int = typer.Option(1, help="torch intra-op threads"),
    max_minutes: float = typer.Option(15.0, help="wall-clock budget in minutes (checkpointed stop; 0 = none)"),
    ckpt_every: int = typer.Option(50, help="checkpoint every N steps"),
    val_every: int = typer.Option(100, help="watch synthetic hold-out + real-dev UFO-120 every N steps (0 = never)"),
    resume: bool = typer.Option(False, help="continue from OUT/ckpt.pt"),
    cache: Path = typer.Option(Path("/tmp/svam/cache"), help="where the synthetic set is cached"),
) -> None:
    """Train SVAM-Net (pretrain or end-to-end stage) on CPU, resumable, with logs and plots."""
    import torch

    from . import losses_saliency as L
    from .models.common import count_params
    from .models.svam_net import SvamNet, init_weights
    from .runlog import append_csv_row

    if stage not in ("pretrain", "e2e"):
        raise typer.BadParameter("stage must be pretrain or e2e")
    torch.set_num_threads(threads)
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "ckpt.pt"
    lr = lr or (1e-3 if stage == "pretrain" else 3e-4)

    net = SvamNet(width)
    init_weights(net)
    if init is not None:
        sd = torch.load(init, map_location="cpu", weights_only=False)
        sd = sd.get("model", sd)
        own = net.state_dict()
        ok = {k: v for k, v in sd.items() if k in own and own[k].shape == v.shape}
        net.load_state_dict(ok, strict=False)
        typer.echo(f"initialised {len(ok)}/{len(own)} tensors from {init}", err=True)
    params = net.parameters() if stage == "e2e" else list(net.backbone.parameters()) + list(net.sam_td.parameters())
    opt = torch.optim.Adam(params, lr=lr, betas=(0.9, 0.999) if stage == "pretrain" else (0.5, 0.999))

    sx, sy = synth_cache(cache, n_synth, size, seed)
    hx, hy = synth_cache(cache, 32, size, seed + 1000)  # synthetic hold-out (other seed)
    real = real_suim_items() if stage == "e2e" else []
    batches = Batches(sx, sy, real, size, real_share, seed, zoom_share if stage == "e2e" else 0.0)
    ufo = ufo_eval_items(size)
    watch = {
        "synth": ([x for x in hx], [y.astype(bool) for y in hy]),
        "ufo": ([u[1] for u in ufo], [u[2] for u in ufo]),
    }
    cfg = {
        "stage": stage,
        "width": width,
        "size": size,
        "batch": batch,
        "steps": steps,
        "lr": lr,
        "optimizer": "Adam(β1 0.9)" if stage == "pretrain" else "Adam(β1 0.5)",
        "seed": seed,
        "n_synth": n_synth,
        "real_share": batches.real_share,
        "real_items": len(real),
        "edge": edge,
        "zoom_share": batches.zoom_share,
        "init": str(init) if init else None,
        "threads": threads,
        "max_minutes": max_minutes,
        "parameters": count_params(net),
        "torch": torch.__version__,
        "data": ("synthetic saliency set (synth.datasets 'saliency', 160×120 → %d², n=%d)" % (size, n_synth))
        + (f" + real-dev SUIM ×{len(real)} (HD|RO|FV|WR)" if real else ""),
    }
    start, prior_s = 0, 0.0
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        start, prior_s = int(ck["step"]), float(ck.get("train_seconds", 0.0))
        torch.set_rng_state(ck["torch_rng"])
        batches.rng.bit_generator.state = ck["np_rng"]
        typer.echo(f"resumed {stage} at step {start}", err=True)
    elif not resume:
        for f in ("log.csv", "val.csv"):
            (out / f).unlink(missing_ok=True)
    (out / "config.json").write_text(json.dumps(cfg, indent=2))

    t0 = time.time()

    def elapsed() -> float:
        return time.time() - t0 + prior_s

    def save_ckpt(step: int) -> None:
        tmp = ckpt_path.with_suffix(".tmp")
        torch.save(
            {
                "model": net.state_dict(),
                "opt": opt.state_dict(),
                "step": step,
                "train_seconds": elapsed(),
                "torch_rng": torch.get_rng_state(),
                "np_rng": batches.rng.bit_generator.state,
                "config": cfg,
            },
            tmp,
        )
        tmp.replace(ckpt_path)

    def val(step: int) -> None:
        r = {"step": step, "time_s": round(elapsed(), 1), **watch_scores(net, watch, size)}
        append_csv_row(out / "val.csv", r)
        typer.echo(json.dumps(r), err=True)

    log_f = open(out / "log.csv", "a", newline="")
    log_w = None
    net.train()
    step = start
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn(f"[bold]svam {stage}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
    ) as prog:
        task = prog.add_task("train", total=steps, completed=start, info="")
        while step < steps:
            if max_minutes > 0 and elapsed() > 60.0 * max_minutes:
                typer.echo(f"time budget of {max_minutes} min reached at step {step}", err=True)
                break
            x, y = (torch.from_numpy(a) for a in batches(batch))
            if stage == "pretrain":
                terms = L.pretrain_loss(net.pretrain_forward(x), y)
            else:
                terms = L.e2e_loss(net(x), y, edge)
            loss = terms["total"]
            if not torch.isfinite(loss):
                raise RuntimeError(f"non-finite loss at step {step}: {terms}")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            row = {
                "step": step,
                "time_s": round(elapsed(), 2),
                "lr": lr,
                **{k: round(float(v.detach()), 6) for k, v in terms.items()},
            }
            if log_w is None:
                log_w = csv.DictWriter(log_f, fieldnames=list(row))
                if log_f.tell() == 0:
                    log_w.writeheader()
            log_w.writerow(row)
            prog.update(task, advance=1, info=f"loss {row['total']:.4f}")
            if step % ckpt_every == 0:
                log_f.flush()
                save_ckpt(step)
                _plots(out)
            if val_every and step % val_every == 0:
                val(step)
    log_f.close()
    save_ckpt(step)
    if val_every and step % val_every != 0:
        val(step)
    cfg["steps_done"] = step
    cfg["train_seconds_total"] = round(elapsed(), 1)
    torch.save({"model": net.state_dict(), "config": cfg, "step": step}, out / "final.pt")
    (out / "config.json").write_text(json.dumps(cfg, indent=2))
    _plots(out)
    typer.echo(json.dumps(cfg))


def _plots(out: Path) -> None:
    from .plot import line_plot

    try:
        with open(out / "log.csv") as f:
            rows = list(csv.DictReader(f))
        if rows:
            keys = [k for k in rows[0] if k not in ("step", "time_s", "lr")]
            series = {k: ([float(r["step"]) for r in rows], [float(r[k]) for r in rows]) for k in keys[:6]}
            line_plot(out / "loss.png", series, title="SVAM-Net training loss terms (smoothed)", log_y=True, smooth=25)
    except (OSError, ValueError, KeyError):
        pass


def main() -> None:  # python -m training.svam_train --stage pretrain ...
    typer.run(train_saliency)


if __name__ == "__main__":
    main()
