"""Live sources: RTSP, UDP (RTP / MPEG-TS, as ArduSub/BlueOS ROVs send on port 5600), HTTP MJPEG,
V4L2 webcams and a file played as live.

A `LiveSource` owns one reader thread that decodes continuously and keeps only the **newest**
frame (a slot of size one: older frames are dropped, never queued), so a slow pipeline always
works on the present. When the stream stalls or ends it reconnects with exponential backoff and
reports its state (`connecting` → `running` → `reconnecting` … → `stopped`). A file that fails to
give a frame `max_failures` times in a row (not a video) ends `failed` instead of retrying forever;
network sources and devices keep retrying (a sender may come up later).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from app.frames import Frame
from app.media.errors import MediaError

log = logging.getLogger(__name__)

State = Literal["connecting", "running", "reconnecting", "stopped", "failed"]


@dataclass(frozen=True)
class LiveFrame:
    """The newest decoded frame, stamped when our decoder produced it (monotonic seconds)."""

    frame: Frame
    received: float
    seq: int


@dataclass
class Backoff:
    """Exponential backoff: initial, ×factor per failure, capped; reset after a success."""

    initial: float = 0.25
    factor: float = 2.0
    maximum: float = 5.0
    current: float = field(default=0.0, init=False)

    def next(self) -> float:
        self.current = self.initial if self.current == 0 else min(self.maximum, self.current * self.factor)
        return self.current

    def reset(self) -> None:
        self.current = 0.0


def classify_url(url: str) -> str:
    """'rtsp', 'udp', 'rtp', 'tcp', 'mjpeg' (http/https), 'v4l2' (/dev/video*), 'file'."""
    low = url.lower()
    for scheme in ("rtsp", "rtsps", "udp", "rtp", "tcp", "srt"):
        if low.startswith(scheme + "://"):
            return "rtsp" if scheme.startswith("rtsp") else scheme
    if low.startswith(("http://", "https://")):
        return "mjpeg"
    if low.startswith("/dev/video") or low.startswith("v4l2://"):
        return "v4l2"
    if low.startswith("file://"):
        return "file"
    if Path(url).exists():
        return "file"
    raise MediaError(
        f"unsupported stream URL {url!r}: use rtsp://, udp://, rtp://, http(s):// (MJPEG), /dev/videoN or a file path",
        status=422,
    )


# -- frame producers: generators yielding RGB frames until the stream ends or stalls -------------


def _pyav_frames(url: str, kind: str, stall_s: float, stop: threading.Event) -> Iterator[np.ndarray]:
    import av

    options = {"fflags": "nobuffer", "flags": "low_delay", "probesize": "65536", "analyzeduration": "500000"}
    fmt = None
    target = url
    if kind == "rtsp":
        options.update({"rtsp_transport": "tcp", "stimeout": str(int(stall_s * 1e6))})
    elif kind in ("udp", "rtp"):
        sep = "&" if "?" in url else "?"
        target = f"{url}{sep}timeout={int(stall_s * 1e6)}&fifo_size=1000000&overrun_nonfatal=1"
    elif kind == "v4l2":
        fmt = "v4l2"
        target = url.replace("v4l2://", "")
    container = av.open(target, format=fmt, options=options, timeout=(max(stall_s, 5.0), stall_s))
    try:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        for frame in container.decode(stream):
            if stop.is_set():
                return
            yield frame.to_ndarray(format="rgb24")
    finally:
        container.close()


def _mjpeg_frames(url: str, stall_s: float, stop: threading.Event) -> Iterator[np.ndarray]:
    """HTTP multipart/x-mixed-replace JPEG stream (IP cameras, BlueOS, our own re-publisher)."""
    import httpx

    from app.media.images import decode_image

    with httpx.stream("GET", url, timeout=httpx.Timeout(stall_s, connect=stall_s)) as resp:
        if resp.status_code != 200:
            raise MediaError(f"MJPEG source answered HTTP {resp.status_code}")
        buf = bytearray()
        for chunk in resp.iter_bytes():
            if stop.is_set():
                return
            buf.extend(chunk)
            while True:
                start = buf.find(b"\xff\xd8")
                if start < 0:
                    if len(buf) > 4:
                        del buf[:-4]
                    break
                end = buf.find(b"\xff\xd9", start + 2)
                if end < 0:
                    if start > 0:
                        del buf[:start]
                    break
                jpeg = bytes(buf[start : end + 2])
                del buf[: end + 2]
                try:
                    yield decode_image(jpeg)
                except MediaError:
                    continue  # a torn part: skip it, the next one is complete


def _file_frames(path: str, stop: threading.Event, loop: bool) -> Iterator[np.ndarray]:
    """A file played as live: paced at its own frame rate, looping."""
    from app.media.source import open_media

    path = path.replace("file://", "")
    while not stop.is_set():
        with open_media(path) as src:
            fps = src.info.fps or 15.0
            t0 = time.monotonic()
            for i, f in enumerate(src.frames()):
                if stop.is_set():
                    return
                delay = t0 + i / fps - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                yield f.image
        if not loop:
            return


class LiveSource:
    """Newest-frame-wins reader with reconnect. Thread-safe; `latest()` never blocks."""

    def __init__(
        self,
        url: str,
        source_id: str = "",
        stall_s: float = 2.0,
        loop_file: bool = True,
        backoff: Backoff | None = None,
        on_state: Callable[[State, str], None] | None = None,
        max_failures: int | None = None,
    ) -> None:
        self.url = url
        self.max_failures = max_failures
        self.kind = classify_url(url)
        self.source_id = source_id or url
        self.stall_s = stall_s
        self.loop_file = loop_file
        self.backoff = backoff or Backoff()
        self.on_state = on_state
        self.state: State = "connecting"
        self.error: str | None = None
        self.reconnects = 0
        self.frames_received = 0
        self._latest: LiveFrame | None = None
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._fps = 0.0
        self._thread = threading.Thread(target=self._run, name=f"live-{self.source_id}", daemon=True)

    def start(self) -> LiveSource:
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._thread.join(timeout)
        self._set_state("stopped")

    @property
    def fps_in(self) -> float:
        return self._fps

    def latest(self) -> LiveFrame | None:
        return self._latest

    def wait_newer(self, seq: int, timeout: float = 1.0) -> LiveFrame | None:
        """Block until a frame newer than `seq` arrives (or timeout); returns the newest one."""
        with self._cond:
            self._cond.wait_for(
                lambda: self._stop.is_set() or (self._latest is not None and self._latest.seq > seq), timeout
            )
            lf = self._latest
        return lf if lf is not None and lf.seq > seq else None

    def _set_state(self, state: State, error: str | None = None) -> None:
        if state != self.state or error:
            self.state = state
            if error:
                self.error = error
            if self.on_state:
                try:
                    self.on_state(state, error or "")
                except Exception:  # a failing callback is logged; the reader goes on
                    log.exception("state callback failed")

    def _frames(self) -> Iterator[np.ndarray]:
        if self.kind == "mjpeg":
            return _mjpeg_frames(self.url, self.stall_s, self._stop)
        if self.kind == "file":
            return _file_frames(self.url, self._stop, self.loop_file)
        return _pyav_frames(self.url, self.kind, self.stall_s, self._stop)

    def _run(self) -> None:
        seq = 0
        t_start = None
        failures = 0  # attempts in a row that gave no frame
        while not self._stop.is_set():
            before = self.frames_received
            try:
                arrivals: list[float] = []
                for img in self._frames():
                    now = time.monotonic()
                    if self.state != "running":
                        self._set_state("running")
                        self.backoff.reset()
                    if t_start is None:
                        t_start = now
                    seq += 1
                    arrivals = [t for t in arrivals if now - t < 2.0] + [now]
                    self._fps = (
                        (len(arrivals) - 1) / max(1e-6, arrivals[-1] - arrivals[0]) if len(arrivals) > 1 else 0.0
                    )
                    with self._cond:
                        self._latest = LiveFrame(
                            Frame(img, seq - 1, now - t_start, self.source_id, self._fps), now, seq
                        )
                        self._cond.notify_all()
                    self.frames_received += 1
                if self._stop.is_set():
                    break
                err = "stream ended"
            except Exception as exc:  # noqa: BLE001 - any decoder/network failure → reconnect
                err = f"{type(exc).__name__}: {exc}"
            if self._stop.is_set():
                break
            failures = 0 if self.frames_received > before else failures + 1
            if self.kind == "file" and self.max_failures and failures >= self.max_failures:
                self._set_state("failed", f"gave up after {failures} failed tries: {err}")
                return
            self.reconnects += 1
            self._set_state("reconnecting", err)
            self._stop.wait(self.backoff.next())
        self._set_state("stopped")
