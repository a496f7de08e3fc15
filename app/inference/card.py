"""Model cards: the machine-readable description every registered model carries.

A card is what `GET /v1/models/{id}` and `seascope models --json` return. It also drives
pre/post-processing (input size, colour order, value range), so a model and its transform cannot
drift apart (the timm `PretrainedCfg` idea).

The card is the contract: every key that behaviour reads is a declared field, and unknown keys
are refused (`extra="forbid"`, so a typo in a `card.json` fails loudly instead of being ignored).
Optional fields that are unset (None) are left out of the JSON, so a card serialises as written.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import (
    AliasChoices,
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    field_validator,
    model_serializer,
    model_validator,
)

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


class _Spec(BaseModel):
    """Refuses unknown keys; leaves the optional fields named in `OMIT_IF_NONE` out of the JSON when None."""

    model_config = ConfigDict(extra="forbid")
    OMIT_IF_NONE: ClassVar[frozenset[str]] = frozenset()

    @model_serializer(mode="wrap")
    def _omit_unset_optionals(self, handler: SerializerFunctionWrapHandler):  # no return type: keeps the schema
        data = handler(self)
        return {k: v for k, v in data.items() if not (v is None and k in self.OMIT_IF_NONE)}


class TensorSpec(_Spec):
    """One input of a model as the caller gives it (after decoding, before pre-processing)."""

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


class OutputSpec(_Spec):
    """One named output of a model."""

    OMIT_IF_NONE: ClassVar[frozenset[str]] = frozenset({"onnx_output", "post"})

    name: str
    kind: OutputKind
    shape: str = ""
    dtype: str = "uint8"
    value_range: tuple[float, float] | None = None
    description: str = ""
    onnx_output: int | None = Field(default=None, ge=0, description="index of the ONNX output; None = its position")
    post: Literal["sigmoid", "argmax"] | None = Field(default=None, description="applied to the raw tensor first")

    def onnx_index(self, position: int) -> int:
        """The ONNX output this spec reads (`onnx_output`, else its position in `outputs`)."""
        return position if self.onnx_output is None else self.onnx_output


class OperatingThreshold(_Spec):
    """A quality model's measured decision threshold (read by the on-demand enhancement gate)."""

    youden_j: float | None = Field(
        default=None,
        validation_alias=AliasChoices("youden_j", "youden_j_real_dev_euvp"),
        description="Youden-J optimal threshold of good vs bad frames on the split named in `note` "
        "(older cards: `youden_j_real_dev_euvp`, measured on real-dev EUVP)",
    )
    dissertation_range: tuple[float, float] | None = None
    note: str | None = None

    OMIT_IF_NONE: ClassVar[frozenset[str]] = frozenset({"youden_j", "dissertation_range", "note"})


class TtaSpec(_Spec):
    """Test-time augmentation of a decoder card (`app.inference.tta`): the network outputs of every view
    are averaged before the decoder. Runs only while the card's boolean param ``tta`` is on (the card
    sets its default; live per-frame runs turn it off, `app.pipeline.registry.Pipelines.build`)."""

    flip: bool = Field(default=False, description="also run every scale on the horizontally mirrored image")
    scales: list[float] = Field(
        default_factory=lambda: [1.0],
        min_length=1,
        max_length=6,
        description="input scales relative to the network size (1 = the plain run); "
        "> 1 runs network-size windows, < 1 pads by reflection",
    )

    @field_validator("scales")
    @classmethod
    def _check_scales(cls, v: list[float]) -> list[float]:
        if any(not 0.5 <= s <= 2.0 for s in v):
            raise ValueError(f"tta scales must be in [0.5, 2], got {v}")
        if len(set(v)) != len(v):
            raise ValueError(f"tta scales must not repeat, got {v}")
        return v


class WeightsInfo(BaseModel):
    file: str
    sha256: str
    bytes: int
    precision: str = "fp32"
    format: str = "onnx"


#: ModelCard fields that are left out of the JSON while unset (None).
_CARD_OPTIONALS = frozenset(
    {
        "deviations",
        "scale",
        "tile_overlap",
        "selection_size",
        "fidelity_floor_db",
        "max_abs_diff",
        "mask_agreement_floor",
        "operating_threshold",
        "decoder",
        "precision_choice",
        "precision_comparison",
        "onnx",
        "reproduce",
        "speed",
        "parameters_published",
        "parameters_published_architecture",
        "parameters_single_head",
        "weights_from",
        "tta",
    }
)


class ModelCard(_Spec):
    """Everything a user needs to know about one model, learned or classical."""

    OMIT_IF_NONE: ClassVar[frozenset[str]] = _CARD_OPTIONALS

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
    deviations: list[str] | None = Field(default=None, description="where the model departs from the paper, and why")

    # -- read by behaviour (inference, backend selection, stages, views) -------------------------
    scale: int | None = Field(default=None, ge=1, description="super-resolution factor: outputs are scale × the input")
    tile_overlap: int | None = Field(default=None, ge=0, description="pixels of overlap for resize='tile' (None = 32)")
    selection_size: tuple[int, int] | None = Field(
        default=None, description="(width, height) the backend selection times and compares at (None = network size)"
    )
    fidelity_floor_db: float | None = Field(
        default=None, description="least PSNR (dB) vs fp32 a reduced-precision / other backend must keep"
    )
    max_abs_diff: float | None = Field(
        default=None, description="largest |difference| vs fp32 of score maps and raw masks"
    )
    mask_agreement_floor: float | None = Field(default=None, description="least pixel agreement of a mask vs fp32")
    operating_threshold: OperatingThreshold | None = None
    decoder: str | None = Field(
        default=None, description="named decoder (app.inference.decoders) that turns the raw ONNX outputs into outputs"
    )
    weights_from: str | None = Field(
        default=None,
        description="id of the model whose weights file this card runs (a second decoder over the same "
        "network, no copy): `weights.file` is then `../<that id>/<its file>`, the only file "
        "outside the card's folder a card may name",
    )
    tta: TtaSpec | None = Field(
        default=None,
        description="test-time augmentation averaged before the decoder (app.inference.tta); needs "
        "a decoder, a network_size and the boolean param `tta` that switches it",
    )

    # -- provenance (descriptive; written by training/export, shown to users) ---------------------
    precision_choice: str | None = None
    precision_comparison: dict[str, Any] | None = None
    onnx: dict[str, Any] | None = Field(default=None, description="export facts: opset, input / output layout")
    reproduce: list[str] | None = Field(default=None, description="commands that rebuild the weights")
    speed: dict[str, Any] | None = None
    parameters_published: dict[str, Any] | None = None
    parameters_published_architecture: int | None = None
    parameters_single_head: dict[str, int] | None = None

    @model_validator(mode="after")
    def _check_tta(self) -> ModelCard:
        if self.tta is None:
            if "tta" in self.params:
                raise ValueError("param `tta` switches test-time augmentation: the card needs a `tta` field")
            return self
        if self.kind != "onnx" or not self.decoder or not self.inputs[0].network_size:
            raise ValueError("`tta` needs an onnx card with a decoder and a fixed inputs[0].network_size")
        if not isinstance(self.params.get("tta"), bool):
            raise ValueError("a card with `tta` needs the boolean param `tta` (its default; false turns TTA off)")
        return self

    def output(self, name: str) -> OutputSpec:
        for spec in self.outputs:
            if spec.name == name:
                return spec
        raise KeyError(f"model {self.id!r} has no output {name!r}; outputs: {[o.name for o in self.outputs]}")
