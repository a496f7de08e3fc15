"""Diver-following pipelines, REST endpoints, timeline lanes and panel drawing (no browser)."""

import io

import numpy as np
import pytest

from app.frames import Frame
from app.pipeline.outputs import jsonable


def _frames(n=24, fps=10.0, hz=1.5):
    rng = np.random.default_rng(0)
    for k in range(n):
        img = np.full((120, 180, 3), 100, np.int16) + rng.integers(-2, 3, (120, 180, 3))
        img[60:90, 90:120] = 60 + 25 * np.sin(2 * np.pi * hz * k / fps)
        yield Frame(np.clip(img, 0, 255).astype(np.uint8), index=k, timestamp=k / fps, fps=fps)


def _pipelines():
    from app.inference.registry import Registry
    from app.pipeline.registry import Pipelines

    return Pipelines(Registry(intra_op_threads=1))


def test_mdpm_pipeline_outputs():
    pl = _pipelines()
    assert {"mdpm", "follow", "follow-mdpm"} <= set(pl.ids())
    run = pl.build("mdpm", {"mdpm": {"delta": 60}})
    res = [run.process(f) for f in _frames()]
    o = res[-1].outputs
    assert o["detected"] is True and o["box"] == [90.0, 60.0, 30.0, 30.0]
    assert o["boxes"][0]["label"] == "diver-flippers"
    assert set(o["spectrum"]) >= {"freqs", "amplitudes", "band", "delta"}
    assert res[0].outputs["mdpm"]["bootstrapping"] is True
    jsonable(o)  # the generic runner can write it
    assert res[-1].specs["detected"].kind == "scalar"


def test_follow_mdpm_pipeline_commands():
    run = _pipelines().build("follow-mdpm")
    outs = [run.process(f).outputs for f in _frames()]
    assert outs[0]["state"] == "idle"
    last = outs[-1]
    assert last["state"] == "tracking" and last["yaw"] > 0  # window right of centre (105 > 90)
    assert {"yaw", "pitch", "surge", "state", "follow"} <= set(last)


def test_bad_params():
    from app.inference.base import ParamError

    pl = _pipelines()
    with pytest.raises(ParamError):
        pl.build("mdpm", {"mdpm": {"slide_size": 3}})
    with pytest.raises(ParamError):
        pl.build("follow", {"detect": {"detector": "yolo"}})
    with pytest.raises(ParamError):
        pl.build("follow", {"servo": {"yaw_gain": 1}})


def test_timeline_lanes():
    from app.systems.diver_following.timeline import follow_lanes

    run = _pipelines().build("follow-mdpm")
    recs = [{"frame_index": f.index, "outputs": jsonable(run.process(f).outputs)} for f in _frames()]
    lanes = {ln.name: ln for ln in follow_lanes(recs)}
    assert {"servo", "servo cmd", "MDPM"} <= set(lanes)
    assert lanes["servo"].is_events and lanes["servo"].segments[-1].label == "tracking"
    from app.views.timeline import LANE_BUILDERS

    assert follow_lanes in LANE_BUILDERS


def test_panel_drawing_functions():
    from app.views.follow_view import (
        describe_boxes,
        draw_command_plot,
        draw_gauges,
        draw_spectrum,
        trajectory_segments,
        trajectory_surface,
    )

    run = _pipelines().build("follow-mdpm")
    outs = [run.process(f).outputs for f in _frames()]
    o = outs[-1]
    assert draw_spectrum(o["spectrum"]).shape == (170, 360, 3) and draw_spectrum(None).shape == (170, 360, 3)
    assert draw_gauges(o).shape == (110, 360, 3)
    hist = [(k, x["yaw"], x["pitch"], x["surge"], x["state"]) for k, x in enumerate(outs)]
    assert draw_command_plot(hist).shape == (130, 360, 3)
    track = [(int(x["trajectory"][-1]["frame"]), x["box"]) for x in outs if x.get("detected")]
    v, f = trajectory_surface(track, (180, 120))
    assert v.shape == (4 * len(track), 3) and f.max() < len(v) and len(f) == 8 * (len(track) - 1) + 4
    assert trajectory_segments(o["trajectory"], (180, 120)).shape == (14, 2, 3)
    assert "diver-flippers" in describe_boxes(o["boxes"])


def _png(img):
    import cv2

    ok, buf = cv2.imencode(".png", img[:, :, ::-1])
    return io.BytesIO(buf.tobytes())


def test_rest_command_and_mdpm_session(client):
    r = client.post(
        "/v1/follow/command", json={"width": 640, "height": 480, "target": {"box": [500, 200, 60, 80], "score": 0.9}}
    )
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["yaw"] > 0 and body["state"] == "tracking"
    r2 = client.post(
        "/v1/follow/command",
        json={
            "width": 640,
            "height": 480,
            "target": None,
            "controller": body["controller"],
            "params": {"lost_after": 1},
        },
    )
    assert r2.json()["state"] == "lost" and r2.json()["search"] == "yaw-right"
    assert (
        client.post("/v1/follow/command", json={"width": 640, "height": 480, "params": {"nope": 1}}).status_code == 422
    )
    sid = client.post("/v1/follow/sessions", json={"detector": "mdpm", "detect": {"fps": 10}}).json()["id"]
    last = None
    for f in list(_frames(18)):
        last = client.post(
            f"/v1/follow/sessions/{sid}/step?timestamp={f.timestamp}",
            files={"file": ("f.png", _png(f.image), "image/png")},
        )
        assert last.status_code == 200, last.text
    out = last.json()["outputs"]
    assert out["detected"] and out["state"] == "tracking"
    assert client.delete(f"/v1/follow/sessions/{sid}").status_code == 204
    assert (
        client.post(
            f"/v1/follow/sessions/{sid}/step", files={"file": ("f.png", _png(f.image), "image/png")}
        ).status_code
        == 404
    )


def test_follow_mdpm_through_jobs_api(client, tmp_path):
    import time

    from app.media import VideoWriter

    path = tmp_path / "diver.mp4"
    with VideoWriter(path, fps=10.0) as vw:
        for f in _frames(20):
            vw.write(f.image)
    with open(path, "rb") as fh:
        mid = client.post("/v1/media", files={"file": ("diver.mp4", fh, "application/octet-stream")}).json()["id"]
    jid = client.post(
        "/v1/jobs", json={"media_id": mid, "pipeline": "follow-mdpm", "params": {"detect": {"delta": 40}}}
    ).json()["id"]
    t0 = time.time()
    while time.time() - t0 < 30:
        j = client.get(f"/v1/jobs/{jid}").json()
        if j["status"] in ("done", "failed", "succeeded", "completed", "error", "cancelled"):
            break
        time.sleep(0.05)
    assert j["status"] not in ("failed", "error"), j
    data = client.get(f"/v1/jobs/{jid}/results").json()["data"]
    assert len(data) == 20
    last = data[-1]["outputs"]
    assert {"yaw", "pitch", "surge", "state", "detected", "spectrum"} <= set(last)
