"""Bicubic up-sampling as registered super-resolution models: the baseline every SR table in the
dissertation compares against (Ch. 6 Table SESR, Ch. 8 'Is a Standalone Super-resolution Module
Useful?'), and the zoom fallback when no learned SR model is installed."""

from __future__ import annotations

import cv2
import numpy as np

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel

SCALES = (2, 3, 4, 8)


def bicubic_upsample(image: np.ndarray, scale: int) -> np.ndarray:
    """`(H, W, 3) uint8` → `(scale·H, scale·W, 3) uint8` with OpenCV's bicubic kernel (a = −0.75)."""
    h, w = image.shape[:2]
    return cv2.resize(image, (w * scale, h * scale), interpolation=cv2.INTER_CUBIC)


def models():
    for s in SCALES:
        card = ModelCard(
            id=f"bicubic-{s}x",
            name=f"Bicubic {s}×",
            task="superres",
            kind="classical",
            architecture="bicubic interpolation (OpenCV INTER_CUBIC, a = -0.75)",
            outputs=[
                OutputSpec(
                    name="sr",
                    kind="image",
                    shape=f"({s}H, {s}W, 3)",
                    value_range=(0, 255),
                    description=f"{s}× up-sampled image",
                )
            ],
            training={"data": "none (interpolation)"},
            references=["Keys, Cubic convolution interpolation for digital image processing, IEEE TASSP 1981"],
            dissertation="baseline of the SR comparisons (Ch. 6 and Ch. 8)",
            scale=s,
        )
        yield card, (lambda card=card, s=s: FunctionModel(card, lambda img: {"sr": bicubic_upsample(img, s)}))
