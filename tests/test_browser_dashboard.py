"""As a user: start `seascope serve`, open the dashboard in headless Chromium, see a frame.

The screenshot is saved to `test-artifacts/dashboard.png` (look at it)."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = ROOT / "test-artifacts"

pytestmark = pytest.mark.browser


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed")
    pytest.importorskip("playwright")
    data = tmp_path_factory.mktemp("serve-data")
    api, ui = free_port(), free_port()
    exe = Path(sys.executable).with_name("seascope")
    cmd = [
        str(exe) if exe.exists() else sys.executable,
        *([] if exe.exists() else ["-m", "app.cli"]),
        "serve",
        "--api-port",
        str(api),
        "--ui-port",
        str(ui),
        "--data-dir",
        str(data),
    ]
    log = open(data / "serve.log", "w")
    # pin the reference backend: these tests are about the UI, and the first use of each learned model
    # would otherwise spend tens of seconds measuring backends (`seascope tune` does that ahead of time)
    env = {**os.environ, "SEASCOPE_BACKEND": "onnxruntime:fp32"}
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=env)
    base = f"http://127.0.0.1:{api}"
    try:
        for _ in range(300):
            try:
                r = httpx.get(f"{base}/v1/ready", timeout=1)
                if r.status_code == 200 and r.json()["checks"]["dashboard"] != "disabled":
                    break
            except httpx.HTTPError:
                pass
            if proc.poll() is not None:
                raise RuntimeError((data / "serve.log").read_text())
            time.sleep(0.1)
        else:
            raise RuntimeError("server did not become ready: " + (data / "serve.log").read_text())
        dash = r.json()["checks"]["dashboard"]
        yield {"api": base, "ui": dash, "proc": proc}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def test_serve_first_start_has_sample_footage(server):
    media = httpx.get(f"{server['api']}/v1/media").json()
    assert media["count"] >= 1 and media["data"][0]["kind"] == "video"
    assert media["data"][0]["width"] == 640 and media["data"][0]["height"] == 480


def test_dashboard_player_shows_a_frame(server, tmp_path):
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM,
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--disable-quic",
            ],
        )
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        page.goto(server["ui"], wait_until="domcontentloaded")
        page.get_by_text("Frame 1/", exact=False).first.wait_for(timeout=60_000)
        page.get_by_text("UIQM original", exact=False).first.wait_for(timeout=60_000)
        time.sleep(2.0)  # let the background image texture arrive and render
        shot = ARTIFACTS / "dashboard.png"
        page.screenshot(path=str(shot))
        # a second client gets its own player; stepping one does not move the other
        other = browser.new_page(viewport={"width": 1000, "height": 700})
        other.goto(server["ui"], wait_until="domcontentloaded")
        other.get_by_text("Frame 1/", exact=False).first.wait_for(timeout=60_000)
        page.get_by_role("button", name="Next").click()
        page.get_by_text("Frame 2/", exact=False).first.wait_for(timeout=30_000)
        time.sleep(1.0)
        assert other.get_by_text("Frame 1/", exact=False).count() >= 1
        assert other.get_by_text("Frame 2/", exact=False).count() == 0
        # drag a box on the frame → the super-resolved RoI is pinned in the panel
        page.mouse.move(300, 300)
        page.mouse.down()
        page.mouse.move(380, 360, steps=8)
        page.mouse.move(420, 380, steps=8)
        page.mouse.up()
        page.get_by_text("RoI x=", exact=False).first.wait_for(timeout=30_000)
        info = page.get_by_text("RoI x=", exact=False).first.inner_text()
        time.sleep(1.0)
        page.screenshot(path=str(ARTIFACTS / "dashboard-zoom.png"))
        browser.close()
    assert "bicubic" in info or "srdrm" in info or "deep-sesr" in info
    import cv2

    img = cv2.imread(str(shot))[..., ::-1]
    assert img is not None
    # the viewport (left of the control panel) shows the underwater frame: many distinct colours,
    # and blue/green dominate red as in the sample footage
    view = img[100:700, 50:800].reshape(-1, 3).astype(int)
    assert len(np.unique(view // 8, axis=0)) > 200
    assert (view[:, 1] + view[:, 2]).mean() > 2 * view[:, 0].mean()


def test_pilot_view_live_stream_updates_and_zooms(server):
    """Connect to the dashboard while a live MJPEG stream runs: frames update, a drag zooms."""
    from playwright.sync_api import sync_playwright

    sys.path.insert(0, str(Path(__file__).parent))
    from live_fixtures import MjpegServer

    src = MjpegServer(fps=15).start()
    try:
        r = httpx.post(f"{server['api']}/v1/streams", json={"url": src.url, "pipeline": "gw-clahe"}, timeout=10)
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=CHROMIUM,
                args=[
                    "--no-sandbox",
                    "--disable-gpu",
                    "--disable-background-networking",
                    "--disable-component-update",
                    "--disable-sync",
                    "--no-first-run",
                    "--disable-quic",
                ],
            )
            page = browser.new_page(viewport={"width": 1400, "height": 800})
            page.goto(server["ui"], wait_until="domcontentloaded")
            page.get_by_text("Frame 1/", exact=False).first.wait_for(timeout=60_000)
            # open the Source dropdown and pick the live stream
            page.get_by_role("combobox", name="Source").click()
            page.get_by_role("option", name=f"● live · {sid}", exact=False).first.click()
            page.get_by_text("capture→processed", exact=False).first.wait_for(timeout=30_000)
            import cv2

            def grab(name):
                png = page.screenshot(path=str(ARTIFACTS / name))
                return cv2.imdecode(np.frombuffer(png, np.uint8), 1)[50:750, 170:1000].astype(int)

            time.sleep(1.0)
            first = grab("pilot-live-1.png")
            changed = 0.0
            for _ in range(15):  # the live frame keeps changing (allow for a loaded machine)
                time.sleep(1.0)
                changed = max(changed, float(abs(grab("pilot-live-2.png") - first).mean()))
                if changed > 1.0:
                    break
            page.mouse.move(300, 300)
            page.mouse.down()
            page.mouse.move(400, 380, steps=10)
            page.mouse.up()
            page.get_by_text("RoI x=", exact=False).first.wait_for(timeout=30_000)
            page.screenshot(path=str(ARTIFACTS / "pilot-live-zoom.png"))
            browser.close()
        assert changed > 1.0  # the live frame changed between screenshots
        st = httpx.get(f"{server['api']}/v1/streams/{sid}").json()
        assert st["state"] == "running" and st["frames_processed"] > 10
    finally:
        httpx.delete(f"{server['api']}/v1/streams/{sid}")
        src.stop()
