"""Health, models, infer and metrics endpoints as a client uses them."""

from __future__ import annotations

import base64
import json

import cv2
import numpy as np
from conftest import jpeg_bytes, underwater_image


def test_health_ready_openapi(client):
    assert client.get("/v1/health").json()["status"] == "ok"
    r = client.get("/v1/ready")
    assert r.status_code == 200 and r.json()["checks"]["database"] == "ok"
    spec = client.get("/openapi.json").json()
    for path in (
        "/v1/models",
        "/v1/infer/{model_or_pipeline}",
        "/v1/media",
        "/v1/jobs/{job_id}/results",
        "/v1/metrics/{name}",
    ):
        assert path in spec["paths"], path
    assert client.get("/docs").status_code == 200


def test_models_cards(client):
    cards = client.get("/v1/models").json()
    ids = {c["id"] for c in cards}
    assert {"gw-clahe", "rghs", "ucm", "ms-fusion", "ms-retinex", "uiqm"} <= ids
    one = client.get("/v1/models/rghs").json()
    assert one["task"] == "enhance" and one["outputs"][0]["name"] == "enhanced"
    r = client.get("/v1/models/nope")
    assert r.status_code == 404 and r.headers["content-type"] == "application/problem+json"
    assert "rghs" in r.json()["detail"]
    quality = client.get("/v1/models?task=quality").json()
    assert "uiqm" in {c["id"] for c in quality} and {c["task"] for c in quality} == {"quality"}
    assert "rghs" not in {c["id"] for c in quality}


def test_infer_json_and_png(client):
    img = underwater_image(96, 72)
    r = client.post("/v1/infer/gw-clahe", files={"file": ("x.jpg", jpeg_bytes(img), "image/jpeg")})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["width"] == 96 and body["timings_ms"]["gw-clahe"] >= 0
    png = base64.b64decode(body["images"]["enhanced"].split(",", 1)[1])
    out = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert out.shape == (72, 96, 3)
    r = client.post(
        "/v1/infer/gw-clahe?output=enhanced&format=png", files={"file": ("x.jpg", jpeg_bytes(img), "image/jpeg")}
    )
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR).shape == (72, 96, 3)


def test_infer_pipeline_reports_uiqm_before_after(client):
    img = underwater_image(96, 72)
    r = client.post("/v1/infer/enhance-uiqm?images=false", files={"file": ("x.jpg", jpeg_bytes(img), "image/jpeg")})
    out = r.json()["outputs"]
    assert set(r.json()["timings_ms"]) == {"uiqm-original", "enhance", "uiqm-enhanced"}
    assert out["uiqm_enhanced"] != out["uiqm_original"]
    r2 = client.post(
        '/v1/infer/enhance-uiqm?images=false&params={"enhancer":"ucm"}',
        files={"file": ("x.jpg", jpeg_bytes(img), "image/jpeg")},
    )
    assert r2.status_code == 200 and r2.json()["outputs"]["uiqm_enhanced"] != out["uiqm_enhanced"]


def test_infer_params_and_roi(client):
    img = underwater_image(96, 72)
    files = {"file": ("x.jpg", jpeg_bytes(img), "image/jpeg")}
    r = client.post("/v1/infer/gw-clahe?output=enhanced&format=png&roi=10,20,30,16", files=files)
    assert r.status_code == 200 and r.headers["x-roi"] == "10,20,30,16"
    assert cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR).shape == (16, 30, 3)
    for bad in (
        'params={"nope":1}',
        'params={"clip_limit":-3}',
        "params=notjson",
        "roi=1,2,0,5",
        "roi=a,b,c,d",
        "roi=500,500,10,10",
    ):
        r = client.post(f"/v1/infer/gw-clahe?{bad}", files={"file": ("x.jpg", jpeg_bytes(img), "image/jpeg")})
        assert r.status_code == 422, (bad, r.text)
        assert r.headers["content-type"] == "application/problem+json" and r.json()["detail"]


def test_infer_rejects_bad_images(client):
    img = underwater_image(96, 72)
    data = jpeg_bytes(img)
    cases = {"empty": b"", "truncated": data[: len(data) // 2], "text": b"hello world, not an image\n" * 20}
    for name, payload in cases.items():
        r = client.post("/v1/infer/rghs", files={"file": ("x.jpg", payload, "image/jpeg")})
        assert r.status_code == 415, (name, r.text)
        assert r.json()["status"] == 415 and r.json()["detail"]
    r = client.post("/v1/infer/rghs", data={"nofile": "x"})
    assert r.status_code in (415, 422)
    r = client.post("/v1/infer/rghs", content=b"raw", headers={"content-type": "application/octet-stream"})
    assert r.status_code == 415
    assert client.get("/v1/health").status_code == 200


def test_metrics_endpoint(client):
    a = underwater_image(64, 48)
    b = np.clip(a.astype(int) + 10, 0, 255).astype(np.uint8)
    png = lambda x: cv2.imencode(".png", cv2.cvtColor(x, cv2.COLOR_RGB2BGR))[1].tobytes()  # noqa: E731
    r = client.post("/v1/metrics/psnr", files={"pred": ("a.png", png(a)), "ref": ("b.png", png(b))})
    assert r.status_code == 200, r.text
    mse = np.mean((a.astype(float) - b.astype(float)) ** 2)
    assert abs(r.json()["values"]["psnr"] - 10 * np.log10(255**2 / mse)) < 1e-6
    r = client.post("/v1/metrics/uiqm", files={"file": ("a.png", png(a))})
    v = r.json()["values"]
    assert abs(v["uiqm"] - (0.0282 * v["uicm"] + 0.2953 * v["uism"] + 3.5753 * v["uiconm"])) < 1e-9
    assert client.post("/v1/metrics/psnr", files={"pred": ("a.png", png(a))}).status_code == 422
    assert client.post("/v1/metrics/nope", files={"file": ("a.png", png(a))}).status_code == 404
    small = np.zeros((10, 10, 3), np.uint8)
    assert (
        client.post("/v1/metrics/psnr", files={"pred": ("a.png", png(a)), "ref": ("b.png", png(small))}).status_code
        == 422
    )
    assert json.loads(client.get("/v1/metrics").text)["psnr"] == ["pred", "ref"]


def test_write_endpoints_need_token_when_configured(tmp_path):
    from fastapi.testclient import TestClient

    from app.core.config import Settings
    from app.main import create_app

    s = Settings(data_dir=tmp_path / "d", dashboard=False, api_token="s3cret")
    with TestClient(create_app(s)) as c:
        files = {"file": ("x.jpg", jpeg_bytes(underwater_image(32, 32)), "image/jpeg")}
        r = c.post("/v1/infer/gw-clahe", files=files)
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert c.post("/v1/media", files=files, headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert c.post("/v1/infer/gw-clahe", files=files, headers={"Authorization": "Bearer s3cret"}).status_code == 200
        assert c.get("/v1/models").status_code == 200  # reads stay open
