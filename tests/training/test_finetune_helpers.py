"""Fine-tuning helpers of `seascope train`: kernel padding for --init, weight averaging (--ema)."""

import torch
from torch import nn

from training.cli import ema_update, pad_kernel


def test_padded_kernel_computes_the_same_convolution():
    small = nn.Conv2d(4, 3, 5, padding=2)
    big = nn.Conv2d(4, 3, 9, padding=4)
    w = pad_kernel(small.weight.data, big.weight.shape)
    assert w.shape == big.weight.shape
    big.weight.data.copy_(w)
    big.bias.data.copy_(small.bias.data)
    x = torch.randn(1, 4, 17, 19)
    assert torch.allclose(small(x), big(x), atol=1e-5)
    assert pad_kernel(small.weight.data, (3, 4, 4, 4)) is None  # smaller target
    assert pad_kernel(small.weight.data, (3, 5, 9, 9)) is None  # other channels
    assert pad_kernel(small.bias.data, (3,)) is None


def test_ema_moves_toward_the_weights_and_copies_buffers():
    net = nn.Sequential(nn.Conv2d(1, 1, 1), nn.BatchNorm2d(1))
    avg = nn.Sequential(nn.Conv2d(1, 1, 1), nn.BatchNorm2d(1))
    with torch.no_grad():
        for p in avg.parameters():
            p.zero_()
        for p in net.parameters():
            p.fill_(1.0)
        net[1].running_mean.fill_(3.0)
    ema_update(avg, net, 0.9)
    assert torch.allclose(avg[0].weight, torch.full_like(avg[0].weight, 0.1))
    ema_update(avg, net, 0.9)
    assert torch.allclose(avg[0].weight, torch.full_like(avg[0].weight, 0.19))
    assert float(avg[1].running_mean) == 3.0
