"""Procedural static scene objects: seabed height-field, rocks, reefs, sea-grass, wrecks/ruins,
robots/instruments and fish.

Every builder takes a ``numpy.random.Generator`` (all randomness flows from it, so a scene is a
pure function of its seed) and returns a :class:`~synth.scene.mesh.Mesh` in world coordinates
(metres, z up) with linear-RGB vertex albedo. Instance ids are assigned by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from synth.scene.mesh import (
    Mesh,
    blob,
    box,
    capsule,
    concat,
    cylinder,
    ellipsoid,
    rot_z,
    rotation,
    sphere,
    transform,
    vertex_normals,
)

__all__ = ["Seabed", "rock", "reef_cluster", "seagrass_cluster", "wreck", "robot", "fish", "palette_jitter"]


def palette_jitter(rng: np.random.Generator, base, amount: float = 0.15) -> np.ndarray:
    """A colour near ``base`` (multiplicative log-normal jitter per channel), clipped to [0, 1]."""
    return np.clip(np.asarray(base, float) * np.exp(rng.normal(0, amount, 3)), 0.0, 1.0)


def _shade_vertices(m: Mesh, rng: np.random.Generator, amount: float = 0.12, freq: float = 3.0) -> Mesh:
    """Low-frequency albedo variation over the vertices (world-position waves)."""
    k = rng.normal(size=(3, 3)) * freq
    ph = rng.uniform(0, 2 * np.pi, 3)
    w = np.sin(m.vertices @ k.T + ph).mean(axis=1)
    c = np.clip(m.colors * (1.0 + amount * w)[:, None], 0.0, 1.0).astype(np.float32)
    return Mesh(m.vertices, m.faces, m.normals, c, m.instance)


# ----------------------------------------------------------------------------------------------
# seabed
# ----------------------------------------------------------------------------------------------


@dataclass
class Seabed:
    """Height-field ``z = h(x, y)``: smooth dunes (sum of Gaussians), long ripples and a slope.

    ``mesh()`` samples it on a polar grid around ``center`` (rings spaced geometrically from
    0.3 m to ``radius``), dense near the camera and coarse far away, ~5k triangles.
    """

    rng_seed: int
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 70.0
    relief: float = 0.6
    slope: tuple[float, float] = (0.0, 0.0)
    sand: tuple[float, float, float] = (0.62, 0.55, 0.40)
    mounds: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.rng_seed)
        n = 24
        cx, cy = self.center
        self.mounds = np.column_stack(
            [
                cx + rng.uniform(-40, 40, n),
                cy + rng.uniform(-40, 40, n),
                rng.uniform(2.0, 9.0, n),
                rng.normal(0, 1, n) * self.relief,
            ]
        )
        self._waves = rng.normal(size=(4, 2)) * 0.6
        self._wph = rng.uniform(0, 2 * np.pi, 4)
        self._patch_k = rng.normal(size=(5, 2)) * 0.35
        self._patch_ph = rng.uniform(0, 2 * np.pi, 5)
        self._sand = palette_jitter(rng, self.sand, 0.12)
        self._silt = palette_jitter(rng, (0.30, 0.32, 0.24), 0.2)

    def height(self, x, y) -> np.ndarray:
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        h = self.slope[0] * x + self.slope[1] * y
        for mx, my, s, a in self.mounds:
            h = h + a * np.exp(-((x - mx) ** 2 + (y - my) ** 2) / (2 * s * s))
        xy = np.stack([x, y], -1)
        h = h + 0.08 * np.sin(xy @ self._waves.T + self._wph).sum(-1)
        return h

    def albedo(self, x, y) -> np.ndarray:
        xy = np.stack([np.asarray(x, float), np.asarray(y, float)], -1)
        p = np.sin(xy @ self._patch_k.T + self._patch_ph).mean(-1)
        w = np.clip(0.5 + 0.9 * p, 0, 1)[..., None] ** 2
        return (1 - w) * self._sand + w * self._silt

    def mesh(self, rings: int = 30, sectors: int = 48) -> Mesh:
        r = np.geomspace(0.3, self.radius, rings)
        th = np.linspace(0, 2 * np.pi, sectors, endpoint=False)
        R, T = np.meshgrid(r, th, indexing="ij")
        x = self.center[0] + R * np.cos(T)
        y = self.center[1] + R * np.sin(T)
        v = np.column_stack([x.ravel(), y.ravel(), self.height(x, y).ravel()])
        v = np.vstack([v, [self.center[0], self.center[1], float(self.height(*self.center))]])
        idx = np.arange(rings * sectors).reshape(rings, sectors)
        nxt = np.roll(idx, -1, axis=1)
        a, b, c, d = idx[:-1], nxt[:-1], idx[1:], nxt[1:]
        faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
        hub = len(v) - 1
        inner = np.column_stack([np.full(sectors, hub), idx[0], nxt[0]])
        faces = np.concatenate([faces, inner]).astype(np.int32)
        v = v.astype(np.float32)
        col = self.albedo(v[:, 0], v[:, 1]).astype(np.float32)
        return Mesh(v, faces, vertex_normals(v, faces), col, np.ones(len(faces), np.int32))


# ----------------------------------------------------------------------------------------------
# rocks, reefs, plants
# ----------------------------------------------------------------------------------------------

ROCK_COLORS = [(0.30, 0.28, 0.26), (0.42, 0.38, 0.32), (0.22, 0.22, 0.24), (0.48, 0.44, 0.40)]
CORAL_COLORS = [
    (0.85, 0.35, 0.45),
    (0.90, 0.55, 0.20),
    (0.55, 0.25, 0.60),
    (0.85, 0.80, 0.35),
    (0.75, 0.60, 0.45),
    (0.90, 0.30, 0.20),
    (0.40, 0.55, 0.75),
    (0.95, 0.70, 0.60),
]
PLANT_COLORS = [(0.18, 0.45, 0.12), (0.30, 0.55, 0.15), (0.35, 0.40, 0.10), (0.15, 0.35, 0.18)]


def rock(rng: np.random.Generator, pos, size: float) -> Mesh:
    radii = size * rng.uniform(0.6, 1.2, 3) * np.array([1, 1, 0.7])
    c = np.array([pos[0], pos[1], pos[2] + radii[2] * rng.uniform(0.1, 0.5)])
    m = blob(
        rng,
        radii,
        c,
        rot_z(rng.uniform(0, 2 * np.pi)),
        palette_jitter(rng, ROCK_COLORS[rng.integers(len(ROCK_COLORS))]),
        roughness=0.25,
        sub=2 if size > 0.6 else 1,
    )
    return _shade_vertices(m, rng, 0.25, 4.0)


def _branching(rng: np.random.Generator, base, height: float, color) -> list[Mesh]:
    parts = []
    stack = [(np.asarray(base, float), np.array([0, 0, 1.0]), height, 0.035 * height / 0.6)]
    while stack and len(parts) < 14:
        p, d, ln, r = stack.pop()
        q = p + d * ln
        parts.append(cylinder(p, q, r, color, sections=6))
        if ln > 0.12 * height:
            for _ in range(rng.integers(2, 4)):
                nd = d + rng.normal(0, 0.6, 3)
                nd[2] = abs(nd[2]) + 0.3
                stack.append((q, nd / np.linalg.norm(nd), ln * rng.uniform(0.5, 0.7), r * 0.75))
    return parts


def reef_cluster(rng: np.random.Generator, pos, size: float) -> Mesh:
    """Corals (brain, branching, fan), tube sponges and anemones around ``pos`` (class RI)."""
    parts: list[Mesh] = []
    n = int(rng.integers(3, 8))
    for _ in range(n):
        off = rng.normal(0, size * 0.45, 2)
        p = np.array([pos[0] + off[0], pos[1] + off[1], pos[2]])
        col = palette_jitter(rng, CORAL_COLORS[rng.integers(len(CORAL_COLORS))], 0.2)
        kind = rng.choice(["brain", "branch", "tubes", "fan", "anemone"], p=[0.35, 0.25, 0.2, 0.1, 0.1])
        s = size * rng.uniform(0.25, 0.6)
        if kind == "brain":
            parts.append(blob(rng, (s, s * rng.uniform(0.8, 1.2), s * 0.6), p, None, col, 0.12, sub=1, bumps=10))
        elif kind == "branch":
            parts += _branching(rng, p, s * 1.4, col)
        elif kind == "tubes":
            for _ in range(rng.integers(3, 7)):
                o = p + np.r_[rng.normal(0, s * 0.3, 2), 0]
                h = s * rng.uniform(0.8, 2.0)
                parts.append(cylinder(o, o + np.r_[rng.normal(0, 0.1 * h, 2), h], s * rng.uniform(0.1, 0.2), col, 8))
        elif kind == "fan":
            parts.append(ellipsoid((s * 1.2, 0.02, s), p + np.r_[0, 0, s * 0.9], rot_z(rng.uniform(0, np.pi)), col))
        else:
            parts.append(cylinder(p, p + np.r_[0, 0, s * 0.4], s * 0.15, col, 6))
            for k in range(8):
                a = 2 * np.pi * k / 8
                parts.append(
                    cylinder(
                        p + np.r_[0, 0, s * 0.4],
                        p + np.r_[np.cos(a) * s * 0.35, np.sin(a) * s * 0.35, s * 0.7],
                        s * 0.03,
                        col,
                        4,
                    )
                )
    return _shade_vertices(concat(parts), rng, 0.2, 6.0)


def seagrass_cluster(rng: np.random.Generator, pos, size: float, height_fn=None) -> Mesh:
    """Blades of sea-grass / kelp (thin bent strips, two-sided) around ``pos`` (class PF)."""
    n = int(rng.integers(12, 40))
    kelp = rng.random() < 0.25
    seg = 4
    verts, faces = [], []
    base_col = palette_jitter(rng, PLANT_COLORS[rng.integers(len(PLANT_COLORS))], 0.15)
    cols = []
    for b in range(n):
        off = rng.normal(0, size * 0.5, 2)
        x0, y0 = pos[0] + off[0], pos[1] + off[1]
        z0 = float(height_fn(x0, y0)) if height_fn is not None else pos[2]
        h = rng.uniform(0.3, 0.9) * (3.0 if kelp else 1.0) * max(size, 0.4)
        w = rng.uniform(0.015, 0.035) * (3.0 if kelp else 1.0)
        bend = rng.normal(0, 0.35, 2)
        a = rng.uniform(0, np.pi)
        side = np.array([np.cos(a), np.sin(a), 0.0]) * w / 2
        for k in range(seg + 1):
            s = k / seg
            c = np.array([x0 + bend[0] * h * s * s, y0 + bend[1] * h * s * s, z0 + h * s])
            taper = 1.0 - 0.7 * s
            verts += [c - side * taper, c + side * taper]
            cols += [base_col * (0.6 + 0.5 * s)] * 2
        o = b * 2 * (seg + 1)
        for k in range(seg):
            i = o + 2 * k
            faces += [[i, i + 1, i + 2], [i + 1, i + 3, i + 2]]
    v = np.asarray(verts, np.float32)
    f = np.asarray(faces, np.int32)
    return Mesh(v, f, vertex_normals(v, f), np.clip(np.asarray(cols, np.float32), 0, 1), np.ones(len(f), np.int32))


# ----------------------------------------------------------------------------------------------
# wrecks / ruins
# ----------------------------------------------------------------------------------------------

RUST = [(0.35, 0.18, 0.10), (0.28, 0.22, 0.18), (0.45, 0.30, 0.20)]
STONE = [(0.55, 0.52, 0.45), (0.62, 0.58, 0.50), (0.45, 0.42, 0.38)]


def wreck(rng: np.random.Generator, pos, size: float) -> Mesh:
    """A half-buried hull with ribs and a mast, a group of columns/blocks, or amphorae (class WR)."""
    kind = rng.choice(["hull", "columns", "amphorae"], p=[0.45, 0.35, 0.2])
    yaw = rng.uniform(0, 2 * np.pi)
    R = rotation(yaw, rng.normal(0, 0.08), rng.normal(0, 0.25))
    p = np.asarray(pos, float)
    parts: list[Mesh] = []
    if kind == "hull":
        col = palette_jitter(rng, RUST[rng.integers(len(RUST))], 0.15)
        L, W, H = size * 2.2, size * 0.7, size * 0.5
        parts.append(box((L, W, H), p + R @ [0, 0, H * 0.15], R, col))
        parts.append(box((L * 0.4, W * 0.7, H * 0.6), p + R @ [-L * 0.15, 0, H * 0.7], R, col * 0.8))
        for k in range(6):
            x = -L / 2 + (k + 0.5) * L / 6
            parts.append(box((0.05 * size, W * 1.06, H * 0.9), p + R @ [x, 0, H * 0.2], R, col * 0.7))
        parts.append(
            cylinder(p + R @ [L * 0.2, 0, H * 0.6], p + R @ [L * 0.25, 0.3 * size, H * 2.5], 0.05 * size, col * 0.7)
        )
    elif kind == "columns":
        col = palette_jitter(rng, STONE[rng.integers(len(STONE))], 0.1)
        for _ in range(rng.integers(2, 6)):
            o = p + np.r_[rng.normal(0, size * 0.8, 2), 0]
            h = size * rng.uniform(0.6, 1.8)
            r = size * rng.uniform(0.1, 0.16)
            if rng.random() < 0.35:  # fallen
                d = rot_z(rng.uniform(0, np.pi)) @ [h, 0, 0]
                parts.append(cylinder(o + [0, 0, r * 0.7], o + d + [0, 0, r * 0.7], r, col, 10))
            else:
                parts.append(cylinder(o, o + [0, 0, h], r, col, 10))
                parts.append(box((r * 2.6, r * 2.6, r * 0.6), o + [0, 0, h], rot_z(rng.uniform(0, 1)), col))
        for _ in range(rng.integers(1, 4)):
            o = p + np.r_[rng.normal(0, size * 0.8, 2), size * 0.1]
            parts.append(
                box(
                    size * rng.uniform(0.2, 0.6, 3),
                    o,
                    rotation(rng.uniform(0, 3), rng.normal(0, 0.2), rng.normal(0, 0.2)),
                    col * 0.9,
                )
            )
    else:
        col = palette_jitter(rng, (0.55, 0.32, 0.20), 0.15)
        for _ in range(rng.integers(2, 6)):
            o = p + np.r_[rng.normal(0, size * 0.5, 2), size * 0.12]
            Ra = rotation(rng.uniform(0, 6.3), np.pi / 2 + rng.normal(0, 0.3), 0)
            parts.append(ellipsoid((size * 0.13, size * 0.13, size * 0.28), o, Ra, col))
            parts.append(cylinder(o + Ra @ [0, 0, size * 0.2], o + Ra @ [0, 0, size * 0.42], size * 0.05, col, 6))
    return _shade_vertices(concat(parts), rng, 0.3, 5.0)


# ----------------------------------------------------------------------------------------------
# robots / instruments
# ----------------------------------------------------------------------------------------------

ROBOT_COLORS = [(0.95, 0.75, 0.05), (0.95, 0.45, 0.05), (0.85, 0.85, 0.85), (0.9, 0.15, 0.1)]


def robot(rng: np.random.Generator, pos, size: float, yaw: float | None = None, kind: str | None = None) -> Mesh:
    """An AUV (torpedo with fins), an ROV (frame, float block, thrusters) or an instrument tripod
    (class RO). ``pos`` is the body centre."""
    kind = kind or str(rng.choice(["auv", "rov", "instrument"], p=[0.45, 0.4, 0.15]))
    yaw = rng.uniform(0, 2 * np.pi) if yaw is None else yaw
    R = rotation(yaw, rng.normal(0, 0.05), 0)
    p = np.asarray(pos, float)
    col = palette_jitter(rng, ROBOT_COLORS[rng.integers(len(ROBOT_COLORS))], 0.08)
    dark = np.array([0.08, 0.08, 0.09])
    parts: list[Mesh] = []
    if kind == "auv":
        L, r = size * 1.6, size * 0.13
        parts.append(capsule(p - R @ [L / 2, 0, 0], p + R @ [L / 2, 0, 0], r, col, rings=8, segs=10))
        for a in range(4):
            Rf = R @ rotation(0, 0, a * np.pi / 2)
            parts.append(box((size * 0.18, 0.012, size * 0.16), p + Rf @ [-L / 2 + 0.05, 0, r * 1.3], Rf, dark))
        parts.append(cylinder(p - R @ [L / 2 + r * 0.9, 0, 0], p - R @ [L / 2 + r * 1.3, 0, 0], r * 0.8, dark, 10))
        parts.append(box((size * 0.3, r * 0.6, r * 0.5), p + R @ [0, 0, r * 1.1], R, dark))
    elif kind == "rov":
        W, D, H = size * 0.9, size * 0.65, size * 0.55
        t = size * 0.035
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(box((t, t, H), p + R @ [sx * W / 2, sy * D / 2, 0], R, dark))
                parts.append(box((W, t, t), p + R @ [0, sy * D / 2, sx * H / 2], R, dark))
                parts.append(box((t, D, t), p + R @ [sx * W / 2, 0, sy * H / 2], R, dark))
        parts.append(box((W * 1.02, D * 1.02, H * 0.35), p + R @ [0, 0, H * 0.35], R, col))
        for sy in (-1, 1):
            a = p + R @ [-W * 0.4, sy * D * 0.35, -H * 0.1]
            parts.append(cylinder(a, a + R @ [W * 0.3, 0, 0], size * 0.08, dark, 10))
        parts.append(sphere(size * 0.09, p + R @ [W * 0.5, 0, -H * 0.05], (0.6, 0.7, 0.8), sub=1))
        parts.append(box((W * 0.5, D * 0.4, H * 0.3), p + R @ [0, 0, -H * 0.15], R, (0.55, 0.55, 0.58)))
    else:
        foot = p - [0, 0, size * 0.6]
        for a in range(3):
            ang = yaw + a * 2 * np.pi / 3
            parts.append(
                cylinder(
                    p, foot + [np.cos(ang) * size * 0.5, np.sin(ang) * size * 0.5, 0], size * 0.025, (0.6, 0.6, 0.62), 5
                )
            )
        parts.append(cylinder(p, p + [0, 0, size * 0.6], size * 0.12, col, 12))
        parts.append(box((size * 0.3, size * 0.3, size * 0.15), p + [0, 0, size * 0.65], R, dark))
    return concat(parts)


# ----------------------------------------------------------------------------------------------
# fish
# ----------------------------------------------------------------------------------------------

FISH_COLORS = [
    (0.75, 0.77, 0.80),
    (0.95, 0.80, 0.10),
    (0.95, 0.45, 0.10),
    (0.35, 0.40, 0.55),
    (0.85, 0.30, 0.35),
    (0.55, 0.60, 0.35),
]


def fish(
    rng: np.random.Generator, length: float, color=None, stripes: bool | None = None, tail_angle: float = 0.0
) -> Mesh:
    """A fish in its body frame (x forward, z up, centred): ellipsoid body, forked tail (yawed by
    ``tail_angle`` for swimming), dorsal fin. Place it with :func:`~synth.scene.mesh.transform`."""
    col = palette_jitter(rng, FISH_COLORS[rng.integers(len(FISH_COLORS))] if color is None else color, 0.1)
    stripes = bool(rng.random() < 0.3) if stripes is None else stripes
    L = length
    body = ellipsoid((L / 2, L * 0.09, L * 0.18), (0, 0, 0), None, col, sub=1)
    v = body.vertices
    shade = 0.55 + 0.45 * np.clip(1.0 - (v[:, 2] / (L * 0.18) + 1) / 2, 0, 1)  # darker back
    c = col[None] * (1.2 - 0.5 * (1 - shade))[:, None]
    if stripes:
        c = c * (0.6 + 0.4 * (np.sin(v[:, 0] / L * 25) > 0))[:, None]
    body = Mesh(v, body.faces, body.normals, np.clip(c, 0, 1).astype(np.float32), body.instance)
    R = rot_z(tail_angle)
    root = np.array([-L * 0.45, 0, 0])
    tv = np.array([[0, 0, 0], [-L * 0.28, 0, L * 0.17], [-L * 0.22, 0, 0], [-L * 0.28, 0, -L * 0.17]]) @ R.T + root
    tf = np.array([[0, 1, 2], [0, 2, 3]])
    dv = np.array([[L * 0.15, 0, L * 0.14], [-L * 0.15, 0, L * 0.26], [-L * 0.2, 0, L * 0.13]])
    fv = np.vstack([tv, dv]).astype(np.float32)
    ff = np.vstack([tf, [[4, 5, 6]]]).astype(np.int32)
    fins = Mesh(
        fv,
        ff,
        np.tile([[0, 1, 0]], (len(fv), 1)).astype(np.float32),
        np.tile(col * 0.8, (len(fv), 1)).astype(np.float32),
        np.ones(len(ff), np.int32),
    )
    return concat([body, fins])


def place(m: Mesh, pos, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> Mesh:
    return transform(m, rotation(yaw, pitch, roll), pos)
