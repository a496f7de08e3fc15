"""Recording a live stream: MP4 with overlays burned in + a per-frame sidecar (JSON and CSV).

Frame i of the MP4 is shown at t = i / fps; sidecar entry i carries the same `frame_index` and `t`
plus the stream sequence number, the capture time, the latency and every non-image result, so
replay aligns results with frames by timestamp. Encoding runs in the recorder's own thread behind a
bounded queue (the stream's processing thread never waits on the encoder).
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

from app.media import VideoWriter
from app.pipeline.streams import Processed, Stream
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
