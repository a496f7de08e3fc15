"""E-Light's ranking objective (RUIE grades A > … > E, EUVP reference > distorted): split, loss, metrics, run."""

import hashlib
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

torch = pytest.importorskip("torch")

from training import elight_train as et  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _tree(root: Path, per_grade: int = 10, pairs: int = 30) -> Path:
    """RUIE-like grades (A bright and contrasted … E flat and dark) and EUVP-like pairs."""
    rng = np.random.default_rng(0)
    for gi, g in enumerate(et.GRADES):
        d = root / "ruie" / "uiqs" / g
        d.mkdir(parents=True)
        for i in range(per_grade):
            tex = rng.random((48, 64, 1))
            img = (40 + (200 - 40 * gi) * tex) * np.array([1.0 - 0.15 * gi, 1.0, 1.0])
            Image.fromarray(np.clip(img, 0, 255).astype(np.uint8)).save(d / f"{g}_{i:03d}.png")
    for sub in ("distorted", "reference"):
        (root / "euvp_dark" / sub).mkdir(parents=True)
    for i in range(pairs):
        ref = (rng.random((40, 40, 3)) * 255).astype(np.uint8)
        dist = (ref * 0.3 + 60).astype(np.uint8)
        Image.fromarray(ref).save(root / "euvp_dark" / "reference" / f"p{i}.png")
        Image.fromarray(dist).save(root / "euvp_dark" / "distorted" / f"p{i}.png")
    return root


def test_splits_follow_the_md5_rules_and_are_disjoint(tmp_path):
    root = _tree(tmp_path)
    tr, ho = et.rank_files(root, heldout=False), et.rank_files(root, heldout=True)
    for g in et.GRADES:
        names = {p.stem for p in tr["ruie"][g]} | {p.stem for p in ho["ruie"][g]}
        assert len(names) == 10 and not {p.stem for p in tr["ruie"][g]} & {p.stem for p in ho["ruie"][g]}
        assert all(int(hashlib.md5(p.stem.encode()).hexdigest(), 16) % 5 == 0 for p in ho["ruie"][g])
    assert len(tr["euvp"]) + len(ho["euvp"]) == 30 and ho["euvp"] and ho["ruie"]["A"] and ho["ruie"]["E"]
    assert all(int(hashlib.md5(d.stem.encode()).hexdigest(), 16) % 10 == 0 for d, _ in ho["euvp"])
    assert all(d.name == r.name for d, r in tr["euvp"])


def test_rank_loss_values_and_direction():
    z = torch.zeros(3)
    # two graded pairs (A>B, A>C, B>C) at equal scores: each softplus(0) = ln 2
    assert float(et.rank_loss(z, torch.tensor([0, 1, 2]))) == pytest.approx(math.log(2))
    good = et.rank_loss(torch.tensor([3.0, 0.0, -3.0]), torch.tensor([0, 1, 2]))
    bad = et.rank_loss(torch.tensor([-3.0, 0.0, 3.0]), torch.tensor([0, 1, 2]))
    assert float(good) < 0.2 < 2.0 < float(bad)
    # EUVP pairs only (no grades): reference index 1 better than distorted index 0
    z = torch.tensor([1.0, -1.0])
    v = et.rank_loss(z, torch.tensor([-1, -1]), torch.tensor([1]), torch.tensor([0]))
    assert float(v) == pytest.approx(math.log1p(math.exp(2.0)))
    # gradients push the better one up, the worse one down
    z = torch.zeros(2, requires_grad=True)
    et.rank_loss(z, torch.tensor([-1, -1]), torch.tensor([1]), torch.tensor([0])).backward()
    assert z.grad[1] < 0 < z.grad[0]


def test_rank_metrics_known_case():
    s = {
        "A": [0.9, 0.8],
        "B": [0.7],
        "C": [0.5],
        "D": [0.3],
        "E": [0.1, 0.2],
        "euvp_distorted": [0.2, 0.6],
        "euvp_reference": [0.4, 0.5],
    }
    m = et.rank_metrics(s)
    assert m["auc_a_over_e"] == 1.0 and m["auc_ab_over_de"] == 1.0
    assert m["euvp_pair_accuracy"] == 0.5 and m["euvp_auc"] == 0.5
    g = m["gate"]
    assert 0.0 < g["threshold"] < 1.0 and g["youden_j"] == pytest.approx(g["tpr"] - g["fpr"])


def test_onnx_weights_are_read_back_exactly():
    import onnxruntime as ort

    path = ROOT / "app" / "models" / "e-light" / "model.onnx"
    if not path.exists():
        pytest.skip("no shipped E-Light")
    f = et.torch_scorer(et.elight_from_onnx(path))
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    img = (np.random.default_rng(1).random((90, 120, 3)) * 255).astype(np.uint8)
    x = (img.astype(np.float32) / 127.5 - 1.0).transpose(2, 0, 1)[None]
    assert f(img) == pytest.approx(float(sess.run(None, {sess.get_inputs()[0].name: x})[0].ravel()[0]), abs=1e-5)


def test_short_run_checkpoints_resumes_and_ships(tmp_path):
    root = _tree(tmp_path / "data")
    out = tmp_path / "run"
    kw = dict(
        per_grade=2,
        pairs=2,
        lr=1e-3,
        e_width=0.25,
        anchor=0.1,
        init_e=None,
        out=out,
        data_root=root,
        seed=0,
        max_minutes=0,
        threads=1,
        ckpt_every=2,
        val_every=2,
    )
    res = et.train_rank(steps=3, resume=False, **kw)
    for f in ("ckpt.pt", "best.pt", "final.pt", "val.json", "log.csv", "val.csv"):
        assert (out / f).exists(), f
    assert torch.load(out / "ckpt.pt", weights_only=False)["step"] == 3
    assert res["best"]["step"] in (0, 2, 3) and res["best"]["metrics"]["auc_a_over_e"] is not None
    res = et.train_rank(steps=5, resume=True, **kw)
    assert torch.load(out / "ckpt.pt", weights_only=False)["step"] == 5
    steps = [int(line.split(",")[0]) for line in (out / "log.csv").read_text().splitlines()[1:]]
    assert steps == [1, 2, 3, 4, 5]  # resumed, not restarted
    # final.pt is the best weights in the format the exporter reads
    net = et.load_elight(out / "final.pt")
    assert et.torch_scorer(net)(np.zeros((30, 40, 3), np.uint8)) >= 0.0
    models = tmp_path / "models"
    (models / "e-light").mkdir(parents=True)
    shutil.copy(ROOT / "app" / "models" / "e-light" / "card.json", models / "e-light" / "card.json")
    folder = et.ship(out / "final.pt", models)
    card = json.loads((folder / "card.json").read_text())
    assert card["training"]["objective"] == "rank" and (folder / "model.onnx").exists()
    assert any("ranking" in d for d in card["deviations"])
    m = et.rank_metrics(et.score_heldout(et.torch_scorer(net), root))
    et.record_heldout(m, "final.pt", models)
    card = json.loads((folder / "card.json").read_text())
    assert card["metrics"]["ruie_heldout"]["auc_a_over_e"] == m["auc_a_over_e"]
    assert card["operating_threshold"]["youden_j"] == round(m["gate"]["threshold"], 4)
    from app.inference.card import ModelCard

    ModelCard.model_validate(card)  # the gate still reads the card
