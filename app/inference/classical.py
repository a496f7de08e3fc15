"""Adapters that make non-learned algorithms models with the same interface as ONNX ones."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from app.frames import check_rgb
from app.inference.base import ParamError, merge_params
from app.inference.card import ModelCard


class FunctionModel:
    """A pure function `fn(image, **params) -> dict[str, value]` behind a card."""

    def __init__(self, card: ModelCard, fn: Callable[..., dict[str, Any]]) -> None:
        self.card = card
        self._fn = fn

    def predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        check_rgb(image)
        merged = merge_params(self.card, params)
        try:
            return self._fn(image, **merged)
        except ParamError:
            raise
        except ValueError as exc:  # algorithms validate their own parameter ranges
            raise ParamError(f"{self.card.id}: {exc}") from exc


def image_function(fn: Callable[..., np.ndarray], output: str) -> Callable[..., dict[str, Any]]:
    """Wrap an image → image function so it returns `{output: image}`."""

    def run(image: np.ndarray, **params: Any) -> dict[str, Any]:
        return {output: fn(image, **params)}

    run.__name__ = getattr(fn, "__name__", "run")
    return run
