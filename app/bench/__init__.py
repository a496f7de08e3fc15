"""`seascope bench …`: speed/quality benchmarks with JSON output (never timed asserts in tests).

Each module in `BENCH_MODULES` defines `register(bench_cli: typer.Typer) -> None` adding its
command(s); modules that are missing or fail to import (optional extras absent) are skipped.
"""

from __future__ import annotations

import importlib
import logging

import typer

log = logging.getLogger(__name__)

BENCH_MODULES = (
    "app.bench.engine",
    "app.bench.live",
    "synth.bench",
    "app.systems.gestures.bench",
    "app.bench.restoration",
    "app.systems.relative_pose.bench",
    "app.systems.diver_following.bench",
    "app.bench.attention",
    "app.bench.load",
    "app.bench.soak",
    "app.batch.bench",
)

bench_cli = typer.Typer(help="Benchmarks (JSON on stdout).", no_args_is_help=True)


def load() -> typer.Typer:
    for name in BENCH_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):
                continue
            raise
        mod.register(bench_cli)
    return bench_cli
