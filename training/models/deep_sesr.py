"""Deep SESR: simultaneous enhancement, super-resolution and saliency (architectures.md §3).

FENet-1d [G] (the released "Deep SESR 2x FENet-1d", 2,457,479 parameters at full width):
stem conv3 (= s1) → conv3 → 9 residual dense blocks (RDB: three conv3→BN(0.5, eps 1e-3)→ReLU
with dense concatenation, 1×1 local fusion, + input) → global fusion concat(add_1…add_9) → 1×1
→ 1×1, + s1 → trunk 1×1 to 128 → heads:

* enhanced LR: conv3 → 3, tanh (input resolution);
* SESR: 1×1 → 64, nearest ×scale, conv3 → 256 ReLU, conv3 → 3, tanh (scale × input);
* AAN saliency: from the last RDB (add_9, before global fusion) conv3 → 64 → conv3 → 32 → conv3
  → 1, sigmoid (input resolution).

Deviations (named in the cards): **3× / 4× heads** — the layer details are not released; we use
the same head with nearest ×3 / ×4 up-sampling instead of ×2 (scale × input exactly).
**FENet-2d** — no graph released; best effort from the dissertation text: two parallel branches
of 8 RDBs (3×3 and 5×5 kernels) on the stem features, concatenated and fused by a 1×1 conv, then
4 common 3×3 RDBs; global fusion over the 4 common RDBs; the text's "32 feature maps" output is
realised as a 1×1 projection to 32 channels before the heads (our choice).
All convs stride 1 with odd kernels: fully convolutional, any input size.
"""

from __future__ import annotations

import torch
from torch import nn

from .common import ch


def _bn(c: int) -> nn.BatchNorm2d:
    return nn.BatchNorm2d(c, eps=1e-3, momentum=0.5)  # Keras momentum 0.5


class RDB(nn.Module):
    """Residual dense block (§3.1)."""

    def __init__(self, c: int = 64, k: int = 3) -> None:
        super().__init__()
        p = k // 2
        self.c1 = nn.Sequential(nn.Conv2d(c, c, k, 1, p), _bn(c), nn.ReLU(inplace=True))
        self.c2 = nn.Sequential(nn.Conv2d(2 * c, c, k, 1, p), _bn(c), nn.ReLU(inplace=True))
        self.c3 = nn.Sequential(nn.Conv2d(3 * c, c, k, 1, p), _bn(c), nn.ReLU(inplace=True))
        self.fuse = nn.Conv2d(4 * c, c, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        c1 = torch.cat([x, self.c1(x)], 1)
        c2 = torch.cat([c1, self.c2(c1)], 1)
        c3 = torch.cat([c2, self.c3(c2)], 1)
        return self.fuse(c3) + x


class FENet1d(nn.Module):
    def __init__(self, c: int, n_rdb: int = 9) -> None:
        super().__init__()
        self.stem1 = nn.Conv2d(3, c, 3, 1, 1)
        self.stem2 = nn.Conv2d(c, c, 3, 1, 1)
        self.rdbs = nn.ModuleList(RDB(c, 3) for _ in range(n_rdb))
        self.gf1 = nn.Conv2d(c * n_rdb, c, 1)
        self.gf2 = nn.Conv2d(c, c, 1)
        self.out_channels = c

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        s1 = self.stem1(x)
        y = self.stem2(s1)
        feats = []
        for rdb in self.rdbs:
            y = rdb(y)
            feats.append(y)
        g = self.gf2(self.gf1(torch.cat(feats, 1))) + s1
        return g, feats[-1]


class FENet2d(nn.Module):
    """Best-effort FENet-2d (see module docstring for what is our choice)."""

    def __init__(self, c: int, n_branch: int = 8, n_common: int = 4, out_c: int = 32) -> None:
        super().__init__()
        self.stem1 = nn.Conv2d(3, c, 3, 1, 1)
        self.stem2 = nn.Conv2d(c, c, 3, 1, 1)
        self.branch3 = nn.Sequential(*[RDB(c, 3) for _ in range(n_branch)])
        self.branch5 = nn.Sequential(*[RDB(c, 5) for _ in range(n_branch)])
        self.merge = nn.Conv2d(2 * c, c, 1)
        self.common = nn.ModuleList(RDB(c, 3) for _ in range(n_common))
        self.gf1 = nn.Conv2d(c * n_common, c, 1)
        self.gf2 = nn.Conv2d(c, out_c, 1)
        self.skip = nn.Conv2d(c, out_c, 1)
        self.out_channels = out_c
        self.aan_channels = c

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        s1 = self.stem1(x)
        y = self.stem2(s1)
        y = self.merge(torch.cat([self.branch3(y), self.branch5(y)], 1))
        feats = []
        for rdb in self.common:
            y = rdb(y)
            feats.append(y)
        g = self.gf2(self.gf1(torch.cat(feats, 1))) + self.skip(s1)
        return g, feats[-1]


class DeepSESR(nn.Module):
    """Deep SESR; forward returns (enhanced_lr, sesr, saliency) like the released graph."""

    def __init__(
        self, scale: int = 2, width: float = 1.0, fenet: str = "1d", n_rdb: int = 9, residual: bool = False
    ) -> None:
        """`residual=True` is our variant (not the authors'): enhanced_lr = clip(x + Δ) and sesr =
        clip(bicubic↑(x) + Δ) with both output convs starting at zero, so the untrained net returns
        the input / its bicubic up-sampling and training learns the corrections (see the card)."""
        super().__init__()
        self.residual = residual
        c = ch(64, width)
        if fenet == "1d":
            self.fenet = FENet1d(c, n_rdb)
            aan_in = c
        elif fenet == "2d":
            self.fenet = FENet2d(c)
            aan_in = self.fenet.aan_channels
        else:
            raise ValueError(f"fenet must be '1d' or '2d', not {fenet!r}")
        fc = self.fenet.out_channels
        self.trunk = nn.Conv2d(fc, ch(128, width), 1)
        t = ch(128, width)
        self.enh = nn.Conv2d(t, 3, 3, 1, 1)
        self.sr_in = nn.Conv2d(t, c, 1)
        self.sr_up = nn.Upsample(scale_factor=scale, mode="nearest")
        self.sr_conv = nn.Conv2d(c, ch(256, width), 3, 1, 1)
        self.sr_out = nn.Conv2d(ch(256, width), 3, 3, 1, 1)
        self.aan = nn.Sequential(
            nn.Conv2d(aan_in, c, 3, 1, 1), nn.Conv2d(c, ch(32, width), 3, 1, 1), nn.Conv2d(ch(32, width), 1, 3, 1, 1)
        )
        self.scale = scale
        self.width = width

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        g, last = self.fenet(x)
        t = self.trunk(g)
        sal = torch.sigmoid(self.aan(last))
        if self.residual:
            up = nn.functional.interpolate(x, scale_factor=self.scale, mode="bicubic", align_corners=False)
            enhanced = torch.clamp(x + self.enh(t), -1.0, 1.0)
            sr = torch.clamp(up + self.sr_out(torch.relu(self.sr_conv(self.sr_up(self.sr_in(t))))), -1.0, 1.0)
            return enhanced, sr, sal
        enhanced = torch.tanh(self.enh(t))
        sr = torch.tanh(self.sr_out(torch.relu(self.sr_conv(self.sr_up(self.sr_in(t))))))
        return enhanced, sr, sal

    @torch.no_grad()
    def zero_output(self) -> None:
        for m in (self.enh, self.sr_out):
            m.weight.zero_()
            m.bias.zero_()
