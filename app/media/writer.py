"""Encode RGB frames to a video file with PyAV, atomically.

``VideoWriter`` encodes into a temporary file next to the destination
(``<name>.tmp-XXXXXXXX<suffix>``) and ``os.replace``-s it onto the destination on :meth:`close`,
so readers never see a half-written video. If the ``with`` block raises, or :meth:`abort` is
called, the temporary file is deleted and the destination is left untouched.

Codec: ``'h264'`` uses libx264 (yuv420p, CRF rate control, keyframe every ~2 s, MP4 with
``+faststart`` so browsers can start playing before the download ends). If this PyAV build has no
libx264 the writer falls back to ``'mpeg4'`` (MPEG-4 Part 2) with a bit rate derived from ``crf``.
``'mjpeg'`` (e.g. for ``.avi``) and ``'mpeg4'`` may also be requested explicitly.

Even dimensions: yuv420p needs an even width and height, so an odd size is **cropped** by one
pixel (the last column and/or the bottom row are dropped); ``writer.size`` reports the encoded
size. Frames whose size differs from the writer's (pre-crop) size are resized to it.
"""

from __future__ import annotations

import math
import os
import secrets
from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any

import av
import cv2
import numpy as np

from app.frames import Frame, check_rgb
from app.media.errors import BAD_PARAMETER, MediaError

_FORMATS = {".mp4": "mp4", ".m4v": "mp4", ".mov": "mov", ".mkv": "matroska", ".avi": "avi", ".webm": "webm"}


def _have_encoder(name: str) -> bool:
    try:
        av.codec.Codec(name, "w")
        return True
    except Exception:  # noqa: BLE001 - UnknownCodecError / ValueError depending on version
        return False


def resolve_codec(codec: str) -> str:
    """Map a requested codec to an encoder available in this PyAV build.

    ``'h264'``/``'libx264'`` -> ``'libx264'`` if present, else ``'mpeg4'``.
    """
    c = codec.lower()
    if c in ("h264", "libx264", "avc"):
        if _have_encoder("libx264"):
            return "libx264"
        return "mpeg4"
    if c in ("mjpeg", "mpeg4"):
        return c
    if _have_encoder(c):
        return c
    raise MediaError(f"video encoder {codec!r} is not available in this PyAV build", BAD_PARAMETER)


def _rate(fps: float) -> Fraction:
    if not (isinstance(fps, (int, float, Fraction)) and math.isfinite(float(fps)) and fps > 0):
        raise MediaError(f"fps must be a positive number, got {fps!r}", BAD_PARAMETER)
    r = Fraction(fps).limit_denominator(1001)
    if abs(float(r) - float(fps)) > 1e-3:
        r = Fraction(fps).limit_denominator(100000)
    return r


class VideoWriter:
    """Write ``(H, W, 3) uint8 RGB`` frames to a video file atomically.

    Args:
        path: destination; the container comes from the suffix (.mp4 .mov .mkv .avi .webm;
            anything else is written as MP4).
        fps: frames per second (may be fractional, e.g. 29.97).
        size: ``(width, height)``; ``None`` takes it from the first frame.
        codec: ``'h264'`` (default; libx264, falling back to ``'mpeg4'``), ``'mpeg4'`` or
            ``'mjpeg'``.
        crf: quality, libx264 CRF scale (0 = lossless ... 51; 23 default, lower = better/larger).
            For mpeg4/mjpeg it sets an equivalent bit rate.
        preset: libx264 preset (speed/size trade-off).
        gop_seconds: keyframe interval in seconds (short GOPs make random access faster).
        options: extra encoder options (strings), passed to FFmpeg.

    Use as a context manager; ``close()`` finishes the file and moves it into place.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        fps: float,
        size: tuple[int, int] | None = None,
        codec: str = "h264",
        crf: int = 23,
        preset: str = "medium",
        gop_seconds: float = 2.0,
        options: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.rate = _rate(fps)
        self.fps = float(self.rate)
        if size is not None:
            w, h = int(size[0]), int(size[1])
            if w < 2 or h < 2:
                raise MediaError(f"video size must be at least 2x2, got {size}", BAD_PARAMETER)
            self._src_size: tuple[int, int] | None = (w, h)
        else:
            self._src_size = None
        if not 0 <= int(crf) <= 51:
            raise MediaError(f"crf must be 0..51, got {crf}", BAD_PARAMETER)
        self.codec = resolve_codec(codec)
        self.crf = int(crf)
        self.preset = preset
        self.gop_seconds = float(gop_seconds)
        self.options = dict(options or {})
        self.frames_written = 0
        self._container: Any = None
        self._stream: Any = None
        self._tmp: Path | None = None
        self._closed = False
        fmt = _FORMATS.get(self.path.suffix.lower(), "mp4")
        self._format = fmt
        suffix = self.path.suffix if self.path.suffix.lower() in _FORMATS else ".mp4"
        self._tmp_suffix = suffix

    # ------------------------------------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int] | None:
        """Encoded ``(width, height)`` (even), once known."""
        if self._src_size is None:
            return None
        w, h = self._src_size
        return (w - w % 2, h - h % 2)

    @property
    def temp_path(self) -> Path | None:
        return self._tmp

    def _open(self) -> None:
        assert self._src_size is not None
        w, h = self.size  # type: ignore[misc]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f"{self.path.name}.tmp-{secrets.token_hex(4)}{self._tmp_suffix}")
        cont_opts: dict[str, str] = {}
        if self._format in ("mp4", "mov"):
            cont_opts["movflags"] = "+faststart"
        self._container = av.open(str(self._tmp), "w", format=self._format, options=cont_opts)
        try:
            opts = dict(self.options)
            bpp = 0.12 * 2.0 ** ((23 - self.crf) / 6.0)  # bits per pixel for bit-rate codecs
            if self.codec == "libx264":
                opts.setdefault("crf", str(self.crf))
                opts.setdefault("preset", self.preset)
                opts.setdefault("keyint_min", str(max(1, int(round(self.fps)))))
            stream = self._container.add_stream(self.codec, rate=self.rate, options=opts)
            stream.width = w
            stream.height = h
            if self.codec == "mjpeg":
                stream.pix_fmt = "yuvj420p"
                stream.bit_rate = int(max(bpp * 4, 0.5) * w * h * self.fps)
            else:
                stream.pix_fmt = "yuv420p"
                if self.codec != "libx264":
                    stream.bit_rate = int(max(bpp, 0.02) * w * h * self.fps)
            stream.codec_context.gop_size = max(1, int(round(self.gop_seconds * self.fps)))
            self._stream = stream
        except BaseException:
            self._discard()
            raise

    def _prepare(self, img: np.ndarray | Frame) -> np.ndarray:
        if isinstance(img, Frame):
            img = img.image
        check_rgb(img, "VideoWriter frame")
        h, w = img.shape[:2]
        if self._src_size is None:
            if w < 2 or h < 2:
                raise MediaError(f"video frames must be at least 2x2, got {w}x{h}", BAD_PARAMETER)
            self._src_size = (w, h)
        sw, sh = self._src_size
        if (w, h) != (sw, sh):
            interp = cv2.INTER_AREA if w * h > sw * sh else cv2.INTER_LINEAR
            img = cv2.resize(img, (sw, sh), interpolation=interp)
        ew, eh = self.size  # type: ignore[misc]
        if (ew, eh) != (sw, sh):
            img = img[:eh, :ew]  # crop the odd last column / bottom row
        return np.ascontiguousarray(img)

    def write(self, img: np.ndarray | Frame) -> None:
        """Append one ``(H, W, 3) uint8 RGB`` frame (or :class:`~app.frames.Frame`)."""
        if self._closed:
            raise MediaError("VideoWriter is closed", BAD_PARAMETER)
        arr = self._prepare(img)
        if self._container is None:
            self._open()
        frame = av.VideoFrame.from_ndarray(arr, format="rgb24")
        frame.pts = self.frames_written
        frame.time_base = 1 / self.rate
        try:
            for packet in self._stream.encode(frame):
                self._container.mux(packet)
        except BaseException:
            self.abort()
            raise
        self.frames_written += 1

    def close(self) -> Path:
        """Flush the encoder, finish the file and move it onto ``path``. Returns ``path``.

        Raises MediaError(422) if no frame was written (nothing is created then).
        """
        if self._closed:
            return self.path
        if self._container is None:
            self._closed = True
            raise MediaError(f"no frames were written to {self.path.name}", BAD_PARAMETER)
        try:
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
            self._container = None
            assert self._tmp is not None
            os.replace(self._tmp, self.path)
            self._tmp = None
        except BaseException:
            self.abort()
            raise
        self._closed = True
        return self.path

    def abort(self) -> None:
        """Stop writing and delete the temporary file; the destination is not touched."""
        self._closed = True
        self._discard()

    def _discard(self) -> None:
        if self._container is not None:
            try:
                self._container.close()
            except Exception:  # noqa: BLE001 - discarding: the partial file is deleted anyway
                pass
            self._container = None
        if self._tmp is not None:
            try:
                self._tmp.unlink()
            except FileNotFoundError:
                pass
            self._tmp = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is not None:
            self.abort()
        else:
            self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort cleanup of an unclosed writer
        try:
            if not self._closed:
                self.abort()
        except Exception:  # noqa: BLE001 - __del__ must never raise (interpreter shutdown)
            pass


def write_video(
    path: str | os.PathLike[str],
    frames: Iterable[np.ndarray | Frame],
    fps: float,
    **kwargs: Any,
) -> Path:
    """Encode an iterable of RGB frames to ``path`` (see :class:`VideoWriter` for ``kwargs``)."""
    with VideoWriter(path, fps, **kwargs) as w:
        for f in frames:
            w.write(f)
    return Path(path)


__all__ = ["VideoWriter", "resolve_codec", "write_video"]
