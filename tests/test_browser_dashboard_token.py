"""As an operator with `SEASCOPE_API_TOKEN` set and `--host 0.0.0.0` (probed via 127.0.0.1): the
dashboard shows a login form, the token becomes an HttpOnly cookie, the app then works, and the
annotation editor (API port) makes authorised writes with that cookie — no token in any URL."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from test_browser_dashboard import CHROMIUM, ROOT, free_port

pytestmark = pytest.mark.browser
TOKEN = "browser-test-token"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed")
    pytest.importorskip("playwright")
    data = tmp_path_factory.mktemp("serve-token")
    api, ui = free_port(), free_port()
    exe = Path(sys.executable).with_name("seascope")
    cmd = [
        str(exe) if exe.exists() else sys.executable,
        *([] if exe.exists() else ["-m", "app.cli"]),
        "serve",
        "--host",
        "0.0.0.0",
        "--api-port",
        str(api),
        "--ui-port",
        str(ui),
        "--data-dir",
        str(data),
    ]
    env = {**os.environ, "SEASCOPE_BACKEND": "onnxruntime:fp32", "SEASCOPE_API_TOKEN": TOKEN}
    log = open(data / "serve.log", "w")
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=env)
    try:
        for _ in range(300):
            try:
                r = httpx.get(f"http://127.0.0.1:{api}/v1/ready", timeout=1)
                if r.status_code == 200 and r.json()["checks"]["dashboard"] != "disabled":
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None:
                raise RuntimeError((data / "serve.log").read_text())
            time.sleep(0.1)
        yield {"api": f"http://127.0.0.1:{api}", "ui": f"http://127.0.0.1:{ui}"}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def test_login_cookie_app_and_editor_writes(server):
    from playwright.sync_api import sync_playwright

    assert httpx.get(server["ui"] + "/").status_code == 401
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        ctx = browser.new_context(viewport={"width": 1400, "height": 800})
        page = ctx.new_page()
        page.goto(server["ui"], wait_until="domcontentloaded")
        assert page.get_by_text("Frame 1/", exact=False).count() == 0
        page.fill("input[name=token]", TOKEN)
        page.get_by_role("button", name="Log in").click()
        page.get_by_text("Frame 1/", exact=False).first.wait_for(timeout=60_000)  # the websocket connected
        assert "token" not in page.url
        cookie = next(c for c in ctx.cookies() if c["name"] == "seascope_session")
        assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and TOKEN not in cookie["value"]
        # the editor iframe: on the API port, at the host the browser used, with no token in its URL
        page.get_by_role("tab", name="Annotate").click()
        frame = page.locator("iframe").first
        frame.wait_for(timeout=30_000)
        src = frame.get_attribute("src")
        assert src.startswith(server["api"] + "/static/annotate/") and "bearer" not in src and TOKEN not in src
        editor = ctx.new_page()
        editor.goto(src, wait_until="domcontentloaded")
        post = (
            "fetch('/v1/jobs', {method: 'POST', headers: {'content-type': 'application/json'},"
            " body: JSON.stringify({media_id: 'nope', pipeline: 'rghs'})}).then(r => r.status)"
        )
        assert editor.evaluate(post) == 404  # authorised by the cookie (the media id is unknown)
        anon = browser.new_context().new_page()
        anon.goto(src, wait_until="domcontentloaded")
        assert anon.evaluate(post) == 401
        browser.close()
