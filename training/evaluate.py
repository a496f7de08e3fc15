"""`eval_restoration`: PSNR / SSIM / UIQM of SR / SESR / enhancement models on real-dev folders.

Runs the *shipped* model through the registry (the product's ONNX path) and compares with the
raw input (enhancement) or bicubic up-sampling (SR / SESR). Protocol: PSNR on the 8-bit
luminance channel, SSIM on RGB (``app.metrics.image_quality.paired_quality``); enhancement at
256×256 (the authors' convention), SR/SESR at the reference's native size; UIQM of the output.
SESR also scores the saliency map against the mask (Fβ^max with β² = 0.3, MAE; masks
thresholded at 128) and the LR-enhanced output against the reference down-sampled to LR size.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from .data import REAL_DEV, list_images, read_mask, read_rgb, resize


def _mean(v: list[float]) -> float:
    return float(np.mean(v)) if v else float("nan")


def evaluate_model(model_id: str, input_dir: Path, ref_dir: Path, mask_dir: Path | None = None,
                   threads: int = 2, limit: int = 0, backend: str | None = None) -> dict:
    """`backend`: pin the serving backend (e.g. ``onnxruntime:fp32`` = run the shipped file as it is);
    None = the engine's automatic selection, what a user gets by default."""
    from app.inference.registry import Registry
    from app.inference.selection import Selector
    from app.metrics.image_quality import paired_quality
    from app.metrics.uiqm import uiqm

    reg = Registry(intra_op_threads=threads, selector=Selector(backend=backend) if backend else None)
    card = reg.card(model_id)
    mdl = reg.get(model_id)
    task = card.task
    scale = int(getattr(card, "scale", 1) or 1)
    rows = []
    files = list_images(input_dir)
    if limit:
        files = files[:limit]
    sal_pred, sal_gt = [], []
    for p in files:
        refp = ref_dir / p.name
        if not refp.exists():
            continue
        x, ref = read_rgb(p), read_rgb(refp)
        lr_size = (max(1, round(ref.shape[1] / scale)), max(1, round(ref.shape[0] / scale)))
        derived = task == "sesr" and scale > 1 and abs(x.shape[1] - lr_size[0]) > 1
        if derived:  # UFO-120 dev holds only the 2× LR (lrd): 3×/4× LR = lrd ↓ PIL bicubic to HR / scale
            x = resize(x, lr_size)
        out = mdl.predict(x)
        row: dict = {"name": p.name, "lr_derived": derived}
        if task == "enhance":
            pred = out["enhanced"]
            q, b = paired_quality(pred, ref), paired_quality(x, ref)
            row.update(psnr=q["psnr"], ssim=q["ssim"], uiqm=uiqm(pred, (256, 256))["uiqm"],
                       input_psnr=b["psnr"], input_ssim=b["ssim"], input_uiqm=uiqm(x, (256, 256))["uiqm"])
        else:
            key = "sr" if task == "superres" else "sesr"
            pred = out[key]
            if pred.shape[:2] != (x.shape[0] * scale, x.shape[1] * scale):
                raise AssertionError(f"{model_id}: output {pred.shape} is not {scale}× input {x.shape}")
            if pred.shape != ref.shape:  # e.g. LR sizes that do not divide the HR size
                pred = resize(pred, (ref.shape[1], ref.shape[0]))
            bic = resize(x, (ref.shape[1], ref.shape[0]))
            q, b = paired_quality(pred, ref, size=None), paired_quality(bic, ref, size=None)
            row.update(psnr=q["psnr"], ssim=q["ssim"], uiqm=uiqm(pred)["uiqm"],
                       bicubic_psnr=b["psnr"], bicubic_ssim=b["ssim"], bicubic_uiqm=uiqm(bic)["uiqm"])
            if task == "sesr":
                lr_ref = resize(ref, (x.shape[1], x.shape[0]))
                e = paired_quality(out["enhanced_lr"], lr_ref, size=None)
                e0 = paired_quality(x, lr_ref, size=None)
                row.update(enhanced_lr_psnr=e["psnr"], enhanced_lr_ssim=e["ssim"],
                           input_lr_psnr=e0["psnr"], input_lr_ssim=e0["ssim"])
                if mask_dir is not None and (mask_dir / p.name).exists():
                    gt = read_mask(mask_dir / p.name, (x.shape[1], x.shape[0]))
                    sal_pred.append(np.clip(out["saliency"] * 255.0, 0, 255).astype(np.uint8))
                    sal_gt.append(gt)
        rows.append(row)
    if not rows:
        raise ValueError(f"no (input, reference) pairs in {input_dir} / {ref_dir}")
    res: dict = {"model": model_id, "task": task, "scale": scale, "n": len(rows), "input": str(input_dir),
                 "reference": str(ref_dir), "per_image": rows}
    if task == "sesr" and scale > 1 and any(r.get("lr_derived") for r in rows):
        res["lr_note"] = f"LR for {scale}× = the 2× LR input ↓ PIL bicubic to HR/{scale} (only 2× LR is in the dev set)"
    for r in rows:
        r.pop("lr_derived", None)
    for k in rows[0]:
        if k != "name":
            res[k] = round(_mean([r[k] for r in rows]), 4)
    if sal_pred:
        from app.metrics.saliency import evaluate_saliency_maps

        s = evaluate_saliency_maps(sal_pred, sal_gt)
        res["saliency_fbeta_max"] = round(float(s["fbeta_max"]), 4)
        res["saliency_mae"] = round(float(s["mae"]), 4)
        res["saliency_s_measure"] = round(float(s["s_measure"]), 4)
    return res


DEFAULT_SETS = {
    "enhance": ("euvp/distorted", "euvp/reference", None),
    "sesr": ("ufo120/lrd", "ufo120/hr", "ufo120/mask"),
    "superres": ("usr248/lr_{s}x", "usr248/hr", None),
}


def eval_restoration(
    model: str = typer.Argument(..., help="model id (funie-gan, deep-sesr-2x, srdrm-4x, …)"),
    input: Optional[Path] = typer.Option(None, help="folder of inputs (default: the real-dev eval set of the task)"),
    ref: Optional[Path] = typer.Option(None, help="folder of references, paired by file name"),
    mask: Optional[Path] = typer.Option(None, help="saliency masks (SESR)"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="also write the full result here"),
    threads: int = typer.Option(2, help="onnxruntime threads"),
) -> None:
    """PSNR/SSIM/UIQM of an SR / SESR / enhancement model vs bicubic / raw input (+ saliency Fβ, MAE)."""
    from app.inference.registry import Registry, UnknownModel

    try:
        card = Registry(intra_op_threads=1).card(model)
    except UnknownModel as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    task = card.task
    scale = int(getattr(card, "scale", 1) or 1)
    d_in, d_ref, d_mask = DEFAULT_SETS.get(task, (None, None, None))
    input = input or (REAL_DEV / d_in.format(s=scale) if d_in else None)
    ref = ref or (REAL_DEV / d_ref if d_ref else None)
    mask = mask or (REAL_DEV / d_mask if d_mask else None)
    if input is None or ref is None:
        raise typer.BadParameter("give --input and --ref")
    from app.core.real_dev import missing_data_message

    msg = missing_data_message([input, ref, mask], "--input DIR --ref DIR")
    if msg:
        typer.secho(f"error: {msg}", err=True, fg="red")
        raise typer.Exit(2)
    try:
        res = evaluate_model(model, input, ref, mask, threads)
    except (FileNotFoundError, ValueError) as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    if json_path:
        json_path.write_text(json.dumps(res, indent=2, default=float))
    typer.echo(json.dumps({k: v for k, v in res.items() if k != "per_image"}, indent=2, default=float))


def main() -> None:
    typer.run(eval_restoration)


if __name__ == "__main__":
    main()
