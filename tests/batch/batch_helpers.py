"""Shared helpers for the batch tests: reference runs with `seascope run`'s own code, file comparisons."""

from __future__ import annotations

import json
from pathlib import Path

import av
import cv2
import numpy as np

from app.inference.registry import Registry
from app.pipeline.registry import Pipelines
from app.workflows.run import run_on_path


def reference_run(pid: str, src: Path, out: Path, step: int = 1, params: dict | None = None) -> Path:
    """What `seascope run PID SRC OUT [--frames] --step STEP` writes (the CLI's own function)."""
    run_on_path(Pipelines(Registry(1)), pid, src, out, params or {}, frames=True, step=step)
    return out


def png(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, path
    return img


def mp4_frames(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


def strip_timings(index: dict) -> dict:
    out = {k: v for k, v in index.items() if k != "out_dir"}
    out["results"] = [{k: v for k, v in r.items() if k != "timings_ms"} for r in index.get("results", [])]
    return out


def assert_video_matches(ref_dir: Path, batch_dir: Path, stem: str, outputs: list[str]) -> int:
    """Frame PNGs, MP4 pixels and the JSON index of a batch video equal `seascope run`'s; returns frames."""
    ref = json.loads((ref_dir / f"{stem}.json").read_text())
    got = json.loads((batch_dir / f"{stem}.json").read_text())
    assert strip_timings(got) == strip_timings(ref)
    for r in ref["results"]:
        for name in outputs:
            a = png(ref_dir / stem / f"{r['frame_index']:06d}" / f"{name}.png")
            b = png(batch_dir / stem / f"{r['frame_index']:06d}" / f"{name}.png")
            assert np.array_equal(a, b), (stem, r["frame_index"], name)
    for name in outputs:
        fa, fb = mp4_frames(ref_dir / f"{stem}.{name}.mp4"), mp4_frames(batch_dir / f"{stem}.{name}.mp4")
        assert len(fa) == len(fb) == len(ref["results"])
        assert all(np.array_equal(x, y) for x, y in zip(fa, fb))
    return len(ref["results"])


def assert_folder_matches(ref_dir: Path, batch_dir: Path, stems: list[str], outputs: list[str]) -> None:
    for stem in stems:
        ra, rb = (
            json.loads((ref_dir / f"{stem}.json").read_text()),
            json.loads((batch_dir / f"{stem}.json").read_text()),
        )
        assert ra["outputs"] == rb["outputs"] and ra["images"] == rb["images"], stem
        for name in outputs:
            assert np.array_equal(png(ref_dir / f"{stem}.{name}.png"), png(batch_dir / f"{stem}.{name}.png")), stem


def index_rows(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "index.jsonl").read_text().splitlines()]
