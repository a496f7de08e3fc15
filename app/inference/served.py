"""What a card says next to what is served: the runtime (backend × precision) of an ONNX model and
the card's shipped precision side by side, for `GET /v1/models/{id}` and `seascope models --json`.

A card's ``weights.precision`` is the file that ships (e.g. fp32); automatic backend selection may
serve another precision of it (e.g. int8 when it is faster and within the fidelity floors).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def weights_path(registry, card) -> Path | None:
    """The ONNX file of a card registered from a folder (None for code-registered models)."""
    entry = getattr(registry, "_entries", {}).get(card.id)
    if entry is None or card.weights is None:
        return None
    origin = Path(entry.origin)
    p = (origin.parent if origin.name.endswith(".json") else origin) / card.weights.file
    return p if p.is_file() else None


def loaded_runtime(registry, card) -> dict[str, Any] | None:
    """The runtime of a loaded ONNX model (None when it is not loaded)."""
    if card.kind != "onnx" or not registry.is_loaded(card.id):
        return None
    runtime = getattr(registry.get(card.id), "runtime", None)
    return runtime() if callable(runtime) else None


def planned_runtime(registry, card) -> dict[str, Any] | None:
    """The runtime this process would serve, found without loading or measuring anything: a pin,
    the cached selection, or the reference when it is the only backend. None when the choice needs
    a measurement (it happens on first use, or with `seascope tune`)."""
    path = weights_path(registry, card)
    if card.kind != "onnx" or path is None:
        return None
    from app.inference import selection as sl

    selector = getattr(registry, "selector", None) or sl.default_selector()
    try:
        sel = selector.lookup(card, path, registry.intra_op_threads, sha=card.weights.sha256)
    except Exception:  # noqa: BLE001 — a missing optional backend: nothing to report
        return None
    if sel is None:
        return None
    return {
        "backend": sel.backend,
        "precision": sel.precision,
        "selected_by": sel.selected_by,
        "ms_per_frame": sel.ms,
        "fidelity": sel.fidelity,
        "threads": registry.intra_op_threads,
    }


def precision_pair(card, runtime: dict[str, Any] | None) -> dict[str, Any] | None:
    """``{"card", "served", "same"}``: the shipped file's precision next to the served one."""
    if card.kind != "onnx" or card.weights is None:
        return None
    served = runtime.get("precision") if runtime else None
    return {
        "card": card.weights.precision,
        "served": served,
        "same": None if served is None else served == card.weights.precision,
    }


def card_out(registry, card, planned: bool = False) -> dict[str, Any]:
    """The card as JSON plus ``loaded``, ``runtime`` (null until loaded; with ``planned``, the
    pinned / cached choice of an unloaded model) and ``precision`` (card vs served)."""
    d = card.model_dump(mode="json")
    d["loaded"] = registry.is_loaded(card.id)
    rt = loaded_runtime(registry, card)
    if rt is None and planned:
        rt = planned_runtime(registry, card)
        if rt is not None:
            rt = {**rt, "state": "not loaded: this choice is served on first use"}
    d["runtime"] = rt
    d["precision"] = precision_pair(card, rt)
    return d
