"""The player's work, without widgets: decode the current frame, prepare first-use models on their
own clock, run the pipeline, measure UIQM, pace playback and follow live streams.

`PlayerLoop` runs one thread per browser client. It reads `PlayerState` (which the view's
callbacks change) and reports through a `PlayerView` (the widgets): status lines, the preparing
state, frames to show and live frames. Results belong to the frame and the pipeline they came from:
a frame whose pipeline changed while it ran is dropped, never shown for the new one. A model's
first use (backend selection + compile) is prepared before the frame runs and is reported as
preparation, never as inference time.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from app.frames import Frame
from app.media import open_media
from app.pipeline import model_prep
from app.render.compare import as_rgb
from app.render.processed import processed_view

NONE = "(none)"
#: processing slower than this shows a 'running…' state with the elapsed time
BUSY_AFTER_S = 0.4


@dataclass
class PlayerState:
    media_id: str | None = None
    live_id: str | None = None
    pipeline: str = NONE
    output: str | None = None
    view: str = "split"
    split: float = 0.5
    index: int = 0
    playing: bool = False
    speed: float = 1.0
    uiqm: bool = True
    hidden: frozenset[str] = frozenset()  #: mask class codes not drawn (per-class toggles)
    dirty: bool = True
    stop: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)


@dataclass
class FrameResult:
    """One processed frame, as the view shows it."""

    index: int
    count: int
    image: np.ndarray
    processed: np.ndarray | None
    pname: str
    timings: dict[str, float]
    uiqm: dict[str, float]
    scalars: dict[str, float]
    first_use: list[str]
    decode_ms: float
    pipeline: str
    outputs: dict[str, Any] | None
    timestamp: float = 0.0
    info: Any = None  #: the source's `MediaInfo` (size, fps)


class PlayerView(Protocol):
    """What the loop needs from the widgets."""

    def status(self, text: str) -> None: ...
    def show_preparing(
        self, models: list[str], elapsed: float, index: int, count: int, image: np.ndarray, frame_too: bool
    ) -> None: ...
    def preparing_done(self) -> None: ...
    def outputs_changed(self, kinds: dict[str, str]) -> None: ...
    def show_result(self, result: FrameResult) -> None: ...
    def show_live(self, packet, stream) -> None: ...
    def set_frame(self, index: int) -> None: ...


class PlayerLoop:
    """Decoding, pipeline runs and per-frame UIQM for one client (see the module docstring)."""

    def __init__(self, services, state: PlayerState, view: PlayerView, name: str = "player") -> None:
        self.svc, self.state, self.view = services, state, view
        self._src: Any = None  # the open MediaSource of the current media
        self._src_id: str | None = None
        self._run = None
        self._run_key: tuple | None = None
        self.prep_times: dict[str, float] = {}  # model id → seconds its first-use preparation took
        self.preparing: dict[str, Any] | None = None  # {"models", "since", "pipeline"} while preparing
        self.gates: list = []  # callables(idx, image) -> bool; False skips the pipeline on this frame
        self.cancel = threading.Event()
        self.measured_fps = 0.0
        self.max_display_fps = 10.0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    # -- sources and runs ------------------------------------------------------------------
    def source(self):
        """The open media of the current selection (None for a live source or no media)."""
        mid = self.state.media_id
        if mid is None and self.state.live_id is not None:
            return None
        if mid != self._src_id:
            if self._src is not None:
                self._src.close()
            self._src, self._src_id = None, mid
            row = self.svc.media.get(mid) if mid else None
            if row is not None:
                self._src = open_media(row.path)
        return self._src

    def frame_count(self) -> int:
        row = self.svc.media.get(self.state.media_id) if self.state.media_id else None
        return row.frame_count if row else 1

    def pipeline_run(self):
        """The built run of the current pipeline (rebuilt when it changes; the view hears the new
        run's outputs and their kinds)."""
        key = (self.state.pipeline,)
        if key != self._run_key:
            self._run_key = key
            self._run = (
                None
                if self.state.pipeline == NONE  # live: no TTA
                else self.svc.pipelines.build(self.state.pipeline, live=True)
            )
            self.view.outputs_changed({n: s.kind for n, s in (self._run.specs.items() if self._run else [])})
        return self._run

    def unprepared_models(self, pipeline: str) -> list[str]:
        """The ONNX models `pipeline` would still have to prepare (its spec's models)."""
        from types import SimpleNamespace

        reg = self.svc.registry
        return model_prep.unprepared(
            reg, model_prep.run_models(SimpleNamespace(spec=self.svc.pipelines.spec(pipeline), stages=[]), reg)
        )

    # -- one frame -------------------------------------------------------------------------
    def render_once(self) -> FrameResult | None:
        """Decode, process and measure the current frame and hand it to the view; None when there
        is nothing to show (no media, cancelled, or the pipeline changed meanwhile)."""
        st = self.state
        src = self.source()
        if src is None:
            self.view.status("No media — upload a video or image in the **Media** tab.")
            return None
        idx = int(np.clip(st.index, 0, len(src) - 1))
        t0 = time.perf_counter()
        image = src.read(idx)
        decode_ms = (time.perf_counter() - t0) * 1000
        pipeline = st.pipeline
        run = self.pipeline_run()
        if run is not None and not self.prepare_models(run, idx, image, len(src)):
            return None  # cancelled or the pipeline changed while its models were being prepared
        if not all([g(idx, image) for g in self.gates]):
            run = None  # 'enhance only when needed' (Attention panel): quality is good enough
        processed, pname, timings, uiqm, scalars, first_use = None, "processed", {}, {}, {}, []
        is_image, outputs = False, None
        if run is not None:
            res, first_use = self.process(
                run, Frame(image, idx, src.timestamp(idx), st.media_id or "", src.info.fps), idx, pipeline
            )
            if st.pipeline != pipeline:  # switched while this frame ran: its results are stale
                return None
            timings, outputs = res.timings_ms, res.outputs
            processed, shown_as, is_image = processed_view(image, res.outputs, res.specs, st.output, st.hidden)
            pname = shown_as or "processed"
            scalars = {
                k: float(v) for k, v in res.outputs.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
            }
        if st.uiqm:
            uiqm = self.uiqm(image, processed, is_image, scalars)
        if st.pipeline != pipeline:  # switched meanwhile: never show this frame's results for the new one
            return None
        result = FrameResult(
            idx,
            len(src),
            image,
            processed,
            pname,
            timings,
            uiqm,
            scalars,
            first_use,
            decode_ms,
            pipeline,
            outputs,
            src.timestamp(idx),
            src.info,
        )
        self.view.show_result(result)
        if first_use and not st.playing:
            with st.lock:
                st.dirty = True  # run the frame again so the table shows inference time, not preparation
        return result

    def uiqm(self, image: np.ndarray, processed: np.ndarray | None, is_image: bool, scalars: dict) -> dict[str, float]:
        """UIQM of the original and, for a picture the pipeline made, of the processed frame; a
        pipeline that measures UIQM itself (enhance-uiqm) is not measured twice."""
        q = self.svc.registry.get("uiqm")
        out: dict[str, float] = {}
        if "uiqm_original" not in scalars:
            out["original"] = q.predict(image)["uiqm"]
        if (
            is_image
            and processed is not None
            and processed.ndim == 3
            and not any(k.startswith("uiqm_") and k != "uiqm_original" for k in scalars)
        ):
            out["processed"] = q.predict(as_rgb(processed))["uiqm"]
        return out

    def prepare_models(self, run, idx: int, image: np.ndarray, n: int) -> bool:
        """Prepare (backend selection + compile) the run's ONNX models that are used for the first
        time, in a worker thread, while the view shows 'preparing model … (measuring backends…)'
        with the elapsed time. False when cancelled or the pipeline changed meanwhile."""
        reg = self.svc.registry
        todo = model_prep.unprepared(reg, model_prep.run_models(run, reg))
        if not todo:
            return True
        st, pipeline = self.state, self.state.pipeline
        self.cancel.clear()
        t0 = time.perf_counter()
        errors: list[BaseException] = []

        def work() -> None:
            for mid in todo:
                try:
                    self.prep_times[mid] = model_prep.prepare(reg, mid)
                except BaseException as exc:  # noqa: BLE001 - reported by the player thread
                    errors.append(exc)
                    return

        worker = threading.Thread(target=work, name=f"prepare-{'-'.join(todo)}", daemon=True)
        worker.start()
        self.preparing = {"models": todo, "since": t0, "pipeline": pipeline}
        shown_at = -1.0
        try:
            while worker.is_alive():
                el = time.perf_counter() - t0
                frame_too = el - shown_at >= 1.0  # the frame itself says so too (the panel may be collapsed)
                self.view.show_preparing(todo, el, idx, n, image, frame_too)
                if frame_too:
                    shown_at = el
                worker.join(timeout=0.2)
                if self.cancel.is_set() or st.pipeline != pipeline or st.stop:
                    return False
        finally:
            self.preparing = None
            self.view.preparing_done()
        if errors:
            raise errors[0]
        return True

    def process(self, run, frame: Frame, idx: int, pipeline: str):
        """`run.process(frame)`; slow frames show 'running…' with the elapsed time, and a model that
        a stage loads by itself for the first time shows as being prepared. Returns the result and
        the models first prepared during this frame (its timings include that preparation)."""
        reg = self.svc.registry
        before = {m for m in reg.ids() if model_prep.is_onnx(reg, m) and not model_prep.is_ready(reg, m)}
        done = threading.Event()
        t0 = time.perf_counter()

        def watch() -> None:
            while not done.wait(0.25):
                el = time.perf_counter() - t0
                if el < BUSY_AFTER_S or self.state.pipeline != pipeline:
                    continue  # quick so far, or stale: the status belongs to the pipeline chosen since
                busy = model_prep.preparing_now(reg)
                self.view.status(
                    f"⏳ **Preparing model** `{'`, `'.join(busy)}` (measuring backends…) · **{el:.1f} s**"
                    if busy
                    else f"⏳ running `{pipeline}` on frame {idx + 1}… **{el:.1f} s**"
                )

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        try:
            res = run.process(frame)
        finally:
            done.set()
            watcher.join(timeout=1.0)  # its last 'running…' line must not land after the real status
        first = sorted(m for m in before if model_prep.is_ready(reg, m))
        for m in first:
            self.prep_times.setdefault(m, (time.perf_counter() - t0))
        return res, first

    # -- the thread ------------------------------------------------------------------------
    def _loop(self) -> None:
        st = self.state
        last_tick = time.perf_counter()
        shown_times: list[float] = []
        live_seq = 0
        while not st.stop:
            try:
                if st.live_id is not None:
                    stream = self.svc.streams.get(st.live_id)
                    if stream is None:
                        self.view.status("⚠️ stream stopped")
                        time.sleep(0.5)
                        continue
                    p = stream.wait_newer(live_seq, timeout=0.5)
                    if p is not None:
                        live_seq = p.seq
                        t_render = time.perf_counter()
                        self.view.show_live(p, stream)
                        # cap the display rate: a browser that receives frames faster than it can decode
                        # them shows none (each new background image replaces the one being decoded)
                        time.sleep(max(0.0, 1.0 / self.max_display_fps - (time.perf_counter() - t_render)))
                    elif stream.latest is not None and stream.state != "running":
                        self.view.show_live(stream.latest, stream)
                        time.sleep(0.5)
                    continue
                live_seq = 0
                if st.playing:
                    src = self.source()
                    if src is not None:
                        with st.lock:
                            st.index = (st.index + 1) % len(src)
                        self.view.set_frame(st.index)
                        self.render_once()
                        now = time.perf_counter()
                        shown_times = [t for t in shown_times if now - t < 2.0] + [now]
                        self.measured_fps = (
                            (len(shown_times) - 1) / max(1e-6, now - shown_times[0]) if len(shown_times) > 1 else 0.0
                        )
                        fps = (src.info.fps or 15.0) * st.speed
                        wait = 1.0 / fps - (now - last_tick)
                        if wait > 0:
                            time.sleep(wait)
                        last_tick = time.perf_counter()
                        continue
                if st.dirty:
                    with st.lock:
                        st.dirty = False
                    self.measured_fps = 0.0
                    self.render_once()
                time.sleep(0.03)
            except Exception as exc:  # noqa: BLE001 - show, don't die
                self.view.status(f"⚠️ {type(exc).__name__}: {exc}")
                with st.lock:
                    st.playing = False
                time.sleep(0.5)

    def close(self) -> None:
        self.state.stop = True
        if self._src is not None:
            self._src.close()


def results_for_media(svc, media_id: str) -> tuple[list[dict[str, Any]], str]:
    """Per-frame records for a media item: a recording's sidecar, else its latest finished job."""
    from app.store.player_queries import latest_done_job, latest_recording

    rec = latest_recording(svc.db, media_id)
    job = latest_done_job(svc.db, media_id)
    if rec is not None and (Path(rec.folder) / "sidecar.json").is_file():
        data = json.loads((Path(rec.folder) / "sidecar.json").read_text())
        return data.get("results", []), f"recording `{rec.id}` ({data.get('pipeline')})"
    if job is not None:
        rows = svc.jobs.results(job.id, limit=100000)
        return (
            [
                {"frame_index": r.frame_index, "timestamp": r.timestamp, "outputs": r.data.get("outputs", {})}
                for r in rows
            ],
            f"job `{job.id}` ({job.pipeline})",
        )
    return [], ""
