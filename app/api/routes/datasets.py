"""Annotation datasets, items and versioned masks (`/v1/datasets`, `/v1/items`, `/v1/annotators`).

Saves use optimistic concurrency: `GET /v1/items/{id}/annotations` returns `ETag: "v<n>"`;
`PUT` must send `If-Match` with it (`*` forces). A stale base gets 409 problem+json whose
`current_version` / `current_url` (and `Location`) point at the winner's mask.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field
from starlette.background import BackgroundTask

from app.api.deps import ServicesDep, WriteGuard
from app.api.heavy import HeavyDep
from app.api.openapi_bodies import multipart_body, raw_body
from app.api.problems import problem
from app.api.upload import MultipartFile
from app.media.images import check_pixels
from app.media.sniff import image_size

router = APIRouter(tags=["annotation"])

Format = Literal["suim", "ufo120", "coco", "png", "manifest"]


# -- schemas -----------------------------------------------------------------------------------
class DatasetCreate(BaseModel):
    name: str = Field(min_length=1, max_length=255)
    task: Literal["saliency", "saliency-soft", "suim", "suim5"] = "suim"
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
    model: str | None = Field(None, description="default: the dataset task's model (SUIM → segmentation, "
                                                "saliency → saliency; see /v1/datasets/tasks `prelabel_defaults`)")
    threshold: float = Field(0.5, ge=0.0, le=1.0)
    class_value: int | None = Field(None, ge=0, le=255)


class PrelabelAccept(PrelabelRequest):
    classes: list[Annotated[int, Field(ge=0, le=255)]] | None = Field(None, max_length=256, description="accept only the proposal's pixels of these label values "
                                                        "(default: the whole proposal)")
    region: tuple[int, int, int, int] | None = Field(None, description="accept only inside this x, y, w, h box")
    only_unlabelled: bool = Field(False, description="write only where the mask is background (0)")


class PropagateRequest(BaseModel):
    to_item: str | None = None
    save: bool = False


class InterpolateRequest(BaseModel):
    from_item: str
    to_item: str


# -- helpers -----------------------------------------------------------------------------------
def _ann(svc):
    ann = getattr(svc, "annotations", None)
    if ann is None:
        from app.annotation.service import AnnotationService

        ann = AnnotationService(svc.db, svc.settings.data_dir, svc.registry, svc.media)
        svc.annotations = ann
    return ann


@contextmanager
def _errors():
    from app.annotation.interop import ArchiveTooLarge
    from app.annotation.masks import MaskError
    from app.annotation.service import NotFound
    from app.media import MediaError

    try:
        yield
    except NotFound as exc:
        raise HTTPException(404, str(exc)) from None
    except FileNotFoundError as exc:
        name = Path(str(exc.filename)).name if exc.filename else str(exc)
        raise HTTPException(422, f"not found: {name}") from None
    except ArchiveTooLarge as exc:
        raise HTTPException(413, str(exc)) from None
    except MediaError as exc:
        raise HTTPException(exc.status, str(exc)) from None
    except (MaskError, ValueError) as exc:
        raise HTTPException(422, str(exc)) from None


def _annotator(request: Request, ann):
    """The annotator of the `X-Annotator-Token` header (None when absent; 401 when unknown)."""
    token = request.headers.get("x-annotator-token") or request.query_params.get("token")
    if not token:
        return None
    row = ann.annotator_for(token)
    if row is None:
        raise HTTPException(401, "unknown annotator token")
    return row


def _author(request: Request, ann) -> str:
    row = _annotator(request, ann)
    return row.name if row is not None else "anonymous"


def _iso(t):
    from app.annotation.service import iso

    return iso(t)


def _public_source(source):
    """The dataset's `source` without server paths (a folder or extracted upload shows its name only)."""
    if not isinstance(source, dict):
        return source
    return {k: Path(v).name if k in ("path", "folder") and isinstance(v, str) else v for k, v in source.items()}


def _dataset_out(ds, stats: dict | None = None) -> dict:
    out = {"id": ds.id, "name": ds.name, "task": ds.task, "classes": ds.classes, "source": _public_source(ds.source),
           "created_at": _iso(ds.created_at)}
    if stats is not None:
        out["stats"] = stats
    return out


def _item_out(it) -> dict:
    return {"id": it.id, "dataset_id": it.dataset_id, "seq": it.seq, "name": it.name, "width": it.width,
            "height": it.height, "media_id": it.media_id, "frame_index": it.frame_index, "state": it.state,
            "assignee": it.assignee, "version": it.head_version, "updated_at": _iso(it.updated_at)}


def _version_out(v) -> dict:
    return {"number": v.number, "parent": v.parent, "author": v.author, "tool": v.tool, "sha256": v.sha256,
            "labelled_px": v.labelled_px, "created_at": _iso(v.created_at),
            "url": f"/v1/items/{v.item_id}/annotations/{v.number}"}


def _etag(n: int) -> str:
    return f'"v{n}"'


def _parse_if_match(value: str | None, head: int) -> int:
    if not value:
        raise HTTPException(428, 'If-Match is required: send the ETag of the version you edited ("v0" for none)')
    v = value.split(",")[0].strip()
    if v == "*":
        return head
    v = v.removeprefix("W/").strip('"').lstrip("v")
    if not v.isdigit():
        raise HTTPException(422, f"If-Match {value!r} is not a version ETag")
    return int(v)


def _conflict(exc, url: str) -> Response:
    resp = problem(409, str(exc), current_version=exc.current, current_author=exc.author, current_url=url,
                   your_base=exc.expected)
    resp.headers["ETag"] = _etag(exc.current)
    resp.headers["Location"] = url
    return resp


def _png(data: bytes, headers: dict | None = None) -> Response:
    return Response(data, media_type="image/png", headers={"Cache-Control": "no-store", **(headers or {})})


# -- annotators --------------------------------------------------------------------------------
@router.post("/v1/annotators", status_code=201, dependencies=[WriteGuard],
             summary="Create an annotator (or re-key one); the token is returned once")
def create_annotator(body: AnnotatorCreate, svc: ServicesDep):
    token = _ann(svc).add_annotator(body.name, body.role)
    return {"name": body.name, "role": body.role, "token": token}


@router.get("/v1/annotators", summary="Annotators (names and roles)")
def list_annotators(svc: ServicesDep):
    rows = _ann(svc).annotators()
    return {"data": [{"name": r.name, "role": r.role} for r in rows], "count": len(rows)}


@router.get("/v1/annotators/me", summary="Who the X-Annotator-Token header belongs to")
def whoami(request: Request, svc: ServicesDep):
    return {"name": _author(request, _ann(svc))}


# -- datasets ----------------------------------------------------------------------------------
@router.get("/v1/datasets", summary="Annotation datasets with per-state item counts")
def list_datasets(svc: ServicesDep):
    ann = _ann(svc)
    data = [_dataset_out(d, ann.stats(d.id)) for d in ann.datasets()]
    return {"data": data, "count": len(data)}


@router.get("/v1/datasets/tasks", summary="Annotation tasks, their legends, image views and pre-label models")
def tasks(svc: ServicesDep):
    from app.annotation.assist import prelabel_defaults, prelabel_models, views
    from app.annotation.labels import TASKS, task_classes

    return {"tasks": [{"id": t, "description": d, "classes": task_classes(t)} for t, d in TASKS.items()],
            "views": views(_ann(svc)), "prelabel_models": prelabel_models(_ann(svc)),
            "prelabel_defaults": prelabel_defaults(_ann(svc))}


@router.post("/v1/datasets", status_code=201, dependencies=[WriteGuard],
             summary="Create a dataset: empty, from the frames of a media, or as a copy of a dataset")
def create_dataset(body: DatasetCreate, svc: ServicesDep):
    from app.annotation import interop

    ann = _ann(svc)
    with _errors():
        if body.media_id:
            try:
                ds_id = interop.dataset_from_media(ann, body.media_id, body.name, body.task, start=body.start,
                                                   stop=body.stop, step=body.step, max_frames=body.max_frames)
            except KeyError as exc:
                raise HTTPException(404, str(exc).strip("'")) from None
        elif body.source_dataset:
            ds_id = interop.dataset_from_dataset(ann, body.source_dataset, body.name, body.task)
        else:
            ds_id = ann.create_dataset(body.name, body.task).id
        return _dataset_out(ann.dataset(ds_id), ann.stats(ds_id))


@router.post("/v1/datasets/import", status_code=201, dependencies=[WriteGuard],
             summary="Import a zip (multipart `file`; fields `format`, `name`, optional `task`)",
             openapi_extra=multipart_body({"file": "zip of the dataset"},
                                          {"format": "suim | ufo120 | coco | png | manifest", "name": "dataset name",
                                           "task": "annotation task (optional)"}))
async def import_dataset(request: Request, svc: ServicesDep, heavy: HeavyDep):
    from app.annotation import interop

    ann = _ann(svc)
    mp = MultipartFile(request, "file", svc.settings.max_upload_bytes)
    tmp = Path(tempfile.mkdtemp(dir=svc.settings.data_dir / "tmp", prefix="ann-import-"))
    try:
        with open(tmp / "upload.zip", "wb") as fh:
            async for chunk in mp.chunks():
                fh.write(chunk)
        fmt, name, task = mp.fields.get("format", ""), mp.fields.get("name", ""), mp.fields.get("task") or None
        if fmt not in interop.FORMATS:
            raise HTTPException(422, f"format must be one of {list(interop.FORMATS)}")
        st = svc.settings

        def work():
            try:
                top = interop.extract_zip(tmp / "upload.zip", tmp / "x", st.max_zip_members, st.max_zip_extract_bytes,
                                          st.max_zip_ratio)
            except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError) as exc:
                raise HTTPException(415, f"upload is not a readable zip archive: {exc}") from None
            kids = [p for p in top.iterdir() if not p.name.startswith(("__MACOSX", "."))]
            if len(kids) == 1 and kids[0].is_dir():
                top = kids[0]
            return interop.import_dataset(ann, top, fmt, name or "imported", task)

        with _errors():
            ds_id = await heavy.run(work)
        return _dataset_out(ann.dataset(ds_id), ann.stats(ds_id))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@router.get("/v1/datasets/{dataset_id}", summary="One dataset with its stats")
def get_dataset(dataset_id: str, svc: ServicesDep):
    ann = _ann(svc)
    with _errors():
        return _dataset_out(ann.dataset(dataset_id), ann.stats(dataset_id))


@router.delete("/v1/datasets/{dataset_id}", status_code=204, dependencies=[WriteGuard], summary="Delete a dataset")
def delete_dataset(dataset_id: str, svc: ServicesDep):
    with _errors():
        _ann(svc).delete_dataset(dataset_id)
    return Response(status_code=204)


@router.get("/v1/datasets/{dataset_id}/items", summary="Items of a dataset in sequence order")
def list_items(dataset_id: str, svc: ServicesDep, state: str | None = None):
    with _errors():
        rows = _ann(svc).items(dataset_id, state)
    return {"data": [_item_out(r) for r in rows], "count": len(rows)}


@router.post("/v1/datasets/{dataset_id}/items", status_code=201, dependencies=[WriteGuard],
             summary="Add one image (multipart `file`)", openapi_extra=multipart_body({"file": "the image"}))
async def add_item(dataset_id: str, request: Request, svc: ServicesDep, heavy: HeavyDep):
    from app.store.files import safe_filename

    ann = _ann(svc)
    mp = MultipartFile(request, "file", svc.settings.max_upload_bytes)
    tmp = Path(tempfile.mkdtemp(dir=svc.settings.data_dir / "tmp", prefix="ann-item-"))
    try:
        with open(tmp / "upload", "wb") as fh:
            async for chunk in mp.chunks():
                fh.write(chunk)
        name = safe_filename(mp.filename, "image.png")
        (tmp / "upload").rename(tmp / name)

        def work():
            from app.annotation.interop import check_image_file

            check_image_file(tmp / name)
            return ann.add_item(dataset_id, tmp / name, Path(name).stem)

        with _errors():
            row = await heavy.run(work)
        return _item_out(row)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@router.get("/v1/datasets/{dataset_id}/export", summary="Export as a zip: format suim | ufo120 | coco | png | manifest",
            responses={200: {"content": {"application/zip": {}}}})
def export_dataset(dataset_id: str, svc: ServicesDep, format: Format = Query("png")):  # noqa: A002
    from app.annotation import interop

    ann = _ann(svc)
    with _errors():
        ds = ann.dataset(dataset_id)
        tmp = Path(tempfile.mkdtemp(dir=svc.settings.data_dir / "tmp", prefix="ann-export-"))
        try:
            out = interop.export_dataset(ann, dataset_id, format, tmp / "out")
            zpath = tmp / "export.zip"
            with zipfile.ZipFile(zpath, "w", zipfile.ZIP_DEFLATED) as zf:
                for p in sorted(out.rglob("*")):
                    if p.is_file():
                        zf.write(p, p.relative_to(out).as_posix())
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return FileResponse(zpath, media_type="application/zip", filename=f"{ds.name}-{format}.zip",
                        background=BackgroundTask(shutil.rmtree, tmp, ignore_errors=True))


@router.get("/v1/datasets/{dataset_id}/agreement",
            summary="Annotator agreement (?a=&b=) or model vs annotations (?model=)")
def agreement(dataset_id: str, svc: ServicesDep, a: str | None = None, b: str | None = None,
              model: str | None = None, threshold: float = Query(0.5, ge=0, le=1)):
    from app.annotation import agreement as agr

    with _errors():
        if model:
            return agr.model_vs_annotations(_ann(svc), dataset_id, model, threshold)
        if a and b:
            return agr.annotator_agreement(_ann(svc), dataset_id, a, b)
    raise HTTPException(422, "give either ?a=&b= (annotators) or ?model=")


@router.post("/v1/datasets/{dataset_id}/interpolate", dependencies=[WriteGuard],
             summary="Interpolate masks between two keyframes (saved as new versions)")
def interpolate(dataset_id: str, body: InterpolateRequest, request: Request, svc: ServicesDep):
    from app.annotation.assist import interpolate as interp
    from app.annotation.service import Conflict

    ann = _ann(svc)
    with _errors():
        for i in (body.from_item, body.to_item):
            if ann.item(i).dataset_id != dataset_id:
                raise HTTPException(422, f"item {i} is not in dataset {dataset_id}")
        try:
            ids = interp(ann, body.from_item, body.to_item, author=_author(request, ann))
        except Conflict as exc:
            raise HTTPException(409, str(exc)) from None
    return {"written": ids, "count": len(ids)}


# -- items -------------------------------------------------------------------------------------
@router.get("/v1/items/{item_id}", summary="An item with its dataset legend, neighbours and comments")
def get_item(item_id: str, svc: ServicesDep):
    ann = _ann(svc)
    with _errors():
        it = ann.item(item_id)
        ds = ann.dataset(it.dataset_id)
        prev, nxt = ann.neighbour(item_id, -1), ann.neighbour(item_id, +1)
        comments = [{"author": c.author, "text": c.text, "created_at": _iso(c.created_at)} for c in ann.comments(item_id)]
    return {**_item_out(it), "task": ds.task, "classes": ds.classes, "dataset_name": ds.name,
            "prev": prev.id if prev else None, "next": nxt.id if nxt else None, "comments": comments}


@router.patch("/v1/items/{item_id}", dependencies=[WriteGuard],
              summary="Set state (todo … rejected) / assignee; reviewed / rejected need a reviewer token when a token is sent")
def patch_item(item_id: str, body: ItemUpdate, request: Request, svc: ServicesDep):
    who = _annotator(request, _ann(svc))
    if body.state in ("reviewed", "rejected") and who is not None and who.role != "reviewer":
        raise HTTPException(403, f"{who.name} is an annotator; only reviewers set {body.state!r}")
    with _errors():
        return _item_out(_ann(svc).update_item(item_id, state=body.state, assignee=body.assignee))


@router.post("/v1/items/{item_id}/comments", status_code=201, dependencies=[WriteGuard], summary="Comment on an item")
def add_comment(item_id: str, body: CommentCreate, request: Request, svc: ServicesDep):
    ann = _ann(svc)
    with _errors():
        c = ann.add_comment(item_id, _author(request, ann), body.text)
    return {"author": c.author, "text": c.text, "created_at": _iso(c.created_at)}


@router.get("/v1/items/{item_id}/image", summary="The item's image: raw or through an enhancement model (?view=)",
            responses={200: {"content": {"image/jpeg": {}, "image/png": {}}}})
async def item_image(item_id: str, svc: ServicesDep, heavy: HeavyDep, view: str = "raw"):
    from app.annotation.assist import view_image

    with _errors():
        data, mt = await heavy.run(view_image, _ann(svc), item_id, view)
    return Response(data, media_type=mt, headers={"Cache-Control": "private, max-age=3600"})


@router.get("/v1/items/{item_id}/annotations", summary="All versions of the item's mask (ETag = head)")
def list_versions(item_id: str, svc: ServicesDep, response: Response):
    ann = _ann(svc)
    with _errors():
        it = ann.item(item_id)
        vs = ann.versions(item_id)
    response.headers["ETag"] = _etag(it.head_version)
    return {"item_id": item_id, "head": it.head_version, "data": [_version_out(v) for v in vs], "count": len(vs)}


@router.get("/v1/items/{item_id}/annotations/{version}", summary="One version's mask as PNG (`head` = latest)",
            responses={200: {"content": {"image/png": {}}}})
def get_version(item_id: str, version: str, svc: ServicesDep):
    ann = _ann(svc)
    version = version.removesuffix(".png")
    if version != "head" and not version.isdigit():
        raise HTTPException(422, "version must be a number or 'head'")
    with _errors():
        data, n = ann.mask_png(item_id, None if version == "head" else int(version))
        v = ann.version(item_id, n) if n else None
    return _png(data, {"ETag": _etag(n), "X-Version": str(n), "X-Author": v.author if v else "",
                       "X-Tool": v.tool if v else ""})


@router.put("/v1/items/{item_id}/annotations", dependencies=[WriteGuard],
            summary="Save a new version (If-Match required). Body: image/png (full mask) or JSON "
                    "{png} | {rect, rle} | {rect, png} | {patches: [...]} deltas on the If-Match version",
            responses={409: {"description": "the item moved on; the body names the current version"}},
            openapi_extra=raw_body({"image/png": {"schema": {"type": "string", "format": "binary"}},
                                    "application/json": {"schema": {"type": "object"}}},
                                   "the full mask as PNG, or a JSON delta on the If-Match version"))
async def put_annotation(item_id: str, request: Request, svc: ServicesDep, heavy: HeavyDep,
                         tool: str = Query("", max_length=255)):
    from app.annotation.masks import decode_payload, decode_png
    from app.annotation.service import Conflict

    ann = _ann(svc)
    with _errors():
        it = await run_in_threadpool(ann.item, item_id)
    author = await run_in_threadpool(_author, request, ann)
    expected = _parse_if_match(request.headers.get("if-match"), it.head_version)
    body = await request.body()
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()

    def work():
        if expected != it.head_version:
            raise Conflict(item_id, expected, it.head_version, ann._author(item_id, it.head_version))
        if ctype == "image/png":
            size = image_size(body)
            if size is not None:
                check_pixels(*size, what="mask")
            mask = decode_png(body)
        elif ctype in ("application/json", ""):
            try:
                payload = json.loads(body or b"{}")
            except json.JSONDecodeError as exc:
                raise HTTPException(422, f"body is not JSON: {exc}") from None
            if not isinstance(payload, dict):
                raise HTTPException(422, "body must be a JSON object")
            full = "rect" not in payload and "patches" not in payload
            base = None if full else ann.mask(item_id, expected) if expected else None
            if base is None:
                import numpy as np

                base = np.zeros((it.height, it.width), np.uint8)
            mask = decode_payload(payload, base)
            t = payload.get("tool")
            if t and not tool:
                return ann.save_mask(item_id, mask, expected, author, str(t))
        else:
            raise HTTPException(415, "send image/png or application/json")
        return ann.save_mask(item_id, mask, expected, author, tool)

    try:
        with _errors():
            res = await heavy.run(work)
    except Conflict as exc:
        url = f"/v1/items/{item_id}/annotations/{exc.current}"
        return _conflict(exc, url)
    out = {"item": _item_out(res.item), "version": _version_out(res.version)}
    return Response(json.dumps(out), media_type="application/json", headers={"ETag": _etag(res.version.number)})


@router.get("/v1/items/{item_id}/superpixels",
            summary="SLIC superpixels as a PNG whose RGB holds the 24-bit label (R = low byte)",
            responses={200: {"content": {"image/png": {}}}})
async def item_superpixels(item_id: str, svc: ServicesDep, heavy: HeavyDep, n: int = Query(600, ge=16, le=20000),
                           compactness: float = Query(10.0, gt=0, le=100), view: str = "raw"):
    from app.annotation.assist import superpixels

    with _errors():
        return _png(await heavy.run(superpixels, _ann(svc), item_id, n, compactness, view))


@router.post("/v1/items/{item_id}/prelabel",
             summary="A model's proposal as a PNG mask: a proposal layer, never saved (accept it with .../accept)",
             responses={200: {"content": {"image/png": {}}}}, dependencies=[WriteGuard])
async def item_prelabel(item_id: str, body: PrelabelRequest, svc: ServicesDep, heavy: HeavyDep):
    from app.annotation.assist import default_prelabel_model, prelabel
    from app.annotation.masks import encode_png

    ann = _ann(svc)

    def work():
        model = body.model or default_prelabel_model(ann, ann.dataset(ann.item(item_id).dataset_id).task)
        m = prelabel(ann, item_id, model, body.threshold, body.class_value)
        values, counts = np.unique(m, return_counts=True)
        return model, encode_png(m), {int(v): int(c) for v, c in zip(values, counts)}

    with _errors():
        model, data, pixels = await heavy.run(work)
    return _png(data, {"X-Model": model or "", "X-Saved": "false", "X-Proposal-Pixels": json.dumps(pixels)})


@router.post("/v1/items/{item_id}/prelabel/accept", dependencies=[WriteGuard],
             summary="Accept a pre-label (all, or per class / region): exactly one new version (If-Match required)")
async def item_prelabel_accept(item_id: str, body: PrelabelAccept, request: Request, svc: ServicesDep,
                               heavy: HeavyDep):
    from app.annotation.assist import accept_prelabel
    from app.annotation.service import Conflict

    ann = _ann(svc)
    with _errors():
        expected = _parse_if_match(request.headers.get("if-match"), ann.item(item_id).head_version)
        try:
            res = await heavy.run(accept_prelabel, ann, item_id, expected, body.model, body.threshold,
                                  body.class_value, body.classes, body.region, body.only_unlabelled,
                                  _author(request, ann))
        except Conflict as exc:
            return _conflict(exc, f"/v1/items/{item_id}/annotations/{exc.current}")
    out = {"item": _item_out(res.item), "version": _version_out(res.version)}
    return Response(json.dumps(out), media_type="application/json", headers={"ETag": _etag(res.version.number)})


@router.post("/v1/items/{item_id}/propagate", dependencies=[WriteGuard],
             summary="Warp the head mask onto the next frame (Farneback flow); PNG, or saved with save=true")
async def item_propagate(item_id: str, body: PropagateRequest, request: Request, svc: ServicesDep, heavy: HeavyDep):
    from app.annotation.assist import propagate
    from app.annotation.masks import encode_png
    from app.annotation.service import Conflict

    ann = _ann(svc)

    def work():
        target, m = propagate(ann, item_id, body.to_item)
        if not body.save:
            return _png(encode_png(m), {"X-Target-Item": target})
        try:
            res = ann.save_mask(target, m, ann.item(target).head_version, _author(request, ann),
                                f"propagate:{item_id}")
        except Conflict as exc:
            raise HTTPException(409, str(exc)) from None
        return {"item": _item_out(res.item), "version": _version_out(res.version)}

    with _errors():
        return await heavy.run(work)
