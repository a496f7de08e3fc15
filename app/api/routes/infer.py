from __future__ import annotations

import base64
import json
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request, Response

from app.api.deps import ServicesDep, WriteGuard
from app.api.heavy import HeavyDep
from app.api.openapi_bodies import multipart_body
from app.api.schemas import InferResult
from app.api.upload import read_file_field
from app.frames import Frame
from app.inference.base import ParamError
from app.media import decode_image
from app.pipeline.outputs import encode, split_outputs

router = APIRouter(prefix="/v1", tags=["inference"])


def parse_roi(roi: str | None, width: int, height: int) -> tuple[int, int, int, int] | None:
    """`"x,y,w,h"` in input pixels → a box clipped to the image; 422 when empty or malformed."""
    if not roi:
        return None
    try:
        x, y, w, h = (int(round(float(v))) for v in roi.split(","))
    except ValueError:
        raise ParamError(f"roi must be 'x,y,w,h' integers, got {roi!r}") from None
    x0, y0 = max(0, x), max(0, y)
    x1, y1 = min(width, x + w), min(height, y + h)
    if w <= 0 or h <= 0 or x1 <= x0 or y1 <= y0:
        raise ParamError(f"roi {roi!r} is empty or outside the {width}x{height} image")
    return x0, y0, x1 - x0, y1 - y0


def parse_params(raw: str | None, what: str = "params") -> dict:
    """A JSON object from a query/form string (empty → {}); anything else is a 422 naming `what`."""
    if not raw:
        return {}
    try:
        params = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise ParamError(f"{what} must be a JSON object: {exc}") from None
    if not isinstance(params, dict):
        raise ParamError(f"{what} must be a JSON object")
    return params


@router.post(
    "/infer/{model_or_pipeline}",
    summary="Run a model or pipeline on one uploaded image (multipart field `file`)",
    response_model=InferResult,
    dependencies=[WriteGuard],
    responses={200: {"content": {"image/png": {}, "image/jpeg": {}}}},
    openapi_extra=multipart_body(
        {"file": "the image (JPEG, PNG, BMP, TIFF or WebP)"},
        {"params": "JSON object of parameters (when not in the query)", "roi": "x,y,w,h (when not in the query)"},
    ),
)
async def infer(
    model_or_pipeline: str,
    request: Request,
    svc: ServicesDep,
    heavy: HeavyDep,
    output: str | None = Query(None, description="return only this image output"),
    format: Literal["png", "jpeg", "json"] = Query("json", description="png/jpeg with `output`"),
    params: str | None = Query(None, description='JSON object of parameters, e.g. {"clip_limit": 3}'),
    roi: str | None = Query(None, description="x,y,w,h: run on this region of the image only"),
    images: bool = Query(True, description="include image outputs as base64 PNG in the JSON"),
):
    run = svc.pipelines.build(model_or_pipeline, parse_params(params))  # 404/422 before reading the body
    data, filename, fields = await read_file_field(request, "file", svc.settings.max_upload_bytes)
    if "params" in fields and not params:
        run = svc.pipelines.build(model_or_pipeline, parse_params(fields["params"]))
    if output is None and format != "json":
        raise HTTPException(422, "format=png/jpeg needs ?output=<image output name>")
    return await heavy.run(
        _infer, run, data, filename, roi or fields.get("roi"), model_or_pipeline, output, format, images
    )


def _infer(
    run, data: bytes, filename: str | None, roi: str | None, model: str, output: str | None, format: str, images: bool
):  # `format`: the query parameter's public name
    """Decode → (crop) → run → encode; on a heavy worker."""
    image = decode_image(data)
    box = parse_roi(roi, image.shape[1], image.shape[0])
    if box:
        x, y, w, h = box
        image = image[y : y + h, x : x + w].copy()
    res = run.process(Frame(image, source_id=filename or "upload"))
    imgs, json_out = split_outputs(res.outputs, res.specs)
    if output is not None:
        if output not in res.outputs:
            raise ParamError(f"no output {output!r}; outputs: {sorted(res.outputs)}")
        if format == "json":
            format = "png" if output in imgs else "json"
        if format in ("png", "jpeg"):
            if output not in imgs:
                raise ParamError(f"output {output!r} is not an image; use format=json")
            body = encode(imgs[output], res.specs[output].kind, format)
            return Response(
                body,
                media_type=f"image/{format}",
                headers={
                    "X-Timings-Ms": json.dumps({k: round(v, 2) for k, v in res.timings_ms.items()}),
                    "X-Roi": ",".join(map(str, box)) if box else "",
                },
            )
        return {output: json_out[output]}
    encoded = {}
    if images:
        for name, img in imgs.items():
            encoded[name] = "data:image/png;base64," + base64.b64encode(encode(img, res.specs[name].kind)).decode()
    if box:
        json_out["roi"] = list(box)
    return InferResult(
        model=model,
        width=image.shape[1],
        height=image.shape[0],
        outputs=json_out,
        images=encoded,
        timings_ms=res.timings_ms,
        total_ms=res.total_ms,
    )
