"""Ship a finished run: export + precision choice (training.export.ship), evaluate the shipped
ONNX model on its real-dev evaluation set through the registry, write the numbers into the card.

    python -m training.finalize MODEL RUN_DIR
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .data import REAL_DEV
from .evaluate import DEFAULT_SETS, evaluate_model
from .export import MODELS_DIR, export_all_variants, install, update_card
from .zoo import spec

DISSERTATION = {
    "funie": {
        "table": "Ch. 5, EUVP 1K paired test images",
        "FUnIE-GAN": {"psnr": 21.92, "ssim": 0.8876},
        "FUnIE-GAN-UP": {"psnr": 21.36, "ssim": 0.8164},
        "input": {"psnr": 17.27, "ssim": 0.62},
    },
    "sesr": {
        "table": "Ch. 6, UFO-120 SESR",
        "2x": {"psnr": 28.57, "ssim": 0.85, "uiqm": 3.09},
        "4x": {"psnr": 24.75, "ssim": 0.66, "uiqm": 2.55},
    },
    "srdrm": {
        "table": "Ch. 8, USR-248 test set (SRDRM / SRDRM-GAN)",
        "SRDRM": {
            "2x": {"psnr": 28.36, "ssim": 0.80, "uiqm": 2.78},
            "4x": {"psnr": 24.64, "ssim": 0.68, "uiqm": 2.46},
            "8x": {"psnr": 21.20, "ssim": 0.60, "uiqm": 2.18},
        },
        "SRDRM-GAN": {
            "2x": {"psnr": 28.55, "ssim": 0.81, "uiqm": 2.77},
            "4x": {"psnr": 24.62, "ssim": 0.69, "uiqm": 2.48},
            "8x": {"psnr": 20.25, "ssim": 0.61, "uiqm": 2.17},
        },
    },
}
# classical models on the same real-dev EUVP pairs (`seascope eval enhance --model ID`, measured here)
CLASSICAL_EUVP = {
    "raw input": {"psnr": 23.00, "ssim": 0.703, "uiqm": 2.33},
    "rghs": {"psnr": 21.80, "ssim": 0.637, "uiqm": 1.79},
    "ms-fusion": {"psnr": 19.81, "ssim": 0.689, "uiqm": 2.81},
    "ucm": {"psnr": 18.49, "ssim": 0.667, "uiqm": 2.49},
    "gw-clahe": {"psnr": 17.88, "ssim": 0.643, "uiqm": 2.67},
    "ms-retinex": {"psnr": 14.43, "ssim": 0.604, "uiqm": 2.83},
}
EVAL_SPLIT = {
    "funie": "real-dev EUVP pairs (11, 256×256), never trained on",
    "funie-up": "real-dev EUVP pairs (11, 256×256), never trained on",
    "sesr": "real-dev UFO-120 (11 lrd 320×240 → hr 640×480, masks), never trained on",
    "srdrm": "real-dev USR-248 (12 HR 640×480 with the dataset's own LR 2×/4×/8×), never trained on",
}


# the task-metric guard: a reduced-precision file ships only if it loses at most this much on the eval set
GUARD_PSNR_DB = 0.05
GUARD_SSIM = 0.002
PINNED = "onnxruntime:fp32"  # the serving backend that runs a file as it is
EXPORT_WORK = Path("/tmp/seascope-export")


def keeps_quality(reduced: dict, fp32: dict) -> bool:
    """Whether a reduced-precision variant's eval-set PSNR / SSIM hold against the fp32 file's."""
    return (reduced["psnr"] >= fp32["psnr"] - GUARD_PSNR_DB) and (reduced["ssim"] >= fp32["ssim"] - GUARD_SSIM)


def finalize(model_id: str, run: Path) -> dict:
    """Ship `run/final.pt`. The precision rule of :func:`training.export.choose` looks at fidelity to the
    fp32 output on sample frames; a reduced-precision pick is then also measured on the eval set and
    replaced by fp32 when it loses more than GUARD_PSNR_DB / GUARD_SSIM there (FUnIE-GAN's int8 file was
    46 dB from fp32 on the sample frames yet 0.12 dB lower on EUVP-dev)."""
    sp = spec(model_id)
    weights = run / "final.pt"
    res_v, chosen, variants, cfg = export_all_variants(model_id, weights, EXPORT_WORK / model_id)

    def _install(precision: str) -> None:
        install(model_id, weights, cfg, res_v, precision, variants[precision])

    _install(chosen)
    task = {"funie": "enhance", "funie-up": "enhance", "sesr": "sesr", "srdrm": "superres"}[sp.family]
    d_in, d_ref, d_mask = DEFAULT_SETS[task]

    def _evaluate(backend: str | None = None) -> dict:
        return evaluate_model(
            model_id,
            REAL_DEV / d_in.format(s=sp.scale),
            REAL_DEV / d_ref,
            REAL_DEV / d_mask if d_mask else None,
            backend=backend,
        )

    guard = None
    if chosen != "fp32":  # both files run as they are (no runtime re-quantisation) for the comparison
        r_red = _evaluate(PINNED)
        _install("fp32")
        r32 = _evaluate(PINNED)
        guard = {
            chosen: {"psnr": r_red["psnr"], "ssim": r_red["ssim"]},
            "fp32": {"psnr": r32["psnr"], "ssim": r32["ssim"]},
            "rule": f"{chosen} ships only within {GUARD_PSNR_DB} dB PSNR / {GUARD_SSIM} SSIM of fp32 on the eval set",
        }
        guard["shipped"] = chosen if keeps_quality(r_red, r32) else "fp32"
        if guard["shipped"] == chosen:
            _install(chosen)
    res = _evaluate()  # as served by default (the engine's automatic backend / precision selection)
    as_file = _evaluate(PINNED)
    summary = {k: v for k, v in res.items() if k not in ("per_image", "input", "reference")}
    fam = "funie" if sp.family.startswith("funie") else sp.family
    metrics = {
        "eval_set": EVAL_SPLIT[sp.family],
        "protocol": "PSNR on 8-bit luminance, SSIM on RGB (app.metrics.image_quality.paired_quality); "
        + ("both at 256×256" if task == "enhance" else "at the HR reference's native size")
        + "; UIQM of the output",
        "ours": summary,
        "dissertation": DISSERTATION[fam],
    }
    if fam == "funie":
        metrics["classical_same_set"] = CLASSICAL_EUVP
        best = max(v["psnr"] for v in CLASSICAL_EUVP.values())
        best_s = max(v["ssim"] for v in CLASSICAL_EUVP.values())
        metrics["beats_input_and_classical"] = bool(summary["psnr"] > best and summary["ssim"] > best_s)
    else:
        metrics["beats_bicubic"] = bool(
            summary["psnr"] > summary["bicubic_psnr"] and summary["ssim"] > summary["bicubic_ssim"]
        )
    metrics["ours_file_as_is"] = {
        "backend": PINNED,
        **{k: as_file[k] for k in ("psnr", "ssim", "uiqm") if k in as_file},
    }
    if guard is not None:
        metrics["precision_guard"] = guard
    if (run / "log.json").exists():
        metrics["training_log"] = {"final_val": json.loads((run / "log.json").read_text()).get("val")}
    update_card(model_id, metrics=metrics)
    card = json.loads((MODELS_DIR / model_id / "card.json").read_text())
    out = {
        "model": model_id,
        "metrics": summary,
        "precision": card["weights"]["precision"],
        "precision_comparison": card["precision_comparison"],
    }
    print(json.dumps(out, indent=2, default=float))
    return out


if __name__ == "__main__":
    finalize(sys.argv[1], Path(sys.argv[2]))
