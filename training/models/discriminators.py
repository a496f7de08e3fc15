"""Discriminators: FUnIE-GAN PatchGAN in the authors' PyTorch state-dict layout [P] (§2.4) and
the SRDRM-GAN discriminator [K] (§4.3)."""

from __future__ import annotations

import torch
from torch import nn

from .common import ch, same_conv


class FunieDiscriminator(nn.Module):
    """PatchGAN with the exact key layout of ``funie_discriminator.pth``: one Sequential ``model``.

    0 conv(6→32) · 1 LReLU · 2 conv(32→64) · 3 BN · 4 LReLU · 5 conv(64→128) · 6 BN · 7 LReLU ·
    8 conv(128→256) · 9 BN · 10 LReLU · 11 ZeroPad2d(1,0,1,0) · 12 conv(256→1, k4, p1, no bias).
    Convs k4 s2 p1 with bias, BN momentum 0.8 (PyTorch, as in [P]). 696,672 parameters;
    256×256×6 → 16×16×1, linear (least-squares GAN). `forward(img, cond)` concatenates
    (judged image, condition); with ``in_channels=3`` it is the unconditional D of FUnIE-GAN-UP.
    """

    def __init__(self, in_channels: int = 6, width: float = 1.0) -> None:
        super().__init__()
        c = [ch(v, width) for v in (32, 64, 128, 256)]
        self.model = nn.Sequential(
            nn.Conv2d(in_channels, c[0], 4, 2, 1),
            nn.LeakyReLU(0.2, inplace=True),
            nn.Conv2d(c[0], c[1], 4, 2, 1),
            nn.BatchNorm2d(c[1], momentum=0.8),
            nn.LeakyReLU(0.2, inplace=True),
            nn.Conv2d(c[1], c[2], 4, 2, 1),
            nn.BatchNorm2d(c[2], momentum=0.8),
            nn.LeakyReLU(0.2, inplace=True),
            nn.Conv2d(c[2], c[3], 4, 2, 1),
            nn.BatchNorm2d(c[3], momentum=0.8),
            nn.LeakyReLU(0.2, inplace=True),
            nn.ZeroPad2d((1, 0, 1, 0)),
            nn.Conv2d(c[3], 1, 4, padding=1, bias=False),
        )

    def forward(self, img: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        x = img if cond is None else torch.cat([img, cond], dim=1)
        return self.model(x)


class SrdrmDiscriminator(nn.Module):
    """SRDRM-GAN D [K]: conv3×3 'same' → [BN 0.45] → LReLU(0.2) blocks (64 s1 no BN, 64 s2, 128 s1,
    128 s2, 256 s1, 256 s2, 512 s1, 512 s2), Dense 1024 per location (1×1 conv) → LReLU →
    Dense 1 + sigmoid. 480×640×3 → 30×40×1; 5,219,137 parameters at full width. Stride-2 layers
    pad 0 top/left, 1 bottom/right (Keras 'same' on even sizes).

    `sigmoid=False` returns logits (use with BCE-with-logits; the sigmoid is applied in the loss).
    """

    def __init__(self, width: float = 1.0, sigmoid: bool = True) -> None:
        super().__init__()
        spec = [
            (64, 1, False),
            (64, 2, True),
            (128, 1, True),
            (128, 2, True),
            (256, 1, True),
            (256, 2, True),
            (512, 1, True),
            (512, 2, True),
        ]
        layers: list[nn.Module] = []
        cin = 3
        for c, s, bn in spec:
            c = ch(c, width)
            layers.append(same_conv(cin, c, 3, s))
            if bn:
                layers.append(nn.BatchNorm2d(c, eps=1e-3, momentum=0.55))  # Keras 0.45
            layers.append(nn.LeakyReLU(0.2, inplace=True))
            cin = c
        dense = ch(1024, width)
        layers += [nn.Conv2d(cin, dense, 1), nn.LeakyReLU(0.2, inplace=True), nn.Conv2d(dense, 1, 1)]
        self.model = nn.Sequential(*layers)
        self.sigmoid = sigmoid

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.model(x)
        return torch.sigmoid(y) if self.sigmoid else y
