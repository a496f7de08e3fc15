"""`seascope bench live`: sustained FPS and capture→processed latency percentiles of live streams.

A 640×480 clip (the project's sample footage, re-timed to 15 and 30 FPS) is played as a live source
in real time through the same `StreamManager` the server uses, for each pipeline: (a) classical
enhancement, (b) FUnIE-GAN ONNX — once at 256² with the full-resolution colour transfer (the live
default, `app.systems.enhancement.transfer`), and as six overlapping 256² tiles (`b_funie_gan_tile`)
— (c) enhancement + the best registered saliency model. Each case at 15 and 30 FPS input: processed
FPS, capture→processed p50/p95/p99, per-stage ms. `quality` compares the transfer with tiling on the
real-dev references at full size (`transfer_quality`); `machine` records the CPU and load average.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Optional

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
        "b_funie_gan_tile": ["funie-gan"] if "funie-gan" in ids else None,
        "c_enhance_saliency": (["funie-gan" if "funie-gan" in ids else "gw-clahe", sal] if sal else None),
    }


def _stage_params(case: str, model: str) -> dict:
    return {"full_res": "tile"} if case.endswith("_tile") and model == "funie-gan" else {}


GOALS = {"b_funie_gan": (25.0, 120.0), "c_enhance_saliency": (20.0, 150.0)}  # (fps ≥, p95 ms ≤) at 30 fps in


def run_bench(
    seconds: float = 8.0, rates: tuple[int, ...] = (15, 30), quality: bool = True, cases: list[str] | None = None
) -> dict:
    from app.core.config import get_settings
    from app.inference.registry import Registry
    from app.pipeline.core import PipelineSpec, StageSpec
    from app.pipeline.registry import Pipelines
    from app.pipeline.streams import StreamManager
    from app.store.db import Database

    s = get_settings()
    registry = Registry(s.intra_op_threads, s.user_models_dir)
    pipelines = Pipelines(registry)
    import os

    from app.inference.backends import cpu_info
    from app.inference.backends.ort import default_spinning

    results: dict = {
        "seconds_per_case": seconds,
        "input": "640x480 sample footage played as live",
        "machine": {
            **cpu_info(),
            "ort_spinning": default_spinning(),
            "load_average_start": [round(v, 2) for v in os.getloadavg()],
        },
        "cases": [],
    }
    with tempfile.TemporaryDirectory(prefix="seascope-bench-live-") as tmp:
        db = Database(f"sqlite:///{Path(tmp) / 'bench.db'}")
        manager = StreamManager(db, pipelines)
        from app.inference.selection import default_selector

        learned = sorted(
            {m for st in _pipelines(registry).values() if st for m in st if registry.card(m).kind == "onnx"}
        )
        registry.prepare(learned)  # backend selection first, so it never runs during a measurement
        for m in learned:
            default_selector().wait(m, 120)
        results["runtime"] = {m: getattr(registry.get(m), "runtime", lambda: None)() for m in learned}
        for name, stages in _pipelines(registry).items():
            if cases and name not in cases:
                continue
            if stages is None:
                results["cases"].append({"case": name, "skipped": "model not registered"})
                continue
            pid = "bench-" + name
            pipelines.add(
                PipelineSpec(
                    id=pid,
                    name=name,
                    stages=[
                        StageSpec(
                            model=m,
                            input="image"
                            if i == 0
                            else ("enhanced" if registry.card(m).task == "enhance" else "image"),
                            params=_stage_params(name, m),
                        )
                        for i, m in enumerate(stages)
                    ],
                )
            )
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
                results["cases"].append(
                    {
                        "case": name,
                        "stages": stages,
                        "input_fps": fps,
                        "fps": round(processed / dt, 2),
                        "input_fps_measured": round(received / dt, 2),
                        "dropped_share": round(1 - processed / max(1, received), 3),
                        "latency_ms": status["latency_ms"],
                        "stages_ms": status["stages_ms"],
                        "goal": (
                            {
                                "fps_min": GOALS[name][0],
                                "p95_ms_max": GOALS[name][1],
                                "met": bool(
                                    processed / dt >= GOALS[name][0]
                                    and (status["latency_ms"]["p95"] or 1e9) <= GOALS[name][1]
                                ),
                            }
                            if name in GOALS and fps >= 30
                            else None
                        ),
                    }
                )
        db.dispose()
    results["machine"]["load_average_end"] = [round(v, 2) for v in os.getloadavg()]
    if quality and "funie-gan" in registry:
        from app.inference.selection import ROOT
        from app.systems.enhancement.transfer_quality import compare

        results["quality"] = {
            "model": "funie-gan",
            "transfer_vs_tile": compare(registry.get("funie-gan"), ROOT.parent / "shared" / "data" / "real-dev"),
        }
    return results


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("live")
    def live(
        seconds: float = typer.Option(8.0, min=2.0, help="measurement time per case"),
        json_out: bool = typer.Option(True, "--json/--table"),
        quality: bool = typer.Option(
            True, "--quality/--no-quality", help="transfer vs tiling PSNR/SSIM on ../shared/data/real-dev"
        ),
        case: Optional[list[str]] = typer.Option(None, "--case", help="only these cases"),
    ) -> None:
        """Live-stream FPS and capture→processed latency p50/p95/p99 at 640×480 @15 and @30."""
        res = run_bench(seconds, quality=quality, cases=case)
        typer.echo(json.dumps(res, indent=2))
