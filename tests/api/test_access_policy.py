"""The write policy: every state-changing route behind the token (walked from the OpenAPI spec), and
cross-site writes refused when no token is configured."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

TOKEN = "s3cret-token"


def _app(tmp_path, **kw):
    from app.core.config import Settings
    from app.main import create_app

    return create_app(
        Settings(data_dir=tmp_path / "data", dashboard=False, max_upload_mb=2.0, intra_op_threads=1, **kw)
    )


def _writes(app) -> list[tuple[str, str]]:
    """(method, concrete path) of every non-GET operation in the spec; path parameters → 'x'."""
    out = []
    for path, ops in app.openapi()["paths"].items():
        for method in ops:
            if method.upper() not in ("GET", "HEAD", "OPTIONS"):
                out.append((method.upper(), re.sub(r"\{[^}]+\}", "x", path)))
    return out


@pytest.fixture()
def token_client(tmp_path):
    with TestClient(_app(tmp_path, api_token=TOKEN)) as c:
        yield c


def test_no_write_route_answers_2xx_without_the_token(token_client):
    writes = _writes(token_client.app)
    assert len(writes) >= 30  # the walk sees the whole API, not an empty spec
    for method, path in writes:
        for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": TOKEN}):
            r = token_client.request(method, path, json={}, headers=headers)
            assert r.status_code == 401, (method, path, headers, r.status_code, r.text[:200])
            assert r.headers["content-type"] == "application/problem+json"
            assert r.headers["www-authenticate"] == "Bearer"


def test_with_the_token_every_write_route_is_reached(token_client):
    auth = {"Authorization": f"Bearer {TOKEN}"}
    for method, path in _writes(token_client.app):
        r = token_client.request(method, path, json={}, headers=auth)
        # the route itself answered: a 2xx, or its own 4xx for the dummy id / empty body — never the guard
        assert r.status_code not in (401, 403) and r.status_code < 500, (method, path, r.status_code, r.text[:200])
    assert token_client.get("/v1/health").status_code == 200  # reads stay open


def test_previously_unguarded_writes_now_need_the_token(token_client):
    auth = {"Authorization": f"Bearer {TOKEN}"}
    body = {"frames": [["1", "left"]] * 12, "consecutive": 3}
    assert token_client.post("/v1/gestures/decode", json=body).status_code == 401
    assert token_client.post("/v1/gestures/decode", json=body, headers=auth).status_code == 200
    cmd = {"width": 640, "height": 480, "target": {"box": [300, 200, 40, 80]}}
    assert token_client.post("/v1/follow/command", json=cmd).status_code == 401
    assert token_client.post("/v1/follow/command", json=cmd, headers=auth).status_code == 200
    for path in ("/v1/items/abc/propagate", "/v1/items/abc/prelabel", "/v1/metrics/psnr"):
        assert token_client.post(path, json={"model": "x"}).status_code == 401, path


@pytest.fixture()
def open_client(tmp_path):
    with TestClient(_app(tmp_path, cors_origins=["http://allowed.example"])) as c:
        yield c


def test_cross_site_writes_refused_without_a_token(open_client):
    c = open_client
    body = {"width": 640, "height": 480}
    for headers in (
        {"Origin": "http://evil.example"},
        {"Sec-Fetch-Site": "cross-site"},
        {"Origin": "null"},
        {"Origin": "http://testserver.evil.example"},
        {"Origin": "http://testserver:9999"},
    ):
        r = c.post("/v1/follow/command", json=body, headers=headers)
        assert r.status_code == 403, (headers, r.text)
        assert r.headers["content-type"] == "application/problem+json" and "cross-site" in r.json()["detail"]
        assert c.delete("/v1/media/x", headers=headers).status_code == 403
    # a form POST from another site (the classic CSRF shape) is refused too
    r = c.post("/v1/annotators", data={"name": "mallory"}, headers={"Origin": "http://evil.example"})
    assert r.status_code == 403
    for ok in (
        {},
        {"Origin": "http://testserver"},
        {"Origin": "http://allowed.example"},
        {"Sec-Fetch-Site": "same-origin"},
        {"Sec-Fetch-Site": "none"},
        {"Origin": "http://testserver:8080"},
    ):  # the dashboard's own port on the same host
        r = c.post("/v1/follow/command", json=body, headers=ok)
        assert r.status_code == 200, (ok, r.text)
    # reads from anywhere stay possible (CORS decides what a page may read back)
    assert c.get("/v1/health", headers={"Origin": "http://evil.example"}).status_code == 200
