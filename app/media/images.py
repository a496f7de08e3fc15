"""Decode / encode still images. Inside the app an image is always ``(H, W, 3) uint8 RGB``.

Decoding uses Pillow's *strict* loader (truncated data raises instead of being padded with grey)
plus explicit end-of-data checks for JPEG (EOI marker) and PNG (IEND chunk), so a file cut short
is rejected with ``MediaError(415)`` even if some other module flipped
``PIL.ImageFile.LOAD_TRUNCATED_IMAGES`` on. Grayscale, palette, RGBA/LA, CMYK and 16-bit/float
inputs are converted to 8-bit RGB (alpha is dropped; 16-bit is scaled by 255/65535). EXIF
orientation is applied.
"""

from __future__ import annotations

import io
import os
import tempfile
import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageFile, ImageOps

from app.frames import check_rgb
from app.media.errors import BAD_PARAMETER, UNSUPPORTED, MediaError
from app.media.sniff import IMAGE_FORMATS, image_size, sniff

_PIL_FORMATS = {"jpeg": "JPEG", "png": "PNG", "bmp": "BMP", "tiff": "TIFF", "webp": "WEBP"}
_EXT_FORMATS = {
    ".jpg": "jpeg",
    ".jpeg": "jpeg",
    ".jpe": "jpeg",
    ".png": "png",
    ".bmp": "bmp",
    ".tif": "tiff",
    ".tiff": "tiff",
    ".webp": "webp",
}
# JPEGs may carry trailing data after EOI (maker-note trailers, padding); search this far back.
_JPEG_EOI_WINDOW = 1 << 20
TOO_LARGE = 413
# largest image decoded (width x height); the API sets it from SEASCOPE_MAX_IMAGE_PIXELS
_max_pixels = 40_000_000
# process umask, read once at import (os.umask can only be read by setting it, which is racy)
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def set_max_pixels(n: int) -> None:
    """Set the largest image (width × height) :func:`decode_image` accepts."""
    global _max_pixels
    _max_pixels = int(n)


def max_pixels() -> int:
    return _max_pixels


def check_pixels(width: int, height: int, what: str = "image") -> None:
    """``MediaError(413)`` when a ``width`` × ``height`` image or frame is above the pixel limit."""
    if int(width) * int(height) > _max_pixels:
        raise MediaError(
            f"{what} of {width}x{height} = {width * height / 1e6:.1f} MP is above the limit of "
            f"{_max_pixels / 1e6:g} MP (SEASCOPE_MAX_IMAGE_PIXELS)",
            TOO_LARGE,
        )


def _check_complete(data: bytes, fmt: str) -> None:
    """Cheap end-of-data checks that catch files cut short."""
    if fmt == "jpeg":
        tail = data[-_JPEG_EOI_WINDOW:]
        if b"\xff\xd9" not in tail[2:] and not data.rstrip(b"\x00").endswith(b"\xff\xd9"):
            raise MediaError("truncated JPEG: no end-of-image (FFD9) marker", UNSUPPORTED)
    elif fmt == "png":
        if b"IEND" not in data[-64:]:
            raise MediaError("truncated PNG: no IEND chunk at the end of the data", UNSUPPORTED)


def _to_rgb8(arr: np.ndarray) -> np.ndarray:
    """Convert a gray / gray+alpha / RGB / RGBA array of any numeric dtype to (H, W, 3) uint8."""
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.dtype != np.uint8:
        if arr.dtype == np.bool_:
            arr = arr.astype(np.uint8) * 255
        elif np.issubdtype(arr.dtype, np.floating):
            a = np.nan_to_num(arr.astype(np.float32))
            if a.size and float(a.max()) <= 1.0 + 1e-6:
                a = a * 255.0
            arr = np.clip(a + 0.5, 0, 255).astype(np.uint8)
        else:
            a = arr.astype(np.int64)
            amax = int(a.max()) if a.size else 0
            if arr.dtype in (np.uint16, np.int16) or 255 < amax <= 65535:
                arr = ((np.clip(a, 0, 65535) * 255 + 32767) // 65535).astype(np.uint8)
            elif amax <= 255:
                arr = np.clip(a, 0, 255).astype(np.uint8)
            else:
                arr = ((np.clip(a, 0, None) * 255) // max(amax, 1)).astype(np.uint8)
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    elif arr.ndim == 3 and arr.shape[2] == 2:  # gray + alpha
        arr = np.repeat(arr[:, :, :1], 3, axis=2)
    elif arr.ndim == 3 and arr.shape[2] >= 4:
        arr = arr[:, :, :3]
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise MediaError(f"unsupported image layout {arr.shape}", UNSUPPORTED)
    return np.ascontiguousarray(arr)


def _pil_to_rgb(im: Image.Image) -> np.ndarray:
    mode = im.mode
    if mode in ("RGB",):
        return np.asarray(im, dtype=np.uint8).copy()
    if mode in ("L", "RGBA", "LA"):
        return _to_rgb8(np.asarray(im))
    if mode.startswith("I;16") or mode in ("I", "F"):
        return _to_rgb8(np.asarray(im))
    if mode == "1":
        return _to_rgb8(np.asarray(im.convert("L")))
    # P, PA, CMYK, YCbCr, LAB, HSV, RGBX, ...
    return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()


def _decode_cv2(data: bytes) -> np.ndarray | None:
    buf = np.frombuffer(data, dtype=np.uint8)
    arr = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED | cv2.IMREAD_ANYDEPTH)
    if arr is None:
        return None
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = arr[:, :, ::-1]
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = arr[:, :, [2, 1, 0, 3]]
    return _to_rgb8(arr)


def decode_image(data: bytes) -> np.ndarray:
    """Decode JPEG / PNG / BMP / TIFF / WebP bytes to ``(H, W, 3) uint8 RGB``.

    Raises:
        MediaError(415): empty, unrecognised (by magic bytes), undecodable or truncated data.
        MediaError(413): more pixels than :func:`max_pixels`, read from the header before decoding.
    """
    if isinstance(data, (bytearray, memoryview)):
        data = bytes(data)
    if not isinstance(data, bytes):
        raise MediaError(f"expected bytes, got {type(data).__name__}", BAD_PARAMETER)
    if len(data) == 0:
        raise MediaError("empty image data (0 bytes)", UNSUPPORTED)
    fmt = sniff(data[:64])
    if fmt not in IMAGE_FORMATS:
        what = f"'{fmt}' data" if fmt else "unrecognised data"
        raise MediaError(f"not a supported image ({what}); expected JPEG, PNG, BMP, TIFF or WebP", UNSUPPORTED)
    _check_complete(data, fmt)
    pil_error: Exception | None = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data), formats=[_PIL_FORMATS[fmt]]) as im:
                check_pixels(*im.size)
                if ImageFile.LOAD_TRUNCATED_IMAGES:
                    # Someone enabled lenient loading globally; our end-of-data checks still apply.
                    pass
                im.load()
                return _pil_to_rgb(ImageOps.exif_transpose(im) or im)
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
        raise MediaError(f"image too large: {exc}", TOO_LARGE) from exc
    except MediaError:
        raise
    except Exception as exc:  # noqa: BLE001 - Pillow raises OSError/SyntaxError/ValueError/...
        pil_error = exc
    # Pillow cannot represent some TIFF layouts (e.g. 16-bit RGB); let OpenCV try those. Truncated
    # TIFFs make Pillow raise "truncated"/"broken" errors, which we do not second-guess.
    msg = str(pil_error).lower()
    if fmt == "tiff" and "truncat" not in msg and "broken" not in msg:
        size = image_size(data)
        if size is not None:
            check_pixels(*size)
        arr = _decode_cv2(data)
        if arr is not None:
            return arr
    raise MediaError(f"cannot decode {fmt.upper()} image: {pil_error}", UNSUPPORTED) from pil_error


def read_image(path: str | os.PathLike[str]) -> np.ndarray:
    """Read an image file (format from magic bytes) as ``(H, W, 3) uint8 RGB``.

    Raises:
        FileNotFoundError: no such file.
        MediaError(415): see :func:`decode_image`.
    """
    p = Path(path)
    if p.is_dir():
        raise MediaError(f"{p} is a directory, not an image", UNSUPPORTED)
    data = p.read_bytes()
    try:
        return decode_image(data)
    except MediaError as exc:
        raise MediaError(f"{p.name}: {exc.message}", exc.status) from exc


def _bgr(img: np.ndarray) -> np.ndarray:
    """RGB → BGR for OpenCV; single-channel `(H, W) uint8` maps (masks, saliency) pass through."""
    if isinstance(img, np.ndarray) and img.ndim == 2 and img.dtype == np.uint8 and img.size:
        return np.ascontiguousarray(img)
    check_rgb(img, "image")
    return np.ascontiguousarray(img[:, :, ::-1])


def encode_png(img: np.ndarray, compression: int = 3) -> bytes:
    """Encode an ``(H, W, 3) uint8 RGB`` image as PNG bytes."""
    ok, buf = cv2.imencode(".png", _bgr(img), [cv2.IMWRITE_PNG_COMPRESSION, int(compression)])
    if not ok:  # pragma: no cover - cv2 only fails on invalid input, checked above
        raise MediaError("PNG encoding failed", BAD_PARAMETER)
    return buf.tobytes()


def encode_jpeg(img: np.ndarray, quality: int = 90) -> bytes:
    """Encode an ``(H, W, 3) uint8 RGB`` image as baseline JPEG bytes (``quality`` 1..100)."""
    if not 1 <= int(quality) <= 100:
        raise MediaError(f"JPEG quality must be 1..100, got {quality}", BAD_PARAMETER)
    ok, buf = cv2.imencode(".jpg", _bgr(img), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover
        raise MediaError("JPEG encoding failed", BAD_PARAMETER)
    return buf.tobytes()


def encode_image(img: np.ndarray, fmt: str, quality: int = 90) -> bytes:
    """Encode to ``fmt`` in ``{'jpeg', 'png', 'bmp', 'tiff', 'webp'}``."""
    fmt = fmt.lower().lstrip(".")
    fmt = _EXT_FORMATS.get("." + fmt, fmt)
    if fmt == "jpeg":
        return encode_jpeg(img, quality)
    if fmt == "png":
        return encode_png(img)
    if fmt in ("bmp", "tiff", "webp"):
        check_rgb(img, "image")
        bio = io.BytesIO()
        kwargs = {"quality": int(quality)} if fmt == "webp" else {}
        Image.fromarray(img, "RGB").save(bio, format=_PIL_FORMATS[fmt], **kwargs)
        return bio.getvalue()
    raise MediaError(f"unsupported image format for writing: {fmt!r}", BAD_PARAMETER)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same directory + ``os.replace``)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp creates 0600; give the usual permissions
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def write_image(path: str | os.PathLike[str], img: np.ndarray, quality: int = 90) -> Path:
    """Write an RGB image atomically; the format comes from the extension (.jpg .png .bmp .tif .webp)."""
    p = Path(path)
    fmt = _EXT_FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise MediaError(
            f"cannot tell image format from extension {p.suffix!r} (use .jpg .png .bmp .tif .webp)",
            BAD_PARAMETER,
        )
    return atomic_write_bytes(p, encode_image(img, fmt, quality))


__all__ = [
    "atomic_write_bytes",
    "check_pixels",
    "decode_image",
    "encode_image",
    "encode_jpeg",
    "encode_png",
    "max_pixels",
    "read_image",
    "set_max_pixels",
    "write_image",
]
