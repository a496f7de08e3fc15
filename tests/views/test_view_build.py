"""Every dashboard panel is a `build()` function: against a real viser server (no browser) the named
handles exist and a callback does what it did before; the dashboard composes one client's panels
through those functions. Plus the GUI-free rules the views now delegate to."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

viser = pytest.importorskip("viser")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from attention_fakes import classical_registry, register_fakes  # noqa: E402

from app.pipeline.player_loop import NONE, PlayerState  # noqa: E402
from app.pipeline.registry import Pipelines  # noqa: E402
from app.render.viewport import ViewGeometry  # noqa: E402


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    try:
        yield srv
    finally:
        srv.stop()


def _client(server, cid: int = 0):
    """The server's GUI and scene as one client (what `build()` functions receive)."""
    return SimpleNamespace(
        gui=server.gui,
        scene=server.scene,
        client_id=cid,
        atomic=server.atomic,
        send_file_download=server.send_file_download,
    )


@pytest.fixture(scope="module")
def registry():
    reg = classical_registry()
    register_fakes(reg)
    return reg


def _wait(cond, timeout: float = 5.0) -> bool:
    end = time.time() + timeout
    while time.time() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


# -- attention -------------------------------------------------------------------------------------
def test_attention_build_has_named_handles_and_its_callbacks_drive_the_engine(server, registry):
    from app.views import attention_view

    player = SimpleNamespace(
        state=PlayerState(),
        gates=[],
        overlays=[],
        gui_pipeline=server.gui.add_dropdown("pipe", [NONE, "gw-clahe"], initial_value=NONE),
        geometry=ViewGeometry(320, 240, 0, 0, "split", 320, 240),
    )
    view = attention_view.build(_client(server), SimpleNamespace(registry=registry), player)
    for name in (
        "gui_mode",
        "gui_sal",
        "gui_opacity",
        "gui_thr",
        "gui_rois",
        "gui_info",
        "gui_suim",
        "gui_head",
        "gui_legend",
        "gui_gauge",
        "gui_quality",
        "gui_ondemand",
        "gui_qthr",
    ):
        assert getattr(view, name) is not None, name
    assert tuple(view.gui_mode.options) == attention_view.MODES
    assert player.gates == [view.engine.gate] and player.overlays == [view.overlay]
    view.gui_mode.value = "saliency"  # a real handle: the value setter runs the callback
    assert view.engine.settings.mode == "saliency" and player.state.dirty and view.gui_sal.visible
    view.gui_mode.value = "class-aware"  # into class-aware: the dissertation's HD = RO = FV = WR = 1
    assert {c for c, h in view.gui_classes.items() if h.value} == set(attention_view.CLASS_AWARE)
    assert set(view.engine.settings.visible) == set(attention_view.CLASS_AWARE)
    view.gui_ondemand.value = True  # no pipeline yet: an enhancer to switch on and off
    assert player.gui_pipeline.value == "gw-clahe" and view.engine.settings.on_demand
    rng = np.random.default_rng(0)
    bright = np.clip(200 + rng.normal(0, 10, (240, 320, 3)), 0, 255).astype(np.uint8)
    assert player.gates[0](0, bright) is False  # E-Light fake: quality 0.78 > 0.55 → enhancer off
    player.overlays[0](0, bright, None, None)
    assert "E-Light" in view.gui_quality.content and "off (quality ok)" in view.gui_quality.content


def test_attention_engine_and_gate_live_outside_the_views():
    from app.pipeline import attention
    from app.systems.saliency import on_demand
    from app.views import attention_view

    assert attention_view.AttentionEngine is attention.AttentionEngine
    assert attention_view.hysteresis is on_demand.hysteresis and attention_view.quality_band is on_demand.quality_band
    assert attention.default_classes("none", "saliency") is None
    assert attention.default_classes("SUIM", "class-aware") == attention.CLASS_AWARE
    assert set(attention.default_classes("class-aware", "SUIM")) == set(attention_view.SUIM_CODES)
    assert attention.roi_summary({"rois": [(1, 2, 30, 40)]}) == "1 RoI(s): **1** 30×40 @ (1,2)"
    assert attention.roi_summary({"rois": [], "error": attention.NO_SUIM}) == attention.NO_SUIM


def test_the_on_demand_stage_and_the_dashboard_gate_agree(registry):
    """The `on-demand-enhance` stage and `on_demand.hysteresis` switch on the same frames."""
    from app.frames import Frame
    from app.systems.saliency.on_demand import hysteresis, quality_band

    run = Pipelines(registry).build("on-demand-enhance")
    _, low, high = quality_band("e-light", None, registry)
    on, rng = False, np.random.default_rng(1)
    for i, level in enumerate((60, 128, 200, 128, 60, 128)):
        img = np.clip(level + rng.normal(0, 10, (48, 64, 3)), 0, 255).astype(np.uint8)
        out = run.process(Frame(img, i)).outputs
        on = hysteresis(on, float(out["quality"]), low, high)
        assert bool(out["enhancing"]) == on, (i, level)


# -- player ----------------------------------------------------------------------------------------
def test_player_build_named_handles_and_short_callbacks(server, registry):
    from app.views import player as player_view

    svc = SimpleNamespace(
        registry=registry,
        pipelines=Pipelines(registry),
        media=SimpleNamespace(list=lambda: [], get=lambda _i: None),
        streams=SimpleNamespace(list=lambda: [], get=lambda _i: None),
        recorders={},
    )
    player = player_view.build(_client(server), svc, None)
    try:
        for name in (
            "gui_media",
            "gui_pipeline",
            "gui_look",
            "gui_output",
            "gui_view",
            "gui_split",
            "gui_frame",
            "gui_play",
            "gui_steps",
            "gui_speed",
            "gui_uiqm",
            "gui_status",
            "gui_cancel",
            "gui_timings",
            "gui_mask_folder",
            "gui_mask_legend",
            "gui_url",
            "gui_add",
            "gui_snapshot",
            "gui_record",
            "gui_fps_cap",
            "gui_live",
        ):
            assert getattr(player, name) is not None, name
        assert player.timeline.gui_jump is not None and tuple(player.gui_media.options) == (NONE,)
        reset = []
        player.on_reset.append(lambda: reset.append(1))
        player.gui_pipeline.value = "gw-clahe"
        assert player.state.pipeline == "gw-clahe" and reset == [1]
        assert player.gui_timings.content == "_waiting for the first frame of `gw-clahe`…_"
        player.gui_view.value = "original"
        assert player.state.view == "original" and player.gui_split.visible is False
        player.gui_play.value = True  # a click
        assert player.state.playing and player.gui_play.label == "Pause"
        player.gui_steps.value = "Next"  # steps pause and clip to the media (one frame here)
        assert not player.state.playing and player.state.index == 0 and player.gui_play.label == "Play"
        player.gui_fps_cap.value = 20
        assert player.max_display_fps == 20.0
        svc.streams.create = lambda url, pid, params: (_ for _ in ()).throw(ValueError("no source"))
        player.gui_add.value = True  # the stream service refuses: the panel says why
        assert player.gui_live.content == "⚠️ no source"
        player.gui_record.value = True
        assert player.gui_live.content == "⚠️ recording needs a ● live source"
        assert _wait(lambda: "No media" in player.gui_status.content)
    finally:
        player.close()


def test_player_rules_are_pure_functions():
    from app.pipeline import player_controls as pc

    media = SimpleNamespace(
        list=lambda: [SimpleNamespace(id="m1", filename="clip.mp4")],
        get=lambda i: SimpleNamespace(id=i, filename="clip.mp4", kind="video", frame_count=24),
    )
    streams = SimpleNamespace(
        list=lambda: [SimpleNamespace(id="s1", url="udp://@:5600")], get=lambda i: SimpleNamespace(url="udp://@:5600")
    )
    opts = pc.source_options(streams, media)
    assert opts == [f"{pc.LIVE} · s1 · udp://@:5600", "m1 · clip.mp4"]
    assert [pc.parse_source(o) for o in opts + [NONE]] == [("s1", None), (None, "m1"), (None, None)]
    assert pc.source_hint(opts[0], streams, media) == "live stream s1: udp://@:5600"
    assert pc.source_hint(opts[1], streams, media) == "clip.mp4 (m1, video, 24 frames)"
    assert [pc.step_index(s, 5, 10) for s in pc.STEPS] == [0, 4, 6, 9]
    assert pc.step_index("Prev", 0, 10) == 0 and pc.step_index("Next", 9, 10) == 9 and pc.step_index("Last", 0, 0) == 0
    assert pc.cancel_target("gw-clahe", "funie-gan", ["(none)", "gw-clahe"]) == "gw-clahe"
    assert pc.cancel_target("funie-gan", "funie-gan", ["funie-gan"]) == NONE


def test_hud_lines():
    from app.render import hud

    assert hud.frame_status(0, 10, 0.5, 64, 48, 12.0, None) == "**Frame** 1/10 · t = 0.50 s · 64×48 · source 12.00 fps"
    assert hud.frame_status(0, 10, 0.5, 64, 48, 12.0, 9.87).endswith(" · shown **9.9 fps**")
    assert hud.class_shares({"classes": [{"code": "HD", "share": 0.25}, "x"]}) == {"HD": 0.25}
    assert hud.class_shares(None) == {} and hud.class_shares({"classes": "no"}) == {}
    assert hud.preparing_status(["a", "b"]).endswith("`a`, `b` (measuring backends…) · **0.0 s**")
    s = {
        "state": "running",
        "kind": "udp",
        "fps_in": 30.0,
        "fps": 29.5,
        "frames_dropped": 2,
        "url": "udp://x",
        "reconnects": 0,
        "last_error": None,
    }
    assert hud.live_status(s, 12).endswith("dropped 2 · ⏺ recording 12 frames")
    table = hud.live_table({"p50": 10, "p95": 20, "p99": 30}, {"gw-clahe": 3.25}, {"q": 0.5, "flag": True})
    assert "| gw-clahe | 3.2 ms |" in table and "| q | 0.5 |" in table and "flag" not in table
    assert hud.live_info(s) == "`udp://x` · reconnects 0"


# -- the other panels ------------------------------------------------------------------------------
def test_follow_build_feeds_its_trace(server):
    from app.views import follow_view

    panel = follow_view.build(_client(server), None, None)
    assert panel.gui_boxes.content == follow_view.describe_boxes(None) and panel.root is not None
    panel.update(
        {
            "boxes": [{"label": "diver", "score": 0.9, "box": [1, 2, 3, 4]}],
            "yaw": 0.5,
            "pitch": 0.0,
            "surge": 0.2,
            "state": "tracking",
        }
    )
    assert "| diver | 0.90 | 1, 2, 3, 4 |" in panel.gui_boxes.content
    assert list(panel.trace.history) == [(1, 0.5, 0.0, 0.2, "tracking")]
    traj = [{"frame": 7, "box": [10, 10, 20, 30]}]
    panel.update(
        {
            "spectrum": {"freqs": [0, 1, 2], "amplitudes": [1, 80, 2]},
            "trajectory": traj,
            "mdpm": {"grid": [4, 5]},
            "detected": True,
            "box": [10, 10, 20, 30],
        }
    )
    assert panel.trace.size == (100, 120) and list(panel.trace.track) == [(7, [10, 10, 20, 30])]
    assert panel.gui_detector.content.startswith("**Detector:** MDPM")
    panel.update({})  # a pipeline without a detector clears the table
    assert panel.gui_boxes.content == follow_view.NO_DETECTOR
    panel.reset()
    assert not panel.trace.track and not panel.trace.history


def test_restoration_zoom_jobs_media_robot_builds(server, registry, tmp_path):
    from app.views import jobs_panel, media_browser, restoration_view, results_dock, robot_panel
    from app.views import zoom as zoom_view

    client = _client(server)
    frame = np.random.default_rng(0).integers(0, 255, (48, 64, 3), np.uint8)
    player = SimpleNamespace(
        current=(3, frame),
        geometry=ViewGeometry(64, 48, 0, 0, "original", 64, 48),
        roi_box=None,
        state=SimpleNamespace(dirty=False, media_id=None, pipeline=NONE),
    )
    svc = SimpleNamespace(registry=registry, pipelines=Pipelines(registry))
    results = results_dock.build(client)
    rest = restoration_view.build(client, svc, player, results=results)
    assert rest.gui_a.value == "gw-clahe" and rest.gui_sesr.disabled  # no SESR model registered
    r = rest.compare()
    assert r is not None and rest.gui_cmp_info.content.startswith("frame 3 · input UIQM")
    assert rest.gui_cmp_img.visible and results.shown
    zoom = zoom_view.build(client, svc, player, results=results)
    assert zoom.gui_model.value == zoom_view.AUTO
    z = zoom.zoom((8, 8, 20, 16))  # bicubic: the only SR model of the classical registry
    assert z is not None and z["box"] == (8, 8, 20, 16) and player.roi_box == (8, 8, 20, 16)
    assert z["shape"][:2] == (16 * z["scale"], 20 * z["scale"]) and "RoI x=8 y=8 20×16" in zoom.gui_info.content
    assert zoom.zoom((0, 0, 3, 3)) is None and "too small" in zoom.gui_info.content

    created = []
    jobs = SimpleNamespace(list=lambda n: [], create=lambda m, p, o: created.append((m, p)) or SimpleNamespace(id="j9"))
    panel = jobs_panel.build(client, SimpleNamespace(jobs=jobs), player)
    panel.gui_start.value = True  # a click with no media: refused with the reason
    assert "choose media and a pipeline" in panel.gui_msg.content and not created
    player.state.media_id, player.state.pipeline = "m1", "gw-clahe"
    panel.gui_start.value = True
    assert created == [("m1", "gw-clahe")] and panel.gui_msg.content == "Started job `j9`."

    changed, deleted = [], []
    media = SimpleNamespace(list=lambda: [], delete=lambda mid: deleted.append(mid) or True)
    browser = media_browser.build(
        client,
        SimpleNamespace(media=media, jobs=SimpleNamespace(list=lambda n: [SimpleNamespace(media_id="busy")])),
        "http://h:1",
        on_change=lambda: changed.append(1),
    )
    browser.delete("busy")
    assert "used by jobs" in browser.gui_msg.content and not deleted and changed == [1]
    browser.delete("m2")
    assert deleted == ["m2"] and browser.gui_msg.content == "Deleted `m2`."

    robot = robot_panel.build(client, None, None)
    robot.update(
        {
            "fsm_state": {"state": "IDLE"},
            "instruction": {"mode": "STOP", "actions": [{"task": "HOVER"}]},
            "instructions_so_far": [1, 2],
        }
    )
    assert "hover in place" in robot.gui_command.content and robot.gui_count.value == 2
    robot.reset()
    assert robot.gui_count.value == 0


def test_synthetic_build_returns_named_handles(server):
    pytest.importorskip("synth.samples")
    from app.views import synthetic

    try:
        panel = synthetic.build(_client(server), server.gui)
    except ImportError as exc:  # the data engine's extras (embreex) are not installed
        pytest.skip(str(exc))
    assert panel.mode.value == "divers" and panel.layer.value == "degraded" and panel.jerlov.value == "IB"
    assert panel.water() == synthetic.water_params("IB", 10.0, 1.3, 1.0, 0.5, 0.3, 0.0, 0.0)
    assert _wait(lambda: panel.sample is not None and not panel.lock.locked(), 60)
    assert panel.status.content.startswith("Jerlov IB")


def test_dashboard_composes_one_client_through_the_build_functions(tmp_path, monkeypatch):
    from app.core.config import Settings
    from app.pipeline import warmup
    from app.services import Services
    from app.views import dashboard

    monkeypatch.setattr(warmup, "prepare_default_look", lambda *a, **k: [])  # no backend selection here
    monkeypatch.setattr(dashboard, "build_synthetic", lambda client: None)  # its own test above
    svc = Services.create(Settings(data_dir=tmp_path / "data", intra_op_threads=1), start_jobs=False)
    srv = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    dash = dashboard.Dashboard(srv, svc, None)
    try:
        client = _client(srv, cid=7)
        players = dash.players  # a live dict: held by callers while clients come and go
        dash._connect(client)
        panels = dash.clients[7]
        assert players == {7: panels.player}
        assert panels.pose is not None and panels.annotate.gui_editor is not None and panels.synthetic is None
        assert panels.attention.engine.gate in panels.player.gates
        assert panels.attention.overlay in panels.player.overlays
        assert panels.player.on_result == [panels.robot.update, panels.follow.update]
        assert panels.player.on_reset == [panels.robot.reset, panels.follow.reset]
        assert panels.attention.results is panels.results and panels.zoom.results is panels.results
        assert panels.media.on_change == panels.player.refresh_media
        dash._disconnect(client)
        assert dash.clients == {} and players == {} and panels.player.state.stop
    finally:
        dash.stop()
        svc.close()
