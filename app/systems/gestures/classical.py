"""The dissertation's classical hand-gesture front end (RoboChatGest §4.2, "region selection").

Steps, as in the chapter: skin-colour filtering (YCrCb box, adjustable for gloves) on the
Gaussian-blurred image → contours of the segmented regions → convex hull, convexity defects and
curvature markers → outlier rejection with the scale and location of the hands of the previous
frame (when `track` is on) → matching against a bank of hand-contour templates → the two best
regions are the hands.

The chapter then classifies 32×32 crops with a shallow CNN trained on 35 k labelled images. That
data set is not available here, so this backend classifies from contour features instead: the
number of deep, narrow convexity defects (extended fingers − 1), the template match (Hu-moment
distance, `cv2.matchShapes`) against silhouettes drawn from the canonical hand model, and the
direction of the main protrusion for `left` / `right`. Expect it to be much weaker than the
landmark backend (it cannot separate hands from faces or arms of similar colour).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from app.frames import check_rgb
from app.systems.gestures.tokens import TOKENS

DEFAULT_CR = (135, 175)
DEFAULT_CB = (80, 130)


def skin_mask(
    image: np.ndarray, cr: tuple[int, int] = DEFAULT_CR, cb: tuple[int, int] = DEFAULT_CB, blur: int = 5
) -> np.ndarray:
    """`(H, W) uint8` {0, 255} skin mask of an `(H, W, 3) uint8 RGB` image (YCrCb box on the blurred image)."""
    check_rgb(image)
    k = max(1, int(blur) | 1)
    img = cv2.GaussianBlur(image, (k, k), 0) if k > 1 else image
    ycc = cv2.cvtColor(img, cv2.COLOR_RGB2YCrCb)
    mask = cv2.inRange(ycc, (0, int(cr[0]), int(cb[0])), (255, int(cr[1]), int(cb[1])))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel, iterations=2)


def silhouette(points: np.ndarray, size: int = 128) -> np.ndarray:
    """A filled hand silhouette `(size, size) uint8` drawn from 21 landmarks (palm polygon + bones)."""
    p = np.asarray(points, np.float64)[:, :2]
    lo, hi = p.min(0), p.max(0)
    s = 0.7 * size / max(float((hi - lo).max()), 1e-6)
    q = (p - (lo + hi) / 2) * s + size / 2
    palm_len = float(np.linalg.norm(q[0] - q[9]))
    width = max(2, int(0.2 * palm_len))
    img = np.zeros((size, size), np.uint8)
    cv2.fillConvexPoly(img, cv2.convexHull(q[[0, 1, 2, 5, 9, 13, 17]].astype(np.int32)), 255)
    chains = [(0, 1, 2, 3, 4), (5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20)]
    for ch in chains:
        for a, b in zip(ch[:-1], ch[1:]):
            cv2.line(img, tuple(int(v) for v in q[a]), tuple(int(v) for v in q[b]), 255, width)
    return img


@lru_cache(maxsize=1)
def template_bank() -> dict[str, list[np.ndarray]]:
    """token → contours of template silhouettes (canonical hand at a few rolls / tilts)."""
    from app.systems.gestures.handmodel import hand_landmarks

    bank: dict[str, list[np.ndarray]] = {}
    for tok in TOKENS:
        conts = []
        for roll, tilt in ((0, (0, 0)), (20, (0, 25)), (-20, (20, 0))):
            sil = silhouette(hand_landmarks(tok, roll_deg=roll, tilt_deg=tilt))
            cs, _ = cv2.findContours(sil, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            conts.append(max(cs, key=cv2.contourArea))
        bank[tok] = conts
    return bank


@dataclass
class Region:
    contour: np.ndarray
    box: tuple[int, int, int, int]  # x, y, w, h
    area: float
    fingers: int
    match: dict[str, float]
    token: str | None = None
    confidence: float = 0.0

    @property
    def center(self) -> tuple[float, float]:
        x, y, w, h = self.box
        return x + w / 2.0, y + h / 2.0


def count_fingers(contour: np.ndarray) -> int:
    """Extended fingers from convexity defects: deep (> 0.12 × box height), narrow (< 90°) valleys + 1."""
    if len(contour) < 5:
        return 0
    hull = cv2.convexHull(contour, returnPoints=False)
    if hull is None or len(hull) < 4:
        return 0
    try:
        defects = cv2.convexityDefects(contour, np.sort(hull, axis=0))
    except cv2.error:
        return 0
    if defects is None:
        return 0
    _, _, _, h = cv2.boundingRect(contour)
    n = 0
    for s, e, f, d in np.asarray(defects).reshape(-1, 4):
        pts = contour.reshape(-1, 2)
        a, b, c = pts[s].astype(float), pts[e].astype(float), pts[f].astype(float)
        la, lb = np.linalg.norm(a - c), np.linalg.norm(b - c)
        if la < 1 or lb < 1:
            continue
        ang = math.degrees(math.acos(np.clip(np.dot(a - c, b - c) / (la * lb), -1, 1)))
        if d / 256.0 > 0.12 * h and ang < 90:
            n += 1
    return min(5, n + 1) if n else 0


def _protrusion_dir(contour: np.ndarray) -> float:
    """x-direction (−1 … 1) of the hull point farthest from the centroid (a thumb sticking out)."""
    m = cv2.moments(contour)
    if m["m00"] == 0:
        return 0.0
    c = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
    pts = contour.reshape(-1, 2).astype(float)
    far = pts[np.argmax(np.linalg.norm(pts - c, axis=1))]
    v = far - c
    return float(v[0] / max(np.linalg.norm(v), 1e-6))


def classify_region(contour: np.ndarray) -> tuple[str, float, int, dict[str, float]]:
    """Token, confidence, finger count and template distances of one hand contour."""
    bank = template_bank()
    dist = {t: min(cv2.matchShapes(contour, c, cv2.CONTOURS_MATCH_I1, 0.0) for c in cs) for t, cs in bank.items()}
    fingers = count_fingers(contour)
    prior = {t: 1.0 for t in TOKENS}
    if fingers >= 2:
        for t in TOKENS:
            prior[t] = 0.25
        prior[str(fingers)] = 1.0
        if fingers == 2:
            prior["pic"] = 0.8
        if fingers >= 4:
            prior["ok"] = 0.6
    else:
        for t in ("2", "3", "4", "5"):
            prior[t] = 0.3
    score = {t: prior[t] / (1.0 + 10.0 * dist[t]) for t in TOKENS}
    dx = _protrusion_dir(contour)
    if score["left"] + score["right"] > 0:
        side = "left" if dx < 0 else "right"
        other = "right" if side == "left" else "left"
        score[side] = max(score["left"], score["right"])
        score[other] *= 0.3
    best = max(score, key=score.__getitem__)
    total = sum(score.values())
    return best, float(score[best] / total if total else 0.0), fingers, dist


class ClassicalHands:
    """Region selection + contour classification; `track=True` keeps the previous frame's hands to
    reject regions whose scale or location jump (video)."""

    def __init__(
        self,
        cr: tuple[int, int] = DEFAULT_CR,
        cb: tuple[int, int] = DEFAULT_CB,
        min_area: float = 0.003,
        max_hands: int = 2,
        max_scale_change: float = 2.0,
        max_shift: float = 0.25,
    ) -> None:
        self.cr: tuple[int, int] = (cr[0], cr[1])
        self.cb: tuple[int, int] = (cb[0], cb[1])
        self.min_area = float(min_area)
        self.max_hands = int(max_hands)
        self.max_scale_change = float(max_scale_change)
        self.max_shift = float(max_shift)
        self.previous: list[Region] = []

    def reset(self) -> None:
        self.previous = []

    def _plausible(self, r: Region, diag: float) -> bool:
        if not self.previous:
            return True
        for p in self.previous:
            scale = math.sqrt(r.area / max(p.area, 1.0))
            shift = math.dist(r.center, p.center) / diag
            if 1 / self.max_scale_change <= scale <= self.max_scale_change and shift <= self.max_shift:
                return True
        return False

    def detect(self, image: np.ndarray, track: bool = False) -> list[Region]:
        """Up to `max_hands` hand regions (left-most first) with token and confidence."""
        mask = skin_mask(image, self.cr, self.cb)
        h, w = mask.shape
        conts, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        regions = []
        for c in conts:
            area = float(cv2.contourArea(c))
            if area < self.min_area * h * w:
                continue
            tok, conf, fingers, dist = classify_region(c)
            x, y, bw, bh = cv2.boundingRect(c)
            regions.append(Region(c, (x, y, bw, bh), area, fingers, dist, tok, conf))
        diag = math.hypot(h, w)
        if track:
            kept = [r for r in regions if self._plausible(r, diag)]
            regions = kept or regions
        # the hand-like regions: closest template match first
        regions.sort(key=lambda r: min(r.match.values()))
        regions = regions[: self.max_hands]
        if track:
            self.previous = regions
        return sorted(regions, key=lambda r: r.center[0])
