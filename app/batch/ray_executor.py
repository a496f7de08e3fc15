"""The Ray executor: work units through a Ray Data stream, one `FrameWorker` per actor.

`ray.data.from_items` holds only the unit descriptors (a few hundred bytes each, never frames);
`map_batches(FrameWorker, concurrency=N)` starts N actors, each building its pipeline (its
models) once; the driver consumes `iter_batches` as the rows stream back, so Ray's streaming
executor applies backpressure and nothing is materialised. Frames are decoded inside the actor
from the shared file system, so the object store never carries pixels. Ray Data's defaults for
actor pools restart a dead actor and rerun its unit (`max_restarts=-1`, `max_task_retries=-1`).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from typing import Any

RAY_EXTRA_HINT = 'Ray is not installed: install the extra with `pip install "seascope[ray]"` (or run without --ray)'
MAX_BLOCKS = 20_000


class RayUnavailable(RuntimeError):
    """`--ray` or `"executor": "ray"` without the `seascope[ray]` extra."""

    def __init__(self, detail: str = "") -> None:
        super().__init__(RAY_EXTRA_HINT + (f" ({detail})" if detail else ""))


def import_ray():
    try:
        import ray
        import ray.data  # the `ray[data]` extra, not only ray core
    except ImportError as exc:
        raise RayUnavailable(str(exc)) from exc
    return ray


def seascope_env() -> dict[str, str]:
    """SEASCOPE_* settings of the driver, passed to every worker (backend pins, models folder, …)."""
    return {k: v for k, v in os.environ.items() if k.startswith("SEASCOPE_")}


class RayExecutor:
    name = "ray"

    def __init__(
        self, address: str | None = None, workers: int = 2, threads: int = 1, keep_alive: bool = False
    ) -> None:
        """`keep_alive`: stay connected after a run (the server does, so jobs share one Ray)."""
        self.ray = import_ray()
        self.address, self.workers, self.threads = address, max(1, int(workers)), max(1, int(threads))
        self.keep_alive = keep_alive
        self._local: Any = None  # a LocalCluster when this executor started its own Ray head

    def _init(self) -> bool:
        """Connect (or start a local Ray head); True when this call connected (and must disconnect)."""
        ray = self.ray
        if ray.is_initialized():
            return False
        address = self.address
        if not address:
            from app.batch.local_ray import LocalCluster

            self._local = LocalCluster(max(os.cpu_count() or 1, self.workers * self.threads))
            address = self._local.address
        ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": seascope_env()})
        return True

    def _disconnect(self) -> None:
        self.ray.shutdown()
        local, self._local = getattr(self, "_local", None), None
        if local is not None:
            local.stop()

    def run(self, units: list[dict[str, Any]], worker_args: dict[str, Any]) -> Iterator[dict[str, Any]]:
        import json

        if not units:
            return
        from app.batch.worker import FrameWorker

        started = self._init()
        try:
            ctx = self.ray.data.DataContext.get_current()
            ctx.enable_progress_bars = False  # the CLI draws its own (frames/s + ETA)
            ctx.print_on_execution_start = False
            logging.getLogger("ray.data").setLevel(logging.WARNING)
            items = [{"unit": json.dumps(u)} for u in units]
            ds = self.ray.data.from_items(items, override_num_blocks=min(len(items), MAX_BLOCKS))
            ds = ds.map_batches(
                FrameWorker,
                fn_constructor_kwargs={**worker_args, "threads": self.threads},
                batch_size=1,
                batch_format="numpy",
                num_cpus=self.threads,
                compute=self.ray.data.ActorPoolStrategy(size=self.workers),
            )
            for batch in ds.iter_batches(batch_size=None, batch_format="numpy"):
                for raw in batch["row"]:
                    yield json.loads(str(raw))
        finally:
            if started and not self.keep_alive:
                self._disconnect()
