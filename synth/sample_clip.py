"""Procedural ROV-like sample footage for SeaScope (numpy + OpenCV only, deterministic per seed).

The scene: a sand-coloured, rippled seabed seen in perspective with scattered rocks, a few fish
swimming across, and a diver (body, tank, head, arms, legs, two fins kicking at 1.5 Hz) swimming
slowly, filmed by a slowly drifting/zooming camera. The clean render is then degraded with a
simple underwater image-formation model::

    I_c = J_c * exp(-beta_c * r) + B_c * (1 - exp(-beta_c * r))

with per-channel attenuation ``beta`` (red lost fastest, then green, then blue), range ``r`` per
pixel (seabed range grows towards the horizon, each object has its own range), a blue-green
veiling light ``B`` that brightens towards the surface, range-dependent blur, marine snow
(suspended particles, coherent over time), mild defocus and sensor noise.

This is a stand-in for a fuller data engine: it only has to look recognisably underwater and be
cheap (~30-60 ms per 640x480 frame).

Usage::

    python -m synth.sample_clip --out sample_media    # rov_sample.mp4 + stills/{degraded,clean}
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from app.media.images import write_image
from app.media.writer import VideoWriter

# attenuation coefficients per metre (R, G, B) - roughly coastal (Jerlov II-III) water
BETA = np.array([0.42, 0.11, 0.075], np.float32)
# veiling (back-scattered) light at depth, RGB in [0, 1]
VEIL_BOTTOM = np.array([0.02, 0.24, 0.30], np.float32)
VEIL_TOP = np.array([0.07, 0.42, 0.50], np.float32)
FAR = 30.0  # "infinite" range used for open water
KICK_HZ = 1.5  # diver fin-kick frequency


# ----------------------------------------------------------------------------------------------
# static assets
# ----------------------------------------------------------------------------------------------


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cells: int) -> np.ndarray:
    small = rng.standard_normal((max(2, h * cells // w), cells)).astype(np.float32)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)


def _fractal(rng: np.random.Generator, h: int, w: int, octaves: int = 5, base: int = 6) -> np.ndarray:
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        out += amp * _smooth_noise(rng, h, w, base * 2**o)
        total += amp
        amp *= 0.55
    out /= total
    return out / (out.std() + 1e-6)


def _seabed_texture(rng: np.random.Generator, size: int = 1024) -> np.ndarray:
    """Top-down sand texture with ripples and rocks, float32 RGB in [0, 1]."""
    n = _fractal(rng, size, size)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    warp = _smooth_noise(rng, size, size, 4) * 18.0
    ripples = np.sin((xx * 0.6 + yy) / 9.0 + warp) * 0.5 + 0.5
    ripples = ripples**3
    sand = np.array([0.80, 0.72, 0.52], np.float32)
    shade = 0.82 + 0.10 * n + 0.12 * ripples
    tex = sand[None, None, :] * shade[:, :, None]
    # pebbles / darker patches
    speck = (_smooth_noise(rng, size, size, 180) > 1.6).astype(np.float32)
    tex *= (1.0 - 0.25 * speck)[:, :, None]
    # rocks: dark grey-brown blobs with a shadow and a lit top edge
    for _ in range(26):
        cx, cy = rng.uniform(0, size, 2)
        rx, ry = rng.uniform(12, 55), rng.uniform(9, 38)
        ang = rng.uniform(0, 180)
        pts = []
        for k in range(14):
            a = 2 * math.pi * k / 14
            rr = rng.uniform(0.75, 1.15)
            pts.append((rx * rr * math.cos(a), ry * rr * math.sin(a)))
        pts_np = np.array(pts, np.float32)
        c, s = math.cos(math.radians(ang)), math.sin(math.radians(ang))
        pts_np = pts_np @ np.array([[c, s], [-s, c]], np.float32) + np.array([cx, cy], np.float32)
        # work in the rock's bounding box only
        x0 = int(max(0, pts_np[:, 0].min() - 30))
        y0 = int(max(0, pts_np[:, 1].min() - 30))
        x1 = int(min(size, pts_np[:, 0].max() + 40))
        y1 = int(min(size, pts_np[:, 1].max() + 40))
        if x1 - x0 < 4 or y1 - y0 < 4:
            continue
        local = pts_np - np.array([x0, y0], np.float32)
        roi = tex[y0:y1, x0:x1]
        shadow = np.zeros(roi.shape[:2], np.float32)
        cv2.fillPoly(shadow, [np.round(local + (8, 10)).astype(np.int32)], 1.0, cv2.LINE_AA)
        shadow = cv2.GaussianBlur(shadow, (0, 0), 6)
        roi *= (1.0 - 0.45 * shadow)[:, :, None]
        mask = np.zeros(roi.shape[:2], np.float32)
        cv2.fillPoly(mask, [np.round(local).astype(np.int32)], 1.0, cv2.LINE_AA)
        base = np.array([rng.uniform(0.32, 0.48), rng.uniform(0.30, 0.42), rng.uniform(0.26, 0.36)], np.float32)
        light = np.clip(1.0 + ((cy - yy[y0:y1, x0:x1]) / (ry + 1)) * 0.25, 0.6, 1.3)
        rock = base[None, None, :] * (light * (0.9 + 0.12 * n[y0:y1, x0:x1]))[:, :, None]
        roi[:] = roi * (1 - mask[:, :, None]) + rock * mask[:, :, None]
    return np.clip(tex, 0, 1)


@dataclass
class _Fish:
    x0: float
    y: float
    speed: float  # px/s at the fish's range (signed)
    length: float
    colour: tuple[float, float, float]
    range_m: float
    phase: float


@dataclass
class _Scene:
    w: int
    h: int
    fps: float
    tex: np.ndarray
    fish: list[_Fish]
    snow: np.ndarray  # (N, 5): x, y, z(range), radius, brightness
    snow_vel: np.ndarray
    caustic_phase: np.ndarray
    seed: int


def _make_scene(size: tuple[int, int], fps: float, seed: int) -> _Scene:
    w, h = size
    rng = np.random.default_rng(seed)
    tex = _seabed_texture(rng)
    fish = []
    palette = [(0.95, 0.55, 0.15), (0.85, 0.85, 0.75), (0.95, 0.85, 0.25), (0.70, 0.75, 0.85), (0.90, 0.40, 0.35)]
    for k in range(6):
        direction = 1 if rng.random() < 0.6 else -1
        rm = float(rng.uniform(2.5, 9.0))
        fish.append(
            _Fish(
                x0=float(rng.uniform(-0.3, 1.1) * w),
                y=float(rng.uniform(0.12, 0.6) * h),
                speed=direction * float(rng.uniform(0.06, 0.16) * w),
                length=float(170.0 / rm * w / 640),
                colour=palette[k % len(palette)],
                range_m=rm,
                phase=float(rng.uniform(0, 6.28)),
            )
        )
    n_snow = 260
    snow = np.stack(
        [
            rng.uniform(0, w, n_snow),
            rng.uniform(0, h, n_snow),
            rng.uniform(0.4, 6.0, n_snow),
            rng.uniform(0.5, 1.0, n_snow),
            rng.uniform(0.35, 0.9, n_snow),
        ],
        axis=1,
    ).astype(np.float32)
    snow_vel = np.stack([rng.normal(0, 4, n_snow), rng.normal(6, 3, n_snow)], axis=1).astype(np.float32)
    return _Scene(w, h, fps, tex, fish, snow, snow_vel, rng.uniform(0, 6.28, 4).astype(np.float32), seed)


# ----------------------------------------------------------------------------------------------
# per-frame rendering
# ----------------------------------------------------------------------------------------------


def _camera(t: float, w: int, h: int) -> tuple[float, float, float, float]:
    """Camera drift: (pan_x px, forward offset px in texture, zoom, horizon y)."""
    pan = 40.0 * math.sin(2 * math.pi * t / 17.0) + 6.0 * t
    fwd = 22.0 * t
    zoom = 1.0 + 0.10 * math.sin(2 * math.pi * t / 23.0 + 0.5) + 0.004 * t
    horizon = h * (0.30 + 0.03 * math.sin(2 * math.pi * t / 11.0))
    return pan, fwd, zoom, horizon


def _render_seabed(sc: _Scene, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Perspective view of the textured seabed: RGB float image and per-pixel range (m)."""
    w, h = sc.w, sc.h
    pan, fwd, zoom, horizon = _camera(t, w, h)
    ts = sc.tex.shape[0]
    # texture quad visible on screen: far edge (near horizon) is wide, near edge is narrow
    near_w = ts * 0.30 / zoom
    far_w = ts * 1.10 / zoom
    depth = ts * 0.55 / zoom
    cx = ts / 2 + pan
    cy_near = ts * 0.85 - (fwd % (ts * 0.25))
    src = np.float32(
        [
            [cx - far_w / 2, cy_near - depth],
            [cx + far_w / 2, cy_near - depth],
            [cx + near_w / 2, cy_near],
            [cx - near_w / 2, cy_near],
        ]
    )
    y0 = horizon + 4
    dst = np.float32([[0, y0], [w, y0], [w, h], [0, h]])
    m = cv2.getPerspectiveTransform(src, dst)
    img = cv2.warpPerspective(sc.tex, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    yy = np.arange(h, dtype=np.float32)[:, None]
    # range of a ground point seen at row y: r ~ cam_height / tan(angle below horizon)
    below = np.maximum(yy - horizon, 0.5)
    r_ground = np.clip(1.6 * h / below, 1.5, FAR).astype(np.float32)
    rng_map = np.repeat(r_ground, w, axis=1)
    # open water above the horizon (blend softly over a few rows)
    water = np.clip((horizon + 14 - yy) / 14.0, 0, 1).astype(np.float32)
    rng_map = rng_map * (1 - water) + FAR * water
    sky = (
        np.array([0.30, 0.52, 0.68], np.float32)[None, None, :]
        * (1.0 - 0.35 * np.clip(yy / max(horizon, 1.0), 0, 1))[:, :, None]
    )
    img = img * (1 - water[:, :, None]) + sky * water[:, :, None]
    # caustics: faint moving light network on the shallow part of the seabed
    xx = np.arange(w, dtype=np.float32)[None, :]
    ph = sc.caustic_phase
    c = (
        np.sin(xx / 23.0 + yy / 31.0 + 1.7 * t + ph[0])
        + np.sin(xx / 17.0 - yy / 13.0 - 1.3 * t + ph[1])
        + np.sin((xx + yy) / 29.0 + 0.9 * t + ph[2])
    )
    caustic = np.clip(c / 3.0, 0, 1) ** 4 * np.clip((yy - horizon) / (h - horizon), 0, 1)
    img = img * (1.0 + 0.35 * caustic[:, :, None])
    return img.astype(np.float32), rng_map


def _draw_fish(img: np.ndarray, rng_map: np.ndarray, sc: _Scene, t: float) -> None:
    w, h = sc.w, sc.h
    for f in sc.fish:
        span = w * 1.6
        x = (f.x0 + f.speed * t + 0.3 * w) % span - 0.3 * w
        y = f.y + 8.0 * math.sin(0.9 * t + f.phase)
        d = 1 if f.speed > 0 else -1
        L = f.length
        # draw in a local box around the fish
        bx0, by0 = int(math.floor(x - L)), int(math.floor(y - L * 0.6))
        bx1, by1 = int(math.ceil(x + L)) + 1, int(math.ceil(y + L * 0.6)) + 1
        cx0, cy0, cx1, cy1 = max(bx0, 0), max(by0, 0), min(bx1, w), min(by1, h)
        if cx1 <= cx0 or cy1 <= cy0:
            continue
        lx, ly = x - bx0, y - by0
        mask = np.zeros((by1 - by0, bx1 - bx0), np.uint8)
        body_axes = (max(2, int(L / 2)), max(1, int(L / 5.5)))
        cv2.ellipse(mask, (int(lx), int(ly)), body_axes, 0, 0, 360, 255, -1, cv2.LINE_AA)
        wag = math.sin(2 * math.pi * 3.0 * t + f.phase) * L * 0.12
        tail = np.array(
            [
                (lx - d * L * 0.45, ly),
                (lx - d * L * 0.78, ly - L * 0.22 + wag),
                (lx - d * L * 0.72, ly + wag * 0.3),
                (lx - d * L * 0.78, ly + L * 0.22 + wag),
            ],
            np.float32,
        )
        cv2.fillPoly(mask, [np.round(tail).astype(np.int32)], 255, cv2.LINE_AA)
        col = np.array(f.colour, np.float32)
        yy = np.arange(mask.shape[0], dtype=np.float32)[:, None, None]
        grad = np.clip(0.75 + 0.5 * (yy - (ly - L / 5.5)) / (2 * L / 5.5 + 1), 0.6, 1.2)
        fish_rgb = np.repeat(col[None, None, :] * grad, mask.shape[1], axis=1)
        cv2.circle(
            fish_rgb,
            (int(lx + d * L * 0.32), int(ly - L * 0.04)),
            max(1, int(L * 0.045)),
            (0.05, 0.05, 0.05),
            -1,
            cv2.LINE_AA,
        )
        sl = (slice(cy0 - by0, cy1 - by0), slice(cx0 - bx0, cx1 - bx0))
        m = (mask[sl].astype(np.float32) / 255.0)[:, :, None]
        roi = img[cy0:cy1, cx0:cx1]
        roi[:] = roi * (1 - m) + fish_rgb[sl] * m
        rroi = rng_map[cy0:cy1, cx0:cx1]
        rroi[:] = np.where(m[:, :, 0] > 0.5, f.range_m, rroi)


def _limb(a: tuple[float, float], ang: float, length: float) -> tuple[float, float]:
    return (a[0] + length * math.cos(ang), a[1] + length * math.sin(ang))


def diver_pose(t: float, w: int, h: int) -> dict[str, tuple[float, float]]:
    """2-D joint positions of the diver at time ``t`` (exposed for tests / future labels)."""
    s = w / 640.0
    x = w * (0.30 + 0.03 * t) + 12 * s * math.sin(2 * math.pi * t / 9.0)
    y = h * 0.50 + 14 * s * math.sin(2 * math.pi * t / 7.0)
    tilt = math.radians(8 * math.sin(2 * math.pi * t / 8.0) - 5)  # body axis, head to the right
    torso = 95 * s
    head = (x + torso / 2 * math.cos(tilt), y + torso / 2 * math.sin(tilt))
    hip = (x - torso / 2 * math.cos(tilt), y - torso / 2 * math.sin(tilt))
    shoulder = (x + torso * 0.36 * math.cos(tilt), y + torso * 0.36 * math.sin(tilt))
    kick = math.sin(2 * math.pi * KICK_HZ * t)
    joints: dict[str, tuple[float, float]] = {"head": head, "hip": hip, "shoulder": shoulder}
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        thigh_ang = math.pi + tilt + sgn * 0.08 + 0.28 * kick * sgn
        knee = _limb(hip, thigh_ang, 52 * s)
        shin_ang = thigh_ang + 0.25 * kick * sgn
        ankle = _limb(knee, shin_ang, 48 * s)
        fin = _limb(ankle, shin_ang + 0.45 * kick * sgn, 42 * s)
        arm_ang = tilt + math.pi * 0.55 + sgn * 0.15 + 0.08 * math.sin(2 * math.pi * 0.4 * t)
        elbow = _limb(shoulder, arm_ang, 36 * s)
        hand = _limb(elbow, arm_ang - 0.9, 32 * s)
        joints.update(
            {
                f"knee_{side}": knee,
                f"ankle_{side}": ankle,
                f"fin_{side}": fin,
                f"elbow_{side}": elbow,
                f"hand_{side}": hand,
            }
        )
    joints["tilt"] = (tilt, 0.0)
    return joints


def _draw_diver(img: np.ndarray, rng_map: np.ndarray, sc: _Scene, t: float) -> None:
    w, h = sc.w, sc.h
    s = w / 640.0
    j = diver_pose(t, w, h)
    tilt = j["tilt"][0]
    mask = np.zeros((h, w), np.uint8)
    layer = np.zeros((h, w, 3), np.float32)

    def P(p: tuple[float, float]) -> tuple[int, int]:
        return (int(round(p[0])), int(round(p[1])))

    suit = (0.10, 0.11, 0.13)
    fin_col = (0.95, 0.80, 0.10)
    # far-side limbs first (slightly darker), then torso, then near-side limbs
    for side, shade in (("r", 0.7), ("l", 1.0)):
        sc_col = tuple(c * shade for c in suit)
        for a, b, th in (("hip", f"knee_{side}", 17), (f"knee_{side}", f"ankle_{side}", 13)):
            cv2.line(layer, P(j[a]), P(j[b]), sc_col, max(2, int(th * s)), cv2.LINE_AA)
            cv2.line(mask, P(j[a]), P(j[b]), 255, max(2, int(th * s)), cv2.LINE_AA)
        ank, fin = j[f"ankle_{side}"], j[f"fin_{side}"]
        dx, dy = fin[0] - ank[0], fin[1] - ank[1]
        nrm = math.hypot(dx, dy) + 1e-6
        px, py = -dy / nrm * 11 * s, dx / nrm * 11 * s
        poly = np.array(
            [
                [ank[0] + px * 0.4, ank[1] + py * 0.4],
                [fin[0] + px, fin[1] + py],
                [fin[0] - px, fin[1] - py],
                [ank[0] - px * 0.4, ank[1] - py * 0.4],
            ]
        )
        fc = tuple(c * shade for c in fin_col)
        cv2.fillPoly(layer, [np.round(poly).astype(np.int32)], fc, cv2.LINE_AA)
        cv2.fillPoly(mask, [np.round(poly).astype(np.int32)], 255, cv2.LINE_AA)
        if side == "r":
            for a, b, th in (("shoulder", "elbow_r", 11), ("elbow_r", "hand_r", 9)):
                cv2.line(layer, P(j[a]), P(j[b]), sc_col, max(2, int(th * s)), cv2.LINE_AA)
                cv2.line(mask, P(j[a]), P(j[b]), 255, max(2, int(th * s)), cv2.LINE_AA)
    # torso and tank
    cx = (j["head"][0] + j["hip"][0]) / 2
    cy = (j["head"][1] + j["hip"][1]) / 2
    ang = math.degrees(tilt)
    cv2.ellipse(layer, (int(cx), int(cy)), (int(50 * s), int(17 * s)), ang, 0, 360, suit, -1, cv2.LINE_AA)
    cv2.ellipse(mask, (int(cx), int(cy)), (int(50 * s), int(17 * s)), ang, 0, 360, 255, -1, cv2.LINE_AA)
    tx, ty = cx + 14 * s * math.sin(tilt), cy - 14 * s * math.cos(tilt)
    cv2.ellipse(layer, (int(tx), int(ty)), (int(34 * s), int(8 * s)), ang, 0, 360, (0.85, 0.75, 0.15), -1, cv2.LINE_AA)
    cv2.ellipse(mask, (int(tx), int(ty)), (int(34 * s), int(8 * s)), ang, 0, 360, 255, -1, cv2.LINE_AA)
    # head with hood and mask
    cv2.circle(layer, P(j["head"]), int(13 * s), suit, -1, cv2.LINE_AA)
    cv2.circle(mask, P(j["head"]), int(13 * s), 255, -1, cv2.LINE_AA)
    hx, hy = j["head"][0] + 6 * s * math.cos(tilt), j["head"][1] + 6 * s * math.sin(tilt) + 4 * s
    cv2.ellipse(layer, (int(hx), int(hy)), (int(6 * s), int(5 * s)), ang, 0, 360, (0.55, 0.65, 0.70), -1, cv2.LINE_AA)
    for a, b, th in (("shoulder", "elbow_l", 11), ("elbow_l", "hand_l", 9)):
        cv2.line(layer, P(j[a]), P(j[b]), suit, max(2, int(th * s)), cv2.LINE_AA)
        cv2.line(mask, P(j[a]), P(j[b]), 255, max(2, int(th * s)), cv2.LINE_AA)
    m = (mask.astype(np.float32) / 255.0)[:, :, None]
    img[:] = img * (1 - m) + layer * m
    rng_map[:] = np.where(m[:, :, 0] > 0.5, 4.5, rng_map)


def _degrade(sc: _Scene, clean: np.ndarray, rng_map: np.ndarray, t: float, frame_index: int) -> np.ndarray:
    h, w = sc.h, sc.w
    yy = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
    veil = VEIL_TOP[None, None, :] * (1 - yy) + VEIL_BOTTOM[None, None, :] * yy
    # scene light also weakens with range from the camera's lamps / surface
    trans = np.exp(-BETA[None, None, :] * rng_map[:, :, None])
    img = clean * trans * 1.15 + veil * (1 - trans)
    # range-dependent blur (forward scattering)
    far = np.clip(rng_map / 12.0, 0, 1)[:, :, None]
    img = img * (1 - far) + cv2.GaussianBlur(img, (0, 0), 2.2) * far
    # marine snow: particles drift and fall, near ones big and soft
    snow = sc.snow
    pos = snow[:, :2] + sc.snow_vel * t
    pos[:, 0] = np.mod(pos[:, 0] + _camera(t, w, h)[0] * -0.6 / snow[:, 2], w)
    pos[:, 1] = np.mod(pos[:, 1], h)
    layer = np.zeros((h, w), np.float32)
    for (x, y), z, rad, b in zip(pos, snow[:, 2], snow[:, 3], snow[:, 4]):
        r = max(1, int(round(rad * 3.2 / z + 0.4)))
        cv2.circle(layer, (int(x), int(y)), r, float(b), -1, cv2.LINE_AA)
    layer = cv2.GaussianBlur(layer, (0, 0), 0.9)
    img = img + layer[:, :, None] * np.array([0.55, 0.75, 0.75], np.float32) * 0.8
    # vignetting of the camera lights
    xx = np.linspace(-1, 1, w, dtype=np.float32)[None, :]
    yv = np.linspace(-1, 1, h, dtype=np.float32)[:, None]
    vign = 1.0 - 0.28 * (xx**2 + yv**2)
    img = img * vign[:, :, None]
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    noise_rng = np.random.default_rng([sc.seed, frame_index, 7])
    img += noise_rng.standard_normal(img.shape, dtype=np.float32) * np.float32(0.012)
    return img


def _to_u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _render(sc: _Scene, i: int) -> tuple[np.ndarray, np.ndarray]:
    t = i / sc.fps
    img, rng_map = _render_seabed(sc, t)
    _draw_fish(img, rng_map, sc, t)
    _draw_diver(img, rng_map, sc, t)
    clean = np.clip(img, 0, 1)
    degraded = _degrade(sc, clean, rng_map, t, i)
    return _to_u8(degraded), _to_u8(clean)


# ----------------------------------------------------------------------------------------------
# public API
# ----------------------------------------------------------------------------------------------


def render_sample_frames(
    seconds: float = 12.0,
    fps: float = 15,
    size: tuple[int, int] = (640, 480),
    seed: int = 0,
    clean: bool = False,
) -> Iterator[np.ndarray]:
    """Yield the clip's frames as ``(H, W, 3) uint8 RGB`` (degraded, or clean if ``clean``).

    Deterministic: the same arguments always give the same arrays.
    """
    sc = _make_scene(size, float(fps), seed)
    n = int(round(seconds * fps))
    for i in range(n):
        degraded, clean_img = _render(sc, i)
        yield clean_img if clean else degraded


def render_sample_clip(
    path: str | Path,
    seconds: float = 12.0,
    fps: float = 15,
    size: tuple[int, int] = (640, 480),
    seed: int = 0,
    crf: int = 21,
    gop_seconds: float = 1.0,
) -> Path:
    """Render the degraded clip to an H.264 MP4 at ``path`` (atomic write). Returns the path."""
    p = Path(path)
    with VideoWriter(p, fps, size=size, codec="h264", crf=crf, preset="medium", gop_seconds=gop_seconds) as w:
        for frame in render_sample_frames(seconds, fps, size, seed):
            w.write(frame)
    return p


def render_sample_images(
    out_dir: str | Path,
    n: int = 4,
    seed: int = 0,
    size: tuple[int, int] = (640, 480),
    quality: int = 92,
) -> list[tuple[Path, Path]]:
    """Write ``n`` degraded stills and their clean counterparts as JPEG.

    Files: ``out_dir/degraded/sample_XX.jpg`` and ``out_dir/clean/sample_XX.jpg``.
    Returns ``[(degraded_path, clean_path), ...]``.
    """
    out = Path(out_dir)
    pairs = []
    for k in range(n):
        sc = _make_scene(size, 15.0, seed * 1000 + 101 + k)
        degraded, clean = _render(sc, int(15 * (1.5 + 2.3 * k)))
        name = f"sample_{k:02d}.jpg"
        dp = write_image(out / "degraded" / name, degraded, quality=quality)
        cp = write_image(out / "clean" / name, clean, quality=quality)
        pairs.append((dp, cp))
    return pairs


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="sample_media", help="output directory")
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--fps", type=float, default=15.0)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--crf", type=int, default=21)
    args = ap.parse_args(argv)
    out = Path(args.out)
    clip = render_sample_clip(
        out / "rov_sample.mp4", args.seconds, args.fps, (args.width, args.height), args.seed, crf=args.crf
    )
    render_sample_images(out / "stills", seed=args.seed)
    print(f"wrote {clip} ({clip.stat().st_size / 1e6:.2f} MB) and {out / 'stills'}")


if __name__ == "__main__":
    main()
