"""Live streams: create/list/inspect/delete, MJPEG re-publish, snapshot, recording."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, HTTPException, Query, Response
from fastapi.responses import FileResponse, StreamingResponse
from pydantic import BaseModel, ConfigDict, Field

from app.api.deps import ServicesDep, WriteGuard
from app.api.schemas import (
    RecordingList,
    RecordingPublic,
    RecordingStarted,
    RecordingStopped,
    StreamDetailPublic,
    StreamList,
    StreamPublic,
)
from app.media import encode_jpeg
from app.pipeline.recording import RecordingError
from app.render.compare import as_rgb
from app.render.overlay import burn

router = APIRouter(prefix="/v1", tags=["streams"])
BOUNDARY = "seascopeframe"


class StreamCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    url: str = Field(
        description="rtsp://…, udp://@:5600, rtp://…, http(s)://… (MJPEG), /dev/video0, a camera index "
        "or an absolute file path under the data dir or SEASCOPE_MEDIA_ROOTS (anything else: 422)"
    )
    pipeline: str = Field(description="model or pipeline id applied to every processed frame")
    params: dict[str, Any] = Field(default_factory=dict)


def _get(svc, sid: str):
    st = svc.streams.get(sid)
    if st is None:
        raise HTTPException(404, f"stream {sid!r} not found")
    return st


@router.post(
    "/streams",
    status_code=201,
    dependencies=[WriteGuard],
    response_model=StreamPublic,
    summary="Start ingesting and processing a live stream",
)
def create_stream(body: StreamCreate, svc: ServicesDep, response: Response) -> dict:
    st = svc.streams.create(body.url, body.pipeline, body.params)
    response.headers["Location"] = f"/v1/streams/{st.id}"
    return st.status()


@router.get("/streams", response_model=StreamList, summary="Running streams")
def list_streams(svc: ServicesDep) -> StreamList:
    data = [StreamPublic.model_validate(s.status()) for s in svc.streams.list()]
    return StreamList(data=data, count=len(data))


@router.get(
    "/streams/{sid}",
    response_model=StreamDetailPublic,
    summary="State, fps, latency percentiles (capture → processed), per-stage timings",
)
def get_stream(sid: str, svc: ServicesDep) -> dict:
    st = _get(svc, sid)
    out = st.status()
    out["recording"] = svc.recordings.active(sid)
    return out


@router.delete("/streams/{sid}", status_code=204, dependencies=[WriteGuard], summary="Stop a stream")
def delete_stream(sid: str, svc: ServicesDep):
    _get(svc, sid)
    svc.recordings.stop_if_recording(sid)
    svc.streams.delete(sid)
    return Response(status_code=204)


def _frame_jpeg(p, overlay: bool, raw: bool) -> bytes:
    img = as_rgb(p.raw if raw or p.display is None else p.display)
    if overlay:
        img = burn(img, p.seq, p.result.timestamp, {**p.data, "latency_ms": p.latency_ms}, p.result.timings_ms)
    return encode_jpeg(img, 80)


@router.get(
    "/streams/{sid}/snapshot.jpg",
    response_class=Response,
    summary="The newest processed frame as JPEG",
    responses={200: {"content": {"image/jpeg": {}}}},
)
def snapshot(sid: str, svc: ServicesDep, overlay: bool = False, raw: bool = False):
    st = _get(svc, sid)
    p = st.latest or st.wait_newer(0, timeout=3.0)
    if p is None:
        raise HTTPException(409, f"stream {sid!r} has no processed frame yet (state {st.state})")
    return Response(_frame_jpeg(p, overlay, raw), media_type="image/jpeg", headers={"X-Seq": str(p.seq)})


@router.get(
    "/streams/{sid}/mjpeg",
    response_class=Response,
    summary="Processed output re-published as MJPEG (multipart/x-mixed-replace)",
    responses={200: {"content": {f"multipart/x-mixed-replace; boundary={BOUNDARY}": {}}}},
)
async def mjpeg(
    sid: str,
    svc: ServicesDep,
    overlay: bool = True,
    raw: bool = False,
    max_frames: int | None = Query(None, ge=1, description="end after this many frames (tests)"),
):
    st = _get(svc, sid)

    async def gen():
        seq, n = 0, 0
        loop = asyncio.get_running_loop()
        while st.state != "stopped":
            p = await loop.run_in_executor(None, st.wait_newer, seq, 1.0)
            if p is None:
                continue
            seq = p.seq
            body = _frame_jpeg(p, overlay, raw)
            yield (
                (
                    f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(body)}\r\nX-Seq: {p.seq}\r\n\r\n"
                ).encode()
                + body
                + b"\r\n"
            )
            n += 1
            if max_frames is not None and n >= max_frames:
                return

    return StreamingResponse(gen(), media_type=f"multipart/x-mixed-replace; boundary={BOUNDARY}")


class RecordingCreate(BaseModel):
    overlay: bool = True


def _problem(exc: RecordingError) -> HTTPException:
    return HTTPException(exc.status, str(exc))


@router.post(
    "/streams/{sid}/recording",
    status_code=201,
    dependencies=[WriteGuard],
    response_model=RecordingStarted,
    summary="Start recording (MP4 with overlays + per-frame sidecar)",
)
def start_recording(sid: str, svc: ServicesDep, body: RecordingCreate | None = None) -> RecordingStarted:
    _get(svc, sid)
    try:
        rec = svc.recordings.start(sid, overlay=(body or RecordingCreate()).overlay)
    except RecordingError as exc:
        raise _problem(exc) from None
    return RecordingStarted(id=rec.id, stream_id=sid, status="recording")


@router.delete(
    "/streams/{sid}/recording",
    dependencies=[WriteGuard],
    response_model=RecordingStopped,
    summary="Stop recording; the MP4 becomes media",
)
def stop_recording(sid: str, svc: ServicesDep) -> dict:
    _get(svc, sid)
    try:
        return svc.recordings.stop(sid)
    except RecordingError as exc:
        raise _problem(exc) from None


@router.get("/recordings", response_model=RecordingList, summary="Recordings, newest first")
def list_recordings(svc: ServicesDep) -> RecordingList:
    rows = svc.recordings.recordings()
    return RecordingList(data=[RecordingPublic.from_row(r) for r in rows], count=len(rows))


@router.get("/recordings/{rid}", response_model=RecordingPublic, summary="One recording")
def get_recording(rid: str, svc: ServicesDep) -> RecordingPublic:
    try:
        return RecordingPublic.from_row(svc.recordings.recording(rid))
    except RecordingError as exc:
        raise _problem(exc) from None


@router.get(
    "/recordings/{rid}/{name}",
    response_class=Response,
    summary="recording.mp4, sidecar.json or results.csv",
    responses={200: {"content": {"video/mp4": {}, "application/json": {}, "text/csv": {}}}},
)
def get_recording_file(rid: str, name: str, svc: ServicesDep):
    try:
        path, media = svc.recordings.file(rid, name)
    except RecordingError as exc:
        raise _problem(exc) from None
    return FileResponse(path, media_type=media)
