"""Annotation items (`/v1/items`): state, comments, images, versioned masks and model assistance.

Saves use optimistic concurrency: `GET /v1/items/{id}/annotations` returns `ETag: "v<n>"`;
`PUT` must send `If-Match` with it (`*` forces). A stale base gets 409 problem+json whose
`current_version` / `current_url` (and `Location`) point at the winner's mask.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from fastapi import HTTPException, Query, Request, Response
from fastapi.concurrency import run_in_threadpool

from app.annotation import transfer
from app.annotation.assist import accept_prelabel, default_prelabel_model, prelabel, propagate, superpixels, view_image
from app.annotation.masks import encode_png
from app.api.deps import WriteGuard
from app.api.heavy import HeavyDep
from app.api.openapi_bodies import raw_body
from app.api.routes.annotation_common import (
    AnnotationsDep,
    annotation_router,
    annotator,
    author,
    etag,
    parse_if_match,
    png_response,
)
from app.api.schemas import (
    CommentCreate,
    CommentPublic,
    ItemDetailPublic,
    ItemPublic,
    ItemUpdate,
    PrelabelAccept,
    PrelabelRequest,
    PropagateRequest,
    SavedPublic,
    VersionList,
    VersionPublic,
)

router = annotation_router()
PNG: dict[int | str, dict[str, Any]] = {200: {"content": {"image/png": {}}}}
CONFLICT: dict[int | str, dict[str, Any]] = {
    409: {"description": "the item moved on; the body names the current version"}
}


@router.get(
    "/v1/items/{item_id}",
    response_model=ItemDetailPublic,
    summary="An item with its dataset legend, neighbours and comments",
)
def get_item(item_id: str, ann: AnnotationsDep) -> ItemDetailPublic:
    it = ann.item(item_id)
    ds = ann.dataset(it.dataset_id)
    prev, nxt = ann.neighbour(item_id, -1), ann.neighbour(item_id, +1)
    comments = [CommentPublic.from_row(c) for c in ann.comments(item_id)]
    return ItemDetailPublic(
        **ItemPublic.row_fields(it),
        task=ds.task,
        classes=ds.classes,
        dataset_name=ds.name,
        prev=prev.id if prev else None,
        next=nxt.id if nxt else None,
        comments=comments,
    )


@router.patch(
    "/v1/items/{item_id}",
    dependencies=[WriteGuard],
    response_model=ItemPublic,
    summary="Set state (todo … rejected) / assignee; reviewed / rejected need a reviewer token when a token is sent",
)
def patch_item(item_id: str, body: ItemUpdate, request: Request, ann: AnnotationsDep) -> ItemPublic:
    who = annotator(request, ann)
    if body.state in ("reviewed", "rejected") and who is not None and who.role != "reviewer":
        raise HTTPException(403, f"{who.name} is an annotator; only reviewers set {body.state!r}")
    return ItemPublic.from_row(ann.update_item(item_id, state=body.state, assignee=body.assignee))


@router.post(
    "/v1/items/{item_id}/comments",
    status_code=201,
    dependencies=[WriteGuard],
    response_model=CommentPublic,
    summary="Comment on an item",
)
def add_comment(item_id: str, body: CommentCreate, request: Request, ann: AnnotationsDep) -> CommentPublic:
    return CommentPublic.from_row(ann.add_comment(item_id, author(request, ann), body.text))


@router.get(
    "/v1/items/{item_id}/image",
    response_class=Response,
    summary="The item's image: raw or through an enhancement model (?view=)",
    responses={200: {"content": {"image/jpeg": {}, "image/png": {}}}},
)
async def item_image(item_id: str, ann: AnnotationsDep, heavy: HeavyDep, view: str = "raw"):
    data, mt = await heavy.run(view_image, ann, item_id, view)
    return Response(data, media_type=mt, headers={"Cache-Control": "private, max-age=3600"})


@router.get(
    "/v1/items/{item_id}/annotations",
    response_model=VersionList,
    summary="All versions of the item's mask (ETag = head)",
)
def list_versions(item_id: str, ann: AnnotationsDep, response: Response) -> VersionList:
    it = ann.item(item_id)
    vs = ann.versions(item_id)
    response.headers["ETag"] = etag(it.head_version)
    return VersionList(
        item_id=item_id, head=it.head_version, data=[VersionPublic.from_row(v) for v in vs], count=len(vs)
    )


@router.get(
    "/v1/items/{item_id}/annotations/{version}",
    response_class=Response,
    responses=PNG,
    summary="One version's mask as PNG (`head` = latest)",
)
def get_version(item_id: str, version: str, ann: AnnotationsDep):
    version = version.removesuffix(".png")
    if version != "head" and not version.isdigit():
        raise HTTPException(422, "version must be a number or 'head'")
    data, n = ann.mask_png(item_id, None if version == "head" else int(version))
    v = ann.version(item_id, n) if n else None
    return png_response(
        data, {"ETag": etag(n), "X-Version": str(n), "X-Author": v.author if v else "", "X-Tool": v.tool if v else ""}
    )


@router.put(
    "/v1/items/{item_id}/annotations",
    dependencies=[WriteGuard],
    response_model=SavedPublic,
    summary="Save a new version (If-Match required). Body: image/png (full mask) or JSON "
    "{png} | {rect, rle} | {rect, png} | {patches: [...]} deltas on the If-Match version",
    responses=CONFLICT,
    openapi_extra=raw_body(
        {
            "image/png": {"schema": {"type": "string", "format": "binary"}},
            "application/json": {"schema": {"type": "object"}},
        },
        "the full mask as PNG, or a JSON delta on the If-Match version",
    ),
)
async def put_annotation(
    item_id: str,
    request: Request,
    response: Response,
    ann: AnnotationsDep,
    heavy: HeavyDep,
    tool: str = Query("", max_length=255),
) -> SavedPublic:
    it = await run_in_threadpool(ann.item, item_id)
    who = await run_in_threadpool(author, request, ann)
    expected = parse_if_match(request.headers.get("if-match"), it.head_version)
    body = await request.body()
    res = await heavy.run(
        transfer.save_body, ann, it, body, request.headers.get("content-type", ""), expected, who, tool
    )
    response.headers["ETag"] = etag(res.version.number)
    return SavedPublic.from_result(res)


@router.get(
    "/v1/items/{item_id}/superpixels",
    response_class=Response,
    responses=PNG,
    summary="SLIC superpixels as a PNG whose RGB holds the 24-bit label (R = low byte)",
)
async def item_superpixels(
    item_id: str,
    ann: AnnotationsDep,
    heavy: HeavyDep,
    n: int = Query(600, ge=16, le=20000),
    compactness: float = Query(10.0, gt=0, le=100),
    view: str = "raw",
):
    return png_response(await heavy.run(superpixels, ann, item_id, n, compactness, view))


@router.post(
    "/v1/items/{item_id}/prelabel",
    response_class=Response,
    responses=PNG,
    dependencies=[WriteGuard],
    summary="A model's proposal as a PNG mask: a proposal layer, never saved (accept it with .../accept)",
)
async def item_prelabel(item_id: str, body: PrelabelRequest, ann: AnnotationsDep, heavy: HeavyDep):
    def work():
        model = body.model or default_prelabel_model(ann, ann.dataset(ann.item(item_id).dataset_id).task)
        m = prelabel(ann, item_id, model, body.threshold, body.class_value)
        values, counts = np.unique(m, return_counts=True)
        return model, encode_png(m), {int(v): int(c) for v, c in zip(values, counts)}

    model, data, pixels = await heavy.run(work)
    return png_response(data, {"X-Model": model or "", "X-Saved": "false", "X-Proposal-Pixels": json.dumps(pixels)})


@router.post(
    "/v1/items/{item_id}/prelabel/accept",
    dependencies=[WriteGuard],
    response_model=SavedPublic,
    responses=CONFLICT,
    summary="Accept a pre-label (all, or per class / region): exactly one new version (If-Match required)",
)
async def item_prelabel_accept(
    item_id: str, body: PrelabelAccept, request: Request, response: Response, ann: AnnotationsDep, heavy: HeavyDep
) -> SavedPublic:
    expected = parse_if_match(request.headers.get("if-match"), ann.item(item_id).head_version)
    res = await heavy.run(
        accept_prelabel,
        ann,
        item_id,
        expected,
        body.model,
        body.threshold,
        body.class_value,
        body.classes,
        body.region,
        body.only_unlabelled,
        author(request, ann),
    )
    response.headers["ETag"] = etag(res.version.number)
    return SavedPublic.from_result(res)


@router.post(
    "/v1/items/{item_id}/propagate",
    dependencies=[WriteGuard],
    response_model=SavedPublic,
    responses={**PNG, **CONFLICT},
    summary="Warp the head mask onto the next frame (Farneback flow); PNG, or saved with save=true",
)
async def item_propagate(item_id: str, body: PropagateRequest, request: Request, ann: AnnotationsDep, heavy: HeavyDep):
    def work():
        target, m = propagate(ann, item_id, body.to_item)
        if not body.save:
            return png_response(encode_png(m), {"X-Target-Item": target})
        res = ann.save_mask(target, m, ann.item(target).head_version, author(request, ann), f"propagate:{item_id}")
        return SavedPublic.from_result(res)

    return await heavy.run(work)
