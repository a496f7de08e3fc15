"""RoboChatGest endpoints: decode a token sequence, recognize the gesture tokens of one image.

The full pipeline (recognize → decode over a video) runs through the jobs API:
`POST /v1/jobs {"media_id": …, "pipeline": "gestures", "params": {"decode": {"consecutive": 3}}}`.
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

router = APIRouter(prefix="/v1/gestures", tags=["gestures"])


class DecodeRequest(BaseModel):
    frames: list[Any] = Field(
        description='per frame: ["left", "right"] or {"left": …, "right": …, "repeat": k}; '
        "tokens 0-5, left, right, pic, ok or null"
    )
    consecutive: int | None = Field(default=None, ge=1, description="frames per transition (default 10)")
    fps: float | None = Field(default=None, gt=0, description="gives the instructions start_s / end_s")
    menu: bool = True


class DecodePublic(BaseModel):
    consecutive: int
    frames: int
    instructions: list[dict[str, Any]]


class RecognizePublic(BaseModel):
    model: str
    width: int
    height: int
    left: dict[str, Any] | None
    right: dict[str, Any] | None
    hands: list[dict[str, Any]]


@router.post(
    "/decode",
    summary="Decode a gesture-token sequence into instructions",
    response_model=DecodePublic,
    dependencies=[WriteGuard],
)
async def decode(body: DecodeRequest, heavy: HeavyDep) -> DecodePublic:
    from app.systems.gestures.instructions import InstructionSetError
    from app.systems.gestures.service import TokenInputError, decode_pairs, parse_token_frames

    def work():
        try:
            pairs, times = parse_token_frames({"frames": body.frames, "fps": body.fps})
            return DecodePublic(**decode_pairs(pairs, times, body.consecutive, menu=body.menu))
        except (TokenInputError, InstructionSetError) as exc:
            raise ParamError(str(exc)) from None

    return await heavy.run(work)


@router.post(
    "/recognize",
    summary="Gesture tokens of the hands in one uploaded image (multipart `file`)",
    response_model=RecognizePublic,
    dependencies=[WriteGuard],
    openapi_extra=multipart_body({"file": "the image"}, {"params": "JSON model parameters"}),
)
async def recognize(
    request: Request,
    svc: ServicesDep,
    heavy: HeavyDep,
    model: Literal["robochatgest", "robochatgest-classical"] = Query("robochatgest"),
    params: str | None = Query(None, description='JSON object of model parameters, e.g. {"pairing": "diver"}'),
) -> RecognizePublic:
    from app.systems.gestures.landmarks import MediapipeMissing

    p = _params(params)
    try:
        predictor = svc.registry.get(model)  # before reading the body
    except MediapipeMissing as exc:
        raise HTTPException(503, str(exc)) from None
    data, _, fields = await read_file_field(request, "file", svc.settings.max_upload_bytes)
    if "params" in fields and not params:
        p = _params(fields["params"])

    def work():
        image = decode_for_detection(data, "hand detection")
        return image.shape, predictor.predict(image, **p)["tokens"]

    shape, out = await heavy.run(work)
    return RecognizePublic(model=model, width=shape[1], height=shape[0], **out)


def _params(raw: str | None) -> dict:
    from app.api.routes.infer import parse_params

    return parse_params(raw)
