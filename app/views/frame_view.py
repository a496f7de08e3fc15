"""What the player's frame and stage table show for one processed frame (pure functions, tested):
the processed side per output kind with every result drawn through `app.render.overlay`, the stage
table (inference only; a model's one-time preparation on its own row), state banners on the frame
and source labels that fit the dropdown."""

from __future__ import annotations

import numpy as np

from app.render.compare import label
from app.render.processed import processed_view  # noqa: F401 - re-exported: the player's processed side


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
