"""Playwright (Debian chromium) drives the annotation editor against a real `seascope serve`:
stroke, undo / redo, polygon, superpixel fill, class switch, save, reload → same mask; a saliency
pre-label accepted and edited. Latency on a 1920×1080 frame goes to test-artifacts/annotate-latency.json."""

from __future__ import annotations

import json
import os
import shutil

import cv2
import httpx
import numpy as np
import pytest
from ann_serve import ROOT, Server

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = ROOT / "test-artifacts"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]

pytestmark = pytest.mark.browser


def _frame(w: int, h: int) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = 30
    img[..., 1] = (90 + 50 * np.sin(xx / 37.0) * np.cos(yy / 23.0)).astype(np.uint8)
    img[..., 2] = (140 + 40 * np.sin(yy / 51.0)).astype(np.uint8)
    cv2.circle(img, (w * 3 // 4, h // 2), h // 6, (250, 220, 40), -1)  # a bright "fish" (BGR)
    return img


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed")
    pytest.importorskip("playwright")
    srv = Server(tmp_path_factory.mktemp("ann-browser")).start()
    c = httpx.Client(base_url=srv.base, timeout=30)
    token = c.post("/v1/annotators", json={"name": "ann"}).json()["token"]
    out = {"srv": srv, "c": c, "token": token}
    for task, (w, h) in (("suim", (1920, 1080)), ("saliency", (640, 480))):
        ds = c.post("/v1/datasets", json={"name": f"b-{task}", "task": task}).json()
        png = cv2.imencode(".png", _frame(w, h))[1].tobytes()
        out[task] = c.post(f"/v1/datasets/{ds['id']}/items", files={"file": ("f.png", png, "image/png")}).json()
    try:
        yield out
    finally:
        c.close()
        srv.stop()


@pytest.fixture(scope="module")
def browser(env):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _open(page, env, item):
    page.goto(f"{env['srv'].base}/static/annotate/index.html?item={item['id']}&token={env['token']}")
    page.wait_for_function("window.__ann && window.__ann.ready", timeout=60_000)
    page.evaluate("document.getElementById('autosave').checked = false")


def _xy(page, x, y):
    p = page.evaluate(f"window.__ann.toScreen({x}, {y})")
    return p["x"], p["y"]


def _count(page, v):
    return page.evaluate(f"window.__ann.count({v})")


def _server_mask(env, item):
    r = env["c"].get(f"/v1/items/{item['id']}/annotations/head")
    return cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_UNCHANGED), r.headers


def test_editor_paint_undo_polygon_superpixel_save_reload(env, browser):
    item = env["suim"]
    page = browser.new_page(viewport={"width": 1500, "height": 900})
    _open(page, env, item)
    assert page.evaluate("[window.__ann.state.W, window.__ann.state.H]") == [1920, 1080]
    page.focus("#viewport")
    # brush stroke with FV (value 6, key 7)
    page.keyboard.press("b")
    page.keyboard.press("7")
    page.evaluate("window.__ann.setSize(24)")
    page.mouse.move(*_xy(page, 200, 200))
    page.mouse.down()
    for k in range(1, 41):
        page.mouse.move(*_xy(page, 200 + 20 * k, 200 + 3 * k))
    page.mouse.up()
    painted = _count(page, 6)
    assert painted > 24 * 700
    page.keyboard.press("Control+z")
    assert _count(page, 6) == 0
    page.keyboard.press("Control+Shift+z")
    assert _count(page, 6) == painted
    # polygon with HD (value 1, key 2); drag a vertex before closing (edit)
    page.keyboard.press("2")
    page.keyboard.press("p")
    for x, y in ((300, 600), (700, 600), (650, 900)):
        page.mouse.click(*_xy(page, x, y))
    page.mouse.move(*_xy(page, 650, 900))
    page.mouse.down()
    page.mouse.move(*_xy(page, 700, 950), steps=3)
    page.mouse.up()
    page.keyboard.press("Enter")
    assert abs(_count(page, 1) - 0.5 * (700 - 300) * (950 - 600)) < 0.05 * 70000
    # undo brings the polygon back as editable vertices; move one, refill
    page.keyboard.press("Control+z")
    assert _count(page, 1) == 0 and page.evaluate("window.__ann.state.poly.length") == 3
    page.mouse.move(*_xy(page, 700, 950))
    page.mouse.down()
    page.mouse.move(*_xy(page, 700, 1000), steps=3)
    page.mouse.up()
    page.keyboard.press("Enter")
    poly = _count(page, 1)
    expect = 0.5 * (700 - 300) * (1000 - 600)  # right triangle (300,600),(700,600),(700,1000)
    assert abs(poly - expect) / expect < 0.05
    # superpixel click-to-fill with WR (value 3, key 4) on the bright "fish"
    page.keyboard.press("4")
    page.keyboard.press("s")
    page.mouse.click(*_xy(page, 1440, 540))
    page.wait_for_function("window.__ann.count(3) > 0", timeout=60_000)
    sp = _count(page, 3)
    assert 200 < sp < 1920 * 1080 / 20
    # eraser with size 1 removes exactly one pixel
    page.keyboard.press("e")
    page.evaluate("window.__ann.setSize(1)")
    page.mouse.click(*_xy(page, 1440.5, 540.5))
    assert _count(page, 3) == sp - 1
    page.keyboard.press("Control+z")
    # the ui stays in sync: legend shows the current class
    assert page.locator("#legend li.active").inner_text().startswith("WR")
    h_before = page.evaluate("window.__ann.hash()")
    page.keyboard.press("Control+s")
    page.wait_for_function("window.__ann.state.base === 1 && !window.__ann.state.dirty", timeout=30_000)
    # a second small save to time a typical delta save
    page.keyboard.press("b")
    page.evaluate("window.__ann.setSize(8)")
    page.mouse.move(*_xy(page, 1000, 100))
    page.mouse.down()
    page.mouse.move(*_xy(page, 1100, 120), steps=10)
    page.mouse.up()
    page.keyboard.press("Control+s")
    page.wait_for_function("window.__ann.state.base === 2", timeout=30_000)
    h_saved = page.evaluate("window.__ann.hash()")
    assert h_saved != h_before
    wr = _count(page, 3)
    assert wr > sp
    metrics = page.evaluate("window.__ann.metrics")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "annotate-editor.png"))
    page.reload()
    page.wait_for_function("window.__ann && window.__ann.ready", timeout=60_000)
    assert page.evaluate("window.__ann.hash()") == h_saved
    assert page.evaluate("window.__ann.state.base") == 2
    assert page.locator("#conflict").is_hidden() and page.locator("#save").is_visible()
    page.close()
    m, headers = _server_mask(env, item)
    assert headers["x-author"] == "ann" and "brush" in headers["x-tool"]
    assert {int(v) for v in np.unique(m)} == {0, 1, 3, 6}
    assert int((m == 1).sum()) == poly and int((m == 3).sum()) == wr
    stroke = np.array(metrics["stroke"])  # brush / eraser pointer handlers only
    frame = np.array(metrics["frame"])
    report = {
        "frame": "1920x1080",
        "stroke_handler_ms": {
            "median": float(np.median(stroke)),
            "p95": float(np.percentile(stroke, 95)),
            "max": float(stroke.max()),
            "n": int(stroke.size),
        },
        "event_to_next_frame_ms": {"median": float(np.median(frame)), "p95": float(np.percentile(frame, 95))},
        "tool_ops_ms": {
            "median": float(np.median(metrics["op"])),
            "max": float(np.max(metrics["op"])),
            "n": len(metrics["op"]),
        },
        "save_ms": metrics["save"],
        "load_ms": metrics["load"],
    }
    (ARTIFACTS / "annotate-latency.json").write_text(json.dumps(report, indent=2))
    print(json.dumps(report))
    assert report["stroke_handler_ms"]["p95"] < 16
    assert max(metrics["save"]) < 1000  # the 200 ms target is reported; CI machines are noisy


def test_saliency_prelabel_accept_and_edit(env, browser):
    item = env["saliency"]
    page = browser.new_page(viewport={"width": 1200, "height": 800})
    _open(page, env, item)
    page.select_option("#model", "spectral-residual")
    page.click("#prelabel")
    page.wait_for_function("window.__ann.proposal() !== null", timeout=60_000)
    assert _count(page, 255) == 0  # a proposal layer: the mask is untouched until accepted
    page.click("#proposal-accept")
    page.wait_for_function("window.__ann.state.base === 1", timeout=30_000)
    pre = _count(page, 255)
    assert pre > 0
    page.focus("#viewport")
    page.keyboard.press("e")
    page.evaluate("window.__ann.setSize(60)")
    # erase a band through the salient "fish"
    page.mouse.move(*_xy(page, 300, 240))
    page.mouse.down()
    page.mouse.move(*_xy(page, 639, 240), steps=20)
    page.mouse.up()
    edited = _count(page, 255)
    assert edited < pre
    # annotate on an enhanced view: the image changes, the mask (raw-frame grid) does not
    h = page.evaluate("window.__ann.hash()")
    raw_px = page.evaluate("Array.from(window.__ann.state.pix.slice(0, 400))")
    page.select_option("#view", "gw-clahe")
    page.wait_for_function(
        "window.__ann.state.view === 'gw-clahe' && window.__ann.state.pix && "
        f"Array.from(window.__ann.state.pix.slice(0, 400)).join() !== '{','.join(map(str, raw_px))}'",
        timeout=60_000,
    )
    page.focus("#viewport")
    page.keyboard.press("o")  # outline-only overlay
    assert page.evaluate("window.__ann.state.outline") and page.evaluate("window.__ann.hash()") == h
    page.screenshot(path=str(ARTIFACTS / "annotate-saliency-enhanced-outline.png"))
    page.click("#save")
    page.wait_for_function("window.__ann.state.base === 2", timeout=30_000)
    page.close()
    m, headers = _server_mask(env, item)
    assert int((m == 255).sum()) == edited and set(np.unique(m)) <= {0, 255}
    assert "eraser" in headers["x-tool"]
    tools = [v["tool"] for v in env["c"].get(f"/v1/items/{item['id']}/annotations").json()["data"]]
    assert tools[0].startswith("prelabel:spectral-residual") and len(tools) == 2
    assert not m[215:265, 300:630].any()


def test_two_editors_same_item_one_conflict(env, browser):
    c = env["c"]
    ds = c.post("/v1/datasets", json={"name": "b-conflict", "task": "suim"}).json()
    png = cv2.imencode(".png", _frame(320, 240))[1].tobytes()
    item = c.post(f"/v1/datasets/{ds['id']}/items", files={"file": ("f.png", png, "image/png")}).json()
    pages = [browser.new_page(viewport={"width": 1100, "height": 700}) for _ in range(2)]
    for k, page in enumerate(pages):
        _open(page, env, item)
        page.focus("#viewport")
        page.keyboard.press(str(k + 2))  # class HD / PF
        page.keyboard.press("r")
        page.mouse.move(*_xy(page, 20 + 100 * k, 20))
        page.mouse.down()
        page.mouse.move(*_xy(page, 80 + 100 * k, 90), steps=4)
        page.mouse.up()
    pages[0].click("#save")
    pages[0].wait_for_function("window.__ann.state.base === 1", timeout=30_000)
    pages[1].click("#save")
    pages[1].locator("#conflict").wait_for(state="visible", timeout=30_000)
    assert "v1 by ann" in pages[1].locator("#conflict-text").inner_text()
    pages[1].click("#conflict-theirs")
    pages[1].wait_for_function("window.__ann.state.base === 1 && !window.__ann.state.dirty", timeout=30_000)
    assert pages[1].evaluate("window.__ann.hash()") == pages[0].evaluate("window.__ann.hash()")
    assert pages[1].evaluate("window.__ann.count(2)") == 0 and pages[1].evaluate("window.__ann.count(1)") == 61 * 71
    for page in pages:
        page.close()


def test_rect_fill_holes_grow_shrink_wand_fill(env, browser):
    c = env["c"]
    ds = c.post("/v1/datasets", json={"name": "b-tools", "task": "suim"}).json()
    png = cv2.imencode(".png", _frame(320, 240))[1].tobytes()
    item = c.post(f"/v1/datasets/{ds['id']}/items", files={"file": ("f.png", png, "image/png")}).json()
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    _open(page, env, item)
    page.focus("#viewport")
    page.keyboard.press("2")  # HD
    page.keyboard.press("r")
    page.mouse.move(*_xy(page, 10.5, 10.5))
    page.mouse.down()
    page.mouse.move(*_xy(page, 49.5, 49.5), steps=3)
    page.mouse.up()
    assert _count(page, 1) == 40 * 40
    page.keyboard.press("e")
    page.evaluate("window.__ann.setSize(1)")
    for x, y in ((20, 20), (21, 20), (30, 31)):
        page.mouse.click(*_xy(page, x + 0.5, y + 0.5))
    assert _count(page, 1) == 1600 - 3
    page.keyboard.press("h")  # fill holes
    assert _count(page, 1) == 1600
    page.keyboard.press("+")  # grow by 1 px (4-neighbourhood) into background
    assert _count(page, 1) == 42 * 42 - 4
    page.keyboard.press("-")  # shrink by 1 px: back to the square, then one ring less
    assert _count(page, 1) == 1600
    page.keyboard.press("-")
    assert _count(page, 1) == 38 * 38
    page.keyboard.press("Control+z")
    page.keyboard.press("Control+z")
    assert _count(page, 1) == 42 * 42 - 4
    # magic wand on the bright disc (image colours within tolerance) → FV
    page.keyboard.press("7")
    page.keyboard.press("w")
    page.mouse.click(*_xy(page, 240.5, 120.5))
    disc = _count(page, 6)
    assert abs(disc - np.pi * 40**2) < 0.1 * np.pi * 40**2
    # mask flood fill (F): the background region around → RO (value 4, key 5)
    page.keyboard.press("5")
    page.keyboard.press("f")
    page.mouse.click(*_xy(page, 150.5, 200.5))
    assert _count(page, 4) == 320 * 240 - disc - (42 * 42 - 4) and _count(page, 0) == 0
    page.close()


def test_suim_prelabel_is_a_proposal_until_accepted(env, browser):
    """Imported labels survive a pre-label (even with autosave on) until Accept; Discard saves nothing;
    Accept saves exactly one version; the default model of a SUIM task is a segmentation model."""
    c = env["c"]
    ds = c.post("/v1/datasets", json={"name": "b-prelabel", "task": "suim"}).json()
    png = cv2.imencode(".png", _frame(320, 240))[1].tobytes()
    item = c.post(f"/v1/datasets/{ds['id']}/items", files={"file": ("f.png", png, "image/png")}).json()
    labels = np.zeros((240, 320), np.uint8)
    labels[10:120, 10:150] = 1  # HD
    labels[130:230, 170:310] = 4  # RO
    labels[150:240, 0:100] = 5  # RI
    assert (
        c.put(
            f"/v1/items/{item['id']}/annotations",
            content=cv2.imencode(".png", labels)[1].tobytes(),
            headers={"If-Match": '"v0"', "Content-Type": "image/png"},
        ).status_code
        == 200
    )
    default = c.get("/v1/datasets/tasks").json()["prelabel_defaults"]["suim"]

    def n_versions():
        return c.get(f"/v1/items/{item['id']}/annotations").json()["count"]

    page = browser.new_page(viewport={"width": 1200, "height": 800})
    page.goto(f"{env['srv'].base}/static/annotate/index.html?item={item['id']}&token={env['token']}")
    page.wait_for_function("window.__ann && window.__ann.ready", timeout=60_000)
    assert page.evaluate("document.getElementById('autosave').checked")  # autosave stays on in this test
    assert page.input_value("#model") == default
    h0 = page.evaluate("window.__ann.hash()")
    page.click("#prelabel")
    page.wait_for_function("window.__ann.proposal() !== null", timeout=120_000)
    assert page.is_visible("#proposal") and page.is_visible("#proposal-accept")
    page.screenshot(path=str(ARTIFACTS / "annotate-prelabel-proposal.png"))
    page.wait_for_timeout(6500)  # longer than the 5 s autosave period
    assert page.evaluate("window.__ann.hash()") == h0 and n_versions() == 1
    page.click("#proposal-discard")
    assert not page.is_visible("#proposal") and page.evaluate("window.__ann.proposal()") is None
    page.wait_for_timeout(500)
    assert page.evaluate("window.__ann.hash()") == h0 and n_versions() == 1
    m, _ = _server_mask(env, item)
    assert np.array_equal(m, labels)
    # again, zoomed in on the top-left: "Accept in view" writes the proposal there only, one version
    page.click("#prelabel")
    page.wait_for_function("window.__ann.proposal() !== null", timeout=120_000)
    page.evaluate("Object.assign(window.__ann.state, {zoom: 8, panX: 0, panY: 0})")
    x0, y0, x1, y1 = (page.evaluate("window.__ann.visibleRect()")[k] for k in ("x0", "y0", "x1", "y1"))
    assert (x0, y0) == (0, 0) and 0 < x1 < 320 and 0 < y1 < 240
    page.click("#proposal-accept-view")
    page.wait_for_function("window.__ann.state.base === 2", timeout=30_000)
    page.wait_for_timeout(6000)  # autosave has nothing left to save
    assert n_versions() == 2
    m, headers = _server_mask(env, item)
    assert headers["x-tool"].startswith(f"prelabel:{default}")
    r = c.post(f"/v1/items/{item['id']}/prelabel", json={"model": default})
    proposal = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_UNCHANGED)
    inside = np.zeros(labels.shape, bool)
    inside[y0:y1, x0:x1] = True
    assert np.array_equal(m[inside], proposal[inside]) and np.array_equal(m[~inside], labels[~inside])
    # and accept all: exactly one more version, holding the whole proposal
    page.click("#prelabel")
    page.wait_for_function("window.__ann.proposal() !== null", timeout=120_000)
    counts = page.evaluate("window.__ann.proposal().counts")
    page.click("#proposal-accept")
    page.wait_for_function("window.__ann.state.base === 3", timeout=30_000)
    assert n_versions() == 3
    m, _ = _server_mask(env, item)
    assert np.array_equal(m, proposal)
    assert {int(k): v for k, v in counts.items()} == {int(v): int((m == v).sum()) for v in np.unique(m)}
    page.close()
