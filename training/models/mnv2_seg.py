"""SUIM segmenter on a pretrained ImageNet MobileNetV2 encoder with a Lite R-ASPP decoder.

Encoder: torchvision's MobileNetV2 1.0 feature extractor (Sandler et al. 2018; inverted residual
settings t, c, n, s below), read from ``../shared/reference/pretrained/mobilenet_v2_imagenet_int8.tflite``
(Apache-2.0, ImageNet-1k). That file is an int8 post-training-quantised export with BatchNorm
already folded into each convolution, so the encoder here is conv + bias + ReLU6 with no BN layer;
weights are dequantised per output channel as (q − zero_point) × scale (:func:`load_tflite_mobilenet_v2`).
The final 1×1 conv to 1,280 channels is not used (the decoder reads the 320-channel block 17).

Decoder: Lite R-ASPP (Howard et al. 2019, "Searching for MobileNetV3" §6.3), the segmentation head
designed for this encoder class: a 1×1 conv branch on the stride-32 features gated by a global-pool
sigmoid branch, bilinear ×2 to stride 16 and fused with block 13 (96 ch), then ×2 to stride 8 fused
with block 6 (32 ch); two 3×3 output convs give the two SUIM-Net heads (5-class sigmoid, 8-class
softmax; same names and targets as :class:`training.models.suim_net.SuimNet`), upsampled ×8.
This model is ours: the dissertation's SUIM benchmark (Ch. 8) compares SUIM-Net with such
pretrained-encoder segmenters (e.g. DeepLabV3, PSPNet with ResNet/MobileNet encoders).

Input: RGB in [0, 1]; ImageNet mean/std normalisation is part of the module (the tflite file takes
torchvision-normalised input).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

#: (expansion t, channels c, repeats n, first stride s) — torchvision / the paper's Table 2.
SETTINGS = ((1, 16, 1, 1), (6, 24, 2, 2), (6, 32, 3, 2), (6, 64, 4, 2), (6, 96, 3, 1), (6, 160, 3, 2), (6, 320, 1, 1))
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
HEADS = {"c5": 5, "c8": 8}


def _conv(cin: int, cout: int, k: int, stride: int = 1, groups: int = 1, act: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Conv2d(cin, cout, k, stride, k // 2, groups=groups, bias=True)]
    if act:
        layers.append(nn.ReLU6(inplace=True))
    return nn.Sequential(*layers)


class InvertedResidual(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int, t: int) -> None:
        super().__init__()
        hidden = cin * t
        layers: list[nn.Module] = []
        if t != 1:
            layers.append(_conv(cin, hidden, 1))
        layers += [_conv(hidden, hidden, 3, stride, groups=hidden), _conv(hidden, cout, 1, act=False)]
        self.block = nn.Sequential(*layers)
        self.residual = stride == 1 and cin == cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.block(x)
        return x + y if self.residual else y


class MobileNetV2Encoder(nn.Module):
    """Stem + 17 inverted residual blocks (BN folded); returns the stride-8, -16 and -32 features."""

    TAPS = (6, 13, 17)  #: feature index after which (stride 8: 32 ch, 16: 96 ch, 32: 320 ch)

    def __init__(self) -> None:
        super().__init__()
        feats: list[nn.Module] = [_conv(3, 32, 3, 2)]
        cin = 32
        for t, c, n, s in SETTINGS:
            for i in range(n):
                feats.append(InvertedResidual(cin, c, s if i == 0 else 1, t))
                cin = c
        self.features = nn.ModuleList(feats)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = (x - self.mean) / self.std
        taps = []
        for i, f in enumerate(self.features):
            x = f(x)
            if i in self.TAPS:
                taps.append(x)
        return taps

    def convs(self) -> list[nn.Conv2d]:
        """Every Conv2d in execution order (52: stem, then each block's expand / depthwise / project)."""
        return [m for m in self.features.modules() if isinstance(m, nn.Conv2d)]


def _bn_relu(cin: int, cout: int, k: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, 1, k // 2, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class LiteRASPP(nn.Module):
    def __init__(self, c8: int = 32, c16: int = 96, c32: int = 320, mid: int = 128) -> None:
        super().__init__()
        self.cbr = _bn_relu(c32, mid)
        self.scale = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Conv2d(c32, mid, 1), nn.Sigmoid())
        self.fuse16 = _bn_relu(mid + c16, mid, 3)
        self.fuse8 = _bn_relu(mid + c8, 96, 3)
        self.heads = nn.ModuleDict({h: nn.Conv2d(96, n, 3, 1, 1) for h, n in HEADS.items()})

    def forward(self, f8: torch.Tensor, f16: torch.Tensor, f32: torch.Tensor) -> dict[str, torch.Tensor]:
        x = self.cbr(f32) * self.scale(f32)
        x = F.interpolate(x, size=f16.shape[-2:], mode="bilinear", align_corners=False)
        x = self.fuse16(torch.cat([x, f16], 1))
        x = F.interpolate(x, size=f8.shape[-2:], mode="bilinear", align_corners=False)
        x = self.fuse8(torch.cat([x, f8], 1))
        return {h: m(x) for h, m in self.heads.items()}


class MobileNetV2Seg(nn.Module):
    """RGB [0, 1] (B, 3, H, W) → {"c5": (B, 5, H, W), "c8": (B, 8, H, W)} logits (H, W multiples of 32)."""

    def __init__(self) -> None:
        super().__init__()
        self.encoder = MobileNetV2Encoder()
        self.decoder = LiteRASPP()
        self.head_names = tuple(HEADS)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.decoder(*self.encoder(x))
        return {h: F.interpolate(v, size=x.shape[-2:], mode="bilinear", align_corners=False) for h, v in out.items()}


# -- the pretrained weights ---------------------------------------------------------------------------


def _tensor_array(model, graph, idx: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(raw values, scale, zero point) of a constant tflite tensor."""
    import tflite

    t = graph.Tensors(idx)
    dtype = {
        tflite.TensorType.INT8: np.int8,
        tflite.TensorType.INT32: np.int32,
        tflite.TensorType.FLOAT32: np.float32,
        tflite.TensorType.UINT8: np.uint8,
    }[t.Type()]
    raw = model.Buffers(t.Buffer()).DataAsNumpy()
    arr = np.frombuffer(raw.tobytes(), dtype=dtype).reshape(t.ShapeAsNumpy())
    q = t.Quantization()
    scale = q.ScaleAsNumpy() if q is not None and q.ScaleLength() else np.ones(1, np.float32)
    zp = q.ZeroPointAsNumpy() if q is not None and q.ZeroPointLength() else np.zeros(1, np.int64)
    return arr, np.asarray(scale, np.float32), np.asarray(zp, np.int64)


def read_tflite_convs(path: Path) -> list[dict]:
    """The CONV_2D / DEPTHWISE_CONV_2D layers of a tflite file in execution order, dequantised:
    ``{"depthwise", "weight" (OIHW float32), "bias", "stride"}``."""
    import tflite

    buf = Path(path).read_bytes()
    model = tflite.Model.GetRootAsModel(buf, 0)
    g = model.Subgraphs(0)
    out = []
    for i in range(g.OperatorsLength()):
        op = g.Operators(i)
        code = model.OperatorCodes(op.OpcodeIndex())
        bc = max(code.BuiltinCode(), code.DeprecatedBuiltinCode())
        if bc not in (tflite.BuiltinOperator.CONV_2D, tflite.BuiltinOperator.DEPTHWISE_CONV_2D):
            continue
        dw = bc == tflite.BuiltinOperator.DEPTHWISE_CONV_2D
        w_q, w_s, w_z = _tensor_array(model, g, op.Inputs(1))
        b_q, b_s, b_z = _tensor_array(model, g, op.Inputs(2))
        # per-output-channel quantisation: axis 0 for conv (O, H, W, I), axis 3 for depthwise (1, H, W, C)
        shape = (1, 1, 1, -1) if dw else (-1, 1, 1, 1)
        w = (w_q.astype(np.float32) - w_z.reshape(shape)) * w_s.reshape(shape)
        # tflite layouts: conv (O, H, W, I); depthwise (1, H, W, C) → torch OIHW
        w = w.transpose(3, 0, 1, 2) if dw else w.transpose(0, 3, 1, 2)
        b = (b_q.astype(np.float32) - b_z) * b_s
        opts = op.BuiltinOptions()
        o = tflite.DepthwiseConv2DOptions() if dw else tflite.Conv2DOptions()
        o.Init(opts.Bytes, opts.Pos)
        out.append(
            {
                "depthwise": dw,
                "weight": np.ascontiguousarray(w, np.float32),
                "bias": b.astype(np.float32),
                "stride": int(o.StrideH()),
            }
        )
    return out


def load_tflite_mobilenet_v2(encoder: MobileNetV2Encoder, path: Path) -> int:
    """Copy the tflite MobileNetV2's convolutions into ``encoder`` (in order, shapes checked; the
    1×1 conv to 1,280 channels at the end of the file is not part of the encoder). Returns the number
    of convolutions loaded."""
    layers = read_tflite_convs(path)
    convs = encoder.convs()
    if len(layers) < len(convs):
        raise ValueError(f"{path.name}: {len(layers)} convolutions, the encoder needs {len(convs)}")
    for conv, layer in zip(convs, layers):
        if tuple(conv.weight.shape) != layer["weight"].shape or conv.stride[0] != layer["stride"]:
            raise ValueError(
                f"{path.name}: layer shape {layer['weight'].shape} / stride {layer['stride']} does not "
                f"match {tuple(conv.weight.shape)} / {conv.stride[0]}"
            )
        with torch.no_grad():
            conv.weight.copy_(torch.from_numpy(layer["weight"]))
            conv.bias.copy_(torch.from_numpy(layer["bias"]))
    return len(convs)
