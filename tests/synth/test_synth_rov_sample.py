"""The dashboard's default clip is rendered by the data engine through its water model: red lost
and a blue-green veil (attenuation + backscatter), contrast lowered, marine snow in the water, and
the same frames for the same seed."""

from __future__ import annotations

import numpy as np

from app.media import open_media
from synth.sample_media import PILOT_AIM_OFFSET, PILOT_SEED, PILOT_WATER, render_rov_sample
from synth.video import SequenceConfig, render_sequence

SIZE = (160, 120)


def frames(**water) -> list:
    cfg = SequenceConfig(
        seconds=0.2, fps=10, size=SIZE, seed=PILOT_SEED, water={**PILOT_WATER, **water}, aim_offset=PILOT_AIM_OFFSET
    )
    return [s for _, s in render_sequence(cfg)]


def test_pilot_water_reads_as_underwater():
    s = frames()[0]
    deg, clean = s.degraded.astype(float), s.clean.astype(float)
    r, g, b = (deg[..., k].mean() for k in range(3))
    assert g > r + 25 and b > r + 25  # red attenuated first, blue-green veiling light
    assert clean[..., 0].mean() > r + 15  # the in-air render keeps its reds

    def gray(x):
        return x @ [0.299, 0.587, 0.114]

    assert gray(deg).std() < gray(clean).std()  # backscatter lowers contrast
    x0, _, x1, _ = s.manifest()["boxes"][0]  # the diver (class 1) crosses the player's split line
    assert s.manifest()["box_classes"][0] == 1 and x0 < SIZE[0] / 2 < x1
    snow, no_snow = (gray(frames(noise=0.0, **w)[0].degraded.astype(float)) for w in ({}, {"snow": 0.0}))
    specks = (snow - no_snow) > 12  # bright particles, only where the snow is (no sensor noise here)
    assert 0.005 < specks.mean() < 0.2  # a sprinkle over the picture, not a fog


def test_clip_is_deterministic_h264_with_the_rendered_frames(tmp_path):
    a = render_rov_sample(tmp_path / "a.mp4", seconds=0.4, size=SIZE, fps=10)
    b = render_rov_sample(tmp_path / "b.mp4", seconds=0.4, size=SIZE, fps=10)
    assert a.read_bytes() == b.read_bytes()
    ref = [s.degraded for s in frames()]  # the same world and water, at the same times
    with open_media(a) as src:
        assert (src.info.codec, len(src), src.info.width, src.info.height) == ("h264", 4, *SIZE)
        for i in (0, 1):
            assert np.abs(src.read(i).astype(int) - ref[i]).mean() < 8  # H.264 at crf 25 on sensor noise
