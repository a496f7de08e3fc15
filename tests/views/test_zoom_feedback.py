"""Dragging a box answers at once ('zooming…'), a first-use SR model shows its preparation with
the elapsed time, and the reported zoom time excludes that preparation (no browser)."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from app.inference.card import ModelCard, OutputSpec
from app.inference.registry import Registry
from app.pipeline.registry import Pipelines
from app.views.player import ViewGeometry
from app.views.zoom import RoiZoom

PREP_S = 0.8


class SlowSR:
    """ONNX-kind 2× SR stand-in whose runner takes PREP_S to build."""

    def __init__(self) -> None:
        self._runner = None

    @property
    def loaded(self) -> bool:
        return self._runner is not None

    def runner(self):
        if self._runner is None:
            time.sleep(PREP_S)
            self._runner = object()
        return self._runner

    def predict(self, image, **_):
        self.runner()
        return {"sr": np.repeat(np.repeat(image, 2, 0), 2, 1)}


class Handle:
    def __init__(self, value=None) -> None:
        self.value, self.content, self.image, self.visible = value, "", None, False


class Gui:
    def add_folder(self, *_a, **_k):
        from contextlib import nullcontext

        return nullcontext()

    def add_dropdown(self, _label, _options, initial_value=None, **_k):
        return Handle(initial_value)

    def add_markdown(self, content, **_k):
        h = Handle()
        h.content = content
        return h

    def add_image(self, image, **_k):
        return Handle()


def test_drag_says_zooming_at_once_then_preparing_then_the_result():
    reg = Registry(builtin=False)
    card = ModelCard(
        id="slow-sr-2x",
        name="slow",
        task="superres",
        kind="onnx",
        scale=2,
        outputs=[OutputSpec(name="sr", kind="image")],
    )
    reg.register(card, SlowSR)
    svc = SimpleNamespace(registry=reg, pipelines=Pipelines(reg))
    callbacks = []
    scene = SimpleNamespace(on_rect_select=lambda: lambda fn: callbacks.append(fn) or fn)
    frame = np.random.default_rng(0).integers(0, 255, (120, 160, 3), np.uint8)
    player = SimpleNamespace(
        current=(3, frame),
        geometry=ViewGeometry(160, 120, 0, 0, "original", 160, 120),
        roi_box=None,
        state=SimpleNamespace(dirty=False),
    )
    zoom = RoiZoom(SimpleNamespace(gui=Gui(), scene=scene), svc, player)
    zoom.gui_model.value = "slow-sr-2x"
    callbacks[0](SimpleNamespace(screen_min=(0.25, 0.25), screen_max=(0.5, 0.5)))
    assert zoom.gui_info.content.startswith("⏳ zooming…") and "40×30" in zoom.gui_info.content
    seen = set()
    for _ in range(300):
        c = zoom.gui_info.content
        seen.add("preparing" if "preparing model" in c else "result" if "RoI x=" in c else "other")
        if "RoI x=" in c:
            break
        time.sleep(0.01)
    assert "preparing" in seen and "result" in seen
    assert zoom.last["box"] == (40, 30, 40, 30) and zoom.last["shape"] == (60, 80, 3)
    assert zoom.last["ms"] < 1000 * PREP_S / 2  # the preparation is not the zoom's time
    assert player.roi_box == (40, 30, 40, 30)
