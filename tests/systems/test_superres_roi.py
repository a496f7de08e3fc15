import numpy as np
import pytest

from app.inference.registry import Registry
from app.systems.superres.roi import choose_scale, pick_zoom_model, zoom_models


def test_choose_scale_smallest_reaching_target():
    assert choose_scale(200, 100, [2, 4, 8], target=256) == 2
    assert choose_scale(100, 60, [2, 4, 8], target=256) == 4
    assert choose_scale(20, 10, [2, 4, 8], target=256) == 8  # never enough: the largest
    assert choose_scale(300, 300, [2, 4], target=256) == 2
    with pytest.raises(ValueError):
        choose_scale(10, 10, [])


def test_learned_models_preferred_over_bicubic():
    ids = ["bicubic-2x", "bicubic-4x", "bicubic-8x", "srdrm-4x", "deep-sesr-2x", "deep-sesr-4x"]
    assert zoom_models(ids) == {2: "deep-sesr-2x", 4: "srdrm-4x", 8: "bicubic-8x"}
    assert pick_zoom_model(ids, 100, 50) == ("srdrm-4x", 4)
    ids += ["srdrm-2x", "srdrm-gan-2x", "srdrm-gan-4x", "bicubic-3x", "deep-sesr-3x"]
    assert zoom_models(ids) == {2: "srdrm-gan-2x", 3: "deep-sesr-3x", 4: "srdrm-gan-4x", 8: "bicubic-8x"}


def test_installed_models_zoom_with_the_measured_best():
    ids = Registry().ids()
    best = zoom_models(ids)
    assert set(best) == {2, 3, 4, 8}
    for s, mid in best.items():
        if f"srdrm-gan-{s}x" in ids:
            assert mid == f"srdrm-gan-{s}x"
        elif f"srdrm-{s}x" in ids:
            assert mid == f"srdrm-{s}x"


def test_bicubic_models_exact_scale():
    reg = Registry()
    img = np.random.default_rng(0).integers(0, 255, (13, 17, 3)).astype(np.uint8)
    for s in (2, 3, 4, 8):
        out = reg.get(f"bicubic-{s}x").predict(img)["sr"]
        assert out.shape == (13 * s, 17 * s, 3)
