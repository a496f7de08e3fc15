"""The dashboard follows SEASCOPE_API_TOKEN: no session → no app, no websocket; a foreign Origin is
refused even with a valid session; the session cookie also authorises the editor's API calls."""

from __future__ import annotations

import httpx
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.views import access

TOKEN = "s3cret-token"
SUBPROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def dashboard(tmp_path_factory):
    from app.core.config import Settings
    from app.services import Services
    from app.views.dashboard import Dashboard

    s = Settings(
        data_dir=tmp_path_factory.mktemp("dash") / "data",
        api_token=TOKEN,
        intra_op_threads=1,
        cors_origins=["http://trusted.example:3000"],
    )
    svc = Services.create(s, start_jobs=False)
    dash = Dashboard.start(svc, "127.0.0.1", 0)
    try:
        yield dash
    finally:
        dash.stop()
        svc.close()


def _ws(port: int, cookie: str | None, origin: str | None):
    headers = {"Cookie": f"{access.COOKIE}={cookie}"} if cookie else {}
    return connect(
        f"ws://127.0.0.1:{port}/", additional_headers=headers, origin=origin, subprotocols=[SUBPROTOCOL], open_timeout=5
    )


def _status(port: int, cookie: str | None, origin: str | None) -> int:
    try:
        with _ws(port, cookie, origin) as ws:
            return ws.response.status_code
    except InvalidStatus as exc:
        return exc.response.status_code


def test_html_without_session_is_a_login_page_not_the_app(dashboard):
    base = f"http://127.0.0.1:{dashboard.port}"
    app_html = viser.__file__.rsplit("/", 1)[0] + "/client/build/index.html"
    r = httpx.get(base + "/")
    assert r.status_code == 401
    assert "name='token'" in r.text and open(app_html).read()[:200] not in r.text
    assert httpx.get(base + "/?token=wrong").status_code == 401
    assert httpx.get(base + "/assets/index.js").status_code == 401


def test_token_once_becomes_an_httponly_strict_cookie_and_leaves_the_url(dashboard):
    base = f"http://127.0.0.1:{dashboard.port}"
    r = httpx.get(base + f"/?token={TOKEN}&x=1")
    assert r.status_code == 303 and r.headers["location"] == "/?x=1"
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and TOKEN not in cookie
    value = cookie.split(";")[0].split("=", 1)[1]
    r = httpx.get(base + f"//evil.example/?token={TOKEN}")  # no open redirect to another host
    assert r.status_code == 303 and r.headers["location"] == "/evil.example/"
    page = httpx.get(base + "/", cookies={access.COOKIE: value})
    assert page.status_code == 200 and "<script" in page.text


def test_websocket_needs_session_and_own_origin(dashboard):
    port, good = dashboard.port, access.session_value(TOKEN)
    own = f"http://127.0.0.1:{port}"
    assert _status(port, None, own) == 401
    assert _status(port, "forged", own) == 401
    assert _status(port, good, "http://evil.example") == 403
    assert _status(port, good, "null") == 403
    assert _status(port, good, own) == 101
    assert _status(port, good, "http://trusted.example:3000") == 101  # the CORS allow-list


def test_without_token_foreign_origin_and_rebound_host_are_refused(tmp_path):
    policy = access.AccessPolicy(None, bind_host="127.0.0.1")
    server = access.start_viser(policy, host="127.0.0.1", port=0, verbose=False)
    try:
        port = server.get_port()
        assert _status(port, None, f"http://127.0.0.1:{port}") == 101
        assert _status(port, None, f"http://localhost:{port}") == 403  # Host 127.0.0.1 ≠ Origin host
        assert _status(port, None, "http://evil.example") == 403
        # DNS rebinding: a page on evil.example resolving to 127.0.0.1 sends Host: evil.example
        assert httpx.get(f"http://127.0.0.1:{port}/", headers={"Host": f"evil.example:{port}"}).status_code == 403
        assert httpx.get(f"http://127.0.0.1:{port}/").status_code == 200
    finally:
        server.stop()


def test_session_cookie_authorises_api_writes_only_from_an_allowed_origin(tmp_path):
    from fastapi.testclient import TestClient

    from app.core.config import Settings
    from app.main import create_app

    s = Settings(data_dir=tmp_path / "d", dashboard=False, api_token=TOKEN, intra_op_threads=1, ui_port=8080)
    with TestClient(create_app(s), base_url="http://127.0.0.1:8000") as c:
        body = {"media_id": "nope", "pipeline": "rghs"}
        jar = {access.COOKIE: access.session_value(TOKEN)}
        c.cookies.update(jar)
        assert c.post("/v1/jobs", json=body).status_code == 401  # a cookie without Origin
        assert c.post("/v1/jobs", json=body, headers={"Origin": "http://evil.example"}).status_code == 401
        # the editor iframe (served by the API port) and the dashboard origin get through the guard
        assert c.post("/v1/jobs", json=body, headers={"Origin": "http://127.0.0.1:8000"}).status_code == 404
        assert c.post("/v1/jobs", json=body, headers={"Origin": "http://127.0.0.1:8080"}).status_code == 404
        c.cookies.clear()
        c.cookies.update({access.COOKIE: "forged"})
        assert c.post("/v1/jobs", json=body, headers={"Origin": "http://127.0.0.1:8000"}).status_code == 401
