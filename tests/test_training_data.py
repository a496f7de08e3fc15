"""Training-data degradations (training/data.py): what the enhancers learn to undo.

No torch needed: these run in CI too.
"""

import numpy as np
import pytest

from training.data import (
    DEGRADERS,
    Item,
    Sampler,
    mild_degrade,
    random_degrade,
    revised_degrade,
    shallow_degrade,
    training_items,
)


def _scene(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (12, 16, 3)).astype(np.uint8)
    import cv2

    return cv2.resize(base, (128, 96), interpolation=cv2.INTER_CUBIC)


def _slopes(degraded: np.ndarray, clean: np.ndarray) -> np.ndarray:
    """Per-channel least-squares slope a of degraded ≈ a·clean + b (on 0..1)."""
    x = degraded.reshape(-1, 3).astype(np.float64) / 255
    y = clean.reshape(-1, 3).astype(np.float64) / 255
    out = []
    for c in range(3):
        a = np.stack([y[:, c], np.ones(len(y))], 1)
        out.append(np.linalg.lstsq(a, x[:, c], rcond=None)[0][0])
    return np.array(out)


def test_mild_degrade_loses_contrast_most_in_red_and_adds_a_blue_green_veil():
    clean = _scene()
    rng = np.random.default_rng(3)
    slopes, veils = [], []
    for _ in range(30):
        d = mild_degrade(clean, rng)
        assert d.shape == clean.shape and d.dtype == np.uint8
        slopes.append(_slopes(d, clean))
        veils.append(d.reshape(-1, 3).mean(0) - clean.reshape(-1, 3).mean(0))
    s = np.array(slopes)
    assert np.all(s < 1.05) and np.all(s > 0.2)  # contrast is lost, never amplified
    assert s[:, 0].mean() < s[:, 1].mean() - 0.1  # red attenuates fastest
    assert 0.5 < s[:, 0].mean() < 0.75 and s[:, 1:].mean() > 0.75
    v = np.array(veils).mean(0)
    assert v[1] > v[0] and v[2] > v[0]  # the veil is blue-green


def test_mild_is_milder_than_the_deep_renders_and_both_are_seeded():
    clean = _scene(1)
    err = {
        k: np.mean([np.abs(f(clean, np.random.default_rng(i)).astype(float) - clean).mean() for i in range(20)])
        for k, f in DEGRADERS.items()
    }
    assert err["mild"] < err["strong"]
    assert np.array_equal(mild_degrade(clean, np.random.default_rng(7)), mild_degrade(clean, np.random.default_rng(7)))
    assert np.array_equal(
        random_degrade(clean, np.random.default_rng(7)), random_degrade(clean, np.random.default_rng(7))
    )


def _luma(img: np.ndarray) -> np.ndarray:
    return img.reshape(-1, 3).astype(np.float64) @ np.array([0.299, 0.587, 0.114])


def test_revised_degrade_keeps_exposure_and_casts_the_frame_green_or_blue():
    clean = _scene(4)
    rng = np.random.default_rng(5)
    ratios, casts, red_loss = [], [], []
    for _ in range(40):
        d = revised_degrade(clean, rng)
        assert d.shape == clean.shape and d.dtype == np.uint8
        ratios.append(_luma(d).mean() / _luma(clean).mean())
        shift = d.reshape(-1, 3).mean(0) - clean.reshape(-1, 3).mean(0)
        casts.append(np.argmax(shift[1:]) + 1)  # which of green / blue rose more
        red_loss.append(shift[0] - shift[1:].mean())
    assert 0.8 < min(ratios) and max(ratios) < 1.2  # auto-exposure: mean luminance 0.85–1.15 (+ noise/JPEG)
    assert {1, 2} <= set(casts)  # both green and blue water occur
    assert np.mean(red_loss) < -15  # red drops against the water colour (≈ 6 % of range)
    assert np.array_equal(
        revised_degrade(clean, np.random.default_rng(9)), revised_degrade(clean, np.random.default_rng(9))
    )


def test_revised_hue_shift_turns_a_red_object_toward_the_water_colour():
    red = np.zeros((64, 64, 3), np.uint8)
    red[..., 0] = 200
    red[..., 1:] = 40
    hue = []
    for i in range(30):
        d = revised_degrade(red, np.random.default_rng(i)).reshape(-1, 3).mean(0)
        hue.append(d[0] - d[1:].max())
    # red − max(green, blue) falls from 160 to ≈ 5 on average (mild_degrade, no hue shift: ≈ 70), and in
    # some draws the object turns green or blue (mild_degrade: never below 0)
    assert np.mean(hue) < 35
    assert min(hue) < -30


def test_shallow_draws_either_model_reproducibly():
    clean = _scene(5)
    seen = set()
    for i in range(12):
        rng = np.random.default_rng(i)
        first = rng.random() < 0.5
        expected = (mild_degrade if first else revised_degrade)(clean, rng)
        assert np.array_equal(shallow_degrade(clean, np.random.default_rng(i)), expected)
        seen.add(first)
    assert seen == {True, False}


def test_training_items_rejects_an_unknown_degradation(tmp_path):
    with pytest.raises(ValueError, match="unknown degradation 'nope'"):
        training_items("funie-gan", "synth", tmp_path, shallow="nope")


def test_sampler_uses_each_items_degradation():
    clean = _scene(2)
    for kind in DEGRADERS:
        s = Sampler([Item(clean, None, None, 1.0, "x", kind)], seed=0)
        x, y = s.enhance_batch(4, 64)
        assert x.shape == y.shape == (4, 3, 64, 64)
        assert -1.0 <= x.min() and x.max() <= 1.0
        assert not np.allclose(x, y)
    with pytest.raises(KeyError):
        Sampler([Item(clean, None, None, 1.0, "x", "nope")], seed=0).enhance_batch(1, 64)
