"""Annotators (`/v1/annotators`): names, roles and the tokens saves are attributed to."""

from __future__ import annotations

from fastapi import Request

from app.api.deps import WriteGuard
from app.api.routes.annotation_common import AnnotationsDep, annotation_router, author
from app.api.schemas import AnnotatorCreate, AnnotatorList, AnnotatorPublic, AnnotatorTokenPublic, WhoAmIPublic

router = annotation_router()


@router.post(
    "/v1/annotators",
    status_code=201,
    dependencies=[WriteGuard],
    response_model=AnnotatorTokenPublic,
    summary="Create an annotator (or re-key one); the token is returned once",
)
def create_annotator(body: AnnotatorCreate, ann: AnnotationsDep) -> AnnotatorTokenPublic:
    token = ann.add_annotator(body.name, body.role)
    return AnnotatorTokenPublic(name=body.name, role=body.role, token=token)


@router.get("/v1/annotators", response_model=AnnotatorList, summary="Annotators (names and roles)")
def list_annotators(ann: AnnotationsDep) -> AnnotatorList:
    rows = ann.annotators()
    return AnnotatorList(data=[AnnotatorPublic(name=r.name, role=r.role) for r in rows], count=len(rows))


@router.get("/v1/annotators/me", response_model=WhoAmIPublic, summary="Who the X-Annotator-Token header belongs to")
def whoami(request: Request, ann: AnnotationsDep) -> WhoAmIPublic:
    return WhoAmIPublic(name=author(request, ann))
