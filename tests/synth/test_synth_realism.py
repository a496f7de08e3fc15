from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
REAL = SHARED / "data" / "real-dev"


def test_image_stats_on_a_render():
    from synth import realism as R
    from synth.samples import SampleGenerator

    s = SampleGenerator("enhance", (96, 72), seed=0).sample(0)
    st, hue = R.image_stats(s.degraded)
    assert set(R.STAT_NAMES) <= set(st) and len(hue) == 400


@pytest.mark.shared
def test_realism_against_real_dev():
    if not REAL.is_dir():
        pytest.skip("../shared/data/real-dev is absent")
    from app.media.images import read_image
    from synth import realism as R

    files = R.collect_real(REAL, per_folder=1)
    assert files and not any("reference" in p.parts for p in files)
    real = R.stats_of(read_image(p) for p in files[:4])
    syn = R.stats_of(R.synthetic_images(3, "default", 0, (96, 72)))
    res = R.compare(real, syn)
    assert res["mean_nEMD"]["nemd"] >= 0
    assert "mean nEMD" in R.format_table({"default": res})
