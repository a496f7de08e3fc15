"""SUIM-Net (Islam 2021, Ch. 8 'Semantic Segmentation of Underwater Imagery', SUIM-Net model;
architectures.md §5): SUIM-Net_RSB (residual skip blocks) and SUIM-Net_VGG (VGG-16 blocks 1–4).

Both take RGB in [0, 1], N×3×H×W, and end in one or more output heads (3×3 conv, logits; apply a
sigmoid per channel for the authors' multi-label maps). Heads:

- ``"c5"``: the published 5-class configuration, channel order **RO, FV, HD, RI, WR** (the order
  of the authors' code, §5); BW/PF/SR are background;
- ``"c8"``: all 8 SUIM classes in index order BW, HD, PF, WR, RO, RI, FV, SR (our addition, softmax
  / cross-entropy — the dissertation evaluates only 5 classes + saliency);
- ``"sal"``: the 1-channel saliency configuration (HD = RO = FV = WR = 1).

`width` scales every channel count (1.0 = published). Parameter counts at width 1 (Keras-style,
incl. BN moving statistics) reproduce the dissertation/architecture numbers — RSB 3,863,941 (5),
3,865,672 (8), 3,861,633 (1); VGG 12,219,525 / 12,224,712 / 12,212,609 — see :func:`param_count`.
BN: eps 1e-3, PyTorch momentum 0.2 (Keras 0.8), one RSB decoder BN at Keras' default 0.99 (§5.2).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .common import ch, count_params

FIVE = ("RO", "FV", "HD", "RI", "WR")  #: 5-class head channel order (authors' code)
FIVE_INDEX = (4, 6, 1, 5, 3)  #: SUIM 8-class index of each 5-class channel
SALIENT = (1, 3, 4, 6)  #: HD, WR, RO, FV — the saliency configuration's positive classes
HEADS = {"c5": 5, "c8": 8, "sal": 1}
INPUT_HW = {"rsb": (240, 320), "vgg": (256, 320)}  #: published input size (H, W)
BN_EPS = 1e-3


def _bn(c: int, keras_momentum: float = 0.8) -> nn.BatchNorm2d:
    return nn.BatchNorm2d(c, eps=BN_EPS, momentum=1.0 - keras_momentum)


class RSB(nn.Module):
    """Residual skip block RSB(k, [f1, f2, f3, f4], stride, skip) (§5.1): 1×1 (stride s) → BN → ReLU →
    k×k 'same' → BN → ReLU → 1×1 → BN; shortcut identity or 1×1 (stride s) → BN; ReLU(sum)."""

    def __init__(self, cin: int, f: tuple[int, int, int, int], stride: int = 1, skip: bool = True, k: int = 3) -> None:
        super().__init__()
        f1, f2, f3, f4 = f
        self.main = nn.Sequential(
            nn.Conv2d(cin, f1, 1, stride),
            _bn(f1),
            nn.ReLU(),
            nn.Conv2d(f1, f2, k, 1, k // 2),
            _bn(f2),
            nn.ReLU(),
            nn.Conv2d(f2, f3, 1),
            _bn(f3),
        )
        if skip:
            if cin != f3 or stride != 1:
                raise ValueError("identity RSB needs cin == f3 and stride 1")
            self.short: nn.Module = nn.Identity()
        else:
            self.short = nn.Sequential(nn.Conv2d(cin, f4, 1, stride), _bn(f4))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.main(x) + self.short(x))


def _crop_pad(x: torch.Tensor, crop: int, pad: int) -> torch.Tensor:
    """Drop the last `crop` rows and columns, then zero-pad `pad` on every side (§5.2)."""
    if crop:
        x = x[:, :, :-crop, :-crop]
    return F.pad(x, (pad, pad, pad, pad)) if pad else x


class RsbTrunk(nn.Module):
    """Encoder (conv 5×5 + 7 RSBs) and the three decoder blocks of SUIM-Net_RSB (§5.2), up to the
    64-channel map before the output conv. Sized for 240×320 (published) and 120×160 (training)."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c = lambda n: ch(n, width)  # noqa: E731
        self.c1 = nn.Conv2d(3, c(64), 5)
        self.b1 = _bn(c(64))
        f2 = (c(64), c(64), c(128), c(128))
        f3 = (c(128), c(128), c(256), c(256))
        self.enc2 = nn.Sequential(RSB(c(64), f2, 2, skip=False), RSB(c(128), f2), RSB(c(128), f2))
        self.enc3 = nn.Sequential(RSB(c(128), f3, 2, skip=False), RSB(c(256), f3), RSB(c(256), f3), RSB(c(256), f3))
        self.c25, self.b25 = nn.Conv2d(c(256), c(256), 3, 1, 1), _bn(c(256))
        self.c26, self.b26 = nn.Conv2d(c(128), c(256), 3, 1, 1), _bn(c(256))
        self.c27, self.b27 = nn.Conv2d(c(512), c(256), 3, 1, 1), _bn(c(256))
        self.c28, self.b28 = nn.Conv2d(c(256), c(128), 3, 1, 1), _bn(c(128))
        self.c29, self.b29 = nn.Conv2d(c(64), c(128), 3, 1, 1), _bn(c(128))
        self.c30, self.b30 = nn.Conv2d(c(256), c(128), 3, 1, 1), _bn(c(128), keras_momentum=0.99)
        self.c31, self.b31 = nn.Conv2d(c(128), c(64), 3, 1, 1), _bn(c(64))
        self.out_channels = c(64)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        up = lambda t: F.interpolate(t, scale_factor=2, mode="nearest")  # noqa: E731
        enc1 = self.c1(x)  # raw conv output (before BN) is the skip feature
        y = F.max_pool2d(F.relu(self.b1(enc1)), 3, 2)
        enc2 = self.enc2(y)
        enc3 = self.enc3(enc2)
        d = _crop_pad(up(self.b25(self.c25(enc3))), 2, 1)
        s = self.b26(F.relu(self.c26(_crop_pad(enc2, 1, 1))))
        d = torch.cat([s, d], 1)
        d = up(self.b27(self.c27(d)))
        d = up(self.b28(self.c28(d)))
        s = self.b29(F.relu(self.c29(F.pad(enc1, (2, 2, 2, 2)))))
        d = torch.cat([s, d], 1)
        return self.b31(self.c31(self.b30(self.c30(d))))


class VggTrunk(nn.Module):
    """VGG-16 blocks 1–4 (10 convs + ReLU, 4 max-pools) and the decoder of SUIM-Net_VGG (§5.3) up
    to the last Up2 (the output conv is the head). H, W must be multiples of 16."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c = lambda n: ch(n, width)  # noqa: E731
        cfg = [(c(64), 2), (c(128), 2), (c(256), 3), (c(512), 3)]
        self.blocks = nn.ModuleList()
        cin = 3
        for cout, n in cfg:
            layers: list[nn.Module] = []
            for _ in range(n):
                layers += [nn.Conv2d(cin, cout, 3, 1, 1), nn.ReLU()]
                cin = cout
            self.blocks.append(nn.Sequential(*layers))
        self.d1, self.n1 = nn.Conv2d(c(512), c(512), 3, 1, 1), _bn(c(512))
        self.d2, self.n2 = nn.Conv2d(c(512) + c(256), c(256), 3, 1, 1), _bn(c(256))
        self.d3, self.n3 = nn.Conv2d(c(256) + c(128), c(128), 3, 1, 1), _bn(c(128))
        self.out_channels = c(128) + c(64)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pools = []
        for blk in self.blocks:
            x = F.max_pool2d(blk(x), 2)
            pools.append(x)
        p1, p2, p3, p4 = pools
        up = lambda t: F.interpolate(t, scale_factor=2, mode="nearest")  # noqa: E731
        d = torch.cat([self.n1(F.relu(self.d1(up(p4)))), p3], 1)
        d = torch.cat([self.n2(F.relu(self.d2(up(d)))), p2], 1)
        d = torch.cat([self.n3(F.relu(self.d3(up(d)))), p1], 1)
        return up(d)


class SuimNet(nn.Module):
    """SUIM-Net with a shared trunk and one 3×3 output conv per head; `forward` returns a dict of
    logits keyed by head name (``c5``, ``c8``, ``sal``)."""

    def __init__(self, arch: str = "rsb", width: float = 1.0, heads: tuple[str, ...] = ("c5", "c8")) -> None:
        super().__init__()
        if arch not in INPUT_HW:
            raise ValueError(f"arch must be 'rsb' or 'vgg', got {arch!r}")
        unknown = set(heads) - set(HEADS)
        if unknown or not heads:
            raise ValueError(f"heads must be a non-empty subset of {sorted(HEADS)}, got {heads}")
        self.arch, self.width, self.head_names = arch, width, tuple(heads)
        self.trunk = RsbTrunk(width) if arch == "rsb" else VggTrunk(width)
        self.heads = nn.ModuleDict({h: nn.Conv2d(self.trunk.out_channels, HEADS[h], 3, 1, 1) for h in heads})

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        f = self.trunk(x)
        return {h: m(f) for h, m in self.heads.items()}


def param_count(arch: str, n_classes: int = 5, width: float = 1.0) -> int:
    """Keras-style parameter count of the single-head published configuration."""
    head = {5: "c5", 8: "c8", 1: "sal"}[n_classes]
    return count_params(SuimNet(arch, width, heads=(head,)))


class SuimExport(nn.Module):
    """ONNX wrapper: input RGB [0, 1] → (probs5 = sigmoid of c5, probs8 = softmax of c8)."""

    def __init__(self, net: SuimNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        o = self.net(x)
        return torch.sigmoid(o["c5"]), torch.softmax(o["c8"], dim=1)


# -- targets ---------------------------------------------------------------------------------------


def five_class_target(labels: np.ndarray) -> np.ndarray:
    """8-class label map ``(..., H, W)`` → 5 binary channels ``(..., 5, H, W)`` float32 (RO, FV, HD, RI, WR)."""
    lab = np.asarray(labels)
    return np.stack([(lab == i) for i in FIVE_INDEX], axis=-3).astype(np.float32)


def saliency_target(labels: np.ndarray, wr_value: float = 1.0) -> np.ndarray:
    """The single-channel saliency configuration: HD = RO = FV = 1, WR = `wr_value` (text 1.0; the
    authors' code used 0.8), everything else 0. ``(..., H, W)`` float32."""
    lab = np.asarray(labels)
    out = np.isin(lab, (1, 4, 6)).astype(np.float32)
    out[lab == 3] = wr_value
    return out
