"""The body limit on every route: chunked bodies (no Content-Length) over the limit get 413
problem+json on every upload route, JSON included; multipart spools stay inside the data dir."""

from __future__ import annotations

import tempfile

import cv2
import numpy as np
import pytest
from conftest import underwater_image
from fastapi.testclient import TestClient

BOUNDARY = "limitboundary"


def _client(tmp_path, **kw):
    from app.core.config import Settings
    from app.main import create_app

    kw = {"max_upload_mb": 1.0, "max_body_mb": 0.25, **kw}
    return TestClient(create_app(Settings(data_dir=tmp_path / "data", dashboard=False, intra_op_threads=1, **kw)))


def _chunked_multipart(field: str, total: int, chunk: int = 64 * 1024):
    """A multipart body streamed as a generator (so it goes out chunked, without Content-Length)."""

    def gen():
        yield (
            f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="{field}"; filename="big.png"\r\n'
            "Content-Type: image/png\r\n\r\n"
        ).encode()
        sent = 0
        while sent < total:
            yield b"\0" * chunk
            sent += chunk
        yield f"\r\n--{BOUNDARY}--\r\n".encode()

    return gen()


def _chunked(total: int, chunk: int = 64 * 1024, head: bytes = b""):
    def gen():
        yield head
        sent = 0
        while sent < total:
            yield b" " * chunk
            sent += chunk

    return gen()


def _upload_routes(app) -> list[tuple[str, str, str]]:
    """(method, path, first file field) of every route whose spec declares a multipart body."""
    import re

    out = []
    for path, ops in app.openapi()["paths"].items():
        for method, op in ops.items():
            mp = op.get("requestBody", {}).get("content", {}).get("multipart/form-data")
            if mp:
                field = next(iter(mp["schema"]["properties"]))
                out.append((method.upper(), re.sub(r"\{[^}]+\}", "x", path), field))
    return out


def test_chunked_upload_over_the_limit_is_413_on_every_upload_route(tmp_path):
    with _client(tmp_path) as c:
        c.app.state.services.pipelines  # noqa: B018 - services are up
        routes = _upload_routes(c.app)
        assert {
            "/v1/media",
            "/v1/infer/x",
            "/v1/metrics/x",
            "/v1/datasets/import",
            "/v1/pose/relative",
            "/v1/pose/sfm",
            "/v1/gestures/recognize",
            "/v1/follow/detect",
        } <= {p for _, p, _ in routes}
        sid = c.post("/v1/follow/sessions", json={"detector": "ddd"}).json()["id"]
        ds = c.post("/v1/datasets", json={"name": "d", "task": "suim"}).json()["id"]
        for method, path, field in routes:
            path = path.replace("/sessions/x/", f"/sessions/{sid}/").replace("/datasets/x/", f"/datasets/{ds}/")
            path = path.replace("/infer/x", "/infer/gw-clahe").replace("/metrics/x", "/metrics/psnr")
            r = c.request(
                method,
                path,
                content=_chunked_multipart(field, 3 * 1024 * 1024),
                headers={"content-type": f"multipart/form-data; boundary={BOUNDARY}"},
            )
            assert r.status_code == 413, (path, r.status_code, r.text[:200])
            assert r.headers["content-type"] == "application/problem+json" and r.json()["detail"]
        assert not list((tmp_path / "data" / "tmp").iterdir())  # nothing left behind
        assert c.get("/v1/health").status_code == 200


def test_declared_length_over_the_limit_is_refused_before_reading(tmp_path):
    with _client(tmp_path) as c:
        r = c.post(
            "/v1/gestures/decode",
            content=b"{}",
            headers={"content-type": "application/json", "content-length": str(10**9)},
        )
        assert r.status_code == 413 and r.json()["limit_bytes"] == int(0.25 * 1024 * 1024)


def test_chunked_json_over_the_body_limit_is_413(tmp_path):
    with _client(tmp_path) as c:
        for path in ("/v1/gestures/decode", "/v1/follow/command", "/v1/jobs", "/v1/datasets"):
            r = c.post(
                path, content=_chunked(1024 * 1024, head=b'{"frames": ['), headers={"content-type": "application/json"}
            )
            assert r.status_code == 413, (path, r.status_code, r.text[:200])
        ok = c.post("/v1/gestures/decode", json={"frames": [["1", "left"]] * 12, "consecutive": 3})
        assert ok.status_code == 200


def test_annotation_put_is_bounded(tmp_path):
    img = underwater_image(64, 48)
    png = cv2.imencode(".png", img)[1].tobytes()
    with _client(tmp_path) as c:
        ds = c.post("/v1/datasets", json={"name": "d", "task": "suim"}).json()["id"]
        item = c.post(f"/v1/datasets/{ds}/items", files={"file": ("a.png", png, "image/png")}).json()["id"]
        for ctype in ("image/png", "application/json"):
            r = c.put(
                f"/v1/items/{item}/annotations",
                content=_chunked(1024 * 1024),
                headers={"content-type": ctype, "if-match": '"v0"'},
            )
            assert r.status_code == 413, (ctype, r.text[:200])
        mask = np.ones((48, 64), np.uint8)
        r = c.put(
            f"/v1/items/{item}/annotations",
            content=cv2.imencode(".png", mask)[1].tobytes(),
            headers={"content-type": "image/png", "if-match": '"v0"'},
        )
        assert r.status_code == 200, r.text


def test_multipart_spools_inside_the_data_dir(tmp_path, monkeypatch):
    """A 1.5 MB metrics upload rolls over to disk; with the system temp dir unusable it still works,
    and the spool lands under data_dir/tmp."""
    rng = np.random.default_rng(0)
    noisy = rng.integers(0, 255, (800, 700, 3), np.uint8)  # random pixels: a PNG over the 1 MiB spool size
    png = cv2.imencode(".png", noisy)[1].tobytes()
    ref = cv2.imencode(".png", noisy ^ 1)[1].tobytes()  # every value off by one: MSE 1
    assert len(png) > 1024 * 1024
    seen = []
    real = tempfile.SpooledTemporaryFile

    def spy(*a, **kw):
        seen.append(kw.get("dir"))
        return real(*a, **kw)

    with _client(tmp_path, max_upload_mb=8.0) as c:
        monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "no-such-system-tmp"))
        monkeypatch.setattr(tempfile, "SpooledTemporaryFile", spy)
        r = c.post("/v1/metrics/psnr", files={"pred": ("a.png", png), "ref": ("b.png", ref)})
        assert r.status_code == 200, r.text
        assert r.json()["values"]["psnr"] == pytest.approx(10 * np.log10(255.0**2), abs=1e-6)
        assert seen and all(d is not None and str(tmp_path / "data" / "tmp") in str(d) for d in seen)
