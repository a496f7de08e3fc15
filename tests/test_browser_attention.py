"""As a pilot: open the dashboard, switch the Attention overlay to saliency, see green saliency
and red object contours on the frame, click a RoI box to zoom into it.

Screenshots: `test-artifacts/attention-before.png`, `attention-saliency.png`, `attention-zoom.png`.
Uses whatever saliency model the server has (spectral residual until SVAM-Net is installed)."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
from test_browser_dashboard import ARTIFACTS, CHROMIUM, server  # noqa: F401 (the module-scoped fixture)

pytestmark = pytest.mark.browser
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


def decode(png: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1].astype(int)  # RGB


def green(img: np.ndarray) -> np.ndarray:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (g > 110) & (g > 2 * r + 30) & (g > 2 * b + 30)


def red(img: np.ndarray) -> np.ndarray:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 170) & (g < 90) & (b < 90)


def yellow(img: np.ndarray) -> np.ndarray:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 200) & (g > 170) & (b < 100)


def test_saliency_overlay_and_click_a_roi_to_zoom(server):  # noqa: F811
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        page.goto(server["ui"], wait_until="domcontentloaded")
        page.get_by_text("Frame 1/", exact=False).first.wait_for(timeout=60_000)
        page.get_by_text("UIQM original", exact=False).first.wait_for(timeout=60_000)
        time.sleep(2.0)
        canvas = page.locator("canvas").first.bounding_box()
        # the frame area: below the WebGL notification toast, left of the control panel
        box = (
            int(canvas["x"]) + 20,
            int(canvas["y"]) + 160,
            int(canvas["x"] + canvas["width"]) - 420,
            int(canvas["y"] + canvas["height"]) - 20,
        )
        before = decode(page.screenshot(path=str(ARTIFACTS / "attention-before.png")))

        page.get_by_role("combobox", name="Overlay").click()
        page.get_by_role("option", name="saliency", exact=True).click()
        page.get_by_text("RoI(s):", exact=False).first.wait_for(timeout=30_000)
        time.sleep(2.0)  # the overlaid frame reaches the canvas
        after = decode(page.screenshot(path=str(ARTIFACTS / "attention-saliency.png")))
        info = page.get_by_text("RoI(s):", exact=False).first.inner_text()

        x0, y0, x1, y1 = box
        view_b, view_a = before[y0:y1, x0:x1], after[y0:y1, x0:x1]
        assert green(view_a).mean() > 0.01 and green(view_a).mean() > 5 * green(view_b).mean() + 0.001
        assert red(view_a).sum() > 200 and red(view_a).sum() > 5 * red(view_b).sum()  # object contours

        # click inside the largest RoI box (drawn in yellow) → the zoom panel shows it super-resolved
        ys = yellow(view_a).astype(np.uint8)
        n, _, stats, _ = cv2.connectedComponentsWithStats(ys, connectivity=8)
        assert n > 1, "no RoI box drawn"
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        bx, by, bw, bh = stats[k, :4]
        page.mouse.click(x0 + bx + bw / 2, y0 + by + bh / 2)
        page.get_by_text("RoI x=", exact=False).first.wait_for(timeout=30_000)
        zoom_info = page.get_by_text("RoI x=", exact=False).first.inner_text()
        time.sleep(1.0)
        page.screenshot(path=str(ARTIFACTS / "attention-zoom.png"))
        browser.close()
    assert "RoI(s)" in info
    assert "bicubic" in zoom_info or "srdrm" in zoom_info or "deep-sesr" in zoom_info


@pytest.fixture(scope="module")
def fake_dashboard(tmp_path_factory):
    """An in-process dashboard whose registry holds fake SVAM-Net / SUIM-Net / E-Light models."""
    if not CHROMIUM or not __import__("os").path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed")
    pytest.importorskip("playwright")
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from attention_fakes import register_fakes
    from test_browser_dashboard import free_port

    import app.inference.registry as reg
    from app.core.config import Settings
    from app.services import Services
    from app.views.dashboard import Dashboard

    data = tmp_path_factory.mktemp("attention-data")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reg, "SHIPPED_MODELS_DIR", data / "no-shipped-models")
        svc = Services.create(Settings(data_dir=data, dashboard=False, intra_op_threads=1), start_jobs=False)
    register_fakes(svc.registry)
    dash = Dashboard.start(svc, "127.0.0.1", free_port())
    try:
        yield f"http://127.0.0.1:{dash.port}"
    finally:
        dash.stop()
        svc.close()


def blue(img: np.ndarray) -> np.ndarray:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (b > 170) & (r < 70) & (g < 70)


def test_suim_legend_class_toggle_and_on_demand(fake_dashboard):
    """Fake SUIM-Net: the left 30 % of every frame is 'human divers' (blue), a box is 'fish'."""
    import re

    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        page.goto(fake_dashboard, wait_until="domcontentloaded")
        page.get_by_text("Frame 1/", exact=False).first.wait_for(timeout=60_000)
        canvas = page.locator("canvas").first.bounding_box()
        x0, y0 = int(canvas["x"]) + 20, int(canvas["y"]) + 160  # below the notification toast
        x1, y1 = int(canvas["x"] + canvas["width"] / 2), int(canvas["y"] + canvas["height"]) - 20
        page.get_by_role("combobox", name="Overlay").click()
        page.get_by_role("option", name="SUIM", exact=True).click()
        page.get_by_text("Human divers").first.wait_for(timeout=30_000)
        time.sleep(2.0)
        row = page.get_by_text("Human divers").first.inner_text()
        share = float(re.search(r"([0-9.]+)%", row).group(1))
        shown = decode(page.screenshot(path=str(ARTIFACTS / "attention-suim.png")))[y0:y1, x0:x1]
        page.get_by_role("checkbox", name="HD", exact=True).click()  # hide human divers
        time.sleep(2.5)
        hidden = decode(page.screenshot(path=str(ARTIFACTS / "attention-suim-hd-hidden.png")))[y0:y1, x0:x1]
        page.get_by_role("checkbox", name="Enhance only when needed").click()
        page.get_by_text("threshold 0.50", exact=False).first.wait_for(timeout=30_000)
        time.sleep(1.5)
        quality = page.get_by_text("threshold 0.50", exact=False).first.inner_text()
        page.screenshot(path=str(ARTIFACTS / "attention-ondemand.png"))
        row = page.locator("div").filter(has_text="Quality threshold", has=page.get_by_role("slider")).last
        slider = row.get_by_role("slider").first  # the innermost row holding both: the threshold slider
        slider.focus()
        page.keyboard.press("Home")  # threshold 0: every frame is good enough → enhancer off
        page.get_by_text("threshold 0.00", exact=False).first.wait_for(timeout=30_000)
        off = page.get_by_text("threshold 0.00", exact=False).first.inner_text()
        time.sleep(1.5)
        page.screenshot(path=str(ARTIFACTS / "attention-ondemand-off.png"))
        browser.close()
    assert share == pytest.approx(30.0, abs=1.0)
    assert blue(shown).mean() > 0.2 and blue(hidden).mean() < 0.02
    assert "E-Light" in quality and "enhancer ON" in quality  # the fake E-Light: mean / 255 ≈ 0.3 on the footage
    assert "enhancer off" in off
