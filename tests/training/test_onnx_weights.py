"""`--init model.onnx`: a shipped model's weights are read back exactly from its ONNX file."""

import numpy as np
import pytest
import torch

from training.export import export_onnx, to_fp16_storage, to_int8
from training.onnx_weights import onnx_state_dict
from training.zoo import build


def _trained_like(seed: int = 0):
    torch.manual_seed(seed)
    net = build("funie-gan", 0.25, residual=True)
    with torch.no_grad():  # non-trivial weights and BatchNorm statistics, as after training
        for p in net.parameters():
            p.normal_(0, 0.05)
        for name, b in net.named_buffers():
            if name.endswith("running_var"):
                b.uniform_(0.5, 2.0)
            elif name.endswith("running_mean"):
                b.normal_(0, 0.3)
    return net.eval()


def test_fp32_export_round_trips_every_tensor(tmp_path):
    net = _trained_like()
    path = export_onnx(net, "funie-gan", tmp_path / "m.onnx")
    sd = onnx_state_dict(path)
    own = {k: v for k, v in net.state_dict().items() if not k.endswith("num_batches_tracked")}
    assert set(own) == set(sd)
    for k, v in own.items():
        assert torch.equal(sd[k], v), k
    fresh = build("funie-gan", 0.25, residual=True)
    fresh.load_state_dict(sd, strict=False)
    fresh.eval()
    x = torch.rand(1, 3, 256, 256) * 2 - 1
    with torch.no_grad():
        assert torch.equal(fresh(x), net(x))


def test_fp16_storage_reads_back_as_rounded_float32(tmp_path):
    net = _trained_like(1)
    p32 = export_onnx(net, "funie-gan", tmp_path / "m.onnx")
    sd = onnx_state_dict(to_fp16_storage(p32, tmp_path / "m16.onnx"))
    w = net.state_dict()["e1.conv.1.weight"]
    assert sd["e1.conv.1.weight"].dtype == torch.float32
    assert torch.equal(sd["e1.conv.1.weight"], w.half().float())
    assert not any("__fp16" in k for k in sd)


def test_int8_model_is_refused(tmp_path):
    net = _trained_like(2)
    p32 = export_onnx(net, "funie-gan", tmp_path / "m.onnx")
    frames = [np.random.default_rng(k).uniform(-1, 1, (1, 3, 256, 256)).astype(np.float32) for k in range(2)]
    p8 = to_int8(p32, tmp_path / "m8.onnx", frames)
    with pytest.raises(ValueError, match="quantised"):
        onnx_state_dict(p8)
