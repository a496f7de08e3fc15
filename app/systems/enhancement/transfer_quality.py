"""Quality of the full-resolution transfer vs overlap tiling, against real references at full size.

Sets (``../shared/data/real-dev``): UFO-120 — the 320×240 ``lrd`` frame up-sampled bicubically to the
640×480 ``hr`` size is the input, ``hr`` the reference (a 640×480 frame: six 256² tiles); EUVP — the
256² ``distorted``/``reference`` pairs up-sampled bicubically 2.5× to 640×640 (their native size is one
tile, where both ways are the same). PSNR and SSIM as in `app.metrics.image_quality`, on full-size RGB.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

SETS = {
    "ufo120": ("ufo120/lrd", "ufo120/hr", None),
    "euvp": ("euvp/distorted", "euvp/reference", (640, 640)),
}


def pairs(real_dev: Path, name: str, limit: int | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(stem, input, reference) at full size for one set; empty when the folders are absent."""
    from app.media import read_image

    inp_name, ref_name, size = SETS[name]
    inp_dir, ref_dir = Path(real_dev) / inp_name, Path(real_dev) / ref_name
    if not inp_dir.is_dir() or not ref_dir.is_dir():
        return []
    out = []
    for p in sorted(inp_dir.iterdir(), key=lambda q: (len(q.stem), q.stem)):
        refs = [q for q in ref_dir.glob(p.stem + ".*")]
        if not refs:
            continue
        x, ref = read_image(p), read_image(refs[0])
        tgt = size or (ref.shape[1], ref.shape[0])
        if ref.shape[:2] != (tgt[1], tgt[0]):
            ref = cv2.resize(ref, tgt, interpolation=cv2.INTER_CUBIC)
        if x.shape[:2] != ref.shape[:2]:
            x = cv2.resize(x, (ref.shape[1], ref.shape[0]), interpolation=cv2.INTER_CUBIC)
        out.append((p.stem, x, ref))
        if limit and len(out) >= limit:
            break
    return out


def compare(model, real_dev: Path, limit: int | None = None, sets: tuple[str, ...] = tuple(SETS)) -> dict[str, Any]:
    """PSNR / SSIM of `model` (an enhancer with the ``full_res`` parameter) both ways, per set."""
    from app.metrics.image_quality import psnr, ssim

    res: dict[str, Any] = {}
    for name in sets:
        items = pairs(real_dev, name, limit)
        if not items:
            res[name] = {"skipped": f"{real_dev}/{SETS[name][0]} not found"}
            continue
        rows: dict[str, dict[str, list[float]]] = {
            m: {"psnr": [], "ssim": [], "ms": []} for m in ("raw", "tile", "transfer")
        }
        for _stem, x, ref in items:
            rows["raw"]["psnr"].append(psnr(x, ref))
            rows["raw"]["ssim"].append(ssim(x, ref))
            for mode in ("tile", "transfer"):
                t0 = time.perf_counter()
                y = model.predict(x, full_res=mode)["enhanced"]
                rows[mode]["ms"].append((time.perf_counter() - t0) * 1000)
                rows[mode]["psnr"].append(psnr(y, ref))
                rows[mode]["ssim"].append(ssim(y, ref))
        summary: dict[str, Any] = {
            m: {k: round(statistics.fmean(v), 3) for k, v in d.items() if v} for m, d in rows.items()
        }
        summary["n"] = len(items)
        summary["size"] = list(items[0][1].shape[1::-1])
        summary["transfer_minus_tile_db"] = round(summary["transfer"]["psnr"] - summary["tile"]["psnr"], 3)
        res[name] = summary
    return res
