"""Annotation datasets (`/v1/datasets`): create (empty, from a media, as a copy), zip import / export,
items, agreement and keyframe interpolation. Items themselves live in :mod:`app.api.routes.items`."""

from __future__ import annotations

import shutil

from fastapi import HTTPException, Query, Request, Response
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from app.annotation import agreement as agr
from app.annotation import interop, transfer
from app.annotation.assist import interpolate as interpolate_keyframes
from app.annotation.assist import prelabel_defaults, prelabel_models, views
from app.annotation.labels import TASKS, task_classes
from app.api.deps import ServicesDep, WriteGuard
from app.api.heavy import HeavyDep
from app.api.openapi_bodies import multipart_body
from app.api.routes.annotation_common import AnnotationsDep, annotation_router, author, spooled_upload
from app.api.schemas import (
    AgreementPublic,
    DatasetCreate,
    DatasetList,
    DatasetPublic,
    ExportFormat,
    InterpolatePublic,
    InterpolateRequest,
    ItemList,
    ItemPublic,
    TasksPublic,
)
from app.store.files import safe_filename

router = annotation_router()


def _public(ann, dataset_id: str) -> DatasetPublic:
    return DatasetPublic.from_row(ann.dataset(dataset_id), ann.stats(dataset_id))


@router.get("/v1/datasets", response_model=DatasetList, summary="Annotation datasets with per-state item counts")
def list_datasets(ann: AnnotationsDep) -> DatasetList:
    data = [DatasetPublic.from_row(d, ann.stats(d.id)) for d in ann.datasets()]
    return DatasetList(data=data, count=len(data))


@router.get(
    "/v1/datasets/tasks",
    response_model=TasksPublic,
    response_model_exclude_unset=True,
    summary="Annotation tasks, their legends, image views and pre-label models",
)
def tasks(ann: AnnotationsDep) -> TasksPublic:
    return TasksPublic.model_validate(
        {
            "tasks": [{"id": t, "description": d, "classes": task_classes(t)} for t, d in TASKS.items()],
            "views": views(ann),
            "prelabel_models": prelabel_models(ann),
            "prelabel_defaults": prelabel_defaults(ann),
        }
    )


@router.post(
    "/v1/datasets",
    status_code=201,
    dependencies=[WriteGuard],
    response_model=DatasetPublic,
    summary="Create a dataset: empty, from the frames of a media, or as a copy of a dataset",
)
def create_dataset(body: DatasetCreate, ann: AnnotationsDep) -> DatasetPublic:
    if body.media_id:
        ds_id = interop.dataset_from_media(
            ann,
            body.media_id,
            body.name,
            body.task,
            start=body.start,
            stop=body.stop,
            step=body.step,
            max_frames=body.max_frames,
        )
    elif body.source_dataset:
        ds_id = interop.dataset_from_dataset(ann, body.source_dataset, body.name, body.task)
    else:
        ds_id = ann.create_dataset(body.name, body.task).id
    return _public(ann, ds_id)


@router.post(
    "/v1/datasets/import",
    status_code=201,
    dependencies=[WriteGuard],
    response_model=DatasetPublic,
    summary="Import a zip (multipart `file`; fields `format`, `name`, optional `task`)",
    openapi_extra=multipart_body(
        {"file": "zip of the dataset"},
        {
            "format": "suim | ufo120 | coco | png | manifest",
            "name": "dataset name",
            "task": "annotation task (optional)",
        },
    ),
)
async def import_dataset(request: Request, svc: ServicesDep, ann: AnnotationsDep, heavy: HeavyDep) -> DatasetPublic:
    st = svc.settings
    async with spooled_upload(request, svc, "ann-import-") as (mp, path):
        fmt = transfer.check_format(mp.fields.get("format", ""))
        ds_id = await heavy.run(
            transfer.import_zip,
            ann,
            path,
            fmt,
            mp.fields.get("name", ""),
            mp.fields.get("task") or None,
            max_members=st.max_zip_members,
            max_bytes=st.max_zip_extract_bytes,
            max_ratio=st.max_zip_ratio,
        )
        return _public(ann, ds_id)


@router.get("/v1/datasets/{dataset_id}", response_model=DatasetPublic, summary="One dataset with its stats")
def get_dataset(dataset_id: str, ann: AnnotationsDep) -> DatasetPublic:
    return _public(ann, dataset_id)


@router.delete("/v1/datasets/{dataset_id}", status_code=204, dependencies=[WriteGuard], summary="Delete a dataset")
def delete_dataset(dataset_id: str, ann: AnnotationsDep):
    ann.delete_dataset(dataset_id)
    return Response(status_code=204)


@router.get("/v1/datasets/{dataset_id}/items", response_model=ItemList, summary="Items of a dataset in sequence order")
def list_items(dataset_id: str, ann: AnnotationsDep, state: str | None = None) -> ItemList:
    rows = ann.items(dataset_id, state)
    return ItemList(data=[ItemPublic.from_row(r) for r in rows], count=len(rows))


@router.post(
    "/v1/datasets/{dataset_id}/items",
    status_code=201,
    dependencies=[WriteGuard],
    response_model=ItemPublic,
    summary="Add one image (multipart `file`)",
    openapi_extra=multipart_body({"file": "the image"}),
)
async def add_item(
    dataset_id: str, request: Request, svc: ServicesDep, ann: AnnotationsDep, heavy: HeavyDep
) -> ItemPublic:
    async with spooled_upload(request, svc, "ann-item-") as (mp, path):
        named = path.rename(path.with_name(safe_filename(mp.filename, "image.png")))
        return ItemPublic.from_row(await heavy.run(transfer.add_image_item, ann, dataset_id, named))


@router.get(
    "/v1/datasets/{dataset_id}/export",
    response_class=Response,
    summary="Export as a zip: format suim | ufo120 | coco | png | manifest",
    responses={200: {"content": {"application/zip": {}}}},
)
def export_dataset(
    dataset_id: str, svc: ServicesDep, ann: AnnotationsDep, format: ExportFormat = Query("png")
):  # `format`: the query parameter's public name
    z = transfer.export_zip(ann, dataset_id, format, svc.settings.data_dir / "tmp")
    return FileResponse(
        z.path,
        media_type="application/zip",
        filename=z.filename,
        background=BackgroundTask(shutil.rmtree, z.folder, ignore_errors=True),
    )


@router.get(
    "/v1/datasets/{dataset_id}/agreement",
    response_model=AgreementPublic,
    response_model_exclude_unset=True,
    summary="Annotator agreement (?a=&b=) or model vs annotations (?model=)",
)
def agreement(
    dataset_id: str,
    ann: AnnotationsDep,
    a: str | None = None,
    b: str | None = None,
    model: str | None = None,
    threshold: float = Query(0.5, ge=0, le=1),
) -> AgreementPublic:
    if model:
        return AgreementPublic.model_validate(agr.model_vs_annotations(ann, dataset_id, model, threshold))
    if a and b:
        return AgreementPublic.model_validate(agr.annotator_agreement(ann, dataset_id, a, b))
    raise HTTPException(422, "give either ?a=&b= (annotators) or ?model=")


@router.post(
    "/v1/datasets/{dataset_id}/interpolate",
    dependencies=[WriteGuard],
    response_model=InterpolatePublic,
    summary="Interpolate masks between two keyframes (saved as new versions)",
)
def interpolate(dataset_id: str, body: InterpolateRequest, request: Request, ann: AnnotationsDep) -> InterpolatePublic:
    for i in (body.from_item, body.to_item):
        if ann.item(i).dataset_id != dataset_id:
            raise HTTPException(422, f"item {i} is not in dataset {dataset_id}")
    ids = interpolate_keyframes(ann, body.from_item, body.to_item, author=author(request, ann))
    return InterpolatePublic(written=ids, count=len(ids))
