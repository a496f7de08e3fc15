"""Job executors. The default runs jobs in an in-process worker pool; a distributed engine can
replace it by implementing the same three calls (`submit`, `cancel`, `shutdown`)."""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from typing import Protocol

log = logging.getLogger(__name__)

Handler = Callable[[str, threading.Event], None]


class Executor(Protocol):
    def submit(self, job_id: str) -> None: ...

    def cancel(self, job_id: str) -> None: ...

    def shutdown(self, wait: bool = True) -> None: ...


class LocalExecutor:
    """`workers` threads pulling job ids from a FIFO queue; cancel sets the job's event."""

    def __init__(self, handler: Handler, workers: int = 1) -> None:
        self._handler = handler
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._events: dict[str, threading.Event] = {}
        self._lock = threading.Lock()
        self._threads = [
            threading.Thread(target=self._loop, name=f"seascope-job-{i}", daemon=True) for i in range(workers)
        ]
        for t in self._threads:
            t.start()

    def submit(self, job_id: str) -> None:
        with self._lock:
            self._events.setdefault(job_id, threading.Event())
        self._queue.put(job_id)

    def cancel(self, job_id: str) -> None:
        with self._lock:
            self._events.setdefault(job_id, threading.Event()).set()

    def shutdown(self, wait: bool = True) -> None:
        with self._lock:
            for ev in self._events.values():
                ev.set()  # stop running jobs at the next frame; they stay resumable
        for _ in self._threads:
            self._queue.put(None)
        if wait:
            for t in self._threads:
                t.join(timeout=30)

    def _loop(self) -> None:
        while True:
            job_id = self._queue.get()
            if job_id is None:
                return
            with self._lock:
                ev = self._events.setdefault(job_id, threading.Event())
            try:
                self._handler(job_id, ev)
            except Exception:  # the handler records failures itself; never kill the worker
                log.exception("job %s crashed", job_id)
            finally:
                with self._lock:
                    self._events.pop(job_id, None)
