"""What the annotators, datasets and items routers share: the service dependency, the route class that
maps the annotation service's errors to problem+json, annotator tokens, ETags and spooled uploads.

A stale save (:class:`app.annotation.service.Conflict`) is answered by the one 409 handler in
:mod:`app.api.problems`, whichever route raised it.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import AsyncIterator, Callable, Coroutine
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from fastapi.routing import APIRoute

from app.annotation.interop import ArchiveTooLarge
from app.annotation.masks import MaskError
from app.annotation.service import AnnotationService, NotFound
from app.annotation.transfer import UnsupportedMediaType
from app.api.deps import ServicesDep
from app.api.upload import MultipartFile
from app.inference.base import ParamError
from app.media import MediaError
from app.pipeline.jobs import JobError


class AnnotationRoute(APIRoute):
    """Routes whose service errors become problem+json: NotFound → 404, ArchiveTooLarge → 413,
    UnsupportedMediaType → 415, a vanished file, MaskError or other ValueError → 422. Errors with an
    app-wide handler (media, params, jobs, Conflict …) pass through to it."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def route_handler(request: Request) -> Response:
            try:
                return await handler(request)
            except (MediaError, ParamError, JobError):
                raise
            except NotFound as exc:
                raise HTTPException(404, str(exc)) from None
            except FileNotFoundError as exc:
                name = Path(str(exc.filename)).name if exc.filename else str(exc)
                raise HTTPException(422, f"not found: {name}") from None
            except ArchiveTooLarge as exc:
                raise HTTPException(413, str(exc)) from None
            except UnsupportedMediaType as exc:
                raise HTTPException(415, str(exc)) from None
            except (MaskError, ValueError) as exc:
                raise HTTPException(422, str(exc)) from None

        return route_handler


def annotation_router() -> APIRouter:
    return APIRouter(tags=["annotation"], route_class=AnnotationRoute)


def get_annotations(svc: ServicesDep) -> AnnotationService:
    ann = getattr(svc, "annotations", None)
    if ann is None:
        ann = AnnotationService(svc.db, svc.settings.data_dir, svc.registry, svc.media)
        svc.annotations = ann
    return ann


AnnotationsDep = Annotated[AnnotationService, Depends(get_annotations)]


def annotator(request: Request, ann: AnnotationService):
    """The annotator of the `X-Annotator-Token` header (None when absent; 401 when unknown)."""
    token = request.headers.get("x-annotator-token") or request.query_params.get("token")
    if not token:
        return None
    row = ann.annotator_for(token)
    if row is None:
        raise HTTPException(401, "unknown annotator token")
    return row


def author(request: Request, ann: AnnotationService) -> str:
    row = annotator(request, ann)
    return row.name if row is not None else "anonymous"


def etag(n: int) -> str:
    return f'"v{n}"'


def parse_if_match(value: str | None, head: int) -> int:
    """The version an `If-Match` header names (`*` = the head); 428 when absent, 422 when malformed."""
    if not value:
        raise HTTPException(428, 'If-Match is required: send the ETag of the version you edited ("v0" for none)')
    v = value.split(",")[0].strip()
    if v == "*":
        return head
    v = v.removeprefix("W/").strip('"').lstrip("v")
    if not v.isdigit():
        raise HTTPException(422, f"If-Match {value!r} is not a version ETag")
    return int(v)


def png_response(data: bytes, headers: dict | None = None) -> Response:
    return Response(data, media_type="image/png", headers={"Cache-Control": "no-store", **(headers or {})})


@asynccontextmanager
async def spooled_upload(request: Request, svc, prefix: str) -> AsyncIterator[tuple[MultipartFile, Path]]:
    """The multipart `file` of ``request`` streamed to ``<tmp>/upload`` (the folder is removed on exit)."""
    mp = MultipartFile(request, "file", svc.settings.max_upload_bytes)
    tmp = Path(tempfile.mkdtemp(dir=svc.settings.data_dir / "tmp", prefix=prefix))
    try:
        with open(tmp / "upload", "wb") as fh:
            async for chunk in mp.chunks():
                fh.write(chunk)
        yield mp, tmp / "upload"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
