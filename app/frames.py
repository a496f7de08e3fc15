"""Value types that flow through SeaScope: frames in, typed outputs out.

Images are always `(H, W, 3) uint8 RGB` numpy arrays inside the app; conversion to BGR happens
only at OpenCV / codec boundaries.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One decoded frame.

    Attributes:
        image: `(H, W, 3) uint8 RGB`.
        index: frame index in its source (0-based).
        timestamp: presentation time in seconds from the start of the source.
        source_id: media id, stream id or file path.
        fps: declared frame rate of the source (0 if unknown / still image).
    """

    image: np.ndarray
    index: int = 0
    timestamp: float = 0.0
    source_id: str = ""
    fps: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_rgb(self.image, "Frame.image")

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def height(self) -> int:
        return int(self.image.shape[0])


def check_rgb(image: np.ndarray, what: str = "image") -> np.ndarray:
    """Validate an `(H, W, 3) uint8` image and return it; raise ValueError naming expected vs actual."""
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{what}: expected numpy array, got {type(image).__name__}")
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{what}: expected shape (H, W, 3), got {image.shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"{what}: expected dtype uint8, got {image.dtype}")
    if image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"{what}: empty image {image.shape}")
    return image
