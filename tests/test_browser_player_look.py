"""As a pilot, in headless Chromium: the player opens on the default live look and names it, and
the `suim` mask overlay has one checkbox per SUIM class — unchecked classes are not drawn.

Screenshots (look at them): `test-artifacts/player-default-look.png`,
`player-suim-all-classes.png`, `player-suim-no-classes.png`, `player-suim-one-class.png`.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
from test_browser_dashboard import ARTIFACTS
from test_browser_player import browser, choose, dash, ingest, open_player, wait_for  # noqa: F401 - fixtures

pytestmark = pytest.mark.browser


def drawn_share(player) -> float:
    """Share of the shown (processed-view) frame that differs from the raw frame, label rows excluded."""
    shown, raw = player.last_shown["image"].astype(int), player.current[1].astype(int)
    h = raw.shape[0]
    return float((np.abs(shown - raw).max(axis=2) > 12)[: h - 30].mean())


def rerendered(player, before):
    return lambda: (
        player.last_shown.get("image") is not None
        and player.last_shown["image"] is not before
        and player.last_shown.get("pipeline") == "suim"
    )


def test_default_look_is_named_and_mask_classes_toggle(dash, browser):  # noqa: F811 - pytest fixtures
    image = shared_path("data", "real-dev", "suim", "images", "d_r_47_.jpg")
    page, player = open_player(dash, browser, 1400, 900)
    look = player.look
    assert look is not None and player.state.pipeline == look.pipeline
    page.get_by_text("Default look:", exact=False).first.wait_for(timeout=10_000)
    assert page.get_by_text(look.name, exact=False).count() >= 1
    wait_for(lambda: player.last_shown.get("pipeline") == look.pipeline, timeout=60, what="a default-look frame")
    time.sleep(1.0)
    page.screenshot(path=str(ARTIFACTS / "player-default-look.png"))

    row = ingest(dash.svc, Path(image).read_bytes(), "suim-d_r_47.jpg")
    page.get_by_role("combobox", name="Source").click()
    page.get_by_role("option", name=f"{row.id} · suim-d_r_47.jpg", exact=True).click()
    choose(page, "View", "processed")
    choose(page, "Pipeline", "suim")
    wait_for(
        lambda: (
            player.last_shown.get("pipeline") == "suim"
            and player.state.view == "processed"
            and player.last_shown.get("timings")
        ),
        timeout=120,
        what="a suim frame",
    )
    boxes = {
        code: page.get_by_role("checkbox", name=label)
        for code, label in ((c, f"{c} {h.label.split(' ', 1)[1]}") for c, h in player.gui_classes.items())
    }
    boxes["HD"].wait_for(timeout=10_000)  # the per-class toggles appear with the mask output
    time.sleep(1.0)
    page.screenshot(path=str(ARTIFACTS / "player-suim-all-classes.png"))
    everything = drawn_share(player)
    shares = player.last_shown["shares"]
    assert everything > 0.10, f"the SUIM overlay covers only {everything:.1%} of the frame"

    for box in boxes.values():  # uncheck every class: nothing is drawn
        box.click()
    wait_for(lambda: player.state.hidden == frozenset(boxes), timeout=10, what="all classes hidden")
    before = player.last_shown["image"]
    with player.state.lock:
        player.state.dirty = True
    wait_for(rerendered(player, before), timeout=60, what="a redraw without classes")
    time.sleep(1.0)
    page.screenshot(path=str(ARTIFACTS / "player-suim-no-classes.png"))
    assert drawn_share(player) < 0.01

    top = max((c for c in shares if c != "BW"), key=shares.get)  # the largest drawn class comes back alone
    boxes[top].click()
    wait_for(lambda: player.state.hidden == frozenset(boxes) - {top}, timeout=10, what=f"{top} shown again")
    before = player.last_shown["image"]
    with player.state.lock:
        player.state.dirty = True
    wait_for(rerendered(player, before), timeout=60, what=f"a redraw with {top} only")
    time.sleep(1.0)
    page.screenshot(path=str(ARTIFACTS / "player-suim-one-class.png"))
    one = drawn_share(player)
    print(
        f"suim overlay: all classes {everything:.1%} of the frame drawn, none {0:.1%}, {top} only {one:.1%} "
        f"(its pixel share {shares[top]:.1%})"
    )
    assert 0.5 * shares[top] < one < min(everything, 1.5 * shares[top] + 0.05)
    page.close()
