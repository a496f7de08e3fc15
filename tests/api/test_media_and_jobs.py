"""Uploads (streamed, size-limited, sniffed), frame access, and video jobs with partial results."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import index_clip, jpeg_bytes, underwater_image

from app.pipeline.core import STAGE_TYPES, PipelineSpec, StageSpec


def _leftovers(settings) -> list[Path]:
    tmp = settings.data_dir / "tmp"
    return [p for p in tmp.iterdir()] if tmp.exists() else []


def upload(client, path: Path, name: str | None = None):
    with open(path, "rb") as fh:
        return client.post("/v1/media", files={"file": (name or path.name, fh, "application/octet-stream")})


def test_upload_video_metadata_and_frames(client, clip, settings):
    r = upload(client, clip)
    assert r.status_code == 201, r.text
    m = r.json()
    assert m["kind"] == "video" and m["frame_count"] == 24 and m["width"] == 96 and m["height"] == 64
    assert abs(m["fps"] - 12.0) < 1e-6 and abs(m["duration_s"] - 2.0) < 0.1
    assert client.get(f"/v1/media/{m['id']}").json()["sha256"] == m["sha256"]
    assert [x["id"] for x in client.get("/v1/media").json()["data"]] == [m["id"]]
    for n in (17, 3, 23, 0):  # random order: frame-accurate seeks
        f = client.get(f"/v1/media/{m['id']}/frames/{n}?format=png")
        assert f.status_code == 200 and f.headers["x-frame-index"] == str(n)
        img = cv2.imdecode(np.frombuffer(f.content, np.uint8), cv2.IMREAD_COLOR)
        assert abs(int(np.median(img[2:14, :, 1])) - 10 * n) <= 6, n
    f = client.get(f"/v1/media/{m['id']}/frame?t=1.01")
    assert f.status_code == 200 and f.headers["x-frame-index"] == "12"
    assert client.get(f"/v1/media/{m['id']}/frames/24").status_code == 422
    assert client.get("/v1/media/nope/frames/0").status_code == 404
    assert _leftovers(settings) == []


def test_upload_image_and_path_traversal_name(client, settings):
    data = jpeg_bytes(underwater_image(40, 30))
    r = client.post("/v1/media", files={"file": ("../../../etc/evil.jpg", data, "image/jpeg")})
    assert r.status_code == 201
    m = r.json()
    assert m["filename"] == "evil.jpg" and m["kind"] == "image" and m["frame_count"] == 1
    media_root = (settings.data_dir / "media").resolve()
    stored = list(media_root.rglob("*.jpg"))
    assert len(stored) == 1 and media_root in stored[0].resolve().parents
    assert not (settings.data_dir.parent / "etc").exists()


@pytest.mark.parametrize("case", ["empty", "text_as_mp4", "truncated_jpeg", "truncated_mp4"])
def test_bad_uploads_rejected_and_nothing_left(client, settings, tmp_path, case):
    if case == "empty":
        payload, name = b"", "x.mp4"
    elif case == "text_as_mp4":
        payload, name = b"this is not a video\n" * 100, "x.mp4"
    elif case == "truncated_jpeg":
        d = jpeg_bytes(underwater_image(200, 150))
        payload, name = d[: len(d) // 2], "x.jpg"
    else:
        d = index_clip(tmp_path / "c.mp4").read_bytes()
        payload, name = d[: int(len(d) * 0.3)], "x.mp4"
    r = client.post("/v1/media", files={"file": (name, payload, "application/octet-stream")})
    assert r.status_code == 415, r.text
    assert r.headers["content-type"] == "application/problem+json" and r.json()["detail"]
    assert client.get("/v1/media").json()["count"] == 0
    assert _leftovers(settings) == [] and list((settings.data_dir / "media").iterdir()) == []
    assert client.get("/v1/health").status_code == 200


def test_upload_over_limit_is_413(client, settings):
    big = np.random.default_rng(0).integers(0, 255, (3 * 1024 * 1024,), dtype=np.uint8).tobytes()
    r = client.post("/v1/media", files={"file": ("big.mp4", big, "video/mp4")})
    assert r.status_code == 413 and "limit" in r.json()["detail"]
    assert _leftovers(settings) == [] and client.get("/v1/media").json()["count"] == 0


def test_upload_over_limit_without_content_length_is_413(client, settings):
    """Chunked body: the limit is enforced while streaming, not only from the header."""
    boundary = "XyZ"
    chunk = b"\0" * (256 * 1024)

    def body():
        yield f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="a.mp4"\r\n\r\n'.encode()
        for _ in range(12):  # 3 MiB > 2 MiB limit
            yield chunk
        yield f"\r\n--{boundary}--\r\n".encode()

    r = client.post("/v1/media", content=body(), headers={"content-type": f"multipart/form-data; boundary={boundary}"})
    assert r.status_code == 413
    assert _leftovers(settings) == []


def test_upload_without_file_field(client):
    r = client.post("/v1/media", data={"x": "1"}, files={"other": ("a.txt", b"x")})
    assert r.status_code == 422 and "file" in r.json()["detail"]


def test_delete_media(client, clip):
    mid = upload(client, clip).json()["id"]
    assert client.delete(f"/v1/media/{mid}").status_code == 204
    assert client.get(f"/v1/media/{mid}").status_code == 404


def _wait(client, jid, until, timeout=30.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        j = client.get(f"/v1/jobs/{jid}").json()
        if until(j):
            return j
        time.sleep(0.02)
    raise AssertionError(f"timeout waiting for job {jid}: {j}")


class GateStage:
    """Test stage that lets one frame through per `release()` so progress can be observed exactly."""

    name = "gate"
    calls: list[int] = []

    def __init__(self, spec, registry):
        self.sem = GATE

    def output_specs(self):
        from app.inference.card import OutputSpec

        return {"brightness": OutputSpec(name="brightness", kind="scalar")}

    def __call__(self, frame, ctx):
        assert self.sem.acquire(timeout=20)
        GateStage.calls.append(frame.index)
        return {"brightness": float(frame.image[2:14, :, 1].mean())}

    def reset(self):
        pass


GATE = threading.Semaphore(0)


@pytest.fixture()
def gated(client):
    STAGE_TYPES["test-gate"] = GateStage
    GateStage.calls = []
    svc = client.app.state.services
    svc.pipelines.add(
        PipelineSpec(id="gated", name="gated", stages=[StageSpec(model="test-gate"), StageSpec(model="gw-clahe")])
    )
    yield svc
    for _ in range(100):
        GATE.release()
    STAGE_TYPES.pop("test-gate", None)


def test_video_job_progress_and_partial_results(client, clip, gated):
    mid = upload(client, clip).json()["id"]
    r = client.post("/v1/jobs", json={"media_id": mid, "pipeline": "gated", "params": {}})
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["status"] in ("queued", "running") and job["progress"] == 0.0
    assert r.headers["location"] == f"/v1/jobs/{job['id']}"
    seen = []
    for k in (3, 8):
        while len(GateStage.calls) < k:
            GATE.release()
            time.sleep(0.01)
        j = _wait(client, job["id"], lambda j, k=k: j["frames_done"] >= k)
        res = client.get(f"/v1/jobs/{job['id']}/results").json()
        assert j["status"] == "running" and 0 < j["progress"] < 1
        assert res["count"] >= k and [d["frame_index"] for d in res["data"]][:k] == list(range(k))
        seen.append(j["progress"])
        first = res["data"][0]
        assert set(first["timings_ms"]) == {"gate", "gw-clahe"} and "enhanced" in first["images"]
        png = client.get(first["images"]["enhanced"])
        assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    assert seen[1] > seen[0]
    for _ in range(30):
        GATE.release()
    j = _wait(client, job["id"], lambda j: j["status"] == "done")
    assert j["progress"] == 1.0 and j["frames_done"] == 24
    res = client.get(f"/v1/jobs/{job['id']}/results?from=5&to=9").json()
    assert [d["frame_index"] for d in res["data"]] == [5, 6, 7, 8]
    b = [d["outputs"]["brightness"] for d in client.get(f"/v1/jobs/{job['id']}/results").json()["data"]]
    assert np.all(np.diff(b) > 0)  # frame i has brightness 10·i: results are keyed to the right frames
    v = client.get(f"/v1/jobs/{job['id']}/videos/enhanced.mp4")
    assert v.status_code == 200 and v.content[4:8] == b"ftyp"
    assert client.delete(f"/v1/jobs/{job['id']}").status_code == 204
    assert client.get(f"/v1/jobs/{job['id']}").status_code == 404


def test_job_cancel(client, clip, gated):
    mid = upload(client, clip).json()["id"]
    jid = client.post("/v1/jobs", json={"media_id": mid, "pipeline": "gated"}).json()["id"]
    GATE.release()
    _wait(client, jid, lambda j: j["frames_done"] >= 1)
    r = client.delete(f"/v1/jobs/{jid}")
    assert r.status_code == 200
    GATE.release()
    j = _wait(client, jid, lambda j: j["status"] == "cancelled")
    assert j["frames_done"] < 24
    assert client.delete(f"/v1/media/{mid}").status_code == 409  # still referenced by the job


def test_job_validation_errors(client, clip):
    mid = upload(client, clip).json()["id"]
    cases = [
        ({"media_id": "nope", "pipeline": "rghs"}, 404),
        ({"media_id": mid, "pipeline": "nope"}, 404),
        ({"media_id": mid, "pipeline": "rghs", "params": {"bogus": 1}}, 422),
        ({"media_id": mid, "pipeline": "rghs", "start": 50}, 422),
        ({"media_id": mid, "pipeline": "rghs", "step": 0}, 422),
        ({"media_id": mid, "pipeline": "rghs", "unknown_field": 1}, 422),
        ({"pipeline": "rghs"}, 422),
    ]
    for body, code in cases:
        r = client.post("/v1/jobs", json=body)
        assert r.status_code == code, (body, r.text)
        assert r.headers["content-type"] == "application/problem+json"
    assert client.get("/v1/jobs/nope").status_code == 404


def test_jobs_survive_restart(settings, clip):
    """A job left 'running' by a dead process resumes after its last stored frame."""
    from app.services import Services
    from app.store.db import JobRow, ResultRow

    STAGE_TYPES["test-gate"] = GateStage
    try:
        svc = Services.create(settings, start_jobs=False)
        row = svc.media.ingest_file(clip)
        with svc.db.session() as s:
            s.add(
                JobRow(
                    id="crashed",
                    media_id=row.id,
                    pipeline="rghs",
                    params={},
                    status="running",
                    frames_total=24,
                    frames_done=10,
                    start_frame=0,
                    stop_frame=24,
                    step=1,
                    attempts=1,
                )
            )
            s.add(
                JobRow(
                    id="waiting",
                    media_id=row.id,
                    pipeline="gw-clahe",
                    params={},
                    status="queued",
                    frames_total=24,
                    start_frame=0,
                    stop_frame=24,
                    step=1,
                )
            )
            s.add(
                JobRow(
                    id="hopeless",
                    media_id=row.id,
                    pipeline="rghs",
                    params={},
                    status="running",
                    frames_total=24,
                    start_frame=0,
                    stop_frame=24,
                    step=1,
                    attempts=3,
                )
            )
            for i in range(10):
                s.add(ResultRow(job_id="crashed", frame_index=i, timestamp=i / 12, data={"outputs": {"marker": i}}))
        svc.close()

        svc2 = Services.create(settings)  # recovery happens here
        try:
            t0 = time.time()
            while time.time() - t0 < 60:
                states = {j.id: j.status for j in svc2.jobs.list()}
                if states["crashed"] == "done" and states["waiting"] == "done":
                    break
                time.sleep(0.05)
            assert states == {"crashed": "done", "waiting": "done", "hopeless": "failed"}
            res = svc2.jobs.results("crashed")
            assert [r.frame_index for r in res] == list(range(24))
            assert all(r.data["outputs"].get("marker") == r.frame_index for r in res[:10])  # not redone
            assert "interrupted" in svc2.jobs.get("hopeless").error
        finally:
            svc2.close()
    finally:
        STAGE_TYPES.pop("test-gate", None)
