"""Collects the routers (one per resource)."""

from fastapi import APIRouter

from app.api.routes import (
    annotators,
    datasets,
    follow,
    gestures,
    health,
    infer,
    items,
    jobs,
    media,
    metrics,
    models,
    pose,
    streams,
)

api_router = APIRouter()
for module in (
    health,
    models,
    infer,
    media,
    jobs,
    streams,
    metrics,
    gestures,
    annotators,
    datasets,
    items,
    pose,
    follow,
):
    api_router.include_router(module.router)
