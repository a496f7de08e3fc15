"""Decoding entry points shared by the CLI, REST and the bench (thin wrappers over `fsm`).

Token sequences (CLI `--tokens FILE.json`, `POST /v1/gestures/decode`) may be written as
- a list of pairs `[["0", "0"], ["5", "5"], …]`, or
- a list of frames `[{"left": "0", "right": "0"}, …]` — values may be token strings, numbers
  0–5, `{"token": …}` objects (the recognizer's output) or null — optionally with
  `"repeat": k` (the frame held k times) and `"t"` (seconds), or
- an object `{"frames": [...], "fps": 15}` (the output of `seascope gestures decode` is accepted).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from app.systems.gestures.fsm import GestureDecoder, normalize_token
from app.systems.gestures.instructions import load_instruction_set

MAX_FRAMES = 1_000_000


class TokenInputError(ValueError):
    pass


def parse_token_frames(data: Any) -> tuple[list[tuple[str | None, str | None]], list[float] | None]:
    """Pairs (and timestamps when every frame has one, or `fps` is given) from a token document."""
    fps = None
    if isinstance(data, dict):
        fps = data.get("fps")
        data = data.get("frames")
    if not isinstance(data, list):
        raise TokenInputError("token input must be a list of frames or {'frames': [...]}")
    pairs: list[tuple[str | None, str | None]] = []
    times: list[float | None] = []
    for i, item in enumerate(data):
        repeat = 1
        t = None
        try:
            if isinstance(item, (list, tuple)):
                if len(item) != 2:
                    raise ValueError(f"a pair has 2 tokens, got {len(item)}")
                left, right = normalize_token(item[0]), normalize_token(item[1])
            elif isinstance(item, dict):
                left, right = normalize_token(item.get("left")), normalize_token(item.get("right"))
                repeat = int(item.get("repeat", 1))
                t = item.get("t", item.get("timestamp"))
                if repeat < 1:
                    raise ValueError("repeat must be >= 1")
            else:
                raise ValueError(f"expected a pair or an object, got {type(item).__name__}")
        except (ValueError, TypeError) as exc:
            raise TokenInputError(f"frame {i}: {exc}") from None
        if len(pairs) + repeat > MAX_FRAMES:
            raise TokenInputError(f"more than {MAX_FRAMES} frames")
        pairs.extend([(left, right)] * repeat)
        times.extend([None if t is None else float(t)] * repeat)
    if fps:
        return pairs, [i / float(fps) for i in range(len(pairs))]
    if times and all(t is not None for t in times):
        return pairs, [float(t) for t in times]  # type: ignore[arg-type]
    return pairs, None


def make_decoder(
    consecutive: int | None = None, instructions: str | Path | None = None, menu: bool = True
) -> GestureDecoder:
    return GestureDecoder(consecutive, load_instruction_set(instructions), menu=menu)


def decode_pairs(
    pairs, timestamps=None, consecutive: int | None = None, instructions: str | Path | None = None, menu: bool = True
) -> dict[str, Any]:
    """`{"consecutive", "frames": n, "instructions": [...]}` for a pair sequence."""
    dec = make_decoder(consecutive, instructions, menu)
    dec.feed(pairs, timestamps)
    return {"consecutive": dec.consecutive, "frames": len(pairs), "instructions": dec.instructions}


def recognize_frames(
    path: Path,
    backend: str = "robochatgest",
    params: dict[str, Any] | None = None,
    step: int = 1,
    max_frames: int | None = None,
) -> Iterator[tuple[Any, dict[str, Any]]]:
    """(Frame, tokens output) per frame of a video / image folder (name order) / image."""
    from app.media import open_media
    from app.systems.gestures.models import models

    entries = {c.id: (c, load) for c, load in models()}
    if backend not in entries:
        raise ValueError(f"unknown gesture backend {backend!r}; backends: {sorted(entries)}")
    model = entries[backend][1]()
    with open_media(Path(path)) as src:
        stop = len(src) if max_frames is None else min(len(src), max_frames * step)
        for frame in src.frames(0, stop, step):
            yield frame, model.predict(frame.image, **(params or {}))["tokens"]
