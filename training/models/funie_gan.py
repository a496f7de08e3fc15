"""FUnIE-GAN generator exactly as the released Keras graph [G] (architectures.md §2.1).

Encoder: Conv → LeakyReLU(0.2) → BN (no BN on e1); decoder: nearest Up2 → Conv → ReLU → BN →
concat(decoder, skip). Keras 'same' asymmetric padding is reproduced with explicit ZeroPad2d
(e1 5×5/s2 pads 1|2, e2/e3 4×4/s2 pad 1|1, e4/e5 3×3/s2 pad 0|1, output 4×4/s1 pad 1|2), BN
eps 1e-3 and PyTorch momentum 0.2 (Keras 0.8). Full width: 4,215,843 parameters (incl. BN
statistics). Input N×3×H×W in [-1, 1] with H, W multiples of 32 (trained and served at 256²
tiles); output tanh in [-1, 1].

FUnIE-GAN-UP (unpaired) uses two generators of this same topology (the released unpaired JSON
is the §2.1 graph) and two 3-channel discriminators — see :class:`FunieGanUP`.
"""

from __future__ import annotations

import torch
from torch import nn

from .common import ch, same_conv

BN_EPS = 1e-3
BN_MOMENTUM = 0.2  # Keras momentum 0.8


def _bn(c: int) -> nn.BatchNorm2d:
    return nn.BatchNorm2d(c, eps=BN_EPS, momentum=BN_MOMENTUM)


class _Down(nn.Module):
    def __init__(self, cin: int, cout: int, k: int, size: int, bn: bool = True) -> None:
        super().__init__()
        self.conv = same_conv(cin, cout, k, 2, size)
        self.act = nn.LeakyReLU(0.2)
        self.bn = _bn(cout) if bn else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.bn(self.act(self.conv(x)))


class _Up(nn.Module):
    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.conv = nn.Conv2d(cin, cout, 3, 1, 1)
        self.act = nn.ReLU()
        self.bn = _bn(cout)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.bn(self.act(self.conv(self.up(x)))), skip], dim=1)


class FunieGenerator(nn.Module):
    """The [G] generator; `width` < 1 narrows every layer (the default is the released net).

    `residual=True` is our variant (not the authors'): the output is ``clip(x + conv_out, -1, 1)``
    instead of ``tanh(conv_out)`` and the output conv starts at zero, so the untrained network is
    the identity and training learns the correction. With 11 real training pairs and a CPU budget
    this keeps the learned enhancer from ever starting below the raw input (see the model card).
    """

    def __init__(self, width: float = 1.0, residual: bool = False) -> None:
        super().__init__()
        self.residual = residual
        e = [ch(c, width) for c in (32, 128, 256, 256, 256)]
        d = [ch(c, width) for c in (256, 256, 128, 32)]
        self.width = width
        self.e1 = _Down(3, e[0], 5, 256, bn=False)
        self.e2 = _Down(e[0], e[1], 4, 128)
        self.e3 = _Down(e[1], e[2], 4, 64)
        self.e4 = _Down(e[2], e[3], 3, 32)
        self.e5 = _Down(e[3], e[4], 3, 16)
        self.d1 = _Up(e[4], d[0])
        self.d2 = _Up(d[0] + e[3], d[1])
        self.d3 = _Up(d[1] + e[2], d[2])
        self.d4 = _Up(d[2] + e[1], d[3])
        self.out_up = nn.Upsample(scale_factor=2, mode="nearest")
        self.out_conv = same_conv(d[3] + e[0], 3, 4, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e1 = self.e1(x)
        e2 = self.e2(e1)
        e3 = self.e3(e2)
        e4 = self.e4(e3)
        e5 = self.e5(e4)
        y = self.d1(e5, e4)
        y = self.d2(y, e3)
        y = self.d3(y, e2)
        y = self.d4(y, e1)
        z = self.out_conv(self.out_up(y))
        return torch.clamp(x + z, -1.0, 1.0) if self.residual else torch.tanh(z)

    @torch.no_grad()
    def zero_output(self) -> None:
        """Identity start for `residual=True` (output conv weights and bias = 0)."""
        for m in self.out_conv.modules():
            if isinstance(m, nn.Conv2d):
                m.weight.zero_()
                if m.bias is not None:
                    m.bias.zero_()


class FunieGanUP(nn.Module):
    """FUnIE-GAN-UP: G_F (distorted → enhanced), G_R (enhanced → distorted), D_Y, D_X.

    Objective (dissertation Ch. 5): L_cGAN(G_F, D_Y) + L_cGAN(G_R, D_X) + λcyc·L_cyc with
    λcyc = 0.1 (see :func:`training.losses.funie_unpaired_losses`).
    """

    def __init__(self, width: float = 1.0, d_width: float = 1.0, residual: bool = False) -> None:
        super().__init__()
        from .discriminators import FunieDiscriminator

        self.g_f = FunieGenerator(width, residual=residual)
        self.g_r = FunieGenerator(width, residual=residual)
        self.d_y = FunieDiscriminator(in_channels=3, width=d_width)
        self.d_x = FunieDiscriminator(in_channels=3, width=d_width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.g_f(x)

    @torch.no_grad()
    def zero_output(self) -> None:
        """Both residual generators start as the identity."""
        self.g_f.zero_output()
        self.g_r.zero_output()

    @staticmethod
    def generator_keys(state_dict: dict) -> dict:
        """A paired FUnIE-GAN generator's state dict as G_F's keys (`g_f.` prefix), so the unpaired
        model can start from a paired generator (`seascope train funie-gan-up --init …`)."""
        if any(k.startswith(("g_f.", "g_r.")) for k in state_dict):
            return state_dict
        return {f"g_f.{k}": v for k, v in state_dict.items()}
