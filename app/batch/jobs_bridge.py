"""`POST /v1/jobs` with `"executor": "ray"`: an archive job over one or more media, run by `seascope batch`.

The job row is the same as for local jobs (status, frames_done / frames_total, ETA, error); its
`options` also hold `executor: "ray"`, the media ids and, while it runs, per-input progress:
`inputs: [{media_id, label, status, frames_done, frames_total, error}]`. The batch output lives in
`jobs/<id>/batch/` (the layout of `seascope batch --frames`), so a restarted server resumes the
job where its row logs end. One bad file fails its own input, with the reason; the job ends
`done`, with `error` naming the inputs that failed, unless every input failed.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

from app.store.db import JobRow, MediaRow, utcnow


class _Cancelled(Exception):
    pass


def batch_dir(service, job_id: str) -> Path:
    return service.root / job_id / "batch"


def create_archive_job(service, media_ids: list[str], pipeline: str, params: dict[str, Any], step: int) -> JobRow:
    """Validate (media exist, pipeline + params build, Ray importable) and queue the job."""
    from app.batch.ray_executor import RayUnavailable, import_ray
    from app.pipeline.jobs import JobError
    from app.store.files import new_id

    try:
        import_ray()
    except RayUnavailable as exc:
        raise JobError(f"executor 'ray' is not available on this server: {exc}", 422) from exc
    ids = list(dict.fromkeys(media_ids))
    total = 0
    with service.db.session() as s:
        for mid in ids:
            media = s.get(MediaRow, mid)
            if media is None:
                raise JobError(f"media {mid!r} not found", 404)
            total += len(range(0, media.frame_count, step)) if media.kind == "video" else media.frame_count
    service.pipelines.build(pipeline, params)
    row = JobRow(
        id=new_id(),
        media_id=ids[0],
        pipeline=pipeline,
        params=params,
        status="queued",
        frames_total=total,
        frames_done=0,
        start_frame=0,
        stop_frame=None,
        step=step,
        options={"executor": "ray", "media_ids": ids, "inputs": []},
    )
    with service.db.session() as s:
        s.add(row)
    service.executor.submit(row.id)
    return row


def _input_table(summary_inputs: dict[str, Any], media_by_path: dict[str, str]) -> list[dict[str, Any]]:
    return [
        {
            "media_id": media_by_path.get(v.get("resolved") or v.get("input")),
            "label": label,
            "status": v.get("status"),
            "frames_done": v.get("frames_done") or 0,
            "frames_total": v.get("frames_total") or 0,
            "error": v.get("error"),
        }
        for label, v in summary_inputs.items()
    ]


def run_archive_job(service, job_id: str, cancel: threading.Event) -> None:
    """The job worker's body for `executor == "ray"` (runs in the job thread, drives Ray)."""
    from app.batch.ray_executor import RayExecutor
    from app.batch.runner import run_batch

    with service.db.session() as s:
        row = s.get(JobRow, job_id)
        ids = list((row.options or {}).get("media_ids") or [row.media_id])
        pipeline, params, step = row.pipeline, dict(row.params or {}), row.step
        paths = {}
        for mid in ids:
            m = s.get(MediaRow, mid)
            if m is not None and Path(m.path).exists():
                paths[str(Path(m.path).resolve())] = mid
    if not paths:
        raise ValueError("the job's media no longer exist")
    out = batch_dir(service, job_id)
    state_file = out / "batch.json"
    last = [0.0]

    def progress(_row: dict[str, Any], totals: dict[str, Any]) -> None:
        if cancel.is_set():
            raise _Cancelled
        if time.monotonic() - last[0] < 1.0:
            return
        last[0] = time.monotonic()
        _publish(service, job_id, state_file, paths)

    settings = getattr(service, "settings", None)
    executor = RayExecutor(getattr(settings, "ray_address", None), getattr(settings, "ray_workers", 2), keep_alive=True)
    try:
        summary = run_batch(
            pipeline,
            list(paths),
            out,
            executor,
            params=params,
            every=step,
            keep_frames=True,
            progress=False,
            on_row=progress,
            models_dir=getattr(settings, "user_models_dir", None),
        )
    except _Cancelled:
        done = _publish(service, job_id, state_file, paths)
        return service._stop(job_id, done)
    done = _publish(service, job_id, state_file, paths)
    failed = summary["failed"]
    err = None
    if failed:
        reasons = [f"{k}: {summary['inputs'][k].get('error')}" for k in failed if k in summary["inputs"]]
        err = f"{len(failed)} of {len(summary['inputs'])} input(s) failed: " + "; ".join(reasons)
    status = "failed" if failed and len(failed) == len(summary["inputs"]) else "done"
    service._set(job_id, status=status, error=err, frames_done=done, finished_at=utcnow())


def _publish(service, job_id: str, state_file: Path, paths: dict[str, str]) -> int:
    """Copy the batch's per-input state onto the job row; returns the frames done."""
    try:
        state = json.loads(state_file.read_text())
    except (OSError, json.JSONDecodeError):
        return 0
    table = _input_table(state.get("inputs", {}), paths)
    done = sum(t["frames_done"] for t in table)
    with service.db.session() as s:
        row = s.get(JobRow, job_id)
        if row is not None:
            row.frames_done = done
            row.options = {**(row.options or {}), "inputs": table}
    return done


def results(
    service, job_id: str, label: str | None, start: int | None, stop: int | None, limit: int
) -> tuple[str | None, list[dict[str, Any]]]:
    """Per-frame rows of one input of an archive job so far (the first input by default)."""
    from app.batch.store import BatchStore

    out = batch_dir(service, job_id)
    if not (out / "batch.json").is_file():
        return label, []
    store = BatchStore(out)
    labels = list(store.state.get("inputs", {}))
    label = label or (labels[0] if labels else None)
    if label is None or label not in labels:
        return label, []
    rows = [
        r
        for i, r in sorted(store.done_rows(label).items())
        if (start is None or i >= start) and (stop is None or i < stop)
    ]
    return label, rows[:limit]


def frame_image(service, job_id: str, label: str, index: int, output: str) -> Path | None:
    from app.batch.store import BatchStore
    from app.batch.worker import video_frame_png

    out = batch_dir(service, job_id)
    rec = BatchStore(out).state.get("inputs", {}).get(label) if (out / "batch.json").is_file() else None
    if rec is None:
        return None
    d = out / label
    p = video_frame_png(d, Path(rec["input"]).stem, index, output) if rec.get("kind") == "video" else None
    if p is None:  # stills: <stem>.<output>.png, the stem from the row
        row = BatchStore(out).done_rows(label).get(index)
        p = d / f"{Path(row['file']).stem}.{output}.png" if row and row.get("file") else None
    return p if p is not None and p.is_file() else None
