"""The timeline's data model: lanes of per-frame results (categorical segments, numeric
sparklines, events) built from result records.

Records are `{"frame_index", "timestamp", "outputs": {...}}` (the format of job results and
recording sidecars). `LANE_BUILDERS` turns them into lanes: `scalar_lanes` here, then each
system's builder (registered explicitly from `app.systems.lane_builders`). Drawing and the GUI
panel live in `app.views.timeline`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Segment:
    start: int  # first frame index (inclusive)
    end: int  # last frame index (inclusive)
    label: str


@dataclass
class Lane:
    name: str
    segments: list[Segment] = field(default_factory=list)  # categorical lane
    values: dict[int, float] | None = None  # numeric lane: frame index → value (sparkline)
    is_events: bool = False  # events lane: labelled spans offered in the jump-to list


LaneBuilder = Callable[[Sequence[dict[str, Any]]], list[Lane]]


def runs(labels: Sequence[tuple[int, str | None]]) -> list[Segment]:
    """Run-length segments of consecutive equal labels (None = gap)."""
    segs: list[Segment] = []
    cur: tuple[int, int, str] | None = None
    for idx, lab in labels:
        if lab is not None and cur is not None and lab == cur[2] and idx == cur[1] + 1:
            cur = (cur[0], idx, lab)
            continue
        if cur is not None:
            segs.append(Segment(*cur))
        cur = (idx, idx, lab) if lab is not None else None
    if cur is not None:
        segs.append(Segment(*cur))
    return segs


def scalar_lanes(records: Sequence[dict[str, Any]]) -> list[Lane]:
    """Default builder: numeric outputs → sparklines; short string outputs → categorical lanes."""
    numeric: dict[str, dict[int, float]] = {}
    cats: dict[str, list[tuple[int, str | None]]] = {}
    for r in records:
        i = int(r["frame_index"])
        outs = dict(r.get("outputs", {}))
        if "latency_ms" in r:
            outs["latency_ms"] = r["latency_ms"]
        for k, v in outs.items():
            if isinstance(v, bool):
                cats.setdefault(k, []).append((i, str(v)))
            elif isinstance(v, (int, float)):
                numeric.setdefault(k, {})[i] = float(v)
            elif isinstance(v, str) and len(v) <= 24:
                cats.setdefault(k, []).append((i, v))
    lanes = [Lane(k, values=v) for k, v in numeric.items()]
    lanes += [Lane(k, segments=runs(v)) for k, v in cats.items()]
    return lanes


#: Builders that turn per-frame records into lanes: the scalar lanes, then every system's
#: (listed explicitly by `app.systems.lane_builders`, filled in at the end of this module).
LANE_BUILDERS: list[LaneBuilder] = [scalar_lanes]


def build_lanes(records: Sequence[dict[str, Any]], builders: Sequence[LaneBuilder] | None = None) -> list[Lane]:
    lanes: list[Lane] = []
    for b in builders or LANE_BUILDERS:
        lanes.extend(b(records))
    return lanes


def events(lanes: Sequence[Lane]) -> list[tuple[str, int]]:
    """Jump targets: (text, frame) for every segment of an events lane (or of any categorical lane
    when no lane is marked as events)."""
    chosen = [ln for ln in lanes if ln.is_events] or [ln for ln in lanes if ln.segments]
    out = []
    for ln in chosen:
        for s in ln.segments:
            out.append((f"{s.start:>5} · {ln.name}: {s.label}", s.start))
    return sorted(out, key=lambda e: e[1])[:200]


def _register_system_lanes() -> None:
    from app.systems import lane_builders

    LANE_BUILDERS.extend(lane_builders())


_register_system_lanes()
