"""Dataset import / export in the layouts scientists use.

| format   | layout |
|----------|--------|
| suim     | ``images/*.jpg`` + ``masks/*.bmp`` (RGB, 3-bit colours) + ``masks/<CODE>/*.bmp`` (binary per class) |
| ufo120   | ``images/`` (or ``lrd/`` / ``hr/``) + ``mask/*.png`` saliency (imported masks thresholded at 128) |
| coco     | ``images/`` + ``annotations.json`` (one RLE-encoded annotation per class per image, pycocotools) |
| png      | ``images/`` + ``masks/*.png`` index masks + ``labelmap.json`` |
| manifest | ``png`` plus ``manifest.csv`` / ``manifest.json`` (item, state, version, author, tool, time) |

Every export also writes ``manifest.json`` and ``manifest.csv``. Images keep their original bytes.
"""

from __future__ import annotations

import csv
import io
import json
import warnings
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np

from app.annotation.labels import task_classes
from app.annotation.masks import MaskError
from app.annotation.service import IMAGE_EXT, AnnotationService, NotFound, iso
from app.media.images import check_pixels
from app.media.sniff import image_size
from app.metrics.segmentation import SUIM_CLASSES, rgb_to_suim, suim_to_rgb

FORMATS = ("suim", "ufo120", "coco", "png", "manifest")


def _images(folder: Path) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.iterdir()) if p.is_file() and p.suffix.lower() in IMAGE_EXT}


def check_image_file(path: Path, what: str = "image") -> None:
    """A clear error for a file that is no image (MaskError → 422) or too large to decode (MediaError 413),
    from its header alone."""
    size = image_size(path)
    if size is None:
        raise MaskError(f"{what} {path.name!r} is not a readable image")
    check_pixels(*size, what=f"{what} {path.name!r}")


def _read_gray(path: Path) -> np.ndarray:
    check_image_file(path, "mask")
    arr = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if arr is None:
        raise MaskError(f"cannot read mask {path.name!r}")
    return arr


def _read_rgb(path: Path, what: str = "mask") -> np.ndarray:
    check_image_file(path, what)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise MaskError(f"cannot read {what} {path.name!r}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


class ArchiveTooLarge(ValueError):
    """A zip over the member-count or extracted-size limit (HTTP 413)."""


RATIO_FLOOR = 64 * 1024 * 1024  # archives expanding to less than this are never refused for their ratio


def extract_zip(
    path: Path, dest: Path, max_members: int, max_bytes: int, max_ratio: float | None = None, chunk: int = 1 << 20
) -> Path:
    """Extract zip ``path`` into ``dest`` member by member, in ``chunk``-sized reads (never a whole
    member in memory). Refused before writing anything when the archive declares more than
    ``max_members`` members or ``max_bytes`` in total, or (above 64 MiB) expands more than
    ``max_ratio`` times its compressed size — the signature of a zip bomb; image datasets are
    mostly JPEG/PNG and barely compress. Stopped as soon as the bytes actually written pass ``max_bytes``.
    Members that would land outside ``dest`` and encrypted members are a
    ``ValueError``; a corrupt archive raises ``zipfile.BadZipFile``."""
    import zipfile

    root = Path(dest).resolve()
    root.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        if len(infos) > max_members:
            raise ArchiveTooLarge(
                f"zip has {len(infos)} members; the limit is {max_members} (SEASCOPE_MAX_ZIP_MEMBERS)"
            )
        declared = sum(m.file_size for m in infos)
        if declared > max_bytes:
            raise ArchiveTooLarge(
                f"zip expands to {declared} bytes; the limit is {max_bytes} (SEASCOPE_MAX_ZIP_EXTRACT_MB)"
            )
        packed = max(1, sum(m.compress_size for m in infos))
        if max_ratio is not None and declared > RATIO_FLOOR and declared / packed > max_ratio:
            raise ArchiveTooLarge(
                f"zip expands {declared / packed:.0f}x ({packed} → {declared} bytes), more than "
                f"{max_ratio:g}x (SEASCOPE_MAX_ZIP_RATIO): refused as a zip bomb"
            )
        for m in infos:
            try:
                target = (root / m.filename).resolve()
            except (ValueError, OSError):
                raise ValueError(f"zip member {m.filename!r} has an invalid name") from None
            if not target.is_relative_to(root):
                raise ValueError(f"zip member {m.filename!r} escapes the archive")
        written = 0
        for m in infos:
            target = (root / m.filename).resolve()
            if m.is_dir() or target == root:
                target.mkdir(parents=True, exist_ok=True)
                continue
            if m.flag_bits & 0x1:
                raise ValueError(f"zip member {m.filename!r} is encrypted")
            target.parent.mkdir(parents=True, exist_ok=True)
            with zf.open(m) as src, open(target, "wb") as dst:
                while block := src.read(chunk):
                    written += len(block)
                    if written > max_bytes:
                        raise ArchiveTooLarge(
                            f"zip expands past the limit of {max_bytes} bytes (SEASCOPE_MAX_ZIP_EXTRACT_MB)"
                        )
                    dst.write(block)
    return root


def _first_dir(root: Path, names: tuple[str, ...]) -> Path | None:
    for n in names:
        if (root / n).is_dir():
            return root / n
    return None


# ---------------------------------------------------------------------------------------------
# import
def import_dataset(
    svc: AnnotationService, folder: Path, fmt: str, name: str, task: str | None = None, author: str = "import"
) -> str:
    """Import ``folder`` (layout ``fmt``) as a new dataset; returns its id."""
    folder = Path(folder)
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; choose one of {list(FORMATS)}")
    if not folder.is_dir():
        raise FileNotFoundError(folder)
    pairs: list[tuple[Path, np.ndarray | None, str]] = []
    if fmt == "suim":
        task = task or "suim"
        imgs = _images(_first_dir(folder, ("images", "imgs")) or folder)
        mdir = _first_dir(folder, ("masks", "mask")) or folder
        rgb_masks = _images(mdir)
        class_dirs = {c.code: _images(mdir / c.code) for c in SUIM_CLASSES if (mdir / c.code).is_dir()}
        for stem, img in imgs.items():
            if stem in rgb_masks:
                mask = rgb_to_suim(_read_rgb(rgb_masks[stem]))
            elif class_dirs:
                mask = None
                for i, c in enumerate(SUIM_CLASSES):
                    p = class_dirs.get(c.code, {}).get(stem)
                    if p is not None:
                        b = _read_gray(p) >= 128
                        mask = np.zeros(b.shape, np.uint8) if mask is None else mask
                        mask[b] = i
            else:
                mask = None
            pairs.append((img, mask, stem))
    elif fmt == "ufo120":
        task = task or "saliency"
        mask_dir = _first_dir(folder, ("mask", "masks", "gt", "GT"))
        masks = _images(mask_dir) if mask_dir else {}
        cands = [d for d in (_first_dir(folder, (n,)) for n in ("images", "lrd", "hr", "imgs")) if d]
        for stem in sorted(set().union(*[_images(d).keys() for d in cands]) if cands else []):
            m = _read_gray(masks[stem]) if stem in masks else None
            found: Path | None = None
            for d in cands:
                p = _images(d).get(stem)
                if p is not None and (m is None or _read_gray(p).shape == m.shape):
                    found = p
                    break
            if found is None:  # no image of the mask's size: take the first and resize the mask
                found = next(_images(d)[stem] for d in cands if stem in _images(d))
                h, w = _read_rgb(found, "image").shape[:2]
                m = cv2.resize(cast(np.ndarray, m), (w, h), interpolation=cv2.INTER_LINEAR)  # (a mask of another size)
            img = found
            if m is not None and task == "saliency":
                m = np.where(m >= 128, 255, 0).astype(np.uint8)
            pairs.append((img, m, stem))
    elif fmt == "coco":
        from pycocotools import mask as mask_utils

        ann_file = next(
            (
                p
                for p in (folder / "annotations.json", *sorted(folder.glob("*.json")))
                if p.is_file() and p.name != "manifest.json"
            ),
            None,
        )
        if ann_file is None:
            raise FileNotFoundError(f"no COCO JSON in {folder}")
        coco = json.loads(ann_file.read_text())
        cats = {c["id"]: c for c in coco.get("categories", [])}
        task = task or coco.get("info", {}).get("seascope_task") or ("saliency" if len(cats) == 1 else "suim")
        img_dir = _first_dir(folder, ("images",)) or folder
        by_img: dict[int, list] = {}
        for a in coco.get("annotations", []):
            by_img.setdefault(a["image_id"], []).append(a)
        for im in coco.get("images", []):
            h, w = int(im["height"]), int(im["width"])
            mask = np.zeros((h, w), np.uint8)
            for a in sorted(by_img.get(im["id"], []), key=lambda a: a.get("id", 0)):
                seg = a["segmentation"]
                if isinstance(seg, dict):
                    rle = seg if not isinstance(seg.get("counts"), list) else mask_utils.frPyObjects(seg, h, w)
                else:  # polygons
                    rle = mask_utils.merge(mask_utils.frPyObjects(seg, h, w))
                if isinstance(rle.get("counts"), str):
                    rle = {"size": rle["size"], "counts": rle["counts"].encode()}
                with warnings.catch_warnings():  # pycocotools vs NumPy 2 copy-keyword notice
                    warnings.simplefilter("ignore", DeprecationWarning)
                    b = mask_utils.decode(rle).astype(bool)
                cat = cats.get(a["category_id"], {})
                mask[b] = int(cat.get("seascope_value", a["category_id"]))
            pairs.append((img_dir / im["file_name"], mask, Path(im["file_name"]).stem))
    else:  # png / manifest
        lm_path = folder / "labelmap.json"
        labelmap = json.loads(lm_path.read_text()) if lm_path.is_file() else {}
        task = task or labelmap.get("task") or "suim"
        imgs = _images(_first_dir(folder, ("images",)) or folder)
        masks = _images(_first_dir(folder, ("masks", "mask")) or folder / "masks")
        for stem, img in imgs.items():
            pairs.append((img, _read_gray(masks[stem]) if stem in masks else None, stem))
    for img, _, _ in pairs:
        check_image_file(Path(img))
    ds = svc.create_dataset(name, task, source={"import": fmt, "path": str(folder)})
    try:
        for img, mask, stem in pairs:
            svc.add_item(ds.id, img, stem, mask=mask, author=author, tool=f"import:{fmt}")
    except BaseException:  # all or nothing: no half-imported dataset stays behind
        svc.delete_dataset(ds.id)
        raise
    return ds.id


# ---------------------------------------------------------------------------------------------
# export
def _manifest_rows(svc: AnnotationService, dataset_id: str, mask_dir: str, mask_ext: str) -> list[dict]:
    rows = []
    for it in svc.items(dataset_id):
        v = svc.version(it.id)
        rows.append(
            {
                "item_id": it.id,
                "name": it.name,
                "image": f"images/{it.name}{Path(it.image_path).suffix}",
                "mask": f"{mask_dir}/{it.name}{mask_ext}" if v else "",
                "width": it.width,
                "height": it.height,
                "state": it.state,
                "version": it.head_version,
                "author": v.author if v else "",
                "tool": v.tool if v else "",
                "saved_at": iso(v.created_at) if v else "",
                "media_id": it.media_id or "",
                "frame_index": "" if it.frame_index is None else it.frame_index,
            }
        )
    return rows


def export_dataset(svc: AnnotationService, dataset_id: str, fmt: str, out: Path) -> Path:
    """Write dataset ``dataset_id`` to folder ``out`` in layout ``fmt``; returns ``out``."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; choose one of {list(FORMATS)}")
    ds = svc.dataset(dataset_id)
    out = Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    items = svc.items(dataset_id)
    suim_like = ds.task in ("suim", "suim5")
    mask_dir, mask_ext = {"suim": ("masks", ".bmp"), "ufo120": ("mask", ".png"), "coco": ("", "")}.get(
        fmt, ("masks", ".png")
    )
    if fmt == "suim" and not suim_like:
        raise ValueError("SUIM layout needs a SUIM task dataset")
    coco: dict[str, Any] = {
        "info": {"description": ds.name, "seascope_task": ds.task},
        "images": [],
        "annotations": [],
        "categories": [],
    }
    if fmt == "coco":
        from pycocotools import mask as mask_utils

        for c in ds.classes:
            if c["value"] == 0:
                continue
            coco["categories"].append(
                {
                    "id": len(coco["categories"]) + 1,
                    "name": c["name"],
                    "supercategory": c["code"],
                    "seascope_value": c["value"],
                }
            )
        cat_of = {c["seascope_value"]: c["id"] for c in coco["categories"]}
    for k, it in enumerate(items):
        src = svc.image_path(it)
        (out / "images" / f"{it.name}{src.suffix}").write_bytes(src.read_bytes())
        if it.head_version == 0 and fmt != "coco":
            continue
        m = svc.mask(it.id)
        if fmt == "suim":
            (out / "masks").mkdir(exist_ok=True)
            cv2.imwrite(str(out / "masks" / f"{it.name}.bmp"), cv2.cvtColor(suim_to_rgb(m), cv2.COLOR_RGB2BGR))
            for c in ds.classes:
                d = out / "masks" / c["code"]
                d.mkdir(exist_ok=True)
                cv2.imwrite(str(d / f"{it.name}.bmp"), np.where(m == c["value"], 255, 0).astype(np.uint8))
        elif fmt == "ufo120":  # saliency PNGs; a SUIM dataset exports its foreground (any class but BW)
            (out / "mask").mkdir(exist_ok=True)
            cv2.imwrite(
                str(out / "mask" / f"{it.name}.png"), m if not suim_like else np.where(m > 0, 255, 0).astype(np.uint8)
            )
        elif fmt == "coco":
            coco["images"].append(
                {
                    "id": k + 1,
                    "file_name": f"{it.name}{src.suffix}",
                    "width": it.width,
                    "height": it.height,
                    "seascope_item": it.id,
                }
            )
            if it.head_version == 0:
                continue
            for value in np.unique(m):
                if int(value) == 0:
                    continue
                b = np.asfortranarray((m == value).astype(np.uint8))
                rle = mask_utils.encode(b)
                cat = cat_of.get(int(value))
                if cat is None:  # soft saliency levels outside the legend
                    cat = len(coco["categories"]) + 1
                    coco["categories"].append(
                        {"id": cat, "name": f"level {int(value)}", "supercategory": "SAL", "seascope_value": int(value)}
                    )
                    cat_of[int(value)] = cat
                coco["annotations"].append(
                    {
                        "id": len(coco["annotations"]) + 1,
                        "image_id": k + 1,
                        "category_id": cat,
                        "iscrowd": 1,
                        "segmentation": {"size": [int(s) for s in rle["size"]], "counts": rle["counts"].decode()},
                        "area": float(mask_utils.area(rle)),
                        "bbox": [float(v) for v in mask_utils.toBbox(rle)],
                    }
                )
        else:
            (out / "masks").mkdir(exist_ok=True)
            cv2.imwrite(str(out / "masks" / f"{it.name}.png"), m)
    if fmt == "coco":
        (out / "annotations.json").write_text(json.dumps(coco))
    if fmt in ("png", "manifest"):
        (out / "labelmap.json").write_text(json.dumps({"task": ds.task, "classes": task_classes(ds.task)}, indent=2))
    rows = _manifest_rows(svc, dataset_id, mask_dir or "annotations.json", mask_ext)
    (out / "manifest.json").write_text(
        json.dumps({"dataset": ds.id, "name": ds.name, "task": ds.task, "format": fmt, "items": rows}, indent=2)
    )
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "manifest.csv").write_text(buf.getvalue())
    return out


# ---------------------------------------------------------------------------------------------
# other sources
def dataset_from_folder(svc: AnnotationService, folder: Path, name: str, task: str) -> str:
    """Every image of ``folder`` (sorted) becomes an item without a mask."""
    ds = svc.create_dataset(name, task, source={"folder": str(folder)})
    for stem, p in _images(Path(folder)).items():
        svc.add_item(ds.id, p, stem)
    return ds.id


def dataset_from_media(
    svc: AnnotationService,
    media_id: str,
    name: str,
    task: str,
    *,
    start: int = 0,
    stop: int | None = None,
    step: int = 1,
    max_frames: int = 500,
) -> str:
    """Frames ``start:stop:step`` of a registered media (video, image, folder, zip) become items."""
    from app.media import open_media

    row = svc.media.get(media_id) if svc.media is not None else None
    if row is None:
        raise NotFound(f"media {media_id} not found")
    ds = svc.create_dataset(name, task, source={"media_id": media_id, "start": start, "step": step})
    src = open_media(row.path)
    try:
        n = getattr(src, "frame_count", None) or row.frame_count or 1
        stop = n if stop is None else min(stop, n)
        for k, i in enumerate(range(start, stop, max(1, step))):
            if k >= max_frames:
                break
            svc.add_item(ds.id, src.read(i), f"{Path(row.filename).stem}_{i:06d}", media_id=media_id, frame_index=i)
    finally:
        close = getattr(src, "close", None)
        if close:
            close()
    return ds.id


def dataset_from_dataset(
    svc: AnnotationService, source_id: str, name: str, task: str | None = None, with_masks: bool = True
) -> str:
    """A copy of another dataset (images, and head masks as version 1 when ``with_masks``)."""
    src = svc.dataset(source_id)
    ds = svc.create_dataset(name, task or src.task, source={"dataset": source_id})
    for it in svc.items(source_id):
        mask = svc.mask(it.id) if with_masks and it.head_version else None
        svc.add_item(
            ds.id,
            svc.image_path(it),
            it.name,
            mask=mask,
            tool=f"copy:{source_id}",
            media_id=it.media_id,
            frame_index=it.frame_index,
        )
    return ds.id
