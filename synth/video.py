"""Temporally coherent video sequences: a following camera, swimming divers with kicking fins at a
known frequency, fish schools, caustics and drifting marine snow (3-D particles moved by a current).

The static world is put into one embree scene once; the divers and fish are rebuilt each frame
in a second, small scene that is only ray cast inside its projected bounding rectangle.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from synth.camera import Camera, look_at, relative_pose, stereo_pair
from synth.render import EmbreeLayer
from synth.samples import Sample, StereoSample, render_view
from synth.scene.world import SPECS, SceneSpec, World, build_world
from synth.water import WaterParams, random_water

__all__ = ["SequenceConfig", "render_sequence", "Snow"]


class Snow:
    """Marine-snow particles in a box that travels with the camera; drift with ``current``."""

    def __init__(
        self, rng: np.random.Generator, density: float, half=(5.0, 5.0, 3.0), current=(0.08, 0.03, -0.02)
    ) -> None:
        self.half = np.asarray(half, float)
        n = int(600 * density)
        self.p0 = rng.uniform(-1, 1, (n, 3)) * self.half
        self.size = rng.uniform(0.002, 0.008, n)
        self.current = np.asarray(current, float) + rng.normal(0, 0.01, (n, 3))

    def project(self, cam: Camera, t: float):
        c = cam.center
        q = self.p0 + self.current * t - 0.0
        q = (q + self.half) % (2 * self.half) - self.half + c
        uv, z = cam.project(q)
        dist = np.linalg.norm(q - c, axis=1)
        ok = z > 0.2
        return uv[ok], dist[ok], (self.size[ok] * cam.K[0, 0] / z[ok])


class SequenceConfig:
    """Settings of a clip (all JSON-able through :meth:`to_dict`)."""

    def __init__(
        self,
        seconds: float = 15.0,
        fps: float = 15.0,
        size=(640, 480),
        seed: int = 0,
        water: dict | None = None,
        preset: str = "default",
        kick_hz: float = 1.5,
        hfov_deg: float = 70.0,
        follow_distance: float = 4.5,
        stereo_baseline: float | None = None,
        spec: SceneSpec | None = None,
        aim_offset: float = 0.0,
    ) -> None:
        self.seconds, self.fps, self.size, self.seed = seconds, fps, tuple(size), seed
        self.aim_offset = aim_offset  #: metres the camera aims beside the diver (moves it across the frame)
        self.water, self.preset, self.kick_hz, self.hfov = dict(water or {}), preset, kick_hz, hfov_deg
        self.follow_distance, self.stereo_baseline = follow_distance, stereo_baseline
        self.spec = spec or replace(
            SPECS["divers"],
            divers=(1, 1),
            fish_schools=(2, 3),
            reefs=(3, 5),
            seagrass=(1, 3),
            rocks=(3, 7),
            robots=(0, 0),
            diver_range=(4.0, 6.0),
            diver_motion="straight-on",
            kick_hz=kick_hz,
            hfov_deg=hfov_deg,
        )

    @property
    def n_frames(self) -> int:
        return int(round(self.seconds * self.fps))

    def to_dict(self) -> dict:
        return {
            "seconds": self.seconds,
            "fps": self.fps,
            "size": list(self.size),
            "seed": self.seed,
            "water": self.water,
            "preset": self.preset,
            "kick_hz": self.kick_hz,
            "hfov_deg": self.hfov,
            "follow_distance": self.follow_distance,
            "stereo_baseline": self.stereo_baseline,
            **({"aim_offset": self.aim_offset} if self.aim_offset else {}),
            "spec": self.spec.to_dict(),
        }


def _camera_at(world: World, cfg: SequenceConfig, t: float) -> np.ndarray:
    """A following ROV: stays ``follow_distance`` behind the diver's chest, slightly above, with a
    slow sway and bob (smooth in ``t``)."""
    x, y, z, yaw = world.anchor
    if world.divers:
        d = world.divers[0]
        chest = d.traj.position(t) + d.traj.rotation(0.0) @ np.array([0.3, 0, 0])
        back = d.traj.direction()
        back[2] = 0
        back /= max(np.linalg.norm(back), 1e-9)
        side = np.array([-back[1], back[0], 0])
        eye = chest - back * cfg.follow_distance + side * 0.45 * cfg.follow_distance + np.array([0, 0, 0.35])
        eye += side * 0.5 * np.sin(2 * np.pi * 0.05 * t) + np.array([0, 0, 0.1 * np.sin(2 * np.pi * 0.11 * t)])
        target = chest + side * (0.4 * np.sin(2 * np.pi * 0.07 * t + 1.0) + cfg.aim_offset)
    else:
        eye = np.array([x, y, z]) + 0.3 * t * np.array([np.cos(yaw), np.sin(yaw), 0])
        target = eye + np.array([np.cos(yaw), np.sin(yaw), -0.3])
    return look_at(eye, target, roll=0.03 * np.sin(2 * np.pi * 0.09 * t))


def render_sequence(cfg: SequenceConfig) -> Iterator[tuple[float, Sample | StereoSample]]:
    """Yield ``(t, sample)`` per frame (a :class:`StereoSample` when ``stereo_baseline`` is set)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 77]))
    world = build_world(int(rng.integers(2**31)), cfg.spec)
    water: WaterParams = random_water(rng, cfg.preset, **cfg.water)
    static = EmbreeLayer(world.static)
    snow = Snow(rng, water.snow)
    W, H = cfg.size
    for k in range(cfg.n_frames):
        t = k / cfg.fps
        dyn, joints = world.dynamic_at(t)
        layers = [static, EmbreeLayer(dyn, dynamic=True)]
        cam = Camera.create(W, H, cfg.hfov, _camera_at(world, cfg, t), "left" if cfg.stereo_baseline else "cam")
        frng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 78, k]))
        meta = {"mode": "video", "frame": k, "fps": cfg.fps, "kick_hz": [d.style.kick_hz for d in world.divers]}
        s = render_view(world, cam, water, frng, t, layers, joints, snow.project(cam, t), meta)
        if cfg.stereo_baseline:
            right = stereo_pair(cam, cfg.stereo_baseline)
            sr = render_view(
                world,
                right,
                water,
                np.random.default_rng(np.random.SeedSequence([cfg.seed, 79, k])),
                t,
                layers,
                joints,
                snow.project(right, t),
                meta,
            )
            yield t, StereoSample(s, sr, cfg.stereo_baseline, relative_pose(cam.T_world_cam, right.T_world_cam))
        else:
            yield t, s


def world_of(cfg: SequenceConfig) -> World:
    """The world a sequence renders (for manifests / inspection)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 77]))
    return build_world(int(rng.integers(2**31)), cfg.spec)
