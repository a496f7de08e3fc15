"""Registry entries for the RoboChatGest recognizers (task `gestures`, output `tokens`).

- `robochatgest`: MediaPipe Hands landmarks (palm detector + hand-landmark TFLite models bundled
  in the mediapipe 0.10.14 wheel) → geometric token classifier (`tokens.py`).
- `robochatgest-classical`: the dissertation's classical region selector with a contour-feature
  classifier in place of its 32×32 CNN (no training data; see `classical.py`).

Output `tokens` per image: `{"left": {"token", "confidence"} | None, "right": … | None,
"hands": [{"token", "confidence", "x", "handedness", "score", "box"[, "landmarks"]}, …]}`.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from app.frames import check_rgb
from app.inference.base import ParamError, merge_params
from app.inference.card import ModelCard, OutputSpec, TensorSpec
from app.systems.gestures.pairing import HandToken, check_pairing, pair_hands
from app.systems.gestures.tokens import TOKENS, classify_hand

TOKENS_OUTPUT = OutputSpec(
    name="tokens",
    kind="tokens",
    dtype="json",
    description='{"left": {"token", "confidence"} | null, "right": … | null, "hands": [per hand: token, '
    "confidence, x, handedness, score, box]}; tokens: " + ", ".join(TOKENS),
)
PAIRING_PARAMS = {"pairing": "image", "single_hand": "position"}
REFERENCES = [
    "Islam, Ho, Sattar: Understanding human motion and gestures for underwater human-robot collaboration, "
    "J. Field Robotics 2019 (RoboChatGest)",
    "Islam, Ho, Sattar: Dynamic reconfiguration of mission parameters in underwater human-robot "
    "collaboration, ICRA 2018",
]


def frame_tokens(hands: list[HandToken], width: float, pairing: str, single_hand: str) -> dict[str, Any]:
    """The `tokens` output value for the hands of one image."""
    left, right = pair_hands(hands, width, pairing, single_hand)

    def slot(h: HandToken | None):
        return None if h is None or h.token is None else {"token": h.token, "confidence": round(h.confidence, 4)}

    return {"left": slot(left), "right": slot(right), "hands": [h.as_dict() for h in hands]}


def _check_common(params: dict[str, Any]) -> None:
    try:
        check_pairing(params["pairing"], params["single_hand"])
    except ValueError as exc:
        raise ParamError(str(exc)) from None
    if not 0.0 <= float(params["min_confidence"]) <= 1.0:
        raise ParamError("min_confidence must be in [0, 1]")


class LandmarkRecognizer:
    """`robochatgest`: MediaPipe landmarks → token per hand → left/right pair."""

    def __init__(self, card: ModelCard) -> None:
        from app.systems.gestures.landmarks import HandDetector

        self.card = card
        self._detectors: dict[tuple, Any] = {}
        self._lock = threading.Lock()
        self._factory = HandDetector

    def _detector(self, refine: str, complexity: int):
        key = (refine, complexity)
        with self._lock:
            if key not in self._detectors:
                self._detectors[key] = self._factory(static_image_mode=True, refine=refine, model_complexity=complexity)
            return self._detectors[key]

    def predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        check_rgb(image)
        p = merge_params(self.card, params)
        _check_common(p)
        if p["refine"] not in ("halves", "none") or p["model_complexity"] not in (0, 1):
            raise ParamError("refine must be 'halves' or 'none'; model_complexity 0 or 1")
        hands = []
        for d in self._detector(p["refine"], p["model_complexity"]).detect(image):
            r = classify_hand(d.landmarks, p["min_confidence"], p["z_weight"])
            extra: dict[str, Any] = {"box": [round(v, 1) for v in d.box]}
            if p["landmarks"]:
                extra["landmarks"] = np.round(d.landmarks, 2).tolist()
            hands.append(HandToken(r.token, r.confidence, d.center[0], d.handedness, d.score, extra))
        return {"tokens": frame_tokens(hands, image.shape[1], p["pairing"], p["single_hand"])}


class ContourRecognizer:
    """`robochatgest-classical`: skin colour → contours → hull/defects → template match."""

    def __init__(self, card: ModelCard) -> None:
        self.card = card

    def predict(self, image: np.ndarray, **params: Any) -> dict[str, Any]:
        from app.systems.gestures.classical import ClassicalHands

        check_rgb(image)
        p = merge_params(self.card, params)
        _check_common(p)
        det = ClassicalHands(cr=tuple(p["cr"]), cb=tuple(p["cb"]), min_area=p["min_area"])
        hands = []
        for r in det.detect(image):
            tok = r.token if r.confidence >= p["min_confidence"] else None
            x, y, w, h = r.box
            hands.append(
                HandToken(tok, r.confidence, r.center[0], "?", 1.0, {"box": [x, y, x + w, y + h], "fingers": r.fingers})
            )
        return {"tokens": frame_tokens(hands, image.shape[1], p["pairing"], p["single_hand"])}


def models():
    card = ModelCard(
        id="robochatgest",
        name="RoboChatGest tokens (MediaPipe hand landmarks + geometric classifier)",
        task="gestures",
        version="1.0.0",
        kind="classical",
        architecture="MediaPipe Hands 0.10.14 (palm detector + 21-point hand-landmark TFLite models, bundled in "
        "the wheel) → rule-based token classifier over finger-extension ratios, thumb direction, "
        "thumb–index angle and contact; optional re-detection on image halves",
        parameters=0,
        inputs=[TensorSpec()],
        outputs=[TOKENS_OUTPUT],
        params={
            **PAIRING_PARAMS,
            "min_confidence": 0.4,
            "z_weight": 0.0,
            "refine": "halves",
            "model_complexity": 1,
            "landmarks": False,
        },
        training={
            "data": "none for the token classifier (geometric rules); MediaPipe's models as shipped",
            "recipe": "thresholds set from the platform notes and the real-dev gesture frames",
        },
        metrics={},
        license="Apache-2.0 (MediaPipe models) · MIT (SeaScope classifier)",
        references=REFERENCES + ["Zhang et al.: MediaPipe Hands: On-device real-time hand tracking, 2020"],
        dissertation="Ch. 4 'Underwater Human-to-Robot Communication System' — hand gesture recognition "
        "(a landmark model in place of the CNN / SSD / Faster R-CNN detectors)",
        notes="Needs mediapipe 0.10.14 (pip install --no-deps mediapipe==0.10.14 + absl-py attrs flatbuffers "
        "matplotlib protobuf==4.25.9). Not an ONNX model: MediaPipe runs its own TFLite graphs. "
        "Left/right pairing by image position (param `pairing`: image | diver | handedness).",
    )
    yield card, (lambda c=card: LandmarkRecognizer(c))
    card = ModelCard(
        id="robochatgest-classical",
        name="RoboChatGest classical (skin colour + contour templates)",
        task="gestures",
        version="1.0.0",
        kind="classical",
        architecture="Gaussian blur → YCrCb skin box → contours → convex hull + convexity defects → Hu-moment "
        "template matching (templates drawn from a canonical hand model) → contour-feature "
        "classifier; previous-frame scale/location outlier rejection when tracking",
        parameters=0,
        inputs=[TensorSpec()],
        outputs=[TOKENS_OUTPUT],
        params={**PAIRING_PARAMS, "min_confidence": 0.15, "cr": [135, 175], "cb": [80, 130], "min_area": 0.003},
        training={
            "data": "none: the dissertation's 32×32 CNN needs its 35k labelled crops, which are not "
            "available, so regions are classified from contour features (finger count from "
            "convexity defects, template distance, protrusion direction) instead",
            "recipe": "none",
        },
        metrics={},
        license="MIT (SeaScope implementation)",
        references=REFERENCES
        + [
            "Yeo, Lee, Lim: Hand tracking and gesture recognition system for human-computer "
            "interaction using low-cost hardware, 2015",
            "Oliveira, Conci: Skin detection using HSV color space, 2009",
        ],
        dissertation="Ch. 4 §'Hand Gesture Recognition Modules' — hand contour matching for region selection",
        notes="A baseline: skin-coloured faces, arms and lights are candidate regions too; adjust cr/cb for "
        "gloves. Much weaker than `robochatgest` (no CNN).",
    )
    yield card, (lambda c=card: ContourRecognizer(c))
