"""Batch results on disk: per-input row logs (resume), `seascope run`'s files, and the archive index.

Layout under `OUT/`:
- `<label>/…`: what `seascope run INPUT OUT/<label>/` writes (video: `<stem>.<output>.mp4` and the
  `<stem>.json` frame index; stills and folders: `<stem>.<output>.png` + `<stem>.json` per image);
- `index.jsonl`, `index.csv` (and `index.parquet` when pyarrow is installed): one row per frame of
  every input, keyed by `input` + `frame_index` + `timestamp`, with the non-image outputs as JSON;
- `batch.json`: the pipeline, and per input its status (`done` / `failed` with the reason /
  `pending`) and frame counts;
- `.seascope-batch/rows/<label>.jsonl`: every finished frame, appended as it arrives. A rerun
  reads these logs and computes only the frames (and inputs) that are missing.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
from pathlib import Path
from typing import Any, cast

from app.batch.inputs import BatchInput
from app.batch.worker import video_frame_png
from app.store.files import atomic_write_json

STATE_DIR = ".seascope-batch"
INDEX_FIELDS = ("input", "label", "frame_index", "timestamp", "status", "file", "outputs", "images", "error")


class StoreMismatch(ValueError):
    """The output folder holds results of another pipeline or other parameters."""


class BatchStore:
    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.rows_dir = self.out / STATE_DIR / "rows"
        self.rows_dir.mkdir(parents=True, exist_ok=True)
        self.state_path = self.out / "batch.json"
        self.state: dict[str, Any] = json.loads(self.state_path.read_text()) if self.state_path.is_file() else {}
        self._logs: dict[str, io.TextIOWrapper] = {}

    # -- run identity -------------------------------------------------------------------------
    def begin(self, pipeline: str, params: dict[str, Any], every: int) -> None:
        ident = {"pipeline": pipeline, "params": params, "every": every}
        old = {k: self.state.get(k) for k in ident}
        if self.state and old != ident:
            raise StoreMismatch(f"{self.out} holds results of {old}, not {ident}; use another --out")
        self.state.update(ident)
        self.state.setdefault("inputs", {})

    def labels(self) -> dict[str, str]:
        return {k: v["resolved"] for k, v in self.state.get("inputs", {}).items()}

    def status(self, label: str) -> str | None:
        return self.state.get("inputs", {}).get(label, {}).get("status")

    def record(self, inp: BatchInput, status: str, **extra: Any) -> None:
        rec = self.state["inputs"].setdefault(inp.label, {})
        rec.update(
            {"input": str(inp.path), "resolved": str(inp.path.resolve()), "kind": inp.kind, "status": status, **extra}
        )
        if status != "failed":
            rec.pop("error", None)

    def save(self) -> None:
        atomic_write_json(self.state_path, self.state)

    # -- per-frame rows -------------------------------------------------------------------------
    def done_rows(self, label: str) -> dict[int, dict[str, Any]]:
        """Frames already finished for `label` (a torn last line from a kill is ignored)."""
        p = self.rows_dir / f"{label}.jsonl"
        rows: dict[int, dict[str, Any]] = {}
        if p.is_file():
            for line in p.read_text(encoding="utf-8").splitlines():
                try:
                    r = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if "error" not in r:
                    rows[int(r["frame_index"])] = r
        return rows

    def append(self, row: dict[str, Any]) -> None:
        label = row["label"]
        fh = self._logs.get(label)
        if fh is None:
            fh = self._logs[label] = open(self.rows_dir / f"{label}.jsonl", "a", encoding="utf-8")  # open until close()
        fh.write(json.dumps(row) + "\n")
        fh.flush()

    def reset_rows(self, label: str) -> None:
        self.close_log(label)
        (self.rows_dir / f"{label}.jsonl").unlink(missing_ok=True)

    def close_log(self, label: str) -> None:
        fh = self._logs.pop(label, None)
        if fh is not None:
            fh.close()

    def close(self) -> None:
        for label in list(self._logs):
            self.close_log(label)

    # -- finishing an input -----------------------------------------------------------------------
    def finish_video(self, inp: BatchInput, step: int, keep_frames: bool) -> dict[str, Any]:
        """The `<stem>.json` index and one MP4 per image output, exactly as `seascope run` writes them."""
        import cv2

        from app.media import VideoWriter

        self.close_log(inp.label)
        rows = self.done_rows(inp.label)
        out_dir = self.out / inp.label
        stem = inp.path.stem
        index = [
            {
                "frame_index": i,
                "timestamp": rows[i]["timestamp"],
                "outputs": rows[i]["outputs"],
                "timings_ms": rows[i]["timings_ms"],
            }
            for i in inp.frames
        ]
        names = sorted({n for i in inp.frames for n in rows[i]["images"]})
        fps = inp.fps / step
        for name in names:
            with VideoWriter(out_dir / f"{stem}.{name}.mp4", fps=fps) as vw:
                for i in inp.frames:
                    if name in rows[i]["images"]:
                        bgr = cv2.imread(str(video_frame_png(out_dir, stem, i, name)), cv2.IMREAD_COLOR)
                        vw.write(cast(Any, bgr)[..., ::-1].copy())  # the PNG this run wrote: never None
        summary = {
            "input": str(inp.path),
            "kind": "video",
            "fps": inp.fps,
            "frames": len(index),
            "step": step,
            "videos": {k: f"{stem}.{k}.mp4" for k in names},
            "out_dir": str(out_dir),
        }
        atomic_write_json(out_dir / f"{stem}.json", {**summary, "results": index})
        if not keep_frames:
            shutil.rmtree(out_dir / stem, ignore_errors=True)
        return summary

    # -- the archive index ------------------------------------------------------------------------
    def write_index(self) -> dict[str, str]:
        """`index.jsonl` / `index.csv` (/ `index.parquet`) over every input, streamed input by input."""
        jl, cv = self.out / "index.jsonl.tmp", self.out / "index.csv.tmp"
        written = {"jsonl": "index.jsonl", "csv": "index.csv"}
        pq_writer, pq_tmp = None, self.out / "index.parquet.tmp"
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:  # pragma: no cover - pyarrow comes with the ray extra
            pa = pq = None
        with open(jl, "w", encoding="utf-8") as fj, open(cv, "w", encoding="utf-8", newline="") as fc:
            w = csv.DictWriter(fc, fieldnames=INDEX_FIELDS)
            w.writeheader()
            for label, rec in sorted(self.state.get("inputs", {}).items()):
                rows = sorted(self.done_rows(label).values(), key=lambda r: r["frame_index"])
                flat = [_flat(rec["input"], label, r) for r in rows]
                if rec.get("status") == "failed":
                    flat.append(
                        {
                            **dict.fromkeys(INDEX_FIELDS),
                            "input": rec["input"],
                            "label": label,
                            "status": "failed",
                            "error": rec.get("error"),
                        }
                    )
                for f in flat:
                    fj.write(json.dumps(f) + "\n")
                    w.writerow(f)
                if pa is not None and flat:
                    table = pa.Table.from_pylist(flat, schema=_schema(pa))
                    if pq_writer is None:
                        pq_writer = pq.ParquetWriter(pq_tmp, table.schema)
                    pq_writer.write_table(table)
        if pq_writer is not None:
            pq_writer.close()
            os.replace(pq_tmp, self.out / "index.parquet")
            written["parquet"] = "index.parquet"
        os.replace(jl, self.out / "index.jsonl")
        os.replace(cv, self.out / "index.csv")
        return written


def _flat(input_path: str, label: str, r: dict[str, Any]) -> dict[str, Any]:
    return {
        "input": input_path,
        "label": label,
        "frame_index": r["frame_index"],
        "timestamp": r["timestamp"],
        "status": "ok",
        "file": r.get("file"),
        "outputs": json.dumps(r.get("outputs", {})),
        "images": json.dumps(r.get("images", [])),
        "error": None,
    }


def _schema(pa):
    return pa.schema(
        [
            ("input", pa.string()),
            ("label", pa.string()),
            ("frame_index", pa.int64()),
            ("timestamp", pa.float64()),
            ("status", pa.string()),
            ("file", pa.string()),
            ("outputs", pa.string()),
            ("images", pa.string()),
            ("error", pa.string()),
        ]
    )
