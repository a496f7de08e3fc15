"""The player's source and transport rules, GUI-free (tested): the source dropdown's options
(● live streams first, then recorded media), their hover hints, which stream / media an option
selects, the frame a step button goes to, and where 'Cancel model preparation' goes back to."""

from __future__ import annotations

from app.pipeline.player_loop import NONE
from app.render.hud import short_source

LIVE = "● live"
STEPS = ("First", "Prev", "Next", "Last")


def source_options(streams, media) -> list[str]:
    """Dropdown options: `● live · <id> · <url>` per stream, `<id> · <file>` per media item."""
    live = [f"{LIVE} · {s.id} · {short_source(s.url)}" for s in streams.list()]
    recorded = [f"{m.id} · {short_source(m.filename)}" for m in media.list()]
    return live + recorded or [NONE]


def source_hint(option: str, streams, media) -> str:
    """The full name of a source option (its label may be shortened)."""
    if option.startswith(LIVE):
        sid = option.split(" · ")[1]
        s = streams.get(sid)
        return f"live stream {sid}: {s.url}" if s is not None else option
    m = media.get(option.split(" · ")[0]) if option != NONE else None
    return (
        f"{m.filename} ({m.id}, {m.kind}, {m.frame_count} frames)"
        if m is not None
        else "recorded media, or a live stream (● live)"
    )


def parse_source(option: str) -> tuple[str | None, str | None]:
    """`(live stream id, media id)` an option selects (at most one of them)."""
    if option.startswith(LIVE):
        return option.split(" · ")[1], None
    return None, (None if option == NONE else option.split(" · ")[0])


def step_index(step: str, index: int, count: int) -> int:
    """The frame a step button (`STEPS`) goes to, clipped to the media."""
    target = {"First": 0, "Prev": index - 1, "Next": index + 1, "Last": count - 1}[step]
    return int(min(max(target, 0), max(0, count - 1)))


def cancel_target(previous: str, current: str, options) -> str:
    """Where cancelling a model preparation goes: the previous pipeline, else none."""
    return previous if previous != current and previous in options else NONE
