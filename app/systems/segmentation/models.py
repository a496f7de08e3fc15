"""Registry provider: `suim-net-rsb` and `suim-net-vgg` (task `segment`, Ch. 8 SUIM-Net).

The generic `OnnxModel` cannot threshold / arg-max and colour SUIM maps, so each id is a
:class:`SuimPredictor` around its own lazily created onnxruntime session. Files per model in
``app/models/<id>/``: ``model.onnx`` (written by ``training.suim_train.ship``: input ``input``
``(1, 3, H, W)`` RGB in [0, 1] at the network size; outputs ``probs5`` ``(1, 5, H, W)`` sigmoid
(RO, FV, HD, RI, WR) and ``probs8`` ``(1, 8, H, W)`` softmax) and ``suim.json`` — the card record
(training, metrics, deviations); not named card.json so the generic ONNX scanner leaves it alone.

Outputs: ``mask`` — SUIM RGB codes at the input size; ``classes`` — per-class pixel shares.
Params: ``classes`` 5 | 8 (the head; default 8), ``threshold`` for the 5-class sigmoid maps.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.frames import check_rgb
from app.inference.base import ParamError, merge_params
from app.inference.card import ModelCard, OutputSpec, TensorSpec, WeightsInfo
from app.systems.segmentation import suim

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
IDS = {"suim-net-rsb": ("SUIM-Net RSB", (320, 240)), "suim-net-vgg": ("SUIM-Net VGG", (320, 256))}
REFERENCES = ["Islam, Edge, Xiao, Luo, Mehtaz, Morse, Enan, Sattar: Semantic segmentation of underwater imagery: "
              "dataset and benchmark, IROS 2020"]


def read_meta(model_id: str) -> dict:
    p = MODELS_DIR / model_id / "suim.json"
    return json.loads(p.read_text(encoding="utf-8")) if p.is_file() else {}


def suim_card(model_id: str) -> ModelCard:
    from app.store.files import sha256_file

    name, size = IDS[model_id]
    meta = read_meta(model_id)
    onnx_path = MODELS_DIR / model_id / "model.onnx"
    weights = None
    if onnx_path.is_file():
        weights = WeightsInfo(file="model.onnx", sha256=sha256_file(onnx_path), bytes=onnx_path.stat().st_size,
                              precision=str(meta.get("precision", "fp32")))
    return ModelCard(
        id=model_id, name=name, task="segment", kind="onnx", version=str(meta.get("version", "0.1.0")),
        architecture=meta.get("architecture", name), parameters=int(meta.get("parameters", 0)),
        inputs=[TensorSpec(name="image", value_range=(0, 1), network_size=size, resize="resize")],
        outputs=[OutputSpec(name="mask", kind="mask", shape="(H, W, 3)", value_range=(0, 255),
                            description="SUIM RGB codes (BW 000, HD 001, PF 010, WR 011, RO 100, RI 101, FV 110, "
                                        "SR 111) at the input size"),
                 OutputSpec(name="classes", kind="json", dtype="json",
                            description="[{code, name, rgb, share}] pixel share of each class the head outputs")],
        params={"classes": 8, "threshold": 0.5}, weights=weights,
        training=meta.get("training", {}), metrics=meta.get("metrics", {}), license="MIT", references=REFERENCES,
        dissertation="Chapter 8, 'Semantic Segmentation of Underwater Imagery' (SUIM-Net)",
        notes=meta.get("notes", ""), deviations=meta.get("deviations", []),
        parameters_published=meta.get("parameters_published", {}),
    )


class SuimPredictor:
    """RGB uint8 image → ``{"mask": (H, W, 3) uint8, "classes": [...]}`` through the ONNX model."""

    def __init__(self, card: ModelCard, path: Path, threads: int = 1) -> None:
        self.card, self.path, self.threads = card, Path(path), threads
        self._sess = None
        self._lock = threading.Lock()

    def session(self):
        with self._lock:
            if self._sess is None:
                import onnxruntime as ort

                so = ort.SessionOptions()
                so.intra_op_num_threads = self.threads
                so.inter_op_num_threads = 1
                self._sess = ort.InferenceSession(str(self.path), so, providers=["CPUExecutionProvider"])
            return self._sess

    def probabilities(self, image: np.ndarray, classes: int = 8) -> np.ndarray:
        """``(C, H, W)`` float32 head probabilities resized (bilinear) to the input size."""
        w, h = self.card.inputs[0].network_size
        x = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        p5, p8 = self.session().run(None, {"input": np.ascontiguousarray(x.transpose(2, 0, 1)[None])})
        p = (p5 if classes == 5 else p8)[0].transpose(1, 2, 0)
        H, W = image.shape[:2]
        p = cv2.resize(np.ascontiguousarray(p), (W, H), interpolation=cv2.INTER_LINEAR)
        return p.reshape(H, W, -1).transpose(2, 0, 1)

    def predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        check_rgb(image)
        p = merge_params(self.card, params)
        if p["classes"] not in suim.CLASS_COUNTS:
            raise ParamError(f"classes must be 5 or 8, got {p['classes']}")
        if not 0.0 < p["threshold"] < 1.0:
            raise ParamError("threshold must be in (0, 1)")
        labels = suim.labels_from_probs(self.probabilities(image, p["classes"]), p["threshold"])
        from app.metrics.segmentation import suim_to_rgb

        return {"mask": suim_to_rgb(labels), "classes": suim.class_shares(labels, p["classes"])}


def models():
    for model_id in IDS:
        path = MODELS_DIR / model_id / "model.onnx"
        if not path.is_file():
            continue
        card = suim_card(model_id)
        yield card, (lambda card=card, path=path: SuimPredictor(card, path))
