"""Which detector diver following runs (the `follow` pipeline, `/v1/follow/*`, the dashboard).

`detector = "best"` (the default) is the model of the named pipeline `divers`: the same
`app.pipeline.best.resolve` call, i.e. the `detect` card with a `boxes` output and the highest
measured validation score (`Registry.best`), so a better detector takes over following without a
code change. A registered detect model id pins it: `detector = "ddd"` is the dissertation's DDD
(Ch. 4), the detector following used before issue #17. Only the detector source is chosen here;
the boxes format (`label`, `score`, `box` = [x, y, w, h] px), the target choice (diver boxes only,
`robot` boxes are never followed) and the servo are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from app.inference.base import ParamError

BEST = "best"
#: follow-detect params forwarded to the detector when its card has them (`mode` is DDD's)
FORWARDED = ("mode", "score_threshold")


@dataclass(frozen=True)
class DetectorChoice:
    id: str  #: registry model id
    chosen: str  #: how: "best: …" or "pinned"

    def as_dict(self) -> dict[str, str]:
        return {"id": self.id, "chosen": self.chosen}


def resolve_detector(registry: Any, detector: str = BEST) -> DetectorChoice:
    """The detector model for ``detector`` ("best" or a registered detect model id with `boxes`)."""
    if registry is None:
        raise ParamError("no model registry to load the diver detector from")
    detector = str(detector or BEST)
    if detector == BEST:
        from app.pipeline.best import TASK_PIPELINES, resolve

        got = resolve(registry, next(tp for tp in TASK_PIPELINES if tp.id == "divers"))
        if got is None:
            raise ParamError("no diver detector registered (no `detect` model with a `boxes` output)")
        return DetectorChoice(got[0], f"best: the `divers` pipeline's model, {got[1]}")
    if detector not in registry:
        known = [c.id for c in registry.cards("detect")]
        raise ParamError(f"detector {detector!r} is not a registered model; use 'best', 'mdpm' or one of {known}")
    card = registry.card(detector)
    if card.task != "detect" or "boxes" not in {o.name for o in card.outputs}:
        raise ParamError(f"detector {detector!r} is a {card.task!r} model without a `boxes` output")
    return DetectorChoice(detector, "pinned")


def detector_params(
    card: Any, params: dict[str, Any], given: set[str] | frozenset[str] = frozenset()
) -> dict[str, Any]:
    """The FORWARDED params the detector's card knows; one the caller set (``given``) that the card
    does not know is an error (e.g. `mode` for a detector without DDD's multi-object mode). A card with
    test-time augmentation (field `tta`) runs without it (``tta=False``): following detects on every
    frame of a control loop, where TTA would multiply the per-frame latency."""
    known = set(card.params)
    bad = sorted(k for k in FORWARDED if k in given and k not in known)
    if bad:
        raise ParamError(f"detector {card.id!r} has no parameter(s) {bad}; known: {sorted(known) or 'none'}")
    out = {k: params[k] for k in FORWARDED if k in known and k in params}
    if getattr(card, "tta", None) is not None and "tta" in known:
        out["tta"] = False
    return out
