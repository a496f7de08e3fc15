"""Reads of user data follow the token too, unless the operator opens them (SEASCOPE_PUBLIC_READS)."""

from __future__ import annotations

import re

import pytest
from conftest import jpeg_bytes, underwater_image
from fastapi.testclient import TestClient

TOKEN = "s3cret-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _client(tmp_path, **kw) -> TestClient:
    from app.core.config import Settings
    from app.main import create_app

    return TestClient(create_app(Settings(data_dir=tmp_path / "data", dashboard=False, intra_op_threads=1, **kw)))


def _user_data_gets(app) -> list[str]:
    from app.api.access import read_needs_token

    out = []
    for path, ops in app.openapi()["paths"].items():
        if "get" in ops and read_needs_token(re.sub(r"\{[^}]+\}", "x", path)):
            out.append(re.sub(r"\{[^}]+\}", "x", path))
    return out


def test_user_data_reads_need_the_token(tmp_path):
    with _client(tmp_path, api_token=TOKEN) as c:
        up = c.post("/v1/media", files={"file": ("f.jpg", jpeg_bytes(underwater_image()), "image/jpeg")}, headers=AUTH)
        assert up.status_code == 201, up.text
        mid = up.json()["id"]
        for path in (f"/v1/media/{mid}/frames/0", f"/v1/media/{mid}", "/v1/media", "/v1/jobs", "/v1/streams"):
            r = c.get(path)
            assert r.status_code == 401 and r.headers["content-type"] == "application/problem+json", (path, r.text)
            assert c.get(path, headers={"Authorization": "Bearer wrong"}).status_code == 401
            assert c.get(path, headers=AUTH).status_code == 200, path
        gets = _user_data_gets(c.app)
        assert len(gets) >= 10
        for path in gets:  # the whole spec: no user-data GET answers without the token
            assert c.get(path).status_code == 401, path
        for path in ("/v1/health", "/v1/models", "/v1/pipelines", "/openapi.json"):
            assert c.get(path).status_code == 200, path


def test_a_dashboard_session_cookie_reads(tmp_path):
    from app.views.access import COOKIE, session_value

    with _client(tmp_path, api_token=TOKEN) as c:
        assert c.get("/v1/media").status_code == 401
        assert c.get("/v1/media", headers={"Cookie": f"{COOKIE}=forged"}).status_code == 401
        assert c.get("/v1/media", headers={"Cookie": f"{COOKIE}={session_value(TOKEN)}"}).status_code == 200


@pytest.mark.parametrize("kw", [{"api_token": TOKEN, "public_reads": True}, {}])
def test_public_reads_or_no_token_leave_reads_open(tmp_path, kw):
    with _client(tmp_path, **kw) as c:
        assert c.get("/v1/media").status_code == 200
        assert c.get("/v1/jobs").status_code == 200
