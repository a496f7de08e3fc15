"""Batch inputs: arguments → files/folders (globs, manifests) → probed inputs → work units.

A manifest is a `.csv` file with a `path` column (or paths in its first column) or a JSON-lines
file (`.jsonl` / `.ndjson`) with one `{"path": ...}` object (or a bare string) per line. Relative
paths in a manifest are relative to the manifest's folder. Every input gets a stable `label`
(its file or folder name, plus a short hash when two inputs share a name): its results go to
`OUT/<label>/`, laid out exactly as `seascope run INPUT OUT/<label>/` lays them out.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.media import MediaError, open_media

IMAGE_EXT = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}
MANIFEST_EXT = {".csv", ".jsonl", ".ndjson"}
GLOB_CHARS = set("*?[")


class InputError(ValueError):
    """An argument that names no usable input (CLI exit code 2)."""


@dataclass
class BatchInput:
    """One input of a batch: a video, a still image or a folder of images."""

    path: Path
    label: str
    kind: str = ""  # "video" | "image" | "folder"
    frames: list[int] = field(default_factory=list)  # planned frame indices (videos: every `step`-th)
    files: list[str] = field(default_factory=list)  # folder: the image files, sorted as `seascope run` sorts
    fps: float = 0.0
    error: str | None = None

    @property
    def total(self) -> int:
        return len(self.frames)


def read_manifest(path: Path) -> list[Path]:
    """Paths listed in a CSV (`path` column or first column) or JSON-lines manifest."""
    base = path.parent
    out: list[str] = []
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() == ".csv":
        rows = list(csv.reader(text.splitlines()))
        if not rows:
            return []
        header = [c.strip().lower() for c in rows[0]]
        col = header.index("path") if "path" in header else 0
        body = rows[1:] if "path" in header else rows
        out = [r[col].strip() for r in body if len(r) > col and r[col].strip()]
    else:
        for n, line in enumerate(text.splitlines(), 1):
            line = line.strip()
            if not line:
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                raise InputError(f"{path.name} line {n}: not JSON ({exc.msg})") from exc
            p = obj.get("path") if isinstance(obj, dict) else obj
            if not isinstance(p, str):
                raise InputError(f'{path.name} line {n}: expected {{"path": ...}} or a string')
            out.append(p)
    return [Path(p) if Path(p).is_absolute() else base / p for p in out]


def expand(args: list[str]) -> list[Path]:
    """Arguments → existing paths, in order, without duplicates (globs and manifests expanded)."""
    seen: set[Path] = set()
    paths: list[Path] = []

    def add(p: Path) -> None:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            paths.append(p)

    for arg in args:
        p = Path(arg)
        if any(c in GLOB_CHARS for c in arg) and not p.exists():
            hits = sorted(glob.glob(arg, recursive=True))
            if not hits:
                raise InputError(f"pattern {arg!r} matches no file")
            for h in hits:
                add(Path(h))
        elif not p.exists():
            raise InputError(f"input {arg} does not exist")
        elif p.is_file() and p.suffix.lower() in MANIFEST_EXT:
            for q in read_manifest(p):
                if not q.exists():
                    raise InputError(f"{p.name}: listed input {q} does not exist")
                add(q)
        else:
            add(p)
    if not paths:
        raise InputError("no inputs")
    return paths


def assign_labels(paths: list[Path], previous: dict[str, str] | None = None) -> list[BatchInput]:
    """A stable output-folder name per input; `previous` (label → resolved path) keeps earlier runs' labels."""
    previous = previous or {}
    by_path = {v: k for k, v in previous.items()}
    stems = [p.stem if p.is_file() else p.name for p in paths]
    taken = set(previous)
    out: list[BatchInput] = []
    for p, stem in zip(paths, stems):
        key = str(p.resolve())
        label = by_path.get(key)
        if label is None:
            label = stem or "input"
            if label in taken or stems.count(stem) > 1:
                label = f"{stem}-{hashlib.sha1(key.encode()).hexdigest()[:6]}"
        taken.add(label)
        out.append(BatchInput(path=p, label=label))
    return out


def probe(inp: BatchInput, step: int = 1) -> BatchInput:
    """Fill in kind, planned frames and fps; a bad file gets `error` (the reason) instead of raising."""
    p = inp.path
    try:
        if p.is_dir():
            files = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_EXT and q.is_file())
            if not files:
                raise MediaError(f"{p.name}: no images in the folder")
            inp.kind, inp.files, inp.frames = "folder", [str(f) for f in files], list(range(len(files)))
            return inp
        with open_media(p) as media:
            if media.info.kind == "image":
                inp.kind, inp.frames = "image", [0]
            else:
                inp.kind, inp.fps = "video", float(media.info.fps or 15.0)
                inp.frames = list(range(0, len(media), step))
    except (MediaError, OSError, ValueError) as exc:
        inp.error = str(exc)
    return inp


def units_for(inp: BatchInput, todo: list[int], out_dir: Path, chunk: int, step: int) -> list[dict[str, Any]]:
    """Work units over the frames still `todo`: runs of consecutive planned frames, at most `chunk` each."""
    units: list[dict[str, Any]] = []
    run: list[int] = []
    gap = step if inp.kind == "video" else 1

    def flush() -> None:
        if not run:
            return
        u: dict[str, Any] = {
            "label": inp.label,
            "kind": inp.kind,
            "path": str(inp.path),
            "out_dir": str(out_dir / inp.label),
            "start": run[0],
            "stop": run[-1] + 1,
            "step": gap,
        }
        if inp.kind == "folder":
            u["files"] = [inp.files[i] for i in run]
        units.append(u)
        run.clear()

    for i in todo:
        if run and (i != run[-1] + gap or len(run) >= chunk):
            flush()
        run.append(i)
    flush()
    return units
