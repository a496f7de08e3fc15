"""Installs the request guards on the app: the write policy (token / cross-site), the body limit,
and the image pixel limit. One call from `create_app`, before CORS (so CORS stays outermost)."""

from __future__ import annotations

from fastapi import FastAPI

from app.api.access import WritePolicyMiddleware
from app.api.body_limit import BodyLimitMiddleware
from app.core.config import Settings
from app.media.images import set_max_pixels


def install(app: FastAPI, settings: Settings) -> None:
    set_max_pixels(settings.max_image_pixels)
    app.add_middleware(BodyLimitMiddleware, settings=settings)  # inner: runs after the policy
    app.add_middleware(WritePolicyMiddleware, settings=settings)
