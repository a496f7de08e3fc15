"""Real EUVP ``underwater_dark`` pairs (``../shared/data/train/euvp_dark``): a fixed 90/10
train/validation split and the FUnIE-GAN training mix built on it (Islam 2021, Ch. 5 §EUVP).

The split is by file name (``md5(stem) % 10 == 0`` → validation, ≈ 10 %, the same rule as the SUIM
split in :mod:`training.suim_real`), so every machine holds out the same pairs and every card number
on "EUVP validation" is on them. Files are read at run time; nothing is copied into the project.

Mix (``--data euvp-real``): the real training pairs carry ≈ 84 % of the samples. ≈ 12 % are the
same pairs' references under the data engine's shallow-range degradation (``shallow`` degrader),
which keeps the model from fitting only the CycleGAN-style EUVP distortion (the UFO-120 row of the
issue is a different distortion), and ≈ 4 % are identity pairs (reference → reference) so a good
frame passes through unchanged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .suim_real import TRAIN_ROOT
from .suim_real import is_validation as is_validation  # the same by-name rule (md5(stem) % 10 == 0) for every split

EUVP_DIR = TRAIN_ROOT / "euvp_dark"

PAIR_WEIGHT = 1.0
DEGRADED_WEIGHT = 0.14
IDENTITY_WEIGHT = 0.05
# ``--data euvp-real-broad``: half the samples are the real pairs, 40 % their references under the
# shallow-range degradation, 10 % identity — the EUVP-dark pairs alone (``euvp-real``) lifted the
# held-out split by 2.3 dB but lost 1.2 dB on the real-dev EUVP test pairs (other EUVP subsets)
BROAD_WEIGHTS = (1.0, 0.8, 0.2)
# ``--data euvp-real-scenes``: scene variety from the SUIM training frames (reefs, divers, wrecks, fish,
# open water; never the held-out split) under the shallow-range degraders, ≈ 45 % of the samples; the
# EUVP pairs ≈ 40 %, their references degraded ≈ 10 %, identity ≈ 5 % (pair, degraded, identity, SUIM)
SCENE_WEIGHTS = (1.0, 0.25, 0.125, 1.125)


def euvp_pairs(split: str, root: Path | None = None) -> list[tuple[Path, Path]]:
    """(distorted, reference) paths of one split (``train`` | ``val`` | ``all``), sorted by name."""
    root = Path(root or EUVP_DIR)
    if split not in ("train", "val", "all"):
        raise ValueError("split must be train, val or all")
    out = []
    for p in sorted((root / "distorted").iterdir()) if (root / "distorted").is_dir() else []:
        ref = root / "reference" / p.name
        if p.suffix.lower() not in (".jpg", ".jpeg", ".png") or not ref.exists():
            continue
        if split == "all" or (split == "val") == is_validation(p.stem):
            out.append((p, ref))
    return out


def read_pairs(split: str, root: Path | None = None, limit: int = 0) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, distorted RGB, reference RGB) of one split; the distorted image resized to the
    reference's size when they differ (EUVP pairs are both 256²)."""
    from .data import read_rgb, resize

    out = []
    for a, b in euvp_pairs(split, root)[: limit or None]:
        x, y = read_rgb(a), read_rgb(b)
        if x.shape != y.shape:
            x = resize(x, (y.shape[1], y.shape[0]))
        out.append((a.name, x, y))
    return out


def training_mix(
    shallow: str = "shallow",
    root: Path | None = None,
    weights: tuple[float, ...] | None = None,
    suim_dir: Path | None = None,
) -> tuple[list, dict]:
    """The ``--data euvp-real`` items for FUnIE-GAN (see the module docstring) and their description;
    `weights` = (pair, degraded reference, identity[, SUIM scenes]) sampling weights (``euvp-real-broad``:
    BROAD_WEIGHTS; ``euvp-real-scenes``: SCENE_WEIGHTS, which adds the SUIM training frames of `suim_dir`
    under the `shallow` degrader as a fourth group)."""
    from .data import Item, read_rgb

    weights = tuple(weights or (PAIR_WEIGHT, DEGRADED_WEIGHT, IDENTITY_WEIGHT))
    w_pair, w_deg, w_id = weights[:3]
    w_scene = weights[3] if len(weights) > 3 else 0.0

    pairs = read_pairs("train", root)
    if not pairs:
        raise FileNotFoundError(f"no EUVP pairs under {Path(root or EUVP_DIR)}: the real training data is missing")
    items = [Item(y, x, None, w_pair, f"euvp:{n}") for n, x, y in pairs]
    items += [Item(y, None, None, w_deg, f"euvp:{n}:degraded", shallow) for n, _x, y in pairs]
    items += [Item(y, y, None, w_id, f"euvp:{n}:identity") for n, _x, y in pairs]
    scenes: list = []
    if w_scene > 0:
        from .suim_real import suim_pairs

        scenes = [p for p, _m in suim_pairs("train", suim_dir)]
        if not scenes:
            raise FileNotFoundError(f"no SUIM images under {suim_dir}: the real training data is missing")
        # one group's weight is shared by its frames, so the mix proportions do not depend on the counts
        items += [
            Item(read_rgb(p), None, None, w_scene * len(pairs) / len(scenes), f"suim:{p.name}:{shallow}", shallow)
            for p in scenes
        ]
    tot = w_pair + w_deg + w_id + w_scene
    name = {BROAD_WEIGHTS: "euvp-real-broad", SCENE_WEIGHTS: "euvp-real-scenes"}.get(weights, "euvp-real")
    desc = {
        "data": name,
        "real": (
            f"EUVP underwater_dark training pairs ({len(pairs)} of {len(euvp_pairs('all', root))}; "
            f"validation = md5(stem) % 10 == 0, {len(euvp_pairs('val', root))} pairs held out): real pairs "
            f"{w_pair / tot:.0%} of samples, their references under the '{shallow}' degradation "
            f"{w_deg / tot:.0%}, identity pairs {w_id / tot:.0%}"
            + (
                f", SUIM training frames ({len(scenes)}) under the '{shallow}' degradation {w_scene / tot:.0%}"
                if scenes
                else ""
            )
        ),
        "licence": "EUVP (Islam et al. 2020) research dataset terms",
        "n_items": len(items),
    }
    return items, desc
