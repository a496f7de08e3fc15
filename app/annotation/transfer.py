"""What crosses the wire into and out of the annotation service: zip import / export, uploaded item
images and mask save bodies (full PNG or JSON deltas, see :func:`app.annotation.masks.decode_payload`).

The HTTP layer only spools uploads to a file and maps the errors raised here: :class:`NotFound`
→ 404, :class:`Conflict` → 409, :class:`ArchiveTooLarge` → 413, :class:`UnsupportedMediaType` → 415,
:class:`MaskError` (and other ``ValueError``) → 422.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.annotation import interop
from app.annotation.interop import ArchiveTooLarge, check_image_file
from app.annotation.masks import MaskError, decode_payload, decode_png
from app.annotation.service import AnnotationService, Conflict, NotFound, SaveResult
from app.media.images import check_pixels
from app.media.sniff import image_size

__all__ = [
    "ArchiveTooLarge",
    "Conflict",
    "MaskError",
    "NotFound",
    "UnsupportedMediaType",
    "ZipExport",
    "add_image_item",
    "check_format",
    "decode_save_body",
    "export_zip",
    "import_zip",
    "save_body",
]


class UnsupportedMediaType(ValueError):
    """A body the service does not read: neither a mask PNG nor JSON, or an unreadable zip (→ 415)."""


# -- zip import / export -----------------------------------------------------------------------
def check_format(fmt: str) -> str:
    """``fmt`` when it is an import / export format (else ValueError → 422)."""
    if fmt not in interop.FORMATS:
        raise ValueError(f"format must be one of {list(interop.FORMATS)}")
    return fmt


def import_zip(
    svc: AnnotationService,
    zip_path: Path,
    fmt: str,
    name: str,
    task: str | None,
    *,
    max_members: int,
    max_bytes: int,
    max_ratio: float | None = None,
) -> str:
    """Extract ``zip_path`` next to itself (bounded, see :func:`interop.extract_zip`) and import it as a
    dataset in ``fmt``; a zip holding one top folder is read from inside it. Returns the dataset id."""
    check_format(fmt)
    zip_path = Path(zip_path)
    try:
        top = interop.extract_zip(zip_path, zip_path.parent / "x", max_members, max_bytes, max_ratio)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError) as exc:
        raise UnsupportedMediaType(f"upload is not a readable zip archive: {exc}") from None
    kids = [p for p in top.iterdir() if not p.name.startswith(("__MACOSX", "."))]
    if len(kids) == 1 and kids[0].is_dir():
        top = kids[0]
    return interop.import_dataset(svc, top, fmt, name or "imported", task)


@dataclass
class ZipExport:
    path: Path  #: the zip
    folder: Path  #: temporary folder holding it (delete when sent)
    filename: str  #: ``<dataset name>-<format>.zip``


def export_zip(svc: AnnotationService, dataset_id: str, fmt: str, tmp_root: Path) -> ZipExport:
    """The dataset exported in ``fmt`` and zipped, in a fresh folder under ``tmp_root`` (removed on failure)."""
    ds = svc.dataset(dataset_id)
    check_format(fmt)
    tmp = Path(tempfile.mkdtemp(dir=tmp_root, prefix="ann-export-"))
    try:
        out = interop.export_dataset(svc, dataset_id, fmt, tmp / "out")
        zpath = tmp / "export.zip"
        with zipfile.ZipFile(zpath, "w", zipfile.ZIP_DEFLATED) as zf:
            for p in sorted(out.rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(out).as_posix())
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ZipExport(zpath, tmp, f"{ds.name}-{fmt}.zip")


def add_image_item(svc: AnnotationService, dataset_id: str, path: Path):
    """An uploaded image file as a new item named after its stem (422 / 413 from the header alone)."""
    check_image_file(path)
    return svc.add_item(dataset_id, path, Path(path).stem)


# -- mask save bodies --------------------------------------------------------------------------
def decode_save_body(
    svc: AnnotationService, item, body: bytes, content_type: str, expected: int
) -> tuple[np.ndarray, str | None]:
    """A save body → (full mask, the ``tool`` a JSON body names). ``image/png`` is the full mask; JSON is
    ``{png}`` (full) or a delta (``rect`` / ``patches``) applied on version ``expected``."""
    ctype = content_type.split(";")[0].strip().lower()
    if ctype == "image/png":
        size = image_size(body)
        if size is not None:
            check_pixels(*size, what="mask")
        return decode_png(body), None
    if ctype not in ("application/json", ""):
        raise UnsupportedMediaType("send image/png or application/json")
    try:
        payload = json.loads(body or b"{}")
    except json.JSONDecodeError as exc:
        raise MaskError(f"body is not JSON: {exc}") from None
    if not isinstance(payload, dict):
        raise MaskError("body must be a JSON object")
    full = "rect" not in payload and "patches" not in payload
    base = None if full or not expected else svc.mask(item.id, expected)
    if base is None:
        base = np.zeros((item.height, item.width), np.uint8)
    tool = payload.get("tool")
    return decode_payload(payload, base), (str(tool) if tool else None)


def save_body(
    svc: AnnotationService, item, body: bytes, content_type: str, expected: int, author: str, tool: str = ""
) -> SaveResult:
    """Decode a save body and store it as version ``expected + 1``; :class:`Conflict` when ``item`` (as
    read by the caller) is no longer at ``expected``. The query ``tool`` wins over the body's."""
    if expected != item.head_version:
        raise Conflict(item.id, expected, item.head_version, svc._author(item.id, item.head_version))
    mask, body_tool = decode_save_body(svc, item, body, content_type, expected)
    return svc.save_mask(item.id, mask, expected, author, tool or body_tool or "")
