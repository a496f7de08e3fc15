"""Articulated scuba divers with an OpenPose-18 skeleton and flippers kicking at a known frequency.

Body frame: x forward (head direction), y to the diver's left, z up (the back of a prone
swimmer); origin at the pelvis. The 18 joints follow OpenPose (COCO-18) order::

    0 nose, 1 neck, 2 RShoulder, 3 RElbow, 4 RWrist, 5 LShoulder, 6 LElbow, 7 LWrist,
    8 RHip, 9 RKnee, 10 RAnkle, 11 LHip, 12 LKnee, 13 LAnkle, 14 REye, 15 LEye, 16 REar, 17 LEar

Every joint lies *inside* the body geometry (limb joints are capsule end centres, face points are
inside the head sphere), so a joint that is not occluded projects onto the diver's pixels.

Flutter kick: hip, knee and ankle/fin pitch angles ``A_j sin(2 pi f t + phi_side - lag_j)`` with
``phi = 0`` for the right leg and ``pi`` for the left, ``f`` in 1-2 Hz (the MDPM tracker's cue).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from app.systems.relative_pose.keypoints import OPENPOSE_18 as _KP_NAMES
from app.systems.relative_pose.keypoints import OPENPOSE_PAIRS as _KP_PAIRS
from synth.scene.mesh import Mesh, box, capsule, concat, cylinder, ellipsoid, rot_y, rotation, sphere

__all__ = ["OPENPOSE_18", "OPENPOSE_PAIRS", "DiverStyle", "DiverState", "diver_skeleton", "diver_mesh", "Trajectory"]

# the joint order and limb pairs are the relative-pose system's (one table): lists here, as the samples store them
OPENPOSE_18 = list(_KP_NAMES)
OPENPOSE_PAIRS = list(_KP_PAIRS)

SUIT_COLORS = [(0.03, 0.03, 0.04), (0.02, 0.04, 0.10), (0.08, 0.08, 0.08), (0.15, 0.02, 0.02)]
FIN_COLORS = [(0.95, 0.80, 0.05), (0.05, 0.15, 0.60), (0.03, 0.03, 0.03), (0.90, 0.30, 0.05), (0.85, 0.85, 0.85)]
TANK_COLORS = [(0.95, 0.80, 0.10), (0.75, 0.75, 0.78), (0.10, 0.10, 0.12), (0.85, 0.20, 0.10)]


@dataclass
class DiverStyle:
    """Body size, colours and kick parameters of one diver."""

    scale: float = 1.0
    suit: tuple = SUIT_COLORS[0]
    fins: tuple = FIN_COLORS[0]
    tank: tuple = TANK_COLORS[0]
    kick_hz: float = 1.5
    kick_amp: float = 0.45  #: hip amplitude (rad); knee and fin follow with larger swings
    arms: str = "forward"  #: "forward", "sides" or "folded"

    @classmethod
    def random(cls, rng: np.random.Generator, kick_hz: float | None = None) -> DiverStyle:
        return cls(
            scale=float(rng.uniform(0.9, 1.1)),
            suit=tuple(SUIT_COLORS[rng.integers(len(SUIT_COLORS))]),
            fins=tuple(FIN_COLORS[rng.integers(len(FIN_COLORS))]),
            tank=tuple(TANK_COLORS[rng.integers(len(TANK_COLORS))]),
            kick_hz=float(rng.uniform(1.0, 2.0) if kick_hz is None else kick_hz),
            kick_amp=float(rng.uniform(0.3, 0.5)),
            arms=str(rng.choice(["forward", "sides", "folded"])),
        )

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Trajectory:
    """Swimming path: ``p(t) = start + speed * t * heading_vector + sway``, body yaw/pitch fixed.

    ``kind`` names the intent relative to the camera that created it: ``straight-on`` (swimming
    away along the view axis), ``sideways`` (crossing the view), ``toward`` or ``arbitrary``.
    """

    start: tuple[float, float, float]
    yaw: float
    pitch: float = 0.0
    roll: float = 0.0
    speed: float = 0.4
    sway: float = 0.05
    kind: str = "arbitrary"

    def direction(self) -> np.ndarray:
        return rotation(self.yaw, self.pitch, 0.0) @ np.array([1.0, 0, 0])

    def position(self, t: float) -> np.ndarray:
        p = np.asarray(self.start, float) + self.speed * t * self.direction()
        return p + np.array([0, 0, self.sway * np.sin(2 * np.pi * 0.25 * t)])

    def rotation(self, t: float) -> np.ndarray:
        return rotation(self.yaw, self.pitch + 0.04 * np.sin(2 * np.pi * 0.25 * t + 1.0), self.roll)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class DiverState:
    """A diver at one instant: body pose in the world and kick phase."""

    style: DiverStyle
    R: np.ndarray  #: (3, 3) body -> world rotation
    p: np.ndarray  #: (3,) pelvis position in the world
    t: float = 0.0
    phase0: float = 0.0
    extra: dict = field(default_factory=dict)


def _kick(style: DiverStyle, t: float, phase0: float, side: int) -> tuple[float, float, float]:
    w = 2 * np.pi * style.kick_hz * t + phase0 + (0.0 if side < 0 else np.pi)
    a = style.kick_amp
    return a * np.sin(w), 0.8 * a * np.sin(w - 0.7) - 0.15, 1.3 * a * np.sin(w - 1.4)


def diver_skeleton(style: DiverStyle, t: float = 0.0, phase0: float = 0.0) -> tuple[np.ndarray, dict]:
    """Joint positions ``(18, 3)`` in the body frame plus the fin frames (for the mesh)."""
    s = style.scale
    J = np.zeros((18, 3))
    head = np.array([0.66, 0, 0.03]) * s
    J[1] = [0.50 * s, 0, 0.0]
    J[0] = head + np.array([0.075, 0, -0.045]) * s
    J[14] = head + np.array([0.065, -0.035, 0.005]) * s
    J[15] = head + np.array([0.065, 0.035, 0.005]) * s
    J[16] = head + np.array([0.0, -0.085, 0.0]) * s
    J[17] = head + np.array([0.0, 0.085, 0.0]) * s
    fins = {}
    for side, (sh, el, wr, hp, kn, an) in ((-1, (2, 3, 4, 8, 9, 10)), (1, (5, 6, 7, 11, 12, 13))):
        J[sh] = np.array([0.45, 0.19 * side, 0.0]) * s
        if style.arms == "forward":
            J[el] = J[sh] + np.array([0.22, 0.03 * side, -0.16]) * s
            J[wr] = J[el] + np.array([0.24, -0.07 * side, -0.02]) * s
        elif style.arms == "sides":
            J[el] = J[sh] + np.array([-0.22, 0.06 * side, -0.08]) * s
            J[wr] = J[el] + np.array([-0.24, 0.0, 0.0]) * s
        else:
            J[el] = J[sh] + np.array([0.05, 0.06 * side, -0.26]) * s
            J[wr] = J[el] + np.array([0.18, -0.12 * side, 0.02]) * s
        J[hp] = np.array([0.0, 0.11 * side, 0.0]) * s
        th_h, th_k, th_f = _kick(style, t, phase0, side)
        # leg swings in the x-z plane about the lateral axis (positive angle = foot goes down)
        Rh = rot_y(-th_h)
        J[kn] = J[hp] + Rh @ np.array([-0.43 * s, 0.01 * side, 0])
        Rk = Rh @ rot_y(-th_k)
        J[an] = J[kn] + Rk @ np.array([-0.42 * s, 0, 0])
        Rf = Rk @ rot_y(-th_f)
        fins[side] = (J[an].copy(), Rf)
    return J, fins


def diver_mesh(state: DiverState) -> tuple[Mesh, np.ndarray]:
    """World-space mesh (~2k triangles) and world joints ``(18, 3)`` of a diver state."""
    st = state.style
    s = st.scale
    J, fins = diver_skeleton(st, state.t, state.phase0)
    suit = np.asarray(st.suit, float)
    skin = np.array([0.75, 0.55, 0.45])
    parts = [
        ellipsoid((0.32 * s, 0.18 * s, 0.13 * s), (0.26 * s, 0, 0.0), None, suit, sub=1),  # torso
        capsule(J[8] * 0.5 + J[11] * 0.5, J[1], 0.12 * s, suit),
        sphere(0.115 * s, np.array([0.66, 0, 0.03]) * s, suit * 1.5 + 0.02, sub=1),  # hooded head
        ellipsoid((0.02 * s, 0.075 * s, 0.04 * s), np.array([0.775, 0, 0.045]) * s, None, (0.05, 0.05, 0.06)),  # mask
        cylinder(np.array([0.02, 0, 0.2]) * s, np.array([0.62, 0, 0.2]) * s, 0.085 * s, st.tank, 12),  # tank
        cylinder(np.array([0.62, 0, 0.2]) * s, np.array([0.68, 0, 0.2]) * s, 0.03 * s, (0.6, 0.6, 0.6), 6),
        box((0.45 * s, 0.3 * s, 0.05 * s), np.array([0.3, 0, 0.12]) * s, None, suit * 0.6 + 0.02),  # BCD
    ]
    limbs = [
        (2, 3, 0.055),
        (3, 4, 0.045),
        (5, 6, 0.055),
        (6, 7, 0.045),
        (1, 2, 0.06),
        (1, 5, 0.06),
        (8, 9, 0.08),
        (9, 10, 0.06),
        (11, 12, 0.08),
        (12, 13, 0.06),
    ]
    for a, b, r in limbs:
        parts.append(capsule(J[a], J[b], r * s, suit))
    for w in (4, 7):
        parts.append(sphere(0.05 * s, J[w], skin * 0.3 + 0.05 * suit, sub=1))  # gloves
    for _side, (ank, Rf) in fins.items():
        parts.append(box((0.55 * s, 0.20 * s, 0.018 * s), ank + Rf @ np.array([-0.28 * s, 0, -0.03 * s]), Rf, st.fins))
        parts.append(capsule(ank, ank + Rf @ np.array([-0.12 * s, 0, -0.02 * s]), 0.055 * s, st.fins))
    body = concat(parts)
    R, p = np.asarray(state.R, float), np.asarray(state.p, float)
    v = (body.vertices @ R.T + p).astype(np.float32)
    n = (body.normals @ R.T).astype(np.float32)
    return Mesh(v, body.faces, n, body.colors, body.instance), J @ R.T + p
