from __future__ import annotations

from fastapi import APIRouter, HTTPException, Query, Request, Response
from fastapi.responses import FileResponse

from app.api.deps import ServicesDep, WriteGuard
from app.api.schemas import FrameResultPublic, JobCreate, JobList, JobPublic, JobResults

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])


def public(svc, row, request: Request | None = None) -> JobPublic:
    progress = 0.0 if row.frames_total <= 0 else min(1.0, row.frames_done / row.frames_total)
    if row.status == "done":
        progress = 1.0
    base = f"/v1/jobs/{row.id}"
    phase, phase_progress = svc.jobs.phase(row)
    opts = row.options or {}
    return JobPublic(
        id=row.id,
        media_id=row.media_id,
        pipeline=row.pipeline,
        params=row.params or {},
        status=row.status,
        progress=progress,
        frames_done=row.frames_done,
        frames_total=row.frames_total,
        eta_s=svc.jobs.eta_s(row),
        phase=phase,
        phase_progress=phase_progress,
        error=row.error,
        created_at=row.created_at,
        started_at=row.started_at,
        finished_at=row.finished_at,
        links={"self": base, "results": f"{base}/results"},
        executor=opts.get("executor", "local"),
        inputs=opts.get("inputs") or [],
    )


def _get(svc, job_id: str):
    row = svc.jobs.get(job_id)
    if row is None:
        raise HTTPException(404, f"job {job_id!r} not found")
    return row


@router.post(
    "",
    status_code=202,
    response_model=JobPublic,
    dependencies=[WriteGuard],
    summary="Process a media item with a model or pipeline in the background",
)
def create_job(body: JobCreate, svc: ServicesDep, response: Response):
    row = svc.jobs.create(
        body.media_id,
        body.pipeline,
        body.params,
        body.start,
        body.stop,
        body.step,
        body.overlay,
        executor=body.executor,
        media_ids=body.media_ids,
    )
    response.headers["Location"] = f"/v1/jobs/{row.id}"
    return public(svc, row)


@router.get("", response_model=JobList, summary="Recent jobs, newest first")
def list_jobs(svc: ServicesDep, limit: int = Query(100, ge=1, le=1000)):
    rows = svc.jobs.list(limit)
    return JobList(data=[public(svc, r) for r in rows], count=len(rows))


@router.get("/{job_id}", response_model=JobPublic, summary="Job status, progress in [0, 1] and ETA")
def get_job(job_id: str, svc: ServicesDep):
    return public(svc, _get(svc, job_id))


@router.get(
    "/{job_id}/results",
    response_model=JobResults,
    summary="Per-frame results so far (available while the job runs); frames [from, to)",
)
def get_results(
    job_id: str,
    svc: ServicesDep,
    from_: int | None = Query(None, alias="from", ge=0),
    to: int | None = Query(None, ge=0),
    limit: int = Query(1000, ge=1, le=10000),
    input: str | None = Query(None, description="archive jobs: the input's label (default: the first)"),
):
    row = _get(svc, job_id)
    if (row.options or {}).get("executor") == "ray":
        return _archive_results(svc, row, input, from_, to, limit)
    rows = svc.jobs.results(job_id, from_, to, limit)
    data = [
        FrameResultPublic(
            frame_index=r.frame_index,
            timestamp=r.timestamp,
            outputs=r.data.get("outputs", {}),
            timings_ms=r.data.get("timings_ms", {}),
            images={n: f"/v1/jobs/{job_id}/frames/{r.frame_index}/{n}.png" for n in r.data.get("images", [])},
        )
        for r in rows
    ]
    pub = public(svc, row)
    return JobResults(job_id=job_id, status=pub.status, progress=pub.progress, data=data, count=len(data))


def _archive_results(svc, row, label, from_, to, limit) -> JobResults:
    from app.batch.jobs_bridge import results

    label, rows = results(svc.jobs, row.id, label, from_, to, limit)
    base = f"/v1/jobs/{row.id}/inputs/{label}/frames"
    data = [
        FrameResultPublic(
            frame_index=r["frame_index"],
            timestamp=r["timestamp"],
            outputs=r.get("outputs", {}),
            timings_ms=r.get("timings_ms", {}),
            images={n: f"{base}/{r['frame_index']}/{n}.png" for n in r.get("images", [])},
        )
        for r in rows
    ]
    pub = public(svc, row)
    return JobResults(job_id=row.id, status=pub.status, progress=pub.progress, data=data, count=len(data))


@router.get(
    "/{job_id}/inputs/{label}/frames/{n}/{output}.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
    summary="Archive jobs: one image output of one processed frame of one input",
)
def get_input_frame_image(job_id: str, label: str, n: int, output: str, svc: ServicesDep):
    from app.batch.jobs_bridge import frame_image

    _get(svc, job_id)
    path = frame_image(svc.jobs, job_id, label, n, output)
    if path is None:
        raise HTTPException(404, f"no output {output!r} for frame {n} of input {label!r} (yet)")
    return FileResponse(path, media_type="image/png")


@router.get(
    "/{job_id}/frames/{n}/{output}.png",
    response_class=Response,
    summary="One image output of one processed frame",
    responses={200: {"content": {"image/png": {}}}},
)
def get_result_image(job_id: str, n: int, output: str, svc: ServicesDep):
    _get(svc, job_id)
    path = svc.jobs.frame_image(job_id, n, output)
    if path is None:
        raise HTTPException(404, f"no output {output!r} for frame {n} (yet)")
    return FileResponse(path, media_type="image/png")


@router.get(
    "/{job_id}/videos/{output}.mp4",
    response_class=Response,
    summary="An image output as H.264 MP4 (after the job is done)",
    responses={200: {"content": {"video/mp4": {}}}},
)
def get_result_video(job_id: str, output: str, svc: ServicesDep):
    _get(svc, job_id)
    path = svc.jobs.video(job_id, output)
    if path is None:
        raise HTTPException(404, f"no video for output {output!r} (jobs write videos when done)")
    return FileResponse(path, media_type="video/mp4")


@router.delete(
    "/{job_id}",
    dependencies=[WriteGuard],
    response_model=JobPublic,
    responses={204: {"description": "a finished job was deleted"}},
    summary="Cancel a queued/running job (200 + job); delete a finished one (204)",
)
def delete_job(job_id: str, svc: ServicesDep):
    row = _get(svc, job_id)
    if row.status in ("queued", "running"):
        return public(svc, svc.jobs.cancel(job_id))
    svc.jobs.delete(job_id)
    return Response(status_code=204)
