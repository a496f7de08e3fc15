"""The player's head-up text and state banners (pure; tested): source labels that fit the
dropdown, a state banner on the frame, the stage table (inference only; a model's one-time
preparation on its own row), the frame / preparing / live status lines, and the per-class shares
of a mask output (for its legend)."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.render.compare import label


def short_source(text: str, limit: int = 40) -> str:
    """A source label that fits the dropdown: the start (scheme, host) and the whole last path part
    around an ellipsis, instead of a cut mid-path; the full name is the dropdown's hover hint."""
    if len(text) <= limit:
        return text
    head, _, tail = text.rpartition("/")
    tail = tail or text[-limit // 2 :]
    keep = max(8, limit - len(tail) - 1)
    return (head[:keep] + "…/" + tail) if head else text[: limit - 1] + "…"


def banner(image: np.ndarray, text: str) -> np.ndarray:
    """`text` on a dark band across the middle of a copy of `image` (a state the pilot must see)."""
    h, w = image.shape[:2]
    scale = max(0.5, w / 1100)
    band = int(36 * scale / 0.5)
    out = image.copy()
    y0 = h // 2 - band // 2
    out[y0 : y0 + band] = (out[y0 : y0 + band] * 0.3).astype(np.uint8)
    return label(out, text, org=(12, y0 + int(band * 0.65)), scale=scale)


def timing_table(
    timings: dict, uiqm: dict, decode_ms: float, scalars: dict, prep: dict[str, float], first_use: list[str]
) -> str:
    """The stage table (pure; tested): frame decode, one row per stage (inference time only: a frame
    whose run also prepared a model says so instead of a number), UIQM of original / processed,
    the pipeline's own scalars, and each model's one-time preparation on its own row."""
    rows = [f"| frame decode | {decode_ms:.1f} ms |"]
    if first_use:
        rows += [f"| {k} | _first run, includes preparing {', '.join(first_use)}_ |" for k in timings]
    else:
        rows += [f"| {k} | {v:.1f} ms |" for k, v in timings.items()]
    if "original" in uiqm:
        rows += [f"| UIQM original | {uiqm['original']:.3f} |"]
    if "processed" in uiqm:
        rows += [f"| UIQM processed | {uiqm['processed']:.3f} |"]
    rows += [f"| {k} | {v:.4g} |" for k, v in scalars.items()]
    rows += [f"| prepare {m} (backend selection, once) | {sec:.{2 if sec < 1 else 1}f} s |" for m, sec in prep.items()]
    return "| stage | value |\n|---|---|\n" + "\n".join(rows)


def frame_status(
    index: int, count: int, timestamp: float, width: int, height: int, source_fps: float, shown_fps: float | None
) -> str:
    """The status line of a played frame (`shown_fps` only while playing: a rate means nothing paused)."""
    status = f"**Frame** {index + 1}/{count} · t = {timestamp:.2f} s · {width}×{height} · source {source_fps:.2f} fps"
    return status + (f" · shown **{shown_fps:.1f} fps**" if shown_fps is not None else "")


def preparing_status(
    models: list[str], elapsed: float | None = None, index: int | None = None, count: int | None = None
) -> str:
    """'Preparing model' while a model's first use selects its backend (`elapsed` None: just chosen)."""
    head = f"⏳ **Preparing model** `{'`, `'.join(models)}` (measuring backends…) · "
    if elapsed is None:
        return head + "**0.0 s**"
    return head + (
        f"**{elapsed:.1f} s** · frame {(index or 0) + 1}/{count} · first use of this model on "
        "this machine; later uses start at once"
    )


def preparing_banner(models: list[str], elapsed: float) -> str:
    """The same state written on the frame itself (the panel may be collapsed)."""
    return f"preparing model {', '.join(models)} (measuring backends…) {elapsed:.1f} s"


def class_shares(outputs: dict[str, Any] | None) -> dict[str, float]:
    """`{code: share}` of a mask output's `classes` list (what the mask legend shows); {} without one."""
    if outputs is None or not isinstance(outputs.get("classes"), list):
        return {}
    return {str(c.get("code")): float(c.get("share", 0.0)) for c in outputs["classes"] if isinstance(c, dict)}


def live_status(s: dict[str, Any], recording_frames: int | None = None) -> str:
    """A live stream's status line (`s` = `stream.status()`), with the recording when one runs."""
    return (
        f"**{s['state']}** · {s['kind']} · in {s['fps_in']:.1f} fps · processed "
        f"**{s['fps']:.1f} fps** · dropped {s['frames_dropped']}"
        + (f" · ⏺ recording {recording_frames} frames" if recording_frames is not None else "")
    )


def live_table(latency: dict[str, Any], timings: dict[str, float], data: dict[str, Any]) -> str:
    """A live stream's stage table: capture→processed latency, per-stage times, numeric outputs."""
    rows = [f"| capture→processed p50/p95/p99 | {latency['p50']} / {latency['p95']} / {latency['p99']} ms |"]
    rows += [f"| {k} | {v:.1f} ms |" for k, v in timings.items()]
    rows += [f"| {k} | {v:.4g} |" for k, v in data.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return "| stage | value |\n|---|---|\n" + "\n".join(rows)


def live_info(s: dict[str, Any]) -> str:
    """A live stream's URL, reconnects and last error."""
    return f"`{s['url']}` · reconnects {s['reconnects']}" + (
        f" · last error: {s['last_error']}" if s["last_error"] else ""
    )
