"""As a pilot, in headless Chromium: the dashboard's Live view stays responsive while a model's
backend selection runs in the same process (issue 19: the stream once fell from 14.9 to 1.7 fps).

A clean data dir (no `engine/selection.json`), so `Registry.prepare` really measures the shipped
learned models in the background, the way `seascope serve` starts it for the default pipelines.
While it measures, the browser keeps receiving new live frames (the counter advances and the
picture on the canvas changes) and a click (the UIQM readout box) is answered. Bounds are generous: they
assert that progress happened, not how fast. Screenshot: `test-artifacts/live-during-selection.png`.
"""

from __future__ import annotations

import os
import shutil
import threading
import time

import numpy as np
import pytest
from test_browser_dashboard import ARTIFACTS, CHROMIUM, free_port
from test_browser_player import ARGS, decode, wait_for

pytestmark = pytest.mark.browser

#: learned models queued for selection (one at a time): long enough that the checks run inside it
SELECTED = (
    "funie-gan",
    "svam-net-light",
    "suim-mobilenetv2",
    "ddd",
    "svam-net",
    "suim-net-rsb",
    "suim-net-vgg",
    "e-light",
    "funie-gan-up",
    "deep-sesr-2x",
    "srdrm-2x",
)


@pytest.fixture()
def dash(tmp_path):
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian chromium not installed")
    pytest.importorskip("playwright")
    from app.core.config import Settings
    from app.services import SAMPLE_CLIP, Services
    from app.views.dashboard import Dashboard

    if not SAMPLE_CLIP.is_file():
        pytest.skip("sample clip missing (seascope sample-media)")
    data = tmp_path / "data"
    # backend "auto" explicitly: the test suite pins the reference backend in the environment (conftest)
    svc = Services.create(Settings(data_dir=data, dashboard=False, backend="auto"), start_jobs=False)
    assert not (data / "engine" / "selection.json").exists()
    clip = data / "live.mp4"
    shutil.copyfile(SAMPLE_CLIP, clip)  # a file played as live (streams may read the data dir)
    stream = svc.streams.create(str(clip), "gw-clahe")
    d = Dashboard.start(svc, "127.0.0.1", free_port())
    try:
        yield d, stream
    finally:
        d.stop()
        svc.close()


def canvas_png(page) -> np.ndarray:
    return decode(page.locator("canvas").first.screenshot())


class Sampler:
    """Samples, every 20 ms, the live frames the player has sent to the browser (each `show_live`
    replaces `last_shown`), the stream's processed count and whether a selection is measuring."""

    def __init__(self, player, stream, measuring) -> None:
        self.player, self.stream, self.measuring = player, stream, measuring
        self.shown, self.rows, self._stop = 0, [], threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)
        self._th.start()

    def _run(self) -> None:
        last = None
        while not self._stop.is_set():
            cur = self.player.last_shown
            if cur is not last and cur.get("live"):
                self.shown += 1
                last = cur
            self.rows.append((self.shown, self.stream.processed, self.measuring()))
            time.sleep(0.02)

    def during(self) -> tuple[int, int, float]:
        """(frames shown, frames processed, seconds) while a selection was measuring."""
        shown = processed = n = 0
        for (s0, p0, m0), (s1, p1, m1) in zip(self.rows, self.rows[1:]):
            if m0 and m1:
                shown, processed, n = shown + s1 - s0, processed + p1 - p0, n + 1
        return shown, processed, n * 0.02

    def stop(self) -> None:
        self._stop.set()
        self._th.join(2)


def click_uiqm(page, player) -> float:
    """Click the UIQM readout checkbox; seconds until the server's callback has run (its answer)."""
    was, t0 = player.state.uiqm, time.time()
    page.get_by_role("checkbox", name="UIQM readout").click()
    wait_for(lambda: player.state.uiqm != was, 120, "the click's answer")
    return time.time() - t0


def test_live_view_stays_responsive_while_a_selection_runs(dash):
    from playwright.sync_api import sync_playwright

    d, stream = dash
    reg = d.svc.registry
    models = [m for m in SELECTED if m in reg]
    if not models:
        pytest.skip("no shipped learned model to select")

    def measuring() -> bool:
        return any(reg.selection_state(m) == "measuring" for m in models)

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        sampler = None
        try:
            before = set(d.players)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.set_default_timeout(120_000)  # a loaded 2-core machine: generous, progress is what counts
            page.goto(f"http://127.0.0.1:{d.port}", wait_until="domcontentloaded")
            player = d.players[max(wait_for(lambda: set(d.players) - before, 180, "a player"))]
            page.get_by_role("combobox", name="Source").click()
            page.get_by_role("option", name=f"● live · {stream.id}", exact=False).first.click()
            wait_for(lambda: player.last_shown.get("live"), 120, "live frames")
            sampler = Sampler(player, stream, measuring)
            t_idle = click_uiqm(page, player)  # the same click without a selection
            n0, t0 = sampler.shown, time.time()
            time.sleep(2.0)
            fps_idle = (sampler.shown - n0) / (time.time() - t0)

            # the backend selection starts (clean data dir: it measures for real) while the pilot watches
            reg.prepare_in_background(models)
            wait_for(measuring, 120, "a selection measuring")
            clicks, shots, t_end = [], [], time.time() + 300
            while measuring() and (not clicks or len(shots) < 2) and time.time() < t_end:
                shot = canvas_png(page)
                if measuring():
                    shots.append(shot)
                t_click = click_uiqm(page, player)
                if measuring():
                    clicks.append(t_click)  # sent and answered while the selection measured
            page.screenshot(path=str(ARTIFACTS / "live-during-selection.png"))
            shown, processed, secs = sampler.during()
            print(
                f"without a selection: click answered in {t_idle:.2f} s, {fps_idle:.1f} frames/s shown; during "
                f"the selection: clicks answered in {[round(c, 2) for c in clicks]} s, {shown} frames shown and "
                f"{processed} processed in {secs:.1f} s ({shown / max(secs, 1e-6):.1f} frames/s shown)"
            )
            assert clicks, "no click was answered while the selection measured"
            assert shown >= 3 and processed >= 3, (shown, processed, secs)
            assert len(shots) >= 2, "fewer than two canvas pictures taken while the selection measured"
            # the browser got them: the picture changed between two moments of the selection
            assert np.abs(shots[0] - shots[-1]).mean() > 1.0
            page.close()
        finally:
            if sampler is not None:
                sampler.stop()
            browser.close()
            reg.selector.cancel_pending()  # the rest of the suite does not run beside queued selections
    # the selection was real and finishes on its own: a measured choice lands in the clean cache
    assert wait_for(lambda: reg.selection_state(models[0]) in ("done", "failed"), 180, "the first selection")
    assert reg.selection_state(models[0]) == "done"
    assert (d.svc.settings.data_dir / "engine" / "selection.json").is_file()
    wait_for(lambda: not measuring(), 180, "the selection measuring now to end")
