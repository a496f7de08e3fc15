import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from training import export as ex  # noqa: E402
from training.zoo import build, inference_module  # noqa: E402


def _save(tmp_path, model_id, width, **kw):
    torch.manual_seed(0)
    net = build(model_id, width, **kw) if kw else build(model_id, width)
    # non-trivial BN statistics so the export has to carry them
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.1, 0.1)
            m.running_var.uniform_(0.5, 1.5)
    p = tmp_path / f"{model_id}.pt"
    torch.save({"model": net.state_dict(), "config": {"width": width}}, p)
    return p


@pytest.mark.parametrize(
    "model_id,shape",
    [
        ("srdrm-2x", (1, 3, 21, 17)),
        ("deep-sesr-2x", (1, 3, 15, 19)),
        ("funie-gan", (1, 3, 256, 256)),
        ("deep-sesr-3x", (1, 3, 10, 12)),
    ],
)
def test_onnx_export_matches_torch(tmp_path, model_id, shape):
    p = _save(tmp_path, model_id, 0.25)
    net, _ = ex.load_trained(model_id, p)
    onnx_path = ex.export_onnx(net, model_id, tmp_path / "m.onnx")
    x = np.random.default_rng(0).uniform(-1, 1, shape).astype(np.float32)
    with torch.no_grad():
        ref = net(torch.from_numpy(x))
    ref = ref if isinstance(ref, tuple) else (ref,)
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    outs = sess.run(None, {"input": x})
    assert [o.name for o in sess.get_outputs()] == ex.output_names(model_id)
    for a, b in zip(outs, ref):
        assert a.shape == tuple(b.shape)
        assert np.abs(a - b.numpy()).max() < 1e-4
    import onnx

    assert onnx.load(str(onnx_path)).opset_import[0].version == 17


def test_fp16_storage_variant_is_close_and_half_the_size(tmp_path):
    p = _save(tmp_path, "srdrm-2x", 0.25)
    net, _ = ex.load_trained("srdrm-2x", p)
    f32 = ex.export_onnx(net, "srdrm-2x", tmp_path / "m.onnx")
    f16 = ex.to_fp16_storage(f32, tmp_path / "m16.onnx")
    assert f16.stat().st_size < 0.6 * f32.stat().st_size
    x = np.random.default_rng(1).uniform(-1, 1, (1, 3, 16, 16)).astype(np.float32)
    a = ort.InferenceSession(str(f32), providers=["CPUExecutionProvider"]).run(None, {"input": x})[0]
    b = ort.InferenceSession(str(f16), providers=["CPUExecutionProvider"]).run(None, {"input": x})[0]
    assert np.abs(a - b).max() < 2e-2


def test_inference_module_of_unpaired_is_forward_generator():
    m = build("funie-gan-up", 0.25)
    assert inference_module("funie-gan-up", m) is m.g_f


def test_reduced_precision_ships_only_if_the_eval_metrics_hold():
    from training.finalize import keeps_quality

    fp32 = {"psnr": 23.17, "ssim": 0.739}
    assert keeps_quality({"psnr": 23.14, "ssim": 0.738}, fp32)
    assert not keeps_quality({"psnr": 23.05, "ssim": 0.7356}, fp32)  # FUnIE-GAN's int8 file: −0.12 dB
    assert not keeps_quality({"psnr": 23.20, "ssim": 0.734}, fp32)  # SSIM lost


def test_install_writes_the_variant_and_a_card_that_names_it(tmp_path, monkeypatch):
    """finalize installs one exported variant after another (the precision guard): each install leaves
    model.onnx = that variant's file and a card whose sha256 / precision describe it."""
    import json

    from app.store.files import sha256_file

    torch.manual_seed(0)
    net = build("funie-gan", 0.25, residual=True)
    weights = tmp_path / "final.pt"
    torch.save({"model": net.state_dict(), "config": {"width": 0.25, "residual": True}}, weights)
    monkeypatch.setattr(ex, "MODELS_DIR", tmp_path / "models")
    res, best, variants, cfg = ex.export_all_variants("funie-gan", weights, tmp_path / "work")
    assert best in variants and {"fp32", "fp16"} <= set(variants)
    for precision in ("fp16", "fp32"):
        d = ex.install("funie-gan", weights, cfg, res, precision, variants[precision])
        card = json.loads((d / "card.json").read_text())
        assert card["weights"]["precision"] == precision
        assert card["weights"]["sha256"] == sha256_file(d / "model.onnx") == sha256_file(variants[precision])
