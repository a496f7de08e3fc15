"""Drive a batch: plan what is missing, stream the rows from an executor, finish inputs, index.

Each row that arrives is appended to its input's row log before it counts, and a frame that
arrives twice (a unit rerun after a worker died) is kept once. An input is finished when all its
planned frames are there (a video then gets its MP4s and `<stem>.json`); an input whose file or
frames fail is marked `failed` with the reason and the others go on. When the executor ends with
frames still missing, the input is marked failed saying how many, so nothing is lost silently.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.batch.inputs import BatchInput, assign_labels, expand, probe, units_for
from app.batch.progress import batch_progress
from app.batch.store import BatchStore

DEFAULT_CHUNK = 32


@dataclass
class InputProgress:
    inp: BatchInput
    done: set[int] = field(default_factory=set)
    errors: list[str] = field(default_factory=list)
    finished: bool = False


def _registry_and_models_dir(models_dir: Path | None = None):
    from app.core.config import get_settings
    from app.inference.registry import Registry

    s = get_settings()
    d = Path(models_dir) if models_dir is not None else s.user_models_dir
    return Registry(s.intra_op_threads, d), d


def run_batch(
    pipeline: str,
    args: list[str],
    out: Path,
    executor,
    *,
    params: dict[str, Any] | None = None,
    every: int = 1,
    chunk: int = DEFAULT_CHUNK,
    keep_frames: bool = False,
    progress: bool = True,
    models_dir: Path | None = None,
    on_row: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run `pipeline` over the inputs named by `args` into `out`; returns the summary (also in batch.json).

    `on_row(row, totals)` is called after each new frame (jobs use it for progress)."""
    from app.batch.ray_executor import seascope_env
    from app.pipeline.registry import Pipelines

    params = dict(params or {})
    registry, models_dir = _registry_and_models_dir(models_dir)
    stateful = Pipelines(registry).build(pipeline, params).spec.stateful  # bad id / params fail here
    paths = expand(args)
    store = BatchStore(out)
    store.begin(pipeline, params, every)
    inputs = assign_labels(paths, store.labels())
    t0 = time.perf_counter()
    track: dict[str, InputProgress] = {}
    units: list[dict[str, Any]] = []
    skipped = resumed = 0
    for inp in inputs:
        if store.status(inp.label) == "done":
            skipped += 1
            continue
        probe(inp, every)
        if inp.error:
            store.record(inp, "failed", error=inp.error, frames_total=0, frames_done=0)
            continue
        rows = store.done_rows(inp.label)
        if stateful and len(rows) < inp.total:
            store.reset_rows(inp.label)  # trackers cannot start mid-clip: the input starts over
            rows = {}
        st = track[inp.label] = InputProgress(inp, done={i for i in rows if i in set(inp.frames)})
        resumed += len(st.done)
        todo = [i for i in inp.frames if i not in st.done]
        units += units_for(inp, todo, store.out, inp.total if stateful else chunk, every)
        store.record(inp, "pending", frames_total=inp.total, frames_done=len(st.done))
    store.save()
    totals = {"frames_total": sum(st.inp.total - len(st.done) for st in track.values()), "frames_done": 0}
    worker_args = {"pipeline": pipeline, "params": params, "models_dir": str(models_dir), "env": seascope_env()}

    def finish(st: InputProgress) -> None:
        st.finished = True
        if st.errors:
            store.record(
                st.inp,
                "failed",
                error="; ".join(st.errors[:5]) + (" …" if len(st.errors) > 5 else ""),
                frames_total=st.inp.total,
                frames_done=len(st.done),
            )
            return
        if st.inp.kind == "video":
            store.finish_video(st.inp, every, keep_frames)
        store.close_log(st.inp.label)
        store.record(st.inp, "done", frames_total=st.inp.total, frames_done=len(st.done))

    for st in track.values():  # everything already there from an earlier run: only the files are missing
        if len(st.done) == st.inp.total:
            finish(st)
    store.save()
    last_save = time.monotonic()
    bar = batch_progress(progress and totals["frames_total"] > 0)
    try:
        with bar:
            task = bar.add_task(f"{pipeline} · {executor.name}", total=totals["frames_total"])
            for row in executor.run(units, worker_args):
                got = track.get(row["label"])
                if got is None:
                    continue
                st = got
                if "error" in row:
                    store.append(row)
                    st.errors.append(row["error"])
                    store.record(
                        st.inp, "failed", error=row["error"], frames_total=st.inp.total, frames_done=len(st.done)
                    )
                    continue
                if row["frame_index"] in st.done:
                    continue  # the rerun of a unit whose worker died after sending part of it
                store.append(row)
                st.done.add(row["frame_index"])
                totals["frames_done"] += 1
                bar.advance(task)
                if len(st.done) == st.inp.total and not st.errors:
                    finish(st)
                    store.save()
                if on_row is not None:
                    on_row(row, totals)
                if time.monotonic() - last_save > 2.0:
                    for s in track.values():
                        if not s.finished:
                            store.record(
                                s.inp,
                                "failed" if s.errors else "pending",
                                frames_total=s.inp.total,
                                frames_done=len(s.done),
                                **({"error": s.errors[0]} if s.errors else {}),
                            )
                    store.save()
                    last_save = time.monotonic()
    finally:
        store.close()
        for st in track.values():  # an interrupted run stays resumable: record where each input stands
            if not st.finished:
                store.record(
                    st.inp,
                    "failed" if st.errors else "pending",
                    frames_total=st.inp.total,
                    frames_done=len(st.done),
                    **({"error": "; ".join(st.errors[:5])} if st.errors else {}),
                )
        store.save()
    for st in track.values():
        if not st.finished:
            missing = st.inp.total - len(st.done)
            if missing and not st.errors:
                st.errors.append(f"{missing} frame(s) never came back from the workers")
            finish(st)
    written = store.write_index()
    elapsed = time.perf_counter() - t0
    recs = store.state["inputs"]
    summary = {
        "pipeline": pipeline,
        "executor": executor.name,
        "out": str(store.out),
        "inputs": {
            inp.label: {
                k: recs[inp.label].get(k) for k in ("input", "kind", "status", "frames_total", "frames_done", "error")
            }
            for inp in inputs
        },
        "frames_computed": totals["frames_done"],
        "frames_resumed": resumed,
        "inputs_skipped": skipped,
        "failed": sorted(k for k, v in recs.items() if v.get("status") == "failed"),
        "index": written,
        "elapsed_s": round(elapsed, 3),
        "frames_per_s": round(totals["frames_done"] / elapsed, 3) if elapsed > 0 else None,
    }
    store.state["last_run"] = {
        k: summary[k]
        for k in ("executor", "frames_computed", "frames_resumed", "inputs_skipped", "elapsed_s", "frames_per_s")
    }
    store.save()
    return summary
