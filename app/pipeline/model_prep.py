"""Which models a pipeline run still has to prepare, and preparing them on their own clock.

An ONNX model is cheap to register but its first use picks a backend × precision by measuring
the candidates on this machine (`app.inference.selection.Selector`) and compiles a runner: from
a fraction of a second (pinned backend) to minutes. The player prepares those models *before* the
first frame runs, shows that state with its elapsed time, and keeps the preparation time out of
the stage timings (which are inference only).
"""

from __future__ import annotations

import time
from typing import Any


def is_onnx(registry, model_id: str) -> bool:
    try:
        return registry.card(model_id).kind == "onnx"
    except Exception:  # noqa: BLE001 - not a registry model (a stage type)
        return False


def is_ready(registry, model_id: str) -> bool:
    """Loaded and, for a model with a lazily built runner (ONNX), that runner built."""
    if not registry.is_loaded(model_id):
        return False
    return bool(getattr(registry.get(model_id), "loaded", True))


def run_models(run, registry) -> list[str]:
    """Registry models a pipeline run uses, as far as its spec tells: the stages' models and
    any stage parameter that names a registered model (e.g. `detector: ddd`, `enhancer: funie-gan`)."""
    ids: list[str] = []
    known = set(registry.ids())

    def add(v: Any) -> None:
        if isinstance(v, str) and v in known and v not in ids:
            ids.append(v)

    for spec in getattr(getattr(run, "spec", None), "stages", []) or []:
        add(spec.model)
        for v in (spec.params or {}).values():
            add(v)
    for stage in getattr(run, "stages", []) or []:
        for v in (getattr(stage, "params", None) or {}).values():
            add(v)
    return ids


def unprepared(registry, model_ids) -> list[str]:
    """The ONNX models among `model_ids` whose backend has not been chosen and compiled yet."""
    return [m for m in model_ids if is_onnx(registry, m) and not is_ready(registry, m)]


def preparing_now(registry) -> list[str]:
    """ONNX models that are loaded but whose runner is still being built (selection in progress:
    a stage asked for a model the spec did not name)."""
    return [
        m
        for m in registry.ids()
        if is_onnx(registry, m) and registry.is_loaded(m) and getattr(registry.get(m), "loaded", True) is False
    ]


def prepare(registry, model_id: str) -> float:
    """Load `model_id` and build its runner (backend selection + compile); returns the seconds spent."""
    t0 = time.perf_counter()
    model = registry.get(model_id)
    runner = getattr(model, "runner", None)
    if callable(runner):
        runner()
    return time.perf_counter() - t0
