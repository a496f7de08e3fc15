"""A canonical kinematic hand: 21 MediaPipe-order landmarks for each of the 10 gesture tokens.

Used by the tests (rotated / scaled / mirrored hands must keep their token), by the bench and by
`seascope gestures decode --tokens` demos. Not a renderer: landmarks only.

Hand frame: x toward the thumb side, y from the wrist toward the fingers, z out of the palm
(toward the camera); palm length |wrist − middle MCP| = 1. `hand_landmarks` maps it to image
pixels (x right, y down).
"""

from __future__ import annotations

import math

import numpy as np

from app.systems.gestures.tokens import TOKENS

# finger MCP positions (x, y) and bone lengths (proximal, middle, distal)
_MCP = {"index": (0.26, 0.93), "middle": (0.02, 1.0), "ring": (-0.19, 0.95), "pinky": (-0.37, 0.85)}
_BONES = {
    "index": (0.42, 0.26, 0.21),
    "middle": (0.46, 0.29, 0.22),
    "ring": (0.43, 0.27, 0.21),
    "pinky": (0.34, 0.21, 0.19),
}
_SPREAD = {"index": 0.10, "middle": 0.0, "ring": -0.08, "pinky": -0.18}  # radians of lateral spread
_CMC = np.array([0.22, 0.16, 0.0])
EXTENDED = (5.0, 5.0, 5.0)  # joint flexion in degrees (MCP, PIP, DIP)
CURLED = (80.0, 100.0, 60.0)
HALF = (40.0, 60.0, 50.0)  # the index of `ok`, bent toward the thumb

# which fingers are up per token (index, middle, ring, pinky) and the thumb pose
_POSES = {
    "0": ("CCCC", "fist"),
    "1": ("ECCC", "folded"),
    "2": ("EECC", "folded"),
    "3": ("EEEC", "folded"),
    "4": ("EEEE", "folded"),
    "5": ("EEEE", "open"),
    "left": ("CCCC", "side"),
    "right": ("CCCC", "side"),
    "pic": ("ECCC", "side"),
    "ok": ("HEEE", "ring"),
}


def _finger(name: str, flex: tuple[float, float, float]) -> list[np.ndarray]:
    x, y = _MCP[name]
    base = np.array([x, y, 0.0])
    sp = _SPREAD[name]
    pts = [base]
    cum = 0.0
    for bone, f in zip(_BONES[name], flex):
        cum += math.radians(f)
        d = np.array([math.sin(sp) * math.cos(cum), math.cos(sp) * math.cos(cum), math.sin(cum)])
        pts.append(pts[-1] + bone * d)
    return pts  # MCP, PIP, DIP, tip


def _chain(a: np.ndarray, tip: np.ndarray, bulge: np.ndarray) -> list[np.ndarray]:
    """Thumb MCP, IP, tip on a gentle arc from the CMC `a` to `tip`."""
    mcp = a + 0.42 * (tip - a) + 0.5 * bulge
    ip = a + 0.74 * (tip - a) + 0.3 * bulge
    return [mcp, ip, tip]


def canonical_hand(token: str) -> np.ndarray:
    """`(21, 3)` landmarks of `token` in the hand frame (palm length 1). `left` and `right` share
    the pose (thumb pointing along +x); the image direction comes from the placement."""
    if token not in _POSES:
        raise ValueError(f"unknown token {token!r}; tokens: {TOKENS}")
    fingers, thumb = _POSES[token]
    flex = {"E": EXTENDED, "C": CURLED, "H": HALF}
    pts: list[np.ndarray] = [np.zeros(3), _CMC.copy()]
    finger_pts = {n: _finger(n, flex[c]) for n, c in zip(("index", "middle", "ring", "pinky"), fingers)}
    if thumb == "open":  # abducted ≈ 50° from the finger axis
        d = np.array([math.sin(math.radians(50)), math.cos(math.radians(50)), 0.1])
        tip = _CMC + 0.9 * d / np.linalg.norm(d)
        bulge = np.zeros(3)
    elif thumb == "side":  # ≈ 85°: along +x (left/right fists, the L of pic)
        d = np.array([math.sin(math.radians(85)), math.cos(math.radians(85)), 0.05])
        tip = _CMC + np.array([0.05, 0.25, 0.0]) + 0.85 * d / np.linalg.norm(d)
        bulge = np.zeros(3)
    elif thumb == "folded":  # across the palm toward the ring / pinky base
        tip = np.array([-0.12, 0.58, 0.18])
        bulge = np.array([0.12, 0.05, 0.05])
    elif thumb == "fist":  # over the middle phalanges of index / middle
        tip = np.array([0.0, 0.8, 0.5])
        bulge = np.array([0.15, 0.0, 0.1])
    else:  # "ring": tip on the index tip
        tip = finger_pts["index"][3] + np.array([0.02, -0.02, 0.0])
        bulge = np.array([0.15, -0.05, 0.05])
    pts += _chain(_CMC, tip, bulge)
    for n in ("index", "middle", "ring", "pinky"):
        pts += finger_pts[n]
    return np.stack(pts)


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def hand_landmarks(
    token: str,
    center: tuple[float, float] = (320.0, 240.0),
    scale: float = 80.0,
    roll_deg: float = 0.0,
    tilt_deg: tuple[float, float] = (0.0, 0.0),
    mirror: bool = False,
    noise: float = 0.0,
    seed: int | None = None,
) -> np.ndarray:
    """`(21, 3)` image-pixel landmarks of a synthetic hand showing `token`.

    Args:
        center: wrist position (x, y) in pixels.
        scale: palm length in pixels.
        roll_deg: in-plane rotation, counter-clockwise as seen in the image.
        tilt_deg: out-of-plane rotations about the hand's x and y axes.
        mirror: the other hand (x flipped in the hand frame).
        noise: Gaussian landmark noise, in palm lengths.
    """
    p = canonical_hand(token).copy()
    if token == "left":  # thumb toward −x of the image for an unrotated, unmirrored hand
        p[:, 0] *= -1
    if mirror:
        p[:, 0] *= -1
    if noise:
        p += np.random.default_rng(seed).normal(0, noise, p.shape)
    p = p @ _rot("x", tilt_deg[0]).T @ _rot("y", tilt_deg[1]).T @ _rot("z", roll_deg).T
    out = np.empty_like(p)
    out[:, 0] = center[0] + scale * p[:, 0]
    out[:, 1] = center[1] - scale * p[:, 1]
    out[:, 2] = -scale * p[:, 2]
    return out
