"""Zoom-in on a region of interest: pick the super-resolution model and scale from the RoI size.

The dissertation runs 2×–8× SR (SRDRM) or SESR (Deep SESR) on an operator-chosen RoI
(Ch. 8, SRDRM zoom-in figure; Ch. 6 'Operational Feasibility & Design Choices') but gives no
rule for the scale; SeaScope's rule: the smallest available scale that brings the RoI's longer side
to at least `target` pixels (default 256, the size of the pinned zoom panel), else the largest.
Learned models are preferred over bicubic at the same scale: SRDRM-GAN, then SRDRM, then Deep SESR —
the shipped SRDRM-GANs measure above the SRDRMs at 2× and 4× on USR-248 and both beat bicubic, while the
shipped Deep SESRs (which also re-colour) are below bicubic in PSNR on UFO-120 (see their cards); Deep SESR
is what a 3× zoom gets, or pick it explicitly in the zoom panel for SESR.
"""

from __future__ import annotations

from collections.abc import Iterable

PREFERENCE = ("srdrm-gan-{s}x", "srdrm-{s}x", "deep-sesr-{s}x", "bicubic-{s}x")


def choose_scale(width: int, height: int, available: Iterable[int], target: int = 256) -> int:
    """Smallest scale s in `available` with s·max(width, height) ≥ target; the largest if none."""
    scales = sorted(set(int(s) for s in available))
    if not scales:
        raise ValueError("no super-resolution scales available")
    longer = max(1, max(width, height))
    for s in scales:
        if s * longer >= target:
            return s
    return scales[-1]


def zoom_models(registered: Iterable[str]) -> dict[int, str]:
    """Best registered model per scale, following `PREFERENCE`."""
    ids = set(registered)
    best: dict[int, str] = {}
    for s in (2, 3, 4, 8):
        for pattern in PREFERENCE:
            mid = pattern.format(s=s)
            if mid in ids:
                best[s] = mid
                break
    return best


def pick_zoom_model(registered: Iterable[str], width: int, height: int, target: int = 256) -> tuple[str, int]:
    """(model id, scale) for zooming into a `width × height` RoI."""
    best = zoom_models(registered)
    s = choose_scale(width, height, best, target)
    return best[s], s
