"""Task pipelines that run the best model of a task, chosen from the cards' measured validation
scores (``metrics.validation.score``, see :meth:`app.inference.registry.Registry.best`).

``suim`` → the best 8-class SUIM segmenter, ``saliency`` → the best saliency model, ``divers`` →
the best diver/robot detector. Nothing here names a model: a newly shipped model with a higher
validation score takes over the pipeline without a code change. When no card of the task carries a
validation score, the first registered model of the task with the output is used (and the spec's
description says so).
"""

from __future__ import annotations

from dataclasses import dataclass

from app.inference.registry import Registry
from app.pipeline.core import PipelineSpec, StageSpec


@dataclass(frozen=True)
class TaskPipeline:
    id: str
    name: str
    task: str
    output: str


TASK_PIPELINES: tuple[TaskPipeline, ...] = (
    TaskPipeline("suim", "SUIM semantic segmentation (best measured model)", "segment", "mask"),
    TaskPipeline("saliency", "Saliency (best measured model)", "saliency", "saliency"),
    TaskPipeline("divers", "Diver and robot detection (best measured model)", "detect", "boxes"),
)


def resolve(registry: Registry, tp: TaskPipeline) -> tuple[str, str] | None:
    """(model id, how it was chosen) for a task pipeline, or None when no model of the task exists."""
    card = registry.best(tp.task, tp.output)
    if card is not None:
        val = card.metrics["validation"]
        return (
            card.id,
            f"best validation {val.get('metric', 'score')} {float(val['score']):.4g} on {val.get('split', '?')}",
        )
    for c in registry.cards(tp.task):
        if tp.output in {o.name for o in c.outputs}:
            return c.id, "no card carries a validation score: first registered model of the task"
    return None


def task_pipeline_specs(registry: Registry) -> list[PipelineSpec]:
    """The task pipelines as one-stage specs, resolved against ``registry`` now."""
    out = []
    for tp in TASK_PIPELINES:
        got = resolve(registry, tp)
        if got is None:
            continue
        model_id, why = got
        out.append(
            PipelineSpec(
                id=tp.id,
                name=tp.name,
                description=f"runs {model_id} ({why})",
                stages=[StageSpec(model=model_id, name=tp.id)],
            )
        )
    return out
