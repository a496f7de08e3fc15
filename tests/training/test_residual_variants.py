"""Global-skip variants (`--residual`): they start exactly at the identity / bicubic path and
export to ONNX with the same numbers."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from training.zoo import build  # noqa: E402


def _rand(shape, seed=0):
    return torch.from_numpy(np.random.default_rng(seed).uniform(-1, 1, shape).astype(np.float32))


def test_funie_residual_starts_as_identity():
    net = build("funie-gan", 0.25, residual=True)
    net.zero_output()
    x = _rand((2, 3, 64, 64))
    with torch.no_grad():
        assert torch.equal(net.eval()(x), x)
    assert torch.tanh(torch.zeros(1)).item() == 0.0  # the published head would output a flat grey image
    assert not torch.equal(build("funie-gan", 0.25).eval()(x), x)


@pytest.mark.parametrize("model_id,scale", [("srdrm-2x", 2), ("srdrm-4x", 4), ("srdrm-8x", 8)])
def test_srdrm_residual_starts_as_bicubic(model_id, scale):
    net = build(model_id, 0.25, residual=True).eval()
    net.zero_output()
    x = _rand((1, 3, 9, 13))
    with torch.no_grad():
        y = net(x)
    bic = torch.nn.functional.interpolate(x, scale_factor=scale, mode="bicubic", align_corners=False).clamp(-1, 1)
    assert y.shape == (1, 3, 9 * scale, 13 * scale)
    assert torch.allclose(y, bic, atol=1e-6)


def test_deep_sesr_residual_starts_at_input_and_bicubic():
    net = build("deep-sesr-2x", 0.25, residual=True).eval()
    net.zero_output()
    x = _rand((1, 3, 16, 20))
    with torch.no_grad():
        lr, sr, sal = net(x)
    assert torch.equal(lr, x)
    bic = torch.nn.functional.interpolate(x, scale_factor=2, mode="bicubic", align_corners=False).clamp(-1, 1)
    assert torch.allclose(sr, bic, atol=1e-6)
    assert sal.shape == (1, 1, 16, 20) and float(sal.min()) >= 0 and float(sal.max()) <= 1


def test_residual_srdrm_onnx_matches_torch_at_any_size(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    from training.export import export_onnx

    net = build("srdrm-4x", 0.25, residual=True).eval()
    with torch.no_grad():  # non-zero head: the learned detail must survive export too
        net.out.weight.normal_(0, 0.01)
    p = export_onnx(net, "srdrm-4x", tmp_path / "m.onnx")
    x = _rand((1, 3, 30, 22), seed=3)
    s = ort.InferenceSession(str(p), providers=["CPUExecutionProvider"])
    got = s.run(None, {"input": x.numpy()})[0]
    with torch.no_grad():
        ref = net(x).numpy()
    assert got.shape == (1, 3, 120, 88)
    assert np.abs(got - ref).max() < 1e-4
