"""`seascope batch PIPELINE INPUTS… --out DIR`: a pipeline over a footage archive (Ray or in-process)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

BATCH_HELP = (
    "Run a model or pipeline over many inputs: videos, image folders, globs, or a manifest (.csv with a "
    '`path` column, or .jsonl with {"path": …} lines).\n\n'
    "Each input's results go to `OUT/<label>/`, laid out as `seascope run INPUT OUT/<label>/` lays them out "
    "(video: one MP4 per image output + `<stem>.json`; images: PNGs + JSON). `OUT/index.jsonl`, `index.csv` and "
    "`index.parquet` (with pyarrow) list every frame of every input by input + frame + timestamp; "
    "`OUT/batch.json` has each input's status and, for a failed one, the reason.\n\n"
    "Rerunning the same command computes only what is missing. Without --ray a local Ray with --workers "
    "actors runs it when the `seascope\\[ray]` extra is installed, otherwise (or with --workers 0) it runs in "
    "this process. Exit code 2: bad arguments; 3: some inputs failed (the others are complete)."
)


def batch(
    pipeline: str = typer.Argument(..., help="model or pipeline id (see `seascope models`)"),
    inputs: list[str] = typer.Argument(..., help="videos, image folders, globs (quoted) or manifests"),
    out: Path = typer.Option(..., "--out", "-o", help="output folder (created; reused to resume)"),
    ray_address: Optional[str] = typer.Option(
        None, "--ray", help="Ray cluster address (`auto`, `ray://host:10001`); absent = a local Ray for this run"
    ),
    workers: Optional[int] = typer.Option(
        None, min=0, help="Ray actors, each with its own models (default: CPU cores / --threads); 0 = in-process"
    ),
    threads: int = typer.Option(1, min=1, help="CPU threads per worker (onnxruntime + OpenCV)"),
    every: int = typer.Option(1, min=1, help="videos: process every K-th frame"),
    chunk: int = typer.Option(32, min=1, help="frames per work unit (the retry granularity)"),
    frames: bool = typer.Option(
        False,
        "--frames",
        help="videos: keep the per-frame PNG folders "
        "(`OUT/<label>/<stem>/<frame>/<output>.png`, as `seascope run --frames`)",
    ),
    param: list[str] = typer.Option([], "--param", "-p", help="model parameter key=value (repeatable)"),
    params: Optional[str] = typer.Option(None, help="parameters as a JSON object"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
) -> None:
    from app.batch.inputs import InputError
    from app.batch.ray_executor import RayUnavailable
    from app.batch.runner import run_batch
    from app.batch.store import StoreMismatch
    from app.cli import fail, parse_kv
    from app.inference.base import ParamError
    from app.pipeline.registry import UnknownPipeline

    try:
        executor = make_executor(ray_address, workers, threads)
        summary = run_batch(
            pipeline,
            list(inputs),
            out,
            executor,
            params=parse_kv(param, params),
            every=every,
            chunk=chunk,
            keep_frames=frames,
            progress=not quiet,
        )
    except (InputError, StoreMismatch, UnknownPipeline, ParamError, RayUnavailable) as exc:
        fail(str(exc))
    typer.echo(json.dumps(summary, indent=2))
    if summary["failed"]:
        for label in summary["failed"]:
            typer.secho(f"failed: {label}: {summary['inputs'].get(label, {}).get('error')}", err=True, fg="red")
        raise typer.Exit(3)


batch.__doc__ = BATCH_HELP


def make_executor(ray_address: str | None, workers: int | None, threads: int = 1):
    """`--ray ADDR` → that cluster (an error naming the extra without Ray); no `--ray` → local Ray
    with `workers` actors when Ray is installed, else in-process; `workers == 0` → in-process."""
    import os

    from app.batch.inprocess import InProcessExecutor
    from app.batch.ray_executor import RayExecutor, RayUnavailable

    if ray_address is not None:
        return RayExecutor(ray_address, workers or 2, threads)  # raises RayUnavailable without the extra
    if workers == 0:
        return InProcessExecutor()
    n = workers or max(1, (os.cpu_count() or 1) // threads)
    try:
        return RayExecutor(None, n, threads)
    except RayUnavailable:
        typer.secho('note: Ray is not installed (`pip install "seascope[ray]"`); running in-process', err=True)
        return InProcessExecutor()
