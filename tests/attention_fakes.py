"""Small stand-ins for the learned attention models (svam-net, svam-net-light, suim-net-rsb,
e-light) with the output contracts of the real ones, registered into a test registry."""

from __future__ import annotations

import numpy as np

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel
from app.metrics.segmentation import SUIM_CODES, suim_to_rgb

#: the fake salient object: this fraction box (x, y, w, h) of the frame
OBJECT = (0.55, 0.3, 0.25, 0.4)


def object_box(w: int, h: int) -> tuple[int, int, int, int]:
    x, y, bw, bh = OBJECT
    return int(x * w), int(y * h), int(bw * w), int(bh * h)


def fake_saliency(image: np.ndarray) -> dict:
    h, w = image.shape[:2]
    s = np.zeros((h, w), np.float32)
    x, y, bw, bh = object_box(w, h)
    s[y : y + bh, x : x + bw] = 1.0
    return {"saliency": s}


def fake_suim(image: np.ndarray, classes: int = 8) -> dict:
    """Left 30 % human divers (HD), the object box fish (FV), the rest background."""
    if classes not in (5, 8):
        raise ValueError("classes must be 5 or 8")
    h, w = image.shape[:2]
    labels = np.zeros((h, w), np.uint8)
    labels[:, : int(0.3 * w)] = SUIM_CODES.index("HD")
    x, y, bw, bh = object_box(w, h)
    labels[y : y + bh, x : x + bw] = SUIM_CODES.index("FV")
    return {"mask": suim_to_rgb(labels)}


def fake_quality(image: np.ndarray) -> dict:
    return {"quality": float(image.mean()) / 255.0}


def _card(mid: str, task: str, out: OutputSpec, params: dict | None = None) -> ModelCard:
    return ModelCard(id=mid, name=f"fake {mid}", task=task, kind="classical", outputs=[out], params=params or {})


def register_fakes(registry, which=("svam-net", "svam-net-light", "suim-net-rsb", "e-light")) -> None:
    sal = OutputSpec(name="saliency", kind="score_map", dtype="float32", value_range=(0, 1))
    specs = {
        "svam-net": (_card("svam-net", "saliency", sal), fake_saliency),
        "svam-net-light": (_card("svam-net-light", "saliency", sal), fake_saliency),
        "suim-net-rsb": (
            _card("suim-net-rsb", "segment", OutputSpec(name="mask", kind="mask", shape="(H, W, 3)"), {"classes": 8}),
            fake_suim,
        ),
        "e-light": (
            _card("e-light", "quality", OutputSpec(name="quality", kind="scalar", dtype="float")),
            fake_quality,
        ),
    }
    for mid in which:
        card, fn = specs[mid]
        registry._entries.pop(mid, None)  # the fake replaces a shipped model with the same id (tests only)
        registry._loaded.pop(mid, None)
        registry.register(card, lambda c=card, f=fn: FunctionModel(c, f), origin="test-fake")


def classical_registry():
    """The built-in classical models only (no learned weights), so tests do not change when the
    learned models land."""
    import importlib

    from app.inference.registry import BUILTIN_PROVIDERS, Registry

    reg = Registry(builtin=False)
    for spec in BUILTIN_PROVIDERS:
        mod, func = spec.split(":")
        for card, loader in getattr(importlib.import_module(mod), func)():
            if card.kind == "classical":
                reg.register(card, loader, origin=mod)
    return reg
