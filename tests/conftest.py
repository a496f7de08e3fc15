"""Shared fixtures: an isolated data dir, a TestClient, tiny generated media, ../shared lookup."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

# Shipped models run on the pinned reference backend in tests: automatic selection measures every
# backend × precision (int8 calibration included) on first use, minutes over 16 learned models, and is
# tested on its own in tests/inference/test_backends.py (which builds its selectors explicitly).
os.environ.setdefault("SEASCOPE_BACKEND", "onnxruntime:fp32")

ROOT = Path(__file__).resolve().parents[1]

# Training tests need the `train` extra (torch, onnx); CI installs only runtime + dev: skip cleanly. (Kept here, not
# in a tests/training/conftest.py, whose module name `conftest` would shadow this file's helpers for `from conftest
# import …` in other test modules.)
import importlib.util as _importlib_util  # noqa: E402

collect_ignore_glob = [] if _importlib_util.find_spec("torch") is not None else ["training/test_*.py"]
SHARED = (ROOT / ".." / "shared").resolve()


def shared_path(*parts: str) -> Path:
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} not available (../shared is absent on this machine)")
    return p


def underwater_image(w: int = 160, h: int = 120, seed: int = 0) -> np.ndarray:
    """A textured scene seen through blue-green water: attenuated red, veiling light."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = 0.5 + 0.25 * np.sin(xx / 7.0) * np.cos(yy / 5.0) + 0.15 * rng.random((h, w))
    scene = np.stack([base, base * 0.9, base * 0.8], axis=2)
    att = np.array([0.25, 0.7, 0.85], np.float32)
    veil = np.array([0.05, 0.35, 0.45], np.float32)
    img = scene * att + veil * (1 - att)
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def jpeg_bytes(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    assert ok
    return buf.tobytes()


def index_clip(path: Path, n: int = 24, fps: float = 12.0, size: tuple[int, int] = (96, 64)) -> Path:
    """An MP4 whose frame i shows brightness 10*i in its top band (to check frame accuracy)."""
    from app.media import VideoWriter

    with VideoWriter(path, fps=fps) as vw:
        for i in range(n):
            img = underwater_image(size[0], size[1], seed=i)
            img[:16] = min(255, 10 * i)
            vw.write(img)
    return path


@pytest.fixture()
def settings(tmp_path):
    from app.core.config import Settings

    return Settings(data_dir=tmp_path / "data", dashboard=False, max_upload_mb=2.0, intra_op_threads=1)


@pytest.fixture()
def client(settings):
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(settings)) as c:
        yield c


@pytest.fixture()
def clip(tmp_path) -> Path:
    return index_clip(tmp_path / "clip.mp4")


def _skipped_for_shared(report) -> bool:
    """A skip whose reason names ../shared (its path or the words), i.e. the data is absent here."""
    reason = str(report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr)
    return "../shared" in reason or str(SHARED) in reason or "shared/data" in reason


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """One line naming every test skipped because ../shared is absent (instead of one reason each)."""
    skipped = [r for r in terminalreporter.stats.get("skipped", []) if _skipped_for_shared(r)]
    if not skipped:
        return
    names = sorted({r.nodeid.split("::", 1)[-1] if "::" in r.nodeid else r.nodeid for r in skipped})
    files = sorted({r.nodeid.split("::", 1)[0] for r in skipped})
    terminalreporter.write_line(
        f"{len(skipped)} skipped: ../shared absent ({SHARED}) — {len(files)} files: "
        + ", ".join(files)
        + f" · tests: {', '.join(names)}",
        yellow=True,
    )
