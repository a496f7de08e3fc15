"""SRDRM and the SRDRM-GAN generator (architectures.md §4).

A Deep Residual Multiplier (DRM, ×2): head conv 4×4 'same' → ReLU (= l1); 8 residual blocks
(conv3 → BN(0.5) → ReLU → conv3 → BN(0.5), + input); post conv 4×4 → BN(0.8), + l1; nearest Up2
→ conv 3×3 to 256 → ReLU. n ∈ {1, 2, 3} DRMs in series give 2^n×, then one conv to 3 channels
with tanh (5×5 for SRDRM, 9×9 for the SRDRM-GAN generator). Full width: 830,851 / 1,901,571 /
2,972,291 parameters (SRDRM 2×/4×/8×), 873,859 / 1,944,579 / 3,015,299 (GAN generator).
4×4 stride-1 'same' pads 1 top/left and 2 bottom/right (Keras). Input LR in [-1, 1], any size;
output exactly 2^n × the input size.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .common import ch, same_conv


def _bn(c: int, keras_momentum: float) -> nn.BatchNorm2d:
    return nn.BatchNorm2d(c, eps=1e-3, momentum=1.0 - keras_momentum)


class _Res(nn.Module):
    def __init__(self, c: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(c, c, 3, 1, 1), _bn(c, 0.5), nn.ReLU(inplace=True), nn.Conv2d(c, c, 3, 1, 1), _bn(c, 0.5)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class DRM(nn.Module):
    def __init__(self, cin: int, width: float = 1.0, n_res: int = 8) -> None:
        super().__init__()
        c, cu = ch(64, width), ch(256, width)
        self.head = nn.Sequential(same_conv(cin, c, 4, 1), nn.ReLU(inplace=True))
        self.res = nn.Sequential(*[_Res(c) for _ in range(n_res)])
        self.post = nn.Sequential(same_conv(c, c, 4, 1), _bn(c, 0.8))
        self.up = nn.Sequential(
            nn.Upsample(scale_factor=2, mode="nearest"), nn.Conv2d(c, cu, 3, 1, 1), nn.ReLU(inplace=True)
        )
        self.out_channels = cu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        l1 = self.head(x)
        return self.up(self.post(self.res(l1)) + l1)


class SRDRM(nn.Module):
    """SRDRM (`out_kernel=5`) or the SRDRM-GAN generator (`out_kernel=9`) for `scale` ∈ {2, 4, 8}."""

    def __init__(
        self, scale: int = 2, width: float = 1.0, out_kernel: int = 5, n_res: int = 8, skip: str = "none"
    ) -> None:
        """`skip="bicubic"` is our variant (VDSR-style global residual, not the authors'): output =
        ``clip(bicubic↑(x) + conv_out, -1, 1)`` with the output conv starting at zero, so the untrained
        net *is* bicubic up-sampling and the DRMs learn only the missing detail."""
        super().__init__()
        if skip not in ("none", "bicubic"):
            raise ValueError(f"skip must be 'none' or 'bicubic', got {skip!r}")
        self.skip = skip
        n = {2: 1, 4: 2, 8: 3}[scale]
        blocks, cin = [], 3
        for _ in range(n):
            blocks.append(DRM(cin, width, n_res))
            cin = blocks[-1].out_channels
        self.blocks = nn.Sequential(*blocks)
        self.out = nn.Conv2d(cin, 3, out_kernel, 1, out_kernel // 2)
        self.scale = scale
        self.width = width

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.out(self.blocks(x))
        if self.skip == "bicubic":
            up = nn.functional.interpolate(x, scale_factor=self.scale, mode="bicubic", align_corners=False)
            return torch.clamp(up + z, -1.0, 1.0)
        return torch.tanh(z)

    @torch.no_grad()
    def zero_output(self) -> None:
        self.out.weight.zero_()
        self.out.bias.zero_()


def srdrm_gan_generator(scale: int = 2, width: float = 1.0) -> SRDRM:
    return SRDRM(scale, width, out_kernel=9)


# atanh(x) on [0, 1] as a sum of ReLU ramps (chord slopes between the knots below) so that the
# tanh output layer starts as the identity of the interpolated signal
_T = (0.0, 0.2, 0.4, 0.55, 0.7, 0.8, 0.9, 0.95, 0.985)
_CHORDS = [(np.arctanh(b) - np.arctanh(a)) / (b - a) for a, b in zip(_T[:-1], _T[1:])]
_KNOTS = _T[1:-1]
_SLOPES = tuple([_CHORDS[0]] + [b - a for a, b in zip(_CHORDS[:-1], _CHORDS[1:])])
_ROWS = 6 + 6 * len(_KNOTS)


def _sharpen_taps(n_stages: int, taps: int = 5) -> np.ndarray:
    """1-D kernel g such that n × (nearest ×2 → [1,2,1]/4 tent) → g equals PIL bicubic ×2^n
    (least squares on random smooth signals; exact for n = 1: [-3/32, 0, 19/16, 0, -3/32])."""
    from PIL import Image

    rng = np.random.default_rng(0)
    f = 2**n_stages
    rows, ys = [], []
    for _ in range(60):
        s = (np.cumsum(rng.standard_normal(48)) * 0.1 + rng.standard_normal(48) * 0.05).astype(np.float32)
        up = np.asarray(Image.fromarray(np.tile(s[None], (4, 1)), mode="F").resize((48 * f, 4), Image.BICUBIC))[1]
        x = s
        for _ in range(n_stages):
            x = np.convolve(np.pad(np.repeat(x, 2), 1, mode="edge"), [0.25, 0.5, 0.25], "valid")
        pad = np.pad(x, taps // 2, mode="edge")
        a = np.stack([pad[i : i + len(x)] for i in range(taps)], 1)
        m = 4 * f
        rows.append(a[m:-m])
        ys.append(up[m:-m])
    g, *_ = np.linalg.lstsq(np.concatenate(rows), np.concatenate(ys), rcond=None)
    return g


@torch.no_grad()
def interpolation_init(model: SRDRM) -> SRDRM:
    """Initialise SRDRM so that it starts as bicubic-like ×2^n interpolation (our choice, not the
    authors'): six 'sign' channels relu(±x_c) are carried through every DRM (head = identity taps,
    residual blocks and the post block start at zero through zero BN gains), each nearest Up2 is
    followed by a [1,2,1]²/16 tent (= bilinear, half-pixel centres), the last up-conv adds ReLU
    ramps relu(x − t) so the output conv can undo the tanh (piecewise-linear atanh), and the output
    conv reads only those channels at first (the first 48 up-sampling channels are used), through a 5×5
    sharpening kernel that turns the bilinear cascade into PIL bicubic (exact for 2×, least squares for
    4×/8×). Every other weight keeps its random init, so training learns the residual detail on top of
    interpolation. Needs ≥ 48 up-sampling channels (width ≥ 0.1875).
    """
    tent = torch.tensor([1.0, 2.0, 1.0])
    tent = torch.outer(tent, tent) / 16.0
    n = len(model.blocks)
    for k, drm in enumerate(model.blocks):
        head = drm.head[0][1]
        head.weight[:6].zero_()
        head.bias[:6].zero_()
        for c in range(3):
            if k == 0:  # RGB input; the 4×4 'same' conv (pad 1|2) sees input pixel i at tap 1
                head.weight[c, c, 1, 1] = 1.0
                head.weight[3 + c, c, 1, 1] = -1.0
            else:
                head.weight[c, c, 1, 1] = 1.0
                head.weight[3 + c, 3 + c, 1, 1] = 1.0
        for r in drm.res:
            nn.init.zeros_(r.body[-1].weight)
            nn.init.zeros_(r.body[-1].bias)
        nn.init.zeros_(drm.post[1].weight)
        nn.init.zeros_(drm.post[1].bias)
        up = drm.up[1]
        rows = _ROWS if k == n - 1 else 6
        if up.out_channels < rows:
            raise ValueError(f"interpolation_init needs at least {_ROWS} up-sampling channels")
        up.weight[:rows].zero_()
        up.bias[:rows].zero_()
        for j in range(6):
            up.weight[j, j] = tent
        if k == n - 1:
            for q, t in enumerate(_KNOTS):
                for j in range(6):
                    row = 6 + q * 6 + j
                    up.weight[row, j] = tent
                    up.bias[row] = -t
    out = model.out
    out.weight.zero_()
    out.bias.zero_()
    k = out.kernel_size[0]
    g = np.zeros(k)
    # 2×: exact bilinear → PIL-bicubic kernel; 4×/8×: the fitted kernels are unstable, stay bilinear
    g5 = _sharpen_taps(1) if (k >= 5 and n == 1) else np.array([0.0, 0.0, 1.0, 0.0, 0.0])
    g[k // 2 - 2 : k // 2 + 3] = g5  # bilinear cascade → bicubic
    sharp = torch.from_numpy(np.outer(g, g)).float()
    for c in range(3):
        out.weight[c, c] = _SLOPES[0] * sharp
        out.weight[c, 3 + c] = -_SLOPES[0] * sharp
        for q in range(len(_KNOTS)):
            out.weight[c, 6 + q * 6 + c] = _SLOPES[q + 1] * sharp
            out.weight[c, 6 + q * 6 + 3 + c] = -_SLOPES[q + 1] * sharp
    return model


def freeze_interpolation_path(model: SRDRM) -> list:
    """Keep the weights that carry the interpolation (see :func:`interpolation_init`) fixed by
    zeroing their gradients; everything else (all residual blocks, the other channels, the output
    conv's other inputs) trains, so the net learns a correction on top of bicubic-like SR."""
    hooks = []
    n = len(model.blocks)

    def mask_hook(mask):
        return lambda grad: grad * mask

    for k, drm in enumerate(model.blocks):
        head = drm.head[0][1]
        m = torch.ones_like(head.weight)
        m[:6] = 0
        hooks.append(head.weight.register_hook(mask_hook(m)))
        mb = torch.ones_like(head.bias)
        mb[:6] = 0
        hooks.append(head.bias.register_hook(mask_hook(mb)))
        up = drm.up[1]
        rows = _ROWS if k == n - 1 else 6
        m = torch.ones_like(up.weight)
        m[:rows] = 0
        hooks.append(up.weight.register_hook(mask_hook(m)))
        mb = torch.ones_like(up.bias)
        mb[:rows] = 0
        hooks.append(up.bias.register_hook(mask_hook(mb)))
    m = torch.ones_like(model.out.weight)
    m[:, :_ROWS] = 0
    hooks.append(model.out.weight.register_hook(mask_hook(m)))
    return hooks
