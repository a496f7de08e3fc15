"""The per-frame worker: one pipeline (one model set) per worker, work units in, result rows out.

A unit is a run of frames of one input (see `inputs.units_for`). The worker decodes them with
the same PyAV reader `seascope run` uses, runs the pipeline, writes the image outputs itself
(atomic PNGs; for folders and stills through `seascope run`'s own writer) and returns one small
JSON row per frame, so only a few hundred bytes per frame travel back to the driver. A frame or
unit that fails returns an error row with the reason instead of raising: one bad file fails only
its own input.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from app.frames import Frame
from app.media import open_media, read_image, write_image
from app.pipeline.outputs import split_outputs, to_uint8
from app.render.compare import as_rgb


def video_frame_png(out_dir: Path, stem: str, index: int, output: str) -> Path:
    """Where a video frame's image output goes: the layout of `seascope run --frames`."""
    return out_dir / stem / f"{index:06d}" / f"{output}.png"


def unit_key(unit: dict[str, Any]) -> str:
    return f"{unit['label']}:{unit['start']}-{unit['stop']}"


def journal(out: Path, unit: dict[str, Any], pid: int, event: str) -> None:
    """Append "worker `pid` started / finished unit …" to `OUT/.seascope-batch/units.log` (which
    worker did what; a unit started under two workers was rerun after the first one died)."""
    p = out / ".seascope-batch" / "units.log"
    p.parent.mkdir(parents=True, exist_ok=True)
    line = json.dumps({"unit": unit_key(unit), "worker": pid, "event": event}) + "\n"
    fd = os.open(p, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)  # one write per line: no interleaving
    try:
        os.write(fd, line.encode())
    finally:
        os.close(fd)


class FrameWorker:
    """Holds one built pipeline; `process(unit)` → rows. Also the callable class Ray's
    `map_batches` instantiates once per actor (`__call__` takes and returns column batches)."""

    def __init__(
        self,
        pipeline: str,
        params: dict[str, Any] | None = None,
        models_dir: str | None = None,
        threads: int = 1,
        env: dict[str, str] | None = None,
    ) -> None:
        for k, v in (env or {}).items():
            os.environ.setdefault(k, v)
        import cv2

        from app.inference.registry import Registry
        from app.pipeline.registry import Pipelines

        cv2.setNumThreads(max(1, int(threads)))
        self.pipeline, self.params = pipeline, dict(params or {})
        self.pipelines = Pipelines(Registry(max(1, int(threads)), Path(models_dir) if models_dir else None))
        self.run = self.pipelines.build(pipeline, self.params)  # fails now (bad id/params), not per frame
        self.pid = os.getpid()

    # -- Ray Data entry point ---------------------------------------------------------------
    def __call__(self, batch: dict[str, Any]) -> dict[str, Any]:
        import numpy as np

        rows: list[str] = []
        for raw in batch["unit"]:
            rows.extend(json.dumps(r) for r in self.process(json.loads(str(raw))))
        return {"row": np.array(rows, dtype=object)}

    # -- one unit -----------------------------------------------------------------------------
    def process(self, unit: dict[str, Any]) -> list[dict[str, Any]]:
        kind = unit["kind"]
        out_dir = Path(unit["out_dir"])
        out_dir.mkdir(parents=True, exist_ok=True)
        journal(out_dir.parent, unit, self.pid, "start")
        if self.run.spec.stateful:
            self.run = self.pipelines.build(self.pipeline, self.params)  # trackers start fresh per unit
        rows = self._video(unit, out_dir) if kind == "video" else self._stills(unit, out_dir)
        journal(out_dir.parent, unit, self.pid, "done")
        return rows

    def _row(self, unit: dict[str, Any], index: int, timestamp: float, **kw: Any) -> dict[str, Any]:
        return {
            "label": unit["label"],
            "frame_index": int(index),
            "timestamp": float(timestamp),
            "worker": self.pid,
            "peak_rss_mb": _peak_rss_mb(),
            **kw,
        }

    def _video(self, unit: dict[str, Any], out_dir: Path) -> list[dict[str, Any]]:
        src = Path(unit["path"])
        rows: list[dict[str, Any]] = []
        try:
            with open_media(src) as media:
                for frame in media.frames(unit["start"], unit["stop"], unit["step"]):
                    res = self.run.process(frame)
                    images, data = split_outputs(res.outputs, res.specs)
                    names = []
                    for name, img in images.items():
                        write_image(
                            video_frame_png(out_dir, src.stem, frame.index, name),
                            as_rgb(to_uint8(img, res.specs[name].kind)),
                        )
                        names.append(name)
                    rows.append(
                        self._row(
                            unit,
                            frame.index,
                            frame.timestamp,
                            outputs=data,
                            images=names,
                            timings_ms={k: round(v, 3) for k, v in res.timings_ms.items()},
                        )
                    )
        except Exception as exc:  # noqa: BLE001 - the reason goes to the input's record
            done = rows[-1]["frame_index"] + unit["step"] if rows else unit["start"]
            rows.append(self._row(unit, done, 0.0, error=f"{src.name}: {_reason(exc)}"))
        return rows

    def _stills(self, unit: dict[str, Any], out_dir: Path) -> list[dict[str, Any]]:
        from app.workflows.run import _write_image_result

        rows: list[dict[str, Any]] = []
        if unit["kind"] == "folder":
            items = list(zip(range(unit["start"], unit["stop"]), unit["files"]))
        else:
            items = [(0, unit["path"])]
        for index, path in items:
            f = Path(path)
            try:
                if unit["kind"] == "folder":
                    img = read_image(f)
                else:
                    with open_media(f) as media:
                        img = media.read(0)
                res = self.run.process(Frame(img, index, 0.0, str(f)))
                rec = _write_image_result(res, f.stem, out_dir, None)
                rows.append(
                    self._row(
                        unit,
                        index,
                        0.0,
                        file=f.name,
                        outputs=rec["outputs"],
                        images=sorted(rec["images"]),
                        timings_ms=rec["timings_ms"],
                    )
                )
            except Exception as exc:  # noqa: BLE001 - the reason goes to the image's record
                rows.append(self._row(unit, index, 0.0, file=f.name, error=f"{f.name}: {_reason(exc)}"))
        return rows


def _peak_rss_mb() -> float:
    """This process's peak resident memory (Linux reports ru_maxrss in KiB)."""
    import resource

    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)


def _reason(exc: BaseException) -> str:
    from app.media import MediaError

    return str(exc) if isinstance(exc, (MediaError, ValueError, OSError)) else f"{type(exc).__name__}: {exc}"
