"""`seascope batch` in-process: same files as `seascope run`, inputs/manifests, resume, bad files, no-Ray."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from batch_helpers import assert_folder_matches, assert_video_matches, index_rows, reference_run
from conftest import index_clip, underwater_image
from typer.testing import CliRunner

from app.batch.inprocess import InProcessExecutor
from app.batch.inputs import InputError, expand
from app.batch.runner import run_batch
from app.batch.store import StoreMismatch
from app.cli import _mount_plugins, cli
from app.media import write_image

_mount_plugins()


@pytest.fixture()
def media(tmp_path) -> dict[str, Path]:
    clip = index_clip(tmp_path / "in" / "clip.mp4", n=10)
    folder = tmp_path / "in" / "stills"
    for i in range(3):
        write_image(folder / f"s{i}.png", underwater_image(80, 60, seed=10 + i))
    bad = tmp_path / "in" / "broken.mp4"
    bad.write_bytes(clip.read_bytes()[: clip.stat().st_size // 3])  # cut short, like an interrupted copy
    return {"clip": clip, "folder": folder, "bad": bad}


def test_same_files_as_seascope_run_with_scores(media, tmp_path):
    """enhance-uiqm: pixel-identical images and MP4s, equal UIQM scores per frame, one index row per frame."""
    out = tmp_path / "out"
    s = run_batch(
        "enhance-uiqm",
        [str(media["clip"]), str(media["folder"])],
        out,
        InProcessExecutor(),
        keep_frames=True,
        progress=False,
        chunk=3,
    )
    assert s["failed"] == [] and s["frames_computed"] == 13
    ref_v = reference_run("enhance-uiqm", media["clip"], tmp_path / "ref_v")
    ref_f = reference_run("enhance-uiqm", media["folder"], tmp_path / "ref_f")
    assert assert_video_matches(ref_v, out / "clip", "clip", ["enhanced"]) == 10
    assert_folder_matches(ref_f, out / "stills", ["s0", "s1", "s2"], ["enhanced"])
    rows = index_rows(out)
    keys = [(r["input"], r["frame_index"]) for r in rows]
    assert len(keys) == len(set(keys)) == 13
    first = next(r for r in rows if r["label"] == "clip" and r["frame_index"] == 0)
    ref0 = json.loads((ref_v / "clip.json").read_text())["results"][0]
    assert json.loads(first["outputs"]) == ref0["outputs"] and ref0["outputs"]["uiqm_enhanced"] is not None
    import pyarrow.parquet as pq

    t = pq.read_table(out / "index.parquet")
    assert t.num_rows == 13 and set(t.column("label").to_pylist()) == {"clip", "stills"}


def test_every_k_frames_matches_run_step(media, tmp_path):
    out = tmp_path / "out"
    run_batch("gw-clahe", [str(media["clip"])], out, InProcessExecutor(), every=3, keep_frames=True, progress=False)
    ref = reference_run("gw-clahe", media["clip"], tmp_path / "ref", step=3)
    assert assert_video_matches(ref, out / "clip", "clip", ["enhanced"]) == 4  # frames 0, 3, 6, 9


def test_corrupt_video_fails_only_its_input(media, tmp_path):
    out = tmp_path / "out"
    s = run_batch("gw-clahe", [str(media["bad"]), str(media["clip"])], out, InProcessExecutor(), progress=False)
    assert s["failed"] == ["broken"]
    assert "broken.mp4" in s["inputs"]["broken"]["error"] and "truncated" in s["inputs"]["broken"]["error"]
    assert s["inputs"]["clip"]["status"] == "done" and s["inputs"]["clip"]["frames_done"] == 10
    assert (out / "clip" / "clip.enhanced.mp4").is_file()
    state = json.loads((out / "batch.json").read_text())
    assert state["inputs"]["broken"]["status"] == "failed"
    failed = [r for r in index_rows(out) if r["status"] == "failed"]
    assert [r["label"] for r in failed] == ["broken"] and "truncated" in failed[0]["error"]


def test_unreadable_image_fails_its_folder_with_the_file_named(media, tmp_path):
    (media["folder"] / "zz_bad.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    s = run_batch("gw-clahe", [str(media["folder"])], tmp_path / "out", InProcessExecutor(), progress=False)
    assert s["failed"] == ["stills"] and "zz_bad.png" in s["inputs"]["stills"]["error"]
    assert s["inputs"]["stills"]["frames_done"] == 3  # the good images are kept


def test_rerun_resumes_interrupted_run_without_recomputing(media, tmp_path):
    out = tmp_path / "out"
    seen = []

    def stop_after_four(row, totals):
        seen.append(row["frame_index"])
        if len(seen) == 4:
            raise KeyboardInterrupt

    args = [str(media["clip"]), str(media["folder"])]
    with pytest.raises(KeyboardInterrupt):
        run_batch("gw-clahe", args, out, InProcessExecutor(), chunk=2, progress=False, on_row=stop_after_four)
    assert json.loads((out / "batch.json").read_text())["inputs"]["clip"]["frames_done"] == 4
    s = run_batch("gw-clahe", args, out, InProcessExecutor(), chunk=2, progress=False, keep_frames=True)
    assert s["frames_resumed"] == 4 and s["frames_computed"] == 13 - 4 and s["failed"] == []
    ref = reference_run("gw-clahe", media["clip"], tmp_path / "ref")
    assert_video_matches(ref, out / "clip", "clip", ["enhanced"])
    mtime = (out / "clip" / "clip.enhanced.mp4").stat().st_mtime_ns
    s = run_batch("gw-clahe", args, out, InProcessExecutor(), progress=False)
    assert s["frames_computed"] == 0 and s["inputs_skipped"] == 2
    assert (out / "clip" / "clip.enhanced.mp4").stat().st_mtime_ns == mtime
    assert len(index_rows(out)) == 13


def test_other_pipeline_in_same_out_dir_is_refused(media, tmp_path):
    run_batch("gw-clahe", [str(media["folder"])], tmp_path / "out", InProcessExecutor(), progress=False)
    with pytest.raises(StoreMismatch, match="another --out"):
        run_batch("rghs", [str(media["folder"])], tmp_path / "out", InProcessExecutor(), progress=False)


def test_globs_and_manifests(media, tmp_path):
    csv_m = tmp_path / "in" / "list.csv"
    csv_m.write_text("path,note\nclip.mp4,dive 1\nstills,reef\n")
    jl = tmp_path / "in" / "list.jsonl"
    jl.write_text(json.dumps({"path": str(media["clip"])}) + "\n\n" + json.dumps("stills") + "\n")
    assert [p.name for p in expand([str(csv_m)])] == ["clip.mp4", "stills"]
    assert [p.name for p in expand([str(jl)])] == ["clip.mp4", "stills"]
    assert [p.name for p in expand([str(tmp_path / "in" / "*.mp4")])] == ["broken.mp4", "clip.mp4"]
    with pytest.raises(InputError, match="matches no file"):
        expand([str(tmp_path / "in" / "*.mkv")])
    with pytest.raises(InputError, match="does not exist"):
        expand([str(tmp_path / "nope.mp4")])
    (tmp_path / "in" / "bad.jsonl").write_text('{"path": 3}\n')
    with pytest.raises(InputError, match="line 1"):
        expand([str(tmp_path / "in" / "bad.jsonl")])


def test_same_names_get_distinct_labels(tmp_path):
    a, b = index_clip(tmp_path / "a" / "dive.mp4", n=3), index_clip(tmp_path / "b" / "dive.mp4", n=3)
    s = run_batch("gw-clahe", [str(a), str(b)], tmp_path / "out", InProcessExecutor(), progress=False)
    labels = sorted(s["inputs"])
    assert len(labels) == 2 and all(lbl.startswith("dive-") for lbl in labels)
    assert all((tmp_path / "out" / lbl / "dive.enhanced.mp4").is_file() for lbl in labels)


def test_without_ray_cli_runs_in_process_and_ray_flag_names_the_extra(media, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    runner = CliRunner()
    r = runner.invoke(
        cli, ["batch", "gw-clahe", str(media["folder"]), "--out", str(tmp_path / "o1"), "--ray", "auto", "-q"]
    )
    assert r.exit_code == 2 and "seascope[ray]" in r.output
    r = runner.invoke(cli, ["batch", "gw-clahe", str(media["folder"]), "--out", str(tmp_path / "o2"), "-q"])
    assert r.exit_code == 0, r.output
    assert "running in-process" in r.output
    summary = json.loads(r.stdout[r.stdout.index("{") :])
    assert summary["executor"] == "in-process" and summary["inputs"]["stills"]["status"] == "done"
    r = runner.invoke(cli, ["batch", "gw-clahe", str(media["bad"]), "--out", str(tmp_path / "o3"), "-q"])
    assert r.exit_code == 3 and "broken.mp4" in r.output


def test_jobs_api_ray_executor_without_ray_is_422_naming_the_extra(client, tmp_path, monkeypatch):
    clip = index_clip(tmp_path / "c.mp4", n=3)
    with open(clip, "rb") as fh:
        mid = client.post("/v1/media", files={"file": ("c.mp4", fh, "video/mp4")}).json()["id"]
    monkeypatch.setitem(sys.modules, "ray", None)
    r = client.post("/v1/jobs", json={"media_id": mid, "pipeline": "gw-clahe", "executor": "ray"})
    assert r.status_code == 422 and "seascope[ray]" in r.json()["detail"]
    assert r.headers["content-type"].startswith("application/problem+json")
    assert client.get("/v1/jobs").json()["count"] == 0


def test_jobs_panel_lists_each_input_with_its_failure_reason():
    from types import SimpleNamespace

    from app.views.jobs_panel import describe_inputs

    j = SimpleNamespace(
        options={
            "inputs": [
                {"label": "dive_a", "status": "done", "frames_done": 8, "frames_total": 8},
                {
                    "label": "dive_b",
                    "status": "failed",
                    "frames_done": 0,
                    "frames_total": 0,
                    "error": "dive_b.mp4: truncated",
                },
                {"label": "dive_c", "status": "pending", "frames_done": 2, "frames_total": 9},
            ]
        }
    )
    lines = describe_inputs(j).strip().splitlines()
    assert lines == ["- ✅ `dive_a` 8/8", "- ❌ `dive_b` 0/0 — dive_b.mp4: truncated", "- ⏳ `dive_c` 2/9"]
    assert describe_inputs(SimpleNamespace(options={"overlay": False})) == ""
