"""FastAPI dependencies: the shared services and the optional bearer-token guard."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request

from app.services import Services


def get_services(request: Request) -> Services:
    return request.app.state.services


ServicesDep = Annotated[Services, Depends(get_services)]


def require_token(request: Request) -> None:
    """Guard for write endpoints: when `SEASCOPE_API_TOKEN` is set, require `Authorization: Bearer …`."""
    token = request.app.state.services.settings.api_token
    if not token:
        return
    header = request.headers.get("authorization", "")
    scheme, _, value = header.partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(value.strip(), token):
        raise HTTPException(401, "missing or wrong bearer token", headers={"WWW-Authenticate": "Bearer"})


WriteGuard = Depends(require_token)
