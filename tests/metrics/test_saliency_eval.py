"""Model-level saliency evaluation (`seascope eval saliency --model`) on a tiny synthetic folder."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel
from app.inference.registry import Registry
from app.metrics.saliency_eval import evaluate_models, pair_images_masks, pr_plot, saliency_map


def _folder(tmp_path):
    imgs, masks = tmp_path / "images", tmp_path / "masks"
    imgs.mkdir()
    masks.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        m = np.zeros((48, 64), np.uint8)
        x, y = int(rng.integers(0, 30)), int(rng.integers(0, 20))
        m[y : y + 20 + i * 4, x : x + 24] = 255
        # the "image" carries its mask in the red channel so that a perfect model can exist
        img = np.stack([m, rng.integers(0, 256, m.shape, dtype=np.uint8), np.full_like(m, 90)], 2)
        cv2.imwrite(str(imgs / f"im{i}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(masks / f"im{i}.png"), m)
    return imgs, masks


def _registry():
    reg = Registry(builtin=False)
    for mid, fn in (
        ("perfect", lambda img: {"saliency": img[..., 0].copy()}),
        ("inverted", lambda img: {"saliency": (255 - img[..., 0]).astype(np.float32) / 255.0}),
    ):
        card = ModelCard(
            id=mid,
            name=mid,
            task="saliency",
            kind="classical",
            outputs=[OutputSpec(name="saliency", kind="score_map", shape="(H, W)")],
        )
        reg.register(card, (lambda c=card, f=fn: FunctionModel(c, f)))
    card = ModelCard(
        id="no-sal",
        name="no-sal",
        task="enhance",
        kind="classical",
        outputs=[OutputSpec(name="enhanced", kind="image")],
    )
    reg.register(card, lambda: FunctionModel(card, lambda img: {"enhanced": img}))
    return reg


def test_perfect_and_inverted_models(tmp_path):
    imgs, masks = _folder(tmp_path)
    rep = evaluate_models(_registry(), ["perfect", "inverted", "absent", "no-sal"], imgs, masks)
    by = {m.model: m for m in rep.models}
    assert rep.names == ["im0", "im1", "im2"]
    assert by["perfect"].status == "ok" and by["perfect"].n == 3
    assert by["perfect"].fbeta_max == pytest.approx(1.0, abs=1e-6)
    assert by["perfect"].mae == pytest.approx(0.0, abs=1e-9)
    assert by["perfect"].s_measure == pytest.approx(1.0, abs=1e-3)
    assert by["inverted"].mae == pytest.approx(1.0, abs=1e-9) and by["inverted"].fbeta_max < 0.6
    assert by["absent"].status == "not registered"
    assert by["no-sal"].status == "no 'saliency' output"
    assert len(by["perfect"].precision) == 256


def test_saliency_map_resizes_and_scales():
    s = saliency_map({"saliency": np.full((10, 20), 0.5, np.float32)}, (40, 20))
    assert s.shape == (20, 40) and s.dtype == np.uint8 and int(s[0, 0]) == 128
    with pytest.raises(KeyError):
        saliency_map({"enhanced": np.zeros((2, 2))}, (2, 2))


def test_no_pairs_is_an_error(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with pytest.raises(ValueError):
        pair_images_masks(tmp_path / "a", tmp_path / "b")


def test_pr_plot_writes_png(tmp_path):
    p = pr_plot(tmp_path / "pr.png", {"a": ([1.0, 0.5, 0.0], [0.2, 0.6, 1.0])})
    img = cv2.imread(str(p))
    assert img is not None and img.shape == (520, 640, 3) and (img < 250).any()


def test_eval_saliency_cli_with_models(tmp_path, monkeypatch):
    import app.cli as appcli

    imgs, masks = _folder(tmp_path)
    monkeypatch.setattr(appcli, "_registry", _registry)
    out_json, out_png = tmp_path / "r.json", tmp_path / "pr.png"
    r = CliRunner().invoke(
        appcli.cli,
        [
            "eval",
            "saliency",
            "--model",
            "perfect",
            "--model",
            "absent",
            "--images",
            str(imgs),
            "--gt",
            str(masks),
            "--json",
            str(out_json),
            "--plot",
            str(out_png),
        ],
    )
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout[r.stdout.index("{") :])
    assert res["n"] == 3
    perfect = next(m for m in res["models"] if m["model"] == "perfect")
    assert perfect["fbeta_max"] == pytest.approx(1.0) and perfect["mae"] == pytest.approx(0.0)
    full = json.loads(out_json.read_text())
    assert len(full["models"][0]["precision"]) == 256
    assert cv2.imread(str(out_png)) is not None


def test_eval_saliency_cli_pred_gt_still_works(tmp_path):
    import app.cli as appcli

    _, masks = _folder(tmp_path)
    r = CliRunner().invoke(appcli.cli, ["eval", "saliency", "--pred", str(masks), "--gt", str(masks)])
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    assert res["fbeta_max"] == pytest.approx(1.0) and res["mae"] == pytest.approx(0.0)
    r = CliRunner().invoke(appcli.cli, ["eval", "saliency", "--gt", str(masks)])
    assert r.exit_code != 0
