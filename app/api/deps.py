"""FastAPI dependencies: the shared services and the optional bearer-token guard.

`WriteGuard` documents (and double-checks) what `app.api.access.WritePolicyMiddleware` enforces on
every state-changing request."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Request

from app.services import Services


def get_services(request: Request) -> Services:
    return request.app.state.services


ServicesDep = Annotated[Services, Depends(get_services)]


def require_token(request: Request) -> None:
    """Guard for write endpoints: when `SEASCOPE_API_TOKEN` is set, require `Authorization: Bearer …`."""
    from app.api.access import bearer_ok

    token = request.app.state.services.settings.api_token
    if not token:
        return
    header = request.headers.get("authorization", "")
    if not bearer_ok(header, token):
        from app.core.access_policy import cookie_authorizes  # the dashboard's session cookie (same host)

        settings = request.app.state.services.settings
        if not header and cookie_authorizes(request.headers, token, settings.cors_origins, settings.ui_port):
            return
        raise HTTPException(401, "missing or wrong bearer token", headers={"WWW-Authenticate": "Bearer"})


WriteGuard = Depends(require_token)
