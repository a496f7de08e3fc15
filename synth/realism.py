"""How real do the degraded renders look? Statistics of synthetic vs real underwater images.

Per image (resized to 256x256, as the authors measure UIQM): per-channel mean and std (RGB in
[0, 1]), UICM / UISM / UIConM (``app.metrics.uiqm``, the authors' constants), dark-channel mean
(min over RGB, then a 15x15 minimum filter; He et al.), and saturation-weighted hue samples.
For each statistic the distance between the real and the synthetic distribution is the 1-D
earth mover's distance (``scipy.stats.wasserstein_distance``); ``nEMD`` divides it by the real
statistic's standard deviation so statistics can be averaged (hue: EMD in degrees / 360 x 4,
treating hue as linear).

Real images are collected recursively under ``--real``; folders of enhanced references or
labels (``reference``, ``hr``, ``mask``, ``masks``, ``lr_*``) are skipped, at most
``per_folder`` images per folder so one long sequence does not dominate.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from scipy.stats import wasserstein_distance

__all__ = ["image_stats", "collect_real", "stats_of", "compare", "STAT_NAMES", "format_table"]

STAT_NAMES = ["mean_R", "mean_G", "mean_B", "std_R", "std_G", "std_B", "UICM", "UISM", "UIConM", "dark_channel"]
SKIP = {"reference", "hr", "mask", "masks"}
IMG_EXT = {".jpg", ".jpeg", ".png", ".bmp"}


def image_stats(
    img: np.ndarray, rng: np.random.Generator | None = None, hue_samples: int = 400
) -> tuple[dict, np.ndarray]:
    """Statistics of one ``(H, W, 3) uint8 RGB`` image and a hue sample (degrees)."""
    from app.metrics.uiqm import uicm, uiconm, uism

    x = cv2.resize(img, (256, 256), interpolation=cv2.INTER_AREA)
    f = x.astype(np.float64) / 255.0
    st = {f"mean_{c}": float(f[..., i].mean()) for i, c in enumerate("RGB")}
    st.update({f"std_{c}": float(f[..., i].std()) for i, c in enumerate("RGB")})
    xf = x.astype(np.float64)
    st["UICM"], st["UISM"], st["UIConM"] = float(uicm(xf)), float(uism(xf)), float(uiconm(xf))
    dark = cv2.erode(x.min(axis=2), np.ones((15, 15), np.uint8))
    st["dark_channel"] = float(dark.mean() / 255.0)
    hsv = cv2.cvtColor(x, cv2.COLOR_RGB2HSV_FULL)
    h = hsv[..., 0].ravel().astype(np.float64) * 360.0 / 256.0
    w = hsv[..., 1].ravel().astype(np.float64) + 1.0
    rng = rng or np.random.default_rng(0)
    hue = rng.choice(h, size=hue_samples, p=w / w.sum())
    return st, hue


def collect_real(root: str | Path, per_folder: int = 15) -> list[Path]:
    root = Path(root)
    out: list[Path] = []
    by_dir: dict[Path, list[Path]] = {}
    for p in sorted(root.rglob("*")):
        if p.suffix.lower() in IMG_EXT and p.is_file():
            parts = {q.lower() for q in p.relative_to(root).parts[:-1]}
            if parts & SKIP or any(q.startswith("lr_") for q in parts):
                continue
            by_dir.setdefault(p.parent, []).append(p)
    for _d, files in sorted(by_dir.items()):
        idx = np.linspace(0, len(files) - 1, min(per_folder, len(files))).round().astype(int)
        out += [files[i] for i in sorted(set(idx))]
    return out


def stats_of(images) -> tuple[dict[str, np.ndarray], np.ndarray]:
    rng = np.random.default_rng(0)
    cols: dict[str, list[float]] = {k: [] for k in STAT_NAMES}
    hues = []
    for img in images:
        st, hue = image_stats(img, rng)
        for k in STAT_NAMES:
            cols[k].append(st[k])
        hues.append(hue)
    return {k: np.asarray(v) for k, v in cols.items()}, np.concatenate(hues) if hues else np.zeros(0)


def compare(real: tuple[dict, np.ndarray], synth: tuple[dict, np.ndarray]) -> dict[str, dict[str, float]]:
    """Per statistic: real mean, synthetic mean, EMD and normalised EMD; plus ``hue`` and ``mean_nEMD``."""
    rs, rh = real
    ss, sh = synth
    out = {}
    for k in STAT_NAMES:
        emd = float(wasserstein_distance(rs[k], ss[k]))
        out[k] = {
            "real": float(rs[k].mean()),
            "synthetic": float(ss[k].mean()),
            "emd": emd,
            "nemd": emd / max(float(rs[k].std()), 1e-9),
        }
    emd = float(wasserstein_distance(rh, sh))
    out["hue"] = {"real": float(np.median(rh)), "synthetic": float(np.median(sh)), "emd": emd, "nemd": emd / 90.0}
    out["mean_nEMD"] = {"nemd": float(np.mean([v["nemd"] for v in out.values()]))}
    return out


def synthetic_images(n: int, preset: str, seed: int = 0, size=(320, 240), mode: str = "enhance", progress=None):
    from synth.samples import SampleGenerator

    gen = SampleGenerator(mode, size, seed, preset=preset)
    for i in range(n):
        yield gen.sample(i).degraded
        if progress:
            progress()


def format_table(results: dict[str, dict], title: str = "synthetic vs real") -> str:
    """Plain-text (markdown) table: one row per statistic, EMD per preset."""
    names = list(results)
    first = results[names[0]]
    head = "| statistic | real mean | " + " | ".join(f"{n} mean | {n} EMD (nEMD)" for n in names) + " |"
    lines = [f"**{title}**", "", head, "|" + "---|" * (2 + 2 * len(names))]
    for k in list(first):
        if k == "mean_nEMD":
            continue
        row = f"| {k} | {first[k]['real']:.3f} | " + " | ".join(
            f"{results[n][k]['synthetic']:.3f} | {results[n][k]['emd']:.3f} ({results[n][k]['nemd']:.2f})"
            for n in names
        )
        lines.append(row + " |")
    lines.append(
        "| **mean nEMD** | | " + " | ".join(f" | **{results[n]['mean_nEMD']['nemd']:.3f}**" for n in names) + " |"
    )
    return "\n".join(lines)
