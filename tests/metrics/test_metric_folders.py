"""Folder-level enhancement / saliency evaluation on generated images (and the real EUVP pairs)."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from app.metrics.folders import evaluate_enhancement, evaluate_saliency, pair_files
from app.metrics.image_quality import paired_quality
from app.metrics.uiqm import uiqm

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared"
EUVP = SHARED / "data" / "real-dev" / "euvp"


def _rgb(seed, h=64, w=64):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    base = np.stack([100 + 50 * np.sin(xx / 6.0), 120 + 40 * np.cos(yy / 5.0), 140 + 30 * np.sin((xx + yy) / 8.0)], -1)
    return np.clip(base + rng.normal(0, 10, base.shape), 0, 255).astype(np.uint8)


def _write_rgb(path: Path, img: np.ndarray):
    assert cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))


def test_evaluate_enhancement_pairs_by_stem(tmp_path):
    pred_dir, ref_dir = tmp_path / "pred", tmp_path / "ref"
    pred_dir.mkdir()
    ref_dir.mkdir()
    refs = {name: _rgb(i) for i, name in enumerate(["a", "b", "c"])}
    for name, img in refs.items():
        _write_rgb(ref_dir / f"{name}.png", img)
    noisy = np.clip(refs["a"].astype(int) + 12, 0, 255).astype(np.uint8)
    _write_rgb(pred_dir / "a.png", noisy)
    _write_rgb(pred_dir / "b.enhanced.png", refs["b"])  # pairs with b.png
    _write_rgb(pred_dir / "zzz.png", refs["b"])  # no reference
    (pred_dir / "notes.txt").write_text("ignored")

    res = evaluate_enhancement(pred_dir, ref_dir)
    assert res["n"] == 2
    assert [p["name"] for p in res["pairs"]] == ["a", "b"]
    assert res["missing"] == ["c"]
    assert res["unmatched"] == ["zzz.png"]
    a, b = res["pairs"]
    q = paired_quality(noisy, refs["a"])
    assert a["psnr"] == pytest.approx(q["psnr"]) and a["ssim"] == pytest.approx(q["ssim"])
    assert a["uiqm"] == pytest.approx(uiqm(noisy, resize=(256, 256))["uiqm"])
    assert b["psnr"] == float("inf") and b["ssim"] == 1.0  # PNG is lossless
    assert res["ssim"]["mean"] == pytest.approx((a["ssim"] + 1.0) / 2)
    assert res["ssim"]["std"] == pytest.approx(np.std([a["ssim"], 1.0]))
    assert set(res["uiqm"]) == {"mean", "std"}


def test_exact_stem_wins_over_suffixed(tmp_path):
    (tmp_path / "p").mkdir()
    (tmp_path / "r").mkdir()
    _write_rgb(tmp_path / "r" / "x.jpg", _rgb(1))
    _write_rgb(tmp_path / "p" / "x.enhanced.png", _rgb(2))
    _write_rgb(tmp_path / "p" / "x.png", _rgb(1))
    pairs, missing, unmatched = pair_files(tmp_path / "p", tmp_path / "r")
    assert [(s, p.name, r.name) for s, p, r in pairs] == [("x", "x.png", "x.jpg")]
    assert unmatched == ["x.enhanced.png"] and missing == []


def test_enhancement_errors(tmp_path):
    empty, other = tmp_path / "empty", tmp_path / "other"
    empty.mkdir()
    other.mkdir()
    _write_rgb(other / "q.png", _rgb(3))
    with pytest.raises(FileNotFoundError, match="not found"):
        evaluate_enhancement(tmp_path / "nope", other)
    with pytest.raises(FileNotFoundError, match="no images"):
        evaluate_enhancement(empty, other)
    with pytest.raises(FileNotFoundError, match="no images"):
        evaluate_enhancement(other, empty)
    unrelated = tmp_path / "unrelated"
    unrelated.mkdir()
    _write_rgb(unrelated / "k.png", _rgb(4))
    with pytest.raises(ValueError, match="matches"):
        evaluate_enhancement(unrelated, other)


def test_evaluate_saliency_folders(tmp_path):
    pred_dir, gt_dir = tmp_path / "pred", tmp_path / "gt"
    pred_dir.mkdir()
    gt_dir.mkdir()
    gt = np.zeros((48, 64), np.uint8)
    gt[10:30, 20:50] = 255
    assert cv2.imwrite(str(gt_dir / "m1.png"), gt)
    assert cv2.imwrite(str(pred_dir / "m1.png"), gt)
    gt2 = np.zeros((48, 64), np.uint8)
    gt2[5:20, 5:20] = 255
    assert cv2.imwrite(str(gt_dir / "m2.bmp"), gt2)
    assert cv2.imwrite(str(pred_dir / "m2.png"), 255 - gt2)
    res = evaluate_saliency(pred_dir, gt_dir)
    assert res["n"] == 2 and res["names"] == ["m1", "m2"]
    assert res["precision"].shape == res["recall"].shape == (256,)
    assert res["mae"] == pytest.approx(0.5)
    assert res["s_measure"] == pytest.approx((1.0 + res["per_image"][1]["s_measure"]) / 2)
    assert res["per_image"][0]["s_measure"] == pytest.approx(1.0)
    assert 0.0 < res["fbeta_max"] <= 1.0
    single = evaluate_saliency(pred_dir, gt_dir, size=(32, 32))
    assert single["n"] == 2


@pytest.mark.shared
def test_evaluate_enhancement_real_euvp():
    if not (EUVP / "distorted").is_dir() or not (EUVP / "reference").is_dir():
        pytest.skip(f"shared EUVP data not available at {EUVP}")
    res = evaluate_enhancement(EUVP / "distorted", EUVP / "reference")
    assert res["n"] >= 1 and res["missing"] == []
    assert 10.0 < res["psnr"]["mean"] < 40.0
    assert 0.3 < res["ssim"]["mean"] < 1.0
    assert 0.5 < res["uiqm"]["mean"] < 5.0
    for p in res["pairs"]:
        assert 10.0 < p["psnr"] < 40.0
