"""`seascope bench live`: sustained FPS and capture→processed latency percentiles of live streams.

A 640×480 clip (the project's sample footage, re-timed to 15 and 30 FPS) is played as a live source
in real time through the same `StreamManager` the server uses, for each pipeline: (a) classical
enhancement, (b) FUnIE-GAN ONNX, (c) enhancement + the best registered saliency model.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import typer

SALIENCY_PREFERENCE = ("svam-net-light", "svam-net", "deep-sesr-2x")


def _clip(fps: int, seconds: float, folder: Path) -> Path:
    from app.media import VideoWriter, open_media
    from app.services import SAMPLE_CLIP

    out = folder / f"live_{fps}.mp4"
    with open_media(SAMPLE_CLIP) as src, VideoWriter(out, fps=fps) as vw:
        n = int(seconds * fps)
        for i in range(n):
            vw.write(src.read(i % len(src)))
    return out


def _pipelines(registry) -> dict[str, list[str] | None]:
    ids = set(registry.ids())
    sal = next((m for m in SALIENCY_PREFERENCE if m in ids), None)
    if sal is None:
        sal = next((c.id for c in registry.cards("saliency")), None)
    return {
        "a_classical": ["gw-clahe"],
        "b_funie_gan": ["funie-gan"] if "funie-gan" in ids else None,
        "c_enhance_saliency": (["funie-gan" if "funie-gan" in ids else "gw-clahe", sal] if sal else None),
    }


def run_bench(seconds: float = 8.0, rates: tuple[int, ...] = (15, 30)) -> dict:
    from app.core.config import get_settings
    from app.inference.registry import Registry
    from app.pipeline.core import PipelineSpec, StageSpec
    from app.pipeline.registry import Pipelines
    from app.pipeline.streams import StreamManager
    from app.store.db import Database

    s = get_settings()
    registry = Registry(s.intra_op_threads, s.user_models_dir)
    pipelines = Pipelines(registry)
    results: dict = {"seconds_per_case": seconds, "input": "640x480 sample footage played as live", "cases": []}
    with tempfile.TemporaryDirectory(prefix="seascope-bench-live-") as tmp:
        db = Database(f"sqlite:///{Path(tmp) / 'bench.db'}")
        manager = StreamManager(db, pipelines)
        for name, stages in _pipelines(registry).items():
            if stages is None:
                results["cases"].append({"case": name, "skipped": "model not registered"})
                continue
            pid = "bench-" + name
            pipelines.add(PipelineSpec(id=pid, name=name, stages=[
                StageSpec(model=m, input="image" if i == 0 else ("enhanced" if registry.card(m).task == "enhance" else "image"))
                for i, m in enumerate(stages)]))
            for fps in rates:
                clip = _clip(fps, seconds + 3, Path(tmp))
                st = manager.create(str(clip), pid)
                t_w = time.monotonic()  # warm-up: sessions load (and the backend selection runs once)
                while st.processed < 3 and time.monotonic() - t_w < 300:
                    time.sleep(0.2)
                time.sleep(1.0)
                st._latencies.clear()
                p0, r0, t0 = st.processed, st.source.frames_received, time.monotonic()
                time.sleep(seconds)
                dt = time.monotonic() - t0
                status = st.status()
                processed, received = st.processed - p0, st.source.frames_received - r0
                manager.delete(st.id)
                results["cases"].append({
                    "case": name, "stages": stages, "input_fps": fps, "fps": round(processed / dt, 2),
                    "input_fps_measured": round(received / dt, 2), "dropped_share": round(1 - processed / max(1, received), 3),
                    "latency_ms": status["latency_ms"], "stages_ms": status["stages_ms"],
                    "goal_met": bool(processed / dt >= 15 and (status["latency_ms"]["p95"] or 1e9) < 200) if name.startswith("c") else None,
                })
        db.dispose()
    return results


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("live")
    def live(seconds: float = typer.Option(8.0, min=2.0, help="measurement time per case"),
             json_out: bool = typer.Option(True, "--json/--table")) -> None:
        """Live-stream FPS and capture→processed latency p50/p95/p99 at 640×480 @15 and @30."""
        res = run_bench(seconds)
        typer.echo(json.dumps(res, indent=2))
