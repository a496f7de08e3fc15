"""Model ids → PyTorch modules, scales and output names (shared by training, export, eval)."""

from __future__ import annotations

from dataclasses import dataclass

from torch import nn


@dataclass(frozen=True)
class Spec:
    id: str
    family: str  # funie | funie-up | sesr | srdrm
    scale: int = 1
    gan: bool = False
    fenet: str = "1d"


SPECS = {
    "funie-gan": Spec("funie-gan", "funie"),
    "funie-gan-up": Spec("funie-gan-up", "funie-up"),
    "deep-sesr-2x": Spec("deep-sesr-2x", "sesr", 2),
    "deep-sesr-3x": Spec("deep-sesr-3x", "sesr", 3),
    "deep-sesr-4x": Spec("deep-sesr-4x", "sesr", 4),
    "deep-sesr-2x-2d": Spec("deep-sesr-2x-2d", "sesr", 2, fenet="2d"),
    "srdrm-2x": Spec("srdrm-2x", "srdrm", 2),
    "srdrm-4x": Spec("srdrm-4x", "srdrm", 4),
    "srdrm-8x": Spec("srdrm-8x", "srdrm", 8),
    "srdrm-gan-2x": Spec("srdrm-gan-2x", "srdrm", 2, gan=True),
    "srdrm-gan-4x": Spec("srdrm-gan-4x", "srdrm", 4, gan=True),
}


def spec(model_id: str) -> Spec:
    try:
        return SPECS[model_id]
    except KeyError:
        raise ValueError(f"unknown model {model_id!r}; choose from {', '.join(SPECS)}") from None


def build(model_id: str, width: float = 1.0, residual: bool = False) -> nn.Module:
    """The trainable module for an id (FUnIE-GAN-UP: the 4-network container). `residual`:
    our global-skip variants (FUnIE-GAN: input skip; SRDRM: bicubic skip) — see the model classes."""
    s = spec(model_id)
    if s.family == "funie":
        from .models.funie_gan import FunieGenerator

        return FunieGenerator(width, residual=residual)
    if s.family == "funie-up":
        from .models.funie_gan import FunieGanUP

        return FunieGanUP(width, residual=residual)
    if s.family == "sesr":
        from .models.deep_sesr import DeepSESR

        return DeepSESR(s.scale, width, s.fenet, residual=residual)
    from .models.srdrm import SRDRM

    return SRDRM(s.scale, width, out_kernel=9 if s.gan else 5, skip="bicubic" if residual else "none")


def inference_module(model_id: str, net: nn.Module) -> nn.Module:
    """The network that is exported/served (FUnIE-GAN-UP: its distorted → enhanced generator)."""
    return net.g_f if spec(model_id).family == "funie-up" else net


def output_names(model_id: str) -> list[str]:
    fam = spec(model_id).family
    if fam in ("funie", "funie-up"):
        return ["enhanced"]
    if fam == "sesr":
        return ["enhanced_lr", "sesr", "saliency"]
    return ["sr"]
