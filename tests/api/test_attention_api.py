"""REST for the attention models and pipelines (issue #7): task filtering, saliency as an 8-bit PNG,
SUIM masks as PNG, roi-enhance / roi-sesr / on-demand-enhance, problem+json errors.

Learned models are small fakes with the real output contracts (tests/attention_fakes.py); the
shipped-weights folder is replaced by an empty one so the test does not change when they land."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from attention_fakes import object_box, register_fakes
from conftest import jpeg_bytes, underwater_image

from app.metrics.segmentation import SUIM_CODES, rgb_to_suim

PROBLEM = "application/problem+json"


@pytest.fixture()
def api(settings, tmp_path, monkeypatch):
    from fastapi.testclient import TestClient

    import app.inference.registry as reg
    from app.main import create_app
    from app.services import Services

    monkeypatch.setattr(reg, "SHIPPED_MODELS_DIR", tmp_path / "no-shipped-models")
    svc = Services.create(settings, start_jobs=False)
    register_fakes(svc.registry)
    with TestClient(create_app(settings, services=svc)) as c:
        yield c
    svc.close()


def upload(img: np.ndarray) -> dict:
    return {"file": ("x.jpg", jpeg_bytes(img), "image/jpeg")}


def png(content: bytes, flags=cv2.IMREAD_UNCHANGED) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(content, np.uint8), flags)


def test_models_filtered_by_task(api):
    ids = lambda task: {c["id"] for c in api.get(f"/v1/models?task={task}").json()}  # noqa: E731
    assert ids("saliency") == {"svam-net", "svam-net-light", "spectral-residual"}
    assert "suim-net-rsb" in ids("segment") and ids("segment") <= {"suim-net-rsb", "suim-net-vgg", "suim-mobilenetv2"}
    assert ids("quality") == {"e-light", "uiqm"}
    r = api.get("/v1/models?task=astrology")
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM and "task" in r.json()["detail"]


@pytest.mark.parametrize("model", ["svam-net", "svam-net-light", "spectral-residual"])
def test_saliency_as_8bit_png(api, model):
    img = underwater_image(96, 72)
    r = api.post(f"/v1/infer/{model}?output=saliency", files=upload(img))
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    sal = png(r.content)
    assert sal.shape == (72, 96) and sal.dtype == np.uint8 and sal.max() == 255
    if model != "spectral-residual":  # the fake object, exactly
        x, y, w, h = object_box(96, 72)
        assert sal[y + h // 2, x + w // 2] == 255 and sal[2, 2] == 0
        assert (sal == 255).sum() == w * h


def test_suim_mask_as_png_with_official_codes(api):
    img = underwater_image(100, 60)
    r = api.post("/v1/infer/suim-net-rsb?output=mask", files=upload(img))
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    mask = cv2.cvtColor(png(r.content), cv2.COLOR_BGR2RGB)
    labels = rgb_to_suim(mask)
    assert labels[30, 5] == SUIM_CODES.index("HD") and tuple(mask[30, 5]) == (0, 0, 255)
    assert (labels == SUIM_CODES.index("HD")).mean() == pytest.approx(0.3)
    ok = api.post('/v1/infer/suim-net-rsb?output=mask&params={"classes": 5}', files=upload(img))
    assert ok.status_code == 200
    bad = api.post('/v1/infer/suim-net-rsb?params={"classes": 3}', files=upload(img))
    assert bad.status_code == 422 and bad.headers["content-type"] == PROBLEM and "classes" in bad.json()["detail"]


def test_quality_json(api):
    img = underwater_image(64, 48)
    r = api.post("/v1/infer/e-light", files=upload(img))
    assert r.status_code == 200
    assert r.json()["outputs"]["quality"] == pytest.approx(
        cv2.imdecode(np.frombuffer(jpeg_bytes(img), np.uint8), cv2.IMREAD_COLOR).mean() / 255, abs=1e-6
    )


def test_roi_enhance_uses_the_learned_saliency_and_returns_rois(api):
    img = underwater_image(160, 120)
    r = api.post("/v1/infer/roi-enhance", files=upload(img))
    assert r.status_code == 200, r.text
    body = r.json()
    (roi,) = body["outputs"]["rois"]
    x, y, w, h = object_box(160, 120)
    rx, ry, rw, rh = roi["box"]
    assert rx <= x and ry <= y and rx + rw >= x + w - 2 and ry + rh >= y + h - 2  # padded object box
    assert 0 < body["outputs"]["enhanced_share"] < 0.5
    assert set(body["images"]) == {"enhanced", "saliency"}
    sal = api.post("/v1/infer/roi-enhance?output=saliency", files=upload(img))
    assert sal.headers["content-type"] == "image/png" and png(sal.content).shape == (120, 160)
    # naming a saliency model that is not installed is a 422, not a 500
    params = json.dumps({"roi-enhance": {"saliency": "nope"}})
    bad = api.post(f"/v1/infer/roi-enhance?params={params}", files=upload(img))
    assert bad.status_code == 422 and bad.headers["content-type"] == PROBLEM and "nope" in bad.json()["detail"]


def test_roi_sesr_and_on_demand_enhance(api):
    img = underwater_image(160, 120)
    r = api.post("/v1/infer/roi-sesr", files=upload(img))
    assert r.status_code == 200, r.text
    roi = r.json()["outputs"]["roi"]
    assert roi["model"] and roi["scale"] >= 2
    x, y, w, h = object_box(160, 120)
    rx, ry, rw, rh = roi["box"]  # the fake object, padded by 10 %
    assert rx <= x and ry <= y and rx + rw >= x + w - 2 and ry + rh >= y + h - 2 and rw * rh < 160 * 120 / 4
    dark = (img // 4).astype(np.uint8)
    r = api.post("/v1/infer/on-demand-enhance?images=false", files=upload(dark))
    out = dark_out = r.json()["outputs"]
    assert out["enhancing"] == 1 and out["quality"] < 0.45  # E-Light picked over UIQM
    bright = np.full_like(img, 220)
    out = api.post("/v1/infer/on-demand-enhance?images=false", files=upload(bright)).json()["outputs"]
    assert out["enhancing"] == 0 and out["quality"] > 0.55
    uiqm = api.post(
        '/v1/infer/on-demand-enhance?images=false&params={"on-demand-enhance": {"quality": "uiqm"}}', files=upload(dark)
    ).json()["outputs"]
    assert uiqm["quality"] != pytest.approx(dark_out["quality"])  # UIQM's own scale


def test_errors_are_problem_json(api):
    img = underwater_image(64, 48)
    for url, status in [
        ("/v1/infer/svam-net-large", 404),
        ("/v1/infer/svam-net?output=nope", 422),
        ("/v1/infer/e-light?output=quality&format=png", 422),
        ('/v1/infer/svam-net?params={"bogus": 1}', 422),
        ("/v1/infer/svam-net?format=png", 422),
    ]:
        r = api.post(url, files=upload(img))
        assert r.status_code == status, (url, r.text)
        assert r.headers["content-type"] == PROBLEM and r.json()["detail"], url
