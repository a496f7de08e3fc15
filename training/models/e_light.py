"""E-Light: the entangled light discriminator (Islam 2021, Ch. 8 'How to Enable On-demand Image
Enhancement?'; architectures.md §9 — no layers were published).

Formulation (dissertation text, Fig. 'E-light discriminator training'): a shallow network E trained
alongside a GAN enhancer (here FUnIE-GAN's generator G and its primary discriminator D) with a
binary cross-entropy loss **against D's output**, outside the min–max game: D evolves with G via
L_GAN, E only learns to reproduce D's judgement, ``L_BCE(E(img), clip(D(img, cond), 0, 1))`` with D
detached (D is a least-squares GAN, real → 1, fake → 0, so its clipped output is a soft label).
After training E is detached and used alone as an image-quality score in [0, 1].

Our layers (none are published; sized to the published 2.1 MB budget's spirit): four stride-2
4×4 conv + LeakyReLU(0.2) (+ BN from the second) and a 4×4 stride-1 logit conv, mirroring the
PatchGAN geometry of D so that E's patch map (H/16 × W/16) aligns with D's patch map; the image
score is the mean of the per-patch sigmoids. Unconditional: E sees only the image being judged
(D also sees the distorted conditioning input). Input RGB in [-1, 1].
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .common import ch

NET_SIZE = 128  #: the score is computed on the frame resized to 128×128 (the training patch size; see the card)


class ELight(nn.Module):
    """Patch logits ``(N, 1, H/16, W/16)`` of a shallow unconditional PatchGAN-like critic."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c = [ch(v, width) for v in (16, 32, 64, 128)]
        layers: list[nn.Module] = []
        cin = 3
        for i, cout in enumerate(c):
            layers.append(nn.Conv2d(cin, cout, 4, 2, 1))
            if i > 0:
                layers.append(nn.BatchNorm2d(cout, momentum=0.2, eps=1e-3))
            layers.append(nn.LeakyReLU(0.2, inplace=True))
            cin = cout
        layers += [nn.ZeroPad2d((1, 0, 1, 0)), nn.Conv2d(cin, 1, 4, padding=1)]
        self.model = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.model(x)

    def score(self, x: torch.Tensor) -> torch.Tensor:
        """Image quality in [0, 1] per image: mean of the per-patch sigmoids, ``(N,)``."""
        return torch.sigmoid(self.forward(x)).mean(dim=(1, 2, 3))


def entangled_bce(e_logits: torch.Tensor, d_out: torch.Tensor) -> torch.Tensor:
    """L_BCE between E-Light's patch logits and the primary D's (detached, clipped) patch output."""
    target = d_out.detach().clamp(0.0, 1.0)
    if target.shape[-2:] != e_logits.shape[-2:]:
        target = F.interpolate(target, size=e_logits.shape[-2:], mode="bilinear", align_corners=False)
    return F.binary_cross_entropy_with_logits(e_logits, target)


class ELightExport(nn.Module):
    """ONNX wrapper: any-size RGB in [-1, 1] → bilinear resize to NET_SIZE² → quality ``(N, 1)`` in [0, 1]."""

    def __init__(self, net: ELight) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=(NET_SIZE, NET_SIZE), mode="bilinear", align_corners=False)
        return self.net.score(x)[:, None]
