import csv
import json

import pytest

torch = pytest.importorskip("torch")

from training.cli import train  # noqa: E402


def test_train_smoke_and_resume(tmp_path, monkeypatch):
    monkeypatch.setenv("SEASCOPE_SYNTH_N", "6")
    out = tmp_path / "run"
    kw = dict(batch=2, patch=16, data="synth", out=out, seed=0, bf16=False, vgg_weights=None, val_every=0,
              width=0.25, lr=0.0, init=None, adv_weight=-1.0, ckpt_every=2, threads=1, max_minutes=0.0, interp_init=True,
              residual=False, content_weight=-1.0)
    train("srdrm-2x", steps=2, resume=False, **kw)
    assert (out / "ckpt.pt").exists() and (out / "final.pt").exists() and (out / "loss.png").exists()
    train("srdrm-2x", steps=4, resume=True, **kw)
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4]
    assert json.loads((out / "log.json").read_text())["steps"] == 4
    ck = torch.load(out / "ckpt.pt", map_location="cpu", weights_only=False)
    assert ck["step"] == 4 and "np_rng" in ck and "opt_g" in ck


@pytest.mark.parametrize("model,patch", [("funie-gan", 32), ("funie-gan-up", 32), ("srdrm-gan-2x", 16),
                                         ("deep-sesr-4x", 8), ("deep-sesr-2x-2d", 8)])
def test_train_loop_smoke_for_every_family(tmp_path, monkeypatch, model, patch):
    monkeypatch.setenv("SEASCOPE_SYNTH_N", "4")
    out = tmp_path / model
    train(model, steps=2, batch=2, patch=patch, resume=False, data="synth", out=out, seed=0, bf16=False,
          vgg_weights=None, val_every=0, width=0.25, lr=0.0, init=None, adv_weight=-1.0, ckpt_every=2,
          threads=1, max_minutes=0.0, interp_init=True, residual=False, content_weight=-1.0)
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert len(rows) == 2 and all(float(r["total"]) == float(r["total"]) for r in rows)
    if model != "deep-sesr-4x" and model != "deep-sesr-2x-2d":
        assert rows[-1].get("d") not in (None, "")  # the adversarial branch ran
