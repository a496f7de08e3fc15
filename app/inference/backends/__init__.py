"""Inference backends: one interface (`Backend.compile(path, threads) -> Runner`) over onnxruntime
and OpenVINO, each at the precisions it offers here. See `app.inference.selection` for how one is
chosen per model."""

from __future__ import annotations

from app.inference.backends.base import (
    EXTRAS,
    PRECISIONS,
    Backend,
    BudgetedRunner,
    MissingBackend,
    Runner,
    ThreadBudget,
    UnknownBackend,
    close_runner,
    cpu_info,
    release_memory,
    reset_thread_budget,
    spec,
    thread_budget,
)
from app.inference.backends.openvino import OpenVinoBackend
from app.inference.backends.ort import OrtBackend

#: backend name → precisions it may offer (availability is checked at run time)
FAMILIES: dict[str, tuple[str, ...]] = {
    "onnxruntime": ("fp32", "int8"),
    "onnxruntime-cuda": ("fp32",),
    "onnxruntime-tensorrt": ("fp32", "fp16"),
    "openvino": ("fp32", "bf16", "fp16", "int8"),
}

REFERENCE = "onnxruntime:fp32"


def make(name: str, precision: str) -> Backend:
    if name not in FAMILIES:
        raise UnknownBackend(f"unknown backend {name!r}; known: {', '.join(FAMILIES)}")
    if precision not in FAMILIES[name]:
        raise UnknownBackend(f"backend {name!r} has no precision {precision!r}; it offers: {', '.join(FAMILIES[name])}")
    if name == "openvino":
        return OpenVinoBackend(precision)
    return OrtBackend(name, precision)


def parse(text: str) -> tuple[str, str | None]:
    """``"openvino:bf16"`` → ``("openvino", "bf16")``; ``"openvino"`` → ``("openvino", None)``."""
    name, _, precision = text.strip().lower().partition(":")
    if name not in FAMILIES:
        raise UnknownBackend(
            f"unknown backend {name!r} in {text!r}; known: {', '.join(FAMILIES)} "
            f"(optionally ':' + one of {', '.join(PRECISIONS)})"
        )
    if precision and precision not in FAMILIES[name]:
        raise UnknownBackend(f"backend {name!r} has no precision {precision!r}; it offers: {', '.join(FAMILIES[name])}")
    return name, precision or None


def candidates(family: str | None = None) -> list[Backend]:
    """Every backend × precision that can run here (optionally only one family), reference first."""
    out: list[Backend] = []
    for name, precisions in FAMILIES.items():
        if family and not (name == family or name.startswith(family + "-")):
            continue
        for p in precisions:
            b = make(name, p)
            if b.available():
                out.append(b)
    return out


def require(name: str) -> None:
    """Raise `MissingBackend` (naming the extra) when no precision of `name` can run here."""
    if not candidates(name):
        hint = EXTRAS.get(name)
        if name == "openvino":
            from app.inference.backends.openvino import installed

            if installed():
                raise MissingBackend("openvino is installed but its CPU plugin offers nothing here")
        raise MissingBackend(f"backend {name!r} is not available here" + (f": {hint}" if hint else ""))


def versions() -> dict[str, str]:
    from app.inference.backends.openvino import ov_version
    from app.inference.backends.ort import ort_version, providers

    return {"onnxruntime": ort_version(), "onnxruntime_providers": ",".join(providers()), "openvino": ov_version()}


__all__ = [
    "EXTRAS",
    "FAMILIES",
    "PRECISIONS",
    "REFERENCE",
    "Backend",
    "BudgetedRunner",
    "MissingBackend",
    "OpenVinoBackend",
    "OrtBackend",
    "Runner",
    "ThreadBudget",
    "UnknownBackend",
    "candidates",
    "close_runner",
    "cpu_info",
    "make",
    "parse",
    "release_memory",
    "require",
    "reset_thread_budget",
    "spec",
    "thread_budget",
    "versions",
]
