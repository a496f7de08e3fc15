from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import ServicesDep
from app.api.schemas import ModelCardPublic, PipelinePublic
from app.inference.card import Task

router = APIRouter(prefix="/v1", tags=["models"])


def _card(svc, card) -> dict:
    """The card + `loaded`, `runtime` (null until loaded) and `precision` {card, served, same}."""
    from app.inference.served import card_out

    return card_out(svc.registry, card)


@router.get(
    "/models", response_model=list[ModelCardPublic], summary="Cards of every registered model (learned and classical)"
)
def list_models(svc: ServicesDep, task: Task | None = None) -> list[dict]:
    """`?task=saliency` (or segment, quality, …) keeps that task's models; an unknown task is a 422."""
    return [_card(svc, c) for c in svc.registry.cards(task)]


@router.get("/models/{model_id}", response_model=ModelCardPublic, summary="One model card")
def get_model(model_id: str, svc: ServicesDep) -> dict:
    return _card(svc, svc.registry.card(model_id))


@router.get(
    "/pipelines",
    response_model=list[PipelinePublic],
    summary="Named pipelines (every model id is also a one-stage pipeline)",
)
def list_pipelines(svc: ServicesDep) -> list[PipelinePublic]:
    return [
        PipelinePublic(id=p.id, name=p.name, description=p.description, stages=[s.model_dump() for s in p.stages])
        for p in svc.pipelines.specs()
    ]


@router.get(
    "/pipelines/{pipeline_id}",
    response_model=PipelinePublic,
    summary="One pipeline (or a model as a one-stage pipeline)",
)
def get_pipeline(pipeline_id: str, svc: ServicesDep) -> PipelinePublic:
    p = svc.pipelines.spec(pipeline_id)
    return PipelinePublic(id=p.id, name=p.name, description=p.description, stages=[s.model_dump() for s in p.stages])
