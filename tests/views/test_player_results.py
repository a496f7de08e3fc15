"""What the player draws and reports for each result type (no browser): the overlay module's
annotators, the processed view per output kind, the stage table, source labels and the
first-use model preparation."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from app.inference.card import ModelCard, OutputSpec
from app.render.overlay import MaskAnnotator, TokenAnnotator, VectorAnnotator, annotate_results
from app.views import model_prep
from app.views.frame_view import processed_view, short_source, timing_table


def spec(kind: str) -> OutputSpec:
    return OutputSpec(name="x", kind=kind)


def scene(h: int = 120, w: int = 160) -> np.ndarray:
    return np.full((h, w, 3), 60, np.uint8)


BOX = {"label": "diver", "score": 0.98, "box": [40, 30, 60, 50]}


def test_boxes_only_pipeline_shows_the_frame_with_its_boxes():
    img = scene()
    out, name, is_image = processed_view(img, {"boxes": [BOX]}, {"boxes": spec("boxes")})
    assert name == "results" and not is_image  # no UIQM on a detection view
    assert tuple(out[30, 70]) == (255, 64, 64)  # the top edge in the first palette colour
    assert tuple(out[55, 70]) == (60, 60, 60)  # inside untouched
    assert not (img != 60).any()  # the frame itself is not drawn on


def test_no_results_no_processed_view():
    assert processed_view(scene(), {"uiqm": 2.0}, {"uiqm": spec("scalar")}) == (None, None, False)


def test_boxes_are_drawn_on_an_image_output_of_the_frame_size_only():
    img = scene()
    enhanced = np.full_like(img, 200)
    out, name, is_image = processed_view(
        img, {"enhanced": enhanced, "rois": [BOX]}, {"enhanced": spec("image"), "rois": spec("boxes")}
    )
    assert name == "enhanced" and is_image and tuple(out[30, 70]) == (255, 64, 64)
    big = np.full((240, 320, 3), 200, np.uint8)  # a super-resolved output: boxes would be misplaced
    out, _, _ = processed_view(img, {"sr": big, "rois": [BOX]}, {"sr": spec("image"), "rois": spec("boxes")})
    assert (out == 200).all()


def test_mask_is_a_layer_with_a_legend_unless_chosen_as_the_output():
    img = scene()
    mask = np.zeros_like(img)
    mask[:, :80] = (0, 0, 255)  # HD on the left half
    classes = [{"code": "BW", "rgb": [0, 0, 0], "share": 0.5}, {"code": "HD", "rgb": [0, 0, 255], "share": 0.5}]
    specs = {"mask": spec("mask"), "classes": spec("json")}
    out, name, is_image = processed_view(img, {"mask": mask, "classes": classes}, specs)
    assert name == "mask overlay" and not is_image
    r, g, b = out[100, 20].astype(int)
    assert b > r + 60 and b > g + 60  # blue blended over the frame: the frame still shows through
    assert tuple(out[100, 120]) == (60, 60, 60)  # background class: the frame
    assert (out[5:40, -60:] != 60).any()  # the legend in the top-right corner
    raw, name, _ = processed_view(img, {"mask": mask, "classes": classes}, specs, choice="mask")
    assert name == "mask" and tuple(raw[100, 20]) == (0, 0, 255)


def test_legend_lists_only_present_classes():
    img = scene()
    one = MaskAnnotator().legend(img, [{"code": "HD", "rgb": [0, 0, 255], "share": 0.3}])
    two = MaskAnnotator().legend(
        img, [{"code": "HD", "rgb": [0, 0, 255], "share": 0.3}, {"code": "RO", "rgb": [255, 0, 0], "share": 0.001}]
    )
    assert (one == two).all()  # a class under 0.5 % is not listed
    assert (one[..., 2] == 255).sum() > 20  # the HD swatch


def test_saliency_map_becomes_a_heat_layer():
    img = scene()
    sal = np.zeros(img.shape[:2], np.float32)
    sal[:, 80:] = 1.0
    out, name, _ = processed_view(img, {"saliency": sal}, {"saliency": spec("score_map")})
    assert name == "saliency overlay"
    assert out[60, 120, 0] > out[60, 20, 0] + 50  # JET: hot (red) where salient, blue where not


def test_gesture_tokens_and_servo_vector():
    img = scene(240, 320)
    tokens = {
        "left": {"token": "ok", "confidence": 0.97},
        "right": None,
        "hands": [{"token": "ok", "confidence": 0.97, "handedness": "Left", "box": [20, 40, 80, 120]}],
    }
    out = TokenAnnotator().annotate(img, tokens, {"state": "IDLE", "partial": ""})
    assert tuple(out[40, 50]) == (64, 200, 255) and (out[200:215] != 60).any()  # hand box, bottom line
    right = VectorAnnotator().annotate(img, 1.0, 0.0, 0.0, "tracking")
    left = VectorAnnotator().annotate(img, -1.0, 0.0, 0.0, "tracking")
    assert (right[118:123, 190:235] == (90, 220, 120)).all(axis=2).any()  # arrow towards +x
    assert not (right[118:123, 85:130] == (90, 220, 120)).all(axis=2).any()
    assert (left[118:123, 85:130] == (90, 220, 120)).all(axis=2).any()
    _, drawn = annotate_results(
        img,
        {"yaw": 0.5, "pitch": 0.1, "surge": 0.2, "state": "tracking", "boxes": [BOX], "tokens": tokens},
        layers=False,
    )
    assert drawn == ["boxes", "tokens", "yaw", "pitch", "surge"]


def test_timing_table_rows():
    t = timing_table({"recognize": 12.0, "decode": 0.1}, {"original": 1.5}, 0.4, {}, {}, [])
    assert t.count("decode") == 2 and "| frame decode | 0.4 ms |" in t and "| decode | 0.1 ms |" in t
    assert "UIQM processed" not in t
    first = timing_table({"ddd": 14917.4}, {}, 0.3, {}, {"ddd": 14.6}, ["ddd"])
    assert "14917" not in first  # preparation is never shown as inference
    assert "includes preparing ddd" in first and "| prepare ddd (backend selection, once) | 14.6 s |" in first


def test_short_source_keeps_both_ends():
    url = "rtsp://camera.local:8554/some/very/long/path/to/the/stream/main"
    s = short_source(url)
    assert len(s) <= 41 and s.startswith("rtsp://") and s.endswith("…/main")
    assert short_source("udp://0.0.0.0:5600") == "udp://0.0.0.0:5600"


class SlowOnnx:
    """An ONNX-like model whose runner takes `delay` s to build (backend selection stand-in)."""

    def __init__(self, delay: float) -> None:
        self.delay, self._runner = delay, None

    @property
    def loaded(self) -> bool:
        return self._runner is not None

    def runner(self):
        if self._runner is None:
            time.sleep(self.delay)
            self._runner = object()
        return self._runner

    def predict(self, image, **_):
        self.runner()
        return {"enhanced": image}


def slow_registry(delay: float = 0.3):
    from app.inference.registry import Registry

    reg = Registry(builtin=False)
    card = ModelCard(
        id="slow-net", name="slow", task="enhance", kind="onnx", outputs=[OutputSpec(name="enhanced", kind="image")]
    )
    reg.register(card, lambda: SlowOnnx(delay))
    return reg


def test_model_prep_finds_and_prepares_first_use_models():
    reg = slow_registry(0.2)
    run = SimpleNamespace(spec=SimpleNamespace(stages=[SimpleNamespace(model="slow-net", params={})]), stages=[])
    assert model_prep.run_models(run, reg) == ["slow-net"]
    assert model_prep.unprepared(reg, ["slow-net", "unknown"]) == ["slow-net"]
    assert model_prep.preparing_now(reg) == []
    seconds = model_prep.prepare(reg, "slow-net")
    assert seconds >= 0.2 and model_prep.unprepared(reg, ["slow-net"]) == []


def test_model_prep_sees_a_model_that_a_stage_loads_itself():
    reg = slow_registry(0.5)
    t = threading.Thread(target=lambda: reg.get("slow-net").predict(scene()))
    t.start()
    for _ in range(100):
        if model_prep.preparing_now(reg):
            break
        time.sleep(0.01)
    assert model_prep.preparing_now(reg) == ["slow-net"]
    t.join()
    assert model_prep.preparing_now(reg) == []


@pytest.mark.parametrize("kind", ["classical", "pipeline"])
def test_non_onnx_models_need_no_preparation(kind):
    from app.inference.registry import Registry

    reg = Registry(builtin=False)
    card = ModelCard(id="fast", name="fast", task="enhance", kind=kind, outputs=[OutputSpec(name="e", kind="image")])
    reg.register(card, lambda: SlowOnnx(0.0))
    assert model_prep.unprepared(reg, ["fast"]) == []


def test_job_line_shows_the_assembling_phase_with_its_own_progress():
    from app.views.jobs_panel import describe_job

    class Jobs:
        def __init__(self, phase):
            self._phase = phase

        def phase(self, _j):
            return self._phase

        def eta_s(self, _j):
            return 4.0

    job = SimpleNamespace(id="j1", pipeline="gw-clahe", status="running", frames_done=180, frames_total=180, error=None)
    text, p = describe_job(job, Jobs(("assembling video", 0.25)))
    assert "**assembling video** 25%" in text and "180/180" in text and p == 0.25
    job.frames_done = 90
    text, p = describe_job(job, Jobs(("processing frames", None)))
    assert "frames 90/180" in text and "ETA 4 s" in text and p == 0.5
    job.status, job.frames_done = "done", 180
    text, p = describe_job(job, Jobs((None, None)))
    assert text.startswith("`j1` **gw-clahe** — done") and p == 1.0


def test_one_channel_image_output_is_shown_as_a_map_without_uiqm():
    img = scene()
    sal = np.zeros(img.shape[:2], np.uint8)
    sal[:, 80:] = 255
    out, name, is_image = processed_view(img, {"saliency": sal}, {"saliency": spec("image")})
    assert name == "saliency overlay" and not is_image and out[60, 120, 0] > out[60, 20, 0] + 50
