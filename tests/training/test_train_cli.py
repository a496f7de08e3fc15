import csv
import json

import pytest

torch = pytest.importorskip("torch")

from training.cli import train  # noqa: E402


def test_train_smoke_and_resume(tmp_path, monkeypatch):
    monkeypatch.setenv("SEASCOPE_SYNTH_N", "6")
    out = tmp_path / "run"
    kw = dict(
        batch=2,
        patch=16,
        data="synth",
        out=out,
        seed=0,
        bf16=False,
        vgg_weights=None,
        val_every=0,
        width=0.25,
        lr=0.0,
        init=None,
        adv_weight=-1.0,
        ckpt_every=2,
        threads=1,
        max_minutes=0.0,
        interp_init=True,
        residual=False,
        content_weight=-1.0,
        substitute="ssim+grad",
        warmup=-1,
        ema=0.0,
        identity_weight=0.4,
        shallow="mild",
    )
    train("srdrm-2x", steps=2, resume=False, **kw)
    assert (out / "ckpt.pt").exists() and (out / "final.pt").exists() and (out / "loss.png").exists()
    train("srdrm-2x", steps=4, resume=True, **kw)
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4]
    assert json.loads((out / "log.json").read_text())["steps"] == 4
    ck = torch.load(out / "ckpt.pt", map_location="cpu", weights_only=False)
    assert ck["step"] == 4 and "np_rng" in ck and "opt_g" in ck


@pytest.mark.parametrize(
    "model,patch",
    [("funie-gan", 32), ("funie-gan-up", 32), ("srdrm-gan-2x", 16), ("deep-sesr-4x", 8), ("deep-sesr-2x-2d", 8)],
)
def test_train_loop_smoke_for_every_family(tmp_path, monkeypatch, model, patch):
    monkeypatch.setenv("SEASCOPE_SYNTH_N", "4")
    out = tmp_path / model
    train(
        model,
        steps=2,
        batch=2,
        patch=patch,
        resume=False,
        data="synth",
        out=out,
        seed=0,
        bf16=False,
        vgg_weights=None,
        val_every=0,
        width=0.25,
        lr=0.0,
        init=None,
        adv_weight=-1.0,
        ckpt_every=2,
        threads=1,
        max_minutes=0.0,
        interp_init=True,
        residual=False,
        content_weight=-1.0,
        substitute="ssim+grad",
        warmup=-1,
        ema=0.0,
        identity_weight=0.4,
        shallow="mild",
    )
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert len(rows) == 2 and all(float(r["total"]) == float(r["total"]) for r in rows)
    if model != "deep-sesr-4x" and model != "deep-sesr-2x-2d":
        assert rows[-1].get("d") not in (None, "")  # the adversarial branch ran


def test_fine_tune_from_init_with_weight_averaging(tmp_path, monkeypatch):
    """--init (+ kernel padding into SRDRM-GAN), warm-up and --ema: final.pt holds the average and the raw
    last iterate; a resumed run keeps the average."""
    monkeypatch.setenv("SEASCOPE_SYNTH_N", "4")
    kw = dict(
        batch=2,
        patch=16,
        data="synth",
        seed=0,
        bf16=False,
        vgg_weights=None,
        val_every=0,
        width=0.25,
        lr=0.0,
        adv_weight=-1.0,
        ckpt_every=1,
        threads=1,
        max_minutes=0.0,
        interp_init=True,
        residual=True,
        content_weight=-1.0,
        substitute="ssim",
        warmup=-1,
        identity_weight=0.4,
        shallow="mild",
    )
    base = tmp_path / "base"
    train("srdrm-2x", steps=1, resume=False, out=base, init=None, ema=0.0, **kw)
    out = tmp_path / "gan"
    train("srdrm-gan-2x", steps=2, resume=False, out=out, init=base / "final.pt", ema=0.5, **kw)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["warmup"] == 50 and cfg["ema"] == 0.5 and cfg["content"] == "substitute: (1-SSIM)"
    fin = torch.load(out / "final.pt", map_location="cpu", weights_only=False)
    assert set(fin) >= {"model", "model_raw"}
    ow = [
        k
        for k in fin["model"]
        if k.endswith("weight") and fin["model"][k].dim() == 4 and fin["model"][k].shape[-1] == 9
    ]
    assert ow  # the 9x9 output conv exists and came through
    train("srdrm-gan-2x", steps=3, resume=True, out=out, init=None, ema=0.5, **kw)
    ck = torch.load(out / "ckpt.pt", map_location="cpu", weights_only=False)
    assert ck["step"] == 3 and ck["ema"] is not None


def test_fine_tune_from_a_shipped_onnx_model(tmp_path, monkeypatch):
    """--init model.onnx: training continues from the exported weights (warm-up keeps the first step small)."""
    from training.export import export_onnx, load_trained

    monkeypatch.setenv("SEASCOPE_SYNTH_N", "4")
    kw = dict(
        batch=2,
        patch=32,
        data="synth",
        seed=0,
        bf16=False,
        vgg_weights=None,
        val_every=0,
        width=0.25,
        lr=0.0,
        adv_weight=0.0,
        ckpt_every=1,
        threads=1,
        max_minutes=0.0,
        interp_init=True,
        residual=True,
        content_weight=-1.0,
        substitute="ssim",
        warmup=-1,
        identity_weight=0.4,
        shallow="mild",
        resume=False,
    )
    train("funie-gan", steps=2, out=tmp_path / "base", init=None, ema=0.0, **kw)
    net, _ = load_trained("funie-gan", tmp_path / "base" / "final.pt")
    onnx_path = export_onnx(net, "funie-gan", tmp_path / "shipped" / "model.onnx")
    train("funie-gan", steps=1, out=tmp_path / "ft", init=onnx_path, ema=0.0, **kw)
    ref = net.state_dict()
    fin = torch.load(tmp_path / "ft" / "final.pt", map_location="cpu", weights_only=False)["model"]
    w = "d1.conv.weight"
    assert not torch.allclose(ref[w], torch.zeros_like(ref[w]))
    assert torch.allclose(fin[w], ref[w], atol=2e-4)  # one warm-up step (lr/50) away from the exported weights
    fresh = torch.load(tmp_path / "base" / "final.pt", map_location="cpu", weights_only=False)["model"]
    assert torch.equal(fresh[w], ref[w])


def test_init_from_onnx_warns_about_layers_folded_by_the_export(tmp_path, monkeypatch, capsys):
    """Deep SESR's conv → BatchNorm pairs are fused by the ONNX export: --init says which tensors are missing."""
    from training.export import export_onnx, load_trained

    monkeypatch.setenv("SEASCOPE_SYNTH_N", "4")
    kw = dict(
        batch=2,
        patch=8,
        data="synth",
        seed=0,
        bf16=False,
        vgg_weights=None,
        val_every=0,
        width=0.25,
        lr=0.0,
        adv_weight=0.0,
        ckpt_every=1,
        threads=1,
        max_minutes=0.0,
        interp_init=True,
        residual=True,
        content_weight=-1.0,
        substitute="ssim",
        warmup=-1,
        identity_weight=0.4,
        shallow="mild",
        resume=False,
        ema=0.0,
    )
    train("deep-sesr-2x", steps=1, out=tmp_path / "base", init=None, **kw)
    net, _ = load_trained("deep-sesr-2x", tmp_path / "base" / "final.pt")
    onnx_path = export_onnx(net, "deep-sesr-2x", tmp_path / "m.onnx")
    capsys.readouterr()
    train("deep-sesr-2x", steps=1, out=tmp_path / "ft", init=onnx_path, **kw)
    out = capsys.readouterr()
    assert "initialised" in out.out
    assert "BatchNorm folded" in out.err
