"""Named pipelines. Every model id is also a one-stage pipeline with the same id."""

from __future__ import annotations

from app.inference.base import ParamError
from app.inference.registry import Registry, UnknownModel
from app.pipeline.core import STAGE_TYPES, ModelStage, PipelineRun, PipelineSpec, StageSpec

BUILTIN_PIPELINES: list[PipelineSpec] = [
    PipelineSpec(
        id="enhance-uiqm",
        name="Enhance + UIQM before/after",
        description="UIQM of the raw frame, an enhancer (param `enhancer`, default gw-clahe), UIQM of its output",
        stages=[
            StageSpec(model="uiqm", name="uiqm-original", outputs={"uiqm": "uiqm_original", "uicm": "uicm_original",
                                                                   "uism": "uism_original", "uiconm": "uiconm_original"}),
            StageSpec(model="gw-clahe", name="enhance"),
            StageSpec(model="uiqm", name="uiqm-enhanced", input="enhanced",
                      outputs={"uiqm": "uiqm_enhanced", "uicm": "uicm_enhanced",
                               "uism": "uism_enhanced", "uiconm": "uiconm_enhanced"}),
        ],
    ),
]
from app.systems.saliency.guided import PIPELINES as _GUIDED_PIPELINES  # noqa: E402 (registers stage types)

BUILTIN_PIPELINES.extend(_GUIDED_PIPELINES)

try:  # the gesture system's pipelines (its stage module registers the `gesture-fsm` stage type)
    from app.systems.gestures.pipelines import PIPELINES as _GESTURE_PIPELINES

    BUILTIN_PIPELINES.extend(_GESTURE_PIPELINES)
except ImportError:  # pragma: no cover
    pass
try:  # the diver-following pipelines (mdpm, follow, follow-mdpm; registers their stage types)
    from app.systems.diver_following.pipelines import PIPELINES as _FOLLOW_PIPELINES

    BUILTIN_PIPELINES.extend(_FOLLOW_PIPELINES)
except ImportError:  # pragma: no cover
    pass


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

    def build(self, pid: str, params: dict | None = None) -> PipelineRun:
        """A fresh run of pipeline `pid`.

        `params` are passed to the stages: for a one-model pipeline they are the model's params;
        for a named pipeline, `{"<stage name>": {...}}` sets a stage's params and the special key
        `enhancer` swaps the model of the stage named `enhance`.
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
            stages.append(ModelStage(st, card, lambda m=st.model: self.registry.get(m)))
        return PipelineRun(spec, stages)
