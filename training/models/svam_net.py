"""SVAM-Net (Islam 2021, Ch. 7 "Saliency-guided Visual Attention Modeling"; architectures.md §6).

Modules (names follow the authors' Keras layers so the tables of architectures.md §6 map 1:1):

* backbone e1–e5: VGG-16 conv blocks 1–5 (3×3 "same" convs + ReLU, 2×2/2 max-pool);
* SAM^td: partial top-down decoder d5→d2 with the *asymmetric* mirrored skips e4~d5, e3~d4,
  e2~d3, e1~d2 (Up2 → conv 3×3 + ReLU → BN 0.8 → concat(BN, pool_k)), a standalone Up2 ("DeConv"
  in the text; nearest ×2 in the released graph), `b1_pred` (conv 128) and the S_td logit;
* RRM: two residual conv–BN–ReLU blocks with dense concats and a conv, added to r1 (Eq.
  S_tdr = S_td + S_rrm), sigmoid → Y_tdr;
* SAM^bu: add(pool4, conv5_3) → bilinear ×4 → 2 × conv 256 ReLU → bilinear ×4 → S_bu logit;
* SAM^aux (training only): conv on conv3_3 / conv2_2, bilinear ×4 / ×2, concat, conv 128, sigmoid.

`width` scales every channel count (1.0 = the published network: 29,107,908 parameters incl. BN
moving statistics, architectures.md §6.3). Bilinear layers use align_corners=True (TF's custom
layer, §1.4); BN eps 1e-3, PyTorch momentum = 1 − Keras momentum (§1.3).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .common import ch

VGG_BLOCKS = ((64, 2), (128, 2), (256, 3), (512, 3), (512, 3))  # (channels, convs) of VGG-16 blocks 1–5


def _conv(cin: int, cout: int, k: int = 3) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, k, 1, k // 2)


def _bn(c: int, keras_momentum: float) -> nn.BatchNorm2d:
    return nn.BatchNorm2d(c, eps=1e-3, momentum=1.0 - keras_momentum)


def _bilinear(x: torch.Tensor, factor: int) -> torch.Tensor:
    return F.interpolate(x, scale_factor=factor, mode="bilinear", align_corners=True)


class VGGBackbone(nn.Module):
    """e1–e5 of VGG-16; returns the taps SVAM-Net uses."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        self.blocks = nn.ModuleList()
        cin = 3
        for c, n in VGG_BLOCKS:
            c = ch(c, width)
            layers = []
            for _ in range(n):
                layers += [_conv(cin, c), nn.ReLU(inplace=True)]
                cin = c
            self.blocks.append(nn.Sequential(*layers))
        self.pool = nn.MaxPool2d(2, 2)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        f: dict[str, torch.Tensor] = {}
        for i, blk in enumerate(self.blocks, start=1):
            x = blk(x)
            f[f"conv{i}"] = x  # conv1_2, conv2_2, conv3_3, conv4_3, conv5_3
            x = self.pool(x)
            f[f"pool{i}"] = x
        return f


class DecoderBlock(nn.Module):
    """Up2 → conv 3×3 + ReLU → BN (Keras momentum 0.8) → concat(BN output, skip)."""

    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.conv = _conv(cin, cout)
        self.bn = _bn(cout, 0.8)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, scale_factor=2, mode="nearest")
        return torch.cat([self.bn(F.relu(self.conv(x))), skip], 1)


class SamTd(nn.Module):
    """Top-down SAM: d5→d2, Up2 (d1), b1_pred; returns (S_td logit, r1 = ReLU(BN(b1_pred)))."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c = [ch(v, width) for v in (64, 128, 256, 512, 512)]  # pool1..pool5 channels
        d = [ch(v, width) for v in (512, 512, 256, 128)]  # d5, d4, d3, d2 conv widths
        self.d5 = DecoderBlock(c[4], d[0])
        self.d4 = DecoderBlock(d[0] + c[3], d[1])
        self.d3 = DecoderBlock(d[1] + c[2], d[2])
        self.d2 = DecoderBlock(d[2] + c[1], d[3])
        k = ch(128, width)
        self.b1_pred = _conv(d[3] + c[0], k)
        self.samd_logit = _conv(k, 1)
        self.b1_bn = _bn(k, 0.99)

    def forward(self, f: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        b1 = td_features(self, f)
        return self.samd_logit(b1), F.relu(self.b1_bn(b1))


def td_features(m: nn.Module, f: dict[str, torch.Tensor]) -> torch.Tensor:
    """d5 → d2 → Up2 (d1) → b1_pred of a module holding those layers (SamTd or its trunk)."""
    x = m.d5(f["pool5"], f["pool4"])
    x = m.d4(x, f["pool3"])
    x = m.d3(x, f["pool2"])
    x = m.d2(x, f["pool1"])
    return m.b1_pred(F.interpolate(x, scale_factor=2, mode="nearest"))


class Rrm(nn.Module):
    """Residual refinement: r2, r3 conv–BN(0.99)–ReLU with concats, b4 conv, add r1, conv 1 → logit."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        k = ch(128, width)
        self.b2_pred, self.b2_bn = _conv(k, k), _bn(k, 0.99)
        self.b3_pred, self.b3_bn = _conv(2 * k, k), _bn(k, 0.99)
        self.b4 = _conv(2 * k, k)
        self.samd_out = _conv(k, 1)

    def forward(self, r1: torch.Tensor) -> torch.Tensor:
        r2 = F.relu(self.b2_bn(self.b2_pred(r1)))
        r3 = F.relu(self.b3_bn(self.b3_pred(torch.cat([r2, r1], 1))))
        res = self.b4(torch.cat([r3, r2], 1)) + r1
        return self.samd_out(res)  # logit of Y_tdr


class SamBu(nn.Module):
    """Bottom-up SAM on add(pool4, conv5_3): BI ×4, 2 × conv 256 ReLU, BI ×4, conv 1 → S_bu logit."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        c, k = ch(512, width), ch(256, width)
        self.sam_bo3, self.sam_bo4 = _conv(c, k), _conv(k, k)
        self.sambo_logit = _conv(k, 1)

    def forward(self, f: dict[str, torch.Tensor]) -> torch.Tensor:
        x = _bilinear(f["pool4"] + f["conv5"], 4)
        x = F.relu(self.sam_bo4(F.relu(self.sam_bo3(x))))
        return self.sambo_logit(_bilinear(x, 4))


class SamAux(nn.Module):
    """Auxiliary SAM on conv2_2 / conv3_3 (training only): returns the Y_aux logit."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        self.saml_l33 = _conv(ch(256, width), ch(512, width))
        self.saml_l22 = _conv(ch(128, width), ch(256, width))
        self.saml_conv = _conv(ch(512, width) + ch(256, width), ch(128, width))
        self.saml_out = _conv(ch(128, width), 1)

    def forward(self, f: dict[str, torch.Tensor]) -> torch.Tensor:
        a = _bilinear(F.relu(self.saml_l33(f["conv3"])), 4)
        b = _bilinear(F.relu(self.saml_l22(f["conv2"])), 2)
        return self.saml_out(self.saml_conv(torch.cat([a, b], 1)))


class SvamNet(nn.Module):
    """The end-to-end training graph: forward returns the four *logits* (aux, bu, td, tdr)."""

    def __init__(self, width: float = 1.0) -> None:
        super().__init__()
        self.width = width
        self.backbone = VGGBackbone(width)
        self.sam_td = SamTd(width)
        self.rrm = Rrm(width)
        self.sam_bu = SamBu(width)
        self.sam_aux = SamAux(width)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        f = self.backbone(x)
        td, r1 = self.sam_td(f)
        return {"aux": self.sam_aux(f), "bu": self.sam_bu(f), "td": td, "tdr": self.rrm(r1)}

    def pretrain_forward(self, x: torch.Tensor) -> torch.Tensor:
        """Step-1 graph {e1:5 → SAM_td}: the S_td logit only (Table 'two-step training')."""
        return self.sam_td(self.backbone(x))[0]


def postprocess(p: torch.Tensor, floor: float = 0.2) -> torch.Tensor:
    """The authors' inference step [K]: values < 0.2 set to 0, divided by the per-image max (+1e-8)."""
    p = torch.where(p < floor, torch.zeros_like(p), p)
    return p / (p.amax(dim=(1, 2, 3), keepdim=True) + 1e-8)


class SvamTopDown(nn.Module):
    """SVAM-Net (default) inference: e1:5 → SAM_td → RRM; sigmoid map (N,1,H,W) in [0, 1]."""

    def __init__(self, net: SvamNet, post: bool = True) -> None:
        super().__init__()
        td = net.sam_td  # shares weights; the S_td head (samd_logit) is not part of this graph
        self.backbone, self.rrm, self.post = net.backbone, net.rrm, post
        self.d5, self.d4, self.d3, self.d2, self.b1_pred, self.b1_bn = td.d5, td.d4, td.d3, td.d2, td.b1_pred, td.b1_bn

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        r1 = F.relu(self.b1_bn(td_features(self, self.backbone(x))))
        y = torch.sigmoid(self.rrm(r1))
        return postprocess(y) if self.post else y


class LightBackbone(nn.Module):
    """e1–e5 up to conv5_3 (pool5 is not needed by SAM^bu)."""

    def __init__(self, bb: VGGBackbone) -> None:
        super().__init__()
        self.blocks, self.pool = bb.blocks, bb.pool

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        f: dict[str, torch.Tensor] = {}
        for i, blk in enumerate(self.blocks, start=1):
            x = blk(x)
            f[f"conv{i}"] = x
            if i < 5:
                x = self.pool(x)
                f[f"pool{i}"] = x
        return f


class SvamLight(nn.Module):
    """SVAM-Net Light inference: e1:5 (to conv5_3) → SAM_bu; sigmoid map (N,1,H,W) in [0, 1]."""

    def __init__(self, net: SvamNet, post: bool = True) -> None:
        super().__init__()
        self.backbone, self.sam_bu, self.post = LightBackbone(net.backbone), net.sam_bu, post

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.sigmoid(self.sam_bu(self.backbone(x)))
        return postprocess(y) if self.post else y


def init_weights(net: nn.Module) -> None:
    """He-normal convs (no ImageNet VGG weights here; see the model card), BN γ=1, β=0."""
    for m in net.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            nn.init.zeros_(m.bias)
        elif isinstance(m, nn.BatchNorm2d):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)
