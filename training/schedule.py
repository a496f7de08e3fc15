"""Wall-clock budgets and learning-rate schedules shared by the training loops."""

from __future__ import annotations

import math


def run_fraction(step: int, steps: int, elapsed_s: float, max_minutes: float) -> float | None:
    """How far a run is, in [0, 1): the larger of step/steps and the share of the time budget used
    (`max_minutes` ≤ 0: no budget). None once the budget is spent (the caller checkpoints and stops)."""
    frac = step / max(1, steps)
    if max_minutes > 0:
        if elapsed_s > 60.0 * max_minutes:
            return None
        frac = max(frac, elapsed_s / (60.0 * max_minutes))
    return frac


def half_cosine(lr: float, frac: float, floor: float = 0.1) -> float:
    """`lr` for the first half of the run, then cosine decay to `floor`·lr."""
    if frac < 0.5:
        return lr
    return lr * (floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * (frac - 0.5) / 0.5)))


def cosine(lr: float, frac: float, floor: float = 0.01) -> float:
    """Cosine decay from `lr` to `floor`·lr over the whole run."""
    return lr * (floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * min(1.0, frac))))


def warmup_factor(session_step: int, warmup: int) -> float:
    """Linear warm-up multiplier over the first `warmup` steps of a session (1 when `warmup` ≤ 0);
    `session_step` counts from 0 at the session's first step."""
    return min(1.0, (session_step + 1) / warmup) if warmup > 0 else 1.0


def set_lr(optimizers, lr: float) -> None:
    """Set `lr` on every parameter group of every optimizer (None entries skipped)."""
    for o in optimizers:
        if o is not None:
            for group in o.param_groups:
                group["lr"] = lr
