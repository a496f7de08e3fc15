"""Open footage (video file, still image, image directory, zip of images) with frame-accurate access.

:func:`open_media` returns a :class:`MediaSource`:

* ``len(src)`` / ``src.info.frame_count`` – exact number of frames;
* ``src.read(i)`` – frame ``i`` as ``(H, W, 3) uint8 RGB`` (frame-accurate random access);
* ``src.read_at(t)`` – the last frame whose timestamp is ``<= t`` seconds;
* ``src.timestamp(i)`` – presentation time of frame ``i`` in seconds (first frame = 0.0);
* ``src.frames(start, stop, step)`` – sequential iterator of :class:`app.frames.Frame`.

Video random access: on open the container is demuxed once (packets only, no decoding) to build
a frame index – the sorted presentation timestamps, which also gives the exact frame count – and
the keyframes. ``read(i)`` seeks to the last keyframe at or before frame ``i`` and decodes forward
to the frame whose pts equals ``pts[i]``; the decoder position is cached so reading ``i+1`` after
``i`` (or any frame a short way ahead) decodes forward without seeking. Streams without usable
packet timestamps (missing or duplicate pts) are decoded once on open and then accessed by
decode order, re-opening from the start when reading backwards (correct, but slower).

Every source guards its decoder with a lock, so one source may be shared between threads;
``frames()`` iterators open their own decoder and do not disturb ``read()``.
"""

from __future__ import annotations

import bisect
import math
import os
import re
import threading
import weakref
import zipfile
from collections.abc import Callable, Iterator
from fractions import Fraction
from pathlib import Path, PurePosixPath
from typing import Any

import av
import cv2
import numpy as np

from app.frames import Frame
from app.media.errors import BAD_PARAMETER, UNSUPPORTED, MediaError
from app.media.images import decode_image
from app.media.info import MediaInfo
from app.media.sniff import IMAGE_FORMATS, VIDEO_FORMATS, read_head, sniff

#: Default frame rate given to image sequences (directories / zips) when none is passed.
DEFAULT_SEQUENCE_FPS = 15.0
#: Hard ceiling on one zip member we will inflate (guards against zip bombs); the working limit is
#: :func:`zip_member_limit`, tied to the pixel limit.
MAX_ZIP_MEMBER_BYTES = 512 * 1024 * 1024


def zip_member_limit() -> int:
    """Bytes one zip member may inflate to: 4 bytes per allowed pixel (an uncompressed RGBA frame at the
    pixel limit) plus 1 MiB of headers, never above :data:`MAX_ZIP_MEMBER_BYTES`. A member is read into
    memory only up to this bound (a lying size field cannot make it read more)."""
    from app.media.images import max_pixels

    return min(MAX_ZIP_MEMBER_BYTES, 4 * max_pixels() + (1 << 20))


def _bounded_member_reader(zf: zipfile.ZipFile) -> Callable[[str], bytes]:
    def load(name: str) -> bytes:
        limit = zip_member_limit()
        with zf.open(name) as fh:
            data = fh.read(limit + 1)
        if len(data) > limit:
            raise MediaError(f"{name}: zip member inflates past {limit >> 20} MiB", 413)
        return data

    return load


# FFmpeg demuxers that "succeed" on arbitrary text/image data; never accept them as video.
_REJECTED_DEMUXERS = {"tty", "image2", "image2pipe", "lavfi", "txt", "data", "bin", "ansi"}
# Decode forward instead of seeking when the target is at most this many frames ahead and no
# keyframe lies in between (or always, if seeking would not land any later than where we are).
_MAX_FORWARD_DECODE = 64

_NATURAL_RE = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple[Any, ...]:
    """Sort key that orders ``2.jpg`` before ``10.jpg`` (case-insensitive, digit runs as numbers)."""
    parts = _NATURAL_RE.split(name)
    return tuple((0, int(p), p) if p.isdigit() else (1, p.casefold(), p) for p in parts if p != "")


# ----------------------------------------------------------------------------------------------
# base class
# ----------------------------------------------------------------------------------------------


class MediaSource:
    """Random-access frames of one piece of media. Use :func:`open_media` to create one."""

    info: MediaInfo

    def __init__(self, info: MediaInfo, source_id: str) -> None:
        self.info = info
        self.source_id = source_id
        self._lock = threading.RLock()
        self._closed = False

    # -- size / time ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.info.frame_count

    @property
    def fps(self) -> float:
        return self.info.fps

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_index(self, index: int) -> int:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise MediaError(f"frame index must be an int, got {type(index).__name__}", BAD_PARAMETER)
        i = int(index)
        n = len(self)
        if not 0 <= i < n:
            raise MediaError(f"frame index {i} out of range [0, {n})", BAD_PARAMETER)
        return i

    def _check_open(self) -> None:
        if self._closed:
            raise MediaError(f"media source {self.source_id!r} is closed", BAD_PARAMETER)

    def timestamp(self, index: int) -> float:
        """Presentation time of frame ``index`` in seconds (the first frame is at 0.0)."""
        return self._timestamp(self._check_index(index))

    def _timestamp(self, i: int) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def index_at(self, t_seconds: float) -> int:
        """Index of the last frame whose timestamp is ``<= t_seconds``.

        Raises MediaError(422) for a negative / non-finite time or one past the end of the media.
        """
        try:
            t = float(t_seconds)
        except (TypeError, ValueError) as exc:
            raise MediaError(f"time must be a number, got {t_seconds!r}", BAD_PARAMETER) from exc
        if not math.isfinite(t) or t < 0:
            raise MediaError(f"time {t_seconds!r} s must be finite and >= 0", BAD_PARAMETER)
        n = len(self)
        if self.info.duration_s > 0 and t > self.info.duration_s + 1e-6:
            raise MediaError(
                f"time {t:.3f} s is past the end of the media ({self.info.duration_s:.3f} s)",
                BAD_PARAMETER,
            )
        return max(0, min(n - 1, self._index_at(t + 1e-9)))

    def _index_at(self, t: float) -> int:
        # default: binary search over timestamps (overridden where they are stored)
        lo, hi = 0, len(self) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if self._timestamp(mid) <= t:
                lo = mid
            else:
                hi = mid - 1
        return lo

    # -- frames --------------------------------------------------------------------------------
    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` as a new ``(H, W, 3) uint8 RGB`` array (frame-accurate).

        Raises MediaError(422) for an out-of-range index, MediaError(415) if the data turns out
        to be undecodable.
        """
        i = self._check_index(index)
        with self._lock:
            self._check_open()
            return self._read(i)

    def _read(self, i: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def read_at(self, t_seconds: float) -> np.ndarray:
        """The frame whose timestamp is the last one ``<= t_seconds``."""
        return self.read(self.index_at(t_seconds))

    def read_frame(self, index: int) -> Frame:
        """Frame ``index`` wrapped in a :class:`~app.frames.Frame`."""
        img = self.read(index)
        return self._frame(int(index), img)

    def _frame(self, i: int, img: np.ndarray) -> Frame:
        return Frame(
            image=img,
            index=i,
            timestamp=self._timestamp(i),
            source_id=self.source_id,
            fps=self.info.fps,
        )

    def _range(self, start: int, stop: int | None, step: int) -> range:
        n = len(self)
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 1:
            raise MediaError(f"step must be an int >= 1, got {step!r}", BAD_PARAMETER)
        if isinstance(start, bool) or not isinstance(start, (int, np.integer)) or start < 0:
            raise MediaError(f"start must be an int >= 0, got {start!r}", BAD_PARAMETER)
        # start at/after the end (e.g. resuming a finished job) simply yields nothing
        stop = n if stop is None else min(int(stop), n)
        return range(int(start), max(int(start), stop), int(step))

    def frames(self, start: int = 0, stop: int | None = None, step: int = 1) -> Iterator[Frame]:
        """Yield :class:`~app.frames.Frame` for indices ``range(start, min(stop, len), step)``."""
        for i in self._range(start, stop, step):
            yield self._frame(i, self.read(i))

    def __iter__(self) -> Iterator[Frame]:
        return self.frames()

    # -- lifetime ------------------------------------------------------------------------------
    def close(self) -> None:
        """Release file handles / decoders. Idempotent."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self._close()

    def _close(self) -> None:
        pass

    def __enter__(self) -> MediaSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            if not self._closed:
                self._closed = True
                self._close()
        except Exception:  # noqa: BLE001 - __del__ must never raise (interpreter shutdown)
            pass

    def __repr__(self) -> str:
        i = self.info
        return (
            f"<{type(self).__name__} {self.source_id!r} {i.kind}/{i.container}/{i.codec} "
            f"{i.width}x{i.height} {i.frame_count} frames @ {i.fps:g} fps>"
        )


# ----------------------------------------------------------------------------------------------
# stills and sequences
# ----------------------------------------------------------------------------------------------


class ImageSource(MediaSource):
    """A single still image: one frame at t = 0, fps 0."""

    def __init__(self, image: np.ndarray, fmt: str, source_id: str) -> None:
        h, w = image.shape[:2]
        info = MediaInfo(
            kind="image",
            container=fmt,
            codec=fmt,
            width=w,
            height=h,
            fps=0.0,
            frame_count=1,
            duration_s=0.0,
        )
        super().__init__(info, source_id)
        self._image = image

    def _timestamp(self, i: int) -> float:
        return 0.0

    def index_at(self, t_seconds: float) -> int:
        try:
            t = float(t_seconds)
        except (TypeError, ValueError) as exc:
            raise MediaError(f"time must be a number, got {t_seconds!r}", BAD_PARAMETER) from exc
        if not math.isfinite(t) or t < 0:
            raise MediaError(f"time {t_seconds!r} s must be finite and >= 0", BAD_PARAMETER)
        return 0

    def _read(self, i: int) -> np.ndarray:
        return self._image.copy()

    def _close(self) -> None:
        self._image = np.zeros((1, 1, 3), np.uint8)


class SequenceSource(MediaSource):
    """Numbered stills (a directory or a zip archive) played back at a fixed ``fps``.

    Frame ``i`` is at ``i / fps`` seconds. Images whose size differs from the first image are
    resized to the first image's size so every frame has ``info.width x info.height``.
    """

    def __init__(
        self,
        names: list[str],
        loader: Callable[[str], bytes],
        container: str,
        fps: float,
        source_id: str,
        closer: Callable[[], None] | None = None,
    ) -> None:
        if not names:
            raise MediaError(f"{source_id}: no images found in {container}", UNSUPPORTED)
        self._names = names
        self._loader = loader
        self._closer = closer
        first = self._decode(names[0])
        fmt = sniff(loader(names[0])[:64]) or "image"
        h, w = first.shape[:2]
        info = MediaInfo(
            kind="sequence",
            container=container,
            codec=fmt,
            width=w,
            height=h,
            fps=float(fps),
            frame_count=len(names),
            duration_s=len(names) / float(fps),
        )
        super().__init__(info, source_id)
        self._cache: tuple[int, np.ndarray] | None = (0, first)

    @property
    def names(self) -> list[str]:
        """Member / file names in frame order."""
        return list(self._names)

    def _decode(self, name: str) -> np.ndarray:
        try:
            return decode_image(self._loader(name))
        except MediaError as exc:
            raise MediaError(f"{name}: {exc.message}", exc.status) from exc

    def _timestamp(self, i: int) -> float:
        return i / self.info.fps

    def _index_at(self, t: float) -> int:
        return int(math.floor(t * self.info.fps + 1e-9))

    def _read(self, i: int) -> np.ndarray:
        if self._cache is not None and self._cache[0] == i:
            return self._cache[1].copy()
        img = self._decode(self._names[i])
        if img.shape[:2] != (self.info.height, self.info.width):
            img = cv2.resize(img, (self.info.width, self.info.height), interpolation=cv2.INTER_AREA)
        self._cache = (i, img)
        return img.copy()

    def _close(self) -> None:
        self._cache = None
        if self._closer is not None:
            self._closer()


def _open_directory(path: Path, fps: float, source_id: str) -> SequenceSource:
    files: list[Path] = []
    for p in path.iterdir():
        if p.name.startswith(".") or not p.is_file():
            continue
        if sniff(p) in IMAGE_FORMATS:
            files.append(p)
    files.sort(key=lambda p: natural_key(p.name))
    by_name = {p.name: p for p in files}
    return SequenceSource([p.name for p in files], lambda n: by_name[n].read_bytes(), "dir", fps, source_id)


def _open_zip(path: Path, fps: float, source_id: str) -> SequenceSource:
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise MediaError(f"{path.name}: not a readable zip archive: {exc}", UNSUPPORTED) from exc
    try:
        names: list[str] = []
        for zi in zf.infolist():
            n = zi.filename
            parts = PurePosixPath(n).parts
            if zi.is_dir() or not parts or "__MACOSX" in parts or parts[-1].startswith("."):
                continue
            if zi.file_size > zip_member_limit() or zi.flag_bits & 0x1:  # too big / encrypted
                continue
            try:
                with zf.open(zi) as fh:
                    head = fh.read(64)
            except Exception:  # noqa: BLE001 - corrupt member: skip it
                continue
            if sniff(head) in IMAGE_FORMATS:
                names.append(n)
        names.sort(key=natural_key)
        return SequenceSource(names, _bounded_member_reader(zf), "zip", fps, source_id, closer=zf.close)
    except BaseException:
        zf.close()
        raise


# ----------------------------------------------------------------------------------------------
# video
# ----------------------------------------------------------------------------------------------


class _VideoIndex:
    """Per-frame presentation timestamps (presentation order) and keyframe positions."""

    def __init__(self) -> None:
        self.pts: list[int] = []  # presentation order, stream time base
        self.times: list[float] = []  # seconds from the first frame
        self.key_frames: list[int] = []  # indices (presentation order) of keyframes, ascending
        self.key_seek_ts: dict[int, int] = {}  # keyframe index -> timestamp to seek to
        self.pts_to_index: dict[int, int] = {}
        self.by_pts = True  # False -> access by decode order (no usable pts)


class _Cursor:
    """One open container + decoder positioned somewhere in the stream."""

    def __init__(self, path: str, index: _VideoIndex, threads: bool = True) -> None:
        self._path = path
        self._index = index
        self._threads = threads
        self._container: Any = None
        self._stream: Any = None
        self._gen: Iterator[Any] | None = None
        self.next_index = 0  # index the decoder will produce next (in by_pts mode: a lower bound)
        self._open()

    def _open(self) -> None:
        self.close()
        self._container = av.open(self._path, "r")
        self._stream = self._container.streams.video[0]
        if self._threads:
            # slice threads: no frame-thread pipeline to refill after every seek (measured
            # faster than AUTO/FRAME for random access, equal for sequential decode)
            self._stream.thread_type = "SLICE"
        self._gen = None
        self.next_index = 0

    def _frames(self) -> Iterator[Any]:
        for packet in self._container.demux(self._stream):
            yield from packet.decode()

    def close(self) -> None:
        if self._container is not None:
            try:
                self._container.close()
            except Exception:  # noqa: BLE001 - closing a broken container: nothing left to release
                pass
            self._container = None
            self._gen = None

    def _seek_to_key(self, target: int, back: int = 0) -> None:
        """Seek to the ``back``-th keyframe before the last keyframe at or before ``target``."""
        idx = self._index
        k = bisect.bisect_right(idx.key_frames, target) - 1 - back
        if k <= 0 or idx.key_frames[k] == 0:
            self._rewind()
            return
        ts = idx.key_seek_ts[idx.key_frames[k]]
        self._container.seek(ts, stream=self._stream, backward=True, any_frame=False)
        self._gen = self._frames()
        self.next_index = idx.key_frames[k]

    def _rewind(self) -> None:
        try:
            self._container.seek(self._index.key_seek_ts.get(0, 0), stream=self._stream, backward=True)
            self._gen = self._frames()
        except Exception:  # noqa: BLE001 - some demuxers cannot seek: reopen instead
            self._open()
            self._gen = self._frames()
        self.next_index = 0

    def _should_seek(self, target: int) -> bool:
        if self._gen is None or target < self.next_index:
            return True
        keys = self._index.key_frames
        k = bisect.bisect_right(keys, target) - 1
        key = keys[k] if k >= 0 else 0
        # a keyframe between here and the target: seeking is cheaper if it is far enough ahead
        return key > self.next_index and target - self.next_index > _MAX_FORWARD_DECODE // 4

    def read(self, target: int, convert: bool = True) -> np.ndarray | None:
        """Decode frame ``target``; return RGB (or None when ``convert`` is False)."""
        idx = self._index
        if not idx.by_pts:
            return self._read_sequential(target, convert)
        if self._should_seek(target):
            self._seek_to_key(target)
        for back in (1, 2, None):
            frame = self._decode_until(target)
            if frame is not None:
                return frame.to_ndarray(format="rgb24") if convert else None
            # The demuxer's seek landed after the target (its keyframe index differs from our
            # pts-based one): retry from an earlier keyframe, finally from the start.
            if back is None:
                break
            self._seek_to_key(target, back)
        raise MediaError(f"{Path(self._path).name}: frame {target} could not be decoded", UNSUPPORTED)

    def _decode_until(self, target: int) -> Any:
        idx = self._index
        want = idx.pts[target]
        assert self._gen is not None
        for frame in self._gen:
            pts = frame.pts
            if pts is None:
                continue
            i = idx.pts_to_index.get(pts)
            if i is None:
                continue
            self.next_index = i + 1
            if pts == want:
                return frame
            if pts > want:
                return None  # passed it (only happens if seeking overshot)
        self.next_index = len(idx.pts)
        self._gen = None
        return None

    def _read_sequential(self, target: int, convert: bool) -> np.ndarray | None:
        if self._gen is None or target < self.next_index:
            self._open()
            self._gen = self._frames()
        for frame in self._gen:
            i = self.next_index
            self.next_index += 1
            if i == target:
                return frame.to_ndarray(format="rgb24") if convert else None
        self._gen = None
        raise MediaError(f"{Path(self._path).name}: frame {target} could not be decoded", UNSUPPORTED)


def _av_error(path: Path, exc: BaseException) -> MediaError:
    msg = getattr(exc, "strerror", None) or str(exc)
    return MediaError(f"{path.name}: cannot decode video: {msg}", UNSUPPORTED)


def _read_vint(fh: Any) -> tuple[int, int] | None:
    """Read an EBML variable-length integer: (value with marker removed, length) or None."""
    b = fh.read(1)
    if not b:
        return None
    first = b[0]
    length = 1
    mask = 0x80
    while length <= 8 and not first & mask:
        mask >>= 1
        length += 1
    if length > 8:
        return None
    rest = fh.read(length - 1)
    if len(rest) != length - 1:
        return None
    value = first & (mask - 1)
    for c in rest:
        value = (value << 8) | c
    return value, length


def declared_size_truncated(path: str | os.PathLike[str], kind: str | None) -> bool:
    """True if the container's own size fields say the file is longer than it is.

    mp4: a top-level box runs past the end of the file; avi: the RIFF chunk size; mkv: the
    Segment size (files written live with "unknown" size are not judged).
    """
    p = Path(path)
    size = p.stat().st_size
    try:
        with open(p, "rb") as fh:
            if kind == "avi":
                h = fh.read(8)
                return len(h) == 8 and int.from_bytes(h[4:8], "little") + 8 > size
            if kind == "mp4":
                off = 0
                while off + 8 <= size:
                    fh.seek(off)
                    h = fh.read(16)
                    box = int.from_bytes(h[:4], "big")
                    if box == 1 and len(h) >= 16:
                        box = int.from_bytes(h[8:16], "big")
                    elif box == 0:  # box runs to the end of the file
                        return False
                    if box < 8:
                        return False  # not a box structure we understand: let FFmpeg judge
                    off += box
                return off > size
            if kind == "mkv":
                for expect in (0x1A45DFA3, 0x18538067):  # EBML header, then Segment
                    idv = fh.read(4)
                    if int.from_bytes(idv, "big") != expect:
                        return False
                    v = _read_vint(fh)
                    if v is None:
                        return True
                    value, length = v
                    if value == (1 << (7 * length)) - 1:  # unknown size (live recording)
                        return False
                    if expect == 0x1A45DFA3:
                        fh.seek(value, os.SEEK_CUR)
                    else:
                        return fh.tell() + value > size
    except OSError:
        return False
    return False


class VideoSource(MediaSource):
    """A video file decoded with PyAV/FFmpeg (first video stream)."""

    def __init__(self, path: Path, container_name: str | None, source_id: str) -> None:
        self._path = path
        self._index = _VideoIndex()
        self._cursor: _Cursor | None = None
        self._iter_cursors: weakref.WeakSet[Any] = weakref.WeakSet()
        self._cache: tuple[int, np.ndarray] | None = None
        try:
            info, first = self._probe(container_name)
        except BaseException as exc:
            self._reset_cursor()
            if isinstance(exc, MediaError):
                raise
            if isinstance(exc, (av.FFmpegError, OSError, ValueError, IndexError, KeyError)):
                raise _av_error(path, exc) from exc
            raise
        super().__init__(info, source_id)
        self._cache = (0, first)

    # -- open / index --------------------------------------------------------------------------
    def _probe(self, container_name: str | None) -> tuple[MediaInfo, np.ndarray]:
        path = self._path
        if declared_size_truncated(path, container_name):
            raise MediaError(
                f"{path.name}: truncated {container_name} file (shorter than its header says)",
                UNSUPPORTED,
            )
        container = av.open(str(path), "r")
        try:
            fmt_name = container.format.name.split(",")[0]
            if container_name is None and (fmt_name in _REJECTED_DEMUXERS or fmt_name.endswith("_pipe")):
                raise MediaError(f"{path.name}: not a video file ({fmt_name} data)", UNSUPPORTED)
            if not container.streams.video:
                raise MediaError(f"{path.name}: no video stream in the container", UNSUPPORTED)
            stream = container.streams.video[0]
            codec = stream.codec_context.name
            header_frames = int(stream.frames or 0)
            time_base = stream.time_base or Fraction(1, 90000)
            rate = stream.average_rate or stream.guessed_rate or stream.base_rate
            self._build_index(container, stream)
        finally:
            container.close()
        idx = self._index
        if not idx.by_pts:
            self._index_by_decoding()
        n = len(idx.pts)
        if n == 0:
            raise MediaError(f"{path.name}: the video stream has no frames", UNSUPPORTED)
        # mp4/mov sample tables list every sample: fewer demuxable packets than listed means the
        # file was cut short (e.g. an interrupted upload of a 'faststart' mp4).
        if (container_name == "mp4" or fmt_name == "mov") and header_frames > self._n_packets:
            raise MediaError(
                f"{path.name}: truncated video: header lists {header_frames} frames but only "
                f"{self._n_packets} are present",
                UNSUPPORTED,
            )
        # probe: the first frame must decode
        self._cursor = _Cursor(str(path), idx)
        first = self._cursor.read(0)
        assert first is not None
        h, w = first.shape[:2]
        if idx.by_pts:
            idx.times = [float((p - idx.pts[0]) * time_base) for p in idx.pts]
        fps = float(rate) if rate else 0.0
        if not (fps > 0 and math.isfinite(fps)):
            fps = _fps_from_times(idx.times)
        duration = idx.times[-1] + (1.0 / fps if fps > 0 else 0.0)
        # timestamps are quantised to the time base (1 ms in Matroska): read_at tolerates that
        self._ts_eps = float(time_base) / 2 if idx.by_pts else 1e-6
        info = MediaInfo(
            kind="video",
            container=container_name or fmt_name,
            codec=codec,
            width=w,
            height=h,
            fps=fps,
            frame_count=n,
            duration_s=duration,
        )
        return info, first

    def _build_index(self, container: Any, stream: Any) -> None:
        idx = self._index
        entries: list[tuple[int, bool, int | None]] = []  # (pts, keyframe, dts)
        n_packets = 0
        missing_pts = False
        try:
            for packet in container.demux(stream):
                if packet.size == 0 and packet.pts is None and packet.dts is None:
                    continue  # flush packet
                n_packets += 1
                if packet.is_discard:
                    continue
                if packet.pts is None:
                    missing_pts = True
                    continue
                entries.append((int(packet.pts), bool(packet.is_keyframe), packet.dts))
        except av.FFmpegError:
            # A damaged tail: keep what was demuxed; the truncation / decode checks decide.
            pass
        self._n_packets = n_packets
        entries.sort(key=lambda e: e[0])
        pts = [e[0] for e in entries]
        if missing_pts or len(set(pts)) != len(pts) or not entries:
            idx.by_pts = False
            return
        idx.pts = pts
        idx.pts_to_index = {p: i for i, p in enumerate(pts)}
        for i, (p, key, _dts) in enumerate(entries):
            if key:
                idx.key_frames.append(i)
                # Demuxers index keyframes by presentation time (mov, matroska; avi has pts ==
                # dts): seeking "backward" to the keyframe's pts lands on it. If a demuxer lands
                # later, _Cursor.read retries from an earlier keyframe.
                idx.key_seek_ts[i] = p
        if not idx.key_frames or idx.key_frames[0] != 0:
            idx.key_frames.insert(0, 0)
        idx.key_seek_ts[0] = min([pts[0]] + [int(e[2]) for e in entries if e[2] is not None])

    def _index_by_decoding(self) -> None:
        """Fallback for streams without usable packet pts: decode once, count frames."""
        idx = self._index
        times: list[float] = []
        container = av.open(str(self._path), "r")
        try:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            t0: float | None = None
            rate = stream.average_rate or stream.guessed_rate
            try:
                for n, frame in enumerate(container.decode(stream)):
                    t = frame.time
                    if t is None:
                        t = n / float(rate) if rate else float(n)
                    if t0 is None:
                        t0 = t
                    t = t - t0
                    if times and t <= times[-1]:
                        t = times[-1] + (1.0 / float(rate) if rate else 1e-3)
                    times.append(t)
            except av.FFmpegError:
                if not times:
                    raise
        finally:
            container.close()
        idx.times = times
        idx.pts = list(range(len(times)))
        idx.key_frames = [0]
        idx.key_seek_ts = {0: 0}

    # -- access --------------------------------------------------------------------------------
    def _timestamp(self, i: int) -> float:
        return self._index.times[i]

    def _index_at(self, t: float) -> int:
        return bisect.bisect_right(self._index.times, t + self._ts_eps) - 1

    @property
    def keyframes(self) -> list[int]:
        """Indices of keyframes (presentation order)."""
        return list(self._index.key_frames)

    def _read(self, i: int) -> np.ndarray:
        if self._cache is not None and self._cache[0] == i:
            return self._cache[1].copy()
        if self._cursor is None:
            self._cursor = _Cursor(str(self._path), self._index)
        try:
            img = self._cursor.read(i)
        except MediaError:
            self._reset_cursor()
            raise
        except av.FFmpegError as exc:
            self._reset_cursor()
            raise _av_error(self._path, exc) from exc
        assert img is not None
        self._cache = (i, img)
        return img.copy()

    def _reset_cursor(self) -> None:
        if self._cursor is not None:
            self._cursor.close()
        self._cursor = None

    def frames(self, start: int = 0, stop: int | None = None, step: int = 1) -> Iterator[Frame]:
        """Decode sequentially with a private decoder (does not disturb :meth:`read`)."""
        rng = self._range(start, stop, step)
        self._check_open()
        return self._iter_frames(rng)

    def _iter_frames(self, rng: range) -> Iterator[Frame]:
        if len(rng) == 0:
            return
        try:
            cursor = _Cursor(str(self._path), self._index)
        except av.FFmpegError as exc:
            raise _av_error(self._path, exc) from exc
        self._iter_cursors.add(cursor)
        try:
            for i in rng:
                if self._closed:
                    raise MediaError(f"media source {self.source_id!r} is closed", BAD_PARAMETER)
                try:
                    img = cursor.read(i)
                except av.FFmpegError as exc:
                    raise _av_error(self._path, exc) from exc
                assert img is not None
                yield self._frame(i, img)
        finally:
            cursor.close()

    def _close(self) -> None:
        self._reset_cursor()
        self._cache = None
        for c in list(self._iter_cursors):
            c.close()


def _fps_from_times(times: list[float]) -> float:
    if len(times) < 2:
        return 0.0
    d = np.diff(np.asarray(times, dtype=np.float64))
    d = d[d > 0]
    if d.size == 0:
        return 0.0
    return float(1.0 / np.median(d))


# ----------------------------------------------------------------------------------------------
# entry point
# ----------------------------------------------------------------------------------------------


def open_media(
    path: str | os.PathLike[str],
    *,
    fps: float | None = None,
    source_id: str | None = None,
) -> MediaSource:
    """Open a video file, a still image, a directory of images or a zip of images.

    The kind is decided from magic bytes (:func:`~app.media.sniff.sniff`), never the extension.

    Args:
        path: file or directory.
        fps: frame rate for image sequences (default :data:`DEFAULT_SEQUENCE_FPS`); ignored for
            video (taken from the stream) and still images (always 0).
        source_id: id put on yielded :class:`~app.frames.Frame` objects (default: the path).

    Raises:
        FileNotFoundError: the path does not exist.
        MediaError(415): unsupported, undecodable or truncated media (the video probe opens the
            container, finds a video stream, indexes it and decodes the first frame).
        MediaError(422): invalid ``fps``.
    """
    p = Path(path)
    sid = source_id if source_id is not None else str(p)
    if not p.exists():
        raise FileNotFoundError(f"no such file or directory: {p}")
    seq_fps = DEFAULT_SEQUENCE_FPS if fps is None else float(fps)
    if not (math.isfinite(seq_fps) and seq_fps > 0):
        raise MediaError(f"fps must be > 0, got {fps!r}", BAD_PARAMETER)
    if p.is_dir():
        return _open_directory(p, seq_fps, sid)
    try:
        head = read_head(p)
    except OSError as exc:
        raise MediaError(f"{p.name}: cannot read file: {exc}", UNSUPPORTED) from exc
    if not head:
        raise MediaError(f"{p.name}: empty file (0 bytes)", UNSUPPORTED)
    kind = sniff(head)
    if kind in IMAGE_FORMATS:
        return ImageSource(decode_image(p.read_bytes()), kind, sid)
    if kind == "zip":
        return _open_zip(p, seq_fps, sid)
    if kind in VIDEO_FORMATS or kind is None:
        # kind None: maybe another container FFmpeg knows (MPEG-TS, FLV, ...); the probe decides.
        return VideoSource(p, kind, sid)
    raise MediaError(f"{p.name}: unsupported media type {kind!r}", UNSUPPORTED)  # pragma: no cover


__all__ = [
    "DEFAULT_SEQUENCE_FPS",
    "ImageSource",
    "MediaSource",
    "SequenceSource",
    "VideoSource",
    "natural_key",
    "open_media",
]
