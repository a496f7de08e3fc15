"""`seascope bench gestures --json`: recognition ms/frame per backend and decoder ms/frame.

Recognition runs on the real-dev gesture frames (`../shared/data/real-dev/gestures`) when they are
there, else on `--images DIR`; the decoder on a seeded random pair sequence (`--decoder-frames`).
"""

from __future__ import annotations

import json
import random
import statistics
import time
from pathlib import Path
from typing import Any, Optional

import typer

SHARED_GESTURES = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real-dev" / "gestures"


def bench_decoder(frames: int = 100_000, seed: int = 0, consecutive: int = 10) -> dict[str, Any]:
    from app.systems.gestures.fsm import GestureDecoder
    from app.systems.gestures.tokens import TOKENS

    rng = random.Random(seed)
    toks = list(TOKENS) + [None]
    pairs: list[tuple[str | None, str | None]] = []
    while len(pairs) < frames:
        pairs.extend([(rng.choice(toks), rng.choice(toks))] * rng.randint(1, 2 * consecutive))
    pairs = pairs[:frames]
    dec = GestureDecoder(consecutive)
    t0 = time.perf_counter()
    for i, (left, r) in enumerate(pairs):
        dec.step(left, r, i)
    ms = (time.perf_counter() - t0) * 1000.0
    return {
        "frames": frames,
        "consecutive": consecutive,
        "ms_per_frame": round(ms / frames, 5),
        "instructions": len(dec.instructions),
    }


def bench_recognition(images: list[Path], backend: str, repeats: int = 1) -> dict[str, Any]:
    from app.media import read_image
    from app.systems.gestures.models import models

    load = {c.id: ld for c, ld in models()}[backend]
    model = load()
    imgs = [read_image(p) for p in images]
    model.predict(imgs[0])  # warm-up (graph initialisation)
    times = []
    for _ in range(repeats):
        for im in imgs:
            t0 = time.perf_counter()
            model.predict(im)
            times.append((time.perf_counter() - t0) * 1000.0)
    h, w = imgs[0].shape[:2]
    return {
        "backend": backend,
        "images": len(imgs),
        "size": f"{w}x{h}",
        "ms_per_frame_median": round(statistics.median(times), 2),
        "ms_per_frame_mean": round(statistics.fmean(times), 2),
    }


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("gestures")
    def gestures(
        json_out: bool = typer.Option(False, "--json", help="print JSON"),
        images: Optional[Path] = typer.Option(None, help="folder of frames (default: real-dev gestures)"),
        repeats: int = typer.Option(1, min=1),
        decoder_frames: int = typer.Option(100_000, min=100),
        backends: str = typer.Option("robochatgest,robochatgest-classical", help="comma-separated"),
    ) -> None:
        """Recognition ms/frame (each backend) and decoder ms/frame."""
        from app.systems.gestures.landmarks import MediapipeMissing

        res: dict[str, Any] = {"decoder": bench_decoder(decoder_frames), "recognition": []}
        folder = images or SHARED_GESTURES
        files = (
            sorted(p for p in folder.rglob("*") if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
            if folder.is_dir()
            else []
        )
        if not files:
            res["recognition_skipped"] = f"no images under {folder}"
        for b in [s.strip() for s in backends.split(",") if s.strip()]:
            if not files:
                break
            try:
                res["recognition"].append(bench_recognition(files, b, repeats))
            except MediapipeMissing as exc:
                res["recognition"].append({"backend": b, "skipped": str(exc)})
        if json_out:
            typer.echo(json.dumps(res, indent=2))
            return
        d = res["decoder"]
        typer.echo(f"decoder: {d['ms_per_frame']} ms/frame over {d['frames']} frames (N={d['consecutive']})")
        for r in res["recognition"]:
            typer.echo(
                f"{r['backend']}: "
                + (
                    r.get("skipped")
                    or f"{r['ms_per_frame_median']} ms/frame median ({r['images']} images, {r['size']})"
                )
            )
