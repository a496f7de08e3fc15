"""Multi-stage live pipelines run their stages overlapped across frames (front thread: first stage on
the newest frame; stream thread: the rest on the previous one) and still report every stage and output."""

from __future__ import annotations

import threading
import time

from live_fixtures import MjpegServer


def test_multi_stage_stream_overlaps_stages_and_keeps_results(client):
    srv = MjpegServer(fps=20).start()
    try:
        r = client.post("/v1/streams", json={"url": srv.url, "pipeline": "enhance-uiqm"})
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        t0, st = time.time(), {}
        while time.time() - t0 < 30:
            st = client.get(f"/v1/streams/{sid}").json()
            if st["frames_processed"] >= 5:
                break
            time.sleep(0.1)
        assert st["frames_processed"] >= 5, st
        assert any(t.name == f"stream-{sid}-front" for t in threading.enumerate())  # the overlapped loop
        assert set(st["stages_ms"]) == {"uiqm-original", "enhance", "uiqm-enhanced"}
        assert {"enhanced", "uiqm_original", "uiqm_enhanced"} <= set(st["outputs"])
        assert st["latency_ms"]["p50"] > 0 and st["frames_dropped"] >= 0
        snap = client.get(f"/v1/streams/{sid}/snapshot.jpg")
        assert snap.status_code == 200
        assert client.delete(f"/v1/streams/{sid}").status_code in (200, 204)
    finally:
        srv.stop()
