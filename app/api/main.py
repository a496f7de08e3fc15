"""Collects the routers (one per resource)."""

from fastapi import APIRouter

from app.api.routes import datasets, follow, gestures, health, infer, jobs, media, metrics, models, pose, streams

api_router = APIRouter()
for r in (health.router, models.router, infer.router, media.router, jobs.router, streams.router, metrics.router, gestures.router, datasets.router, pose.router, follow.router):
    api_router.include_router(r)
