"""Diver-following endpoints (`/v1/follow/...`).

- `POST /v1/follow/detect` (multipart `file`): diver / robot boxes of one image from `detector` =
  `best` (default: the `divers` pipeline's model, best validation score in the cards) or a detect
  model id such as `ddd` (then `mode` single | multi).
- `POST /v1/follow/command` (JSON): servo command for a box you detected yourself — stateless:
  send back the `controller` object of the previous reply.
- `POST /v1/follow/step` (multipart `file` + optional form/query `controller`, `params`, `detector`):
  the detector on the image → target (`diver` boxes only) → servo command (+ the new `controller`
  state to send next time).
- `POST /v1/follow/sessions` → `{"id"}`; `POST /v1/follow/sessions/{id}/step` (multipart `file`,
  optional `timestamp`): server-side state, so the MDPM tracker (which needs the frame sequence)
  can run over REST; `DELETE /v1/follow/sessions/{id}`. At most 16 sessions (least recently used
  dropped).

The routes only parse and answer: detector choice, servo, sessions and their table are
`app.systems.diver_following.service.FollowService` (`svc.follow`).

The same pipelines run over videos via the jobs API (`pipeline`: `mdpm`, `follow`, `follow-ddd`,
`follow-mdpm`).
"""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Query, Request
from pydantic import BaseModel, Field

from app.api.deps import ServicesDep, WriteGuard
from app.api.heavy import HeavyDep
from app.api.input_images import decode_for_detection
from app.api.openapi_bodies import multipart_body
from app.api.upload import read_file_field
from app.inference.base import ParamError
from app.systems.diver_following.service import (
    DetectorUnavailable,
    FollowDetector,
    FollowSession,
    SessionNotFound,
    step_payload,
)

router = APIRouter(prefix="/v1/follow", tags=["follow"])


class Box(BaseModel):
    label: str = "diver"
    score: float = 1.0
    box: list[float] = Field(min_length=4, max_length=4, description="[x, y, w, h] pixels")


class DetectPublic(BaseModel):
    model: str = Field(description="the detector that ran (registry id)")
    chosen: str = Field(default="pinned", description="how: 'best: …' (from the cards) or 'pinned'")
    width: int
    height: int
    boxes: list[Box]


class CommandRequest(BaseModel):
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    target: Box | None = Field(default=None, description="the detection (null = nothing detected)")
    timestamp: float | None = Field(default=None, description="frame time (s); dt comes from consecutive calls")
    controller: dict[str, Any] | None = Field(default=None, description="`controller` of the previous reply")
    params: dict[str, Any] = Field(default_factory=dict, description="servo params: yaw_kp, pitch_limit, lost_after, …")


class CommandPublic(BaseModel):
    yaw: float
    pitch: float
    surge: float
    state: Literal["idle", "tracking", "uncertain", "lost"]
    search: str | None
    error: list[float] | None
    low_confidence_run: int
    target: dict[str, Any] | None
    controller: dict[str, Any]
    boxes: list[Box] | None = None
    detector: str | None = Field(default=None, description="the detector that made `boxes` (registry id)")


DETECTOR_QUERY = Query("best", description="'best' (the `divers` pipeline's model) or a detect model id, e.g. ddd")
MODE_QUERY = Query(None, description="DDD's single | multi (only for a detector with that parameter)")


class SessionCreate(BaseModel):
    detector: str = Field(
        default="mdpm", description="mdpm | best (the `divers` pipeline's model) | a detect model id, e.g. ddd"
    )
    detect: dict[str, Any] = Field(default_factory=dict, description="follow-detect params (mode, delta, fps, …)")
    servo: dict[str, Any] = Field(default_factory=dict, description="follow-servo params")


class SessionPublic(BaseModel):
    id: str
    detector: str = Field(description="mdpm or the detector's registry id ('best' resolved)")


class SessionStepPublic(BaseModel):
    frame_index: int
    timestamp: float
    outputs: dict[str, Any] = Field(description="detect + servo outputs of the frame (boxes, target, command, …)")
    timings_ms: dict[str, float]


def _json(raw: str | None, what: str) -> dict:
    from app.api.routes.infer import parse_params

    return parse_params(raw, what)


def _float(raw, what: str) -> float:
    try:
        v = float(raw)
    except (TypeError, ValueError):
        raise ParamError(f"{what} must be a number, got {raw!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise ParamError(f"{what} must be finite")
    return v


def _detector(svc, detector: str, mode: str | None, score_threshold: float | None = None) -> FollowDetector:
    try:
        return svc.follow.detector(detector, mode, score_threshold)
    except DetectorUnavailable as exc:
        raise HTTPException(503, str(exc)) from None


def _session(svc, sid: str) -> FollowSession:
    try:
        return svc.follow.session(sid)
    except SessionNotFound as exc:
        raise HTTPException(404, str(exc)) from None


@router.post(
    "/detect",
    summary="Diver / robot boxes of one uploaded image (multipart `file`)",
    response_model=DetectPublic,
    dependencies=[WriteGuard],
    openapi_extra=multipart_body({"file": "the image"}),
)
async def detect(
    request: Request,
    svc: ServicesDep,
    heavy: HeavyDep,
    detector: str = DETECTOR_QUERY,
    mode: Literal["single", "multi"] | None = MODE_QUERY,
    score_threshold: float | None = Query(None, ge=0, le=1, description="default: the detector card's (0.5)"),
) -> DetectPublic:
    det = _detector(svc, detector, mode, score_threshold)
    data, _, _ = await read_file_field(request, "file", svc.settings.max_upload_bytes)

    def work():
        image = decode_for_detection(data, "diver detection")
        return image.shape, det.predict(image)

    try:
        shape, out = await heavy.run(work)
    except RuntimeError as exc:
        raise HTTPException(503, str(exc)) from None
    return DetectPublic(
        model=det.choice.id, chosen=det.choice.chosen, width=shape[1], height=shape[0], boxes=out["boxes"]
    )


@router.post(
    "/command",
    summary="Servo command for a given target box (stateless)",
    response_model=CommandPublic,
    dependencies=[WriteGuard],
)
def command(body: CommandRequest, svc: ServicesDep) -> CommandPublic:
    ctrl = svc.follow.controller(body.params, body.controller)
    target = body.target.model_dump() if body.target else None
    return CommandPublic(**svc.follow.command(ctrl, target, body.width, body.height, body.timestamp))


@router.post(
    "/step",
    summary="Detector on one image → diver target → servo command (multipart `file`)",
    response_model=CommandPublic,
    dependencies=[WriteGuard],
    openapi_extra=multipart_body(
        {"file": "the image"},
        {
            "controller": "JSON `controller` of the previous reply",
            "params": "JSON servo params",
            "timestamp": "seconds",
        },
    ),
)
async def step(
    request: Request,
    svc: ServicesDep,
    heavy: HeavyDep,
    controller: str | None = Query(None, description="JSON `controller` of the previous reply"),
    params: str | None = Query(None, description="JSON servo params"),
    timestamp: float | None = Query(None),
    detector: str = DETECTOR_QUERY,
    mode: Literal["single", "multi"] | None = MODE_QUERY,
) -> CommandPublic:
    det = _detector(svc, detector, mode)
    data, _, fields = await read_file_field(request, "file", svc.settings.max_upload_bytes)
    controller = controller or fields.get("controller")
    params = params or fields.get("params")
    if timestamp is None and fields.get("timestamp"):
        timestamp = _float(fields["timestamp"], "timestamp")
    ctrl = svc.follow.controller(_json(params, "params"), _json(controller, "controller") or None)

    def work():
        image = decode_for_detection(data, "diver detection")
        return image.shape, det.boxes(image)

    try:
        shape, boxes = await heavy.run(work)
    except RuntimeError as exc:
        raise HTTPException(503, str(exc)) from None
    out = svc.follow.follow(ctrl, boxes, shape[1], shape[0], timestamp)
    return CommandPublic(**out, boxes=boxes, detector=det.choice.id)


# -- server-side sessions (MDPM needs the sequence; state lives in `svc.follow`) ---------------------


@router.post(
    "/sessions",
    summary="Start a following session (server keeps detector + servo state)",
    response_model=SessionPublic,
    status_code=201,
    dependencies=[WriteGuard],
)
def create_session(body: SessionCreate, svc: ServicesDep) -> SessionPublic:
    sess = svc.follow.create_session(body.detector, body.detect, body.servo)
    return SessionPublic(id=sess.id, detector=sess.detector)


@router.post(
    "/sessions/{sid}/step",
    summary="Next frame of a session (multipart `file`)",
    dependencies=[WriteGuard],
    response_model=SessionStepPublic,
    openapi_extra=multipart_body({"file": "the frame"}, {"timestamp": "frame time (s)"}),
)
async def session_step(
    sid: str,
    request: Request,
    svc: ServicesDep,
    heavy: HeavyDep,
    timestamp: float | None = Query(None, description="frame time (s); default = arrival time"),
    fps: float | None = Query(None, gt=0, description="footage frame rate"),
) -> SessionStepPublic:
    sess = _session(svc, sid)
    data, _, fields = await read_file_field(request, "file", svc.settings.max_upload_bytes)
    ts = timestamp if timestamp is not None else _float(fields.get("timestamp") or sess.elapsed(), "timestamp")

    def run():
        return sess.step(decode_for_detection(data, "diver detection"), ts, fps)

    try:
        res = await heavy.run(run)
    except RuntimeError as exc:
        raise HTTPException(503, str(exc)) from None
    return SessionStepPublic(**step_payload(res))


@router.delete("/sessions/{sid}", status_code=204, dependencies=[WriteGuard])
def delete_session(sid: str, svc: ServicesDep) -> None:
    try:
        svc.follow.delete_session(sid)
    except SessionNotFound as exc:
        raise HTTPException(404, str(exc)) from None
