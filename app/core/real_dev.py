"""Where the real-dev evaluation sets live, and the message a CLI prints when they are not there."""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def real_dev_root() -> Path:
    """``$SEASCOPE_REAL_DEV``, else ``../shared/data/real-dev`` beside the repository."""
    return Path(os.environ.get("SEASCOPE_REAL_DEV", REPO.parent / "shared" / "data" / "real-dev"))


def missing_data_message(paths: list[Path], options: str = "") -> str | None:
    """None when every folder exists; else one line naming what is missing and where the data goes."""
    missing = [p for p in paths if p is not None and not Path(p).is_dir()]
    if not missing:
        return None
    alt = f", or pass your own folders with {options}" if options else ""
    return (
        f"data folder not found: {', '.join(str(p) for p in missing)}. The real-dev evaluation sets go in "
        f"{real_dev_root()} (../shared/data/real-dev beside the repository; set SEASCOPE_REAL_DEV to use "
        f"another folder){alt}"
    )
