"""One write policy for every route, as ASGI middleware (so no route can forget it).

- `SEASCOPE_API_TOKEN` set: every POST / PUT / PATCH / DELETE needs `Authorization: Bearer <token>`
  or the dashboard's session cookie from an allowed Origin (401 otherwise).
- No token: a write sent by another site is refused with 403 — `Sec-Fetch-Site: cross-site`, or an
  `Origin` that is neither the API's own origin, the dashboard's, nor in `SEASCOPE_CORS_ORIGINS`.
  Non-browser clients (curl, scripts) send neither header and are unaffected.

Reads: with a token set, GET / HEAD of user data (everything under ``/v1/`` but the public
endpoints in :data:`PUBLIC_PATHS`: health, readiness, model cards, pipelines) need the bearer token or
a valid dashboard session cookie (SameSite=Strict, so a foreign page's ``<img>`` or ``fetch`` never
carries it), unless the operator sets ``SEASCOPE_PUBLIC_READS=true``. Without a token, reads are open
(loopback only: ``seascope serve`` refuses other binds without a token). OPTIONS (CORS preflight)
always passes.
"""

from __future__ import annotations

import hmac
from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Receive, Scope, Send

from app.api.problems import problem
from app.core.config import Settings

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
READ_METHODS = frozenset({"GET", "HEAD"})
#: /v1 paths (and their sub-paths) anyone may read: no user data behind them
PUBLIC_PATHS = ("/v1/health", "/v1/ready", "/v1/models", "/v1/pipelines")


def read_needs_token(path: str) -> bool:
    """True for the GET paths that expose user data (see the module docstring)."""
    if not path.startswith("/v1/"):
        return False
    return not any(path == p or path.startswith(p + "/") for p in PUBLIC_PATHS)


def bearer_ok(authorization: str | None, token: str) -> bool:
    """True when `authorization` is `Bearer <token>` (constant-time compare)."""
    scheme, _, value = (authorization or "").partition(" ")
    return scheme.lower() == "bearer" and hmac.compare_digest(value.strip().encode(), token.encode())


def _default_port(scheme: str) -> int:
    return 443 if scheme in ("https", "wss") else 80


def _netloc(scheme: str, host: str) -> tuple[str, int]:
    parts = urlsplit(f"{scheme}://{host}")
    return (parts.hostname or "").lower(), parts.port or _default_port(scheme)


def cross_site_reason(headers: Headers, scheme: str, settings: Settings) -> str | None:
    """Why this request looks like a write from another site (None when it does not)."""
    if headers.get("sec-fetch-site", "").lower() == "cross-site":
        return "cross-site write refused (Sec-Fetch-Site: cross-site); set SEASCOPE_CORS_ORIGINS or a token"
    origin = headers.get("origin")
    if origin is None:
        return None
    if origin.rstrip("/") in {o.rstrip("/") for o in settings.cors_origins} or "*" in settings.cors_origins:
        return None
    o = urlsplit(origin)
    if o.scheme not in ("http", "https") or not o.hostname:
        return f"cross-site write refused (Origin {origin!r})"
    o_host, o_port = o.hostname.lower(), o.port or _default_port(o.scheme)
    r_host, r_port = _netloc(scheme, headers.get("host", ""))
    if o_host == r_host and o_port in (r_port, settings.ui_port):
        return None
    return f"cross-site write refused (Origin {origin!r} is not this server's); list it in SEASCOPE_CORS_ORIGINS"


def settings_for(scope: Scope, fallback: Settings) -> Settings:
    svc = getattr(getattr(scope.get("app"), "state", None), "services", None)
    return getattr(svc, "settings", None) or fallback


class WritePolicyMiddleware:
    """Refuses state-changing requests that the access policy above does not allow."""

    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app = app
        self.settings = settings

    @staticmethod
    def _authorized(headers: Headers, settings: Settings) -> bool:
        assert settings.api_token  # (only called when a token is set)
        if bearer_ok(headers.get("authorization"), settings.api_token):
            return True
        if headers.get("authorization"):
            return False
        from app.core.access_policy import cookie_authorizes  # the dashboard's session cookie, same-origin only

        return cookie_authorizes(headers, settings.api_token, settings.cors_origins, settings.ui_port)

    @staticmethod
    def _read_authorized(headers: Headers, settings: Settings) -> bool:
        assert settings.api_token  # (only called when a token is set)
        if bearer_ok(headers.get("authorization"), settings.api_token):
            return True
        from app.core.access_policy import cookie_from_header, valid_session

        return valid_session(cookie_from_header(headers.get("cookie")), settings.api_token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        method = scope["method"].upper()
        if method in SAFE_METHODS:
            settings = settings_for(scope, self.settings)
            if (
                method in READ_METHODS
                and settings.api_token
                and not settings.public_reads
                and read_needs_token(scope.get("path", ""))
                and not self._read_authorized(Headers(scope=scope), settings)
            ):
                resp = problem(
                    401,
                    "this read needs the bearer token (Authorization: Bearer <SEASCOPE_API_TOKEN>) "
                    "or a dashboard session; SEASCOPE_PUBLIC_READS=true opens reads",
                )
                resp.headers["WWW-Authenticate"] = "Bearer"
                await resp(scope, receive, send)
                return
            await self.app(scope, receive, send)
            return
        settings = settings_for(scope, self.settings)
        headers = Headers(scope=scope)
        if settings.api_token:
            if not self._authorized(headers, settings):
                resp = problem(401, "missing or wrong bearer token (Authorization: Bearer <SEASCOPE_API_TOKEN>)")
                resp.headers["WWW-Authenticate"] = "Bearer"
                await resp(scope, receive, send)
                return
        else:
            reason = cross_site_reason(headers, scope.get("scheme", "http"), settings)
            if reason is not None:
                await problem(403, reason)(scope, receive, send)
                return
        await self.app(scope, receive, send)
