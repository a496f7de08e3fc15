"""Helpers for the perception tests (a uniquely named module: `conftest` is ambiguous under tests/)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED = (Path(__file__).resolve().parents[2] / ".." / "shared").resolve()


def shared_path(*parts: str) -> Path:
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} not available (../shared is absent on this machine)")
    return p


def water_scene(w: int = 160, h: int = 120, seed: int = 0) -> np.ndarray:
    """A textured RGB scene seen through blue-green water (uint8)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = 0.5 + 0.25 * np.sin(xx / 7.0) * np.cos(yy / 5.0) + 0.15 * rng.random((h, w))
    scene = np.stack([base, base * 0.9, base * 0.8], axis=2)
    att = np.array([0.25, 0.7, 0.85], np.float32)
    veil = np.array([0.05, 0.35, 0.45], np.float32)
    return np.clip((scene * att + veil * (1 - att)) * 255, 0, 255).astype(np.uint8)
