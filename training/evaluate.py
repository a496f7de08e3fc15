"""`eval_restoration`: PSNR / SSIM / UIQM of SR / SESR / enhancement models on real-dev folders.

Runs the *shipped* model through the registry (the product's ONNX path) and compares with the
raw input (enhancement) or bicubic up-sampling (SR / SESR). Protocol: PSNR on the 8-bit
luminance channel, SSIM on RGB (``app.metrics.image_quality.paired_quality``); enhancement at
256×256 (the authors' convention), SR/SESR at the reference's native size; UIQM of the output.
SESR also scores the saliency map against the mask (Fβ^max with β² = 0.3, MAE; masks
thresholded at 128) and the LR-enhanced output against the reference down-sampled to LR size.

`eval-restoration enhance` (:func:`run_comparison`): one table with the raw input, the five classical
enhancers (Ch. 5 baselines) and every learned enhancer (FUnIE-GAN, FUnIE-GAN-UP, Deep SESR's
LR-enhanced output) side by side on real-dev EUVP, the UFO-120 generalisation row and, optionally,
the held-out EUVP validation split; PSNR/SSIM on RGB at the reference size (issue #18's protocol).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from .data import REAL_DEV, list_images, read_mask, read_rgb, resize


def _mean(v: list[float]) -> float:
    return float(np.mean(v)) if v else float("nan")


def evaluate_model(
    model_id: str,
    input_dir: Path,
    ref_dir: Path,
    mask_dir: Path | None = None,
    threads: int = 2,
    limit: int = 0,
    backend: str | None = None,
) -> dict:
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
            row.update(
                psnr=q["psnr"],
                ssim=q["ssim"],
                uiqm=uiqm(pred, (256, 256))["uiqm"],
                input_psnr=b["psnr"],
                input_ssim=b["ssim"],
                input_uiqm=uiqm(x, (256, 256))["uiqm"],
            )
        else:
            key = "sr" if task == "superres" else "sesr"
            pred = out[key]
            if pred.shape[:2] != (x.shape[0] * scale, x.shape[1] * scale):
                raise AssertionError(f"{model_id}: output {pred.shape} is not {scale}× input {x.shape}")
            if pred.shape != ref.shape:  # e.g. LR sizes that do not divide the HR size
                pred = resize(pred, (ref.shape[1], ref.shape[0]))
            bic = resize(x, (ref.shape[1], ref.shape[0]))
            q, b = paired_quality(pred, ref, size=None), paired_quality(bic, ref, size=None)
            row.update(
                psnr=q["psnr"],
                ssim=q["ssim"],
                uiqm=uiqm(pred)["uiqm"],
                bicubic_psnr=b["psnr"],
                bicubic_ssim=b["ssim"],
                bicubic_uiqm=uiqm(bic)["uiqm"],
            )
            if task == "sesr":
                lr_ref = resize(ref, (x.shape[1], x.shape[0]))
                e = paired_quality(out["enhanced_lr"], lr_ref, size=None)
                e0 = paired_quality(x, lr_ref, size=None)
                row.update(
                    enhanced_lr_psnr=e["psnr"],
                    enhanced_lr_ssim=e["ssim"],
                    input_lr_psnr=e0["psnr"],
                    input_lr_ssim=e0["ssim"],
                )
                if mask_dir is not None and (mask_dir / p.name).exists():
                    gt = read_mask(mask_dir / p.name, (x.shape[1], x.shape[0]))
                    sal_pred.append(np.clip(out["saliency"] * 255.0, 0, 255).astype(np.uint8))
                    sal_gt.append(gt)
        rows.append(row)
    if not rows:
        raise ValueError(f"no (input, reference) pairs in {input_dir} / {ref_dir}")
    res: dict = {
        "model": model_id,
        "task": task,
        "scale": scale,
        "n": len(rows),
        "input": str(input_dir),
        "reference": str(ref_dir),
        "per_image": rows,
    }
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


# -- enhancement comparison: input vs the classical methods vs every learned enhancer -------------------

#: The word that makes `eval-restoration` run the side-by-side enhancement comparison (no model has this id).
COMPARE_IDS = ("enhance", "compare")
#: Identical images have PSNR = inf; capped here as the authors' ``getPSNR`` does, so means and JSON stay finite.
PSNR_CAP = 100.0
#: set name → (input folder, reference folder (both relative to the real-dev root), reference size (w, h)
#: or None = as stored, description)
COMPARE_SETS = {
    "euvp": ("euvp/distorted", "euvp/reference", None, "real-dev EUVP test pairs"),
    "ufo120": (
        "ufo120/lrd",
        "ufo120/hr",
        (320, 240),
        "UFO-120 generalisation row: lrd as input, hr resized to 320x240 (PIL bicubic) as reference",
    ),
    "euvp-val": (
        "../train/euvp_dark/distorted",
        "../train/euvp_dark/reference",
        None,
        "held-out EUVP validation split (md5(stem) % 10 == 0 of train/euvp_dark)",
    ),
}
DEFAULT_COMPARE_SETS = ("euvp", "ufo120")


def euvp_val_split(stem: str) -> bool:
    """The EUVP validation rule of :mod:`training.euvp_real` (``md5(stem) % 10 == 0``, ≈ 10 %)."""
    from .euvp_real import is_validation

    return is_validation(stem)


def compare_pairs(name: str, input_dir: Path, ref_dir: Path) -> list[tuple[Path, Path]]:
    """(input, reference) paths paired by file name; `euvp-val` keeps only the validation split."""
    out = [(p, ref_dir / p.name) for p in list_images(input_dir) if (ref_dir / p.name).exists()]
    if name == "euvp-val":
        out = [t for t in out if euvp_val_split(t[0].stem)]
    return out


def enhancement_methods(registry, only: list[str] | None = None, skip: list[str] = ()) -> list[tuple[str, str, object]]:
    """Rows of the comparison, in order: ``("input", "input", identity)``, the classical enhancers
    (registry kind ``classical``, task ``enhance``), the learned enhancers (task ``enhance``) and every
    Deep SESR model's LR-enhanced output (``<id>:enhanced_lr``). Returns (row id, kind, fn(img) → img).
    `only` / `skip` filter by row id or model id (the input row is always kept)."""
    rows: list[tuple[str, str, object]] = [("input", "input", lambda img: img)]
    ids = registry.ids()
    classical = [m for m in ids if registry.card(m).task == "enhance" and registry.card(m).kind == "classical"]
    learned = [m for m in ids if registry.card(m).task == "enhance" and m not in classical]
    sesr = sorted(
        (m for m in ids if registry.card(m).task == "sesr"),
        key=lambda m: int(getattr(registry.card(m), "scale", 0) or 0),
    )

    def runner(mid: str, key: str):
        holder: dict = {}

        def fn(img):
            if "m" not in holder:
                holder["m"] = registry.get(mid)
            return holder["m"].predict(img)[key]

        return fn

    for kind, group, key, suffix in (
        ("classical", classical, "enhanced", ""),
        ("learned", learned, "enhanced", ""),
        ("learned", sesr, "enhanced_lr", ":enhanced_lr"),
    ):
        for mid in group:
            rid = mid + suffix
            if only and rid not in only and mid not in only:
                continue
            if rid in skip or mid in skip:
                continue
            rows.append((rid, kind, runner(mid, key)))
    return rows


def _pair_metrics(pred: np.ndarray, ref: np.ndarray) -> dict:
    from app.metrics.image_quality import paired_quality, psnr, ssim
    from app.metrics.uiqm import uiqm

    if pred.shape != ref.shape:
        pred = resize(pred, (ref.shape[1], ref.shape[0]))
    a = paired_quality(pred, ref)  # the authors' convention: L-channel PSNR, RGB SSIM, both at 256x256
    return {
        "psnr": min(PSNR_CAP, psnr(pred, ref)),
        "ssim": ssim(pred, ref),
        "psnr_l256": min(PSNR_CAP, a["psnr"]),
        "ssim_256": a["ssim"],
        "uiqm": uiqm(pred, (256, 256))["uiqm"],
    }


def compare_enhancement(
    methods: list[tuple[str, str, object]],
    pairs: list[tuple[Path, Path]],
    ref_size: tuple[int, int] | None = None,
    progress=None,
) -> dict:
    """Every method on every pair → ``{"n", "rows": {row id: {kind, psnr, ssim, psnr_l256, ssim_256,
    uiqm, ms, n}}}`` (means over the images). PSNR/SSIM on RGB at the reference size (issue #18's
    acceptance protocol; PSNR capped at :data:`PSNR_CAP`), the authors' L-channel PSNR / SSIM at
    256x256 alongside; UIQM of the output at 256x256 (Appendix, Eq. UIQM). The reference is resized
    to `ref_size` (w, h) with PIL bicubic when given; an output of another size is resized to it."""
    import time

    if not pairs:
        raise ValueError("no (input, reference) pairs to compare on")
    acc: dict[str, dict[str, list[float]]] = {rid: {} for rid, _, _ in methods}
    for i, (pin, pref) in enumerate(pairs):
        if progress is not None and i % 10 == 0:
            progress(f"{i}/{len(pairs)}")
        x, ref = read_rgb(pin), read_rgb(pref)
        if ref_size is not None and (ref.shape[1], ref.shape[0]) != tuple(ref_size):
            ref = resize(ref, tuple(ref_size))
        for rid, _, fn in methods:
            t0 = time.perf_counter()
            pred = np.asarray(fn(x))
            ms = (time.perf_counter() - t0) * 1000.0
            for k, v in {**_pair_metrics(pred, ref), "ms": ms}.items():
                acc[rid].setdefault(k, []).append(float(v))
    rows = {
        rid: {"kind": kind, **{k: round(_mean(v), 4) for k, v in acc[rid].items()}, "n": len(pairs)}
        for rid, kind, _ in methods
    }
    return {"n": len(pairs), "rows": rows, "margins": margins(rows)}


def margins(rows: dict) -> dict:
    """Per learned row: PSNR gain over the input and PSNR / SSIM over the best classical method of
    that column (issue #18's acceptance: ≥ 1.5 dB over the input, ≥ 0.5 dB over and ≥ on SSIM the
    best classical on the generalisation row)."""
    cl = {r: v for r, v in rows.items() if v["kind"] == "classical"}
    out = {}
    for r, v in rows.items():
        if v["kind"] != "learned":
            continue
        m = {"psnr_over_input": round(v["psnr"] - rows["input"]["psnr"], 3)} if "input" in rows else {}
        if cl:
            bp, bs = max(cl, key=lambda k: cl[k]["psnr"]), max(cl, key=lambda k: cl[k]["ssim"])
            m.update(
                psnr_over_best_classical=round(v["psnr"] - cl[bp]["psnr"], 3),
                best_classical_psnr=bp,
                ssim_over_best_classical=round(v["ssim"] - cl[bs]["ssim"], 4),
                best_classical_ssim=bs,
            )
        out[r] = m
    return out


def format_comparison(res: dict, cols: tuple[str, ...] = ("psnr", "ssim", "uiqm")) -> str:
    """One markdown table: a row per method, a (PSNR, SSIM, UIQM) column group per set; the best
    enhancer (input row excluded) of each column in bold."""
    sets = list(res["sets"])
    head = "| method | kind | " + " | ".join(f"{s} {c.upper()}" for s in sets for c in cols) + " |"
    lines = [head, "|" + "---|" * (2 + len(sets) * len(cols))]
    order = list(dict.fromkeys(r for s in sets for r in res["sets"][s]["rows"]))
    best = {}
    for s in sets:
        for c in cols:
            vals = [v[c] for r, v in res["sets"][s]["rows"].items() if r != "input" and np.isfinite(v.get(c, np.nan))]
            best[s, c] = max(vals) if vals else None
    for r in order:
        kind = next(res["sets"][s]["rows"][r]["kind"] for s in sets if r in res["sets"][s]["rows"])
        cells = []
        for s in sets:
            row = res["sets"][s]["rows"].get(r)
            for c in cols:
                if row is None:
                    cells.append("–")
                    continue
                txt = f"{row[c]:.2f}" if c.startswith("psnr") or c == "uiqm" else f"{row[c]:.3f}"
                cells.append(f"**{txt}**" if r != "input" and row[c] == best[s, c] else txt)
        lines.append(f"| {r} | {kind} | " + " | ".join(cells) + " |")
    notes = [f"- {s}: n = {res['sets'][s]['n']}, {res['sets'][s]['description']}" for s in sets]
    return "\n".join(lines + ["", *notes, f"- {res['protocol']}"])


def comparison_plot(res: dict, path: Path, metric: str = "psnr") -> Path:
    """Grouped bars (one group per set, one bar per method) of `metric` → PNG (cv2, no matplotlib)."""
    import cv2

    from .plot import COLOURS

    sets = list(res["sets"])
    methods = list(dict.fromkeys(r for s in sets for r in res["sets"][s]["rows"]))
    w, h, left, bottom, top = 120 + 60 * len(methods) * len(sets), 420, 60, 120, 30
    img = np.full((h, w, 3), 255, np.uint8)
    vals = [res["sets"][s]["rows"][m][metric] for s in sets for m in methods if m in res["sets"][s]["rows"]]
    lo, hi = min(0.0, min(vals)), max(vals) * 1.05 or 1.0
    cv2.putText(img, f"{metric.upper()} per method and set", (left, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    bw = (w - left - 20) / (len(sets) * (len(methods) + 1))
    x = left
    for s in sets:
        cv2.putText(img, s, (int(x), h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
        for i, m in enumerate(methods):
            row = res["sets"][s]["rows"].get(m)
            if row is not None:
                v = row[metric]
                y = int(h - bottom - (v - lo) / (hi - lo) * (h - bottom - top))
                col = COLOURS[i % len(COLOURS)][::-1] if m != "input" else (128, 128, 128)
                cv2.rectangle(img, (int(x), y), (int(x + bw - 2), h - bottom), col, -1)
                cv2.putText(
                    img,
                    f"{v:.1f}" if metric != "ssim" else f"{v:.2f}",
                    (int(x), y - 3),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.3,
                    (0, 0, 0),
                    1,
                )
                # method names, rotated: drawn on a strip then rotated into place under the bar
                strip = np.full((int(bw), bottom - 30, 3), 255, np.uint8)
                cv2.putText(
                    strip,
                    m.replace(":enhanced_lr", " LR")[:18],
                    (2, int(bw) - 4),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.32,
                    (0, 0, 0),
                    1,
                )
                rot = cv2.rotate(strip, cv2.ROTATE_90_COUNTERCLOCKWISE)  # reads bottom to top
                y0, x0 = h - bottom + 4, int(x)
                rh, rw = rot.shape[:2]
                img[y0 : y0 + rh, x0 : x0 + rw] = np.minimum(img[y0 : y0 + rh, x0 : x0 + rw], rot[: h - y0, : w - x0])
            x += bw
        x += bw
    cv2.line(img, (left - 5, h - bottom), (w - 10, h - bottom), (0, 0, 0), 1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    return path


def run_comparison(
    registry,
    sets: list[str],
    root: Path | None = None,
    limit: int = 0,
    only: list[str] | None = None,
    skip: list[str] = (),
    custom: tuple[Path, Path] | None = None,
    progress=None,
) -> dict:
    """`compare_enhancement` over the named sets of :data:`COMPARE_SETS` (folders relative to
    the real-dev root, or `root`) and/or a `custom` (input, reference) folder pair."""
    base = Path(root) if root is not None else REAL_DEV
    methods = enhancement_methods(registry, only, skip)
    todo = {s: COMPARE_SETS[s] for s in sets}
    if custom is not None:
        todo["custom"] = (str(custom[0]), str(custom[1]), None, f"{custom[0]} vs {custom[1]}")
    out: dict = {
        "protocol": (
            "PSNR/SSIM: RGB at the reference size (PSNR capped at 100 dB); psnr_l256/ssim_256: "
            "the authors' L-channel PSNR / RGB SSIM at 256x256; UIQM of the output at 256x256"
        ),
        "methods": [m[0] for m in methods],
        "sets": {},
    }
    for s, (d_in, d_ref, size, desc) in todo.items():
        d_in, d_ref = (Path(d_in), Path(d_ref)) if s == "custom" else (base / d_in, base / d_ref)
        pairs = compare_pairs(s, d_in, d_ref)
        if limit:
            pairs = pairs[:limit]
        r = compare_enhancement(
            methods, pairs, size, None if progress is None else (lambda msg, s=s: progress(f"{s}: {msg} pairs"))
        )
        out["sets"][s] = {"description": desc, "input": str(d_in), "reference": str(d_ref), **r}
    return out


def eval_restoration(
    model: str = typer.Argument(
        ...,
        help="model id (funie-gan, deep-sesr-2x, srdrm-4x, …), or `enhance`: one "
        "table of the input, every classical and every learned enhancer",
    ),
    input: Optional[Path] = typer.Option(None, help="folder of inputs (default: the real-dev eval set of the task)"),
    ref: Optional[Path] = typer.Option(None, help="folder of references, paired by file name"),
    mask: Optional[Path] = typer.Option(None, help="saliency masks (SESR)"),
    json_path: Optional[Path] = typer.Option(None, "--json", help="also write the full result here"),
    threads: int = typer.Option(2, help="onnxruntime threads"),
    sets: str = typer.Option(
        ",".join(DEFAULT_COMPARE_SETS),
        help="`enhance` only: comma-separated sets out of "
        + ", ".join(COMPARE_SETS)
        + " (euvp-val = the held-out EUVP validation split of train/euvp_dark)",
    ),
    table: Optional[Path] = typer.Option(None, help="`enhance` only: also write the markdown table here"),
    plot: Optional[Path] = typer.Option(None, help="`enhance` only: PSNR bar chart (PNG)"),
    limit: int = typer.Option(0, help="`enhance` only: at most this many pairs per set (0 = all)"),
    only: str = typer.Option("", help="`enhance` only: comma-separated method ids to keep (the input row stays)"),
    skip: str = typer.Option(
        "",
        help="`enhance` only: comma-separated method ids to leave out "
        "(e.g. deep-sesr-4x: Deep SESR runs its full SR branch, seconds per image)",
    ),
) -> None:
    """PSNR/SSIM/UIQM of an SR / SESR / enhancement model vs bicubic / raw input (+ saliency Fβ, MAE);
    `enhance`: the input, the five classical methods and every learned enhancer side by side."""
    from app.inference.registry import Registry, UnknownModel

    if model in COMPARE_IDS:
        _eval_compare(threads, sets, input, ref, json_path, table, plot, limit, only, skip)
        return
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


def _eval_compare(threads, sets, input, ref, json_path, table, plot, limit, only, skip) -> None:
    from app.core.real_dev import missing_data_message
    from app.inference.registry import Registry

    names = [s.strip() for s in sets.split(",") if s.strip()] if not (input and ref) else []
    bad = [s for s in names if s not in COMPARE_SETS]
    if bad:
        typer.secho(
            f"error: unknown set(s) {', '.join(bad)}; choose from {', '.join(COMPARE_SETS)}", err=True, fg="red"
        )
        raise typer.Exit(2)
    if (input is None) != (ref is None):
        raise typer.BadParameter("give both --input and --ref (or neither)")
    folders = [REAL_DEV / COMPARE_SETS[s][i] for s in names for i in (0, 1)] + ([input, ref] if input else [])
    msg = missing_data_message([Path(os.path.normpath(f)) for f in folders], "--input DIR --ref DIR")
    if msg:
        typer.secho(f"error: {msg}", err=True, fg="red")
        raise typer.Exit(2)
    try:
        res = run_comparison(
            Registry(intra_op_threads=threads),
            names,
            limit=limit,
            only=[s for s in only.split(",") if s] or None,
            skip=[s for s in skip.split(",") if s],
            custom=(input, ref) if input else None,
            progress=lambda m: typer.echo(m, err=True),
        )
    except (FileNotFoundError, ValueError) as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(2) from None
    md = format_comparison(res)
    if json_path:
        json_path.write_text(json.dumps(res, indent=2, default=float))
    if table:
        table.write_text(md + "\n")
    if plot:
        comparison_plot(res, plot)
    typer.echo(md)


def main() -> None:
    typer.run(eval_restoration)


if __name__ == "__main__":
    main()
