"""A bounded worker pool for the heavy parts of requests (inference, decoding, probing, zip extraction,
metrics), so the event loop keeps answering — `/v1/health` included — while they run.

`SEASCOPE_HEAVY_WORKERS` threads run the work; `SEASCOPE_HEAVY_QUEUE` more requests may wait for one.
Beyond that `run` raises `PoolFull`, which the API answers with 503 and a `Retry-After` estimated
from the recent task durations. A slot is released when the work itself ends, not when the client
goes away, so an abandoned request still counts until its thread is done.
"""

from __future__ import annotations

import asyncio
import functools
import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any, Callable, TypeVar

from fastapi import Depends, Request

from app.core.config import Settings

T = TypeVar("T")


class PoolFull(Exception):
    def __init__(self, busy: int, retry_after: int) -> None:
        super().__init__(
            f"server busy: {busy} heavy requests running or waiting; retry in {retry_after} s "
            "(SEASCOPE_HEAVY_WORKERS / SEASCOPE_HEAVY_QUEUE)"
        )
        self.retry_after = retry_after


class HeavyPool:
    def __init__(self, workers: int, queue: int) -> None:
        self.workers = workers
        self.capacity = workers + queue
        self.busy = 0
        self._mean_s = 1.0  # running mean of task durations, for Retry-After
        self._lock = threading.Lock()
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="seascope-heavy")

    def _acquire(self) -> None:
        with self._lock:
            if self.busy >= self.capacity:
                wait = self._mean_s * (self.busy - self.workers + 1) / self.workers
                raise PoolFull(self.busy, max(1, math.ceil(wait)))
            self.busy += 1

    def _release(self, t0: float) -> None:
        with self._lock:
            self.busy -= 1
            self._mean_s = 0.8 * self._mean_s + 0.2 * (time.monotonic() - t0)

    async def run(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """`fn(*args, **kwargs)` on a worker thread; `PoolFull` when every worker and queue slot is taken."""
        self._acquire()
        t0 = time.monotonic()
        try:
            fut = self._executor.submit(functools.partial(fn, *args, **kwargs))
        except BaseException:
            self._release(t0)
            raise
        fut.add_done_callback(lambda _f: self._release(t0))
        return await asyncio.wrap_future(fut)

    def shutdown(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)


_create_lock = threading.Lock()


def pool_for(app, settings: Settings) -> HeavyPool:
    """The app's pool (created on first use from the settings)."""
    pool = getattr(app.state, "heavy", None)
    if pool is None:
        with _create_lock:
            pool = getattr(app.state, "heavy", None)
            if pool is None:
                pool = HeavyPool(settings.heavy_workers, settings.heavy_queue)
                app.state.heavy = pool
    return pool


def get_heavy(request: Request) -> HeavyPool:
    return pool_for(request.app, request.app.state.services.settings)


HeavyDep = Annotated[HeavyPool, Depends(get_heavy)]
