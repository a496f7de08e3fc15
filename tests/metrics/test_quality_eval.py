"""`seascope eval quality`: AUC, Youden threshold, distribution plot; E-Light scores in [0, 1]."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from app.metrics.quality_eval import auc, distribution_plot, evaluate_scorers, youden_threshold


def test_auc_known_values():
    assert auc([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]) == pytest.approx(0.75)  # sklearn's documented example
    assert auc([1, 2, 3, 4], [0, 0, 1, 1]) == 1.0
    assert auc([4, 3, 2, 1], [0, 0, 1, 1]) == 0.0
    assert auc([1, 1, 1, 1], [0, 1, 0, 1]) == 0.5  # ties count one half
    assert auc([0, 1, 1, 2], [0, 0, 1, 1]) == pytest.approx(0.875)
    with pytest.raises(ValueError):
        auc([1, 2], [1, 1])


def test_youden_threshold():
    t = youden_threshold([0.1, 0.2, 0.3, 0.6, 0.7, 0.9], [0, 0, 0, 1, 1, 1])
    assert 0.3 < t["threshold"] < 0.6 and t["j"] == 1.0 and t["tpr"] == 1.0 and t["fpr"] == 0.0
    t = youden_threshold([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1])
    assert t["j"] == pytest.approx(0.5)


def _folders(tmp_path):
    bad, good = tmp_path / "distorted", tmp_path / "reference"
    bad.mkdir()
    good.mkdir()
    rng = np.random.default_rng(0)
    for i in range(4):
        g = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
        b = (g * 0.3 + np.array([0, 80, 90])).astype(np.uint8)  # low contrast, blue-green cast
        cv2.imwrite(str(good / f"{i}.png"), g)
        cv2.imwrite(str(bad / f"{i}.png"), b)
    return bad, good


def test_evaluate_scorers_and_plot(tmp_path):
    bad, good = _folders(tmp_path)
    rep = evaluate_scorers({"std": lambda im: float(im.std()), "broken": lambda im: 1 / 0}, bad, good)
    std, broken = rep.scores
    assert std.auc == 1.0 and std.youden_j == 1.0 and len(std.distorted) == 4 and len(std.good) == 4
    assert broken.status.startswith("error") and broken.auc is None
    png = distribution_plot(rep, tmp_path / "d.png")
    img = cv2.imread(str(png))
    assert img.shape[1] == 2 * 360 and img.shape[0] == 280


def test_eval_quality_cli(tmp_path, monkeypatch):
    import app.cli as appcli
    from app.inference.registry import Registry

    bad, good = _folders(tmp_path)
    monkeypatch.setattr(appcli, "_registry", lambda: Registry(builtin=False))
    r = CliRunner().invoke(
        appcli.cli,
        [
            "eval",
            "quality",
            "--distorted",
            str(bad),
            "--good",
            str(good),
            "--plot",
            str(tmp_path / "p.png"),
            "--json",
            str(tmp_path / "q.json"),
        ],
    )
    assert r.exit_code == 0, r.output
    rep = json.loads((tmp_path / "q.json").read_text())
    assert [s["name"] for s in rep["scores"]] == ["uiqm", "uicm"]  # no e-light registered here
    assert all(0.0 <= s["auc"] <= 1.0 for s in rep["scores"])
    assert (tmp_path / "p.png").is_file()


def test_e_light_network_score_in_unit_interval():
    torch = pytest.importorskip("torch")
    from training.models.e_light import ELight, ELightExport, entangled_bce

    torch.manual_seed(0)
    e = ELight().eval()
    x = torch.rand(3, 3, 128, 128) * 2 - 1
    s = e.score(x)
    assert s.shape == (3,) and bool(((s >= 0) & (s <= 1)).all())
    q = ELightExport(e)(torch.rand(2, 3, 150, 210) * 2 - 1)  # any size in, (N, 1) out
    assert q.shape == (2, 1) and bool(((q >= 0) & (q <= 1)).all())
    # the entangled loss trains E only: D's output is detached
    d_leaf = torch.rand(3, 1, 8, 8, requires_grad=True)
    e.train()
    loss = entangled_bce(e(x), d_leaf * 1.4 - 0.2)  # LSGAN outputs outside [0, 1] are clipped
    loss.backward()
    assert d_leaf.grad is None
    assert any(p.grad is not None for p in e.parameters())


def test_shipped_e_light_scores_in_unit_interval():
    from app.inference.registry import SHIPPED_MODELS_DIR, Registry

    if not (SHIPPED_MODELS_DIR / "e-light" / "card.json").is_file():
        pytest.skip("E-Light not shipped")
    reg = Registry()
    card = reg.card("e-light")
    assert card.task == "quality" and card.output("quality").kind == "scalar"
    m = reg.get("e-light")
    rng = np.random.default_rng(0)
    for shape in ((240, 320, 3), (64, 64, 3), (480, 640, 3)):
        q = m.predict((rng.random(shape) * 255).astype(np.uint8))["quality"]
        assert isinstance(q, float) and 0.0 <= q <= 1.0
