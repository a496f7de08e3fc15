"""Shared helpers: Keras-'same' padding, width multipliers, parameter counts."""

from __future__ import annotations

import math

from torch import nn


def ch(c: int, width: float) -> int:
    """Channel count `c` scaled by the width multiplier (at least 4, multiple of 4 when narrowed)."""
    if width == 1.0:
        return c
    return max(4, int(round(c * width / 4.0)) * 4)


def keras_same_pad(size: int, k: int, s: int) -> tuple[int, int]:
    """TF/Keras 'same' padding (before, after) for one axis: out = ceil(in/s), extra pixel after."""
    out = math.ceil(size / s)
    total = max((out - 1) * s + k - size, 0)
    return total // 2, total - total // 2


def same_conv(cin: int, cout: int, k: int, s: int = 1, size: int = 256, bias: bool = True) -> nn.Sequential:
    """Explicit ZeroPad2d + 'valid' Conv2d reproducing Keras 'same' for an even-sized input `size`.

    For stride 1 the padding does not depend on the size; for stride 2 it is the even-size case of
    architectures.md §1.2 (the nets using it run at fixed, even sizes).
    """
    before, after = keras_same_pad(size, k, s)
    return nn.Sequential(nn.ZeroPad2d((before, after, before, after)), nn.Conv2d(cin, cout, k, s, 0, bias=bias))


def count_params(module: nn.Module, buffers: bool = True) -> int:
    """Keras-style total: parameters + BatchNorm moving mean/variance (not num_batches_tracked)."""
    n = sum(p.numel() for p in module.parameters())
    if buffers:
        n += sum(b.numel() for name, b in module.named_buffers() if name.endswith(("running_mean", "running_var")))
    return n


def init_normal(module: nn.Module) -> None:
    """The authors' PyTorch init: conv N(0, 0.02), BN weight N(1, 0.02), BN bias 0."""
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
            nn.init.normal_(m.weight, 0.0, 0.02)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.BatchNorm2d):
            nn.init.normal_(m.weight, 1.0, 0.02)
            nn.init.zeros_(m.bias)
