"""Embree ray casting of :class:`~synth.scene.mesh.Mesh` scenes: range, depth, instance/class ids,
normals, albedo and in-air shading (sun + sky + camera-mounted spot lights).

One primary ray per pixel (through the pixel centre, OpenCV convention) is cast with
``embreex`` (a hard dependency: the pure-Python path of trimesh is ~10^4 times slower). A scene
may consist of several layers (a static world built once plus per-frame dynamic actors); the
nearest hit over the layers wins. Dynamic layers are only cast inside the image rectangle their
vertices project to.

Shading (linear RGB, white light, no water): ``albedo * ((1 - a) * max(n.l, 0) * caustics + a *
(0.55 + 0.45 n_z))`` with ``a`` the sky-light share; albedo = interpolated vertex colour times a
procedural world-space detail texture (per-instance amplitude; sand ripples on the seabed).
Lamps: two lamps beside the camera pointing along the optical axis, cone falloff
``smoothstep(cos(theta_c), cos(0.5 theta_c), cos(angle))`` and inverse-square distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from embreex import mesh_construction, rtcore_scene

from synth.camera import Camera
from synth.scene.mesh import Mesh
from synth.water import Radiance, WaterParams

__all__ = ["EmbreeLayer", "RenderBuffers", "render", "caustics_pattern"]

MISS = np.float32(1e30)


class EmbreeLayer:
    """One embree scene over a mesh (flat ``(F, 3, 3)`` triangles; build ~2.3 us per triangle)."""

    def __init__(self, mesh: Mesh, dynamic: bool = False) -> None:
        self.mesh = mesh
        self.dynamic = dynamic
        self.scene = rtcore_scene.EmbreeScene()
        if mesh.n_faces:
            tris = np.ascontiguousarray(mesh.vertices[mesh.faces], np.float32)
            mesh_construction.TriangleMesh(self.scene, tris)
        # per-face corner attributes for fast interpolation: 3 normals then 3 colours
        self.corners = np.concatenate(
            [mesh.normals[mesh.faces].reshape(-1, 9), mesh.colors[mesh.faces].reshape(-1, 9)], axis=1
        ).astype(np.float32)

    def cast(self, origins: np.ndarray, dirs: np.ndarray) -> dict:
        if not self.mesh.n_faces or len(origins) == 0:
            n = len(origins)
            return {
                "tfar": np.full(n, MISS, np.float32),
                "primID": np.full(n, -1, np.int32),
                "u": np.zeros(n, np.float32),
                "v": np.zeros(n, np.float32),
            }
        r = self.scene.run(np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(dirs, np.float32), output=1)
        t = np.asarray(r["tfar"], np.float32)
        prim = np.asarray(r["primID"], np.int32)
        t = np.where(prim < 0, MISS, t)
        return {"tfar": t, "primID": prim, "u": np.asarray(r["u"], np.float32), "v": np.asarray(r["v"], np.float32)}

    def first_hit(self, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(distance, instance id)`` of the first hit of arbitrary rays (inf / 0 on miss)."""
        r = self.cast(origins, dirs)
        hit = r["primID"] >= 0
        inst = np.zeros(len(origins), np.int32)
        inst[hit] = self.mesh.instance[r["primID"][hit]]
        return np.where(hit, r["tfar"], np.inf), inst


@dataclass
class RenderBuffers:
    """Per-pixel render of one camera (``(H, W)`` unless noted)."""

    range: np.ndarray  #: float32 metres along the ray, inf on miss
    depth: np.ndarray  #: float32 camera-frame Z, 0 on miss
    instance: np.ndarray  #: int32 instance id, 0 = open water
    normal: np.ndarray  #: (H, W, 3) float32 world normals facing the camera
    albedo: np.ndarray  #: (H, W, 3) float32 linear
    point: np.ndarray  #: (H, W, 3) float32 world hit points
    radiance: Radiance

    @property
    def hit(self) -> np.ndarray:
        return self.instance > 0


def _rotate(d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``d @ R.T`` for (N, 3) float32 without BLAS (thread start-up dominates for 3x3)."""
    R = np.asarray(R, np.float32)
    out = np.empty_like(d)
    for k in range(3):
        out[:, k] = d[:, 0] * R[k, 0] + d[:, 1] * R[k, 1] + d[:, 2] * R[k, 2]
    return out


def caustics_pattern(x: np.ndarray, y: np.ndarray, t: float = 0.0) -> np.ndarray:
    """Cheap animated caustic network in [0, 1] (sharpened sum of travelling waves)."""
    a = np.sin(1.7 * x + 0.9 * y + 1.3 * t) + np.sin(-1.1 * x + 1.9 * y + 0.7 * t) + np.sin(0.4 * x - 2.3 * y - 1.1 * t)
    return (1.0 - np.abs(a) / 3.0) ** 4


def _detail(p: np.ndarray, amp: np.ndarray, ripple: np.ndarray, px: np.ndarray) -> np.ndarray:
    """Multiplicative albedo detail; each octave fades out where a pixel (``px`` metres wide)
    is too coarse to resolve it (no aliasing / moire at distance)."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    f1 = np.clip(1.0 - 7.0 * px, 0, 1)
    f2 = np.clip(1.0 - 25.0 * px, 0, 1)
    fr = np.clip(1.0 - 16.0 * px, 0, 1)
    n = f1 * np.sin(7.1 * x + 3.3 * z + np.sin(2.3 * y)) * np.sin(6.3 * y - 2.1 * z + np.sin(1.9 * x))
    n += f2 * 0.5 * np.sin(23.0 * x + 17.0 * y + 11.0 * z) * np.sin(19.0 * y - 13.0 * x)
    rp = fr * np.sin(14.0 * (x * 0.8 + y * 0.6) + 1.5 * np.sin(0.9 * x - 0.7 * y))
    return 1.0 + amp * 0.5 * n + ripple * 0.18 * rp


def render(
    layers: list[EmbreeLayer],
    cam: Camera,
    water: WaterParams,
    tex_amp: np.ndarray,
    ripple: np.ndarray,
    t: float = 0.0,
    lamp_offsets=((-0.25, -0.1, 0.0), (0.25, -0.1, 0.0)),
) -> RenderBuffers:
    """Render ``layers`` through ``cam``. ``tex_amp``/``ripple`` are per-instance texture
    parameters indexed by instance id."""
    H, W = cam.height, cam.width
    N = H * W
    d_cam = cam.ray_dirs_cam()
    dirs = _rotate(d_cam, cam.R)
    origins = np.broadcast_to(cam.center.astype(np.float32), dirs.shape)
    best_t = np.full(N, MISS, np.float32)
    best_prim = np.full(N, -1, np.int64)
    best_layer = np.full(N, -1, np.int8)
    best_u = np.zeros(N, np.float32)
    best_v = np.zeros(N, np.float32)
    for li, layer in enumerate(layers):
        if not layer.mesh.n_faces:
            continue
        idx = None
        if layer.dynamic:
            uv, z = cam.project(layer.mesh.vertices)
            if np.all(z > 0.05):
                u0, v0 = np.floor(uv.min(0)).astype(int) - 1
                u1, v1 = np.ceil(uv.max(0)).astype(int) + 1
                u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, W - 1), min(v1, H - 1)
                if u0 > u1 or v0 > v1:
                    continue
                vv, uu = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
                idx = (vv * W + uu).ravel()
        if idx is None and len(layers) == 1:
            r = layer.cast(origins, dirs)
            best_t, best_prim, best_u, best_v = r["tfar"], r["primID"], r["u"], r["v"]
            best_layer = np.where(best_prim >= 0, 0, -1).astype(np.int8)
            continue
        if idx is None:
            r = layer.cast(origins, dirs)
            closer = r["tfar"] < best_t
            sel = np.nonzero(closer)[0]
            rr = {k: v[sel] for k, v in r.items()}
        else:
            r = layer.cast(origins[idx], dirs[idx])
            closer = r["tfar"] < best_t[idx]
            sel = idx[closer]
            rr = {k: v[closer] for k, v in r.items()}
        best_t[sel] = rr["tfar"]
        best_prim[sel] = rr["primID"]
        best_layer[sel] = li
        best_u[sel] = rr["u"]
        best_v[sel] = rr["v"]

    hit = best_layer >= 0
    hi = np.nonzero(hit)[0]
    M = len(hi)
    inst_h = np.zeros(M, np.int32)
    n = np.zeros((M, 3), np.float32)
    alb = np.zeros((M, 3), np.float32)
    lay_h = best_layer[hi]
    for li, layer in enumerate(layers):
        s = np.nonzero(lay_h == li)[0] if len(layers) > 1 else np.arange(M)
        if len(s) == 0:
            continue
        m = layer.mesh
        hs = hi[s]
        prim = np.take(best_prim, hs)
        c = np.take(layer.corners, prim, axis=0)
        u, v = np.take(best_u, hs)[:, None], np.take(best_v, hs)[:, None]
        w0 = 1.0 - u - v
        n[s] = w0 * c[:, 0:3] + u * c[:, 3:6] + v * c[:, 6:9]
        alb[s] = w0 * c[:, 9:12] + u * c[:, 12:15] + v * c[:, 15:18]
        inst_h[s] = np.take(m.instance, prim)
    th = np.take(best_t, hi)
    dh = np.take(dirs, hi, axis=0)
    p = cam.center.astype(np.float32) + dh * th[:, None]
    n /= np.maximum(np.sqrt(np.einsum("ij,ij->i", n, n)), 1e-9)[:, None]
    n *= np.where(np.einsum("ij,ij->i", n, dh) > 0, -1.0, 1.0).astype(np.float32)[:, None]
    px = th / np.float32(cam.K[0, 0])
    alb *= np.clip(_detail(p, tex_amp[inst_h], ripple[inst_h], px), 0.2, 2.0)[:, None]
    np.clip(alb, 0, 1, out=alb)

    # in-air shading
    L = water.sun_direction().astype(np.float32)
    a = np.float32(water.ambient)
    sun = (1 - a) * np.clip(n[:, 0] * L[0] + n[:, 1] * L[1] + n[:, 2] * L[2], 0, None)
    if water.caustics > 0:
        depth_below = np.clip(water.surface_z - p[:, 2], 0, None)
        q = p[:, :2] - p[:, 2:3] * (L[:2] / max(L[2], 0.2))
        fade = np.clip(1.0 - 3.0 * px, 0, 1)
        sun *= 1.0 + fade * water.caustics * 2.0 * np.exp(-depth_below / 6.0) * (
            caustics_pattern(q[:, 0] * 2.0, q[:, 1] * 2.0, t) - 0.25
        )
    shade = sun + a * (0.55 + 0.45 * n[:, 2])

    def full(x, fill=0.0):
        out = np.full((N,) + x.shape[1:], fill, np.float32)
        out[hi] = x
        return out

    sun_rad = full(alb * shade[:, None])
    spot_rad = np.zeros((N, 3), np.float32)
    lamp_cone = np.zeros(N, np.float32)
    if water.spot_power > 0:
        axis = cam.R[:, 2].astype(np.float32)
        c_out, c_in = np.cos(np.radians(water.spot_cone_deg)), np.cos(np.radians(0.5 * water.spot_cone_deg))
        tot = np.zeros(M, np.float32)
        for off in lamp_offsets:
            lp = (cam.center + cam.R @ np.asarray(off, float)).astype(np.float32)
            ld = lp - p
            dist = np.maximum(np.sqrt(np.einsum("ij,ij->i", ld, ld)), 0.2)
            ld /= dist[:, None]
            cone = np.clip(
                (-(ld[:, 0] * axis[0] + ld[:, 1] * axis[1] + ld[:, 2] * axis[2]) - c_out) / (c_in - c_out), 0, 1
            )
            cone = cone * cone * (3 - 2 * cone)
            tot += cone * np.clip(np.einsum("ij,ij->i", n, ld), 0, None) / dist**2
        spot_rad[hi] = alb * (water.spot_power * tot / len(lamp_offsets))[:, None]
        lc = np.clip((d_cam[:, 2] - c_out) / (c_in - c_out), 0, 1)
        lamp_cone = (lc * lc * (3 - 2 * lc)).astype(np.float32)
    inst = np.zeros(N, np.int32)
    inst[hi] = inst_h
    rng_m = np.where(hit, best_t, np.inf).astype(np.float32)
    zdepth = np.where(hit, best_t * d_cam[:, 2], 0).astype(np.float32)
    point = np.broadcast_to(cam.center.astype(np.float32), (N, 3)).copy()
    point[hi] = p
    rad = Radiance(
        sun=sun_rad.reshape(H, W, 3),
        spot=spot_rad.reshape(H, W, 3),
        range=rng_m.reshape(H, W),
        point_z=point[:, 2].reshape(H, W),
        ray_dir_z=dirs[:, 2].reshape(H, W),
        lamp_cone=lamp_cone.reshape(H, W),
        hit=hit.reshape(H, W),
    )
    return RenderBuffers(
        range=rng_m.reshape(H, W),
        depth=zdepth.reshape(H, W),
        instance=inst.reshape(H, W),
        normal=full(n).reshape(H, W, 3),
        albedo=full(alb).reshape(H, W, 3),
        point=point.reshape(H, W, 3),
        radiance=rad,
    )
