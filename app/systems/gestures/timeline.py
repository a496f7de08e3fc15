"""Gesture-token timeline lanes (pure): per-frame results → labelled segments for drawing.

`timeline_lanes(per_frame_results)` accepts, per frame, any of
- a pipeline `FrameResult` (`.index`, `.outputs` with `tokens` / `fsm_state` / `instruction`),
- a stored job result `{"frame_index" | "index", "timestamp", "outputs": {...}}`,
- a `seascope gestures decode` frame `{"index", "left", "right"}` (tokens or `{"token"}` objects),
and returns
`{"left": [...], "right": [...], "fsm": [...], "instructions": [...]}` where each lane is a list of
`{"start": f0, "end": f1, "label": str}` (inclusive frame indices; `start_s` / `end_s` too when
timestamps are known). Frames without a hand / token leave gaps. Instruction spans also carry the
`instruction` dict (click a span → seek to `start`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def _frame_view(item: Any, i: int) -> tuple[int, float | None, dict[str, Any]]:
    if hasattr(item, "outputs") and hasattr(item, "index"):
        return int(item.index), getattr(item, "timestamp", None), dict(item.outputs)
    if not isinstance(item, dict):
        raise ValueError(f"frame {i}: expected a FrameResult or a dict, got {type(item).__name__}")
    idx: Any = item.get("frame_index", item.get("index", i))
    ts = item.get("timestamp", item.get("t"))
    outs = item.get("outputs")
    if not isinstance(outs, dict):
        outs = item
    return int(idx), None if ts is None else float(ts), outs


def _tok(value: Any) -> str | None:
    if isinstance(value, dict):
        value = value.get("token")
    return None if value is None else str(value)


def _segments(points: list[tuple[int, float | None, str | None]]) -> list[dict[str, Any]]:
    segs: list[dict[str, Any]] = []
    for idx, ts, label in points:
        last = segs[-1] if segs else None
        if label is not None and last is not None and last["label"] == label and last["_next"] == idx:
            last["end"], last["_next"] = idx, idx + 1
            if ts is not None:
                last["end_s"] = ts
            continue
        if label is None:
            continue
        seg = {"start": idx, "end": idx, "label": label, "_next": idx + 1}
        if ts is not None:
            seg["start_s"] = seg["end_s"] = ts
        segs.append(seg)
    for s in segs:
        s.pop("_next")
    return segs


def timeline_lanes(per_frame_results: list[Any]) -> dict[str, list[dict[str, Any]]]:
    """Per-hand token segments, the FSM-state lane and instruction spans (see module docstring)."""
    left, right, fsm = [], [], []
    spans: list[dict[str, Any]] = []
    seen: set[tuple[Any, Any]] = set()
    frames = [_frame_view(item, i) for i, item in enumerate(per_frame_results)]
    frames.sort(key=lambda f: f[0])
    for idx, ts, outs in frames:
        toks: dict[str, Any] = outs["tokens"] if isinstance(outs.get("tokens"), dict) else outs
        left.append((idx, ts, _tok(toks.get("left"))))
        right.append((idx, ts, _tok(toks.get("right"))))
        st = outs.get("fsm_state")
        fsm.append((idx, ts, st.get("state") if isinstance(st, dict) else None))
        instr = outs.get("instruction")
        if isinstance(instr, dict) and (instr.get("end_frame"), instr.get("text")) not in seen:
            seen.add((instr.get("end_frame"), instr.get("text")))
            span = {
                "start": instr.get("start_frame", idx),
                "end": instr.get("end_frame", idx),
                "label": instr.get("text", ""),
                "instruction": instr,
            }
            if instr.get("start_s") is not None:
                span["start_s"], span["end_s"] = instr["start_s"], instr.get("end_s")
            spans.append(span)
    return {"left": _segments(left), "right": _segments(right), "fsm": _segments(fsm), "instructions": spans}


def gesture_lanes(records: Sequence[dict[str, Any]]) -> list:
    """RoboChatGest lanes: left/right hand tokens, FSM state, decoded instructions as events."""
    if not any("fsm_state" in r.get("outputs", {}) or "tokens" in r.get("outputs", {}) for r in records):
        return []
    from app.pipeline.lanes import Lane, Segment

    lanes = timeline_lanes(list(records))

    def segs(items):
        return [Segment(int(d["start"]), int(d["end"]), str(d["label"])) for d in items if d.get("label")]

    return [
        Lane("left hand", segs(lanes["left"])),
        Lane("right hand", segs(lanes["right"])),
        Lane("FSM", segs(lanes["fsm"])),
        Lane("instructions", segs(lanes["instructions"]), is_events=True),
    ]
