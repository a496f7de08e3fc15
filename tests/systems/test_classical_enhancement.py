"""Behavioural tests for the classical underwater enhancement baselines."""

from __future__ import annotations

import inspect
import json

import cv2
import numpy as np
import pytest

from app.systems.enhancement.classical import (
    CLASSICAL,
    ClassicalSpec,
    gray_world_clahe,
    ms_fusion,
    ms_retinex,
    rghs,
    ucm,
)

IDS = ["gw-clahe", "rghs", "ucm", "ms-fusion", "ms-retinex"]


def _scene(h: int, w: int, seed: int = 0) -> np.ndarray:
    """Textured scene radiance J in [0, 1], (h, w, 3), mildly coloured."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    base = 0.5 + 0.25 * np.sin(40 * xx) * np.cos(30 * yy)
    base += 0.15 * (((xx * 10).astype(int) + (yy * 8).astype(int)) % 2 * 2 - 1)
    tint = np.stack([0.9 + 0.1 * np.sin(7 * yy), np.ones_like(xx), 0.9 + 0.1 * np.cos(5 * xx)], axis=2)
    j = base[..., None] * tint + 0.04 * rng.standard_normal((h, w, 3))
    return np.clip(j, 0.0, 1.0)


def _underwater(h: int = 120, w: int = 160, seed: int = 0) -> np.ndarray:
    """Blue-green cast, low contrast: J * attenuation (0.3, 0.8, 0.9) mixed with veiling light."""
    j = _scene(h, w, seed)
    att = np.array([0.3, 0.8, 0.9])
    veil = np.array([0.05, 0.45, 0.55])
    i = 0.6 * j * att + 0.4 * veil
    return np.clip(np.rint(i * 255), 0, 255).astype(np.uint8)


def _rms_contrast(img: np.ndarray) -> float:
    return float(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float64).std())


def _rb_cast(img: np.ndarray) -> float:
    m = img.reshape(-1, 3).astype(np.float64).mean(axis=0)
    return abs(m[0] - m[2])


@pytest.fixture(scope="module")
def uw() -> np.ndarray:
    return _underwater()


# --------------------------------------------------------------------------- table


def test_table_ids_and_fields():
    assert list(CLASSICAL) == IDS
    for key, spec in CLASSICAL.items():
        assert isinstance(spec, ClassicalSpec)
        assert spec.id == key
        assert spec.name and spec.architecture and spec.references
        assert isinstance(spec.notes, str)
        json.dumps(spec.params)  # JSON-serialisable defaults


@pytest.mark.parametrize("mid", IDS)
def test_params_match_signature_defaults(mid):
    spec = CLASSICAL[mid]
    sig = inspect.signature(spec.fn)
    names = [n for n in sig.parameters if n != "img"]
    assert names == list(spec.params)
    for n, default in spec.params.items():
        d = sig.parameters[n].default
        if isinstance(d, tuple):
            d = list(d)
        assert d == default, (mid, n)
    # passing the spec params explicitly works and equals the defaults
    img = _underwater(24, 32)
    assert np.array_equal(spec.fn(img, **spec.params), spec.fn(img))


def test_docstrings_start_with_paper():
    firsts = {
        "gw-clahe": "Gray-world",
        "rghs": "Relative Global Histogram Stretching",
        "ucm": "Unsupervised Colour Correction",
        "ms-fusion": "Multi-scale fusion",
        "ms-retinex": "Multi-Scale Retinex",
    }
    for mid, start in firsts.items():
        doc = CLASSICAL[mid].fn.__doc__
        assert doc.strip().startswith(start)
        assert "Steps:" in doc


# --------------------------------------------------------------------------- behaviour


def test_gray_world_equalises_channel_means():
    rng = np.random.default_rng(1)
    base = rng.uniform(0.2, 0.8, size=(60, 80, 1))
    img = np.clip(base * np.array([80, 160, 200]), 0, 255).astype(np.uint8)  # strong cast, no clipping
    from app.systems.enhancement import classical as cl

    wb = cl._gray_world(img.astype(np.float32))
    means = wb.reshape(-1, 3).mean(axis=0)
    assert np.allclose(means, means.mean(), atol=1e-2)
    assert np.allclose(means.mean(), img.reshape(-1, 3).mean(axis=0).mean(), atol=1e-2)
    # full pipeline (with CLAHE on L) keeps the channels nearly balanced
    out = gray_world_clahe(img).reshape(-1, 3).astype(float).mean(axis=0)
    assert out.max() - out.min() < 6.0


def test_clahe_increases_local_contrast_over_plain_gray_world(uw):
    from app.systems.enhancement import classical as cl

    wb = cl._to_u8(cl._gray_world(uw.astype(np.float32)))
    assert _rms_contrast(gray_world_clahe(uw, clip_limit=4.0)) > _rms_contrast(wb)


@pytest.mark.parametrize("mid", IDS)
@pytest.mark.parametrize("size,seed", [((120, 160), 0), ((90, 131), 3)])
def test_enhances_contrast_and_reduces_cast(mid, size, seed):
    img = _underwater(*size, seed=seed)
    out = CLASSICAL[mid].fn(img)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert _rms_contrast(out) > 1.2 * _rms_contrast(img), mid
    # |mean R - mean B| of the input is ~97 grey levels; require a clear reduction
    assert _rb_cast(out) < 0.75 * _rb_cast(img), mid


@pytest.mark.parametrize("mid", IDS)
@pytest.mark.parametrize("shape", [(7, 5), (5, 7), (1, 1), (2, 3), (33, 47), (101, 63)])
def test_shape_and_dtype_preserved(mid, shape):
    img = _underwater(*shape, seed=3)
    out = CLASSICAL[mid].fn(img)
    assert out.shape == img.shape
    assert out.dtype == np.uint8


@pytest.mark.parametrize("mid", IDS)
@pytest.mark.parametrize("value", [0, 128, 255])
def test_constant_image_is_finite(mid, value):
    img = np.full((31, 17, 3), value, np.uint8)
    out = CLASSICAL[mid].fn(img)
    assert out.shape == img.shape and out.dtype == np.uint8
    # a constant image stays constant (no noise amplification, no NaN artefacts)
    assert np.ptp(out.reshape(-1, 3), axis=0).max() <= 2
    if value == 128 or mid != "rghs":
        # mid-gray has no cast: output stays neutral. (RGHS scales G/B to mean 0.5 and
        # leaves R to the stretching step, so saturated white turns reddish by design.)
        assert np.ptp(out.reshape(-1, 3).mean(axis=0)) <= 2


@pytest.mark.parametrize("mid", IDS)
def test_constant_coloured_image_does_not_crash(mid):
    img = np.zeros((9, 11, 3), np.uint8)
    img[...] = (10, 90, 140)
    out = CLASSICAL[mid].fn(img)
    assert out.shape == img.shape and out.dtype == np.uint8


@pytest.mark.parametrize("mid", IDS)
def test_deterministic(uw, mid):
    fn = CLASSICAL[mid].fn
    a = fn(uw)
    b = fn(uw.copy())
    assert np.array_equal(a, b)


@pytest.mark.parametrize("mid", IDS)
def test_input_not_modified(uw, mid):
    img = uw.copy()
    CLASSICAL[mid].fn(img)
    assert np.array_equal(img, uw)


def test_rghs_stretches_red_more_than_blue(uw):
    # wavelength-dependent attenuation: red (Nrer 0.83) is compensated most
    out = rghs(uw, bilateral=False)
    gain_r = out[..., 0].astype(float).std() / max(uw[..., 0].astype(float).std(), 1e-6)
    gain_b = out[..., 2].astype(float).std() / max(uw[..., 2].astype(float).std(), 1e-6)
    assert gain_r > gain_b


def test_ucm_red_up_blue_down(uw):
    out = ucm(uw)
    assert out[..., 0].mean() > uw[..., 0].mean()
    assert out[..., 0].max() >= 250  # red stretched toward the upper side


def test_fusion_levels_and_single_level():
    img = _underwater(64, 96)
    a = ms_fusion(img, levels=1)
    b = ms_fusion(img, levels=4)
    c = ms_fusion(img, levels=50 // 5)  # clamped to what the size allows
    assert a.shape == b.shape == c.shape == img.shape
    assert not np.array_equal(a, b)


def test_retinex_exact_vs_downscaled_surround_close():
    img = _underwater(96, 128)
    fast = ms_retinex(img).astype(float)
    exact = ms_retinex(img, downscale_surround=False).astype(float)
    assert np.abs(fast - exact).mean() < 8.0


def test_retinex_colour_balance_spans_range(uw):
    out = ms_retinex(uw)
    for c in range(3):
        assert out[..., c].min() == 0 and out[..., c].max() == 255


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "fn,kwargs",
    [
        (gray_world_clahe, {"clip_limit": -1.0}),
        (gray_world_clahe, {"clip_limit": 0}),
        (gray_world_clahe, {"clip_limit": "2"}),
        (gray_world_clahe, {"tile_grid": 0}),
        (gray_world_clahe, {"tile_grid": 2.5}),
        (gray_world_clahe, {"tile_grid": True}),
        (rghs, {"nrer": (0.8, 0.9)}),
        (rghs, {"nrer": (0.8, 0.9, 1.5)}),
        (rghs, {"distance": -1}),
        (rghs, {"k": (1, 1, 0)}),
        (rghs, {"bilateral": "yes"}),
        (rghs, {"l_percent": 60}),
        (rghs, {"ab_phi": 0.5}),
        (ucm, {"stretch_percent": -0.1}),
        (ucm, {"hsi_percent": 50}),
        (ms_fusion, {"clip_limit": -2}),
        (ms_fusion, {"exposedness_sigma": 0}),
        (ms_fusion, {"levels": 0}),
        (ms_fusion, {"denoise": 1}),
        (ms_retinex, {"sigmas": ()}),
        (ms_retinex, {"sigmas": (15, -80, 250)}),
        (ms_retinex, {"sigmas": "15"}),
        (ms_retinex, {"alpha": 0}),
        (ms_retinex, {"gain": -192}),
        (ms_retinex, {"low_clip": 30}),
        (ms_retinex, {"offset": float("nan")}),
    ],
)
def test_bad_params_raise_value_error(fn, kwargs):
    with pytest.raises(ValueError):
        fn(_underwater(16, 16), **kwargs)


@pytest.mark.parametrize("mid", IDS)
def test_unknown_param_rejected(mid):
    with pytest.raises(TypeError):
        CLASSICAL[mid].fn(_underwater(8, 8), not_a_param=1)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((8, 8), np.uint8),
        np.zeros((8, 8, 4), np.uint8),
        np.zeros((8, 8, 3), np.float32),
        np.zeros((0, 8, 3), np.uint8),
        [[[0, 0, 0]]],
    ],
)
@pytest.mark.parametrize("mid", IDS)
def test_bad_image_raises_value_error(mid, bad):
    with pytest.raises(ValueError):
        CLASSICAL[mid].fn(bad)


def test_json_style_params_accepted():
    img = _underwater(24, 24)
    # values as they arrive from JSON: lists instead of tuples, integral floats for ints
    ms_retinex(img, sigmas=[15, 80, 250])
    rghs(img, nrer=[0.83, 0.95, 0.97], k=[0.85, 1.25, 1.25])
    gray_world_clahe(img, tile_grid=8.0)
    ms_fusion(img, levels=3.0)
