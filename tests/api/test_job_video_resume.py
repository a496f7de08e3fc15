"""A crash between "all frames stored" and "MP4 written" must not lose the video: after a restart the
job rebuilds it from the stored per-frame results. While assembling, the job reports its phase."""

from __future__ import annotations

import threading
import time

from app.media import open_media


def _wait_status(svc, jid, status, timeout=60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        row = svc.jobs.get(jid)
        if row.status == status:
            return row
        time.sleep(0.05)
    raise AssertionError(f"job {jid} is {svc.jobs.get(jid).status}, not {status}")


def test_crash_during_assembly_resumes_to_a_complete_mp4(settings, clip):
    from app.services import Services
    from app.store.db import JobRow

    svc = Services.create(settings)
    try:
        mid = svc.media.ingest_file(clip).id
        jid = svc.jobs.create(mid, "gw-clahe").id
        _wait_status(svc, jid, "done")
        mp4 = svc.jobs.video(jid, "enhanced")
        assert mp4 is not None
        # the state a kill -9 during assembly leaves: frames and results stored, the job still
        # "running", no MP4 at its final path (the writer only moves a finished file into place)
        mp4.unlink()
        with svc.db.session() as s:
            row = s.get(JobRow, jid)
            row.status, row.finished_at, row.attempts = "running", None, 1
            row.options = {**row.options, "phase": "assembling video", "phase_progress": 0.5}
    finally:
        svc.close()

    svc2 = Services.create(settings)  # recovery
    try:
        row = _wait_status(svc2, jid, "done")
        assert row.frames_done == 24 and row.attempts == 2
        mp4 = svc2.jobs.video(jid, "enhanced")
        assert mp4 is not None, "the video was lost"
        with open_media(mp4) as src:
            assert len(src) == 24
        assert svc2.jobs.phase(row) == (None, None)
    finally:
        svc2.close()


def test_job_reports_assembling_phase_with_its_own_progress(client, clip, monkeypatch):
    import app.pipeline.jobs as jobs_mod

    gate, reached = threading.Event(), threading.Event()
    real = jobs_mod.VideoWriter

    class SlowWriter(real):
        def write(self, img):
            if getattr(self, "_n", 0) == 12:
                reached.set()
                assert gate.wait(20)
            self._n = getattr(self, "_n", 0) + 1
            return super().write(img)

    monkeypatch.setattr(jobs_mod, "VideoWriter", SlowWriter)
    with open(clip, "rb") as fh:
        mid = client.post("/v1/media", files={"file": ("clip.mp4", fh, "video/mp4")}).json()["id"]
    jid = client.post("/v1/jobs", json={"media_id": mid, "pipeline": "gw-clahe"}).json()["id"]
    try:
        assert reached.wait(30)
        j = client.get(f"/v1/jobs/{jid}").json()
        assert j["status"] == "running" and j["frames_done"] == 24
        assert j["phase"] == "assembling video"
        assert 0.3 < j["phase_progress"] < 0.7  # 12 of 24 frames written
        assert client.get(f"/v1/jobs/{jid}/videos/enhanced.mp4").status_code != 200
    finally:
        gate.set()
    t0 = time.time()
    while client.get(f"/v1/jobs/{jid}").json()["status"] != "done" and time.time() - t0 < 30:
        time.sleep(0.05)
    j = client.get(f"/v1/jobs/{jid}").json()
    assert j["status"] == "done" and j["phase"] is None and j["progress"] == 1.0
    assert client.get(f"/v1/jobs/{jid}/videos/enhanced.mp4").status_code == 200
