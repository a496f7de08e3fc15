"""`/docs` (Swagger UI) and `/redoc` load nothing from the internet: their pages point at assets the
server ships, and in headless Chromium with every non-localhost request aborted, Swagger UI still
renders the operations list."""

from __future__ import annotations

import os
import re
import shutil
import socket
import threading
import time
from pathlib import Path
from urllib.parse import urlparse

import httpx
import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"


def _asset_urls(html: str) -> list[str]:
    return re.findall(r"""(?:src|href)=["']([^"']+)["']""", html) + re.findall(r"""url:\s*['"]([^'"]+)['"]""", html)


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_docs_pages_reference_only_local_assets(client, page):
    r = client.get(page)
    assert r.status_code == 200 and "text/html" in r.headers["content-type"]
    urls = _asset_urls(r.text)
    assert urls, r.text
    for u in urls:
        assert not urlparse(u).netloc, f"{page} loads {u} from another host"
        if u.endswith((".js", ".css", ".png")):
            a = client.get(u)
            assert a.status_code == 200 and len(a.content) > 1000, u
    assert "cdn" not in r.text.lower()
    assert "default-src 'self'" in r.headers["content-security-policy"]


def test_openapi_schema_behind_docs_lists_operations(client):
    spec = client.get("/openapi.json").json()
    assert "/v1/health" in spec["paths"] and "/v1/items/{item_id}/prelabel" in spec["paths"]


@pytest.fixture()
def live_server(settings):
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed")
    pytest.importorskip("playwright")
    import uvicorn

    from app.main import create_app

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(create_app(settings), host="127.0.0.1", port=port, log_level="warning"))
    t = threading.Thread(target=server.run, daemon=True)
    t.start()
    base = f"http://127.0.0.1:{port}"
    for _ in range(200):
        try:
            if httpx.get(f"{base}/v1/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.05)
    yield base
    server.should_exit = True
    t.join(10)


@pytest.mark.browser
def test_swagger_ui_renders_with_the_network_blocked(live_server):
    from playwright.sync_api import sync_playwright

    blocked: list[str] = []

    def route(r):
        host = urlparse(r.request.url).hostname
        if host in ("127.0.0.1", "localhost"):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"]
        )
        try:
            page = b.new_page(viewport={"width": 1280, "height": 900})
            page.route("**/*", route)
            page.goto(f"{live_server}/docs", wait_until="domcontentloaded")
            page.wait_for_selector(".opblock-summary-path", timeout=30_000)
            paths = page.locator(".opblock-summary-path").all_inner_texts()
            ARTIFACTS.mkdir(exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "docs-offline.png"))
            page.goto(f"{live_server}/redoc", wait_until="domcontentloaded")
            page.wait_for_selector("[data-section-id^='tag/']", timeout=30_000)
            redoc_sections = page.locator("[data-section-id^='tag/']").count()
        finally:
            b.close()
    assert any("/v1/health" in x for x in paths) and len(paths) > 20
    assert redoc_sections >= 3
    assert blocked == [], blocked
