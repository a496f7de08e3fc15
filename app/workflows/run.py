"""`seascope run`: a model or pipeline over an image, a folder of images, a zip or a video."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from app.frames import Frame
from app.media import VideoWriter, open_media, read_image, write_image
from app.pipeline.outputs import split_outputs, to_uint8
from app.pipeline.registry import Pipelines
from app.render.compare import as_rgb
from app.render.overlay import burn
from app.store.files import atomic_write_json

IMAGE_EXT = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}


def _progress(total: int, desc: str):
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    # progress on stderr: stdout carries the JSON summary alone
    return Progress(
        TextColumn(desc),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        transient=False,
        console=Console(stderr=True),
    )


def _write_image_result(res, stem: str, out_dir: Path, only: set[str] | None) -> dict[str, Any]:
    images, data = split_outputs(res.outputs, res.specs)
    written = {}
    for name, img in images.items():
        if only is not None and name not in only:
            continue
        p = out_dir / f"{stem}.{name}.png"
        write_image(p, to_uint8(img, res.specs[name].kind))
        written[name] = p.name
    record = {"outputs": data, "images": written, "timings_ms": res.timings_ms}
    atomic_write_json(out_dir / f"{stem}.json", record)
    return record


def run_on_path(
    pipelines: Pipelines,
    pid: str,
    src: Path,
    out_dir: Path,
    params: dict[str, Any],
    *,
    frames: bool = False,
    step: int = 1,
    max_frames: int | None = None,
    only_outputs: set[str] | None = None,
    overlay: bool = False,
) -> dict[str, Any]:
    """Run pipeline `pid` over `src`; `overlay` burns a HUD (frame, time, scores, latency) and any
    boxes into the written videos."""
    out_dir.mkdir(parents=True, exist_ok=True)
    src = Path(src)
    if src.is_dir():
        files = sorted(p for p in src.iterdir() if p.suffix.lower() in IMAGE_EXT and p.is_file())
        if not files:
            raise FileNotFoundError(f"no images in {src}")
        run = pipelines.build(pid, params)
        with _progress(len(files), pid) as bar:
            task = bar.add_task(pid, total=len(files))
            for i, f in enumerate(files):
                res = run.process(Frame(read_image(f), i, 0.0, str(f)))
                _write_image_result(res, f.stem, out_dir, only_outputs)
                bar.advance(task)
        return {"input": str(src), "kind": "folder", "images": len(files), "out_dir": str(out_dir)}

    with open_media(src) as media:
        info = media.info
        # a video runs the network once per frame, like a live stream: no test-time augmentation unless
        # `params` ask for it (Pipelines.build); a still image keeps the card's TTA
        run = pipelines.build(pid, params, live=info.kind != "image")
        if info.kind == "image":
            res = run.process(Frame(media.read(0), 0, 0.0, str(src)))
            rec = _write_image_result(res, src.stem, out_dir, only_outputs)
            return {
                "input": str(src),
                "kind": "image",
                "outputs": sorted(rec["images"]) + sorted(rec["outputs"]),
                "out_dir": str(out_dir),
            }
        stop = len(media) if max_frames is None else min(len(media), max_frames * step)
        n = len(range(0, stop, step))
        writers: dict[str, VideoWriter] = {}
        index: list[dict[str, Any]] = []
        fps = (info.fps or 15.0) / step
        try:
            with _progress(n, pid) as bar:
                task = bar.add_task(pid, total=n)
                for frame in media.frames(0, stop, step):
                    res = run.process(frame)
                    images, data = split_outputs(res.outputs, res.specs)
                    for name, img in images.items():
                        if only_outputs is not None and name not in only_outputs:
                            continue
                        img8 = as_rgb(to_uint8(img, res.specs[name].kind))
                        if overlay:
                            img8 = burn(img8, frame.index, frame.timestamp, data, res.timings_ms)
                        if name not in writers:
                            writers[name] = VideoWriter(out_dir / f"{src.stem}.{name}.mp4", fps=fps).__enter__()
                        writers[name].write(img8)
                        if frames:
                            write_image(out_dir / src.stem / f"{frame.index:06d}" / f"{name}.png", img8)
                    index.append(
                        {
                            "frame_index": frame.index,
                            "timestamp": frame.timestamp,
                            "outputs": data,
                            "timings_ms": {k: round(v, 3) for k, v in res.timings_ms.items()},
                        }
                    )
                    bar.advance(task)
        except BaseException as exc:
            for w in writers.values():
                w.__exit__(type(exc), exc, exc.__traceback__)
            raise
        for w in writers.values():
            w.__exit__(None, None, None)
        summary = {
            "input": str(src),
            "kind": info.kind,
            "fps": info.fps,
            "frames": len(index),
            "step": step,
            "videos": {k: f"{src.stem}.{k}.mp4" for k in writers},
            "out_dir": str(out_dir),
        }
        atomic_write_json(out_dir / f"{src.stem}.json", {**summary, "results": index})
        return summary


def dumps(obj: Any) -> str:
    return json.dumps(obj, indent=2, default=float)
