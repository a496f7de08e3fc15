"""Training objectives of FUnIE-GAN (paired / unpaired), Deep SESR and SRDRM.

Conventions: images are N×3×H×W tensors in [-1, 1] (the networks' range); saliency maps
N×1×H×W in [0, 1]. All losses are computed in fp32 (call them outside bf16 autocast or cast).

The VGG-19 content term needs ImageNet weights that are not shipped: :class:`VGGContent` loads
a torchvision-layout VGG-19 state dict (``features.N.weight``) only when the user passes
``--vgg-weights FILE``. Without it we train with the documented substitute
:func:`content_substitute` = (1 − SSIM) + L1 of Sobel gradients, a structure/edge term standing
in for feature similarity (see the model cards for its measured effect).
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

# ----------------------------------------------------------------------------------------------
# generic pieces
# ----------------------------------------------------------------------------------------------


def to01(x: torch.Tensor) -> torch.Tensor:
    return (x + 1.0) * 0.5


def lsgan_d(d_real: torch.Tensor, d_fake: torch.Tensor) -> torch.Tensor:
    """Least-squares GAN discriminator loss: ½(MSE(D(real), 1) + MSE(D(fake), 0))."""
    return 0.5 * (F.mse_loss(d_real, torch.ones_like(d_real)) + F.mse_loss(d_fake, torch.zeros_like(d_fake)))


def lsgan_g(d_fake: torch.Tensor) -> torch.Tensor:
    return F.mse_loss(d_fake, torch.ones_like(d_fake))


def _gauss(win: int = 11, sigma: float = 1.5, channels: int = 3, device=None) -> torch.Tensor:
    ax = torch.arange(win, dtype=torch.float32, device=device) - (win - 1) / 2
    g = torch.exp(-(ax**2) / (2 * sigma**2))
    g = g / g.sum()
    k = torch.outer(g, g)
    return k.expand(channels, 1, win, win).contiguous()


def ssim(x: torch.Tensor, y: torch.Tensor, win: int = 11) -> torch.Tensor:
    """Mean SSIM of two [0, 1] images (Gaussian window σ 1.5, per channel, 'valid' filtering)."""
    c = x.shape[1]
    win = min(win, x.shape[-1], x.shape[-2])
    win -= 1 - win % 2  # odd
    k = _gauss(win, 1.5, c, x.device)
    c1, c2 = 0.01**2, 0.03**2
    mx, my = F.conv2d(x, k, groups=c), F.conv2d(y, k, groups=c)
    sxx = F.conv2d(x * x, k, groups=c) - mx * mx
    syy = F.conv2d(y * y, k, groups=c) - my * my
    sxy = F.conv2d(x * y, k, groups=c) - mx * my
    m = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return m.mean()


_SOBEL_X = torch.tensor([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]])


def sobel(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-channel 3×3 Sobel derivatives (replicate padding): (Ix, Iy)."""
    c = x.shape[1]
    kx = _SOBEL_X.to(x.device, x.dtype).expand(c, 1, 3, 3)
    ky = _SOBEL_X.t().to(x.device, x.dtype).expand(c, 1, 3, 3)
    xp = F.pad(x, (1, 1, 1, 1), mode="replicate")
    return F.conv2d(xp, kx, groups=c), F.conv2d(xp, ky, groups=c)


def gradient_l1(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    px, py = sobel(pred)
    tx, ty = sobel(target)
    return (px - tx).abs().mean() + (py - ty).abs().mean()


def content_substitute(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Our stand-in for the VGG content loss: (1 − SSIM) + Sobel-gradient L1, on [0, 1] images."""
    p, t = to01(pred), to01(target)
    return (1.0 - ssim(p, t)) + gradient_l1(p, t)


def content_ssim(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The structure half of the substitute alone: 1 − SSIM on [0, 1] images. At 8× the Sobel term
    rewards hallucinated edges that do not line up with the reference and costs SSIM."""
    return 1.0 - ssim(to01(pred), to01(target))


SUBSTITUTES = {"ssim+grad": content_substitute, "ssim": content_ssim}


# ----------------------------------------------------------------------------------------------
# VGG-19 content term (pluggable)
# ----------------------------------------------------------------------------------------------

_VGG19_CFG = [64, 64, "M", 128, 128, "M", 256, 256, 256, 256, "M", 512, 512, 512, 512, "M", 512, 512, 512, 512]


class VGGContent(nn.Module):
    """L2 distance of VGG-19 features (torchvision key layout ``features.N.*``).

    `layer` is the torchvision `features` index whose output is compared: 30 = conv5_2 pre-ReLU
    (the FUnIE-GAN PyTorch code), 31 = block5_conv2 post-ReLU (Keras), 34 = conv5_4 (SRDRM-GAN,
    Deep SESR "last conv layer"). Images are fed in [-1, 1] without ImageNet normalisation, as
    the authors' code does. Frozen; evaluated in fp32.
    """

    def __init__(self, weights: str | Path, layer: int = 31) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        cin = 3
        for v in _VGG19_CFG:
            if v == "M":
                layers.append(nn.MaxPool2d(2, 2))
            else:
                layers += [nn.Conv2d(cin, int(v), 3, 1, 1), nn.ReLU(inplace=False)]
                cin = int(v)
        self.features = nn.Sequential(*layers[: layer + 1])
        sd = torch.load(Path(weights), map_location="cpu")
        if isinstance(sd, nn.Module):
            sd = sd.state_dict()
        sd = {k: v for k, v in sd.items() if k.startswith("features.") and int(k.split(".")[1]) <= layer}
        self.load_state_dict(sd, strict=True)
        for p in self.parameters():
            p.requires_grad_(False)
        self.eval()

    def forward(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return F.mse_loss(self.features(pred.float()), self.features(target.float()))


def vgg19_relu3_1_trunk(weights: str | Path) -> nn.Sequential:
    """The "normalised" VGG-19 cut to relu3_1 of the AdaIN/WCT ports (``reference/pretrained/
    vgg19_normalised_to_relu3_1.pth``): a state dict of an ``nn.Sequential`` whose layer 0 is a 1×1
    conv folding the Caffe preprocessing (RGB [0, 1] → BGR × 255 − ImageNet mean), then reflection-
    padded 3×3 convs 2, 5, 9, 12, 16 (64, 64, 128, 128, 256 filters) with ReLUs and max-pools —
    relu1_1 … relu3_1 of VGG-19. Loaded strictly; frozen; eval mode."""
    layers: list[nn.Module] = [nn.Conv2d(3, 3, 1)]
    cin = 3
    for v in (64, 64, "M", 128, 128, "M", 256):
        if v == "M":
            layers.append(nn.MaxPool2d(2, 2, ceil_mode=True))
        else:
            layers += [nn.ReflectionPad2d(1), nn.Conv2d(cin, int(v), 3), nn.ReLU()]
            cin = int(v)
    trunk = nn.Sequential(*layers)
    sd = torch.load(Path(weights), map_location="cpu")
    trunk.load_state_dict(sd, strict=True)
    for p in trunk.parameters():
        p.requires_grad_(False)
    return trunk.eval()


class VGGTrunkContent(nn.Module):
    """Content loss on the real VGG-19 trunk's relu3_1 features (dissertation Ch. 5: L_con is the
    L2 distance of VGG-19 features of the generated and reference images).

    Deviations (named in the cards): the only ImageNet VGG-19 here stops at relu3_1, so relu3_1
    replaces block5_conv2; and the squared error is divided by the reference features' mean square
    (a scale-free relative feature error, ≈ 1 for unrelated images) because raw Caffe-scale relu3_1
    activations are ~10⁴× the L1 term and λc = 0.3 would otherwise swamp it; and at 256² the features
    are taken on one random 128² crop per batch (the same window in both images) — 4× cheaper on two
    CPU cores, the term stays a local texture/structure distance. Images arrive in
    [-1, 1] and are mapped to RGB [0, 1], the trunk's input."""

    def __init__(self, weights: str | Path, crop: int = 128) -> None:
        super().__init__()
        self.trunk = vgg19_relu3_1_trunk(weights)
        self.crop = crop  # features of one random crop (the same place in both images): 4× cheaper at 256²

    def train(self, mode: bool = True):  # the trunk stays frozen in eval mode
        return super().train(False)

    def forward(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        h, w = pred.shape[-2:]
        if self.crop and (h > self.crop or w > self.crop):
            ch, cw = min(h, self.crop), min(w, self.crop)
            y0 = int(torch.randint(0, h - ch + 1, ()))
            x0 = int(torch.randint(0, w - cw + 1, ()))
            pred, target = pred[..., y0 : y0 + ch, x0 : x0 + cw], target[..., y0 : y0 + ch, x0 : x0 + cw]
        fp = self.trunk((pred.float() + 1.0) * 0.5)
        with torch.no_grad():
            ft = self.trunk((target.float() + 1.0) * 0.5)
        return F.mse_loss(fp, ft) / (ft.pow(2).mean() + 1e-6)


def _is_relu3_1_trunk(weights: str | Path) -> bool:
    sd = torch.load(Path(weights), map_location="cpu")
    return isinstance(sd, dict) and "16.weight" in sd and "features.0.weight" not in sd


def make_content(vgg_weights: str | Path | None, layer: int = 31, substitute: str = "ssim+grad"):
    """`(pred, target) -> loss`: VGG-19 feature L2 when weights are given — a torchvision ``vgg19``
    state dict (:class:`VGGContent`, layer `layer`) or the normalised relu3_1 trunk
    (:class:`VGGTrunkContent`) — else the substitute (`ssim+grad` = :func:`content_substitute`,
    `ssim` = :func:`content_ssim`)."""
    if vgg_weights:
        if _is_relu3_1_trunk(vgg_weights):
            return VGGTrunkContent(vgg_weights)
        vgg = VGGContent(vgg_weights, layer)
        return vgg
    if substitute not in SUBSTITUTES:
        raise ValueError(f"unknown content substitute {substitute!r}: one of {sorted(SUBSTITUTES)}")
    return SUBSTITUTES[substitute]


# ----------------------------------------------------------------------------------------------
# FUnIE-GAN
# ----------------------------------------------------------------------------------------------


def funie_paired_g(
    fake: torch.Tensor,
    target: torch.Tensor,
    d_fake: torch.Tensor | None,
    content,
    lambda_1: float = 0.7,
    lambda_c: float = 0.3,
    lambda_adv: float = 1.0,
) -> dict:
    """Generator objective L_cGAN + λ1·L1 + λc·L_con (dissertation Ch. 5, λ1 0.7, λc 0.3)."""
    l1 = (fake - target).abs().mean()
    con = content(fake, target)
    adv = lsgan_g(d_fake) if d_fake is not None else torch.zeros((), device=fake.device)
    total = lambda_adv * adv + lambda_1 * l1 + lambda_c * con
    return {"total": total, "adv": adv.detach(), "l1": l1.detach(), "content": con.detach()}


def funie_unpaired_losses(
    x: torch.Tensor, y: torch.Tensor, model, lambda_cyc: float = 0.1, lambda_adv: float = 1.0
) -> tuple[dict, torch.Tensor, torch.Tensor]:
    """FUnIE-GAN-UP generator objective: L_cGAN(G_F, D_Y) + L_cGAN(G_R, D_X) + λcyc·L_cyc.

    x: distorted batch, y: (unpaired) good-quality batch. Returns (terms, fake_y, fake_x); the
    fakes are for the discriminator step (detach them there).
    """
    fake_y = model.g_f(x)
    fake_x = model.g_r(y)
    adv = lsgan_g(model.d_y(fake_y)) + lsgan_g(model.d_x(fake_x))
    cyc = (model.g_r(fake_y) - x).abs().mean() + (model.g_f(fake_x) - y).abs().mean()
    total = lambda_adv * adv + lambda_cyc * cyc
    return {"total": total, "adv": adv.detach(), "cycle": cyc.detach()}, fake_y, fake_x


# ----------------------------------------------------------------------------------------------
# Deep SESR (dissertation Ch. 6, 'Loss Function Formulation')
# ----------------------------------------------------------------------------------------------


def intensity(img: torch.Tensor) -> torch.Tensor:
    """Mean of the RGB channels on the [0, 1] scale (N×1×H×W)."""
    return to01(img).mean(dim=1, keepdim=True)


def cmi(img: torch.Tensor, mask: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Contrast measure (F − B)/(F + B) per image: F/B = mean intensity inside / outside the mask."""
    i = intensity(img)
    m = mask.to(i.dtype)
    f = (i * m).sum((1, 2, 3)) / (m.sum((1, 2, 3)) + eps)
    b = (i * (1 - m)).sum((1, 2, 3)) / ((1 - m).sum((1, 2, 3)) + eps)
    return (f - b) / (f + b + eps)


def contrast_loss(
    pred: torch.Tensor,
    target: torch.Tensor,
    pred_mask: torch.Tensor,
    mask: torch.Tensor,
    weight: torch.Tensor | None = None,
) -> torch.Tensor:
    """L2 of CMI(E) − CMI(Ê) with S as E's foreground and Ŝ as Ê's (per-sample weights optional)."""
    d = (cmi(target, mask) - cmi(pred, pred_mask)) ** 2
    return _wmean(d, weight)


def _wmean(v: torch.Tensor, weight: torch.Tensor | None) -> torch.Tensor:
    if weight is None:
        return v.mean()
    return (v * weight).sum() / weight.sum().clamp_min(1.0)


def chroma_lr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L_P^LR: mean of 4(Δr−Δg)² + (Δr+Δg−2Δb)², Δ = Ê − E on the [0, 1] scale."""
    d = to01(pred) - to01(target)
    dr, dg, db = d[:, 0], d[:, 1], d[:, 2]
    return (4 * (dr - dg) ** 2 + (dr + dg - 2 * db) ** 2).mean()


def chroma_hr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L_P^HR: mean of ((512+R̄)/256)ΔR² + 4ΔG² + ((767−R̄)/256)ΔB² (R̄ = mean red of Y and Ŷ on
    0–255, per pixel as in the 'redmean' colour distance; Δ on the [0, 1] scale)."""
    p, t = to01(pred), to01(target)
    d = p - t
    rbar = 255.0 * 0.5 * (p[:, 0] + t[:, 0])
    return (((512 + rbar) / 256) * d[:, 0] ** 2 + 4 * d[:, 1] ** 2 + ((767 - rbar) / 256) * d[:, 2] ** 2).mean()


def colour_lr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return 0.25 * chroma_lr(pred, target) + 0.75 * F.mse_loss(to01(pred), to01(target))


def colour_hr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return 0.25 * chroma_hr(pred, target) + 0.75 * F.mse_loss(to01(pred), to01(target))


def grad_mag2(x: torch.Tensor) -> torch.Tensor:
    ix, iy = sobel(intensity(x))
    return ix**2 + iy**2


def sharpness(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L1 of |∇Y|² − |∇Ŷ|² (3×3 Sobel on the intensity)."""
    return (grad_mag2(target) - grad_mag2(pred)).abs().mean()


# λ values are not published (architectures.md §3.4); ours, chosen so each term is O(1e-2..1e-1)
SESR_LAMBDAS = {"saliency": 0.1, "colour": 1.0, "content": 0.1, "contrast": 0.5, "sharpness": 0.05, "l1": 0.5}


def deep_sesr_loss(
    out: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
    lr_target: torch.Tensor,
    hr_target: torch.Tensor,
    mask: torch.Tensor,
    has_mask: torch.Tensor,
    content,
    lambdas: dict | None = None,
) -> dict:
    """Total = λs·Saliency + [λc·Colour + λf·Content + λt·Contrast]_LR + [λc·Colour + λf·Content +
    λg·Sharpness]_HR (+ λl1·L1 at LR and HR, our addition for PSNR stability).

    `has_mask` (N,) marks samples with saliency labels; the saliency and contrast terms use
    only those (the dissertation drops them for data sets without labels).
    """
    lam = {**SESR_LAMBDAS, **(lambdas or {})}
    enh, sr, sal = (t.float() for t in out)
    w = has_mask.float()
    bce = F.binary_cross_entropy(sal.clamp(1e-6, 1 - 1e-6), mask, reduction="none").mean((1, 2, 3))
    sal_l = _wmean(bce, w)
    con_l = contrast_loss(enh, lr_target, sal.detach(), mask, w) if w.sum() > 0 else enh.sum() * 0
    terms = {
        "saliency": sal_l,
        "contrast": con_l,
        "colour_lr": colour_lr(enh, lr_target),
        "colour_hr": colour_hr(sr, hr_target),
        "content_lr": content(enh, lr_target),
        "content_hr": content(sr, hr_target),
        "sharpness": sharpness(sr, hr_target),
        "l1": (enh - lr_target).abs().mean() + (sr - hr_target).abs().mean(),
    }
    total = (
        lam["saliency"] * terms["saliency"]
        + lam["colour"] * (terms["colour_lr"] + terms["colour_hr"])
        + lam["content"] * (terms["content_lr"] + terms["content_hr"])
        + lam["contrast"] * terms["contrast"]
        + lam["sharpness"] * terms["sharpness"]
        + lam["l1"] * terms["l1"]
    )
    return {"total": total, **{k: v.detach() for k, v in terms.items()}}


# ----------------------------------------------------------------------------------------------
# SRDRM
# ----------------------------------------------------------------------------------------------


def srdrm_loss(pred: torch.Tensor, target: torch.Tensor, content=None, lambda_content: float = 0.0) -> dict:
    """[K] SRDRM loss 0.8·MSE([-1,1]) + 0.2·P/255 (P = redmean chrominance on 0–255, no sqrt), plus
    our L1 and (optional) content term."""
    mse = F.mse_loss(pred, target)
    p = chroma_hr(pred, target) * 255.0  # chroma_hr is on [0,1]²; ×255² /255
    l1 = (pred - target).abs().mean()
    total = 0.8 * mse + 0.2 * p + l1
    out = {"mse": mse.detach(), "chroma": p.detach(), "l1": l1.detach()}
    if content is not None and lambda_content > 0:
        c = content(pred, target)
        total = total + lambda_content * c
        out["content"] = c.detach()
    out["total"] = total
    return out
