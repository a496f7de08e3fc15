"""Run in a subprocess by the memory tests: one model, many requests, RSS after each (JSON on stdout).

Usage: python memory_probe.py MODEL_ID_OR_ONNX WIDTH HEIGHT REQUESTS
(an ``.onnx`` path is loaded as a 2× any-size SR model with a generated card).
"""

from __future__ import annotations

import json
import os
import sys

os.environ.setdefault("SEASCOPE_BACKEND", "onnxruntime:fp32")


from probe_rss import peak_rss_mb


def main() -> None:
    import numpy as np

    from app.inference.backends.base import rss_mb
    from app.inference.card import ModelCard
    from app.inference.onnx_model import OnnxModel
    from app.inference.registry import SHIPPED_MODELS_DIR, Registry

    target, w, h, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    if target.endswith(".onnx"):
        card = ModelCard(
            id="probe-sr",
            name="probe",
            task="superres",
            kind="onnx",
            scale=2,
            inputs=[{"value_range": (0, 1), "resize": "none"}],
            outputs=[{"name": "sr", "kind": "image", "value_range": (0, 1)}],
        )
        model = OnnxModel(card, target, 2)
    else:
        reg = Registry(2, builtin=False)
        reg.scan(SHIPPED_MODELS_DIR)
        model = reg.get(target)
    img = (np.random.default_rng(0).random((h, w, 3)) * 255).astype(np.uint8)
    base = rss_mb()
    after = []
    shape, shapes = None, {}
    for _ in range(n):
        out = model.predict(img)
        shape = list(next(iter(out.values())).shape)
        shapes = {k: list(v.shape) for k, v in out.items() if hasattr(v, "shape")}
        del out
        after.append(rss_mb())
    peak = peak_rss_mb()
    print(json.dumps({"base_mb": base, "after_mb": after, "peak_mb": peak, "shape": shape, "shapes": shapes}))


if __name__ == "__main__":
    main()
