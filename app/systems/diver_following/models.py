"""Registry provider of the diver-following system: model `ddd` (task `detect`, output `boxes`).

The generic `OnnxModel` decodes only images / maps, so `ddd` is a `FunctionModel` around
`ddd.DDDetector` (its own onnxruntime session, created lazily and thread-safely, with the
pre/post-processing of `ddd.py`). Weights: `app/models/ddd/model.onnx`; the card's training
record and measured metrics: `app/models/ddd/ddd.json` (written by `training/ddd/export.py` and
`seascope bench follow --write-card`; not named card.json so the ONNX scanner leaves it alone).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from app.inference.card import ModelCard, OutputSpec, TensorSpec, WeightsInfo
from app.inference.classical import FunctionModel

REFERENCES = [
    "Islam, Fulton, Sattar: Toward a generic diver-following algorithm: balancing robustness and efficiency "
    "in deep visual detection, IEEE RA-L 2019",
    "Islam, Fulton, Sattar: Robot-to-robot relative pose estimation / Understanding human motion and gestures "
    "for underwater human-robot collaboration, JFR 2019 (field experiments, visual servo)",
    "Felzenszwalb, Huttenlocher: Efficient graph-based image segmentation, IJCV 2004 (region proposals)",
]

_lock = threading.Lock()
_detector = None


def _get_detector():
    global _detector
    with _lock:
        if _detector is None:
            from app.systems.diver_following.ddd import DDDetector

            _detector = DDDetector()
        return _detector


def ddd_predict(image: np.ndarray, mode: str = "single", score_threshold: float = 0.5, nms_iou: float = 0.45,
                max_proposals: int = 24) -> dict[str, Any]:
    if mode not in ("single", "multi"):
        raise ValueError("mode must be 'single' or 'multi'")
    if not 0.0 <= score_threshold <= 1.0 or not 0.0 < nms_iou <= 1.0:
        raise ValueError("score_threshold in [0, 1] and nms_iou in (0, 1] required")
    boxes = _get_detector().detect(image, mode, score_threshold, nms_iou, max(1, int(max_proposals)))
    return {"boxes": boxes}


def ddd_card() -> ModelCard:
    from app.systems.diver_following.ddd import NET, ONNX_PATH, read_meta

    meta = read_meta()
    weights = None
    if ONNX_PATH.is_file():
        from app.store.files import sha256_file

        weights = WeightsInfo(file="model.onnx", sha256=sha256_file(ONNX_PATH), bytes=ONNX_PATH.stat().st_size,
                              precision=str(meta.get("precision", "fp32")))
    return ModelCard(
        id="ddd",
        name="Deep diver detector (CNN, diver / robot)",
        task="detect",
        version=str(meta.get("version", "1.0.0")),
        kind="onnx",
        architecture=meta.get("architecture", "dissertation CNN: Conv1–Conv5 + classifier FC1–FC3 + regressor "
                                              "RC1–RC3, 224×224 RGB input, classes diver / robot"),
        parameters=int(meta.get("parameters", 0)),
        inputs=[TensorSpec(name="image", value_range=(0, 255), network_size=(NET, NET), resize="resize")],
        outputs=[OutputSpec(name="boxes", kind="boxes", dtype="json",
                            description='[{"label": "diver"|"robot", "score", "box": [x, y, w, h]}] in input pixels, '
                                        "best first")],
        params={"mode": "single", "score_threshold": 0.5, "nms_iou": 0.45, "max_proposals": 24},
        weights=weights,
        training=meta.get("training", {}),
        metrics=meta.get("metrics", {}),
        license="MIT",
        references=REFERENCES,
        dissertation="Ch. 2 'Balancing Robustness and Efficiency in Diver Following' — Deep Diver Detection",
        notes=meta.get("notes", "") + ("" if weights else " Weights missing: train with `python -m training.ddd.train` "
                                       "and export with `python -m training.ddd.export`."),
    )


def models():
    card = ddd_card()
    yield card, (lambda c=card: FunctionModel(c, ddd_predict))
