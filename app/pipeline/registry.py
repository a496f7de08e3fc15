"""Named pipelines. Every model id is also a one-stage pipeline with the same id."""

from __future__ import annotations

from typing import Any

from app.inference.base import ParamError
from app.inference.registry import Registry, UnknownModel
from app.pipeline.core import STAGE_TYPES, ModelStage, PipelineRun, PipelineSpec, StageSpec
from app.systems import pipelines as _system_pipelines
from app.systems import stage_types as _system_stage_types

BUILTIN_PIPELINES: list[PipelineSpec] = [
    PipelineSpec(
        id="enhance-uiqm",
        name="Enhance + UIQM before/after",
        description="UIQM of the raw frame, an enhancer (param `enhancer`, default gw-clahe), UIQM of its output",
        stages=[
            StageSpec(
                model="uiqm",
                name="uiqm-original",
                outputs={
                    "uiqm": "uiqm_original",
                    "uicm": "uicm_original",
                    "uism": "uism_original",
                    "uiconm": "uiconm_original",
                },
            ),
            StageSpec(model="gw-clahe", name="enhance"),
            StageSpec(
                model="uiqm",
                name="uiqm-enhanced",
                input="enhanced",
                outputs={
                    "uiqm": "uiqm_enhanced",
                    "uicm": "uicm_enhanced",
                    "uism": "uism_enhanced",
                    "uiconm": "uiconm_enhanced",
                },
            ),
        ],
    ),
]
# every system's stage types and pipelines, registered explicitly (an import error fails loudly)
STAGE_TYPES.update(_system_stage_types())
BUILTIN_PIPELINES.extend(_system_pipelines())


class UnknownPipeline(KeyError):
    def __init__(self, pid: str, known: list[str]) -> None:
        super().__init__(pid)
        self.pid, self.known = pid, known

    def __str__(self) -> str:
        return f"unknown model or pipeline {self.pid!r}; known: {', '.join(self.known)}"


class Pipelines:
    def __init__(self, registry: Registry, specs: list[PipelineSpec] | None = None) -> None:
        self.registry = registry
        self._specs = {p.id: p for p in (BUILTIN_PIPELINES if specs is None else specs)}
        if specs is None:  # the task pipelines (suim, saliency, divers) follow the cards' validation scores
            from app.pipeline.best import task_pipeline_specs

            self._specs.update({p.id: p for p in task_pipeline_specs(registry)})

    def add(self, spec: PipelineSpec) -> None:
        self._specs[spec.id] = spec

    def specs(self) -> list[PipelineSpec]:
        return list(self._specs.values())

    def ids(self) -> list[str]:
        return list(self._specs) + self.registry.ids()

    def spec(self, pid: str) -> PipelineSpec:
        if pid in self._specs:
            return self._specs[pid]
        if pid in self.registry:
            card = self.registry.card(pid)
            return PipelineSpec(id=pid, name=card.name, description=f"model {pid}", stages=[StageSpec(model=pid)])
        raise UnknownPipeline(pid, self.ids())

    def build(self, pid: str, params: dict | None = None, live: bool = False) -> PipelineRun:
        """A fresh run of pipeline `pid`.

        `params` are passed to the stages: for a one-model pipeline they are the model's params;
        for a named pipeline, `{"<stage name>": {...}}` sets a stage's params and the special key
        `enhancer` swaps the model of the stage named `enhance`.

        `live` (streams, the dashboard player, `seascope run` on a video: one run per frame) turns a
        card's test-time augmentation off (model param ``tta=False``, card field `tta`) unless `params`
        set ``tta``: TTA multiplies a frame's network runs, so it is for still images, REST and batch runs.
        """
        spec = self.spec(pid).model_copy(deep=True)
        params = dict(params or {})
        single = len(spec.stages) == 1 and pid not in self._specs
        stages = []
        if not single and "enhancer" in params:
            enhancer = params.pop("enhancer")
            for st in spec.stages:
                if st.name == "enhance":
                    if enhancer not in self.registry or self.registry.card(enhancer).task != "enhance":
                        raise ParamError(f"enhancer {enhancer!r} is not a registered enhancement model")
                    st.model = enhancer
        if not single:
            names = {st.name or st.model for st in spec.stages}
            unknown = set(params) - names
            if unknown:
                raise ParamError(f"pipeline {pid!r} has no stage(s) {sorted(unknown)}; stages: {sorted(names)}")
        for st in spec.stages:
            if single:
                st.params = {**st.params, **params}
            else:
                extra = params.get(st.name or st.model, {})
                if not isinstance(extra, dict):
                    raise ParamError(f"params for stage {st.name!r} must be an object")
                st.params = {**st.params, **extra}
            if st.model in STAGE_TYPES:
                stages.append(STAGE_TYPES[st.model](st, self.registry))
                continue
            try:
                card = self.registry.card(st.model)
            except UnknownModel as exc:
                raise UnknownPipeline(st.model, self.ids()) from exc

            if live and card.tta is not None and "tta" not in st.params:
                st.params = {**st.params, "tta": False}

            def load(m: str = st.model) -> Any:  # this stage's model, loaded on first use
                return self.registry.get(m)

            stages.append(ModelStage(st, card, load))
        return PipelineRun(spec, stages)
