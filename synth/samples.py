"""The :class:`Sample` record (paired clean/degraded images with every ground-truth layer) and the
generators of single, stereo and multi-robot samples.

Every generator is deterministic: sample ``i`` of a generator with seed ``s`` depends only on
``SeedSequence([s, i])`` (and the generator's settings), so datasets can be sharded across
workers and any sample can be regenerated from its manifest entry.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy import ndimage

from synth.camera import Camera, look_at, relative_pose, stereo_pair
from synth.render import EmbreeLayer, render
from synth.scene.diver import OPENPOSE_18
from synth.scene.mesh import concat
from synth.scene.world import HD, RO, SALIENT, SPECS, SceneSpec, World, build_world
from synth.water import Optics, WaterParams, clean_image, degrade, random_water

__all__ = [
    "Sample",
    "StereoSample",
    "MultiViewSample",
    "render_view",
    "SampleGenerator",
    "MODES",
    "BOX_CLASSES",
    "suim_rgb",
]

MODES = ("enhance", "sesr", "sr", "saliency", "suim", "divers", "stereo", "multiview", "video")
#: classes that get bounding boxes (divers and robots, as the detection tasks need), plus fish
BOX_CLASSES = (HD, RO, 6)
_MODE_SPEC = {
    "enhance": "general",
    "sesr": "general",
    "sr": "general",
    "saliency": "saliency",
    "suim": "suim",
    "divers": "divers",
    "stereo": "group",
    "multiview": "group",
    "video": "divers",
}
_SUIM_RGB = np.array(
    [[0, 0, 0], [0, 0, 255], [0, 255, 0], [0, 255, 255], [255, 0, 0], [255, 0, 255], [255, 255, 0], [255, 255, 255]],
    np.uint8,
)


def suim_rgb(classes: np.ndarray) -> np.ndarray:
    """SUIM class indices ``(H, W)`` -> official RGB mask ``(H, W, 3) uint8``."""
    return _SUIM_RGB[classes]


@dataclass
class Sample:
    """One rendered view with all ground truth.

    Images ``(H, W, 3) uint8 RGB``; maps ``(H, W)``: ``depth`` camera-frame Z in metres (float32,
    0 = open water), ``range`` metres along the ray (0 = open water), ``classes`` SUIM indices 0..7
    (uint8), ``saliency`` 0/1 uint8 (HD, RO, FV, WR), ``instances`` int32 (0 = water, 1 = seabed).
    ``boxes`` ``(n, 4)`` float32 xyxy pixels (x1, y1 exclusive) of visible divers/robots/fish with
    ``box_classes`` / ``box_instances``; ``keypoints`` ``(n_divers, 18, 2)`` float32 projections
    of the OpenPose-18 joints (``keypoints_3d`` world coordinates, ``keypoints_visible`` bool).
    """

    clean: np.ndarray
    degraded: np.ndarray
    depth: np.ndarray
    range: np.ndarray
    classes: np.ndarray
    saliency: np.ndarray
    instances: np.ndarray
    boxes: np.ndarray
    box_classes: np.ndarray
    box_instances: np.ndarray
    keypoints: np.ndarray
    keypoints_3d: np.ndarray
    keypoints_visible: np.ndarray
    diver_instances: np.ndarray
    camera: Camera
    water: WaterParams
    meta: dict = field(default_factory=dict)

    @property
    def size(self) -> tuple[int, int]:
        return int(self.clean.shape[1]), int(self.clean.shape[0])

    @property
    def class_rgb(self) -> np.ndarray:
        return suim_rgb(self.classes)

    def openpose_keypoints(self) -> np.ndarray:
        """``(n, 18, 2)`` with ``(-1, -1)`` for joints that are not visible (OpenPose convention)."""
        kp = self.keypoints.copy()
        kp[~self.keypoints_visible] = -1
        return kp

    def lr(self, factor: int, order: str = "U", image: str = "degraded", rng=None) -> np.ndarray:
        from synth.lowres import make_lr

        return make_lr(getattr(self, image), factor, order, rng)

    def manifest(self) -> dict:
        """Every parameter of the sample (JSON-able)."""
        return {
            "size": list(self.size),
            "camera": self.camera.to_dict(),
            "water": self.water.to_dict(),
            "boxes": self.boxes.round(2).tolist(),
            "box_classes": self.box_classes.tolist(),
            "box_instances": self.box_instances.tolist(),
            "keypoint_names": OPENPOSE_18,
            "keypoints": self.keypoints.round(3).tolist(),
            "keypoints_3d": self.keypoints_3d.round(4).tolist(),
            "keypoints_visible": self.keypoints_visible.tolist(),
            "diver_instances": self.diver_instances.tolist(),
            **self.meta,
        }


@dataclass
class StereoSample:
    left: Sample
    right: Sample
    baseline: float
    T_left_right: np.ndarray

    def manifest(self) -> dict:
        return {
            "baseline": self.baseline,
            "T_left_right": self.T_left_right.tolist(),
            "left": self.left.manifest(),
            "right": self.right.manifest(),
        }


@dataclass
class MultiViewSample:
    """Leader stereo pair plus followers at known relative 6-DOF poses, all looking at the divers."""

    leader: StereoSample
    followers: list[Sample]
    T_leader_follower: list[np.ndarray]

    @property
    def views(self) -> list[Sample]:
        return [self.leader.left, self.leader.right, *self.followers]

    def manifest(self) -> dict:
        return {
            "leader": self.leader.manifest(),
            "followers": [f.manifest() for f in self.followers],
            "T_leader_follower": [T.tolist() for T in self.T_leader_follower],
        }


def _boxes(inst_map: np.ndarray, cls_table: np.ndarray, min_area: int = 12):
    objs = ndimage.find_objects(inst_map)
    if not objs:
        return np.zeros((0, 4), np.float32), np.zeros(0, np.uint8), np.zeros(0, np.int32)
    boxes, cls, ids = [], [], []
    areas = np.bincount(inst_map.ravel(), minlength=len(objs) + 1)
    for i, sl in enumerate(objs, start=1):
        if sl is None or i >= len(cls_table) or cls_table[i] not in BOX_CLASSES or areas[i] < min_area:
            continue
        boxes.append([sl[1].start, sl[0].start, sl[1].stop, sl[0].stop])
        cls.append(cls_table[i])
        ids.append(i)
    return (np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(cls, np.uint8), np.asarray(ids, np.int32))


def _first_hit(layers: list[EmbreeLayer], o: np.ndarray, d: np.ndarray):
    best = np.full(len(o), np.inf)
    inst = np.zeros(len(o), np.int32)
    for L in layers:
        t, i = L.first_hit(o, d)
        closer = t < best
        best[closer], inst[closer] = t[closer], i[closer]
    return best, inst


def render_view(
    world: World,
    cam: Camera,
    water: WaterParams,
    rng: np.random.Generator,
    t: float = 0.0,
    layers: list[EmbreeLayer] | None = None,
    joints: list[np.ndarray] | None = None,
    snow=None,
    meta: dict | None = None,
) -> Sample:
    """Render one camera view of ``world`` at time ``t`` with all ground-truth layers."""
    if layers is None:
        dyn, joints = world.dynamic_at(t)
        layers = [EmbreeLayer(concat([world.static, dyn]))]
    elif joints is None:
        joints = world.dynamic_at(t)[1]
    amp, rip, cls_table = world.texture_tables()
    buf = render(layers, cam, water, amp, rip, t)
    optics = Optics(water, float(cam.center[2]))
    clean = clean_image(buf.radiance, optics)
    degraded = degrade(buf.radiance, water, optics, rng, snow=snow, pixel_scale=cam.width / 320.0)
    classes = cls_table[buf.instance]
    saliency = np.isin(classes, SALIENT).astype(np.uint8)
    boxes, bcls, bids = _boxes(buf.instance, cls_table)
    n = len(joints)
    kp = np.zeros((n, 18, 2), np.float32)
    kp3 = np.zeros((n, 18, 3), np.float32)
    vis = np.zeros((n, 18), bool)
    dids = np.array([d.inst for d in world.divers], np.int32)
    for k, J in enumerate(joints):
        uv, z = cam.project(J)
        kp[k], kp3[k] = uv, J
        dv = J - cam.center
        dist = np.linalg.norm(dv, axis=1)
        th, ih = _first_hit(layers, np.repeat(cam.center[None], 18, 0), dv / dist[:, None])
        inside = (
            (z > 0.05)
            & (uv[:, 0] >= -0.5)
            & (uv[:, 0] < cam.width - 0.5)
            & (uv[:, 1] >= -0.5)
            & (uv[:, 1] < cam.height - 0.5)
        )
        vis[k] = inside & (ih == dids[k]) & (th >= dist - 0.3)
    rng_out = np.where(np.isfinite(buf.range), buf.range, 0).astype(np.float32)
    info = {"t": float(t), "optics": optics.summary(), "world_seed": world.seed}
    info.update(meta or {})
    return Sample(
        clean=clean,
        degraded=degraded,
        depth=buf.depth,
        range=rng_out,
        classes=classes.astype(np.uint8),
        saliency=saliency,
        instances=buf.instance,
        boxes=boxes,
        box_classes=bcls,
        box_instances=bids,
        keypoints=kp,
        keypoints_3d=kp3,
        keypoints_visible=vis,
        diver_instances=dids,
        camera=cam,
        water=water,
        meta=info,
    )


def _aim(world: World, rng: np.random.Generator, t: float = 0.0, at_diver: bool = False) -> np.ndarray:
    x, y, z, yaw = world.anchor
    eye = np.array([x, y, z])
    if at_diver and world.divers:
        d = world.divers[int(rng.integers(len(world.divers)))]
        target = d.traj.position(t) + rotation_offset(d) + rng.normal(0, 0.3, 3)
    else:
        pitch = np.radians(rng.uniform(5, 30))
        target = eye + np.array([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), -np.sin(pitch)])
    return look_at(eye, target, roll=float(rng.normal(0, 0.03)))


def rotation_offset(d) -> np.ndarray:
    """Offset from a diver's pelvis to its chest (the natural aim point)."""
    return d.traj.rotation(0.0) @ np.array([0.3 * d.style.scale, 0, 0])


class SampleGenerator:
    """Random samples of one mode.

    Args:
        mode: one of :data:`MODES` except ``video`` (see :mod:`synth.video`).
        size: ``(width, height)``.
        seed: base seed.
        water: fixed :class:`WaterParams` field overrides (e.g. ``{"jerlov": "II"}``).
        preset: randomisation preset name (``synth.water.PRESETS``).
        spec: scene-content override.
    """

    def __init__(
        self,
        mode: str = "enhance",
        size: tuple[int, int] = (320, 240),
        seed: int = 0,
        water: dict | None = None,
        preset: str = "default",
        spec: SceneSpec | None = None,
        hfov_deg: float = 70.0,
        baseline: float | None = None,
        followers: int = 2,
    ) -> None:
        if mode not in MODES or mode == "video":
            raise ValueError(f"unknown mode {mode!r}; choose from {', '.join(m for m in MODES if m != 'video')}")
        self.mode, self.size, self.seed = mode, (int(size[0]), int(size[1])), int(seed)
        self.water_overrides = dict(water or {})
        self.preset = preset
        self.spec = replace(spec or SPECS[_MODE_SPEC[mode]], hfov_deg=hfov_deg)
        self.hfov = hfov_deg
        self.baseline = baseline
        self.followers = followers

    def rng(self, index: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, int(index)]))

    def __call__(self, index: int):
        return self.sample(index)

    def sample(self, index: int):
        rng = self.rng(index)
        wseed = int(rng.integers(2**31))
        world = build_world(wseed, self.spec)
        water = random_water(rng, self.preset, **self.water_overrides)
        W, H = self.size
        meta = {"mode": self.mode, "index": int(index), "seed": self.seed, "preset": self.preset}
        if self.mode in ("stereo", "multiview"):
            return self._multi(world, water, rng, meta)
        T = _aim(world, rng, 0.0, at_diver=self.mode == "divers")
        cam = Camera.create(W, H, self.hfov, T)
        return render_view(world, cam, water, rng, meta=meta)

    def _multi(self, world: World, water: WaterParams, rng: np.random.Generator, meta: dict):
        W, H = self.size
        dyn, joints = world.dynamic_at(0.0)
        layers = [EmbreeLayer(concat([world.static, dyn]))]
        x, y, z, yaw = world.anchor
        eye = np.array([x, y, z])
        if joints:
            focus = np.mean([j.mean(0) for j in joints], axis=0)
        else:
            focus = eye + 5 * np.array([np.cos(yaw), np.sin(yaw), -0.2])
        T_left = look_at(eye, focus + rng.normal(0, 0.2, 3))
        left = Camera.create(W, H, self.hfov, T_left, "leader_left")
        b = float(self.baseline if self.baseline is not None else rng.uniform(0.1, 0.3))
        right = stereo_pair(left, b)
        right.name = "leader_right"
        wrng = [np.random.default_rng(rng.integers(2**31)) for _ in range(2 + self.followers)]
        sl = render_view(
            world, left, water, wrng[0], layers=layers, joints=joints, meta={**meta, "view": "leader_left"}
        )
        sr = render_view(
            world, right, water, wrng[1], layers=layers, joints=joints, meta={**meta, "view": "leader_right"}
        )
        stereo = StereoSample(sl, sr, b, relative_pose(left.T_world_cam, right.T_world_cam))
        if self.mode == "stereo":
            return stereo
        followers, rel = [], []
        base_ang = np.arctan2(eye[1] - focus[1], eye[0] - focus[0])
        for k in range(self.followers):
            ang = base_ang + (1 if k % 2 == 0 else -1) * rng.uniform(0.5, 1.3) * (1 + k // 2 * 0.5)
            dist = rng.uniform(4.0, 8.0)
            fe = focus + np.array([np.cos(ang) * dist, np.sin(ang) * dist, 0.0])
            fe[2] = max(float(world.seabed.height(fe[0], fe[1])) + 0.8, focus[2] + rng.uniform(-0.5, 1.5))
            Tf = look_at(fe, focus + rng.normal(0, 0.3, 3), roll=float(rng.normal(0, 0.05)))
            cam = Camera.create(W, H, self.hfov, Tf, f"follower_{k}")
            followers.append(
                render_view(
                    world, cam, water, wrng[2 + k], layers=layers, joints=joints, meta={**meta, "view": cam.name}
                )
            )
            rel.append(relative_pose(left.T_world_cam, Tf))
        return MultiViewSample(stereo, followers, rel)
