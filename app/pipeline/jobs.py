"""Processing an uploaded video (or image) as a persisted job with per-frame partial results.

States: queued → running → done | failed | cancelled. Per-frame non-image results go to the
`job_results` table as soon as a frame is processed (readable while the job runs); image outputs
go to `jobs/<id>/frames/<index>/<output>.png` (atomic), and when the job ends one MP4 per image
output is assembled (atomically) from the stored frames, reporting `phase: "assembling video"` with
its own progress. After a restart, queued jobs run and interrupted ones resume after their last
stored frame (stateless pipelines) or from the start (stateful ones), then rebuild their videos from
the stored per-frame results: a crash during assembly loses nothing. A job interrupted
`MAX_ATTEMPTS` times is marked failed with the reason — never silently lost.
"""

from __future__ import annotations

import builtins
import logging
import shutil
import threading
from pathlib import Path
from typing import Any, cast

import numpy as np
from sqlalchemy import delete, func, select

from app.media import MediaError, VideoWriter, open_media, write_image
from app.pipeline.executor import Executor, LocalExecutor
from app.pipeline.outputs import split_outputs, to_uint8
from app.pipeline.registry import Pipelines
from app.store.db import Database, JobRow, MediaRow, ResultRow, utcnow
from app.store.files import new_id

log = logging.getLogger(__name__)

ACTIVE = ("queued", "running")
TERMINAL = ("done", "failed", "cancelled")
MAX_ATTEMPTS = 3
PROCESSING, ASSEMBLING = "processing frames", "assembling video"


class JobError(ValueError):
    def __init__(self, message: str, status: int = 422) -> None:
        super().__init__(message)
        self.status = status


class JobService:
    def __init__(
        self, db: Database, pipelines: Pipelines, data_dir: Path, workers: int = 1, executor: Executor | None = None
    ) -> None:
        self.db = db
        self.pipelines = pipelines
        self.root = Path(data_dir) / "jobs"
        self.root.mkdir(parents=True, exist_ok=True)
        self._user_cancel: set[str] = set()
        self._lock = threading.Lock()
        self.executor = executor or LocalExecutor(self._run, workers)
        self.settings: Any = None  # set by Services: archive jobs read the Ray address and models folder

    # -- lifecycle ---------------------------------------------------------------------------
    def recover(self) -> list[str]:
        """Re-queue what a previous process left queued or running; returns the ids submitted."""
        ids: list[str] = []
        with self.db.session() as s:
            rows = list(s.scalars(select(JobRow).where(JobRow.status.in_(ACTIVE)).order_by(JobRow.created_at)))
            for row in rows:
                if row.status == "running" and row.attempts >= MAX_ATTEMPTS:
                    row.status = "failed"
                    row.error = f"interrupted {row.attempts} times (server stopped while running); giving up"
                    row.finished_at = utcnow()
                    continue
                row.status = "queued"
                ids.append(row.id)
        for jid in ids:
            self.executor.submit(jid)
        return ids

    def shutdown(self) -> None:
        self.executor.shutdown(wait=True)

    # -- API ---------------------------------------------------------------------------------
    def create(
        self,
        media_id: str,
        pipeline: str,
        params: dict[str, Any] | None = None,
        start: int = 0,
        stop: int | None = None,
        step: int = 1,
        overlay: bool = False,
        executor: str = "local",
        media_ids: list[str] | None = None,
    ) -> JobRow:
        params = params or {}
        if executor == "ray":  # an archive job over media_id + media_ids (app/batch/jobs_bridge.py)
            from app.batch.jobs_bridge import create_archive_job

            return create_archive_job(self, [media_id, *(media_ids or [])], pipeline, params, step)
        with self.db.session() as s:
            media = s.get(MediaRow, media_id)
            if media is None:
                raise JobError(f"media {media_id!r} not found", 404)
            total = media.frame_count
        self.pipelines.build(pipeline, params)  # validates pipeline id and params now (422), not later
        if step < 1:
            raise JobError("step must be >= 1")
        if start < 0 or start >= total:
            raise JobError(f"start must be in [0, {total - 1}]")
        stop = total if stop is None else min(stop, total)
        if stop <= start:
            raise JobError("stop must be greater than start")
        n = len(range(start, stop, step))
        row = JobRow(
            id=new_id(),
            media_id=media_id,
            pipeline=pipeline,
            params=params,
            status="queued",
            frames_total=n,
            frames_done=0,
            start_frame=start,
            stop_frame=stop,
            step=step,
            options={"overlay": bool(overlay)},
        )
        with self.db.session() as s:
            s.add(row)
        self.executor.submit(row.id)
        return row

    def get(self, job_id: str) -> JobRow | None:
        with self.db.session() as s:
            return s.get(JobRow, job_id)

    def list(self, limit: int = 100) -> list[JobRow]:
        with self.db.session() as s:
            return list(s.scalars(select(JobRow).order_by(JobRow.created_at.desc()).limit(limit)))

    def cancel(self, job_id: str) -> JobRow:
        with self.db.session() as s:
            row = s.get(JobRow, job_id)
            if row is None:
                raise JobError(f"job {job_id!r} not found", 404)
            if row.status in TERMINAL:
                raise JobError(f"job {job_id!r} already {row.status}", 409)
            with self._lock:
                self._user_cancel.add(job_id)
            if row.status == "queued":
                row.status = "cancelled"
                row.finished_at = utcnow()
        self.executor.cancel(job_id)
        return self.get(job_id)  # type: ignore[return-value]

    def delete(self, job_id: str) -> None:
        with self.db.session() as s:
            row = s.get(JobRow, job_id)
            if row is None:
                raise JobError(f"job {job_id!r} not found", 404)
            if row.status in ACTIVE:
                raise JobError(f"job {job_id!r} is {row.status}; cancel it first", 409)
            s.execute(delete(ResultRow).where(ResultRow.job_id == job_id))
            s.delete(row)
        shutil.rmtree(self.root / job_id, ignore_errors=True)

    def results(
        self, job_id: str, start: int | None = None, stop: int | None = None, limit: int = 1000
    ) -> builtins.list[ResultRow]:
        with self.db.session() as s:
            q = select(ResultRow).where(ResultRow.job_id == job_id)
            if start is not None:
                q = q.where(ResultRow.frame_index >= start)
            if stop is not None:
                q = q.where(ResultRow.frame_index < stop)
            return list(s.scalars(q.order_by(ResultRow.frame_index).limit(limit)))

    def frame_image(self, job_id: str, index: int, output: str) -> Path | None:
        p = self.root / job_id / "frames" / f"{index:06d}" / f"{output}.png"
        return p if p.is_file() else None

    def video(self, job_id: str, output: str) -> Path | None:
        p = self.root / job_id / f"{output}.mp4"
        return p if p.is_file() else None

    @staticmethod
    def phase(row: JobRow) -> tuple[str | None, float | None]:
        """(phase, progress of that phase in [0, 1]) of a running job; (None, None) otherwise."""
        if row.status != "running":
            return None, None
        opts = row.options or {}
        return opts.get("phase") or PROCESSING, opts.get("phase_progress")

    def _set_phase(self, job_id: str, phase: str | None, progress: float | None = None) -> None:
        with self.db.session() as s:
            row = s.get(JobRow, job_id)
            if row is not None:  # a new dict: SQLAlchemy only sees a reassigned JSON value
                row.options = {
                    **(row.options or {}),
                    "phase": phase,
                    "phase_progress": None if progress is None else round(min(1.0, progress), 4),
                }

    def stored_image_outputs(self, job_id: str) -> builtins.list[str]:
        """The image outputs stored for this job's frames (what its videos are built from)."""
        return sorted({p.stem for p in (self.root / job_id / "frames").glob("*/*.png")})

    @staticmethod
    def eta_s(row: JobRow) -> float | None:
        if row.status != "running" or not row.started_at or row.frames_done <= 0:
            return None
        elapsed = (utcnow() - row.started_at).total_seconds()
        return elapsed / row.frames_done * max(0, row.frames_total - row.frames_done)

    # -- worker ------------------------------------------------------------------------------
    def _set(self, job_id: str, **fields: Any) -> None:
        with self.db.session() as s:
            row = s.get(JobRow, job_id)
            if row is not None:
                for k, v in fields.items():
                    setattr(row, k, v)

    def _run(self, job_id: str, cancel: threading.Event) -> None:
        with self.db.session() as s:
            row = s.get(JobRow, job_id)
            if row is None or row.status != "queued":
                return
            media = s.get(MediaRow, row.media_id)
            row.status = "running"
            row.options = {**(row.options or {}), "phase": PROCESSING, "phase_progress": None}
            row.attempts += 1
            row.started_at = row.started_at or utcnow()
            pipeline, params = row.pipeline, dict(row.params or {})
            start, stop, step = row.start_frame, row.stop_frame, row.step
            on_ray = (row.options or {}).get("executor") == "ray"
        try:
            if on_ray:
                from app.batch.jobs_bridge import run_archive_job

                return run_archive_job(self, job_id, cancel)
            self._process(job_id, media, pipeline, params, start, stop, step, cancel)
        except Exception as exc:  # every failure is recorded on the job
            log.exception("job %s failed", job_id)
            msg = str(exc) if isinstance(exc, (MediaError, ValueError, KeyError)) else f"{type(exc).__name__}: {exc}"
            self._set(job_id, status="failed", error=msg, finished_at=utcnow())

    def _process(
        self,
        job_id: str,
        media: MediaRow | None,
        pipeline: str,
        params: dict,
        start: int,
        stop: int | None,
        step: int,
        cancel: threading.Event,
    ) -> None:
        if media is None or not Path(media.path).exists():
            raise JobError("the job's media no longer exists")
        run = self.pipelines.build(pipeline, params)
        with self.db.session() as s:
            last = s.scalar(select(func.max(ResultRow.frame_index)).where(ResultRow.job_id == job_id))
            if last is not None and run.spec.stateful:
                s.execute(delete(ResultRow).where(ResultRow.job_id == job_id))
                last = None
            done = s.scalar(select(func.count()).select_from(ResultRow).where(ResultRow.job_id == job_id)) or 0
        resume = start if last is None else last + step
        frames_dir = self.root / job_id / "frames"
        image_outputs: set[str] = set()
        with open_media(Path(media.path)) as src:
            stop = len(src) if stop is None else min(stop, len(src))
            for frame in src.frames(resume, stop, step):
                if cancel.is_set():
                    return self._stop(job_id, done)
                res = run.process(frame)
                images, data = split_outputs(res.outputs, res.specs)
                for name, img in images.items():
                    write_image(frames_dir / f"{frame.index:06d}" / f"{name}.png", to_uint8(img, res.specs[name].kind))
                image_outputs |= set(images)
                done += 1
                with self.db.session() as s:
                    s.merge(
                        ResultRow(
                            job_id=job_id,
                            frame_index=frame.index,
                            timestamp=frame.timestamp,
                            data={
                                "outputs": data,
                                "images": sorted(images),
                                "timings_ms": {k: round(v, 3) for k, v in res.timings_ms.items()},
                            },
                        )
                    )
                    cast(JobRow, s.get(JobRow, job_id)).frames_done = done  # same transaction as the result row
            fps = src.info.fps or 15.0
        if cancel.is_set():
            return self._stop(job_id, done)
        self._set(job_id, frames_done=done)
        overlay = bool((cast(JobRow, self.get(job_id)).options or {}).get("overlay"))
        # from the stored frames, not only this run's: a resumed job (even one whose frames were all
        # done before a crash during assembly) rebuilds every video
        names = sorted(image_outputs | set(self.stored_image_outputs(job_id)))
        counts = {n: len(self._frame_files(job_id, n)) for n in names}
        total, written = max(1, sum(counts.values())), 0
        for name in names:
            self._set_phase(job_id, ASSEMBLING, written / total)
            self._assemble_video(job_id, name, fps / step, overlay, progress=(written, total))
            written += counts[name]
        self._set_phase(job_id, None)
        self._set(job_id, status="done", frames_done=done, finished_at=utcnow())

    def _stop(self, job_id: str, done: int) -> None:
        with self._lock:
            user = job_id in self._user_cancel
            self._user_cancel.discard(job_id)
        if user:
            self._set(job_id, status="cancelled", frames_done=done, finished_at=utcnow())
        else:  # server shutting down: stay resumable
            self._set(job_id, status="queued", frames_done=done)

    def _frame_files(self, job_id: str, output: str) -> builtins.list[Path]:
        return sorted((self.root / job_id / "frames").glob(f"*/{output}.png"))

    def _assemble_video(
        self, job_id: str, output: str, fps: float, overlay: bool = False, progress: tuple[int, int] | None = None
    ) -> None:
        """One H.264 MP4 per image output, from the stored frames (overlays burned in on request).
        The writer is atomic: until it finishes, no (partial) MP4 exists at the final path."""
        import cv2

        from app.render.overlay import burn

        frames = self._frame_files(job_id, output)
        if len(frames) < 2:
            return
        rows = {r.frame_index: r for r in self.results(job_id, limit=10**9)} if overlay else {}
        done0, total = progress or (0, len(frames))
        every = max(1, total // 50)  # ~2 % steps: cheap on the database
        with VideoWriter(self.root / job_id / f"{output}.mp4", fps=fps) as vw:
            for i, p in enumerate(frames):
                if i and i % every == 0:
                    self._set_phase(job_id, ASSEMBLING, (done0 + i) / total)
                img = np.ascontiguousarray(cast(np.ndarray, cv2.imread(str(p), cv2.IMREAD_COLOR))[..., ::-1])
                r = rows.get(int(p.parent.name))
                if r is not None:
                    img = burn(img, r.frame_index, r.timestamp, r.data.get("outputs", {}), r.data.get("timings_ms", {}))
                vw.write(img)
