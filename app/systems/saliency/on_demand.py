"""The on-demand-enhance gate (Ch. 8 'How to Enable On-demand Image Enhancement?'), GUI-free:
the hysteresis on a quality score and the thresholds per quality model.

One copy for the `on-demand-enhance` stage's rule and the dashboard's 'enhance only when needed'
switch (`app.pipeline.attention.AttentionEngine.gate`): enhance when the score falls below `low`,
stop when it rises above `high`, otherwise keep the previous state.
"""

from __future__ import annotations

#: the UIQM band of the gate when no learned quality model is installed (UIQM's own scale)
UIQM_LOW, UIQM_HIGH = 2.0, 2.4
#: the dissertation's E-Light band (Ch. 8 reports thresholds of 0.40–0.55) when the card has no measured one
ELIGHT_LOW, ELIGHT_HIGH = 0.45, 0.55
#: half-width of the band around a card's measured operating threshold
BAND_HALF = 0.05
#: (threshold, hysteresis half-band): E-Light the dissertation's 0.45–0.55 unless its card carries a
#: measured operating threshold (then ± 0.05, as on-demand-enhance does); UIQM the stage's defaults
QUALITY_DEFAULTS: dict[str, tuple[float, float]] = {
    "e-light": ((ELIGHT_LOW + ELIGHT_HIGH) / 2, (ELIGHT_HIGH - ELIGHT_LOW) / 2),
    "uiqm": ((UIQM_LOW + UIQM_HIGH) / 2, (UIQM_HIGH - UIQM_LOW) / 2),
}


def card_threshold(registry, model_id: str) -> float | None:
    """The operating threshold measured for a quality model (its card's `operating_threshold`)."""
    try:
        ot = registry.card(model_id).operating_threshold
        t = ot.youden_j if ot is not None else None
    except (KeyError, AttributeError):  # unknown id / a registry double without cards
        return None
    return None if t is None else float(t)


def hysteresis(on: bool, q: float, low: float, high: float) -> bool:
    """The on-demand-enhance gate (guided.OnDemandEnhance): switch on below `low`, off above `high`,
    otherwise keep the previous state."""
    if q < low:
        return True
    if q > high:
        return False
    return on


def quality_band(model_id: str, threshold: float | None, registry=None) -> tuple[float, float, float]:
    """`(threshold, low, high)` for a quality model; `threshold=None` uses the card's measured
    operating threshold (when `registry` is given and the card has one), else the defaults."""
    centre, half = QUALITY_DEFAULTS.get(model_id, QUALITY_DEFAULTS["e-light"])
    if threshold is None and registry is not None and model_id != "uiqm":
        centre = card_threshold(registry, model_id) or centre
    t = centre if threshold is None else float(threshold)
    return t, t - half, t + half
