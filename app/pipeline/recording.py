"""Recording a live stream: MP4 with overlays burned in + a per-frame sidecar (JSON and CSV).

Frame i of the MP4 is shown at t = i / fps; sidecar entry i carries the same `frame_index` and `t`
plus the stream sequence number, the capture time, the latency and every non-image result, so
replay aligns results with frames by timestamp. Encoding runs in the recorder's own thread behind a
bounded queue (the stream's processing thread never waits on the encoder).

`RecordingService` owns the running recorders (one per stream, a thread-safe table) and the
saved recordings (rows + their files); the REST routes and the player only call it. Its errors
are `RecordingError`s carrying the HTTP-style `status` the API answers with (404 / 409).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import queue
import threading
from pathlib import Path
from typing import Any, cast

from sqlalchemy import select

from app.media import VideoWriter
from app.pipeline.streams import Processed, Stream, StreamManager
from app.render.compare import as_rgb
from app.render.overlay import burn
from app.store.db import Database, RecordingRow, utcnow
from app.store.files import atomic_write_bytes, atomic_write_json, new_id

log = logging.getLogger(__name__)


def flatten_scalars(outputs: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested result dicts → flat `{"a.b": scalar}` columns for the CSV sidecar."""
    flat: dict[str, Any] = {}
    for k, v in outputs.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            flat.update(flatten_scalars(v, key + "."))
        elif isinstance(v, (int, float, str, bool)) or v is None:
            flat[key] = v
        else:
            flat[key] = json.dumps(v)
    return flat


class Recorder:
    def __init__(
        self,
        stream: Stream,
        folder: Path,
        db: Database,
        fps: float | None = None,
        overlay: bool = True,
        max_queue: int = 60,
    ) -> None:
        self.id = new_id()
        self.stream = stream
        self.folder = Path(folder) / self.id
        self.folder.mkdir(parents=True, exist_ok=True)
        self.db = db
        self.fps = float(fps or round(stream.source.fps_in) or 15.0)
        self.overlay = overlay
        self.entries: list[dict[str, Any]] = []
        self.dropped = 0
        self._q: queue.Queue[Processed | None] = queue.Queue(maxsize=max_queue)
        self._writer = VideoWriter(self.folder / "recording.mp4", fps=self.fps)
        self._thread = threading.Thread(target=self._loop, name=f"rec-{self.id}", daemon=True)
        with db.session() as s:
            s.add(RecordingRow(id=self.id, stream_id=stream.id, folder=str(self.folder), fps=self.fps))
        self._unsub = stream.subscribe(self._offer)
        self._thread.start()

    def _offer(self, p: Processed) -> None:
        try:
            self._q.put_nowait(p)
        except queue.Full:
            self.dropped += 1

    def _loop(self) -> None:
        try:
            self._encode()
        except Exception:  # logged; e.g. nothing recorded: VideoWriter refuses an empty file
            log.exception("recording %s ended with an error", self.id)
            self._writer.abort()

    def _encode(self) -> None:
        with self._writer as vw:
            while True:
                p = self._q.get()
                if p is None:
                    break
                i = len(self.entries)
                t = i / self.fps
                img = as_rgb(p.display if p.display is not None else p.raw)
                data = {**p.data, "latency_ms": round(p.latency_ms, 2)}
                if self.overlay:
                    img = burn(img, i, t, data, p.result.timings_ms)
                vw.write(img)
                self.entries.append(
                    {
                        "frame_index": i,
                        "t": t,
                        "seq": p.seq,
                        "capture_t": p.result.timestamp,
                        "latency_ms": round(p.latency_ms, 3),
                        "outputs": p.data,
                        "timings_ms": {k: round(v, 3) for k, v in p.result.timings_ms.items()},
                    }
                )

    def stop(self, media_store=None) -> dict[str, Any]:
        """Finish the MP4 and the sidecars; register the MP4 as media so the player can replay it."""
        self._unsub()
        self._q.put(None)
        self._thread.join(timeout=60)
        sidecar = {
            "recording_id": self.id,
            "stream_id": self.stream.id,
            "url": self.stream.url,
            "pipeline": self.stream.pipeline,
            "fps": self.fps,
            "frames": len(self.entries),
            "dropped": self.dropped,
            "results": self.entries,
        }
        atomic_write_json(self.folder / "sidecar.json", sidecar)
        rows = [
            {
                "frame_index": e["frame_index"],
                "t": e["t"],
                "seq": e["seq"],
                "latency_ms": e["latency_ms"],
                **flatten_scalars(e["outputs"]),
            }
            for e in self.entries
        ]
        lead = ["frame_index", "t", "seq", "latency_ms"]
        cols = lead + sorted({k for r in rows for k in r} - set(lead))
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
        atomic_write_bytes(self.folder / "results.csv", buf.getvalue().encode())
        media_id = None
        if media_store is not None and self.entries:
            media_id = media_store.ingest_file(self.folder / "recording.mp4", f"recording-{self.id}.mp4").id
        with self.db.session() as s:
            row = cast(RecordingRow, s.get(RecordingRow, self.id))  # written when the recording started
            row.status = "done" if self.entries else "empty"
            row.frames = len(self.entries)
            row.media_id = media_id
            row.finished_at = utcnow()
        return {
            "id": self.id,
            "frames": len(self.entries),
            "dropped": self.dropped,
            "media_id": media_id,
            "folder": str(self.folder),
        }


#: the files of a saved recording and their media types
RECORDING_FILES = {"recording.mp4": "video/mp4", "sidecar.json": "application/json", "results.csv": "text/csv"}


class RecordingError(Exception):
    """A recording request that cannot be served; `status` is the HTTP status the API answers with."""

    status = 409


class StreamNotFound(RecordingError):
    status = 404

    def __init__(self, stream_id: str) -> None:
        super().__init__(f"stream {stream_id!r} not found")


class AlreadyRecording(RecordingError):
    def __init__(self, stream_id: str, recording_id: str) -> None:
        self.recording_id = recording_id
        super().__init__(f"stream {stream_id!r} is already recording ({recording_id})")


class NotRecording(RecordingError):
    def __init__(self, stream_id: str) -> None:
        super().__init__(f"stream {stream_id!r} is not recording")


class RecordingNotFound(RecordingError):
    status = 404

    def __init__(self, recording_id: str) -> None:
        super().__init__(f"recording {recording_id!r} not found")


class NoSuchRecordingFile(RecordingError):
    status = 404

    def __init__(self, name: str) -> None:
        super().__init__(f"no file {name!r}")


class RecordingFileNotWritten(RecordingError):
    def __init__(self, name: str, status: str) -> None:
        super().__init__(f"{name} is not written yet (status {status})")


class RecordingService:
    """Start/stop the recording of a stream and read the saved recordings.

    `recorders` (stream id → running `Recorder`) is the live table; pass a dict to share it."""

    def __init__(
        self,
        streams: StreamManager,
        db: Database,
        folder: Path,
        media_store: Any = None,
        recorders: dict[str, Recorder] | None = None,
    ) -> None:
        self.streams = streams
        self.db = db
        self.folder = Path(folder)
        self.media_store = media_store
        self.recorders: dict[str, Recorder] = {} if recorders is None else recorders
        self._lock = threading.Lock()

    # -- running recordings ------------------------------------------------------------------------

    def start(self, stream_id: str, overlay: bool = True) -> Recorder:
        """Start recording `stream_id`; StreamNotFound, AlreadyRecording."""
        with self._lock:
            st = self.streams.get(stream_id)
            if st is None:
                raise StreamNotFound(stream_id)
            running = self.recorders.get(stream_id)
            if running is not None:
                raise AlreadyRecording(stream_id, running.id)
            rec = Recorder(st, self.folder, self.db, overlay=overlay)
            self.recorders[stream_id] = rec
            return rec

    def ensure(self, stream_id: str, overlay: bool = True) -> Recorder | None:
        """The running recorder of `stream_id`, started if none runs; None for an unknown stream."""
        try:
            return self.start(stream_id, overlay)
        except StreamNotFound:
            return None
        except AlreadyRecording:
            with self._lock:
                rec = self.recorders.get(stream_id)
            return rec if rec is not None else self.ensure(stream_id, overlay)  # stopped meanwhile

    def stop(self, stream_id: str) -> dict[str, Any]:
        """Finish the recording of `stream_id` (its MP4 becomes media); NotRecording."""
        with self._lock:
            rec = self.recorders.pop(stream_id, None)
        if rec is None:
            raise NotRecording(stream_id)
        return rec.stop(self.media_store)

    def stop_if_recording(self, stream_id: str) -> dict[str, Any] | None:
        try:
            return self.stop(stream_id)
        except NotRecording:
            return None

    def stop_all(self) -> None:
        with self._lock:
            ids = list(self.recorders)
        for sid in ids:
            self.stop_if_recording(sid)

    def active(self, stream_id: str) -> dict[str, Any] | None:
        """`{"id", "frames"}` of the running recording of `stream_id`, or None."""
        with self._lock:
            rec = self.recorders.get(stream_id)
        return None if rec is None else {"id": rec.id, "frames": len(rec.entries)}

    def is_recording(self, stream_id: str) -> bool:
        with self._lock:
            return stream_id in self.recorders

    # -- saved recordings --------------------------------------------------------------------------

    def recordings(self) -> list[RecordingRow]:
        """Every recording, newest first."""
        with self.db.session() as s:
            return list(s.scalars(select(RecordingRow).order_by(RecordingRow.created_at.desc())))

    def recording(self, recording_id: str) -> RecordingRow:
        """One recording's row; RecordingNotFound."""
        with self.db.session() as s:
            row = s.get(RecordingRow, recording_id)
        if row is None:
            raise RecordingNotFound(recording_id)
        return row

    def file(self, recording_id: str, name: str) -> tuple[Path, str]:
        """(path, media type) of `name` (one of RECORDING_FILES) of a recording;
        NoSuchRecordingFile, RecordingNotFound, RecordingFileNotWritten (not written yet)."""
        if name not in RECORDING_FILES:
            raise NoSuchRecordingFile(name)
        row = self.recording(recording_id)
        path = Path(row.folder) / name
        if not path.is_file():
            raise RecordingFileNotWritten(name, row.status)
        return path, RECORDING_FILES[name]
