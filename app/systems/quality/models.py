"""Non-learned image-quality models: UIQM (Panetta et al. 2016; dissertation Appendix, Eq. UIQM)."""

from __future__ import annotations

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel


def _uiqm(image, resize: int = 0):
    from app.metrics.uiqm import uiqm

    if resize < 0:
        raise ValueError("resize must be >= 0 (0 = measure at the input size)")
    return {k: float(v) for k, v in uiqm(image, resize=(resize, resize) if resize else None).items()}


def models():
    outputs = [
        OutputSpec(name="uiqm", kind="scalar", dtype="float", description="0.0282·UICM + 0.2953·UISM + 3.5753·UIConM"),
        OutputSpec(name="uicm", kind="scalar", dtype="float", description="colourfulness"),
        OutputSpec(name="uism", kind="scalar", dtype="float", description="sharpness"),
        OutputSpec(name="uiconm", kind="scalar", dtype="float", description="contrast"),
    ]
    card = ModelCard(
        id="uiqm",
        name="UIQM image-quality measure",
        task="quality",
        kind="classical",
        architecture="UICM (alpha-trimmed chroma statistics) + UISM (Sobel EME) + UIConM (PLIP logAMEE)",
        outputs=outputs,
        params={"resize": 0},
        training={"data": "none (non-learned measure)"},
        references=[
            "Panetta, Gao, Agaian. Human-visual-system-inspired underwater image quality measures. IEEE JOE 2016"
        ],
        dissertation="Appendix 'Image-quality Analysis', Eq. UIQM",
        notes="See app/metrics/uiqm.py for the exact definition and constants followed.",
    )
    yield card, (lambda: FunctionModel(card, _uiqm))
