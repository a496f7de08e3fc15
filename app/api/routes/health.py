from __future__ import annotations

from fastapi import APIRouter, Request
from sqlalchemy import text

from app import __version__
from app.api.deps import ServicesDep
from app.api.problems import problem
from app.api.schemas import HealthPublic, ReadyPublic

router = APIRouter(prefix="/v1", tags=["health"])


@router.get("/health", response_model=HealthPublic, summary="Liveness: the process answers")
async def health() -> HealthPublic:  # on the event loop itself: answers even when every worker thread is busy
    return HealthPublic(status="ok", version=__version__)


@router.get(
    "/ready",
    response_model=ReadyPublic,
    responses={503: {"description": "not ready: the problem lists the checks"}},
    summary="Readiness: database, models and dashboard are usable",
)
def ready(svc: ServicesDep, request: Request):
    checks: dict[str, str] = {}
    try:
        with svc.db.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        checks["database"] = "ok"
    except Exception as exc:  # noqa: BLE001 - any database failure is the check's result
        checks["database"] = f"error: {exc}"
    checks["models"] = f"{len(svc.registry.ids())} registered"
    dash = getattr(request.app.state, "dashboard", None)
    checks["dashboard"] = f"http://{svc.settings.host}:{dash.port}" if dash else "disabled"
    if not checks["database"].startswith("ok"):
        return problem(503, "not ready", checks=checks)
    return ReadyPublic(status="ready", checks=checks)
