"""Registry entries for the classical enhancement baselines (no weights; FUnIE-GAN tables, Ch. 5)."""

from __future__ import annotations

import json
from pathlib import Path

from app.inference.card import ModelCard, OutputSpec
from app.inference.classical import FunctionModel, image_function

MEASURED = Path(__file__).with_name("measured.json")


def _measured() -> dict:
    try:
        return json.loads(MEASURED.read_text())
    except (OSError, ValueError):
        return {}


def models():
    from app.systems.enhancement.classical import CLASSICAL

    measured = _measured()

    for spec in CLASSICAL.values():
        card = ModelCard(
            id=spec.id,
            name=spec.name,
            task="enhance",
            version="1.0.0",
            kind="classical",
            architecture=spec.architecture,
            parameters=0,
            outputs=[
                OutputSpec(
                    name="enhanced",
                    kind="image",
                    shape="(H, W, 3)",
                    dtype="uint8",
                    value_range=(0, 255),
                    description="enhanced RGB image, same size as the input",
                )
            ],
            params=dict(spec.params),
            training={"data": "none (non-learned algorithm)", "recipe": "none"},
            metrics={**measured.get(spec.id, {}), "protocol": measured.get("_about", "")}
            if spec.id in measured
            else {},
            license="MIT (SeaScope implementation)",
            references=list(spec.references),
            dissertation="Ch. 5 'Experimental Validation' — classical baselines of the FUnIE-GAN comparison",
            notes=spec.notes,
        )
        fn = image_function(spec.fn, "enhanced")
        yield card, (lambda card=card, fn=fn: FunctionModel(card, fn))
