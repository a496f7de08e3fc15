"""Procedural worlds: a seabed with static objects plus moving actors (divers, fish schools).

A :class:`World` is a pure function of ``(seed, SceneSpec)``: :func:`build_world` places every
object in front of an *anchor* view (position + heading), so any camera near the anchor sees the
scene. Instance id 1 is the seabed; every other object or animal gets its own id; each instance has
a SUIM class index (see ``app.metrics.segmentation.SUIM_CLASSES``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from synth.scene import objects as ob
from synth.scene.diver import DiverState, DiverStyle, Trajectory, diver_mesh
from synth.scene.mesh import Mesh, concat, rotation, transform

__all__ = [
    "BW",
    "HD",
    "PF",
    "WR",
    "RO",
    "RI",
    "FV",
    "SR",
    "SALIENT",
    "Instance",
    "SceneSpec",
    "DiverActor",
    "FishSchool",
    "World",
    "build_world",
    "SPECS",
]

BW, HD, PF, WR, RO, RI, FV, SR = range(8)
#: SUIM saliency setting (dissertation Ch. 8): HD, RO, FV and WR pixels are salient
SALIENT = (HD, RO, FV, WR)


@dataclass
class Instance:
    id: int
    cls: int  #: SUIM class index
    kind: str  #: seabed, rock, reef, seagrass, wreck, auv, rov, instrument, fish, diver
    tex_amp: float = 0.25
    ripple: float = 0.0
    dynamic: bool = False
    meta: dict = field(default_factory=dict)


@dataclass
class SceneSpec:
    """How many objects of each kind (inclusive integer ranges) and how divers move."""

    divers: tuple[int, int] = (0, 2)
    fish_schools: tuple[int, int] = (0, 3)
    robots: tuple[int, int] = (0, 1)
    reefs: tuple[int, int] = (0, 4)
    seagrass: tuple[int, int] = (0, 3)
    wrecks: tuple[int, int] = (0, 1)
    rocks: tuple[int, int] = (2, 8)
    diver_range: tuple[float, float] = (3.0, 10.0)
    diver_motion: str = "any"  #: straight-on | sideways | toward | arbitrary | any
    kick_hz: float | None = None  #: None = random in [1, 2]
    hfov_deg: float = 70.0

    def to_dict(self) -> dict:
        return asdict(self)


SPECS: dict[str, SceneSpec] = {
    "general": SceneSpec(),
    "divers": SceneSpec(divers=(1, 3), fish_schools=(0, 2), robots=(0, 1), reefs=(0, 3), rocks=(1, 5)),
    "suim": SceneSpec(divers=(0, 2), fish_schools=(1, 3), robots=(0, 1), reefs=(1, 4), seagrass=(0, 3), wrecks=(0, 1)),
    "saliency": SceneSpec(divers=(0, 2), fish_schools=(1, 3), robots=(0, 2), reefs=(0, 3), wrecks=(0, 1)),
    "group": SceneSpec(
        divers=(2, 4),
        fish_schools=(0, 2),
        robots=(0, 0),
        reefs=(1, 3),
        rocks=(1, 4),
        diver_range=(3.5, 7.0),
        diver_motion="arbitrary",
    ),
}


class DiverActor:
    def __init__(self, inst: int, style: DiverStyle, traj: Trajectory, phase0: float) -> None:
        self.inst, self.style, self.traj, self.phase0 = inst, style, traj, phase0

    def mesh_at(self, t: float) -> tuple[Mesh, np.ndarray]:
        st = DiverState(self.style, self.traj.rotation(t), self.traj.position(t), t, self.phase0)
        m, joints = diver_mesh(st)
        return m.with_instance(self.inst), joints

    def describe(self) -> dict:
        return {
            "instance": self.inst,
            "style": self.style.to_dict(),
            "trajectory": self.traj.to_dict(),
            "phase0": self.phase0,
        }


class FishSchool:
    """Fish swimming together along a heading; tails beat at ``tail_hz``."""

    def __init__(
        self,
        insts: list[int],
        seeds: list[int],
        center,
        yaw: float,
        speed: float,
        offsets: np.ndarray,
        lengths: np.ndarray,
        tail_hz: float,
    ) -> None:
        self.insts, self.seeds = insts, seeds
        self.center, self.yaw, self.speed = np.asarray(center, float), yaw, speed
        self.offsets, self.lengths, self.tail_hz = offsets, lengths, tail_hz

    def mesh_at(self, t: float) -> Mesh:
        parts = []
        R = rotation(self.yaw)
        c = self.center + self.speed * t * (R @ [1.0, 0, 0])
        for k, (inst, sd) in enumerate(zip(self.insts, self.seeds)):
            tail = 0.35 * np.sin(2 * np.pi * self.tail_hz * t + sd % 7)
            f = ob.fish(np.random.default_rng(sd), float(self.lengths[k]), tail_angle=tail)
            wob = 0.1 * np.sin(2 * np.pi * 0.3 * t + k)
            parts.append(transform(f, rotation(self.yaw + wob, 0, 0), c + R @ self.offsets[k]).with_instance(inst))
        return concat(parts)

    def describe(self) -> dict:
        return {
            "instances": self.insts,
            "center": self.center.tolist(),
            "yaw": self.yaw,
            "speed": self.speed,
            "tail_hz": self.tail_hz,
            "lengths": self.lengths.tolist(),
        }


@dataclass
class World:
    seed: int
    spec: SceneSpec
    seabed: ob.Seabed
    static: Mesh
    instances: dict[int, Instance]
    divers: list[DiverActor]
    schools: list[FishSchool]
    anchor: tuple[float, float, float, float]  #: x, y, z (camera eye), yaw of the anchor view
    static_objects: list[dict]

    def dynamic_at(self, t: float) -> tuple[Mesh, list[np.ndarray]]:
        parts, joints = [], []
        for d in self.divers:
            m, j = d.mesh_at(t)
            parts.append(m)
            joints.append(j)
        parts += [s.mesh_at(t) for s in self.schools]
        return concat(parts), joints

    def texture_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = max(self.instances) + 1
        amp = np.zeros(n, np.float32)
        rip = np.zeros(n, np.float32)
        cls = np.zeros(n, np.uint8)
        for i, ins in self.instances.items():
            amp[i], rip[i], cls[i] = ins.tex_amp, ins.ripple, ins.cls
        return amp, rip, cls

    def describe(self) -> dict:
        return {
            "seed": self.seed,
            "spec": self.spec.to_dict(),
            "anchor": list(self.anchor),
            "instances": [{"id": i.id, "class": i.cls, "kind": i.kind} for i in self.instances.values()],
            "divers": [d.describe() for d in self.divers],
            "fish_schools": [s.describe() for s in self.schools],
            "static_objects": self.static_objects,
        }


def _rint(rng, r) -> int:
    return int(rng.integers(r[0], r[1] + 1))


def build_world(
    seed: int, spec: SceneSpec | None = None, anchor_yaw: float | None = None, cam_height: float | None = None
) -> World:
    """Build a world for ``seed``. The anchor view stands at the origin, ``cam_height`` above
    the seabed, looking along ``anchor_yaw``; objects are placed inside its field of view."""
    spec = spec or SceneSpec()
    rng = np.random.default_rng(np.random.SeedSequence([seed, 101]))
    yaw = float(rng.uniform(0, 2 * np.pi)) if anchor_yaw is None else anchor_yaw
    relief = float(rng.uniform(0.1, 0.9))
    seabed = ob.Seabed(
        int(rng.integers(2**31)),
        relief=relief,
        slope=tuple(rng.normal(0, 0.04, 2)),
        sand=tuple(ob.palette_jitter(rng, (0.6, 0.53, 0.4), 0.15)),
    )
    h = float(rng.uniform(0.8, 2.8)) if cam_height is None else cam_height
    eye = np.array([0.0, 0.0, float(seabed.height(0.0, 0.0)) + h])
    instances: dict[int, Instance] = {1: Instance(1, SR, "seabed", tex_amp=0.35, ripple=float(rng.uniform(0.3, 1.0)))}
    parts: list[Mesh] = [seabed.mesh()]
    static_objects: list[dict] = []
    half = np.radians(spec.hfov_deg) / 2 * 0.9
    next_id = [2]

    def new_inst(cls: int, kind: str, **kw) -> int:
        i = next_id[0]
        next_id[0] += 1
        instances[i] = Instance(i, cls, kind, **kw)
        return i

    def ground_spot(dmin: float, dmax: float) -> np.ndarray:
        d = float(np.sqrt(rng.uniform(dmin**2, dmax**2)))
        b = yaw + float(rng.uniform(-half, half))
        x, y = d * np.cos(b), d * np.sin(b)
        return np.array([x, y, float(seabed.height(x, y))])

    def add_static(m: Mesh, cls: int, kind: str, pos, size, **kw) -> None:
        i = new_inst(cls, kind, **kw)
        parts.append(m.with_instance(i))
        static_objects.append(
            {
                "instance": i,
                "kind": kind,
                "class": cls,
                "position": np.round(pos, 3).tolist(),
                "size": round(float(size), 3),
            }
        )

    for _ in range(_rint(rng, spec.rocks)):
        p, s = ground_spot(1.5, 18), float(rng.uniform(0.2, 1.0))
        add_static(ob.rock(rng, p, s), SR, "rock", p, s, tex_amp=0.4)
    for _ in range(_rint(rng, spec.reefs)):
        p, s = ground_spot(2.0, 14), float(rng.uniform(0.5, 1.5))
        add_static(ob.reef_cluster(rng, p, s), RI, "reef", p, s, tex_amp=0.45)
    for _ in range(_rint(rng, spec.seagrass)):
        p, s = ground_spot(2.0, 14), float(rng.uniform(0.4, 1.2))
        add_static(ob.seagrass_cluster(rng, p, s, seabed.height), PF, "seagrass", p, s, tex_amp=0.2)
    for _ in range(_rint(rng, spec.wrecks)):
        p, s = ground_spot(4.0, 16), float(rng.uniform(1.0, 2.5))
        add_static(ob.wreck(rng, p, s), WR, "wreck", p, s, tex_amp=0.5)
    for _ in range(_rint(rng, spec.robots)):
        p, s = ground_spot(2.5, 12), float(rng.uniform(0.6, 1.2))
        kind = str(rng.choice(["auv", "rov", "instrument"], p=[0.45, 0.4, 0.15]))
        lift = {"auv": rng.uniform(0.4, 2.5), "rov": rng.uniform(0.4, 2.0), "instrument": 0.6 * s}[kind]
        p = p + [0, 0, lift]
        add_static(ob.robot(rng, p, s, kind=kind), RO, kind, p, s, tex_amp=0.08)

    divers = []
    motions = ["straight-on", "sideways", "toward", "arbitrary"]
    for _k in range(_rint(rng, spec.divers)):
        g = ground_spot(*spec.diver_range)
        motion = spec.diver_motion if spec.diver_motion != "any" else str(rng.choice(motions))
        dyaw = {
            "straight-on": yaw,
            "toward": yaw + np.pi,
            "sideways": yaw + np.pi / 2 * (1 if rng.random() < 0.5 else -1),
            "arbitrary": float(rng.uniform(0, 2 * np.pi)),
        }[motion] + float(rng.normal(0, 0.12))
        pitch = float(rng.normal(0, 0.15)) if motion == "arbitrary" else float(rng.normal(0, 0.05))
        start = g + [0, 0, float(rng.uniform(0.7, 2.2))]
        traj = Trajectory(
            tuple(start.tolist()), dyaw, pitch, float(rng.normal(0, 0.1)), float(rng.uniform(0.25, 0.6)), 0.05, motion
        )
        style = DiverStyle.random(rng, spec.kick_hz)
        inst = new_inst(HD, "diver", tex_amp=0.1, dynamic=True)
        divers.append(DiverActor(inst, style, traj, float(rng.uniform(0, 2 * np.pi))))

    schools = []
    for _ in range(_rint(rng, spec.fish_schools)):
        n = int(rng.choice([1, 1, 2, 3, 5, 8, 12]))
        c = ground_spot(2.0, 12) + [0, 0, float(rng.uniform(0.4, 3.5))]
        L = float(rng.uniform(0.15, 0.35) if n > 3 else rng.uniform(0.25, 0.7))
        spread = L * 1.8 * n ** (1 / 3)
        offs = rng.normal(0, spread, (n, 3)) * [1, 1, 0.4]
        lens = L * rng.uniform(0.85, 1.15, n)
        insts = [new_inst(FV, "fish", tex_amp=0.1, dynamic=True) for _ in range(n)]
        seeds = [int(s) for s in rng.integers(0, 2**31, n)]
        schools.append(
            FishSchool(
                insts,
                seeds,
                c,
                float(rng.uniform(0, 2 * np.pi)),
                float(rng.uniform(0.2, 0.8)),
                offs,
                lens,
                float(rng.uniform(2.0, 4.0)),
            )
        )

    return World(
        seed,
        spec,
        seabed,
        concat(parts),
        instances,
        divers,
        schools,
        (float(eye[0]), float(eye[1]), float(eye[2]), yaw),
        static_objects,
    )
