"""A request-body limit on every route, counted as the bytes stream in (chunked bodies included).

`multipart/form-data` bodies may reach `SEASCOPE_MAX_UPLOAD_MB` (plus a little for the form's own
fields and headers); every other body (JSON, PNG masks) `SEASCOPE_MAX_BODY_MB`. A declared
`Content-Length` over the limit is refused before any byte is read; otherwise the byte that crosses
the limit raises `BodyTooLarge` inside the route's read, and whatever the route then answers is
replaced by the 413 problem+json (so no handler can swallow it).
"""

from __future__ import annotations

from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.api.access import settings_for
from app.api.problems import problem
from app.core.config import Settings

FORM_SLACK = 1024 * 1024  # multipart boundaries, part headers and small text fields


class BodyTooLarge(HTTPException):
    def __init__(self, limit: int, what: str) -> None:
        super().__init__(413, f"request body exceeds the {what} limit of {limit} bytes")
        self.limit = limit


def body_limit(headers: Headers, settings: Settings) -> tuple[int, str]:
    """The byte limit for a request with these headers, and the setting that sets it."""
    if headers.get("content-type", "").lower().startswith("multipart/form-data"):
        return settings.max_upload_bytes + FORM_SLACK, "upload (SEASCOPE_MAX_UPLOAD_MB)"
    return settings.max_body_bytes, "body (SEASCOPE_MAX_BODY_MB)"


def _too_large(limit: int, what: str):
    exc = BodyTooLarge(limit, what)
    return problem(413, exc.detail, limit_bytes=limit)


class BodyLimitMiddleware:
    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app = app
        self.settings = settings

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        limit, what = body_limit(headers, settings_for(scope, self.settings))
        length = headers.get("content-length", "")
        if length.isdigit() and int(length) > limit:
            await _too_large(limit, what)(scope, receive, send)
            return
        state = {"received": 0, "exceeded": False, "started": False, "replaced": False}

        async def limited_receive() -> Message:
            if state["exceeded"]:
                raise BodyTooLarge(limit, what)
            msg = await receive()
            if msg["type"] == "http.request":
                state["received"] += len(msg.get("body", b""))
                if state["received"] > limit:
                    state["exceeded"] = True
                    raise BodyTooLarge(limit, what)
            return msg

        async def guarded_send(msg: Message) -> None:
            if state["replaced"]:
                return
            if msg["type"] == "http.response.start":
                if state["exceeded"] and msg["status"] != 413:
                    state["replaced"] = True
                    state["started"] = True
                    await _too_large(limit, what)(scope, receive, send)
                    return
                state["started"] = True
            await send(msg)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except Exception:
            if not state["exceeded"] or state["started"]:
                raise
            await _too_large(limit, what)(scope, receive, send)
