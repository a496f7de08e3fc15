"""The in-process executor: one `FrameWorker` in this process, units one after the other.

What `seascope batch` uses without `--ray` when Ray is not installed (and with `--workers 0`);
the rows and files are the same as on Ray's actors.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from app.batch.worker import FrameWorker


class InProcessExecutor:
    name = "in-process"

    def __init__(self, threads: int | None = None) -> None:
        self.threads = threads

    def run(self, units: list[dict[str, Any]], worker_args: dict[str, Any]) -> Iterator[dict[str, Any]]:
        if not units:
            return
        args = dict(worker_args)
        if self.threads is not None:
            args["threads"] = self.threads
        worker = FrameWorker(**args)
        for unit in units:
            yield from worker.process(unit)
