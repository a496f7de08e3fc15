"""The player's default live look (best real-dev-measured enhancer within the live budget, named
in the panel and on the frame) and its per-class mask toggles (no browser)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel
from app.inference.registry import Registry
from app.metrics.segmentation import SUIM_CODES, suim_to_rgb
from app.pipeline import live_look
from app.pipeline.registry import Pipelines
from app.render.overlay import MaskAnnotator
from app.render.processed import processed_view

ROOT = Path(__file__).resolve().parents[2]
MEASURED = ROOT / "app" / "systems" / "enhancement" / "measured.json"


@pytest.fixture(scope="module")
def shipped():
    reg = Registry(intra_op_threads=1)
    return reg, Pipelines(reg)


def test_default_look_is_the_best_measured_enhancer_within_the_live_budget(shipped):
    reg, pipes = shipped
    look = live_look.choose(reg, pipes.ids())
    assert look is not None
    # every enhancer with its own pipeline and a real-dev PSNR on its card; none beats the default
    rivals = [
        (live_look.real_dev_quality(c), live_look.live_ms(c), c.id) for c in reg.cards("enhance") if c.id in pipes.ids()
    ]
    rivals = [(q[0], ms, mid) for q, ms, mid in rivals if q is not None]
    assert len(rivals) >= 6  # the five classical baselines + the learned enhancers
    in_budget = [r for r in rivals if r[1] is None or r[1] <= live_look.LIVE_BUDGET_MS]
    assert look.psnr == max(r[0] for r in in_budget) and look.pipeline == max(in_budget)[2]
    assert look.ms is None or look.ms <= live_look.LIVE_BUDGET_MS
    # read independently of the rule: the classical numbers of measured.json are all below it,
    # gw-clahe (the old pink default) by more than 5 dB
    measured = json.loads(MEASURED.read_text())
    classical = {k: v["euvp-real-dev-11"]["psnr"]["mean"] for k, v in measured.items() if not k.startswith("_")}
    assert classical["gw-clahe"] == pytest.approx(17.8762)
    assert all(look.psnr >= p for p in classical.values())
    assert look.pipeline != "gw-clahe" and look.psnr - classical["gw-clahe"] > 5.0
    assert look.name in look.markdown() and f"{look.psnr:.2f} dB" in look.markdown()


def _enhancer(mid: str, psnr: float, ms: float | None = None) -> tuple[ModelCard, object]:
    extra = {"precision_comparison": {"fp32": {"ms_per_frame": ms}}} if ms is not None else {}
    card = ModelCard(
        id=mid,
        name=f"enhancer {mid}",
        task="enhance",
        kind="classical",
        outputs=[OutputSpec(name="enhanced", kind="image")],
        metrics={"euvp-real-dev-11": {"psnr": {"mean": psnr}, "ssim": {"mean": 0.7}}},
        **extra,
    )
    return card, (lambda c=card: FunctionModel(c, lambda img: {"enhanced": img}))


def test_a_better_model_over_the_live_budget_gives_way_and_the_reason_is_shown():
    reg = Registry(builtin=False)
    for card, loader in (
        _enhancer("slow-good", 24.0, ms=400.0),
        _enhancer("fast-ok", 21.0, ms=20.0),
        _enhancer("classical", 19.0),
        _enhancer("unmeasured", 0.0),
    ):
        reg.register(card, loader)
    reg._entries["unmeasured"].card.metrics.clear()  # no real-dev number: never a candidate
    ids = ["slow-good", "fast-ok", "classical", "unmeasured"]
    look = live_look.choose(reg, ids)
    assert (look.pipeline, look.psnr, look.ms) == ("fast-ok", 21.0, 20.0)
    assert "slow-good 24.00 dB needs 400 ms" in look.why and "needs 400 ms" in look.markdown()
    assert live_look.choose(reg, ids, budget_ms=1000).pipeline == "slow-good"
    assert live_look.choose(reg, ids, budget_ms=10).pipeline == "classical"  # no timing: not held back
    assert live_look.choose(reg, ["fast-ok"]).pipeline == "fast-ok"  # only models with a pipeline count
    assert live_look.choose(reg, ["unmeasured"]) is None


# -- per-class mask toggles ----------------------------------------------------------------------
def suim_frame(h: int = 240, w: int = 320):
    labels = np.zeros((h, w), np.uint8)
    labels[:, :100] = SUIM_CODES.index("HD")
    labels[:, 220:] = SUIM_CODES.index("FV")
    classes = [
        {"code": c, "rgb": list(rgb), "share": s}
        for c, rgb, s in (("BW", (0, 0, 0), 1 / 3), ("HD", (0, 0, 255), 1 / 3), ("FV", (255, 255, 0), 1 / 3))
    ]
    return np.full((h, w, 3), 60, np.uint8), {"mask": suim_to_rgb(labels), "classes": classes}


SPECS = {"mask": SimpleNamespace(kind="mask"), "classes": SimpleNamespace(kind="json")}


def test_hidden_mask_classes_are_not_drawn_nor_listed():
    frame, out = suim_frame()
    shown, name, _ = processed_view(frame, out, SPECS)
    assert name == "mask overlay"
    assert shown[150, 10, 2] > 150 and shown[150, 300, 0] > 150  # HD blue, FV yellow blended
    hid, _, _ = processed_view(frame, out, SPECS, hidden={"HD"})
    assert (hid[:, :100] == 60).all()  # HD hidden: the frame shows through
    assert (hid[150, 300] == shown[150, 300]).all()  # FV still drawn
    both, _, _ = processed_view(frame, out, SPECS, hidden={"HD", "FV", "BW"})
    assert (both == frame).all()  # nothing drawn, and the legend lists no class
    one = MaskAnnotator().annotate(frame, out["mask"], out["classes"], hidden={"FV"})
    without = out["mask"].copy()
    without[:, 220:] = 0  # the same mask with no FV pixels and no FV row: hiding FV is exactly that
    same = MaskAnnotator().annotate(frame, without, out["classes"][:2])
    assert (one == same).all() and (one != MaskAnnotator().annotate(frame, out["mask"], out["classes"])).any()


# -- the view glue, against a minimal fake GUI ---------------------------------------------------
class Handle:
    def __init__(self, label=None, value=None, **kw) -> None:
        self.label, self.value, self.visible, self.content, self.callbacks = label, value, True, "", []
        self.options, self.hint, self.marks, self.max = kw.get("options", ()), kw.get("hint"), None, 1
        self.visible = kw.get("visible", True)

    def on_update(self, fn):
        self.callbacks.append(fn)
        return fn

    on_click = on_update

    def set(self, value) -> None:
        self.value = value
        for fn in self.callbacks:
            fn(None)

    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


class Gui:
    def __init__(self) -> None:
        self.handles: dict[str, Handle] = {}

    def add_folder(self, label, **kw):
        h = Handle(label, visible=kw.get("visible", True))
        self.handles[f"folder:{label}"] = h
        return h

    def __getattr__(self, name):
        if not name.startswith("add_"):
            raise AttributeError(name)

        def add(*args, **kw):
            label = kw.pop("label", args[0] if args else None)
            args = args[1:]
            if name in ("add_markdown", "add_html"):
                h = Handle(name)
                h.content = label
                self.handles[f"{name}:{len(self.handles)}"] = h
                return h
            value = kw.pop("initial_value", args[-1] if args and not isinstance(args[-1], (list, tuple)) else None)
            options = tuple(args[0]) if args and isinstance(args[0], (list, tuple)) else ()
            h = Handle(label, value, options=options, **kw)
            self.handles[str(label)] = h
            return h

        return add


def test_player_defaults_to_the_look_names_it_and_toggles_mask_classes(shipped):
    from app.views.player import Player

    reg, pipes = shipped
    gui = Gui()
    client = SimpleNamespace(gui=gui, client_id=1, scene=SimpleNamespace(set_background_image=lambda *a, **k: None))
    svc = SimpleNamespace(
        registry=reg,
        pipelines=pipes,
        media=SimpleNamespace(list=lambda: [], get=lambda _i: None),
        streams=SimpleNamespace(list=lambda: [], get=lambda _i: None),
        recorders={},
    )
    player = Player(client, svc, None)
    try:
        look = live_look.choose(reg, pipes.ids())
        assert player.state.pipeline == look.pipeline == player.gui_pipeline.value
        assert f"**{look.name}**" in player.gui_look.content
        # a mask output shows the per-class toggles; unchecking hides the class and redraws
        player.outputs_changed({"mask": "mask", "classes": "json"})
        assert player.gui_mask_folder.visible
        assert set(player.gui_classes) == set(SUIM_CODES)
        player.state.dirty = False
        gui.handles["HD Human divers"].set(False)
        assert player.state.hidden == frozenset({"HD"}) and player.state.dirty
        assert "text-decoration:line-through" in player.gui_mask_legend.content
        gui.handles["HD Human divers"].set(True)
        assert player.state.hidden == frozenset()
        player.outputs_changed({"enhanced": "image"})
        assert not player.gui_mask_folder.visible and player.gui_output.options == ["(auto)", "enhanced"]
        for _ in range(100):  # the loop found no media and says so
            if "No media" in player.gui_status.content:
                break
            time.sleep(0.02)
        assert "No media" in player.gui_status.content
    finally:
        player.close()
