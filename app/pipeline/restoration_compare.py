"""The restoration comparisons on one frame, GUI-free (tested): FUnIE-GAN vs a classical enhancer
side by side (Ch. 5), every enhancer on the frame (the input, the five classical methods and the
learned enhancers with UIQM, + PSNR/SSIM when the frame has a paired reference; the same table as
`seascope eval-restoration enhance`) and the SESR outputs (Ch. 6: LR-enhanced image, 2×/3×/4× SESR
output and the AAN saliency map of Deep SESR). The dashboard's restoration panel
(`app.views.restoration_view`) runs them on the player's current frame."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.frames import Frame
from app.metrics.uiqm import uiqm
from app.render.compare import as_rgb, label, side_by_side

LEARNED_ENHANCERS = ("funie-gan", "funie-gan-up")
CLASSICAL_ENHANCERS = ("gw-clahe", "ms-fusion", "rghs", "ucm", "ms-retinex")


def enhancers(registry) -> tuple[list[str], list[str]]:
    """(learned, classical) enhancement model ids that are registered, learned first."""
    ids = registry.ids()
    learned = [m for m in LEARNED_ENHANCERS if m in ids]
    learned += sorted(
        m for m in ids if registry.card(m).task == "enhance" and m not in learned and m not in CLASSICAL_ENHANCERS
    )
    classical = [m for m in CLASSICAL_ENHANCERS if m in ids]
    return learned, classical


def sesr_models(registry) -> list[str]:
    return sorted(
        (m for m in registry.ids() if registry.card(m).task == "sesr"),
        key=lambda m: int(getattr(registry.card(m), "scale", 0) or 0),
    )


def _run(pipelines, model_id: str, frame: np.ndarray, idx: int = 0) -> tuple[dict, float]:
    t0 = time.perf_counter()
    res = pipelines.build(model_id).process(Frame(np.ascontiguousarray(frame), idx))
    return res.outputs, (time.perf_counter() - t0) * 1000.0


def compare_enhancers(pipelines, frame: np.ndarray, a: str, b: str, idx: int = 0) -> dict:
    """Enhance `frame` with models `a` and `b`; returns the labelled `[a | b]` image and, per model,
    ms and UIQM (with the raw frame's UIQM for reference)."""
    rows = {}
    outs = []
    for mid in (a, b):
        out, ms = _run(pipelines, mid, frame, idx)
        img = as_rgb(out["enhanced"])
        rows[mid] = {"ms": round(ms, 1), "uiqm": round(float(uiqm(img)["uiqm"]), 3)}
        outs.append(label(img, mid))
    return {"image": side_by_side(outs[0], outs[1]), "models": rows, "input_uiqm": round(float(uiqm(frame)["uiqm"]), 3)}


#: paired-folder layouts: a frame in `<dir>/<a>/name` has its reference in `<dir>/<b>/name` (EUVP, UFO-120)
REFERENCE_LAYOUTS = (("distorted", "reference"), ("lrd", "hr"), ("input", "reference"))


def reference_for(path: str | Path | None) -> Path | None:
    """The paired reference of a media file laid out like EUVP (`distorted/` → `reference/`) or
    UFO-120 (`lrd/` → `hr/`), else None."""
    if not path:
        return None
    p = Path(path)
    for a, b in REFERENCE_LAYOUTS:
        if p.parent.name == a:
            ref = p.parent.parent / b / p.name
            if ref.is_file():
                return ref
    return None


def compare_all(
    pipelines,
    frame: np.ndarray,
    reference: np.ndarray | None = None,
    sesr: bool = False,
    idx: int = 0,
    thumb: int = 160,
) -> dict:
    """The input, every classical and every learned enhancer (+ Deep SESR's LR-enhanced output when
    `sesr`) on `frame`: rows ``{id: {kind, ms, uiqm[, psnr, ssim]}}`` (UIQM of the output, Appendix
    Eq. UIQM; PSNR/SSIM on RGB against `reference`, resized to the frame, as in
    `eval-restoration enhance`), a markdown table and a labelled contact sheet of all outputs."""
    from app.metrics.image_quality import psnr, ssim

    learned, classical = enhancers(pipelines.registry)
    todo = [("input", "input", None, None)] + [(m, "classical", m, "enhanced") for m in classical]
    todo += [(m, "learned", m, "enhanced") for m in learned]
    if sesr:
        todo += [(f"{m}:enhanced_lr", "learned", m, "enhanced_lr") for m in sesr_models(pipelines.registry)]
    h, w = frame.shape[:2]
    ref = None
    if reference is not None:
        ref = as_rgb(reference)
        if ref.shape[:2] != (h, w):
            ref = cv2.resize(ref, (w, h), interpolation=cv2.INTER_AREA if ref.shape[0] > h else cv2.INTER_CUBIC)
    rows: dict[str, dict[str, Any]] = {}
    tiles: list[np.ndarray] = []
    for rid, kind, mid, key in todo:
        if mid is None:
            img, ms = np.ascontiguousarray(frame), 0.0
        else:
            out, ms = _run(pipelines, mid, frame, idx)
            img = as_rgb(out[key])
        if img.shape[:2] != (h, w):
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        r = {"kind": kind, "ms": round(ms, 1), "uiqm": round(float(uiqm(img)["uiqm"]), 3)}
        if ref is not None:
            r.update(psnr=round(min(100.0, psnr(img, ref)), 2), ssim=round(float(ssim(img, ref)), 3))
        rows[rid] = r
        tw = max(1, round(w * thumb / max(h, 1)))
        tiles.append(
            label(
                cv2.resize(img, (tw, thumb), interpolation=cv2.INTER_AREA),
                rid.replace(":enhanced_lr", " LR"),
                scale=0.4,
            )
        )
    cols = ["uiqm"] + (["psnr", "ssim"] if ref is not None else [])
    best = {c: max(v[c] for k, v in rows.items() if k != "input") if len(rows) > 1 else None for c in cols}
    lines = [
        "| method | kind | " + " | ".join(c.upper() for c in cols) + " | ms |",
        "|---|---|" + "---|" * (len(cols) + 1),
    ]
    for rid, v in rows.items():
        cells = [(f"**{v[c]}**" if rid != "input" and v[c] == best[c] else f"{v[c]}") for c in cols]
        lines.append(f"| {rid} | {v['kind']} | " + " | ".join(cells) + f" | {v['ms']:.0f} |")
    per_row = 4
    sheet_rows = []
    for i in range(0, len(tiles), per_row):
        chunk = tiles[i : i + per_row]
        chunk += [np.zeros_like(tiles[0])] * (per_row - len(chunk))
        sheet_rows.append(np.concatenate([np.pad(t, ((2, 2), (2, 2), (0, 0))) for t in chunk], axis=1))
    return {
        "rows": rows,
        "table": "\n".join(lines),
        "image": np.concatenate(sheet_rows, axis=0),
        "reference": ref is not None,
    }


def saliency_heat(sal: np.ndarray) -> np.ndarray:
    """A [0, 1] (or 8-bit) saliency map as a colour image (JET) for display."""
    s = np.asarray(sal)
    u8 = s if s.dtype == np.uint8 else np.clip(np.rint(s.astype(np.float32) * 255.0), 0, 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(u8, cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)


def sesr_outputs(pipelines, frame: np.ndarray, model_id: str, idx: int = 0) -> dict:
    """Deep SESR on `frame`: `enhanced_lr` (input size), `sesr` (scale × input size), `saliency`
    (heat map at input size) and the run time."""
    out, ms = _run(pipelines, model_id, frame, idx)
    return {
        "enhanced_lr": as_rgb(out["enhanced_lr"]),
        "sesr": as_rgb(out["sesr"]),
        "saliency": saliency_heat(out["saliency"]),
        "ms": round(ms, 1),
    }


def compare_summary(idx: int, r: dict) -> str:
    """The A | B comparison in one line: input UIQM, each model's UIQM and time."""
    return f"frame {idx} · input UIQM {r['input_uiqm']:.2f} · " + " · ".join(
        f"**{m}** UIQM {v['uiqm']:.2f} ({v['ms']:.0f} ms)" for m, v in r["models"].items()
    )


def compare_all_summary(idx: int, r: dict) -> str:
    """Which metrics the all-enhancers table carries, then the table."""
    src = "PSNR/SSIM vs the paired reference" if r["reference"] else "no reference: UIQM only"
    return f"frame {idx} · {src}\n\n" + r["table"]


def sesr_summary(idx: int, model_id: str, r: dict) -> str:
    """The SESR output size and time."""
    h, w = r["sesr"].shape[:2]
    return f"frame {idx} · **{model_id}** → {w}×{h} in {r['ms']:.0f} ms"
