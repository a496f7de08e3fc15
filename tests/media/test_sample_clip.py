from pathlib import Path

import numpy as np
import pytest

from app.media import open_media, read_image
from synth.sample_clip import render_sample_clip, render_sample_frames, render_sample_images

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "sample_media" / "rov_sample.mp4"


def test_frames_deterministic_for_seed():
    a = list(render_sample_frames(seconds=1.0, fps=10, size=(160, 120), seed=3))
    b = list(render_sample_frames(seconds=1.0, fps=10, size=(160, 120), seed=3))
    c = list(render_sample_frames(seconds=1.0, fps=10, size=(160, 120), seed=4))
    assert len(a) == 10
    assert all(x.shape == (120, 160, 3) and x.dtype == np.uint8 for x in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))
    assert not np.array_equal(a[0], a[-1])  # things move


def test_looks_underwater():
    deg = next(render_sample_frames(seconds=0.2, fps=10, size=(160, 120)))
    clean = next(render_sample_frames(seconds=0.2, fps=10, size=(160, 120), clean=True))
    r, g, b = (deg[..., k].mean() for k in range(3))
    assert g > r + 20 and b > r + 20  # red is lost, blue-green cast
    assert clean[..., 0].mean() > r + 30  # the clean render keeps its reds

    def gray(x):
        return x.astype(float) @ [0.299, 0.587, 0.114]

    assert gray(deg).std() < gray(clean).std()  # veiling light lowers contrast


def test_clip_round_trip(tmp_path):
    p = render_sample_clip(tmp_path / "c.mp4", seconds=1.0, fps=10, size=(160, 120), seed=1)
    with open_media(p) as src:
        assert src.info.codec in ("h264", "mpeg4")
        assert len(src) == 10 and (src.info.width, src.info.height) == (160, 120)
        ref = list(render_sample_frames(seconds=1.0, fps=10, size=(160, 120), seed=1))
        for i in (0, 9, 4):
            assert np.abs(src.read(i).astype(int) - ref[i]).mean() < 6


def test_sample_images(tmp_path):
    pairs = render_sample_images(tmp_path, n=2, seed=0)
    assert len(pairs) == 2
    for d, c in pairs:
        assert d.parent.name == "degraded" and c.parent.name == "clean" and d.name == c.name
        assert d.suffix == ".jpg"
        assert read_image(d).shape == read_image(c).shape == (480, 640, 3)


@pytest.mark.skipif(not COMMITTED.exists(), reason="sample_media/rov_sample.mp4 not generated")
def test_committed_sample_clip_metadata():
    with open_media(COMMITTED) as src:
        info = src.info
        assert (info.width, info.height) == (640, 480)
        assert info.duration_s >= 10.0
        assert info.frame_count >= 10 * info.fps
        assert info.codec == "h264"
    assert COMMITTED.stat().st_size < 5_000_000
