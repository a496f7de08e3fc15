"""`seascope bench batch`: archive throughput in-process vs 1 and 2 local Ray workers, and 1080p costs.

Part 1, on the same inputs (`sample_media/rov_sample.mp4`, every `--every`-th frame, plus the
sample stills) and the same pipeline, one run each: in-process (1 thread), local Ray with 1
worker and with 2 workers (1 thread each). Per mode: wall time including Ray start-up and model
loading, steady frames/s (first to last row), the scaling ratio against 1 worker, and the peak
RSS of every worker process (from the rows the workers report).
Part 2 (`--costs`), the per-frame costs behind the README's capacity plan, on one 1920×1080 frame:
H.264 decode, each stage of enhancement + saliency + diver detection (a classical and a learned
enhancer), the PNG write of an output frame and its H.264 encode. Medians; the machine's load
average and whether the background training runs are recorded, since other work inflates them.
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import typer

from app.core.paths import SAMPLE_MEDIA_DIR

ROOT = Path(__file__).resolve().parents[2]
COST_MODELS = ("gw-clahe", "funie-gan", "svam-net-light", "ddd")


def _machine() -> dict[str, Any]:
    pid_file = ROOT / "runs" / "train.pid"
    training = False
    if pid_file.is_file():
        try:
            os.kill(int(pid_file.read_text().strip()), 0)
            training = True
        except (ValueError, OSError):
            pass
    cpu = next(
        (line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "unknown"
    )
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "loadavg": [round(x, 2) for x in os.getloadavg()],
        "background_training_running": training,
    }


def run_mode(name: str, executor, pipeline: str, inputs: list[str], every: int, chunk: int) -> dict[str, Any]:
    from app.batch.runner import run_batch

    stamps: list[float] = []
    per_worker: dict[int, float] = {}

    def on_row(row: dict[str, Any], _totals: dict[str, Any]) -> None:
        stamps.append(time.perf_counter())
        w = int(row["worker"])
        per_worker[w] = max(per_worker.get(w, 0.0), float(row.get("peak_rss_mb") or 0.0))

    with tempfile.TemporaryDirectory(prefix="seascope-bench-batch-") as tmp:
        t0 = time.perf_counter()
        s = run_batch(
            pipeline, inputs, Path(tmp) / "out", executor, every=every, chunk=chunk, progress=False, on_row=on_row
        )
        wall = time.perf_counter() - t0
    n = s["frames_computed"]
    # rows arrive a unit at a time: count the frames that arrived after the first unit's
    later = sum(1 for t in stamps if t > stamps[0] + 1e-3) if stamps else 0
    steady = later / (stamps[-1] - stamps[0]) if later and stamps[-1] > stamps[0] else None
    return {
        "mode": name,
        "frames": n,
        "wall_s": round(wall, 2),
        "frames_per_s_wall": round(n / wall, 2),
        "frames_per_s_steady": round(steady, 2) if steady else None,
        "workers": len(per_worker),
        "peak_rss_mb_per_worker": sorted(per_worker.values()),
        "failed": s["failed"],
    }


def _median_ms(fn, repeats: int) -> float:
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1000)
    return round(statistics.median(ts), 1)


def costs_1080p(repeats: int, threads: int = 1) -> dict[str, Any]:
    """ms per 1920×1080 frame of each step of enhancement + saliency + diver detection, on `threads` threads."""
    import cv2

    from app.inference.registry import Registry
    from app.media import VideoWriter, open_media, write_image

    cv2.setNumThreads(threads)
    with open_media(SAMPLE_MEDIA_DIR / "reef_dive.mp4") as m:
        frames = [cv2.resize(m.read(i), (1920, 1080), interpolation=cv2.INTER_CUBIC) for i in range(0, 40, 2)]
    reg = Registry(threads)
    out: dict[str, Any] = {"frame": [1920, 1080], "threads": threads}
    with tempfile.TemporaryDirectory(prefix="seascope-bench-1080p-") as tmp:
        clip = Path(tmp) / "clip.mp4"
        t0 = time.perf_counter()
        with VideoWriter(clip, fps=30) as vw:
            for f in frames:
                vw.write(f)
        out["h264_encode_ms"] = round((time.perf_counter() - t0) * 1000 / len(frames), 1)
        out["h264_mb_per_hour_at_30fps"] = round(clip.stat().st_size / 1e6 / (len(frames) / 30) * 3600)
        with open_media(clip) as src:
            t0 = time.perf_counter()
            n = sum(1 for _ in src.frames())
            out["h264_decode_ms"] = round((time.perf_counter() - t0) * 1000 / n, 1)
        out["png_write_ms"] = _median_ms(lambda: write_image(Path(tmp) / "f.png", frames[0]), repeats)
    img = frames[len(frames) // 2]
    for mid in COST_MODELS:
        if mid not in reg:
            out[f"{mid}_ms"] = None
            continue
        model = reg.get(mid)
        out[f"{mid}_ms"] = _median_ms(lambda model=model: model.predict(img), repeats)
    io = out["h264_decode_ms"] + out["png_write_ms"] + out["h264_encode_ms"]
    for enh in ("gw-clahe", "funie-gan"):
        parts = [out.get(f"{m}_ms") for m in (enh, "svam-net-light", "ddd")]
        if all(p is not None for p in parts):
            out[f"pipeline_{enh}_ms"] = round(sum(p for p in parts if p is not None) + io, 1)
    return out


def capacity_plan(
    frame_ms: float, hours: float = 1000.0, fps: float = 30.0, mb_per_hour: float = 2700.0, workers: int = 64
) -> dict[str, Any]:
    """Worker-hours and wall time for `hours` of footage at `fps`, `frame_ms` per frame per 1-thread
    worker; storage for the output videos at `mb_per_hour` (enhanced + saliency MP4s)."""
    frames = hours * 3600 * fps
    core_h = frames * frame_ms / 3.6e6
    return {
        "footage_h": hours,
        "fps": fps,
        "frames": int(frames),
        "ms_per_frame_per_worker": frame_ms,
        "worker_hours": round(core_h),
        "wall_h_with_workers": {str(workers): round(core_h / workers, 1)},
        "output_storage_tb": round(hours * mb_per_hour / 1e6, 2),
    }


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("batch")
    def bench_batch(
        pipeline: str = typer.Option("gw-clahe", help="pipeline run in every mode"),
        every: int = typer.Option(2, min=1, help="every K-th frame of the sample clip"),
        chunk: int = typer.Option(8, min=1),
        costs: bool = typer.Option(True, "--costs/--no-costs", help="also time the 1080p per-frame steps"),
        repeats: int = typer.Option(5, min=1),
        json_out: bool = typer.Option(False, "--json", help="JSON only (the default prints JSON too)"),
    ) -> None:
        """Frames/s in-process vs 1 and 2 local Ray workers on the same inputs, peak RSS per worker."""
        from app.batch.inprocess import InProcessExecutor
        from app.batch.ray_executor import RayExecutor, RayUnavailable

        inputs = [str(SAMPLE_MEDIA_DIR / "rov_sample.mp4"), str(SAMPLE_MEDIA_DIR / "stills" / "degraded")]
        report: dict[str, Any] = {"pipeline": pipeline, "every": every, "machine_before": _machine(), "modes": []}
        report["modes"].append(run_mode("in-process", InProcessExecutor(threads=1), pipeline, inputs, every, chunk))
        try:
            for n in (1, 2):
                report["modes"].append(run_mode(f"ray-{n}", RayExecutor(None, n, 1), pipeline, inputs, every, chunk))
        except RayUnavailable as exc:
            report["ray"] = str(exc)
        by = {m["mode"]: m for m in report["modes"]}
        if "ray-1" in by and "ray-2" in by and by["ray-1"]["frames_per_s_steady"]:
            report["scaling_2_vs_1_steady"] = round(
                by["ray-2"]["frames_per_s_steady"] / by["ray-1"]["frames_per_s_steady"], 2
            )
            report["scaling_2_vs_1_wall"] = round(
                by["ray-2"]["frames_per_s_wall"] / by["ray-1"]["frames_per_s_wall"], 2
            )
        if costs:
            c = report["costs_1080p"] = costs_1080p(repeats)
            for enh in ("gw-clahe", "funie-gan"):
                if f"pipeline_{enh}_ms" in c:
                    report[f"capacity_1000h_1080p30_{enh}"] = capacity_plan(
                        c[f"pipeline_{enh}_ms"], mb_per_hour=2 * c["h264_mb_per_hour_at_30fps"]
                    )
        report["machine_after"] = _machine()
        typer.echo(json.dumps(report, indent=None if json_out else 2))
