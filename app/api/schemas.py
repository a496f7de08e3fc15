"""Pydantic schemas at the HTTP boundary (XCreate inputs, XPublic outputs)."""

from __future__ import annotations

import datetime as dt
from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class MediaPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: str
    filename: str
    kind: str
    container: str
    codec: str
    width: int
    height: int
    fps: float
    frame_count: int
    duration_s: float
    size_bytes: int
    sha256: str
    created_at: dt.datetime


class MediaList(BaseModel):
    data: list[MediaPublic]
    count: int


class JobCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    media_id: str
    pipeline: str = Field(description="model id or pipeline id")
    params: dict[str, Any] = Field(default_factory=dict)
    start: int = Field(default=0, ge=0, description="first frame index")
    stop: int | None = Field(default=None, ge=1, description="stop before this frame index")
    step: int = Field(default=1, ge=1, description="process every n-th frame")
    overlay: bool = Field(default=False, description="burn frame/time/scores/boxes into the result videos")


class JobPublic(BaseModel):
    id: str
    media_id: str
    pipeline: str
    params: dict[str, Any]
    status: str
    progress: float = Field(ge=0, le=1)
    frames_done: int
    frames_total: int
    eta_s: float | None
    error: str | None
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    links: dict[str, str] = Field(default_factory=dict)


class JobList(BaseModel):
    data: list[JobPublic]
    count: int


class FrameResultPublic(BaseModel):
    frame_index: int
    timestamp: float
    outputs: dict[str, Any]
    timings_ms: dict[str, float]
    images: dict[str, str] = Field(default_factory=dict, description="output name → URL of its PNG")


class JobResults(BaseModel):
    job_id: str
    status: str
    progress: float
    data: list[FrameResultPublic]
    count: int


class InferResult(BaseModel):
    model: str
    width: int
    height: int
    outputs: dict[str, Any] = Field(description="non-image outputs as JSON; image outputs as base64 PNG "
                                    "under `images` unless ?images=false")
    images: dict[str, str] = Field(default_factory=dict, description="output name → data:image/png;base64,…")
    timings_ms: dict[str, float]
    total_ms: float


class PipelinePublic(BaseModel):
    id: str
    name: str
    description: str
    stages: list[dict[str, Any]]


class MetricResult(BaseModel):
    metric: str
    values: dict[str, Any]
