"""Pinhole cameras, poses, stereo rigs and multi-robot relative poses.

Conventions (OpenCV): camera frame x right, y down, z forward; pixel centres at integer
coordinates, ``u = fx * X/Z + cx``, ``v = fy * Y/Z + cy``. A pose is ``T_world_cam`` (4x4): it maps
camera coordinates to world coordinates, ``X_w = R @ X_c + t`` (``R = T[:3, :3]`` holds the camera
axes as columns, ``t`` the camera centre). World frame: x east, y north, z up, metres.
Relative pose of camera B seen from camera A: ``T_A_B = inv(T_world_A) @ T_world_B``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Camera", "intrinsics", "look_at", "invert", "stereo_pair", "rotvec", "relative_pose"]


@lru_cache(maxsize=16)
def _ray_dirs(w: int, h: int, k: tuple) -> np.ndarray:
    K = np.asarray(k).reshape(3, 3)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    x = (u - K[0, 2]) / K[0, 0]
    y = (v - K[1, 2]) / K[1, 1]
    d = np.stack([x, y, np.ones_like(x)], -1).reshape(-1, 3)
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    d.flags.writeable = False
    return d


def intrinsics(width: int, height: int, hfov_deg: float = 70.0) -> np.ndarray:
    """``K`` for a square-pixel camera of horizontal field of view ``hfov_deg``."""
    f = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
    return np.array([[f, 0, (width - 1) / 2.0], [0, f, (height - 1) / 2.0], [0, 0, 1.0]])


def invert(T: np.ndarray) -> np.ndarray:
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def look_at(eye, target, up=(0.0, 0.0, 1.0), roll: float = 0.0) -> np.ndarray:
    """``T_world_cam`` of a camera at ``eye`` looking at ``target`` (optical axis = +z_cam)."""
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    if roll:
        c, s = np.cos(roll), np.sin(roll)
        x, y = c * x + s * y, -s * x + c * y
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def rotvec(R: np.ndarray) -> np.ndarray:
    """Rodrigues vector of a rotation matrix (as ``cv2.Rodrigues``)."""
    import cv2

    return cv2.Rodrigues(np.asarray(R, np.float64))[0].ravel()


def relative_pose(T_world_a: np.ndarray, T_world_b: np.ndarray) -> np.ndarray:
    """``T_a_b``: pose of camera b in camera a's frame."""
    return invert(T_world_a) @ T_world_b


@dataclass
class Camera:
    """A pinhole camera: image size, intrinsics ``K`` and pose ``T_world_cam``."""

    width: int
    height: int
    K: np.ndarray
    T_world_cam: np.ndarray
    name: str = "cam"

    @classmethod
    def create(cls, width: int, height: int, hfov_deg: float, T_world_cam: np.ndarray, name: str = "cam") -> Camera:
        return cls(width, height, intrinsics(width, height, hfov_deg), np.asarray(T_world_cam, float), name)

    @property
    def center(self) -> np.ndarray:
        return self.T_world_cam[:3, 3].copy()

    @property
    def R(self) -> np.ndarray:
        return self.T_world_cam[:3, :3]

    @property
    def T_cam_world(self) -> np.ndarray:
        return invert(self.T_world_cam)

    def to_cam(self, pts_world: np.ndarray) -> np.ndarray:
        p = np.asarray(pts_world, float).reshape(-1, 3)
        return (p - self.T_world_cam[:3, 3]) @ self.T_world_cam[:3, :3]

    def project(self, pts_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``(N, 2)`` and camera-frame depth ``Z`` ``(N,)`` of world points."""
        pc = self.to_cam(pts_world)
        z = pc[:, 2]
        zs = np.where(np.abs(z) < 1e-9, 1e-9, z)
        uv = (pc[:, :2] / zs[:, None]) * [self.K[0, 0], self.K[1, 1]] + [self.K[0, 2], self.K[1, 2]]
        return uv, z

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel world ray origins and unit directions, ``(H*W, 3)`` float32 each (row-major),
        plus nothing else: ``range * dir + origin`` is the hit point; ``Z = range * dir_cam_z``."""
        d = self.ray_dirs_cam()
        dw = d @ self.R.T
        o = np.broadcast_to(self.center, dw.shape)
        return np.ascontiguousarray(o, np.float32), np.ascontiguousarray(dw, np.float32)

    def ray_dirs_cam(self) -> np.ndarray:
        """Unit ray directions in the camera frame, ``(H*W, 3)`` float32, row-major (cached)."""
        return _ray_dirs(self.width, self.height, tuple(np.round(self.K.ravel(), 9)))

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "width": self.width,
            "height": self.height,
            "K": self.K.tolist(),
            "T_world_cam": self.T_world_cam.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        return cls(
            int(d["width"]),
            int(d["height"]),
            np.asarray(d["K"], float),
            np.asarray(d["T_world_cam"], float),
            d.get("name", "cam"),
        )


def stereo_pair(left: Camera, baseline: float) -> Camera:
    """The right camera of a rectified stereo rig: same K and orientation, centre shifted by
    ``baseline`` metres along the left camera's x axis."""
    T = left.T_world_cam.copy()
    T[:3, 3] = T[:3, 3] + T[:3, 0] * baseline
    return Camera(left.width, left.height, left.K.copy(), T, left.name + "_right")
