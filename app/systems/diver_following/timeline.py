"""Timeline lanes of the diver-following outputs (registered by `app.systems.lane_builders`).

From per-frame records (`{"frame_index", "outputs": {...}}`): a `servo` events lane (spans of
`uncertain` / `lost` states, the moments worth jumping to; `tracking` spans drawn too), a
`servo cmd` lane labelling the dominant command per frame (e.g. `yaw+`, `surge+`, `search`),
and an `MDPM` lane with the frames where flipper motion was detected.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def _dominant(o: dict[str, Any]) -> str | None:
    if o.get("state") == "lost":
        return "search"
    vals = {k: float(o.get(k) or 0.0) for k in ("yaw", "pitch", "surge")}
    k = max(vals, key=lambda n: abs(vals[n]))
    if abs(vals[k]) < 0.05:
        return "hold"
    return f"{k}{'+' if vals[k] > 0 else '-'}"


def follow_lanes(records: Sequence[dict[str, Any]]) -> list:
    from app.pipeline.lanes import Lane, runs

    outs = [(int(r.get("frame_index", r.get("index", i))), r.get("outputs", {}) or {}) for i, r in enumerate(records)]
    lanes = []
    if any("yaw" in o and "state" in o for _, o in outs):
        lanes.append(
            Lane(
                "servo",
                runs([(i, o.get("state") if o.get("state") != "idle" else None) for i, o in outs]),
                is_events=True,
            )
        )
        lanes.append(Lane("servo cmd", runs([(i, _dominant(o) if "yaw" in o else None) for i, o in outs])))
    if any("spectrum" in o for _, o in outs):
        lanes.append(Lane("MDPM", runs([(i, "flippers" if o.get("detected") else None) for i, o in outs])))
    return lanes
