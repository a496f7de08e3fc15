"""`POST /v1/metrics/{name}`: image-quality, saliency and segmentation metrics on uploaded images.

Full-reference metrics take multipart files `pred` and `ref` (saliency: `pred` and `gt`);
no-reference ones (UIQM family) take `file`.
"""

from __future__ import annotations

import importlib

from fastapi import APIRouter, HTTPException, Request

from app.api.deps import ServicesDep, WriteGuard
from app.api.heavy import HeavyDep
from app.api.openapi_bodies import multipart_body
from app.api.schemas import MetricFieldsPublic, MetricResult
from app.api.upload import read_form
from app.media import decode_image

router = APIRouter(prefix="/v1/metrics", tags=["metrics"])


def _gray(img):
    return (
        img[..., 0]
        if img.ndim == 3 and (img[..., 0] == img[..., 1]).all()
        else (img.mean(axis=2).round().astype("uint8"))
    )


def _full_ref(name):
    iq = importlib.import_module("app.metrics.image_quality")

    def f(pred, ref):
        if name == "paired":
            return iq.paired_quality(pred, ref)
        if pred.shape != ref.shape:
            raise HTTPException(422, f"pred {pred.shape} and ref {ref.shape} differ in size")
        return {name: getattr(iq, name)(pred, ref)}

    return f


def _no_ref(name):
    uq = importlib.import_module("app.metrics.uiqm")

    def f(img):
        if name == "uiqm":
            return uq.uiqm(img)
        return {name: getattr(uq, name)(img)}

    return f


def _saliency(pred, gt):
    sal = importlib.import_module("app.metrics.saliency")

    p, g = _gray(pred), _gray(gt)
    if p.shape != g.shape:
        raise HTTPException(422, f"pred {p.shape} and gt {g.shape} differ in size")
    fmax, thr = sal.fbeta_max(p, g, return_threshold=True)
    return {"fbeta_max": fmax, "threshold": thr, "s_measure": sal.s_measure(p, g), "mae": sal.mae(p, g)}


def _suim(pred, gt):
    seg = importlib.import_module("app.metrics.segmentation")

    if pred.shape != gt.shape:
        raise HTTPException(422, f"pred {pred.shape} and gt {gt.shape} differ in size")
    return seg.segmentation_scores(seg.rgb_to_suim(pred), seg.rgb_to_suim(gt), len(seg.SUIM_CLASSES))


METRICS = {
    "psnr": ("pred", "ref", _full_ref("psnr")),
    "ssim": ("pred", "ref", _full_ref("ssim")),
    "paired": ("pred", "ref", _full_ref("paired")),
    "uiqm": ("file", None, _no_ref("uiqm")),
    "uicm": ("file", None, _no_ref("uicm")),
    "uism": ("file", None, _no_ref("uism")),
    "uiconm": ("file", None, _no_ref("uiconm")),
    "saliency": ("pred", "gt", _saliency),
    "suim": ("pred", "gt", _suim),
}


@router.get("", response_model=MetricFieldsPublic, summary="Available metrics and the multipart fields each takes")
def list_metrics() -> MetricFieldsPublic:
    return MetricFieldsPublic({k: [f for f in v[:2] if f] for k, v in METRICS.items()})


@router.post(
    "/{name}",
    response_model=MetricResult,
    summary="Compute a metric on uploaded images",
    dependencies=[WriteGuard],
    openapi_extra=multipart_body(
        {
            "pred": "prediction / processed image (full-reference, saliency, suim)",
            "ref": "reference image (psnr, ssim, paired)",
            "gt": "ground-truth mask (saliency, suim)",
            "file": "the image (uiqm, uicm, uism, uiconm)",
        },
        required=(),
    ),
)
async def compute(name: str, request: Request, svc: ServicesDep, heavy: HeavyDep):
    if name not in METRICS:
        raise HTTPException(404, f"unknown metric {name!r}; available: {', '.join(METRICS)}")
    a, b, fn = METRICS[name]
    form = await read_form(
        request, svc.settings.max_upload_bytes, svc.settings.data_dir / "tmp", max_files=4, max_fields=8
    )
    try:
        blobs = []
        for field in (a, b):
            if field is None:
                continue
            up = form.get(field)
            if up is None or isinstance(up, str):
                raise HTTPException(422, f"metric {name!r} needs multipart file field {field!r}")
            blobs.append(await up.read())
    finally:
        await form.close()

    def work():
        from app.pipeline.outputs import jsonable

        return jsonable(fn(*[decode_image(x) for x in blobs]))

    return MetricResult(metric=name, values=await heavy.run(work))
