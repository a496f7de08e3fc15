import numpy as np

from app.inference import preprocess as pp


def test_tensor_round_trip_ranges():
    img = np.arange(256, dtype=np.uint8).reshape(16, 16, 1).repeat(3, axis=2)
    for vr in [(0.0, 1.0), (-1.0, 1.0)]:
        t = pp.to_tensor(img, vr)
        assert t.shape == (1, 3, 16, 16) and t.dtype == np.float32
        assert np.isclose(t.min(), vr[0]) and np.isclose(t.max(), vr[1])
        np.testing.assert_array_equal(pp.from_tensor(t, vr), img)


def test_tile_starts_cover_and_overlap():
    assert pp.tile_starts(100, 32, 8) == [0, 24, 48, 68]
    assert pp.tile_starts(20, 32, 8) == [0]


def test_tiled_identity_is_exact_and_blends_smoothly():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (77, 101, 3)).astype(np.uint8)
    out = pp.tiled(img, (32, 32), lambda t: t.astype(np.float32), overlap=8)
    np.testing.assert_allclose(out, img, atol=1e-3)


def test_tiled_blend_weights_average_disagreeing_tiles():
    # each tile outputs a constant = its x offset; blended result must be monotone in x (no seams)
    img = np.zeros((32, 96, 1), np.uint8)
    starts = iter(pp.tile_starts(96, 32, 16) * 1)
    out = pp.tiled(img, (32, 32), lambda t: np.full(t.shape, float(next(starts)), np.float32), overlap=16)
    row = out[0, :, 0]
    assert np.all(np.diff(row) >= -1e-4)


def test_letterbox_round_trip():
    img = np.full((30, 60, 3), 7, np.uint8)
    boxed, lb = pp.letterbox(img, (64, 64))
    assert boxed.shape == (64, 64, 3)
    back = pp.unletterbox(boxed, lb)
    assert back.shape == img.shape and np.all(back == 7)
