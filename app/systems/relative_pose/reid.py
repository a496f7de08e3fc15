"""Person re-identification by hierarchical similarities (dissertation §3.3.2).

Six boxes per person — face, upper body, lower body, left arm, right arm, full body — each spanned
by its key-points and grown by 10 % of its length in each dimension (5 % on either side); a box
under 600 px² is discarded. Two people are compared on their **mutually visible** parts only: the
leader's patch is resized to the follower patch's size, SSIM (k1 = 0.01, k2 = 0.03, 8 × 8 window)
is evaluated per RGB channel and averaged, and the person score is the mean over the mutual parts.
Each follower person is matched to the most similar leader person; a match under δmin = 0.4 is
rejected. With `exclusive=True` (default) two follower people cannot take the same leader person:
conflicts are resolved greedily by score (the loser takes its next best candidate above δmin).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from app.systems.relative_pose.keypoints import valid_mask
from app.systems.relative_pose.ssim import ssim_rgb

__all__ = ["PARTS", "part_boxes", "person_similarity", "similarity_matrix", "match_persons", "Match"]

#: part name -> OpenPose-18 joint indices spanning its box ("full" spans every valid joint)
PARTS: dict[str, tuple[int, ...]] = {
    "face": (0, 14, 15, 16, 17),
    "upper_body": (1, 2, 5, 8, 11),
    "lower_body": (8, 9, 10, 11, 12, 13),
    "left_arm": (5, 6, 7),
    "right_arm": (2, 3, 4),
    "full_body": tuple(range(18)),
}
MARGIN = 0.10
MIN_AREA = 600.0
DELTA_MIN = 0.4


def part_boxes(
    kp: np.ndarray, image_size: tuple[int, int], margin: float = MARGIN, min_area: float = MIN_AREA
) -> dict[str, tuple[int, int, int, int]]:
    """Boxes `(x0, y0, x1, y1)` (inclusive-exclusive ints, clipped to the image) of one person's parts.

    Args:
        kp: `(18, 2)` joints, missing `(-1, -1)`.
        image_size: `(width, height)`.
    Parts with under two valid joints or an area under `min_area` (after the margin) are left out.
    """
    w, h = image_size
    kp = np.asarray(kp, np.float64)
    ok = valid_mask(kp)
    out: dict[str, tuple[int, int, int, int]] = {}
    for name, idx in PARTS.items():
        sel = [i for i in idx if ok[i]]
        if len(sel) < 2:
            continue
        pts = kp[sel]
        x0, y0 = pts.min(0)
        x1, y1 = pts.max(0)
        dx, dy = (x1 - x0) * margin / 2, (y1 - y0) * margin / 2
        bx0, by0 = int(np.floor(max(0.0, x0 - dx))), int(np.floor(max(0.0, y0 - dy)))
        bx1, by1 = int(np.ceil(min(w, x1 + dx + 1))), int(np.ceil(min(h, y1 + dy + 1)))
        if (bx1 - bx0) * (by1 - by0) < min_area:
            continue
        out[name] = (bx0, by0, bx1, by1)
    return out


def person_similarity(
    img_f: np.ndarray,
    kp_f: np.ndarray,
    img_l: np.ndarray,
    kp_l: np.ndarray,
    win: int = 8,
    boxes_f: dict | None = None,
    boxes_l: dict | None = None,
    max_side: int | None = None,
) -> tuple[float | None, dict[str, float]]:
    """Mean SSIM over the mutually visible parts of one follower and one leader person.

    `max_side`: when set, a follower patch longer than this is first shrunk to it (and the leader
    patch resized to the same size) — a speed deviation from §3.3.2 (patches at full resolution).
    Returns `(score or None when no part is mutually visible, {part: ssim})`.
    """
    bf = boxes_f if boxes_f is not None else part_boxes(kp_f, (img_f.shape[1], img_f.shape[0]))
    bl = boxes_l if boxes_l is not None else part_boxes(kp_l, (img_l.shape[1], img_l.shape[0]))
    scores: dict[str, float] = {}
    for name in PARTS:
        if name not in bf or name not in bl:
            continue
        fx0, fy0, fx1, fy1 = bf[name]
        lx0, ly0, lx1, ly1 = bl[name]
        pf = img_f[fy0:fy1, fx0:fx1]
        if pf.shape[0] < win or pf.shape[1] < win:
            continue
        if max_side is not None and max(pf.shape[:2]) > max_side:
            k = max_side / max(pf.shape[:2])
            size = (max(win, int(round(pf.shape[1] * k))), max(win, int(round(pf.shape[0] * k))))
            pf = cv2.resize(np.ascontiguousarray(pf), size, interpolation=cv2.INTER_AREA)
        pl = cv2.resize(
            np.ascontiguousarray(img_l[ly0:ly1, lx0:lx1]), (pf.shape[1], pf.shape[0]), interpolation=cv2.INTER_LINEAR
        )
        scores[name] = ssim_rgb(pf, pl, win=win)
    if not scores:
        return None, scores
    return float(np.mean(list(scores.values()))), scores


def similarity_matrix(
    img_f: np.ndarray, kps_f: np.ndarray, img_l: np.ndarray, kps_l: np.ndarray, max_side: int | None = None
) -> tuple[np.ndarray, list[list[dict[str, float]]]]:
    """`(N_f, N_l)` person scores (NaN: no mutually visible part) and the per-part scores."""
    nf, nl = len(kps_f), len(kps_l)
    bf = [part_boxes(k, (img_f.shape[1], img_f.shape[0])) for k in kps_f]
    bl = [part_boxes(k, (img_l.shape[1], img_l.shape[0])) for k in kps_l]
    sim = np.full((nf, nl), np.nan)
    parts: list[list[dict[str, float]]] = [[{} for _ in range(nl)] for _ in range(nf)]
    for i in range(nf):
        for j in range(nl):
            s, p = person_similarity(img_f, kps_f[i], img_l, kps_l[j], boxes_f=bf[i], boxes_l=bl[j], max_side=max_side)
            parts[i][j] = p
            if s is not None:
                sim[i, j] = s
    return sim, parts


@dataclass
class Match:
    """One follower person's association: `leader` is None when rejected (score < δmin or no parts)."""

    follower: int
    leader: int | None
    score: float | None
    parts: dict[str, float] = field(default_factory=dict)
    candidates: list[float | None] = field(default_factory=list)
    ssim_leader: int | None = None  # the SSIM-only association (before any geometric verification)
    verified: bool | None = None  # set by the pipeline's geometric verification (None: not run)
    parts_all: list[dict[str, float]] = field(default_factory=list, repr=False)  # per leader person

    def as_dict(self) -> dict:
        r = lambda v: None if v is None else round(float(v), 4)  # noqa: E731 - a one-line local formatter
        return {
            "follower": self.follower,
            "leader": self.leader,
            "score": r(self.score),
            "ssim_leader": self.ssim_leader,
            "verified": self.verified,
            "parts": {k: r(v) for k, v in self.parts.items()},
            "candidates": [r(c) for c in self.candidates],
        }


def assign(
    sim: np.ndarray, delta_min: float = DELTA_MIN, exclusive: bool = True
) -> list[tuple[int | None, float | None]]:
    """Per follower row: (leader column or None, its score) from an `(N_f, N_l)` score matrix."""
    nf = sim.shape[0]
    s = np.where(np.isfinite(sim), sim, -np.inf)
    out: list[tuple[int | None, float | None]] = []
    if not exclusive:
        for i in range(nf):
            j = int(np.argmax(s[i])) if s.shape[1] else -1
            ok = j >= 0 and np.isfinite(s[i, j]) and s[i, j] >= delta_min
            out.append(
                (j, float(s[i, j])) if ok else (None, float(s[i, j]) if j >= 0 and np.isfinite(s[i, j]) else None)
            )
        return out
    res: list[tuple[int | None, float | None]] = [(None, None)] * nf
    for i in range(nf):  # rejected rows still report their best score
        if s.shape[1] and np.isfinite(s[i]).any():
            res[i] = (None, float(s[i].max()))
    order = sorted(
        ((s[i, j], i, j) for i in range(nf) for j in range(s.shape[1]) if s[i, j] >= delta_min), reverse=True
    )
    used_f, used_l = set(), set()
    for v, i, j in order:
        if i in used_f or j in used_l:
            continue
        used_f.add(i)
        used_l.add(j)
        res[i] = (j, float(v))
    return res


def match_persons(
    img_f: np.ndarray,
    kps_f: np.ndarray,
    img_l: np.ndarray,
    kps_l: np.ndarray,
    delta_min: float = DELTA_MIN,
    exclusive: bool = True,
    max_side: int | None = None,
) -> list[Match]:
    """Associate every person of `KP(I_follower)` with a person of `KP(I_leader)`.

    Args:
        img_f, img_l: `(H, W, 3) uint8 RGB` images.
        kps_f, kps_l: `(N, 18, 2)` key-points of each image.
    """
    sim, parts = similarity_matrix(img_f, kps_f, img_l, kps_l, max_side)
    out = []
    for i, (j, score) in enumerate(assign(sim, delta_min, exclusive)):
        cand = [None if not np.isfinite(v) else float(v) for v in sim[i]]
        out.append(Match(i, j, score, parts[i][j] if j is not None else {}, cand, ssim_leader=j, parts_all=parts[i]))
    return out
