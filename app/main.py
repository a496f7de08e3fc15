"""The FastAPI app. Its lifespan opens the services, recovers jobs and starts the viser dashboard
in the same process (viser runs its own asyncio loop in a daemon thread)."""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import RedirectResponse
from fastapi.staticfiles import StaticFiles

from app import __version__
from app.api import problems
from app.api.main import api_router
from app.core.config import Settings, get_settings
from app.core.paths import STATIC_DIR
from app.services import Services

log = logging.getLogger(__name__)


def create_app(settings: Settings | None = None, services: Services | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        svc = services or Services.create(settings)
        app.state.services = svc
        if getattr(app.state, "prepare_models", False):  # `seascope serve`: backend selection in the background
            svc.registry.prepare_in_background()
        app.state.dashboard = None
        if settings.dashboard:
            from app.views.dashboard import Dashboard

            try:
                app.state.dashboard = Dashboard.start(svc, settings.host, settings.ui_port)
                log.info("dashboard on http://%s:%d", settings.host, app.state.dashboard.port)
            except Exception:  # the API stays usable without the UI
                log.exception("dashboard failed to start")
        try:
            yield
        finally:
            if app.state.dashboard is not None:
                app.state.dashboard.stop()
            if services is None:
                svc.close()

    app = FastAPI(
        title="SeaScope",
        version=__version__,
        description="Underwater vision workstation: enhancement, super-resolution, saliency, segmentation, "
        "diver following, gestures and relative pose (after Islam, 2021). Errors are RFC 7807 problem+json.",
        lifespan=lifespan,
        docs_url=None,  # offline Swagger UI / ReDoc from package files (app/api/docs.py)
        redoc_url=None,
    )
    from app.api import hardening

    hardening.install(app, settings)  # write policy, body limit, pixel limit (CORS below stays outermost)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware, allow_origins=settings.cors_origins, allow_methods=["*"], allow_headers=["*"]
        )
    problems.install(app)
    app.include_router(api_router)
    from app.api import docs

    docs.install(app)
    if STATIC_DIR.is_dir():
        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")

    @app.get("/", include_in_schema=False)
    def root(request: Request):
        dash = getattr(app.state, "dashboard", None)
        if dash is not None:  # the host the client used, never the bind address (0.0.0.0)
            from app.core.access_policy import public_host

            return RedirectResponse(f"http://{public_host(request.url.hostname, settings.host)}:{dash.port}/")
        return RedirectResponse("/docs")

    return app
