"""Attention panel: model picking, on-demand hysteresis, per-frame analysis, and the viser glue
(against a small fake GUI) including click-a-RoI-to-zoom."""

import sys
import time
from pathlib import Path
from types import SimpleNamespace
from unittest.mock import MagicMock

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from attention_fakes import classical_registry, object_box, register_fakes

from app.views import attention_view as V
from app.views.player import PlayerState, ViewGeometry


@pytest.fixture(scope="module")
def plain():
    return classical_registry()


@pytest.fixture(scope="module")
def full():
    r = classical_registry()
    register_fakes(r)
    return r


def scene(w=320, h=240, level=60) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.clip(level + rng.normal(0, 10, (h, w, 3)), 0, 255).astype(np.uint8)


def test_available_models_fall_back_to_classical(plain, full):
    m = V.available_models(plain)
    assert m.saliency == ["spectral-residual"] and m.suim == [] and m.quality == ["uiqm"] and m.enhancer == "gw-clahe"
    m = V.available_models(full)
    assert m.saliency == ["svam-net-light", "svam-net", "spectral-residual"]
    assert m.suim == ["suim-net-rsb"] and m.quality == ["e-light", "uiqm"]


def test_hysteresis_and_bands():
    assert V.quality_band("e-light", None) == pytest.approx((0.5, 0.45, 0.55))
    assert V.quality_band("uiqm", None) == pytest.approx((2.2, 2.0, 2.4))
    assert V.quality_band("e-light", 0.7) == pytest.approx((0.7, 0.65, 0.75))
    on, seq = False, []
    for q in (0.6, 0.5, 0.4, 0.5, 0.54, 0.56, 0.5):
        on = V.hysteresis(on, q, 0.45, 0.55)
        seq.append(on)
    assert seq == [False, False, True, True, True, False, False]


def test_engine_saliency_mode_draws_green_and_finds_the_object(full):
    eng = V.AttentionEngine(full)
    assert eng.settings.saliency_model == "svam-net-light" and eng.quality_model == "e-light"
    eng.settings = eng.settings.model_copy(update={"mode": "saliency", "opacity": 0.6})
    img = scene()
    out, processed, name = eng.overlay(0, img, None, None)
    x, y, w, h = object_box(320, 240)
    cx, cy = x + w // 2, y + h // 2
    assert out[cy, cx, 1] > 150 and out[cy, cx, 0] < 40  # green inside the salient object
    assert out[20, 20, 1] < 40  # dimmed elsewhere
    ((rx, ry, rw, rh),) = eng.last["rois"]
    assert abs(rx - x) <= 3 and abs(ry - y) <= 3 and abs(rw - w) <= 4 and abs(rh - h) <= 4
    assert processed is None and name is None


def test_engine_suim_and_class_aware(full, plain):
    eng = V.AttentionEngine(full)
    img = scene()
    eng.settings = eng.settings.model_copy(update={"mode": "SUIM", "opacity": 1.0, "visible": ["HD"]})
    out, _, _ = eng.overlay(0, img, None, None)
    assert tuple(out[120, 10]) == (0, 0, 255)  # HD blue, official colour
    assert eng.last["shares"]["HD"] == pytest.approx(0.3, abs=0.01)
    assert sum(eng.last["shares"].values()) == pytest.approx(1.0)
    eng.settings = eng.settings.model_copy(update={"mode": "class-aware", "visible": ["HD"]})
    eng.overlay(0, img, None, None)
    assert eng.last["rois"] == []  # the salient object is a fish, not a diver
    eng.settings = eng.settings.model_copy(update={"visible": ["FV"]})
    eng.overlay(0, img, None, None)
    assert len(eng.last["rois"]) == 1
    bare = V.AttentionEngine(plain, V.AttentionSettings(mode="SUIM"))
    shown, _, _ = bare.overlay(0, img, None, None)
    assert bare.last["error"] == V.NO_SUIM and np.array_equal(shown, img)


def test_engine_gate_switches_with_quality(full):
    eng = V.AttentionEngine(full, V.AttentionSettings(on_demand=True))
    dark, bright, mid = scene(level=60), scene(level=200), scene(level=128)
    assert eng.gate(0, dark) is True  # quality 0.24 < 0.45: enhance
    assert eng.gate(1, mid) is True  # 0.5 inside the band: keep
    assert eng.gate(2, bright) is False  # 0.78 > 0.55: stop
    assert eng.gate(3, mid) is False
    _, processed, name = eng.overlay(3, mid, None, None)
    assert processed is mid and "enhancer off" in name
    assert eng.last["quality"] == pytest.approx(mid.mean() / 255)


# -- the viser glue, against a minimal fake GUI ------------------------------------------------
class Handle:
    def __init__(self, value=None, **kw):
        self.value, self.visible, self.callbacks = value, True, []
        self.__dict__.update(kw)

    def on_update(self, fn):
        self.callbacks.append(fn)
        return fn

    def set(self, value):
        self.value = value
        for fn in self.callbacks:
            fn(None)


class Gui:
    def __init__(self):
        self.handles: dict[str, Handle] = {}

    def add_folder(self, *a, **k):
        return MagicMock()

    def _add(self, label, value, **kw):
        h = Handle(value, label=label, **kw)
        self.handles[label] = h
        return h

    def add_dropdown(self, label, options, initial_value=None, **k):
        return self._add(label, initial_value, options=tuple(options))

    def add_slider(self, label, lo, hi, step, init, **k):
        return self._add(label, init, min=lo, max=hi)

    def add_checkbox(self, label, init, **k):
        return self._add(label, init)

    def add_markdown(self, content, **k):
        return self._add(f"md{len(self.handles)}", None, content=content)

    def add_html(self, content, **k):
        return self._add("legend", None, content=content)

    def add_image(self, image, label=None, **k):
        return self._add(f"image:{label}", None, image=image)


def test_view_overlay_and_click_to_zoom(full, plain):
    gui = Gui()
    clicks = []
    client = SimpleNamespace(gui=gui, scene=SimpleNamespace(on_click=lambda: lambda fn: clicks.append(fn) or fn))
    player = SimpleNamespace(
        state=PlayerState(),
        gates=[],
        overlays=[],
        gui_pipeline=Handle("(none)"),
        geometry=ViewGeometry(320, 240, 0, 0, "split", 320, 240),
    )
    player.state.pipeline = "(none)"
    zoom = MagicMock()
    view = V.AttentionView(client, SimpleNamespace(registry=full), player, zoom)
    assert gui.handles["Overlay"].options == V.MODES
    assert gui.handles["Saliency model"].options == ("SVAM-Net Light", "SVAM-Net", "spectral residual")
    gui.handles["Overlay"].set("saliency")
    assert view.engine.settings.mode == "saliency" and player.state.dirty
    img = scene()
    shown, _, _ = player.overlays[0](0, img, None, None)
    x, y, w, h = object_box(320, 240)
    assert shown[y + h // 2, x + w // 2, 1] > 150
    assert "1 RoI(s)" in view.gui_info.content
    assert clicks and view.click((0.05, 0.05)) is None  # outside every RoI: nothing
    hit = view.click(((x + w / 2) / 320, (y + h / 2) / 240))
    assert hit["roi"] == 0
    for _ in range(50):
        if zoom.zoom.called:
            break
        time.sleep(0.02)
    zoom.zoom.assert_called_once_with(tuple(view.engine.last["rois"][0]))
    # class-aware starts from the dissertation's configuration HD = RO = FV = WR = 1
    gui.handles["Overlay"].set("class-aware")
    assert set(view.engine.settings.visible) == set(V.CLASS_AWARE) and gui.handles["HD"].value is True
    assert gui.handles["PF"].value is False
    gui.handles["Overlay"].set("SUIM")
    assert view.engine.settings.visible == V.SUIM_CODES
    gui.handles["Classes"].set("5")  # the 5-class head: passed to the model, legend lists its classes
    assert view.engine.settings.suim_classes == 5
    player.overlays[0](2, img, None, None)
    legend = gui.handles["legend"].content
    assert "<b>RI</b>" in legend and "<b>PF</b>" not in legend
    assert f"{100 * view.engine.last['shares']['HD']:.1f}%" in legend
    gui.handles["Enhance only when needed"].set(True)
    assert player.gui_pipeline.value == "gw-clahe"  # an enhancer to switch on and off
    assert player.gates[0](1, scene(level=200)) is False
    player.overlays[0](1, scene(level=200), None, None)
    assert "E-Light" in view.gui_quality.content and "off" in view.gui_quality.content
    # no SUIM model: the SUIM modes are not offered
    gui2 = Gui()
    V.AttentionView(
        SimpleNamespace(gui=gui2, scene=client.scene),
        SimpleNamespace(registry=plain),
        SimpleNamespace(state=PlayerState(), gates=[], overlays=[], geometry=None),
        None,
    )
    assert gui2.handles["Overlay"].options == ("none", "saliency")
    assert any(V.NO_SUIM in (getattr(h, "content", "") or "") for h in gui2.handles.values())


def test_quality_band_follows_the_cards_operating_threshold():
    from app.inference.card import ModelCard, OutputSpec
    from app.inference.classical import FunctionModel
    from app.inference.registry import Registry

    reg = Registry(intra_op_threads=1)
    card = ModelCard(
        id="q-card",
        name="q",
        task="quality",
        kind="classical",
        outputs=[OutputSpec(name="quality", kind="scalar")],
        operating_threshold={"youden_j_real_dev_euvp": 0.31},
    )
    reg.register(card, lambda: FunctionModel(card, lambda img: {"quality": 0.5}), origin="test")
    assert V.quality_band("q-card", None, reg) == pytest.approx((0.31, 0.26, 0.36))
    assert V.quality_band("q-card", 0.6, reg) == pytest.approx((0.6, 0.55, 0.65))  # the user's slider wins
