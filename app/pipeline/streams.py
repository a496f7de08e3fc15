"""Live streams: a `LiveSource` (newest frame wins) feeding a pipeline run in its own thread.

Per stream we measure the per-stage timings and the latency from the moment our decoder produced a
frame to the moment its results are ready ("capture → processed"; the sender's own capture clock is
not available over RTSP/UDP/MJPEG), the input and output frame rates, and how many frames were
dropped because processing was slower than the source. Subscribers (MJPEG re-publisher, pilot view,
recorder) read the newest processed result; nothing ever queues.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import select

from app.media.errors import MediaError
from app.media.live import LiveSource, classify_url
from app.pipeline.core import FrameResult
from app.pipeline.outputs import split_outputs
from app.pipeline.registry import Pipelines
from app.pipeline.sources import check_source
from app.store.db import Database, StreamRow, utcnow
from app.store.files import new_id

log = logging.getLogger(__name__)


def run_stages(
    stages: list, specs: dict, frame, ctx: dict | None = None, timings: dict | None = None
) -> tuple[dict, dict]:
    """Run `stages` on `frame` continuing from `ctx` / `timings` (what `PipelineRun.process` does,
    split so consecutive stage groups can run in different threads)."""
    ctx = dict(ctx or {})
    timings = dict(timings or {})
    for st in stages:
        t0 = time.perf_counter()
        out = st(frame, ctx)
        timings[st.name] = (time.perf_counter() - t0) * 1000.0
        ctx.update(out)
        for key, value in out.items():
            spec = specs.get(key)
            if spec is not None and spec.kind == "image" and isinstance(value, np.ndarray):
                ctx["__last_image__"] = key
    return ctx, timings


@dataclass(frozen=True)
class Processed:
    """The newest processed frame of a stream."""

    seq: int
    raw: np.ndarray
    display: np.ndarray | None  # primary image output (None: pipeline has no image output)
    display_name: str | None
    result: FrameResult
    data: dict[str, Any]
    received: float
    done: float

    @property
    def latency_ms(self) -> float:
        return (self.done - self.received) * 1000.0


def percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p95": None, "p99": None, "mean": None}
    a = np.asarray(values, np.float64)
    p50, p95, p99 = np.percentile(a, [50, 95, 99])
    return {
        "p50": round(float(p50), 2),
        "p95": round(float(p95), 2),
        "p99": round(float(p99), 2),
        "mean": round(float(a.mean()), 2),
    }


@dataclass
class Stream:
    id: str
    url: str
    pipeline: str
    params: dict[str, Any]
    source: LiveSource
    pipelines: Pipelines
    window: int = 300
    latest: Processed | None = None
    processed: int = 0
    errors: int = 0
    last_error: str | None = None
    created_at: float = field(default_factory=time.time)
    _latencies: deque = field(default_factory=lambda: deque(maxlen=300))
    _stage_ms: dict[str, deque] = field(default_factory=dict)
    _done_times: deque = field(default_factory=lambda: deque(maxlen=120))
    _cond: threading.Condition = field(default_factory=threading.Condition)
    _stop: threading.Event = field(default_factory=threading.Event)
    _subscribers: list[Callable[[Processed], None]] = field(default_factory=list)
    _thread: threading.Thread | None = None
    overlap: bool = True  #: overlap the stages of multi-stage, stateless pipelines across frames

    def start(self) -> Stream:
        self._run = self.pipelines.build(self.pipeline, self.params, live=True)  # live: no TTA
        self.source.start()
        self._thread = threading.Thread(target=self._loop, name=f"stream-{self.id}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.source.stop()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._cond:
            self._cond.notify_all()

    @property
    def state(self) -> str:
        return "stopped" if self._stop.is_set() else self.source.state

    def subscribe(self, fn: Callable[[Processed], None]) -> Callable[[], None]:
        self._subscribers.append(fn)
        return lambda: self._subscribers.remove(fn) if fn in self._subscribers else None

    def wait_newer(self, seq: int, timeout: float = 1.0) -> Processed | None:
        with self._cond:
            self._cond.wait_for(
                lambda: self._stop.is_set() or (self.latest is not None and self.latest.seq > seq), timeout
            )
            p = self.latest
        return p if p is not None and p.seq > seq else None

    def _loop(self) -> None:
        if (
            self.overlap
            and len(getattr(self._run, "stages", ())) >= 2
            and hasattr(self._run, "specs")
            and not getattr(getattr(self._run, "spec", None), "stateful", True)
        ):
            return self._loop_overlapped()
        seq = 0
        while not self._stop.is_set():
            lf = self.source.wait_newer(seq, timeout=0.5)
            if lf is None:
                if self.source.state == "failed":
                    return  # the source gave up (not a video): nothing will come
                continue
            seq = lf.seq
            try:
                res = self._run.process(lf.frame)
            except Exception as exc:  # noqa: BLE001 - keep the stream alive, report the error
                self._failed(exc)
                continue
            self._publish(lf, res)

    def _failed(self, exc: Exception) -> None:
        self.errors += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        log.warning("stream %s: pipeline failed: %s", self.id, self.last_error)
        time.sleep(0.05)

    def _loop_overlapped(self) -> None:
        """Stages overlapped across frames: a front thread runs the first stage (the enhancer) on the
        newest frame while this thread runs the later stages (saliency, …) on the previous one. The
        hand-off holds one frame and the newest wins, so queues stay bounded and latency does not
        build up; the networks still share the process's one thread budget, so the overlap buys the
        non-network work (resize, colour transfer, decoding outputs) running beside a network."""
        stages = list(self._run.stages)
        handoff: list = []
        cond = threading.Condition()

        def front() -> None:
            seq = 0
            while not self._stop.is_set():
                lf = self.source.wait_newer(seq, timeout=0.5)
                if lf is None:
                    if self.source.state == "failed":
                        return
                    continue
                seq = lf.seq
                try:
                    ctx, timings = run_stages(stages[:1], self._run.specs, lf.frame)
                except Exception as exc:  # noqa: BLE001 - reported by _failed; the stream goes on
                    self._failed(exc)
                    continue
                with cond:
                    handoff[:] = [(lf, ctx, timings)]  # newest wins
                    cond.notify()

        th = threading.Thread(target=front, name=f"stream-{self.id}-front", daemon=True)
        th.start()
        while not self._stop.is_set():
            with cond:
                cond.wait_for(lambda: handoff or self._stop.is_set() or not th.is_alive(), timeout=0.5)
                if not handoff:
                    if not th.is_alive():
                        return
                    continue
                lf, ctx, timings = handoff.pop()
            try:
                ctx, timings = run_stages(stages[1:], self._run.specs, lf.frame, ctx, timings)
            except Exception as exc:  # noqa: BLE001 - reported by _failed; the stream goes on
                self._failed(exc)
                continue
            outputs = {k: v for k, v in ctx.items() if not k.startswith("__")}
            self._publish(lf, FrameResult(lf.frame.index, lf.frame.timestamp, outputs, self._run.specs, timings))
        th.join(timeout=2)

    def _publish(self, lf, res: FrameResult) -> None:
        seq = lf.seq
        done = time.monotonic()
        images, data = split_outputs(res.outputs, res.specs)
        name = next((n for n in images if res.specs[n].kind == "image"), next(iter(images), None))
        p = Processed(seq, lf.frame.image, images.get(name) if name else None, name, res, data, lf.received, done)
        self.processed += 1
        self._latencies.append(p.latency_ms)
        for k, v in res.timings_ms.items():
            self._stage_ms.setdefault(k, deque(maxlen=self.window)).append(v)
        self._done_times.append(done)
        with self._cond:
            self.latest = p
            self._cond.notify_all()
        for fn in list(self._subscribers):
            try:
                fn(p)
            except Exception:  # logged: one bad subscriber must not stop the stream
                log.exception("stream %s subscriber failed", self.id)

    def fps_out(self) -> float:
        t = [x for x in self._done_times if time.monotonic() - x < 2.0]
        return (len(t) - 1) / max(1e-6, t[-1] - t[0]) if len(t) > 1 else 0.0

    def status(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "url": self.url,
            "kind": self.source.kind,
            "pipeline": self.pipeline,
            "params": self.params,
            "state": self.state,
            "fps": round(self.fps_out(), 2),
            "fps_in": round(self.source.fps_in, 2),
            "latency_ms": percentiles(list(self._latencies)),
            "stages_ms": {k: percentiles(list(v)) for k, v in self._stage_ms.items()},
            "frames_received": self.source.frames_received,
            "frames_processed": self.processed,
            "frames_dropped": max(0, self.source.frames_received - self.processed),
            "reconnects": self.source.reconnects,
            "last_error": self.last_error or self.source.error,
            "outputs": sorted(self.latest.result.outputs) if self.latest else [],
            "links": {
                "self": f"/v1/streams/{self.id}",
                "mjpeg": f"/v1/streams/{self.id}/mjpeg",
                "snapshot": f"/v1/streams/{self.id}/snapshot.jpg",
            },
        }


class StreamManager:
    """Owns the running streams; their definitions are persisted and restarted on the next start.

    `roots`: folders whose files may be streamed (None: any file; see `app.pipeline.sources`);
    `max_failures`: a file source that fails this many times in a row ends `failed` and inactive."""

    def __init__(
        self,
        db: Database,
        pipelines: Pipelines,
        stall_s: float = 2.0,
        roots: list | None = None,
        max_failures: int | None = None,
    ) -> None:
        self.db = db
        self.pipelines = pipelines
        self.stall_s = stall_s
        self.roots = roots
        self.max_failures = max_failures
        self._streams: dict[str, Stream] = {}
        self._lock = threading.Lock()

    def restore(self) -> list[str]:
        with self.db.session() as s:
            rows = list(s.scalars(select(StreamRow).where(StreamRow.active.is_(True))))
        ids = []
        for r in rows:
            try:
                check_source(r.url, self.roots)
            except MediaError as exc:  # saved before the allow-list existed, or a root was removed
                log.warning("not restoring stream %s: %s", r.id, exc)
                self._deactivate(r.id)
                continue
            try:
                self._start(r.id, r.url, r.pipeline, r.params or {})
                ids.append(r.id)
            except Exception:  # logged: one broken stream must not stop the others' restore
                log.exception("could not restore stream %s", r.id)
        return ids

    def create(self, url: str, pipeline: str, params: dict[str, Any] | None = None) -> Stream:
        url = check_source(url, self.roots)  # 422 with the reason for sources that are not allowed
        classify_url(url)  # 422 for unsupported URLs before anything starts
        self.pipelines.build(pipeline, params or {})  # 404/422 for bad pipeline or params
        sid = new_id()
        with self.db.session() as s:
            s.add(StreamRow(id=sid, url=url, pipeline=pipeline, params=params or {}, active=True))
        return self._start(sid, url, pipeline, params or {})

    def _start(self, sid: str, url: str, pipeline: str, params: dict[str, Any]) -> Stream:
        def on_state(state: str, _error: str) -> None:
            if state == "failed":
                self._deactivate(sid)  # not restarted with the server either

        src = LiveSource(url, source_id=sid, stall_s=self.stall_s, on_state=on_state, max_failures=self.max_failures)
        st = Stream(sid, url, pipeline, params, src, self.pipelines)
        with self._lock:
            self._streams[sid] = st
        return st.start()

    def _deactivate(self, sid: str) -> None:
        with self.db.session() as s:
            row = s.get(StreamRow, sid)
            if row is not None and row.active:
                row.active = False
                row.stopped_at = utcnow()

    def get(self, sid: str) -> Stream | None:
        return self._streams.get(sid)

    def list(self) -> list[Stream]:
        return list(self._streams.values())

    def delete(self, sid: str) -> bool:
        with self._lock:
            st = self._streams.pop(sid, None)
        with self.db.session() as s:
            row = s.get(StreamRow, sid)
            if row is not None:
                row.active = False
                row.stopped_at = utcnow()
        if st is None:
            return row is not None
        st.stop()
        return True

    def shutdown(self) -> None:
        for st in list(self._streams.values()):
            st.stop()  # definitions stay active in the DB: they restart with the server
