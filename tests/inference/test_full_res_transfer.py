"""Full-resolution output from one network-size run: the edge-aware affine colour transfer
(`app.systems.enhancement.transfer`) and the `full_res` parameter of tiled enhancers."""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import shared_path, underwater_image

from app.inference.base import ParamError
from app.inference.onnx_model import OnnxModel, full_res_eligible, with_full_res_param
from app.inference.selection import Selector
from app.metrics.image_quality import psnr
from app.systems.enhancement.transfer import transfer

sys.path.insert(0, str(Path(__file__).parent))
from test_backends import card, conv_net

M = np.array([[0.7, 0.2, 0.05], [0.05, 0.9, 0.1], [0.0, 0.1, 1.1]], np.float32)
B = np.array([40.0, 5.0, -10.0], np.float32)


def recolour(img: np.ndarray, m=M, b=B) -> np.ndarray:
    return np.clip(img.astype(np.float32) @ m.T + b, 0, 255).round().astype(np.uint8)


def test_a_global_colour_correction_is_carried_to_full_resolution():
    full = underwater_image(640, 480, seed=3)
    low = cv2.resize(full, (256, 256), interpolation=cv2.INTER_AREA)
    out = transfer(full, low, recolour(low))
    assert out.shape == full.shape and out.dtype == np.uint8
    assert psnr(out, recolour(full)) > 40


def test_edges_stay_sharp_where_the_correction_changes():
    """Two regions with different corrections: the transfer follows the full-res edge; up-sampling the
    network-size output blurs it."""
    full = (underwater_image(640, 480, seed=5).astype(np.float32) * 0.4 + 40).astype(np.uint8)
    full[:, 321:] += 100  # a sharp vertical edge between pixel columns 320 and 321
    truth = full.copy()
    left, right = full[:, :321], full[:, 321:]
    truth[:, :321] = recolour(left, np.eye(3, dtype=np.float32) * 0.8, np.array([0, 20, 30], np.float32))
    truth[:, 321:] = recolour(right, np.eye(3, dtype=np.float32) * 1.1, np.array([-20, 0, 0], np.float32))
    low_in = cv2.resize(full, (256, 256), interpolation=cv2.INTER_AREA)
    low_out = cv2.resize(truth, (256, 256), interpolation=cv2.INTER_AREA)
    ours = transfer(full, low_in, low_out)
    upsampled = cv2.resize(low_out, (640, 480), interpolation=cv2.INTER_CUBIC)
    band = slice(300, 342)
    assert psnr(ours[:, band], truth[:, band]) > psnr(upsampled[:, band], truth[:, band]) + 3
    assert psnr(ours, truth) > 30


def test_mismatched_low_resolution_pair_is_an_error():
    with pytest.raises(ValueError, match="same size"):
        transfer(np.zeros((48, 64, 3), np.uint8), np.zeros((32, 32, 3), np.uint8), np.zeros((16, 16, 3), np.uint8))


class Counting:
    def __init__(self, runner):
        self.runner, self.calls = runner, 0

    def run(self, x):
        self.calls += 1
        return self.runner.run(x)


def test_full_res_parameter_runs_once_or_tiles(tmp_path):
    path = conv_net(tmp_path / "m" / "tiny.onnx")
    c = card()
    assert full_res_eligible(c) and with_full_res_param(c).params["full_res"] == "transfer"
    model = OnnxModel(c, path, 1, selector=Selector(data_dir=tmp_path / "e", backend="onnxruntime:fp32"))
    img = underwater_image(80, 60)
    model.runner()
    counter = Counting(model._runner.inner)
    model._runner.inner = counter
    out = model.predict(img)["enhanced"]  # default: transfer
    assert out.shape == (60, 80, 3) and counter.calls == 1
    counter.calls = 0
    tiled = model.predict(img, full_res="tile")["enhanced"]
    assert tiled.shape == (60, 80, 3) and counter.calls > 1
    with pytest.raises(ParamError, match="full_res"):
        model.predict(img, full_res="nearest")


@pytest.mark.shared
def test_transfer_is_within_0_3_db_of_tiling_on_real_dev_ufo120():
    from app.inference.registry import SHIPPED_MODELS_DIR, Registry
    from app.systems.enhancement.transfer_quality import compare

    real_dev = shared_path("data", "real-dev")
    if not (SHIPPED_MODELS_DIR / "funie-gan").is_dir():
        pytest.skip("funie-gan not shipped")
    reg = Registry(2, builtin=False, selector=Selector(backend="onnxruntime:fp32"))
    reg.scan(SHIPPED_MODELS_DIR)
    res = compare(reg.get("funie-gan"), real_dev, limit=3, sets=("ufo120",))["ufo120"]
    assert res["size"] == [640, 480] and res["n"] == 3
    assert res["transfer"]["psnr"] >= res["tile"]["psnr"] - 0.3, res
    assert res["transfer"]["psnr"] > res["raw"]["psnr"], res


def test_uint8_apply_matches_the_float_model_to_one_level():
    """The fused uint8 path (`apply_affine_u8`: A scale-free, b × 255, OpenCV rounding) equals
    clip(rint(255 · (up(A)·x/255 + up(b)))) computed directly in float64, within one grey level."""
    from app.systems.enhancement.transfer import AffineField, apply_affine, apply_affine_u8

    rng = np.random.default_rng(7)
    h, w, H, W = 12, 16, 61, 83
    A = (np.eye(3, dtype=np.float32)[:, :, None, None] + rng.normal(0, 0.3, (3, 3, h, w))).astype(np.float32)
    b = rng.normal(0, 0.2, (3, h, w)).astype(np.float32)
    img = (rng.random((H, W, 3)) * 255).astype(np.uint8)
    up = [[cv2.resize(A[c, i], (W, H), interpolation=cv2.INTER_LINEAR) for i in range(3)] for c in range(3)]
    x = img.astype(np.float64) / 255.0
    want = np.stack(
        [
            cv2.resize(b[c], (W, H), interpolation=cv2.INTER_LINEAR) + sum(up[c][i] * x[..., i] for i in range(3))
            for c in range(3)
        ],
        -1,
    )
    got = apply_affine_u8(AffineField(A, b), img)
    ref = np.clip(np.rint(want * 255.0), 0, 255)
    assert got.dtype == np.uint8 and got.shape == (H, W, 3)
    assert np.abs(got.astype(np.int16) - ref).max() <= 1
    assert (got == 0).any() and (got == 255).any()  # saturation at both ends was exercised
    assert np.allclose(apply_affine(AffineField(A, b), x.astype(np.float32)), want, atol=1e-4)
