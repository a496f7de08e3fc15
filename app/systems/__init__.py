"""The dissertation systems, and the one place that registers what they contribute.

Registration is explicit: each system's stage module exposes `STAGES` (stage-type name → class),
its pipelines module `PIPELINES`, its timeline module a lane builder; the functions below list
them, and `app.pipeline.registry` / `app.pipeline.lanes` call them once. Nothing is registered
as an import side effect and no import error is swallowed: a broken system fails loudly.
(Models are registered separately, by `app.inference.registry.BUILTIN_PROVIDERS`.)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def stage_types() -> dict[str, Callable[..., Any]]:
    """Every system's stage types (`StageSpec.model` name → stage class)."""
    from app.systems.diver_following.stage import STAGES as follow
    from app.systems.gestures.stage import STAGES as gestures
    from app.systems.saliency.guided import STAGES as saliency

    out: dict[str, Callable[..., Any]] = {}
    for part in (saliency, gestures, follow):
        clash = set(out) & set(part)
        if clash:
            raise ValueError(f"stage type(s) {sorted(clash)} registered twice")
        out.update(part)
    return out


def pipelines() -> list:
    """Every system's named pipelines (`PipelineSpec`), in listing order."""
    from app.systems.diver_following.pipelines import PIPELINES as follow
    from app.systems.gestures.pipelines import PIPELINES as gestures
    from app.systems.saliency.guided import PIPELINES as saliency

    return [*saliency, *gestures, *follow]


def lane_builders() -> list[Callable[..., list]]:
    """Every system's timeline lane builders (per-frame records → lanes), after the scalar lanes."""
    from app.systems.diver_following.timeline import follow_lanes
    from app.systems.gestures.timeline import gesture_lanes

    return [gesture_lanes, follow_lanes]


def decoders() -> list:
    """Every system's named ONNX decoders (`app.inference.decoders.Decoder`); a card picks one by name."""
    from app.systems.diver_following.ddd import DECODER as ddd
    from app.systems.segmentation.decode import DECODER as suim
    from app.systems.segmentation.derived import BOXES_DECODER as suim_boxes
    from app.systems.segmentation.derived import SALIENCY_DECODER as suim_saliency

    return [suim, suim_saliency, suim_boxes, ddd]
