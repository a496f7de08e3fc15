"""Gesture-token classifier from 21 hand landmarks (pure numpy; RoboChatGest's 10 tokens).

Landmarks follow the MediaPipe Hands layout: 0 wrist; thumb 1 CMC, 2 MCP, 3 IP, 4 tip; index
5 MCP, 6 PIP, 7 DIP, 8 tip; middle 9–12; ring 13–16; pinky 17–20. Input is a `(21, 2)` or
`(21, 3)` float array in pixels (x right, y down; z, when given, on the x scale as MediaPipe
reports it).

Features (all ratios or angles, so rotation-, scale- and hand-invariant; only `left`/`right` read
the image direction the thumb points to, by definition of those tokens):
- finger extension, index…pinky: |tip − wrist| / |PIP − wrist| — curled ≈ 0.6–0.9, extended
  ≈ 1.35–1.5 (platform notes); soft threshold at `EXT_T`;
- thumb extension: |thumb tip − pinky MCP| / |thumb MCP − pinky MCP| — a thumb folded across the
  palm or over the fingers ends near the pinky side (< 1), an abducted thumb far from it (> 1.2);
- thumb direction: the image-x component of thumb MCP → tip (left / right);
- thumb–index angle (`pic`: an L shape, ≈ 90°) and thumb–index tip contact relative to the palm
  length |wrist − middle MCP| (`ok`).

Each token is a template over these soft features; its score is the geometric mean of (a) the
weighted geometric mean of its feature probabilities and (b) the worst of them (so one clearly
wrong finger sinks a token); the confidence is the best score. Below `min_confidence` the token
is None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

TOKENS = ("0", "1", "2", "3", "4", "5", "left", "right", "pic", "ok")

WRIST = 0
THUMB = (1, 2, 3, 4)
FINGERS = {"index": (5, 6, 7, 8), "middle": (9, 10, 11, 12), "ring": (13, 14, 15, 16), "pinky": (17, 18, 19, 20)}

EXT_T, EXT_S = 1.12, 0.07  # finger extension ratio threshold / softness
THUMB_T, THUMB_S = 1.15, 0.07  # thumb extension ratio threshold / softness
CONTACT_T, CONTACT_S = 0.45, 0.07  # thumb–index tip distance / palm length
SIDE_T, SIDE_S = 0.5, 0.1  # |cos| of the thumb direction to the image x axis (60° cone)


def _sig(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-max(-60.0, min(60.0, x))))


def _d(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b))


@dataclass
class HandFeatures:
    """Soft features of one hand (probabilities in [0, 1] unless named *_ratio / *_deg)."""

    ext: dict[str, float]
    ext_ratio: dict[str, float]
    thumb: float
    thumb_ratio: float
    contact: float
    contact_ratio: float
    thumb_left: float
    thumb_right: float
    thumb_index_deg: float
    l_shape: float


@dataclass
class TokenResult:
    token: str | None
    confidence: float
    scores: dict[str, float] = field(default_factory=dict)
    features: HandFeatures | None = None

    def as_dict(self, scores: bool = False) -> dict:
        out: dict[str, Any] = {"token": self.token, "confidence": round(float(self.confidence), 4)}
        if scores:
            out["scores"] = {k: round(v, 4) for k, v in self.scores.items()}
        return out


def check_landmarks(points: np.ndarray) -> np.ndarray:
    """Validate `(21, 2|3)` landmarks and return them as float64 `(21, 3)` (z = 0 when absent)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] != 21 or p.shape[1] not in (2, 3):
        raise ValueError(f"landmarks: expected shape (21, 2) or (21, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("landmarks: non-finite values")
    if p.shape[1] == 2:
        p = np.concatenate([p, np.zeros((21, 1))], axis=1)
    return p


def hand_features(points: np.ndarray, z_weight: float = 0.0) -> HandFeatures:
    """Soft geometric features of one hand. `points`: `(21, 2|3)` pixels; `z_weight` scales z."""
    p = check_landmarks(points).copy()
    p[:, 2] *= float(z_weight)
    w = p[WRIST]
    palm = max(_d(w, p[9]), 1e-6)
    ext, ratio = {}, {}
    for name, (_mcp, pip, _dip, tip) in FINGERS.items():
        r = _d(p[tip], w) / max(_d(p[pip], w), 1e-6)
        ratio[name] = r
        ext[name] = _sig((r - EXT_T) / EXT_S)
    t_ratio = _d(p[4], p[17]) / max(_d(p[2], p[17]), 1e-6)
    thumb = _sig((t_ratio - THUMB_T) / THUMB_S)
    c_ratio = _d(p[4], p[8]) / palm
    contact = _sig((CONTACT_T - c_ratio) / CONTACT_S)
    # image direction of the thumb (2-D, x right): left / right tokens
    v = p[4, :2] - p[2, :2]
    n = float(np.linalg.norm(v))
    cos_x = float(v[0] / n) if n > 1e-6 else 0.0
    thumb_left = _sig((-cos_x - SIDE_T) / SIDE_S)
    thumb_right = _sig((cos_x - SIDE_T) / SIDE_S)
    # thumb–index angle (3-D): the L of `pic`
    a, b = p[4] - p[2], p[8] - p[5]
    cosang = float(np.dot(a, b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-9))
    deg = math.degrees(math.acos(max(-1.0, min(1.0, cosang))))
    l_shape = _sig((deg - 50.0) / 8.0) * _sig((135.0 - deg) / 8.0)
    return HandFeatures(ext, ratio, thumb, t_ratio, contact, c_ratio, thumb_left, thumb_right, deg, l_shape)


def _templates(f: HandFeatures) -> dict[str, list[tuple[float, float]]]:
    """token → [(probability, weight)]; a feature a token does not care about is left out."""
    i, m, r, k = (f.ext[n] for n in ("index", "middle", "ring", "pinky"))
    t, c = f.thumb, f.contact
    fist: list[tuple[float, float]] = [(1 - i, 1), (1 - m, 1), (1 - r, 1), (1 - k, 1)]
    no_ring = [(1 - c, 0.5)]
    return {
        "0": fist + [(1 - t, 1)],
        "1": [(i, 1), (1 - m, 1), (1 - r, 1), (1 - k, 1), (1 - t, 0.5)],
        "2": [(i, 1), (m, 1), (1 - r, 1), (1 - k, 1), (1 - t, 0.5)] + no_ring,
        "3": [(i, 1), (m, 1), (r, 1), (1 - k, 1), (1 - t, 0.5)] + no_ring,
        "4": [(i, 1), (m, 1), (r, 1), (k, 1), (1 - t, 1)] + no_ring,
        "5": [(i, 1), (m, 1), (r, 1), (k, 1), (t, 1)] + no_ring,
        "left": fist + [(t, 1), (f.thumb_left, 1)],
        "right": fist + [(t, 1), (f.thumb_right, 1)],
        "pic": [(i, 1), (1 - m, 1), (1 - r, 1), (1 - k, 1), (t, 1), (f.l_shape, 1)],
        "ok": [(c, 2), (m, 1), (r, 1), (k, 1)],
    }


def score_tokens(features: HandFeatures) -> dict[str, float]:
    """Score in [0, 1] for each of the 10 tokens (see the module docstring)."""
    out = {}
    for tok, terms in _templates(features).items():
        logs = [(wt, math.log(min(1.0, max(1e-6, pr)))) for pr, wt in terms]
        geo = sum(wt * lg for wt, lg in logs) / sum(wt for wt, _ in logs)
        worst = min(min(wt, 1.0) * lg for wt, lg in logs)  # one clearly wrong finger sinks the token
        out[tok] = math.exp(0.5 * (geo + worst))
    return out


def classify_hand(points: np.ndarray, min_confidence: float = 0.4, z_weight: float = 0.0) -> TokenResult:
    """The gesture token of one hand.

    Args:
        points: `(21, 2)` or `(21, 3)` float landmarks in pixels (MediaPipe order).
        min_confidence: below this best score the token is None (unrecognised hand shape).
        z_weight: weight of the z coordinate in distances. Default 0 (image plane only): MediaPipe's
            relative depth is noisy and made curled pinkies look extended on real frames; use 1 for
            true 3-D landmarks (out-of-plane invariance).

    Returns:
        TokenResult with `token` (one of TOKENS or None), `confidence` in [0, 1] and all scores.
    """
    feats = hand_features(points, z_weight)
    scores = score_tokens(feats)
    best = max(scores, key=scores.__getitem__)
    conf = scores[best]
    return TokenResult(best if conf >= min_confidence else None, conf, scores, feats)
