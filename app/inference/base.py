"""The one interface every model implements, learned (ONNX) or classical."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from app.inference.card import ModelCard


class ParamError(ValueError):
    """A caller passed an unknown or invalid model parameter (→ HTTP 422, CLI exit 2)."""


@runtime_checkable
class Predictor(Protocol):
    card: ModelCard

    def predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        """Run on one `(H, W, 3) uint8 RGB` image; return outputs keyed by the card's output names."""
        ...


def merge_params(card: ModelCard, params: dict[str, Any] | None) -> dict[str, Any]:
    """Card defaults overlaid with caller params; unknown names and wrong types raise ParamError."""
    params = dict(params or {})
    unknown = sorted(set(params) - set(card.params))
    if unknown:
        raise ParamError(f"model {card.id!r} has no parameter(s) {unknown}; known: {sorted(card.params) or 'none'}")
    merged = dict(card.params)
    for key, value in params.items():
        default = card.params[key]
        merged[key] = coerce_like(default, value, f"{card.id}.{key}")
    return merged


def coerce_like(default: Any, value: Any, what: str) -> Any:
    """Coerce `value` (often a string from a query or form) to the type of `default`."""
    try:
        if isinstance(default, bool):
            if isinstance(value, str):
                low = value.strip().lower()
                if low in ("1", "true", "yes", "on"):
                    return True
                if low in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if isinstance(default, int):
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if isinstance(default, float):
            return float(value)
        if isinstance(default, (list, tuple)):
            if isinstance(value, str):
                value = [v for v in value.replace(";", ",").split(",") if v.strip()]
            items = list(value)
            if default and len(items) != len(default) and not isinstance(default, list):
                raise ValueError(value)
            kind = type(default[0]) if default else float
            return type(default)(kind(v) for v in items)
        if isinstance(default, str):
            return str(value)
    except (TypeError, ValueError):
        raise ParamError(f"parameter {what}: cannot use {value!r} (expected {type(default).__name__})") from None
    return value
