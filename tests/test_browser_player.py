"""As a pilot, in headless Chromium: the processed picture is visible next to the docked panel
(and all of it with the panel collapsed), detector boxes appear in the player and vanish with the
pipeline that made them, and a model's first use says it is being prepared.

Screenshots (look at them): `test-artifacts/layout-{split,side-by-side}-{W}x{H}-{open,collapsed}.png`,
`player-ddd.png`, `player-ddd-then-gw-clahe.png`, `player-preparing.png`.
"""

from __future__ import annotations

import asyncio
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
from test_browser_dashboard import ARTIFACTS, CHROMIUM, free_port

pytestmark = pytest.mark.browser
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
SLOW_PREP_S = 6.0


class SlowOnnx:
    """An ONNX-kind model whose runner takes SLOW_PREP_S to build (a backend selection stand-in)."""

    def __init__(self) -> None:
        self._runner = None
        self._lock = threading.Lock()  # as OnnxModel: a second caller waits for the first build

    @property
    def loaded(self) -> bool:
        return self._runner is not None

    def runner(self):
        with self._lock:
            if self._runner is None:
                time.sleep(SLOW_PREP_S)
                self._runner = object()
        return self._runner

    def predict(self, image, **_):
        self.runner()
        return {"enhanced": np.ascontiguousarray(image[..., ::-1])}


@pytest.fixture(scope="module")
def dash(tmp_path_factory):
    """An in-process dashboard (its players are inspectable) on the pinned reference backend, with
    one extra slow-to-prepare model."""
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed")
    pytest.importorskip("playwright")
    from app.core.config import Settings
    from app.inference.card import ModelCard, OutputSpec
    from app.services import Services
    from app.views.dashboard import Dashboard

    data = tmp_path_factory.mktemp("player-data")
    svc = Services.create(
        Settings(data_dir=data, dashboard=False, intra_op_threads=1, backend="onnxruntime:fp32"), start_jobs=False
    )
    card = ModelCard(
        id="slow-net",
        name="slow test model",
        task="enhance",
        kind="onnx",
        outputs=[OutputSpec(name="enhanced", kind="image")],
    )
    svc.registry.register(card, SlowOnnx)
    d = Dashboard.start(svc, "127.0.0.1", free_port())
    try:
        yield d
    finally:
        d.stop()
        svc.close()


@pytest.fixture()
def browser():
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            yield b
        finally:
            b.close()


def open_player(dash, browser, w: int, h: int):
    """A page at w×h with its server-side Player (the newest client)."""
    before = set(dash.players)
    page = browser.new_page(viewport={"width": w, "height": h})
    page.goto(f"http://127.0.0.1:{dash.port}", wait_until="domcontentloaded")
    page.get_by_text("Frame 1/", exact=False).first.wait_for(timeout=60_000)
    for _ in range(100):
        new = set(dash.players) - before
        if new:
            return page, dash.players[max(new)]
        time.sleep(0.05)
    raise AssertionError("no player for the new client")


def choose(page, box: str, option: str) -> None:
    page.get_by_role("combobox", name=box).click()
    page.get_by_role("option", name=option, exact=True).click()


def wait_for(cond, timeout: float = 30.0, what: str = "condition"):
    end = time.time() + timeout
    while time.time() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def fitted(page, player) -> bool:
    """The last frame sent was letterboxed for the canvas's current aspect."""
    c = page.locator("canvas").first.bounding_box()
    return player._aspect is not None and abs(player._aspect - c["width"] / c["height"]) < 0.01


def processed_rect(page, player) -> tuple[float, float, float, float]:
    """The processed image's rectangle in CSS px (x0, y0, x1, y1): the canvas stretches the sent
    (letterboxed) frame, whose geometry the player keeps. Split: the whole composed frame (the
    processed side moves with the slider); side-by-side: the right half."""
    c = page.locator("canvas").first.bounding_box()
    g = player.geometry
    sx, sy = c["width"] / g.framed_w, c["height"] / g.framed_h
    if g.view == "side-by-side":
        u0, u1 = g.x0 + g.frame_w + g.gap, g.x0 + 2 * g.frame_w + g.gap
    else:
        u0, u1 = g.x0, g.x0 + g.frame_w
    return c["x"] + u0 * sx, c["y"] + g.y0 * sy, c["x"] + u1 * sx, c["y"] + (g.y0 + g.frame_h) * sy


def visible_share(rect, viewport: tuple[int, int], panel) -> float:
    """Share of `rect` inside the viewport and not under the panel's rectangle."""
    x0, y0, x1, y1 = rect
    area = (x1 - x0) * (y1 - y0)
    vx0, vy0, vx1, vy1 = max(x0, 0), max(y0, 0), min(x1, viewport[0]), min(y1, viewport[1])
    inside = max(0, vx1 - vx0) * max(0, vy1 - vy0)
    if panel is not None and inside > 0:
        px0, py0, px1, py1 = panel["x"], panel["y"], panel["x"] + panel["width"], panel["y"] + panel["height"]
        ox, oy = max(0, min(vx1, px1) - max(vx0, px0)), max(0, min(vy1, py1) - max(vy0, py0))
        inside -= ox * oy
    return inside / area


def decode(png: bytes) -> np.ndarray:
    import cv2

    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1].astype(int)


@pytest.mark.parametrize("size", [(1920, 1080), (1400, 900), (1024, 700)])
def test_processed_image_is_visible_next_to_the_panel(dash, browser, size):
    page, player = open_player(dash, browser, *size)
    region = page.locator("[data-dock-region=right]").first
    for view in ("split", "side-by-side"):
        choose(page, "View", view)
        wait_for(
            lambda view=view: player.geometry is not None and player.geometry.view == view and fitted(page, player),
            what=f"{view} frame fitted",
        )
        time.sleep(1.0)  # the texture reaches the canvas
        panel = region.bounding_box()
        share = visible_share(processed_rect(page, player), size, panel)
        shot = decode(page.screenshot(path=str(ARTIFACTS / f"layout-{view}-{size[0]}x{size[1]}-open.png")))
        print(f"layout {view} {size[0]}x{size[1]} panel open: {share:.1%} of the processed image visible")
        assert panel["width"] <= 320, panel  # the narrower panel
        assert share >= 0.90, f"{view} at {size}: only {share:.0%} of the processed image is visible"
        x0, y0, x1, y1 = (int(round(v)) for v in processed_rect(page, player))
        pix = shot[max(y0, 0) + 2 : min(y1, size[1]) - 2, max(x0, 0) + 2 : min(x1, size[0]) - 2]
        # where the processed image is said to be, the picture is (not the dark letterbox fill)
        assert pix.mean() > 30 and len(np.unique(pix.reshape(-1, 3) // 16, axis=0)) > 40
    page.locator('[aria-label="Collapse panel area"]').first.click()
    for view in ("side-by-side", "split"):
        choose_after_collapse(page, player, view)
        panel = region.bounding_box()
        share = visible_share(processed_rect(page, player), size, panel)
        page.screenshot(path=str(ARTIFACTS / f"layout-{view}-{size[0]}x{size[1]}-collapsed.png"))
        print(f"layout {view} {size[0]}x{size[1]} panel collapsed: {share:.1%} visible")
        assert panel["width"] <= 48  # the rail
        assert share >= 0.999, f"{view} at {size} collapsed: {share:.1%} visible"
    page.close()


def choose_after_collapse(page, player, view: str) -> None:
    """With the panel railed the View box is hidden: set the view on the server side instead."""
    with player.state.lock:
        player.state.view, player.state.dirty = view, True
    wait_for(lambda: player.geometry.view == view and fitted(page, player), what="refit after collapse")
    time.sleep(1.0)


def red_boxes(img: np.ndarray) -> int:
    """Pixels of the first overlay palette colour (255, 64, 64) (JPEG-tolerant)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((r > 200) & (g > 25) & (g < 110) & (b > 25) & (b < 110)).sum())


def test_ddd_draws_boxes_and_switching_pipeline_removes_them(dash, browser):
    frame = shared_path("data", "real-dev", "divers", "sequence", "1000.jpg")
    row = ingest(dash.svc, Path(frame).read_bytes(), "diver-1000.jpg")
    page, player = open_player(dash, browser, 1400, 900)
    page.get_by_role("combobox", name="Source").click()
    page.get_by_role("option", name=f"{row.id} · diver-1000.jpg", exact=True).click()
    choose(page, "View", "side-by-side")
    choose(page, "Pipeline", "ddd")
    wait_for(
        lambda: player.last_shown.get("pipeline") == "ddd" and player.last_shown.get("timings"),
        timeout=90,
        what="a ddd frame",
    )
    page.get_by_text("diver", exact=False).first.wait_for(timeout=10_000)
    time.sleep(1.5)
    x0, y0, x1, y1 = (int(v) for v in processed_rect(page, player))
    shot = decode(page.screenshot(path=str(ARTIFACTS / "player-ddd.png")))
    with_boxes = red_boxes(shot[y0:y1, x0:x1])
    assert player.last_shown["processed_name"] == "results"
    assert "| ddd |" in player.gui_timings.content
    assert with_boxes > 300, "no detection box drawn in the processed half"

    choose(page, "Pipeline", "gw-clahe")
    # at once: no stage row of the previous pipeline stays in the table
    wait_for(lambda: "| ddd |" not in player.gui_timings.content, timeout=2, what="stage table cleared")
    wait_for(lambda: player.last_shown.get("pipeline") == "gw-clahe", timeout=60, what="a gw-clahe frame")
    time.sleep(1.5)
    x0, y0, x1, y1 = (int(v) for v in processed_rect(page, player))
    shot = decode(page.screenshot(path=str(ARTIFACTS / "player-ddd-then-gw-clahe.png")))
    assert red_boxes(shot[y0:y1, x0:x1]) < with_boxes / 10
    assert "| gw-clahe |" in player.gui_timings.content and "| ddd |" not in player.gui_timings.content
    assert page.get_by_text("diver 0.9", exact=False).count() == 0  # the detection table is cleared too
    assert page.get_by_text("No detections", exact=False).count() >= 1
    page.close()


def test_first_use_of_a_model_shows_the_preparing_state(dash, browser):
    page, player = open_player(dash, browser, 1400, 900)
    page.get_by_role("combobox", name="Pipeline").click()
    option = page.get_by_role("option", name="slow-net", exact=True)
    option.scroll_into_view_if_needed()
    option.click()  # returns once the mouse events are dispatched: the moment of choosing
    t0 = time.time()
    page.get_by_text("Preparing model", exact=False).first.wait_for(timeout=5_000)
    shown_after = time.time() - t0
    page.get_by_text("measuring backends", exact=False).first.wait_for(timeout=2_000)
    page.screenshot(path=str(ARTIFACTS / "player-preparing.png"))
    print(f"preparing state shown {shown_after:.2f} s after choosing the pipeline")
    assert shown_after < 1.0, f"the preparing state took {shown_after:.2f} s to appear"
    # cancel: back to the previous pipeline at once, while the preparation goes on in the background
    cancel = page.get_by_role("button", name="Cancel model preparation")
    cancel.click()
    default = player.look.pipeline  # the default live look (the pipeline before slow-net)
    wait_for(
        lambda: player.last_shown.get("pipeline") == default,
        timeout=SLOW_PREP_S - 1,
        what="the previous pipeline after cancel",
    )
    assert player.state.pipeline == default and not cancel.is_visible()
    choose(page, "Pipeline", "slow-net")
    wait_for(lambda: player.last_shown.get("pipeline") == "slow-net", timeout=30, what="the first slow-net frame")
    # the preparation is on its own row, never as the stage's inference time
    table = player.gui_timings.content
    assert "prepare slow-net (backend selection, once)" in table
    ms = [float(r.split("|")[2].split()[0]) for r in table.splitlines() if r.startswith("| slow-net |")]
    assert ms and ms[0] < 1000 * SLOW_PREP_S / 2, table
    page.close()


async def _once(data: bytes):
    yield data


def ingest(svc, data: bytes, name: str):
    """Upload through the media store (in a thread: Playwright's sync API owns this thread's loop)."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex:
        return ex.submit(lambda: asyncio.run(svc.media.ingest_stream(_once(data), name))).result()
