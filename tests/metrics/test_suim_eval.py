"""`seascope eval suim`: SUIM per-class F / IoU / mIoU on a tiny synthetic folder."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel
from app.inference.registry import Registry
from app.metrics.segmentation import suim_to_rgb
from app.metrics.suim_eval import evaluate_models, format_table, pair_folder, score_label_maps


def _folder(tmp_path):
    imgs, masks = tmp_path / "images", tmp_path / "masks"
    imgs.mkdir()
    masks.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        lab = np.zeros((40, 56), np.uint8)
        for c in range(1, 8):
            y, x = int(rng.integers(0, 30)), int(rng.integers(0, 46))
            lab[y : y + 10, x : x + 10] = c
        rgb = suim_to_rgb(lab)
        # the "image" is the mask itself so that a perfect model can exist; masks are BMP like SUIM
        cv2.imwrite(str(imgs / f"im{i}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(masks / f"im{i}.bmp"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return imgs, masks


def _registry():
    reg = Registry(builtin=False)
    fns = {
        "perfect": lambda img, classes=8, threshold=0.5: {"mask": ((img >= 128) * 255).astype(np.uint8)},
        "background": lambda img, classes=8, threshold=0.5: {"mask": np.zeros_like(img)},
    }
    for mid, fn in fns.items():
        card = ModelCard(
            id=mid,
            name=mid,
            task="segment",
            kind="classical",
            params={"classes": 8, "threshold": 0.5},
            outputs=[OutputSpec(name="mask", kind="mask", shape="(H, W, 3)")],
        )
        reg.register(card, (lambda c=card, f=fn: FunctionModel(c, f)))
    return reg


def test_score_label_maps_known_values():
    gt = np.array([[0, 1, 1, 6]], np.uint8)
    pred = np.array([[0, 1, 6, 6]], np.uint8)
    r = score_label_maps([pred], [gt], 8)
    per = {c.code: c for c in r["per_class"]}
    assert per["HD"].f_score == pytest.approx(2 / 3) and per["HD"].iou == pytest.approx(0.5)
    assert per["FV"].f_score == pytest.approx(2 / 3) and per["FV"].iou == pytest.approx(0.5)
    assert per["BW"].iou == 1.0 and per["PF"].iou is None
    assert r["miou"] == pytest.approx((1 + 0.5 + 0.5) / 3)
    assert r["pixel_accuracy"] == pytest.approx(0.75)
    r5 = score_label_maps([np.array([[2, 7]], np.uint8)], [np.array([[0, 0]], np.uint8)], 5)
    assert [c.code for c in r5["per_class"]] == ["HD", "WR", "RO", "RI", "FV"]
    assert r5["pixel_accuracy"] == 1.0 and r5["miou"] is None  # PF/SR count as background
    with pytest.raises(ValueError):
        score_label_maps([gt], [gt], 6)


def test_perfect_and_background_models(tmp_path):
    imgs, masks = _folder(tmp_path)
    assert len(pair_folder(imgs, masks)) == 3
    for classes in (5, 8):
        perfect, bg = evaluate_models(_registry(), ["perfect", "background"], imgs, masks, classes)
        assert perfect.miou == pytest.approx(1.0) and perfect.mean_f == pytest.approx(1.0)
        assert perfect.saliency_f == pytest.approx(1.0)
        assert all(c.f_score == pytest.approx(1.0) for c in perfect.per_class)
        assert all(c.iou == 0.0 for c in bg.per_class if c.code != "BW")
        assert "perfect" in format_table([perfect, bg])


def test_eval_suim_cli(tmp_path, monkeypatch):
    import app.cli as appcli

    imgs, masks = _folder(tmp_path)
    monkeypatch.setattr(appcli, "_registry", _registry)
    out = tmp_path / "r.json"
    r = CliRunner().invoke(
        appcli.cli,
        [
            "eval",
            "suim",
            "--model",
            "perfect",
            "--classes",
            "5",
            "--images",
            str(imgs),
            "--masks",
            str(masks),
            "--json",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    res = json.loads(out.read_text())
    assert res[0]["model"] == "perfect" and res[0]["classes"] == 5 and res[0]["miou"] == pytest.approx(1.0)
    assert [c["code"] for c in res[0]["per_class"]] == ["HD", "WR", "RO", "RI", "FV"]
    r = CliRunner().invoke(
        appcli.cli,
        ["eval", "suim", "--model", "perfect", "--classes", "4", "--images", str(imgs), "--masks", str(masks)],
    )
    assert r.exit_code == 2
    r = CliRunner().invoke(
        appcli.cli, ["eval", "suim", "--model", "perfect", "--images", str(tmp_path / "nope"), "--masks", str(masks)]
    )
    assert r.exit_code == 2
