"""Left/right pairing: which detected hand fills the `left` and which the `right` slot of a pair.

Conventions (`convention`):
- `"image"` (default; the published implementation): the left-most hand in the image is `left`.
- `"diver"`: mirrored — a diver facing the camera shows the *right* hand on the image left, so the
  right-most hand in the image is the diver's `left`.
- `"handedness"`: the person's own hands from MediaPipe's handedness label. MediaPipe assumes a
  mirrored (selfie) image, so with an ordinary camera a person's left hand is labelled "Right";
  that hand goes to `left`. Falls back to `"diver"` when both hands get the same label.

One hand (`single`): `"position"` puts it in the slot of the image half it is in (mirrored for
`"diver"`), `"drop"` leaves both slots empty. More than two hands: the two most confident are used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

CONVENTIONS = ("image", "diver", "handedness")
SINGLE = ("position", "drop")


@dataclass
class HandToken:
    """A detected hand reduced to what pairing and the decoder need."""

    token: str | None
    confidence: float
    x: float  # centre x in pixels
    handedness: str = "?"
    score: float = 1.0  # detection score
    extra: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        out = {
            "token": self.token,
            "confidence": round(float(self.confidence), 4),
            "x": round(float(self.x), 1),
            "handedness": self.handedness,
            "score": round(float(self.score), 4),
        }
        if self.extra:
            out.update(self.extra)
        return out


def check_pairing(convention: str, single: str) -> None:
    if convention not in CONVENTIONS:
        raise ValueError(f"pairing convention must be one of {CONVENTIONS}, got {convention!r}")
    if single not in SINGLE:
        raise ValueError(f"single-hand rule must be one of {SINGLE}, got {single!r}")


def pair_hands(
    hands: Sequence[HandToken], width: float, convention: str = "image", single: str = "position"
) -> tuple[HandToken | None, HandToken | None]:
    """`(left, right)` slots from the hands of one frame (either may be None)."""
    check_pairing(convention, single)
    hs = sorted(hands, key=lambda h: -h.score)[:2]
    mirrored = convention == "diver"
    if len(hs) == 0:
        return None, None
    if len(hs) == 1:
        if single == "drop":
            return None, None
        h = hs[0]
        if convention == "handedness" and h.handedness in ("Left", "Right"):
            # MediaPipe labels assume a mirrored (selfie) image: with an ordinary camera a person's
            # left hand is labelled "Right". The slot is the person's own hand.
            on_left = h.handedness == "Right"
            return (h, None) if on_left else (None, h)
        in_left_half = h.x < width / 2.0
        if mirrored:
            in_left_half = not in_left_half
        return (h, None) if in_left_half else (None, h)
    a, b = sorted(hs, key=lambda h: h.x)
    if convention == "handedness":
        la, lb = a.handedness, b.handedness
        if {la, lb} == {"Left", "Right"}:
            # the person's left hand is labelled "Right" (selfie convention, unmirrored camera)
            return (a, b) if la == "Right" else (b, a)
        mirrored = True
    return (b, a) if mirrored else (a, b)
