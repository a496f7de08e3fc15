"""Pipelines: an ordered set of stages over a frame producing named, typed outputs + timings.

A stage reads one image from the frame's context (`"image"` = the original frame, or any image
output of an earlier stage), runs, and adds its outputs (renamed via `outputs` if two stages would
clash). A pipeline run (`PipelineRun`) is created per video/stream so stateful stages (trackers,
gesture decoders) keep their state across frames; `Stage.reset()` starts over.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from pydantic import BaseModel, Field

from app.frames import Frame
from app.inference.base import ParamError
from app.inference.card import ModelCard, OutputSpec


class StageSpec(BaseModel):
    model: str = Field(description="model id, or a registered stage type")
    name: str | None = Field(default=None, description="stage name in timings (default: model id)")
    input: str = Field(
        default="image", description="'image' (original) or an earlier image output; 'auto' = the latest image output"
    )
    params: dict[str, Any] = Field(default_factory=dict)
    outputs: dict[str, str] = Field(default_factory=dict, description="rename map: model output → result name")


class PipelineSpec(BaseModel):
    id: str
    name: str
    description: str = ""
    stages: list[StageSpec]
    stateful: bool = False


@dataclass
class FrameResult:
    index: int
    timestamp: float
    outputs: dict[str, Any]
    specs: dict[str, OutputSpec]
    timings_ms: dict[str, float]

    @property
    def total_ms(self) -> float:
        return float(sum(self.timings_ms.values()))


class Stage(Protocol):
    name: str

    def output_specs(self) -> dict[str, OutputSpec]: ...

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]: ...

    def reset(self) -> None: ...


class ModelStage:
    """A registry model as a pipeline stage."""

    def __init__(self, spec: StageSpec, card: ModelCard, get_model: Callable[[], Any]) -> None:
        self.spec = spec
        self.card = card
        self.name = spec.name or card.id
        self._get_model = get_model
        unknown = set(spec.outputs) - {o.name for o in card.outputs}
        if unknown:
            raise ParamError(f"stage {self.name!r}: model {card.id!r} has no output(s) {sorted(unknown)}")
        from app.inference.base import merge_params

        merge_params(card, spec.params)  # fail early on bad params

    def output_specs(self) -> dict[str, OutputSpec]:
        return {self.spec.outputs.get(o.name, o.name): o for o in self.card.outputs}

    def __call__(self, frame: Frame, ctx: dict[str, Any]) -> dict[str, Any]:
        src = self.spec.input
        if src == "auto":
            src = ctx.get("__last_image__", "image")
        image = frame.image if src == "image" else ctx.get(src)
        if not isinstance(image, np.ndarray) or image.ndim != 3:
            raise ParamError(f"stage {self.name!r}: input {src!r} is not an image output of an earlier stage")
        out = self._get_model().predict(image, **self.spec.params)
        return {self.spec.outputs.get(k, k): v for k, v in out.items()}

    def reset(self) -> None:
        pass


#: Custom (non-model) stage types later systems register: name → factory(spec, registry) → Stage.
STAGE_TYPES: dict[str, Callable[[StageSpec, Any], Stage]] = {}


class PipelineRun:
    """One pass of a pipeline over a sequence of frames (holds stage state)."""

    def __init__(self, spec: PipelineSpec, stages: list[Stage]) -> None:
        self.spec = spec
        self.stages = stages
        self.specs: dict[str, OutputSpec] = {}
        for st in stages:
            self.specs.update(st.output_specs())

    def process(self, frame: Frame) -> FrameResult:
        ctx: dict[str, Any] = {}
        timings: dict[str, float] = {}
        for st in self.stages:
            t0 = time.perf_counter()
            out = st(frame, ctx)
            timings[st.name] = (time.perf_counter() - t0) * 1000.0
            ctx.update(out)
            for key, value in out.items():
                spec = self.specs.get(key)
                if spec is not None and spec.kind == "image" and isinstance(value, np.ndarray):
                    ctx["__last_image__"] = key
        outputs = {k: v for k, v in ctx.items() if not k.startswith("__")}
        return FrameResult(frame.index, frame.timestamp, outputs, self.specs, timings)

    def reset(self) -> None:
        for st in self.stages:
            st.reset()


@dataclass
class PipelineInfo:
    """What `/v1/pipelines` shows."""

    id: str
    name: str
    description: str
    stages: list[str]
    outputs: dict[str, str] = field(default_factory=dict)
