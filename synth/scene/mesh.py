"""Triangle soups with per-corner attributes, and the cached trimesh primitives they are built from.

A :class:`Mesh` is what the renderer consumes: indexed vertices ``(V, 3) float32`` (metres, world
frame: x east, y north, z up), faces ``(F, 3) int32``, per-vertex normals ``(V, 3)`` and linear
RGB albedo ``(V, 3)`` in [0, 1], plus the instance id of every face ``(F,) int32``. Meshes are
concatenated with :func:`concat` and turned into embree's flat ``(F, 3, 3)`` form by the renderer.

Primitive shapes come from ``trimesh.creation`` once (``lru_cache``) and are only transformed
afterwards with numpy, which keeps building a 10k-triangle scene at a few milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh

__all__ = [
    "Mesh",
    "concat",
    "vertex_normals",
    "transform",
    "rotation",
    "rot_x",
    "rot_y",
    "rot_z",
    "frame_from_axis",
    "sphere",
    "ellipsoid",
    "capsule",
    "cylinder",
    "box",
    "blob",
]


@dataclass
class Mesh:
    """Indexed triangle mesh with per-vertex normals/albedo and per-face instance ids."""

    vertices: np.ndarray  #: (V, 3) float32
    faces: np.ndarray  #: (F, 3) int32
    normals: np.ndarray  #: (V, 3) float32, unit
    colors: np.ndarray  #: (V, 3) float32 linear albedo in [0, 1]
    instance: np.ndarray  #: (F,) int32 instance id (> 0)

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    def with_instance(self, inst: int) -> Mesh:
        return Mesh(self.vertices, self.faces, self.normals, self.colors, np.full(len(self.faces), inst, np.int32))

    def to_trimesh(self) -> trimesh.Trimesh:
        """A ``trimesh.Trimesh`` with vertex colours (for export / inspection)."""
        rgb = (np.clip(self.colors, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)
        return trimesh.Trimesh(self.vertices, self.faces, vertex_normals=self.normals, vertex_colors=rgb, process=False)

    @classmethod
    def empty(cls) -> Mesh:
        z3 = np.zeros((0, 3), np.float32)
        return cls(z3, np.zeros((0, 3), np.int32), z3, z3, np.zeros(0, np.int32))


def concat(meshes: list[Mesh]) -> Mesh:
    """Concatenate meshes (face indices are offset)."""
    meshes = [m for m in meshes if m.n_faces]
    if not meshes:
        return Mesh.empty()
    offs = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]).astype(np.float32, copy=False),
        np.concatenate([m.faces + o for m, o in zip(meshes, offs)]).astype(np.int32, copy=False),
        np.concatenate([m.normals for m in meshes]).astype(np.float32, copy=False),
        np.concatenate([m.colors for m in meshes]).astype(np.float32, copy=False),
        np.concatenate([m.instance for m in meshes]).astype(np.int32, copy=False),
    )


def vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals ``(V, 3)`` of an indexed mesh."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    vn = np.zeros_like(v, dtype=np.float64)
    for k in range(3):
        np.add.at(vn, f[:, k], fn)
    n = np.linalg.norm(vn, axis=1, keepdims=True)
    return (vn / np.maximum(n, 1e-12)).astype(np.float32)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rotation(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (body x forward, y left, z up)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def frame_from_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation whose z column is ``axis`` (normalised)."""
    z = np.asarray(axis, float)
    z = z / max(np.linalg.norm(z), 1e-12)
    ref = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def transform(m: Mesh, R: np.ndarray | None = None, t=(0.0, 0.0, 0.0), scale=1.0) -> Mesh:
    """``v' = R @ (scale * v) + t`` (scale may be per-axis; normals follow the inverse transpose)."""
    s = np.broadcast_to(np.asarray(scale, np.float64), (3,))
    R = np.eye(3) if R is None else np.asarray(R, np.float64)
    v = (m.vertices * s) @ R.T + np.asarray(t, np.float64)
    n = (m.normals / s) @ R.T
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return Mesh(v.astype(np.float32), m.faces, n.astype(np.float32), m.colors, m.instance)


def _from_trimesh(tm: trimesh.Trimesh, normals: np.ndarray | None = None) -> Mesh:
    v = np.asarray(tm.vertices, np.float32)
    f = np.asarray(tm.faces, np.int32)
    n = vertex_normals(v, f) if normals is None else normals.astype(np.float32)
    return Mesh(v, f, n, np.ones_like(v), np.ones(len(f), np.int32))


@lru_cache(maxsize=None)
def _unit_icosphere(sub: int) -> Mesh:
    tm = trimesh.creation.icosphere(subdivisions=sub)
    v = np.asarray(tm.vertices, np.float32)
    return _from_trimesh(tm, v / np.linalg.norm(v, axis=1, keepdims=True))


@lru_cache(maxsize=None)
def _unit_uvsphere(rings: int, segs: int) -> Mesh:
    tm = trimesh.creation.uv_sphere(count=[rings, segs])
    v = np.asarray(tm.vertices, np.float32)
    return _from_trimesh(tm, v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9))


@lru_cache(maxsize=None)
def _unit_cylinder(sections: int) -> Mesh:
    # radius 1, z in [-0.5, 0.5]; smooth side normals (caps share the rim so they shade softly)
    tm = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=sections)
    v = np.asarray(tm.vertices, np.float32)
    n = v.copy()
    n[:, 2] = np.where(np.abs(np.linalg.norm(v[:, :2], axis=1)) < 1e-6, np.sign(v[:, 2]), 0.3 * np.sign(v[:, 2]))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return _from_trimesh(tm, n)


@lru_cache(maxsize=None)
def _unit_box() -> Mesh:
    tm = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    v = np.asarray(tm.vertices, np.float32)
    return _from_trimesh(tm, v / np.linalg.norm(v, axis=1, keepdims=True))


def _colored(m: Mesh, color) -> Mesh:
    c = np.broadcast_to(np.asarray(color, np.float32), m.vertices.shape).copy()
    return Mesh(m.vertices, m.faces, m.normals, c, m.instance)


def sphere(radius: float, center=(0, 0, 0), color=(0.5, 0.5, 0.5), sub: int = 1) -> Mesh:
    return _colored(transform(_unit_icosphere(sub), None, center, radius), color)


def ellipsoid(radii, center=(0, 0, 0), R=None, color=(0.5, 0.5, 0.5), sub: int = 1) -> Mesh:
    return _colored(transform(_unit_icosphere(sub), R, center, radii), color)


def capsule(p0, p1, radius: float, color=(0.5, 0.5, 0.5), rings: int = 4, segs: int = 7) -> Mesh:
    """Capsule between points ``p0`` and ``p1`` (a UV sphere split at its equator)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    base = _unit_uvsphere(rings, segs)
    v = base.vertices.astype(np.float64) * radius
    v[:, 2] += np.where(base.vertices[:, 2] > 1e-6, length, 0.0)
    R = frame_from_axis(axis if length > 1e-9 else (0, 0, 1))
    vv = (v @ R.T + p0).astype(np.float32)
    nn = (base.normals @ R.T).astype(np.float32)
    return _colored(Mesh(vv, base.faces, nn, base.colors, base.instance), color)


def cylinder(p0, p1, radius: float, color=(0.5, 0.5, 0.5), sections: int = 8) -> Mesh:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = max(float(np.linalg.norm(axis)), 1e-6)
    R = frame_from_axis(axis)
    return _colored(transform(_unit_cylinder(sections), R, (p0 + p1) / 2, (radius, radius, length)), color)


def box(extents, center=(0, 0, 0), R=None, color=(0.5, 0.5, 0.5)) -> Mesh:
    return _colored(transform(_unit_box(), R, center, extents), color)


def blob(
    rng: np.random.Generator,
    radii,
    center=(0, 0, 0),
    R=None,
    color=(0.5, 0.5, 0.5),
    roughness: float = 0.25,
    sub: int = 2,
    bumps: int = 6,
) -> Mesh:
    """A lumpy ellipsoid (rock, brain coral, sponge): radial displacement by random low-order waves."""
    base = _unit_icosphere(sub)
    u = base.vertices.astype(np.float64)
    d = np.zeros(len(u))
    for _ in range(bumps):
        k = rng.normal(size=3) * rng.uniform(1.0, 4.0)
        d += np.sin(u @ k + rng.uniform(0, 2 * np.pi)) / bumps**0.5
    v = u * (1.0 + roughness * d)[:, None]
    v = v * np.asarray(radii, float)
    R = np.eye(3) if R is None else R
    v = (v @ R.T + np.asarray(center, float)).astype(np.float32)
    m = Mesh(v, base.faces, vertex_normals(v, base.faces), np.ones_like(v), base.instance)
    return _colored(m, color)
