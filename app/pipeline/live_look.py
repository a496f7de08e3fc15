"""The player's default live look: the enhancer with the best measured quality on the real-dev
EUVP pairs that fits a live frame budget, read from the model cards (nothing here names a model).

Quality is the PSNR the card records for the real-dev EUVP set (Ch. 5's paired metric, measured
with `seascope eval enhance` on the 11 real-dev pairs): the classical baselines carry it as
``metrics["euvp-real-dev-11"]["psnr"]["mean"]`` (`app/systems/enhancement/measured.json`), the
learned ones as ``metrics["ours"]["psnr"]`` with ``metrics["eval_set"]`` naming real-dev EUVP.

Live cost is the card's measured milliseconds per network run (``precision_comparison`` at the
stored precision, the slowest one shipped); at full resolution a tiled enhancer runs once at
network size plus the colour transfer (``full_res=transfer``), so one run is the frame's cost.
Cards without a timing (the classical filters: per-pixel CPU work) are not held back by the
budget. ``LIVE_BUDGET_MS`` is the project's live goal (`app.bench.live.GOALS`: p95 ≤ 120 ms).

Rule: among enhance models that have a pipeline of their own id and a measured real-dev PSNR, the
highest PSNR whose live cost is within the budget (ties: higher SSIM, then id). A faster, lower-
scoring model is chosen only when every better one is over the budget, and `LiveLook.why` says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: per-frame live budget in ms (the live goal of `app.bench.live.GOALS`, p95 capture→processed)
LIVE_BUDGET_MS = 120.0
#: the card metrics key of the classical baselines' real-dev EUVP measurement
CLASSICAL_SET = "euvp-real-dev-11"


@dataclass(frozen=True)
class LiveLook:
    pipeline: str
    model: str
    name: str
    psnr: float
    ssim: float | None
    ms: float | None
    why: str

    def markdown(self) -> str:
        """One line for the player panel: the name, its measured quality and why it was chosen."""
        cost = f"{self.ms:.0f} ms per run" if self.ms is not None else "no card timing (classical filter)"
        ssim = f", SSIM {self.ssim:.3f}" if self.ssim is not None else ""
        return (
            f"Default look: **{self.name}** (`{self.pipeline}`) · real-dev EUVP PSNR **{self.psnr:.2f} dB**{ssim}"
            f" · {cost} · {self.why}"
        )


def _num(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def real_dev_quality(card) -> tuple[float, float | None] | None:
    """(PSNR dB, SSIM) the card records on the real-dev EUVP pairs, or None."""
    m = card.metrics if isinstance(card.metrics, dict) else {}
    c = m.get(CLASSICAL_SET)
    if isinstance(c, dict) and isinstance(c.get("psnr"), dict):
        psnr = _num(c["psnr"].get("mean"))
        ssim = _num(c["ssim"].get("mean")) if isinstance(c.get("ssim"), dict) else None
        return (psnr, ssim) if psnr is not None else None
    ours = m.get("ours")
    if isinstance(ours, dict) and "real-dev euvp" in str(m.get("eval_set", "")).lower():
        psnr = _num(ours.get("psnr"))
        return (psnr, _num(ours.get("ssim"))) if psnr is not None else None
    return None


def live_ms(card) -> float | None:
    """Measured ms per network run at the card's stored precision (None: the card has no timing)."""
    table = getattr(card, "precision_comparison", None)
    if not isinstance(table, dict) or not table:
        return None
    precision = getattr(getattr(card, "weights", None), "precision", None) or "fp32"
    row = table.get(precision)
    if not isinstance(row, dict):  # the stored precision was not timed: the slowest timing counts
        times = [t for r in table.values() if isinstance(r, dict) and (t := _num(r.get("ms_per_frame"))) is not None]
        return max(times) if times else None
    return _num(row.get("ms_per_frame"))


def candidates(registry, pipeline_ids) -> list[tuple[float, float, str, Any, float | None]]:
    """(psnr, ssim, id, card, ms) of every enhance model with its own pipeline and a real-dev PSNR,
    best first."""
    ids = set(pipeline_ids)
    out = []
    for card in registry.cards("enhance"):
        if card.id not in ids or not any(o.kind == "image" for o in card.outputs):
            continue
        q = real_dev_quality(card)
        if q is None:
            continue
        out.append((q[0], q[1] if q[1] is not None else -1.0, card.id, card, live_ms(card)))
    return sorted(out, key=lambda t: (-t[0], -t[1], t[2]))


def choose(registry, pipeline_ids, budget_ms: float = LIVE_BUDGET_MS) -> LiveLook | None:
    """The default live look by the rule of the module docstring; None when no card qualifies."""
    ranked = candidates(registry, pipeline_ids)
    skipped: list[str] = []
    for psnr, ssim, mid, card, ms in ranked:
        if ms is not None and ms > budget_ms:
            skipped.append(f"{mid} {psnr:.2f} dB needs {ms:.0f} ms")
            continue
        why = (
            f"best measured of {len(ranked)} enhancers within the {budget_ms:.0f} ms live budget"
            if not skipped
            else f"best within the {budget_ms:.0f} ms live budget ({'; '.join(skipped)})"
        )
        return LiveLook(
            pipeline=mid, model=mid, name=card.name, psnr=psnr, ssim=ssim if ssim >= 0 else None, ms=ms, why=why
        )
    return None
