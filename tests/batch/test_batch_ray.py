"""`seascope batch` on a local Ray (2 workers): same results as `seascope run`, worker deaths, resume.

One module-scoped local cluster (num_cpus=2) serves every test here and is shut down at the end.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from batch_helpers import assert_folder_matches, assert_video_matches, index_rows, reference_run  # noqa: E402
from conftest import SHARED, index_clip  # noqa: E402

from app.batch.ray_executor import RayExecutor, seascope_env  # noqa: E402
from app.batch.runner import run_batch  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cluster():
    """One local Ray (2 CPUs) for the module: a head process of its own, this process connects."""
    from app.batch.local_ray import LocalCluster

    head = LocalCluster(num_cpus=2)
    try:
        ray.init(address=head.address, log_to_driver=False, runtime_env={"env_vars": seascope_env()})
        yield
    finally:
        ray.shutdown()
        head.stop()


def real_dev_folder(tmp: Path, n: int = 3) -> Path | None:
    """A folder of links to a few real-dev images (nothing is copied), or None without ../shared."""
    src = SHARED / "data" / "real-dev" / "euvp" / "distorted"
    if not src.is_dir():
        return None
    folder = tmp / "real_dev"
    folder.mkdir()
    for p in sorted(src.glob("*.jpg"))[:n]:
        (folder / p.name).symlink_to(p)
    return folder


def test_two_workers_match_seascope_run_and_resume(cluster, tmp_path):
    sample = ROOT / "sample_media" / "rov_sample.mp4"
    clip = index_clip(tmp_path / "clip.mp4", n=12)
    bad = tmp_path / "corrupt.mp4"
    bad.write_bytes(b"\x00\x00\x00\x18ftypmp42" + os.urandom(4000))  # an mp4 header, then garbage
    inputs = [sample, clip, bad]
    real = real_dev_folder(tmp_path)
    if real is not None:
        inputs.append(real)
    out = tmp_path / "out"
    s = run_batch(
        "gw-clahe",
        [str(p) for p in inputs],
        out,
        RayExecutor(workers=2),
        every=15,
        chunk=4,
        keep_frames=True,
        progress=False,
    )
    assert s["executor"] == "ray" and s["failed"] == ["corrupt"]
    assert "corrupt.mp4" in s["inputs"]["corrupt"]["error"]
    assert all(v["status"] == "done" for k, v in s["inputs"].items() if k != "corrupt")
    workers = {
        r["worker"]
        for label in ("rov_sample", "clip")
        for r in map(json.loads, (out / ".seascope-batch" / "rows" / f"{label}.jsonl").read_text().splitlines())
    }
    assert len(workers) == 2 and os.getpid() not in workers  # two actors did the work
    ref_s = reference_run("gw-clahe", sample, tmp_path / "ref_s", step=15)
    ref_c = reference_run("gw-clahe", clip, tmp_path / "ref_c", step=15)
    assert assert_video_matches(ref_s, out / "rov_sample", "rov_sample", ["enhanced"]) == 12
    assert assert_video_matches(ref_c, out / "clip", "clip", ["enhanced"]) == 1
    n = 13
    if real is not None:
        ref_r = reference_run("gw-clahe", real, tmp_path / "ref_r")
        stems = sorted(p.stem for p in real.iterdir())
        assert_folder_matches(ref_r, out / "real_dev", stems, ["enhanced"])
        n += len(stems)
    ok = [r for r in index_rows(out) if r["status"] == "ok"]
    assert len(ok) == len({(r["input"], r["frame_index"]) for r in ok}) == n

    mtime = (out / "rov_sample" / "rov_sample.enhanced.mp4").stat().st_mtime_ns
    again = run_batch(
        "gw-clahe",
        [str(p) for p in inputs],
        out,
        RayExecutor(workers=2),
        every=15,
        chunk=4,
        keep_frames=True,
        progress=False,
    )
    assert again["frames_computed"] == 0 and again["inputs_skipped"] == len(inputs) - 1
    assert (out / "rov_sample" / "rov_sample.enhanced.mp4").stat().st_mtime_ns == mtime


def test_killed_worker_is_retried_nothing_lost_or_duplicated(cluster, tmp_path):
    clip = index_clip(tmp_path / "dive.mp4", n=36, size=(480, 360))
    out = tmp_path / "out"
    log = out / ".seascope-batch" / "units.log"
    victims: list[dict] = []

    def kill_a_busy_worker(row, totals):
        """SIGKILL a worker in the middle of a unit (started, not finished, per the workers' journal)."""
        if len(victims) >= 3 or (victims and time.monotonic() - victims[-1]["t"] < 1.0):
            return
        killed = {v["pid"] for v in victims}
        for _ in range(150):  # Ray keeps working while this callback waits for a busy worker
            busy: dict[int, str | None] = {}
            for e in map(json.loads, log.read_text().splitlines()):
                busy[e["worker"]] = e["unit"] if e["event"] == "start" else None
            for pid, unit in busy.items():
                if unit is not None and pid not in killed:
                    os.kill(pid, signal.SIGKILL)
                    victims.append({"pid": pid, "unit": unit, "t": time.monotonic()})
                    return
            time.sleep(0.02)

    s = run_batch(
        "gw-clahe",
        [str(clip)],
        out,
        RayExecutor(workers=2),
        chunk=4,
        keep_frames=True,
        progress=False,
        on_row=kill_a_busy_worker,
    )
    assert victims and s["failed"] == [] and s["inputs"]["dive"]["frames_done"] == 36
    for v in victims:
        with pytest.raises(ProcessLookupError):
            for _ in range(50):
                os.kill(v["pid"], 0)
                time.sleep(0.1)
    runs = [json.loads(line) for line in log.read_text().splitlines()]
    rerun = [
        v
        for v in victims
        if any(e["unit"] == v["unit"] and e["worker"] != v["pid"] and e["event"] == "done" for e in runs)
    ]
    assert rerun, (victims, runs)  # a killed worker's unit ran again on another actor
    rows = [json.loads(line) for line in (out / ".seascope-batch" / "rows" / "dive.jsonl").read_text().splitlines()]
    assert sorted(r["frame_index"] for r in rows) == list(range(36))  # each frame once: nothing lost, no duplicate
    ref = reference_run("gw-clahe", clip, tmp_path / "ref")
    assert assert_video_matches(ref, out / "dive", "dive", ["enhanced"]) == 36


def _upload(client, path: Path) -> dict:
    with open(path, "rb") as fh:
        r = client.post("/v1/media", files={"file": (path.name, fh, "application/octet-stream")})
    assert r.status_code == 201, r.text
    return r.json()


def test_jobs_api_ray_executor_per_input_progress_and_failures(cluster, client, tmp_path):
    a = _upload(client, index_clip(tmp_path / "dive_a.mp4", n=8))
    b = _upload(client, index_clip(tmp_path / "dive_b.mp4", n=6))
    from app.store.db import MediaRow

    with client.app.state.services.db.session() as s:  # b's stored file goes bad on disk
        Path(s.get(MediaRow, b["id"]).path).write_bytes(b"\x00\x00\x00\x18ftypmp42" + os.urandom(2000))
    r = client.post(
        "/v1/jobs", json={"media_id": a["id"], "media_ids": [b["id"]], "pipeline": "gw-clahe", "executor": "ray"}
    )
    assert r.status_code == 202, r.text
    jid = r.json()["id"]
    assert r.json()["executor"] == "ray" and r.json()["frames_total"] == 14
    t0 = time.time()
    while (j := client.get(f"/v1/jobs/{jid}").json())["status"] in ("queued", "running"):
        assert time.time() - t0 < 240, j
        time.sleep(0.2)
    assert j["status"] == "done" and j["frames_done"] == 8, j
    by = {i["media_id"]: i for i in j["inputs"]}
    assert by[a["id"]]["status"] == "done" and by[a["id"]]["frames_done"] == 8
    assert by[b["id"]]["status"] == "failed" and "dive_b" in by[b["id"]]["error"]
    assert "1 of 2 input(s) failed" in j["error"]
    res = client.get(f"/v1/jobs/{jid}/results").json()
    assert res["count"] == 8 and [d["frame_index"] for d in res["data"]] == list(range(8))
    png = client.get(res["data"][3]["images"]["enhanced"])
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
