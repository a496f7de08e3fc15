"""Run-directory logs shared by the training loops."""

from __future__ import annotations

import csv
from pathlib import Path


def append_csv_row(path: Path, row: dict) -> None:
    """Append `row` to the CSV at `path`, writing the header (the row's keys) when the file is new."""
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def open_csv_log(path: Path, fields: list[str]):
    """The per-step log of a (possibly resumed) run: ``(file, DictWriter)`` appending to `path`, with the
    header written when the file is new. The caller closes the file."""
    f = open(path, "a", newline="")
    w = csv.DictWriter(f, fieldnames=fields)
    if f.tell() == 0:
        w.writeheader()
    return f, w


def budget_fraction(step: int, steps: int, elapsed_s: float, max_minutes: float) -> float | None:
    """:func:`training.schedule.run_fraction`, saying on stderr when the wall-clock budget ends the run."""
    import typer

    from .schedule import run_fraction

    frac = run_fraction(step, steps, elapsed_s, max_minutes)
    if frac is None:
        typer.echo(f"time budget reached at step {step}", err=True)
    return frac
