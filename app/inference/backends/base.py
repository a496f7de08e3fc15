"""The backend interface, the process-wide thread budget and CPU facts.

A *backend* is one runtime at one precision (``onnxruntime:fp32``, ``openvino:bf16``, …). It says
whether it can run on this machine (`available()`) and compiles an ONNX file into a `Runner`, whose
`run(x)` maps one input tensor to the list of output tensors (ONNX output order). ONNX stays the one
model format: every backend reads the same file.
"""

from __future__ import annotations

import functools
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

#: Precisions a backend may offer.
PRECISIONS = ("fp32", "fp16", "bf16", "int8")

#: The extra to install for each optional backend (named in every "missing backend" error).
EXTRAS = {"openvino": 'pip install "seascope[openvino]"'}

#: Calibration data: a callable returning input tensors `(1, C, H, W) float32` (for int8).
Calibration = Callable[[], Sequence[np.ndarray]]


class MissingBackend(RuntimeError):
    """The requested runtime is not installed (or cannot run here); the message says what to install."""


class UnknownBackend(ValueError):
    """A pin or setting names a backend or precision that does not exist."""


@runtime_checkable
class Runner(Protocol):
    def run(self, x: np.ndarray) -> list[np.ndarray]: ...


@runtime_checkable
class Backend(Protocol):
    name: str
    precision: str

    def available(self) -> bool: ...

    def version(self) -> str: ...

    def compile(
        self,
        path: Path,
        threads: int,
        calibration: Calibration | None = None,
        cache_dir: Path | None = None,
        tag: str = "",
    ) -> Runner: ...


def spec(backend: Backend) -> str:
    return f"{backend.name}:{backend.precision}"


# -- CPU facts -------------------------------------------------------------------------------
#: /proc/cpuinfo flags that decide which precisions run fast (they key the selection cache).
SPEED_FLAGS = (
    "avx2",
    "fma",
    "f16c",
    "avx512f",
    "avx512bw",
    "avx512_vnni",
    "avx512_bf16",
    "avx512_fp16",
    "avx_vnni",
    "amx_tile",
    "amx_bf16",
    "amx_int8",
    "asimd",
    "sve",
)


@functools.lru_cache(maxsize=1)
def cpu_info() -> dict[str, object]:
    flags: set[str] = set()
    model = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                key, _, val = line.partition(":")
                key = key.strip()
                if key in ("flags", "Features") and not flags:
                    flags = set(val.split())
                elif key == "model name" and not model:
                    model = val.strip()
    except OSError:
        pass
    return {"model": model, "flags": sorted(f for f in SPEED_FLAGS if f in flags), "cpus": os.cpu_count() or 1}


# -- thread budget ---------------------------------------------------------------------------
class ThreadBudget:
    """At most `slots` concurrent `run()` calls across every model of the process.

    Each run uses `intra_op_threads` threads; `slots = max(1, cores // intra_op_threads)`, so with the
    default (threads = physical cores) one network runs at a time and a pipeline of several models
    queues instead of oversubscribing the cores (which makes *every* stage slower: thread
    ping-pong, cache thrash, spin-waiting pools).
    """

    def __init__(self, cores: int, threads_per_run: int) -> None:
        self.cores = max(1, cores)
        self.threads_per_run = max(1, threads_per_run)
        self.slots = max(1, self.cores // self.threads_per_run)
        self._sem = threading.BoundedSemaphore(self.slots)
        self.enabled = True
        self.waited_s = 0.0

    @contextmanager
    def slot(self) -> Iterator[None]:
        if not self.enabled:
            yield
            return
        t0 = time.perf_counter()
        self._sem.acquire()
        self.waited_s += time.perf_counter() - t0
        try:
            yield
        finally:
            self._sem.release()

    def as_dict(self) -> dict[str, object]:
        return {
            "cores": self.cores,
            "threads_per_run": self.threads_per_run,
            "slots": self.slots,
            "enabled": self.enabled,
        }


_budget: ThreadBudget | None = None
_budget_lock = threading.Lock()


def thread_budget(threads_per_run: int | None = None) -> ThreadBudget:
    """The process-wide budget (created on first use from the physical core count).

    Disable with ``SEASCOPE_THREAD_BUDGET=0`` (e.g. when each model gets 1 thread on a big machine
    and you size concurrency yourself).
    """
    global _budget
    with _budget_lock:
        if _budget is None:
            from app.core.config import physical_cores

            tpr = threads_per_run or physical_cores()
            _budget = ThreadBudget(physical_cores(), tpr)
            _budget.enabled = os.environ.get("SEASCOPE_THREAD_BUDGET", "1") not in ("0", "false", "no")
        return _budget


def reset_thread_budget(budget: ThreadBudget | None = None) -> None:
    global _budget
    with _budget_lock:
        _budget = budget


def rss_mb() -> float:
    """This process's resident memory now (Linux ``/proc/self/statm``; 0 elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


def release_memory() -> None:
    """Return freed heap pages to the OS (glibc ``malloc_trim``) after sessions or large buffers were
    dropped; without it a process that once held a big activation keeps that RSS. No-op elsewhere."""
    import gc

    gc.collect()
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


def close_runner(runner: object) -> None:
    """Release a runner's session now (`close()` when it has one), then trim the heap."""
    inner = getattr(runner, "inner", runner)
    close = getattr(inner, "close", None)
    if callable(close):
        close()
    release_memory()


class BudgetedRunner:
    """Wraps a runner so each `run()` holds one slot of the shared thread budget."""

    def __init__(self, runner: Runner, budget: ThreadBudget | None = None) -> None:
        self.inner = runner
        self.budget = budget

    def run(self, x: np.ndarray) -> list[np.ndarray]:
        budget = self.budget or thread_budget()
        with budget.slot():
            return self.inner.run(x)

    def close(self) -> None:
        close_runner(self.inner)
