"""Zip media members are bounded by the pixel limit, not read whole up to 512 MB."""

from __future__ import annotations

import zipfile

import cv2
import numpy as np
import pytest

from app.media import images
from app.media.source import MAX_ZIP_MEMBER_BYTES, open_media, zip_member_limit


@pytest.fixture()
def small_pixel_limit():
    old = images.max_pixels()
    images.set_max_pixels(100 * 100)
    yield
    images.set_max_pixels(old)


def _png(w: int, h: int, seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    ok, buf = cv2.imencode(".png", rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
    assert ok
    return buf.tobytes()


def test_member_limit_follows_the_pixel_limit(small_pixel_limit):
    assert zip_member_limit() == 4 * 100 * 100 + (1 << 20)
    images.set_max_pixels(10**9)
    assert zip_member_limit() == MAX_ZIP_MEMBER_BYTES


def test_a_member_past_the_limit_is_never_inflated(tmp_path, small_pixel_limit):
    big = _png(800, 800, 1)  # ~1.9 MB of noise: above 4 × 10,000 px + 1 MiB
    assert len(big) > zip_member_limit()
    path = tmp_path / "clip.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr("0001.png", _png(64, 48, 0))
        zf.writestr("0002.png", big)
        zf.writestr("0003.png", _png(64, 48, 2))
    src = open_media(path)
    try:
        assert src.info.frame_count == 2  # the oversized member is left out, the others play
        assert src.read(1).shape == (48, 64, 3)
    finally:
        src.close()
