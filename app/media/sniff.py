"""Identify media formats by their magic bytes (never by file extension)."""

from __future__ import annotations

import os
from pathlib import Path

#: Formats :func:`sniff` can return that are still images.
IMAGE_FORMATS: frozenset[str] = frozenset({"jpeg", "png", "bmp", "tiff", "webp"})
#: Formats :func:`sniff` can return that are video containers.
VIDEO_FORMATS: frozenset[str] = frozenset({"mp4", "mkv", "avi"})

#: How many leading bytes :func:`sniff` needs.
HEAD_SIZE = 64

# ISO BMFF top-level box types that may legally start a file (QuickTime files written by old tools
# can start with 'mdat', 'wide', 'free', 'skip' or 'pnot' instead of 'ftyp').
_BMFF_FIRST_BOXES = {b"ftyp", b"moov", b"mdat", b"wide", b"free", b"skip", b"pnot", b"styp"}

# BMP DIB header sizes (BITMAPCOREHEADER, OS/2 v2 short, OS/2 v2, INFO, V2, V3, V4, V5).
_BMP_DIB_SIZES = {12, 16, 40, 52, 56, 64, 108, 124}


def read_head(path: str | os.PathLike[str], n: int = HEAD_SIZE) -> bytes:
    """Return the first ``n`` bytes of a file."""
    with open(path, "rb") as fh:
        return fh.read(n)


def sniff(path_or_bytes_head: str | os.PathLike[str] | bytes | bytearray | memoryview) -> str | None:
    """Identify a file's format from its leading bytes.

    Args:
        path_or_bytes_head: a file path (its first bytes are read) or the first bytes of the data
            (at least 16, ideally :data:`HEAD_SIZE`).

    Returns:
        One of ``'jpeg' 'png' 'bmp' 'tiff' 'webp' 'mp4' 'mkv' 'avi' 'zip'`` or ``None`` when the
        data is none of those (e.g. a text file renamed ``.mp4``). ``'mp4'`` covers every ISO base
        media file (MP4, MOV/QuickTime, M4V, 3GP); ``'mkv'`` covers EBML files (Matroska, WebM).
        A directory or unreadable path gives ``None``.
    """
    if isinstance(path_or_bytes_head, (bytes, bytearray, memoryview)):
        head = bytes(path_or_bytes_head[:HEAD_SIZE])
    else:
        p = Path(path_or_bytes_head)
        if not p.is_file():
            return None
        try:
            head = read_head(p)
        except OSError:
            return None
    return _sniff_head(head)


def image_size(path_or_bytes: str | os.PathLike[str] | bytes | bytearray | memoryview) -> tuple[int, int] | None:
    """``(width, height)`` of an image read from its header only (no pixel is decoded), or ``None``
    when the data is not an image Pillow can parse the header of."""
    import io

    from PIL import Image

    try:
        src = (
            io.BytesIO(bytes(path_or_bytes))
            if isinstance(path_or_bytes, (bytes, bytearray, memoryview))
            else open(path_or_bytes, "rb")
        )
    except OSError:
        return None
    try:
        with src, Image.open(src) as im:
            return int(im.size[0]), int(im.size[1])
    except Exception:  # noqa: BLE001 - not an image / corrupt header
        return None


def _sniff_head(h: bytes) -> str | None:
    if len(h) < 4:
        return None
    if h[:3] == b"\xff\xd8\xff":
        return "jpeg"
    if h[:8] == b"\x89PNG\r\n\x1a\n":
        return "png"
    if h[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "tiff"
    if h[:4] == b"RIFF" and len(h) >= 12:
        if h[8:12] == b"WEBP":
            return "webp"
        if h[8:12] in (b"AVI ", b"AVIX"):
            return "avi"
        return None
    if h[:4] == b"\x1a\x45\xdf\xa3":
        return "mkv"
    if h[:4] in (b"PK\x03\x04", b"PK\x05\x06"):
        return "zip"
    if len(h) >= 8 and h[4:8] in _BMFF_FIRST_BOXES:
        size = int.from_bytes(h[:4], "big")
        # size 0 = "to end of file", 1 = 64-bit size follows; otherwise at least the 8-byte header
        if size in (0, 1) or size >= 8:
            return "mp4"
    if h[:2] == b"BM" and len(h) >= 18:
        # 'BM' alone is too weak (a text file may start with "BM"): check the DIB header size
        # and the reserved fields.
        dib = int.from_bytes(h[14:18], "little")
        if dib in _BMP_DIB_SIZES and h[6:10] == b"\x00\x00\x00\x00":
            return "bmp"
    return None


__all__ = ["HEAD_SIZE", "IMAGE_FORMATS", "VIDEO_FORMATS", "image_size", "read_head", "sniff"]
