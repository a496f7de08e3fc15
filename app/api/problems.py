"""RFC 7807 problem+json for every error the API returns."""

from __future__ import annotations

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


def problem(status: int, detail: str, title: str | None = None, **extra) -> JSONResponse:
    body = {
        "type": f"https://seascope.dev/problems/{status}",
        "title": title or HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
        **extra,
    }
    return JSONResponse(body, status_code=status, media_type=PROBLEM)


def install(app: FastAPI) -> None:
    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        resp = problem(exc.status_code, str(exc.detail))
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

    @app.exception_handler(ModelLoadError)
    async def _load(request: Request, exc: ModelLoadError):
        return problem(503, str(exc))
