"""Folder-level evaluation: enhancement (PSNR/SSIM/UIQM) and saliency (F_beta^max, S-measure, MAE).

Files are paired by stem (file name without its extension), case-sensitively; image extensions
``.jpg .jpeg .png .bmp .tif .tiff .webp`` (any case) are considered, everything else is ignored. A
prediction whose stem has one more dotted suffix also pairs with the reference stem, e.g.
``3.enhanced.png`` pairs with ``3.jpg`` (an exact stem match is preferred). Images are read with
``cv2.imread`` and converted BGR -> RGB (saliency maps and masks are read as grayscale).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .image_quality import paired_quality, resize_image
from .saliency import evaluate_saliency_maps
from .uiqm import uiqm

__all__ = [
    "IMAGE_EXTENSIONS",
    "list_images",
    "pair_files",
    "read_rgb",
    "read_gray",
    "evaluate_enhancement",
    "evaluate_saliency",
]

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


def list_images(folder: str | Path) -> list[Path]:
    """Sorted image files directly inside ``folder``; ``FileNotFoundError`` if it is not a folder."""
    d = Path(folder)
    if not d.is_dir():
        raise FileNotFoundError(f"image folder not found: {d}")
    return sorted(p for p in d.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS)


def _index(files: list[Path], what: str) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for p in files:
        if p.stem in out:
            raise ValueError(f"ambiguous {what} files with the same stem {p.stem!r}: {out[p.stem].name}, {p.name}")
        out[p.stem] = p
    return out


def pair_files(pred_dir: str | Path, ref_dir: str | Path) -> tuple[list[tuple[str, Path, Path]], list[str], list[str]]:
    """Pair prediction and reference images by stem.

    Returns ``(pairs, missing, unmatched)``: ``pairs`` = sorted ``(stem, pred_path, ref_path)``;
    ``missing`` = reference stems without a prediction; ``unmatched`` = prediction file names
    without a reference. Raises ``FileNotFoundError`` when a folder does not exist or holds no
    images, ``ValueError`` when two files of one folder share a stem or nothing pairs.
    """
    preds = list_images(pred_dir)
    refs = list_images(ref_dir)
    if not preds:
        raise FileNotFoundError(f"no images ({', '.join(IMAGE_EXTENSIONS)}) in prediction folder {pred_dir}")
    if not refs:
        raise FileNotFoundError(f"no images ({', '.join(IMAGE_EXTENSIONS)}) in reference folder {ref_dir}")
    ref_idx = _index(refs, "reference")
    matched: dict[str, Path] = {}
    unmatched: list[str] = []
    # exact stems first, then "<stem>.<suffix>" names, so exact matches win
    for p in sorted(preds, key=lambda q: (q.stem not in ref_idx, q.name)):
        key = p.stem if p.stem in ref_idx else (p.stem.rsplit(".", 1)[0] if "." in p.stem else None)
        if key is None or key not in ref_idx:
            unmatched.append(p.name)
        elif key in matched:
            if p.stem == key:
                raise ValueError(f"ambiguous prediction files for reference {key!r}: {matched[key].name}, {p.name}")
            unmatched.append(p.name)
        else:
            matched[key] = p
    if not matched:
        raise ValueError(
            f"no prediction in {pred_dir} matches a reference in {ref_dir} by file stem "
            f"(e.g. prediction {preds[0].name!r} vs reference {refs[0].name!r})"
        )
    pairs = [(k, matched[k], ref_idx[k]) for k in sorted(matched)]
    missing = sorted(k for k in ref_idx if k not in matched)
    return pairs, missing, sorted(unmatched)


def read_rgb(path: str | Path) -> np.ndarray:
    """Read an image with ``cv2.imread`` as RGB uint8 ``(H, W, 3)``; ``ValueError`` if unreadable."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f"cannot read image {path}")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_gray(path: str | Path) -> np.ndarray:
    """Read an image with ``cv2.imread`` as grayscale uint8 ``(H, W)``; ``ValueError`` if unreadable."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError(f"cannot read image {path}")
    return img


def _stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(a)):  # e.g. PSNR inf of an identical pair
        return {"mean": float(np.mean(a)) if not np.isnan(a).any() else float("nan"), "std": float("nan")}
    return {"mean": float(np.mean(a)), "std": float(np.std(a))}


def evaluate_enhancement(
    pred_dir: str | Path, ref_dir: str | Path, *, size: tuple[int, int] | None = (256, 256)
) -> dict:
    """Evaluate enhanced images against references, the authors' EUVP/UFO-120 convention.

    Per pair: :func:`~app.metrics.image_quality.paired_quality` (both resized to ``size``; SSIM on
    RGB, PSNR on the L channel) and UIQM (:func:`~app.metrics.uiqm.uiqm`) of the prediction at
    ``size`` (the authors resize to 256x256 before UIQM too; ``size=None`` keeps native sizes).
    Returns ``{"n", "pairs": [{"name", "pred", "ref", "psnr", "ssim", "uiqm", "uiqm_ref"}],
    "psnr", "ssim", "uiqm", "uiqm_ref": {"mean", "std"} (population std), "missing": reference stems
    without prediction, "unmatched": prediction names without reference}``. Identical pairs give
    PSNR inf, which makes the PSNR mean inf (and its std NaN).
    """
    pairs, missing, unmatched = pair_files(pred_dir, ref_dir)
    rows = []
    for stem, pp, rp in pairs:
        pred = read_rgb(pp)
        ref = read_rgb(rp)
        q = paired_quality(pred, ref, size=size)
        if size is not None:
            pred, ref = resize_image(pred, size), resize_image(ref, size)
        rows.append(
            {
                "name": stem,
                "pred": str(pp),
                "ref": str(rp),
                "psnr": q["psnr"],
                "ssim": q["ssim"],
                "uiqm": uiqm(pred)["uiqm"],
                "uiqm_ref": uiqm(ref)["uiqm"],
            }
        )
    out: dict = {"n": len(rows), "pairs": rows}
    for k in ("psnr", "ssim", "uiqm", "uiqm_ref"):
        out[k] = _stats([r[k] for r in rows])
    out["missing"] = missing
    out["unmatched"] = unmatched
    return out


def evaluate_saliency(
    pred_dir: str | Path, gt_dir: str | Path, *, size: tuple[int, int] | None = None, beta2: float = 0.3
) -> dict:
    """Evaluate saliency maps against binary gt masks (read as grayscale, gt thresholded at 128).

    ``size = (width, height)`` resizes both maps first (the authors use 256x256 for underwater
    sets); with ``None`` a prediction of another size is resized to its gt's size. Returns the dict
    of :func:`~app.metrics.saliency.evaluate_saliency_maps` (``fbeta_max``, ``fbeta_threshold``,
    ``s_measure``, ``mae``, ``precision``/``recall``/``fbeta_curve`` arrays ``(256,)``, ...) plus
    ``"names"``, ``"missing"`` and ``"unmatched"``.
    """
    pairs, missing, unmatched = pair_files(pred_dir, gt_dir)
    preds, gts = [], []
    for _, pp, gp in pairs:
        p = read_gray(pp)
        g = read_gray(gp)
        if size is not None:
            p, g = resize_image(p, size), resize_image(g, size)
        elif p.shape != g.shape:
            p = resize_image(p, (g.shape[1], g.shape[0]))
        preds.append(p)
        gts.append(g)
    out = evaluate_saliency_maps(preds, gts, beta2=beta2)
    out["names"] = [s for s, _, _ in pairs]
    out["missing"] = missing
    out["unmatched"] = unmatched
    return out
