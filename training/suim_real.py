"""Real SUIM training data (``../shared/data/train/suim``): a fixed 90/10 train/validation split,
cached at a training size, and the targets the three perception tasks derive from it.

Targets (Islam 2021, Ch. 7 §SUIM-derived saliency; Ch. 8 SUIM):
- semantic: the 8 SUIM classes (mask colours decoded by :func:`app.metrics.segmentation.rgb_to_suim`);
- saliency: HD ∪ RO ∪ FV ∪ WR;
- boxes: connected components of HD (``diver``) and RO (``robot``).

The split is by file name (``md5(stem) % 10 == 0`` → validation, ≈ 10 %), so it is the same on every
machine and for every task; every validation number in a card is on this split. The files are
read at run time and never copied into the project; the cache lives under the ignored ``runs/``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import cv2
import numpy as np

TRAIN_ROOT = Path(
    os.environ.get("SEASCOPE_TRAIN_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data" / "train")
)
SUIM_DIR = TRAIN_ROOT / "suim"


def held_out(stem: str, every: int = 10) -> bool:
    """The by-name hold-out rule of every real-data split here: ``md5(stem) % every == 0`` (≈ 1/every)."""
    return int(hashlib.md5(stem.encode()).hexdigest(), 16) % every == 0


def is_validation(stem: str) -> bool:
    """The fixed validation rule: ≈ 10 % of the SUIM training files, by name."""
    return held_out(stem, 10)


def suim_pairs(split: str, root: Path | None = None) -> list[tuple[Path, Path]]:
    """(image, mask) paths of one split (``train`` | ``val`` | ``all``), sorted by name."""
    root = Path(root or SUIM_DIR)
    if split not in ("train", "val", "all"):
        raise ValueError("split must be train, val or all")
    out = []
    for p in sorted((root / "images").glob("*.jpg")):
        m = root / "masks" / (p.stem + ".png")
        if not m.exists():
            continue
        if split == "all" or (split == "val") == is_validation(p.stem):
            out.append((p, m))
    return out


def read_pair(img_path: Path, mask_path: Path, size: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """RGB uint8 image and (H, W) uint8 SUIM labels 0..7; resized to ``size`` = (W, H) when given
    (image area/linear, labels nearest)."""
    from app.metrics.segmentation import rgb_to_suim

    img = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
    msk = cv2.imread(str(mask_path), cv2.IMREAD_COLOR)
    if img is None or msk is None:
        raise ValueError(f"unreadable SUIM pair {img_path.name}")
    img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    lab = rgb_to_suim(cv2.cvtColor(msk, cv2.COLOR_BGR2RGB))
    if lab.shape != img.shape[:2]:
        lab = cv2.resize(lab, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_NEAREST)
    if size is not None:
        interp = cv2.INTER_AREA if img.shape[1] > size[0] else cv2.INTER_LINEAR
        img = cv2.resize(img, size, interpolation=interp)
        lab = cv2.resize(lab, size, interpolation=cv2.INTER_NEAREST)
    return img, lab


def load_split(
    split: str, size: tuple[int, int], cache_dir: Path = Path("runs/.cache"), root: Path | None = None
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Images (n, H, W, 3) uint8, labels (n, H, W) uint8 and stems of a split at ``size`` = (W, H),
    cached as ``suim_real_<split>_<W>x<H>.npz``. Raises FileNotFoundError when the data is absent."""
    pairs = suim_pairs(split, root)
    if not pairs:
        raise FileNotFoundError(
            f"no SUIM training pairs under {root or SUIM_DIR} "
            "(set SEASCOPE_TRAIN_DATA to the folder holding suim/images and suim/masks)"
        )
    path = Path(cache_dir) / f"suim_real_{split}_{size[0]}x{size[1]}.npz"
    stems = [p.stem for p, _ in pairs]
    if path.exists():
        z = np.load(path)
        if list(z["stems"]) == stems:
            return z["images"], z["labels"], stems
    imgs = np.zeros((len(pairs), size[1], size[0], 3), np.uint8)
    labs = np.zeros((len(pairs), size[1], size[0]), np.uint8)
    for i, (p, m) in enumerate(pairs):
        imgs[i], labs[i] = read_pair(p, m, size)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".partial.npz")
    np.savez(tmp, images=imgs, labels=labs, stems=np.array(stems))
    tmp.replace(path)
    return imgs, labs, stems


def saliency_from_labels(labels: np.ndarray) -> np.ndarray:
    """SUIM labels → binary saliency HD ∪ RO ∪ FV ∪ WR (uint8 0/1, same shape)."""
    from app.metrics.segmentation import SUIM_CODES

    return np.isin(labels, [SUIM_CODES.index(c) for c in ("HD", "RO", "FV", "WR")]).astype(np.uint8)


def boxes_from_labels(labels: np.ndarray, min_area: int = 64) -> list[dict]:
    """Diver (HD) and robot (RO) boxes as connected components of their class (the same rule
    ``seascope eval detect`` applies to SUIM masks: :func:`app.metrics.detect_eval.boxes_from_labels`)."""
    from app.metrics.detect_eval import boxes_from_labels as components

    return components(labels, min_area)


def link_split(split: str, out: Path, root: Path | None = None) -> Path:
    """Symlink one split's images and masks into ``out/images`` and ``out/masks`` (nothing copied) so
    the folder-based evaluators (``seascope eval suim|saliency|detect --images --gt``) can read it."""
    out = Path(out)
    for sub in ("images", "masks"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    for img, msk in suim_pairs(split, root):
        for src, sub in ((img, "images"), (msk, "masks")):
            dst = out / sub / src.name
            if not dst.exists():
                dst.symlink_to(src.resolve())
    return out


def write_targets(split: str, out: Path, root: Path | None = None) -> Path:
    """Derived ground truth of one split under ``out`` (an ignored run folder, never the repository):
    ``saliency/<stem>.png`` (0/255, HD ∪ RO ∪ FV ∪ WR) and ``boxes/<stem>.json`` (``{"boxes": [...]}``,
    diver/robot components), at each image's own size."""
    import json

    out = Path(out)
    (out / "saliency").mkdir(parents=True, exist_ok=True)
    (out / "boxes").mkdir(parents=True, exist_ok=True)
    for img, msk in suim_pairs(split, root):
        _, lab = read_pair(img, msk)
        cv2.imwrite(str(out / "saliency" / f"{img.stem}.png"), saliency_from_labels(lab) * 255)
        (out / "boxes" / f"{img.stem}.json").write_text(json.dumps({"boxes": boxes_from_labels(lab)}))
    return out


if __name__ == "__main__":  # python -m training.suim_real OUT [split]: links + derived targets
    import sys

    dest = link_split(sys.argv[2] if len(sys.argv) > 2 else "val", Path(sys.argv[1]))
    write_targets(sys.argv[2] if len(sys.argv) > 2 else "val", dest)
    print(dest)
