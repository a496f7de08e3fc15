"""`seascope bench synth`: data-engine throughput (samples/s with every ground-truth layer), JSON."""

from __future__ import annotations

import json
import os
import time

import typer


def _run(args: tuple[str, int, int, int, int, int]) -> tuple[int, float]:
    mode, w, h, seed, start, count = args
    from synth.samples import SampleGenerator

    gen = SampleGenerator(mode, (w, h), seed)
    t = time.perf_counter()
    for i in range(start, start + count):
        gen.sample(i)
    return count, time.perf_counter() - t


def measure(n: int = 40, size=(320, 240), mode: str = "suim", workers: int = 1, seed: int = 0) -> dict:
    """Generate ``n`` samples (after a warm-up) in ``workers`` processes; returns samples/s."""
    _run((mode, size[0], size[1], seed, 10_000, 2))  # warm-up: imports, caches
    t = time.perf_counter()
    if workers <= 1:
        _run((mode, size[0], size[1], seed, 0, n))
    else:
        from concurrent.futures import ProcessPoolExecutor

        per = [n // workers + (1 if k < n % workers else 0) for k in range(workers)]
        starts = [sum(per[:k]) for k in range(workers)]
        with ProcessPoolExecutor(workers) as ex:
            list(ex.map(_run, [(mode, size[0], size[1], seed, s, c) for s, c in zip(starts, per)]))
    dt = time.perf_counter() - t
    return {
        "mode": mode,
        "size": list(size),
        "samples": n,
        "workers": workers,
        "seconds": round(dt, 3),
        "samples_per_s": round(n / dt, 2),
        "cpus": os.cpu_count(),
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "layers": [
            "clean",
            "degraded",
            "depth",
            "range",
            "classes",
            "saliency",
            "instances",
            "boxes",
            "keypoints_2d",
            "keypoints_3d",
            "visibility",
            "camera",
            "water",
        ],
    }


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("synth")
    def synth_bench(
        n: int = typer.Option(40, "--n", min=1),
        size: str = typer.Option("320x240", "--size"),
        mode: str = typer.Option("suim", "--mode"),
        workers: str = typer.Option("1,2", "--workers", help="comma-separated process counts to measure"),
    ) -> None:
        """Samples/s of the synthetic data engine with all ground-truth layers."""
        w, h = (int(x) for x in size.lower().split("x"))
        res = [measure(n, (w, h), mode, int(k)) for k in workers.split(",")]
        typer.echo(json.dumps(res, indent=2))
