"""RFC 7807 problem+json for every error the API returns."""

from __future__ import annotations

import os
import re
from http import HTTPStatus

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.inference.base import ParamError
from app.inference.registry import ModelLoadError, UnknownModel
from app.media import MediaError
from app.pipeline.jobs import JobError
from app.pipeline.registry import UnknownPipeline
from app.store.files import UploadTooLarge

PROBLEM = "application/problem+json"
_ABS_PATH = re.compile(r"(?<![\w.:/])/(?:[^\s'\"/:;,()\[\]]+/)+([^\s'\"/:;,()\[\]]*)")


def _root_dirs() -> frozenset[str]:
    try:
        return frozenset(os.listdir("/"))
    except OSError:
        return frozenset()


_ROOTS = _root_dirs()


def scrub_paths(text: str) -> str:
    """Absolute server paths in an error message → their last component (`/srv/data/tmp/x/a.png` → `a.png`).

    Only paths whose first directory exists at the filesystem root are touched, so API paths such
    as `/v1/items/…` stay as they are.
    """

    def repl(m: re.Match) -> str:
        first = m.group(0).split("/")[1]
        return m.group(1) or "…" if first in _ROOTS else m.group(0)

    return _ABS_PATH.sub(repl, text)


def problem(status: int, detail: str, title: str | None = None, **extra) -> JSONResponse:
    body = {
        "type": f"https://seascope.dev/problems/{status}",
        "title": title or HTTPStatus(status).phrase,
        "status": status,
        "detail": scrub_paths(str(detail)),
        **extra,
    }
    return JSONResponse(body, status_code=status, media_type=PROBLEM)


def install(app: FastAPI) -> None:
    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        limit = getattr(exc, "limit", None)  # BodyTooLarge
        resp = problem(exc.status_code, str(exc.detail), **({"limit_bytes": limit} if limit is not None else {}))
        for k, v in (exc.headers or {}).items():
            resp.headers[k] = v
        return resp

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        errors = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", "")} for e in exc.errors()]
        detail = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors) or "invalid request"
        return problem(422, detail, errors=errors)

    @app.exception_handler(MediaError)
    async def _media(request: Request, exc: MediaError):
        return problem(getattr(exc, "status", 415), str(exc))

    @app.exception_handler(UploadTooLarge)
    async def _too_large(request: Request, exc: UploadTooLarge):
        return problem(413, str(exc), limit_bytes=exc.limit)

    @app.exception_handler(ParamError)
    async def _params(request: Request, exc: ParamError):
        return problem(422, str(exc))

    @app.exception_handler(UnknownModel)
    async def _unknown_model(request: Request, exc: UnknownModel):
        return problem(404, str(exc))

    @app.exception_handler(UnknownPipeline)
    async def _unknown_pipeline(request: Request, exc: UnknownPipeline):
        return problem(404, str(exc))

    @app.exception_handler(JobError)
    async def _job(request: Request, exc: JobError):
        return problem(exc.status, str(exc))

    from app.api.heavy import PoolFull

    @app.exception_handler(PoolFull)
    async def _busy(request: Request, exc: PoolFull):
        resp = problem(503, str(exc), retry_after_s=exc.retry_after)
        resp.headers["Retry-After"] = str(exc.retry_after)
        return resp

    @app.exception_handler(ModelLoadError)
    async def _load(request: Request, exc: ModelLoadError):
        return problem(503, str(exc))

    from app.annotation.service import Conflict

    @app.exception_handler(Conflict)
    async def _conflict(request: Request, exc: Conflict):
        """The one 409 of a stale annotation save: the body and `Location` name the winner's version."""
        url = f"/v1/items/{exc.item_id}/annotations/{exc.current}"
        resp = problem(
            409,
            str(exc),
            current_version=exc.current,
            current_author=exc.author,
            current_url=url,
            your_base=exc.expected,
        )
        resp.headers["ETag"] = f'"v{exc.current}"'
        resp.headers["Location"] = url
        return resp
