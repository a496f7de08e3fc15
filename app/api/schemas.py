"""Pydantic schemas at the HTTP boundary (XCreate inputs, XPublic outputs)."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PlainSerializer


def as_utc(t: dt.datetime | None) -> dt.datetime | None:
    """The store keeps naive UTC datetimes; at the API boundary they carry their timezone (`…+00:00`)."""
    if t is None:
        return None
    return t.replace(tzinfo=dt.timezone.utc) if t.tzinfo is None else t.astimezone(dt.timezone.utc)


UtcDatetime = Annotated[dt.datetime, AfterValidator(as_utc),
                        PlainSerializer(lambda t: t.isoformat(), return_type=str, when_used="json")]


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
    created_at: UtcDatetime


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
    executor: Literal["local", "ray"] = Field(default="local", description='"ray": an archive job on the '
                                              "server's Ray (SEASCOPE_RAY_ADDRESS) over media_id + media_ids")
    media_ids: list[str] = Field(default_factory=list, description='more media for an `"executor": "ray"` job')


class JobInputPublic(BaseModel):
    media_id: str | None
    label: str
    status: str | None = Field(description="pending | done | failed")
    frames_done: int
    frames_total: int
    error: str | None = None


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
    phase: str | None = Field(default=None, description='while running: "processing frames" or '
                              '"assembling video"; null otherwise')
    phase_progress: float | None = Field(default=None, ge=0, le=1, description="progress of the current phase "
                                         "(set while assembling videos)")
    error: str | None
    created_at: UtcDatetime
    started_at: UtcDatetime | None
    finished_at: UtcDatetime | None
    links: dict[str, str] = Field(default_factory=dict)
    executor: str = "local"
    inputs: list[JobInputPublic] = Field(default_factory=list, description="archive jobs: progress and failure "
                                         "reason per input")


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
