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
