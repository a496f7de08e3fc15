"""The restoration panel's pure functions: enhancer comparison and the SESR view outputs."""

import numpy as np
import pytest

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel
from app.inference.registry import Registry
from app.pipeline.registry import Pipelines
from app.views.restoration_view import compare_enhancers, enhancers, saliency_heat, sesr_models, sesr_outputs
from tests.conftest import underwater_image


def _fake_sesr(scale: int):
    card = ModelCard(
        id=f"fake-sesr-{scale}x",
        name="fake SESR",
        task="sesr",
        kind="classical",
        scale=scale,
        outputs=[
            OutputSpec(name="enhanced_lr", kind="image"),
            OutputSpec(name="sesr", kind="image"),
            OutputSpec(name="saliency", kind="score_map", dtype="float32", value_range=(0, 1)),
        ],
    )

    def fn(img):
        h, w = img.shape[:2]
        sal = np.zeros((h, w), np.float32)
        sal[: h // 2] = 1.0
        return {"enhanced_lr": 255 - img, "sesr": np.repeat(np.repeat(img, scale, 0), scale, 1), "saliency": sal}

    return card, (lambda: FunctionModel(card, fn))


@pytest.fixture()
def pipes():
    reg = Registry(intra_op_threads=1)
    for s in (4, 2):
        reg.register(*_fake_sesr(s), origin="test")
    return Pipelines(reg)


def test_enhancer_lists_and_sesr_models_are_sorted(pipes):
    learned, classical = enhancers(pipes.registry)
    assert classical[0] == "gw-clahe" and set(classical) <= {"gw-clahe", "ms-fusion", "rghs", "ucm", "ms-retinex"}
    assert not set(learned) & set(classical)
    sesr = sesr_models(pipes.registry)
    assert sesr.index("fake-sesr-2x") < sesr.index("fake-sesr-4x")  # by scale


def test_compare_enhancers_side_by_side_with_uiqm(pipes):
    img = underwater_image(96, 64)
    r = compare_enhancers(pipes, img, "gw-clahe", "ucm")
    assert r["image"].shape == (64, 2 * 96 + 4, 3)
    assert set(r["models"]) == {"gw-clahe", "ucm"}
    for v in r["models"].values():
        assert v["ms"] >= 0 and np.isfinite(v["uiqm"])
    assert r["models"]["gw-clahe"]["uiqm"] != r["input_uiqm"]  # it really ran the enhancer


def test_sesr_outputs_sizes_and_heat(pipes):
    img = underwater_image(40, 30)
    r = sesr_outputs(pipes, img, "fake-sesr-4x")
    assert r["enhanced_lr"].shape == (30, 40, 3) and r["sesr"].shape == (120, 160, 3)
    assert np.array_equal(r["enhanced_lr"], 255 - img)
    heat = r["saliency"]
    assert heat.shape == (30, 40, 3)
    assert heat[0, 0, 0] > 100 and heat[0, 0, 2] < 100  # salient half is red in JET
    assert heat[-1, 0, 2] > 100 and heat[-1, 0, 0] < 100  # background is blue


def test_saliency_heat_accepts_uint8():
    assert saliency_heat(np.full((2, 2), 255, np.uint8)).shape == (2, 2, 3)


class _Handle:
    def __init__(self, value=None):
        self.value, self.content, self.image, self.visible = value, "", None, False


def _panel(pipes, current):
    """The panel's button handlers on stand-in GUI handles (no viser server needed)."""
    import threading
    from types import SimpleNamespace

    from app.views.restoration_view import RestorationPanel

    p = object.__new__(RestorationPanel)
    p.svc = SimpleNamespace(pipelines=pipes, registry=pipes.registry)
    p.player = SimpleNamespace(current=current)
    p._lock, p.last = threading.Lock(), {}
    p.gui_a, p.gui_b = _Handle("gw-clahe"), _Handle("ucm")
    p.gui_cmp_info, p.gui_cmp_img = _Handle(), _Handle()
    p.gui_sesr_model, p.gui_sesr_info = _Handle("fake-sesr-2x"), _Handle()
    p.gui_lr, p.gui_hr, p.gui_sal = _Handle(), _Handle(), _Handle()
    return p


def test_panel_buttons_report_no_media_errors_and_results(pipes):
    p = _panel(pipes, None)
    assert p.compare() is None and "Open a media item" in p.gui_cmp_info.content
    assert p.sesr() is None and "Open a media item" in p.gui_sesr_info.content

    frame = underwater_image(40, 30)
    p = _panel(pipes, (7, frame))
    r = p.compare()
    assert r is not None and p.gui_cmp_img.visible and p.gui_cmp_info.content.startswith("frame 7")
    r = p.sesr()
    assert r["sesr"].shape == (60, 80, 3) and p.gui_hr.visible and "80×60" in p.gui_sesr_info.content

    p.gui_sesr_model.value = "no-such-model"
    assert p.sesr() is None and p.gui_sesr_info.content.startswith("⚠️")


def test_compare_all_has_input_classical_and_learned_rows_with_uiqm(pipes):
    from app.views.restoration_view import compare_all

    img = underwater_image(48, 36)
    r = compare_all(pipes, img)
    learned, classical = enhancers(pipes.registry)
    assert list(r["rows"]) == ["input", *classical, *learned]
    assert r["reference"] is False and "psnr" not in r["rows"]["input"]
    assert r["rows"]["input"]["uiqm"] == round(float(uiqm_of(img)), 3)
    for rid in ["input", *classical, *learned]:
        assert f"| {rid} |" in r["table"]
    n = len(r["rows"])
    assert r["image"].shape[1] == 4 * (round(48 * 160 / 36) + 4) and r["image"].shape[0] == -(-n // 4) * 164


def test_compare_all_with_a_reference_scores_psnr_ssim_and_sesr_lr(pipes):
    from app.views.restoration_view import compare_all

    img = underwater_image(40, 30)
    r = compare_all(pipes, img, reference=img, sesr=True)
    assert r["reference"] and r["rows"]["input"]["psnr"] == 100.0 and r["rows"]["input"]["ssim"] == 1.0
    # the fake SESR's LR output is the negative image: far from the reference
    assert r["rows"]["fake-sesr-2x:enhanced_lr"]["psnr"] < 15 and "PSNR" in r["table"]
    assert r["rows"]["gw-clahe"]["psnr"] < 100.0


def test_reference_for_paired_layouts(tmp_path):
    from app.views.restoration_view import reference_for

    for a, b in (("distorted", "reference"), ("lrd", "hr")):
        (tmp_path / a).mkdir()
        (tmp_path / b).mkdir()
        (tmp_path / a / "x.jpg").write_bytes(b"x")
        assert reference_for(tmp_path / a / "x.jpg") is None  # no partner yet
        (tmp_path / b / "x.jpg").write_bytes(b"x")
        assert reference_for(tmp_path / a / "x.jpg") == tmp_path / b / "x.jpg"
    assert reference_for(tmp_path / "x.jpg") is None and reference_for(None) is None


def test_panel_compare_all_button(pipes):
    frame = underwater_image(40, 30)
    p = _panel(pipes, (3, frame))
    p.gui_all_sesr, p.gui_all_info, p.gui_all_img = _Handle(False), _Handle(), _Handle()
    r = p.compare_all()
    assert r is not None and p.gui_all_img.visible
    assert p.gui_all_info.content.startswith("frame 3 · no reference") and "| ucm |" in p.gui_all_info.content
    p = _panel(pipes, None)
    p.gui_all_sesr, p.gui_all_info, p.gui_all_img = _Handle(False), _Handle(), _Handle()
    assert p.compare_all() is None and "Open a media item" in p.gui_all_info.content


def uiqm_of(img):
    from app.metrics.uiqm import uiqm

    return uiqm(img)["uiqm"]
