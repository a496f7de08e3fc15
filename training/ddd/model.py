"""The dissertation's CNN diver detector (Ch. 2, 'CNN-based Model for Single Diver Detection').

Layer table (dissertation Table 'Specification of the CNN-based model'), with a uniform width
multiplier `width` (1.0 = the published channel counts 64/192/192/192/128, FC 1024/128, RC 4096/192):

    Conv1 11x11/4, 'same' (TF pads 3 top/left, 4 bottom/right) 224 -> 56   (64·w ch)
    Pool1 3x3/2 valid 56 -> 27
    Conv2 5x5/1 same (192·w)            Pool2 3x3/2 valid 27 -> 13
    Conv3 3x3 (192·w)  Conv4 3x3 (192·w)  Conv5 3x3 (128·w)
    classifier: extra 3x3/2 valid pool 13 -> 6, FC1 (1024·w) FC2 (128) FC3 (n)
    regressor (on the unpooled Conv5 map, 13·13·C5): RC1 (4096·w) RC2 (192) RC3 (4n)

Unspecified in the dissertation, chosen here: ReLU after every conv / hidden FC, BatchNorm after
each conv (training from scratch on CPU converges far faster; folded into the conv at inference
by onnxruntime), dropout 0.3 before FC1/RC1, classifier outputs per-class *logits* trained with a
sigmoid cross-entropy (presence of each class, so 'no object' is both scores low — needed by the
multi-object mode where most proposals are background), regressor outputs sigmoid-normalised
(x1, y1, x2, y2) in [0, 1] of the input per class. The network subtracts 0.5 from its [0, 1] RGB
input itself, so the ONNX file is self-contained.
"""

from __future__ import annotations

import torch
from torch import nn

CLASSES = ("diver", "robot")


def _c(x: float) -> int:
    return max(8, int(round(x)))


class DiverCNN(nn.Module):
    def __init__(self, width: float = 0.5, n: int = len(CLASSES)) -> None:
        super().__init__()
        c1, c2, c5 = _c(64 * width), _c(192 * width), _c(128 * width)
        f1, r1 = _c(1024 * width), _c(4096 * width) // 4  # RC1 further narrowed (88.6 M weights at w = 1)
        self.n = n

        def block(cin, cout, k, pad):
            return [nn.Conv2d(cin, cout, k, padding=pad, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]

        self.features = nn.Sequential(
            nn.ZeroPad2d((3, 4, 3, 4)),
            nn.Conv2d(3, c1, 11, stride=4, bias=False),
            nn.BatchNorm2d(c1),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2),
            *block(c1, c2, 5, 2),
            nn.MaxPool2d(3, 2),
            *block(c2, c2, 3, 1),
            *block(c2, c2, 3, 1),
            *block(c2, c5, 3, 1),
        )
        self.pool = nn.MaxPool2d(3, 2)
        self.classifier = nn.Sequential(
            nn.Flatten(),
            nn.Dropout(0.3),
            nn.Linear(6 * 6 * c5, f1),
            nn.ReLU(inplace=True),
            nn.Linear(f1, 128),
            nn.ReLU(inplace=True),
            nn.Linear(128, n),
        )
        self.regressor = nn.Sequential(
            nn.Flatten(),
            nn.Dropout(0.3),
            nn.Linear(13 * 13 * c5, r1),
            nn.ReLU(inplace=True),
            nn.Linear(r1, 192),
            nn.ReLU(inplace=True),
            nn.Linear(192, 4 * n),
        )
        self.widths = {"conv": [c1, c2, c2, c2, c5], "fc": [f1, 128, n], "rc": [r1, 192, 4 * n]}

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (B, 3, 224, 224) float RGB in [0, 1] → (logits (B, n), boxes (B, n, 4) xyxy in [0, 1])."""
        f = self.features(x - 0.5)
        logits = self.classifier(self.pool(f))
        boxes = torch.sigmoid(self.regressor(f)).view(-1, self.n, 4)
        return logits, boxes


class Exported(nn.Module):
    """What goes into the ONNX file: outputs `scores` (sigmoid) and `boxes`."""

    def __init__(self, net: DiverCNN) -> None:
        super().__init__()
        self.net = net

    def forward(self, x):
        logits, boxes = self.net(x)
        return torch.sigmoid(logits), boxes
