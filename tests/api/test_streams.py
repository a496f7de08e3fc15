"""Live streams with real local senders: MJPEG over HTTP and H.264/MPEG-TS over UDP, reconnects,
MJPEG re-publishing, and a recording + replay round trip aligned by timestamp."""

from __future__ import annotations

import json
import socket
import time

import cv2
import numpy as np
import pytest
from live_fixtures import MjpegServer, start_udp_sender

from app.pipeline.core import STAGE_TYPES, PipelineSpec, StageSpec


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(client, sid, cond, timeout=25.0):
    t0 = time.time()
    st = None
    while time.time() - t0 < timeout:
        st = client.get(f"/v1/streams/{sid}").json()
        if cond(st):
            return st
        time.sleep(0.1)
    raise AssertionError(f"timeout; last status {st}")


@pytest.fixture()
def fast_reconnect(settings):
    settings.stream_stall_s = 1.0
    yield


def test_mjpeg_stream_ingest_process_reconnect(fast_reconnect, client):
    srv = MjpegServer(fps=20).start()
    port = srv.port
    try:
        r = client.post("/v1/streams", json={"url": srv.url, "pipeline": "gw-clahe"})
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        st = wait_for(client, sid, lambda s: s["state"] == "running" and s["frames_processed"] >= 10)
        assert st["fps"] > 0 and st["latency_ms"]["p50"] > 0 and st["latency_ms"]["p99"] >= st["latency_ms"]["p50"]
        assert "gw-clahe" in st["stages_ms"] and st["kind"] == "mjpeg"
        # processed output re-published as MJPEG for other tools
        with client.stream("GET", f"/v1/streams/{sid}/mjpeg?max_frames=3&overlay=false") as resp:
            assert resp.headers["content-type"].startswith("multipart/x-mixed-replace")
            body = b"".join(resp.iter_bytes())
        assert body.count(b"\xff\xd8") == 3
        snap = client.get(f"/v1/streams/{sid}/snapshot.jpg")
        assert snap.status_code == 200 and cv2.imdecode(np.frombuffer(snap.content, np.uint8), 1).shape == (240, 320, 3)
        # kill the sender: the stream reconnects instead of dying, and recovers when it is back
        srv.stop()
        wait_for(client, sid, lambda s: s["state"] == "reconnecting")
        before = client.get(f"/v1/streams/{sid}").json()["frames_processed"]
        srv = MjpegServer(port=port, fps=20).start()
        st = wait_for(client, sid, lambda s: s["state"] == "running" and s["frames_processed"] > before + 5)
        assert st["reconnects"] >= 1
        assert client.delete(f"/v1/streams/{sid}").status_code == 204
        assert client.get(f"/v1/streams/{sid}").status_code == 404
    finally:
        srv.stop()


def test_udp_mpegts_stream_ingest_and_reconnect(fast_reconnect, client):
    port = free_udp_port()
    sender = start_udp_sender(port, seconds=60)
    try:
        sid = client.post("/v1/streams", json={"url": f"udp://127.0.0.1:{port}", "pipeline": "gw-clahe"}).json()["id"]
        st = wait_for(client, sid, lambda s: s["state"] == "running" and s["frames_processed"] >= 10, timeout=40)
        assert st["kind"] == "udp" and st["fps_in"] > 5
        sender.kill()
        sender.wait()
        wait_for(client, sid, lambda s: s["state"] == "reconnecting", timeout=20)
        before = client.get(f"/v1/streams/{sid}").json()["frames_processed"]
        sender = start_udp_sender(port, seconds=60)
        wait_for(client, sid, lambda s: s["state"] == "running" and s["frames_processed"] > before + 5, timeout=40)
        client.delete(f"/v1/streams/{sid}")
    finally:
        sender.kill()


def test_stream_validation(client):
    assert client.post("/v1/streams", json={"url": "gopher://x", "pipeline": "gw-clahe"}).status_code == 422
    assert client.post("/v1/streams", json={"url": "http://127.0.0.1:9/x", "pipeline": "nope"}).status_code == 404
    assert client.post("/v1/streams", json={"pipeline": "gw-clahe"}).status_code == 422
    assert client.get("/v1/streams/nope").status_code == 404


class BandMeter:
    """Measures the bottom band brightness the sender encodes, so results can be matched to frames."""

    name = "band"

    def __init__(self, spec, registry):
        pass

    def output_specs(self):
        from app.inference.card import OutputSpec

        return {"band": OutputSpec(name="band", kind="scalar")}

    def __call__(self, frame, ctx):
        return {"band": float(np.median(frame.image[-24:, :, 1]))}

    def reset(self):
        pass


def test_recording_and_replay_align_by_timestamp(fast_reconnect, client):
    STAGE_TYPES["band-meter"] = BandMeter
    client.app.state.services.pipelines.add(
        PipelineSpec(id="band", name="band", stages=[StageSpec(model="band-meter")])
    )
    srv = MjpegServer(fps=15).start()
    try:
        sid = client.post("/v1/streams", json={"url": srv.url, "pipeline": "band"}).json()["id"]
        wait_for(client, sid, lambda s: s["frames_processed"] >= 3)
        r = client.post(f"/v1/streams/{sid}/recording", json={"overlay": False})
        assert r.status_code == 201
        assert client.post(f"/v1/streams/{sid}/recording").status_code == 409
        time.sleep(2.5)
        out = client.delete(f"/v1/streams/{sid}/recording").json()
        assert out["frames"] >= 10 and out["media_id"]
        rec = client.get(f"/v1/recordings/{out['id']}").json()
        assert rec["status"] == "done" and rec["media_id"] == out["media_id"]
        sidecar = json.loads(client.get(rec["links"]["sidecar"]).content)
        csv_text = client.get(rec["links"]["csv"]).text
        assert csv_text.splitlines()[0].startswith("frame_index,t,seq") and "band" in csv_text.splitlines()[0]
        media = client.get(f"/v1/media/{out['media_id']}").json()
        assert media["frame_count"] == sidecar["frames"] == len(sidecar["results"])
        from app.media import open_media

        path = client.app.state.services.media.get(out["media_id"]).path
        with open_media(path) as src:
            for e in sidecar["results"][:: max(1, len(sidecar["results"]) // 6)]:
                assert abs(src.timestamp(e["frame_index"]) - e["t"]) < 1e-3
                band = float(np.median(src.read(e["frame_index"])[-24:, :, 1]))
                assert abs(band - e["outputs"]["band"]) <= 6, (e, band)
        client.delete(f"/v1/streams/{sid}")
    finally:
        srv.stop()
        STAGE_TYPES.pop("band-meter", None)
