"""Model cards: the machine-readable description every registered model carries.

A card is what `GET /v1/models/{id}` and `seascope models --json` return. It also drives
pre/post-processing (input size, colour order, value range), so a model and its transform cannot
drift apart (the timm `PretrainedCfg` idea).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

TASKS = (
    "enhance",
    "sesr",
    "superres",
    "saliency",
    "segment",
    "quality",
    "detect",
    "track",
    "follow",
    "gestures",
    "pose",
)
Task = Literal[
    "enhance",
    "sesr",
    "superres",
    "saliency",
    "segment",
    "quality",
    "detect",
    "track",
    "follow",
    "gestures",
    "pose",
]

OutputKind = Literal["image", "mask", "score_map", "boxes", "keypoints", "tokens", "pose", "scalar", "json"]


class TensorSpec(BaseModel):
    """One input of a model as the caller gives it (after decoding, before pre-processing)."""

    model_config = ConfigDict(extra="allow")

    name: str = "image"
    kind: Literal["image"] = "image"
    shape: str = "(H, W, 3)"
    dtype: str = "uint8"
    color_order: Literal["RGB", "BGR", "GRAY"] = "RGB"
    value_range: tuple[float, float] = (0, 255)
    network_size: tuple[int, int] | None = Field(
        default=None, description="(width, height) the network runs at; None = any size"
    )
    resize: Literal["none", "resize", "letterbox", "tile"] = "none"


class OutputSpec(BaseModel):
    """One named output of a model."""

    model_config = ConfigDict(extra="allow")

    name: str
    kind: OutputKind
    shape: str = ""
    dtype: str = "uint8"
    value_range: tuple[float, float] | None = None
    description: str = ""


class WeightsInfo(BaseModel):
    file: str
    sha256: str
    bytes: int
    precision: str = "fp32"
    format: str = "onnx"


class ModelCard(BaseModel):
    """Everything a user needs to know about one model, learned or classical."""

    model_config = ConfigDict(extra="allow")

    id: str
    name: str
    task: Task
    version: str = "1.0.0"
    kind: Literal["onnx", "classical", "pipeline"] = "classical"
    architecture: str = ""
    parameters: int = 0
    inputs: list[TensorSpec] = Field(default_factory=lambda: [TensorSpec()])
    outputs: list[OutputSpec]
    params: dict[str, Any] = Field(default_factory=dict, description="tunable parameters and defaults")
    weights: WeightsInfo | None = None
    training: dict[str, Any] = Field(default_factory=dict, description="data and recipe")
    metrics: dict[str, Any] = Field(default_factory=dict, description="measured metrics")
    license: str = "MIT"
    references: list[str] = Field(default_factory=list)
    dissertation: str = Field(default="", description="section of Islam (2021) the model comes from")
    notes: str = ""
    source: Literal["builtin", "user"] = "builtin"

    def output(self, name: str) -> OutputSpec:
        for spec in self.outputs:
            if spec.name == name:
                return spec
        raise KeyError(f"model {self.id!r} has no output {name!r}; outputs: {[o.name for o in self.outputs]}")
