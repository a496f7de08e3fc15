"""Pydantic schemas at the HTTP boundary (XCreate inputs, XPublic outputs)."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PlainSerializer, RootModel

from app.inference.card import ModelCard


def as_utc(t: dt.datetime | None) -> dt.datetime | None:
    """The store keeps naive UTC datetimes; at the API boundary they carry their timezone (`…+00:00`)."""
    if t is None:
        return None
    return t.replace(tzinfo=dt.timezone.utc) if t.tzinfo is None else t.astimezone(dt.timezone.utc)


UtcDatetime = Annotated[
    dt.datetime, AfterValidator(as_utc), PlainSerializer(lambda t: t.isoformat(), return_type=str, when_used="json")
]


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
    executor: Literal["local", "ray"] = Field(
        default="local",
        description='"ray": an archive job on the server\'s Ray (SEASCOPE_RAY_ADDRESS) over media_id + media_ids',
    )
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
    phase: str | None = Field(
        default=None, description='while running: "processing frames" or "assembling video"; null otherwise'
    )
    phase_progress: float | None = Field(
        default=None, ge=0, le=1, description="progress of the current phase (set while assembling videos)"
    )
    error: str | None
    created_at: UtcDatetime
    started_at: UtcDatetime | None
    finished_at: UtcDatetime | None
    links: dict[str, str] = Field(default_factory=dict)
    executor: str = "local"
    inputs: list[JobInputPublic] = Field(
        default_factory=list, description="archive jobs: progress and failure reason per input"
    )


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
    outputs: dict[str, Any] = Field(
        description="non-image outputs as JSON; image outputs as base64 PNG under `images` unless ?images=false"
    )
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


class HealthPublic(BaseModel):
    status: str
    version: str


class ReadyPublic(BaseModel):
    status: str
    checks: dict[str, str] = Field(description="database, models, dashboard")


class PrecisionPublic(BaseModel):
    card: str = Field(description="precision of the file the card ships")
    served: str | None = Field(description="precision served (null until chosen)")
    same: bool | None


class ModelCardPublic(ModelCard):
    """The card (its fields are defined once, in `app.inference.card`) + what is served."""

    loaded: bool
    runtime: dict[str, Any] | None = Field(description="backend × precision serving the model (null until loaded)")
    precision: PrecisionPublic | None = Field(description="the card's precision next to the served one (ONNX)")


class MetricFieldsPublic(RootModel[dict[str, list[str]]]):
    """Metric name → the multipart fields it takes."""


# -- streams and recordings --------------------------------------------------------------------
class PercentilesPublic(BaseModel):
    p50: float | None
    p95: float | None
    p99: float | None
    mean: float | None


class StreamPublic(BaseModel):
    id: str
    url: str
    kind: str
    pipeline: str
    params: dict[str, Any]
    state: str
    fps: float = Field(description="processed frames per second (last 2 s)")
    fps_in: float
    latency_ms: PercentilesPublic = Field(description="capture → processed")
    stages_ms: dict[str, PercentilesPublic]
    frames_received: int
    frames_processed: int
    frames_dropped: int
    reconnects: int
    last_error: str | None
    outputs: list[str]
    links: dict[str, str]


class RecordingRef(BaseModel):
    id: str
    frames: int


class StreamDetailPublic(StreamPublic):
    recording: RecordingRef | None = Field(description="the running recording (null when none)")


class StreamList(BaseModel):
    data: list[StreamPublic]
    count: int


class RecordingStarted(BaseModel):
    id: str
    stream_id: str
    status: str


class RecordingStopped(BaseModel):
    id: str
    frames: int
    dropped: int
    media_id: str | None = Field(description="the MP4 registered as media (null when no frame was recorded)")
    folder: str


class RecordingPublic(BaseModel):
    id: str
    stream_id: str
    media_id: str | None
    status: str
    frames: int
    fps: float
    created_at: UtcDatetime | None
    finished_at: UtcDatetime | None
    links: dict[str, str]

    @classmethod
    def from_row(cls, r) -> RecordingPublic:
        base = f"/v1/recordings/{r.id}"
        return cls(
            id=r.id,
            stream_id=r.stream_id,
            media_id=r.media_id,
            status=r.status,
            frames=r.frames,
            fps=r.fps,
            created_at=r.created_at,
            finished_at=r.finished_at,
            links={"video": f"{base}/recording.mp4", "sidecar": f"{base}/sidecar.json", "csv": f"{base}/results.csv"},
        )


class RecordingList(BaseModel):
    data: list[RecordingPublic]
    count: int


# -- annotation: inputs ------------------------------------------------------------------------
AnnotationTask = Literal["saliency", "saliency-soft", "suim", "suim5"]
ExportFormat = Literal["suim", "ufo120", "coco", "png", "manifest"]


class DatasetCreate(BaseModel):
    name: str = Field(min_length=1, max_length=255)
    task: AnnotationTask = "suim"
    media_id: str | None = Field(None, description="frames of this media become items")
    source_dataset: str | None = Field(None, description="copy this dataset (images + head masks)")
    start: int = Field(0, ge=0)
    stop: int | None = Field(None, ge=1)
    step: int = Field(1, ge=1)
    max_frames: int = Field(500, ge=1, le=100000)


class ItemUpdate(BaseModel):
    state: Literal["todo", "in_progress", "done", "reviewed", "rejected"] | None = None
    assignee: str | None = None


class CommentCreate(BaseModel):
    text: str = Field(min_length=1, max_length=10000)


class AnnotatorCreate(BaseModel):
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9._-]+$")
    role: Literal["annotator", "reviewer"] = "annotator"


class PrelabelRequest(BaseModel):
    model: str | None = Field(
        None,
        description="default: the dataset task's model (SUIM → segmentation, "
        "saliency → saliency; see /v1/datasets/tasks `prelabel_defaults`)",
    )
    threshold: float = Field(0.5, ge=0.0, le=1.0)
    class_value: int | None = Field(None, ge=0, le=255)


class PrelabelAccept(PrelabelRequest):
    classes: list[Annotated[int, Field(ge=0, le=255)]] | None = Field(
        None,
        max_length=256,
        description="accept only the proposal's pixels of these label values (default: the whole proposal)",
    )
    region: tuple[int, int, int, int] | None = Field(None, description="accept only inside this x, y, w, h box")
    only_unlabelled: bool = Field(False, description="write only where the mask is background (0)")


class PropagateRequest(BaseModel):
    to_item: str | None = None
    save: bool = False


class InterpolateRequest(BaseModel):
    from_item: str
    to_item: str


# -- annotation: outputs -----------------------------------------------------------------------
class AnnotatorPublic(BaseModel):
    name: str
    role: str


class AnnotatorTokenPublic(AnnotatorPublic):
    token: str = Field(description="shown once; send it as X-Annotator-Token")


class AnnotatorList(BaseModel):
    data: list[AnnotatorPublic]
    count: int


class WhoAmIPublic(BaseModel):
    name: str = Field(description='"anonymous" without a token')


class LabelClassPublic(BaseModel):
    value: int = Field(description="mask value")
    code: str
    name: str
    rgb: list[int]
    key: str = Field(description="keyboard shortcut")


class TaskPublic(BaseModel):
    id: str
    description: str
    classes: list[LabelClassPublic]


class ViewPublic(BaseModel):
    id: str
    name: str
    task: str | None = Field(None, description="model task (absent for the raw frame)")


class PrelabelModelPublic(BaseModel):
    id: str
    task: str


class TasksPublic(BaseModel):
    tasks: list[TaskPublic]
    views: list[ViewPublic]
    prelabel_models: list[PrelabelModelPublic]
    prelabel_defaults: dict[str, str | None] = Field(description="annotation task → default pre-label model")


class DatasetStats(BaseModel):
    items: int
    states: dict[str, int]
    versions: int
    authors: dict[str, int] = Field(description="author → versions saved")


def public_source(source: Any) -> Any:
    """The dataset's `source` without server paths (a folder or extracted upload shows its name only)."""
    from pathlib import Path

    if not isinstance(source, dict):
        return source
    return {k: Path(v).name if k in ("path", "folder") and isinstance(v, str) else v for k, v in source.items()}


class DatasetPublic(BaseModel):
    id: str
    name: str
    task: str
    classes: list[LabelClassPublic]
    source: Any = Field(description="where the items came from (media, dataset, import; no server paths)")
    created_at: UtcDatetime | None
    stats: DatasetStats

    @classmethod
    def from_row(cls, ds, stats: dict) -> DatasetPublic:
        return cls(
            id=ds.id,
            name=ds.name,
            task=ds.task,
            classes=ds.classes,
            source=public_source(ds.source),
            created_at=ds.created_at,
            stats=DatasetStats.model_validate(stats),
        )


class DatasetList(BaseModel):
    data: list[DatasetPublic]
    count: int


class ItemPublic(BaseModel):
    id: str
    dataset_id: str
    seq: int
    name: str
    width: int
    height: int
    media_id: str | None
    frame_index: int | None
    state: str
    assignee: str | None
    version: int = Field(description="head version (0: no mask saved)")
    updated_at: UtcDatetime | None

    @classmethod
    def row_fields(cls, it) -> dict[str, Any]:
        return {
            "id": it.id,
            "dataset_id": it.dataset_id,
            "seq": it.seq,
            "name": it.name,
            "width": it.width,
            "height": it.height,
            "media_id": it.media_id,
            "frame_index": it.frame_index,
            "state": it.state,
            "assignee": it.assignee,
            "version": it.head_version,
            "updated_at": it.updated_at,
        }

    @classmethod
    def from_row(cls, it) -> ItemPublic:
        return cls(**cls.row_fields(it))


class ItemList(BaseModel):
    data: list[ItemPublic]
    count: int


class CommentPublic(BaseModel):
    author: str
    text: str
    created_at: UtcDatetime | None

    @classmethod
    def from_row(cls, c) -> CommentPublic:
        return cls(author=c.author, text=c.text, created_at=c.created_at)


class ItemDetailPublic(ItemPublic):
    task: str
    classes: list[LabelClassPublic]
    dataset_name: str
    prev: str | None = Field(description="previous item in sequence order")
    next: str | None
    comments: list[CommentPublic]


class VersionPublic(BaseModel):
    number: int
    parent: int
    author: str
    tool: str
    sha256: str
    labelled_px: int
    created_at: UtcDatetime | None
    url: str = Field(description="the mask PNG")

    @classmethod
    def from_row(cls, v) -> VersionPublic:
        return cls(
            number=v.number,
            parent=v.parent,
            author=v.author,
            tool=v.tool,
            sha256=v.sha256,
            labelled_px=v.labelled_px,
            created_at=v.created_at,
            url=f"/v1/items/{v.item_id}/annotations/{v.number}",
        )


class VersionList(BaseModel):
    item_id: str
    head: int
    data: list[VersionPublic]
    count: int


class SavedPublic(BaseModel):
    item: ItemPublic
    version: VersionPublic

    @classmethod
    def from_result(cls, res) -> SavedPublic:
        return cls(item=ItemPublic.from_row(res.item), version=VersionPublic.from_row(res.version))


class InterpolatePublic(BaseModel):
    written: list[str] = Field(description="ids of the items that got a new version")
    count: int


class ClassScorePublic(BaseModel):
    f: float | None
    iou: float | None


class AgreementPublic(BaseModel):
    """Annotator vs annotator (`a`, `b`) or model vs annotations (`model`); keys absent when they do not apply."""

    dataset: str
    a: str | None = None
    b: str | None = None
    model: str | None = None
    items: int = Field(description="items compared")
    miou: float | None = Field(None, description="SUIM tasks")
    mean_f: float | None = Field(None, description="SUIM tasks")
    pixel_accuracy: float | None = Field(None, description="SUIM tasks")
    per_class: dict[str, ClassScorePublic] | None = Field(None, description="SUIM tasks: class code → F, IoU")
    iou: float | None = Field(None, description="saliency tasks")
    f_beta: float | None = Field(None, description="saliency tasks (β² = 0.3)")
    max_f_beta: float | None = Field(None, description="saliency tasks")
    mae: float | None = Field(None, description="saliency tasks")
