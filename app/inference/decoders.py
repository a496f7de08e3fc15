"""Named decoders: how an ONNX model whose outputs are not plain images / maps becomes typed outputs.

A card names its decoder (`"decoder": "suim"`); `OnnxModel` then runs the network through its
selected backend and thread budget and hands the raw outputs to the decoder, so no system owns an
`InferenceSession`. A decoder is two functions:

- `prepare(image, card, params) -> (batch, context)` — optional: the network input `(B, C, h, w)`
  float32 (default: the card's resize to `network_size` and value range, B = 1) plus anything
  `decode` needs (e.g. the region each batch row was cut from). Bad params raise `ParamError` here,
  before the network runs.
- `decode(raw, card, inp) -> outputs` — `raw` are the network's outputs with the batch dimension
  kept; `inp` is a `DecodeInput` (the caller's image, merged params, the context).

The systems provide the decoders and `app.systems.decoders()` lists them (explicit registration).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.inference.card import ModelCard


@dataclass(frozen=True)
class DecodeInput:
    """What a decoder sees besides the raw outputs: `image` `(H, W, 3) uint8 RGB` (the caller's input),
    `params` (card defaults overlaid with the caller's), `context` (returned by `prepare`)."""

    image: np.ndarray
    params: dict[str, Any]
    context: dict[str, Any] = field(default_factory=dict)


Prepare = Callable[[np.ndarray, ModelCard, dict[str, Any]], tuple[np.ndarray, dict[str, Any]]]
Decode = Callable[[list[np.ndarray], ModelCard, DecodeInput], dict[str, Any]]


@dataclass(frozen=True)
class Decoder:
    name: str
    decode: Decode
    prepare: Prepare | None = None


class UnknownDecoder(KeyError):
    def __init__(self, name: str, known: list[str]) -> None:
        super().__init__(name)
        self.name, self.known = name, sorted(known)

    def __str__(self) -> str:
        return f"unknown decoder {self.name!r}; registered: {', '.join(self.known) or 'none'}"


_DECODERS: dict[str, Decoder] = {}
_lock = threading.Lock()


def decoders() -> dict[str, Decoder]:
    """Every registered decoder by name (the systems' list, `app.systems.decoders`, loaded on first use)."""
    with _lock:
        if not _DECODERS:
            from app.systems import decoders as system_decoders

            for dec in system_decoders():
                if dec.name in _DECODERS:
                    raise ValueError(f"decoder {dec.name!r} registered twice")
                _DECODERS[dec.name] = dec
        return _DECODERS


def get_decoder(name: str) -> Decoder:
    table = decoders()
    if name not in table:
        raise UnknownDecoder(name, list(table))
    return table[name]


def register_decoder(decoder: Decoder) -> None:
    """Add a decoder outside the systems' list (plugins, tests); a taken name is a `ValueError`."""
    table = decoders()
    with _lock:
        if decoder.name in table:
            raise ValueError(f"decoder {decoder.name!r} registered twice")
        table[decoder.name] = decoder


def unregister_decoder(name: str) -> None:
    with _lock:
        _DECODERS.pop(name, None)
