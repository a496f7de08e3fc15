from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request, Response
from sqlalchemy import func, select

from app.api.deps import ServicesDep, WriteGuard
from app.api.heavy import HeavyDep
from app.api.ingest import ingest_upload
from app.api.openapi_bodies import multipart_body
from app.api.schemas import MediaList, MediaPublic
from app.api.upload import MultipartFile
from app.media import encode_jpeg, encode_png, open_media
from app.media.images import check_pixels
from app.store.db import JobRow

router = APIRouter(prefix="/v1/media", tags=["media"])


def _get(svc, media_id: str):
    row = svc.media.get(media_id)
    if row is None:
        raise HTTPException(404, f"media {media_id!r} not found")
    return row


@router.post(
    "",
    status_code=201,
    response_model=MediaPublic,
    dependencies=[WriteGuard],
    summary="Upload a video, image or zip of images (multipart field `file`), streamed to disk",
    openapi_extra=multipart_body({"file": "video (MP4/MOV, MKV, AVI), image or zip of images"}),
)
async def upload(request: Request, svc: ServicesDep, heavy: HeavyDep):
    mp = MultipartFile(request, "file", svc.settings.max_upload_bytes)
    return await ingest_upload(svc.media, heavy, mp.chunks(), lambda: mp.filename)


@router.get("", response_model=MediaList, summary="All media, newest first")
def list_media(svc: ServicesDep):
    rows = svc.media.list()
    return MediaList(data=[MediaPublic.model_validate(r) for r in rows], count=len(rows))


@router.get("/{media_id}", response_model=MediaPublic, summary="Metadata of one media item")
def get_media(media_id: str, svc: ServicesDep):
    return _get(svc, media_id)


@router.delete("/{media_id}", status_code=204, dependencies=[WriteGuard], summary="Delete media and its file")
def delete_media(media_id: str, svc: ServicesDep):
    _get(svc, media_id)
    with svc.db.session() as s:
        n = s.scalar(select(func.count()).select_from(JobRow).where(JobRow.media_id == media_id))
    if n:
        raise HTTPException(409, f"media {media_id!r} is used by {n} job(s); delete them first")
    svc.media.delete(media_id)
    return Response(status_code=204)


def _frame_response(img, fmt: str, index: int, ts: float) -> Response:
    body = encode_png(img) if fmt == "png" else encode_jpeg(img, 90)
    return Response(body, media_type=f"image/{fmt}", headers={"X-Frame-Index": str(index), "X-Timestamp": f"{ts:.6f}"})


def _check_size(row) -> None:
    """413 before decoding when the stored media's frames are above the pixel limit."""
    check_pixels(row.width, row.height, "frame")


@router.get(
    "/{media_id}/frames/{n}",
    response_class=Response,
    summary="Frame n (0-based), frame-accurate",
    responses={200: {"content": {"image/jpeg": {}, "image/png": {}}}},
)
async def get_frame(
    media_id: str, n: int, svc: ServicesDep, heavy: HeavyDep, format: Literal["jpeg", "png"] = Query("jpeg")
):
    row = _get(svc, media_id)
    if n < 0 or n >= row.frame_count:
        raise HTTPException(422, f"frame index {n} out of range [0, {row.frame_count - 1}]")
    _check_size(row)

    def work():
        with open_media(row.path) as src:
            return _frame_response(src.read(n), format, n, src.timestamp(n))

    return await heavy.run(work)


@router.get(
    "/{media_id}/frame",
    response_class=Response,
    summary="The frame shown at time t (seconds)",
    responses={200: {"content": {"image/jpeg": {}, "image/png": {}}}},
)
async def get_frame_at(
    media_id: str,
    svc: ServicesDep,
    heavy: HeavyDep,
    t: float = Query(..., ge=0),
    format: Literal["jpeg", "png"] = Query("jpeg"),
):
    row = _get(svc, media_id)
    _check_size(row)

    def work():
        with open_media(row.path) as src:
            img = src.read_at(t)
            idx = _index_at(src, t)
            return _frame_response(img, format, idx, src.timestamp(idx))

    return await heavy.run(work)


def _index_at(src, t: float) -> int:
    lo, hi = 0, len(src) - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if src.timestamp(mid) <= t + 1e-9:
            lo = mid
        else:
            hi = mid - 1
    return lo
